import re,sys
rows={};name=None;v=None
for line in open(sys.argv[1]):
    s=line.strip()
    m=re.match(r'== (\S+) round (\d)',s)
    if m: v=m.group(1); continue
    n=re.match(r'^([a-z_0-9]+)\b',s)
    if n and not s.startswith('time'): name=n.group(1)
    t=re.search(r'time:\s+\[\S+ \S+ (\S+) \S+',s)
    if t: rows.setdefault(name,{}).setdefault(v,[]).append(float(t.group(1)))
for n,d in rows.items():
    print(f"{n:36s}", "  ".join(f"{k}: "+"/".join(f"{x:.1f}" for x in vs) for k,vs in d.items()))
