#!/usr/bin/env python3
"""GB planning-call times of a sweep, per run and pooled per world (issue 12's "GB iteration over
the eval runs, median / p95" row).

    python3 scripts/gb_iterations.py SWEEP_DIR      # a `tunnelbench sweep --planner gb --out` folder

Reads every SWEEP_DIR/*/episode.json and prints, per run, the number of plan() calls and the
median, p95 (nearest rank) and maximum of their wall time (`compute_time_s` of each iteration),
the first call apart (the costly round on a one-scan map), then the same pooled over the seeds
of each world. Timings depend on what else ran: a sweep with --jobs 2 on two cores shares them.
"""

import glob
import json
import statistics
import sys
from pathlib import Path


def nearest_rank(sorted_values, q):
    return sorted_values[min(len(sorted_values) - 1, int(round(q * (len(sorted_values) - 1))))]


def main():
    if len(sys.argv) != 2:
        sys.exit(__doc__)
    root = Path(sys.argv[1])
    files = sorted(glob.glob(str(root / "*" / "episode.json")))
    if not files:
        sys.exit(f"{root}: no */episode.json here (is it a sweep's --out folder?)")
    pooled = {}
    for f in files:
        with open(f) as fh:
            d = json.load(fh)
        run = Path(f).parent.name
        world = run.rsplit("-seed", 1)[0]
        ms = sorted(it.get("compute_time_s", 0.0) * 1e3 for it in d["iterations"])
        if not ms:
            print(f"{run:24s} no planning calls")
            continue
        pooled.setdefault(world, []).extend(ms)
        first = d["iterations"][0].get("compute_time_s", 0.0) * 1e3
        print(
            f"{run:24s} n={len(ms):3d} median {statistics.median(ms):6.1f} p95 {nearest_rank(ms, 0.95):6.1f} "
            f"max {ms[-1]:6.1f} ms  first {first:6.1f} ms  real time {d['realtime_factor']:.1f}x"
        )
    for world, ms in pooled.items():
        ms.sort()
        print(
            f"all {world:20s} n={len(ms)} median {statistics.median(ms):.1f} "
            f"p95 {nearest_rank(ms, 0.95):.1f} max {ms[-1]:.1f} ms"
        )


if __name__ == "__main__":
    main()
