"""Seeds 1-5, charge none: 7343445's runs (T and square: session 14's; mine: this session's) against a new binary's runs.

python3 compare_seeds.py OLD_T_SQUARE_DIR OLD_MINE_DIR NEW_DIR
Run dirs are named <world>-<planner>-<seed>-final (7343445) and <world>-<planner>-<seed>-fan (new)."""
import json, os, sys
OLD, OLD_MINE, NEW = sys.argv[1], sys.argv[2], sys.argv[3]
rows = []
for w, planners in [('t-junction', ['gb', 'lb']), ('square-circuit', ['gb', 'lb']), ('mine', ['gb'])]:
    for p in planners:
        for s in range(1, 6):
            of = f'{OLD_MINE if w == "mine" else OLD}/{w}-{p}-{s}-final/episode.json'
            nf = f'{NEW}/{w}-{p}-{s}-fan/episode.json'
            if not (os.path.exists(of) and os.path.exists(nf)):
                continue
            o, n = json.load(open(of)), json.load(open(nf))
            same = o['trajectory_hash'] == n['trajectory_hash']
            vol = o['volume_series'] == n['volume_series']
            rows.append((w, p, s, o['trajectory_hash'][:8], n['trajectory_hash'][:8], same, n['paths_planned'], o['paths_planned'],
                         vol, n['realtime_factor'], o['realtime_factor'], 1e3 * n['compute_time_s']['median'], 1e3 * n['compute_time_s']['p95']))
print('| world | planner | seed | hash old / new | equal | N_c | volume series equal | real time new / old | t_c median / p95 [ms] |')
print('|' + '---|' * 9)
for r in rows:
    print(f'| {r[0]} | {r[1]} | {r[2]} | {r[3]} / {r[4]} | {"yes" if r[5] else "NO"} | {r[6]}{"" if r[6] == r[7] else " (old " + str(r[7]) + ")"} | {"yes" if r[8] else "NO"} | {r[9]:.1f} / {r[10]:.1f}x | {r[11]:.2f} / {r[12]:.2f} |')
print(f'{sum(r[5] for r in rows)} of {len(rows)} hashes equal; {sum(r[8] for r in rows)} of {len(rows)} volume series equal')
