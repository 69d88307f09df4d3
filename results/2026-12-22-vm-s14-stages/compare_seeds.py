import json,glob,os,statistics
rows=[]
for w in ['t-junction','square-circuit']:
  for p in ['gb','lb']:
    for s in range(1,6):
      d={}
      for b in ['old','final']:
        f=f'/tmp/s14/seeds/{w}-{p}-{s}-{b}/episode.json'
        if os.path.exists(f): d[b]=json.load(open(f))
      if len(d)<2: continue
      o,n=d['old'],d['final']
      st=n['wall_by_stage_s']; wall=n['wall_time_s']
      pct=lambda k:100*st[k]/wall
      rows.append((w,p,s,o['trajectory_hash'][:8],n['trajectory_hash'][:8],o['trajectory_hash']==n['trajectory_hash'],n['paths_planned'],o['paths_planned'],round(n['exploration_rate_flight_m3_s'],3),n['termination'],1e3*n['compute_time_s']['median'],1e3*n['compute_time_s']['p95'],n['realtime_factor'],o['realtime_factor'],pct('sensing_s'),pct('coverage_s'),pct('mapping_s'),pct('planning_s'),pct('tracking_s'),pct('other_s')))
print('| world | planner | seed | hash old / new | equal | N_c | e_r flight | end | t_c median / p95 [ms] | real time new / old | sensing | coverage | mapping | planning | MPC | other |')
print('|'+'---|'*16)
for r in rows:
  print(f'| {r[0]} | {r[1]} | {r[2]} | {r[3]} / {r[4]} | {"yes" if r[5] else "NO"} | {r[6]}{"" if r[6]==r[7] else " (old "+str(r[7])+")"} | {r[8]} | {r[9]} | {r[10]:.2f} / {r[11]:.2f} | {r[12]:.1f} / {r[13]:.1f}x | {r[14]:.0f}% | {r[15]:.0f}% | {r[16]:.0f}% | {r[17]:.0f}% | {r[18]:.0f}% | {r[19]:.0f}% |')
print(f'{sum(r[5] for r in rows)} of {len(rows)} hashes equal')
