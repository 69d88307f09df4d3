"""Compares two episode.json files field by field, timings aside (usage: compare.py OLD NEW)."""
import json, sys
a = json.load(open(sys.argv[1])); b = json.load(open(sys.argv[2]))
timing = ('provenance', 'compute_time_s', 'mapping_time_s', 'wall_time_s', 'realtime_factor', 'iterations')
diffs = [k for k in a if a[k] != b[k] and k not in timing]
it = sum(1 for x, y in zip(a['iterations'], b['iterations'])
         for k in x if k not in ('compute_time_s', 'stats') and x[k] != y[k])
print(f"{sys.argv[1]} vs {sys.argv[2]}: fields differing beyond timings: {diffs or 'none'}; "
      f"iteration records differing beyond timings: {it} of {len(a['iterations'])}; "
      f"hashes {a['trajectory_hash'][:8]} / {b['trajectory_hash'][:8]}; "
      f"explored {a['explored_volume_m3']} / {b['explored_volume_m3']} m3")
