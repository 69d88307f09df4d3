"""Seeds 1-5, charge none: 7343445's binary (s14's runs, and mine runs here) against this session's; hashes and figures."""
import json, os, sys
S14, S15 = sys.argv[1], sys.argv[2]  # the s14 and s15 seed directories
rows = []
for w, planners in [('t-junction', ['gb', 'lb']), ('square-circuit', ['gb', 'lb']), ('mine', ['gb'])]:
    for p in planners:
        for s in range(1, 6):
            if w == 'mine':
                of, nf = f'{S15}/mine-gb-{s}-final/episode.json', f'{S15}/mine-gb-{s}-fan/episode.json'
            else:
                of, nf = f'{S14}/{w}-{p}-{s}-final/episode.json', f'{S15}/{w}-{p}-{s}-fan/episode.json'
            if not (os.path.exists(of) and os.path.exists(nf)):
                continue
            o, n = json.load(open(of)), json.load(open(nf))
            same = o['trajectory_hash'] == n['trajectory_hash']
            vol = (o['explored_volume_m3'] == n['explored_volume_m3']) if 'explored_volume_m3' in o else None
            rows.append((w, p, s, o['trajectory_hash'][:8], n['trajectory_hash'][:8], same, n['paths_planned'], o['paths_planned'],
                         vol, n['realtime_factor'], o['realtime_factor'], 1e3 * n['compute_time_s']['median'], 1e3 * n['compute_time_s']['p95']))
print('| world | planner | seed | hash old / new | equal | N_c | explored volume equal | real time new / old | t_c median / p95 [ms] |')
print('|' + '---|' * 9)
for r in rows:
    print(f'| {r[0]} | {r[1]} | {r[2]} | {r[3]} / {r[4]} | {"yes" if r[5] else "NO"} | {r[6]}{"" if r[6] == r[7] else " (old " + str(r[7]) + ")"} | {r[8]} | {r[9]:.1f} / {r[10]:.1f}x | {r[11]:.2f} / {r[12]:.2f} |')
print(f'{sum(r[5] for r in rows)} of {len(rows)} hashes equal')
