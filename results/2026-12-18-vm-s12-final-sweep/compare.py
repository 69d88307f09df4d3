"""The final sweep (88fcc66) against the same sweeps at cf32327 (results/2026-12-18-vm-s12-fastmap):
per run, N_c and e_r side by side; then per world and map the spread over seeds, and the
expert's iteration time pooled over every iteration of the world's runs (issue 12's
median <= 30 ms, p95 <= 150 ms)."""
import csv
import json
import statistics
from pathlib import Path

here = Path(__file__).parent
earlier = here.parent / "2026-12-18-vm-s12-fastmap"


def runs(folder):
    p = folder / "runs.csv"
    return {(r["scenario"], r["seed"]): r for r in csv.DictReader(open(p))} if p.exists() else {}


def pct(xs, q):
    xs = sorted(xs)
    return xs[min(len(xs) - 1, int(round(q * (len(xs) - 1))))]


print("| world | map | seed | N_c cf32327 | N_c now | e_r cf32327 | e_r now | wall now [s] |")
print("|---|---|---|---|---|---|---|---|")
for name in ["exact", "fast"]:
    old, new = runs(earlier / name), runs(here / name)
    for k in sorted(new):
        o, n = old.get(k), new[k]
        print(f"| {k[0]} | {name} | {k[1]} | {o['paths_planned'] if o else '-'} | {n['paths_planned']} "
              f"| {float(o['exploration_rate_m3_s']):.3f} | {float(n['exploration_rate_m3_s']):.3f} | {float(n['wall_time_s']):.0f} |"
              if o else f"| {k[0]} | {name} | {k[1]} | - | {n['paths_planned']} | - | {float(n['exploration_rate_m3_s']):.3f} | {float(n['wall_time_s']):.0f} |")

print()
print("| world | map | runs | N_c min/mean/max | e_r min/mean/max | t_c median pooled [ms] | t_c p95 pooled [ms] | real-time factor min/mean/max |")
print("|---|---|---|---|---|---|---|---|")
for name in ["exact", "fast"]:
    new = runs(here / name)
    for world in ["square-circuit", "t-junction", "mine"]:
        rs = [r for k, r in sorted(new.items()) if k[0] == world]
        if not rs:
            continue
        tc = []
        for r in rs:
            e = json.load(open(here / name / f"{world}-seed{r['seed']}" / "episode.json"))
            tc += [it["compute_time_s"] for it in e["iterations"]]
        nc = [int(r["paths_planned"]) for r in rs]
        er = [float(r["exploration_rate_m3_s"]) for r in rs]
        rtf = [float(r["mission_time_s"]) / float(r["wall_time_s"]) for r in rs]
        print(f"| {world} | {name} | {len(rs)} | {min(nc)} / {statistics.mean(nc):.1f} / {max(nc)} "
              f"| {min(er):.2f} / {statistics.mean(er):.2f} / {max(er):.2f} "
              f"| {1e3 * statistics.median(tc):.1f} | {1e3 * pct(tc, 0.95):.1f} "
              f"| {min(rtf):.1f} / {statistics.mean(rtf):.1f} / {max(rtf):.1f} |")
