import json,glob,sys,math
def q(v,p):
    v=sorted(v)
    if not v: return float('nan')
    return v[max(0,math.ceil(p*len(v))-1)]
for d in sys.argv[1:]:
    by={}
    for f in sorted(glob.glob(d+'/*/episode.json')):
        j=json.load(open(f)); w=f.split('/')[-2].rsplit('-seed',1)[0]
        by.setdefault(w,[]).append(j)
    for w,js in by.items():
        its=[i['compute_time_s']*1e3 for j in js for i in j['iterations'] if i.get('compute_time_s') is not None]
        rt=[round(j['realtime_factor'],1) for j in js]
        hs=[j['trajectory_hash'][:8] for j in js]
        print('%-22s %-14s n=%3d t_c med %.1f p95 %.1f  rt %s  %s'%(d,w,len(its),q(its,.5),q(its,.95),rt,' '.join(hs)))
