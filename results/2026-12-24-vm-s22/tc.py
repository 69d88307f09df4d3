import json,glob,sys,math
def q(v,p):
    v=sorted(v); 
    if not v: return float('nan')
    k=max(0,math.ceil(p*len(v))-1); return v[k]
for d in sys.argv[1:]:
    files=sorted(glob.glob(d+'/**/*.json',recursive=True))
    its=[]
    for f in files:
        try: j=json.load(open(f))
        except Exception: continue
        if 'iterations' not in j: continue
        its+= [i for i in j['iterations'] if i.get('compute_time_s') is not None]
    keys=['compute_time_s']
    st=['graph_build_s','gain_s','snapshot_s','global_s','scoring_s']
    print(d, len(files),'files', len(its),'iterations')
    v=[i['compute_time_s']*1e3 for i in its]; print('  t_c        med %.1f p95 %.1f mean %.1f'%(q(v,.5),q(v,.95),sum(v)/len(v)))
    for s in st:
        v=[i['stats'].get(s,0)*1e3 for i in its if i.get('stats')]
        print('  %-10s med %.1f p95 %.1f mean %.1f'%(s[:-2],q(v,.5),q(v,.95),sum(v)/len(v)))
