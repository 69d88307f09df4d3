import sys,re,collections
cats=collections.OrderedDict()
def cat(sym):
    s=sym
    if 'call_mut' in s or 'Dda' in s or 'Coverage' in s or 'coverage' in s: return 'coverage (walk, incl. inlined closures)'
    if 'raster' in s or 'Raster' in s or 'cast_' in s or 'bvh' in s.lower(): return 'ray casting'
    if 'Lidar' in s or 'lidar' in s: return 'lidar (scan assembly, ray ends)'
    if 'clarabel' in s or 'mpc' in s.lower() or 'vehicle' in s: return 'MPC (clarabel)'
    if 'scenario::' in s or 'parry3d' in s or 'TriMesh' in s or 'surface_nets' in s.lower(): return 'world build (SDF, mesh, BVH)'
    if 'voxmap' in s or 'VoxelMap' in s: return 'map integration'
    if 'gbplanner' in s or 'gap' in s.lower() or 'planner' in s.lower(): return 'planning'
    if 'memset' in s or 'memcpy' in s or 'malloc' in s or 'free' in s or 'alloc' in s: return 'memset/memcpy/alloc'
    if '[k]' in s or 'sched' in s: return 'kernel, scheduling'
    if 'Map<I,F>' in s or 'fold' in s: return 'iterator folds (unattributed)'
    return 'other'
tot=collections.Counter()
for line in open(sys.argv[1]):
    m=re.match(r'\s*([0-9.]+)%\s+(\[.\])\s+(.*)',line)
    if not m: continue
    tot[cat(m.group(2)+' '+m.group(3))]+=float(m.group(1))
for k,v in tot.most_common(): print(f"{v:6.1f}%  {k}")
