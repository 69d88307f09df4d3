"""Session 13's pipelined coverage (7715ea2, here at cc1bcb0) in episodes, release, --jobs 1,
compute charged as measured.

gap on the T, seeds 1-5, the binary of ec076f9 (before) and of cc1bcb0 (after) run one after
the other per seed: real-time factor per seed and the trajectory hash with its e_r.
gb over the eval square, T and mine, seeds 1-5, against session 12's final sweep at 88fcc66
(results/2026-12-18-vm-s12-final-sweep/exact, the same gb code): N_c, e_r, real-time factor,
and the expert's iteration time pooled over a world's runs."""
import csv
import json
import statistics
from pathlib import Path

here = Path(__file__).parent
s12 = here.parent / "2026-12-18-vm-s12-final-sweep" / "exact"


def pct(xs, q):
    xs = sorted(xs)
    return xs[min(len(xs) - 1, int(round(q * (len(xs) - 1))))]


def runs(folder):
    return {(r["scenario"], r["seed"]): r for r in csv.DictReader(open(folder / "runs.csv"))}


print("gap on the T, charged as measured (mission time includes the measured plan time)")
print()
print("| seed | real time ec076f9 | real time cc1bcb0 | ratio | e_r ec076f9 | e_r cc1bcb0 | N_c ec076f9 | N_c cc1bcb0 |")
print("|---|---|---|---|---|---|---|---|")
rtf = {"ec076f9": [], "cc1bcb0": []}
for seed in range(1, 6):
    e = {c: json.load(open(here / "gap-t" / c / f"seed{seed}" / "episode.json")) for c in rtf}
    for c in rtf:
        rtf[c].append(e[c]["realtime_factor"])
    a, b = e["ec076f9"], e["cc1bcb0"]
    print(f"| {seed} | {a['realtime_factor']:.1f}x | {b['realtime_factor']:.1f}x | {b['realtime_factor'] / a['realtime_factor']:.3f} "
          f"| {a['exploration_rate_m3_s']:.3f} | {b['exploration_rate_m3_s']:.3f} | {a['paths_planned']} | {b['paths_planned']} |")
for c, v in rtf.items():
    print(f"\n{c}: real-time factor min / mean / max {min(v):.1f} / {statistics.mean(v):.1f} / {max(v):.1f}")

print()
print("gb over the eval runs against session 12's final sweep (88fcc66, same gb code)")
print()
print("| world | seed | N_c 88fcc66 | N_c now | e_r 88fcc66 | e_r now | real time 88fcc66 | real time now |")
print("|---|---|---|---|---|---|---|---|")
old, new = runs(s12), runs(here / "gb-exact")
rt = lambda r: float(r["mission_time_s"]) / float(r["wall_time_s"])
for k in sorted(new):
    o, n = old[k], new[k]
    print(f"| {k[0]} | {k[1]} | {o['paths_planned']} | {n['paths_planned']} | {float(o['exploration_rate_m3_s']):.3f} "
          f"| {float(n['exploration_rate_m3_s']):.3f} | {rt(o):.1f}x | {rt(n):.1f}x |")
print()
print("| world | runs | N_c min/mean/max | e_r min/mean/max | t_c median pooled [ms] | t_c p95 pooled [ms] | real time min/mean/max | at 88fcc66 |")
print("|---|---|---|---|---|---|---|---|")
for world in ["square-circuit", "t-junction", "mine"]:
    rs = [r for k, r in sorted(new.items()) if k[0] == world]
    os_ = [r for k, r in sorted(old.items()) if k[0] == world]
    tc = []
    for r in rs:
        e = json.load(open(here / "gb-exact" / f"{world}-seed{r['seed']}" / "episode.json"))
        tc += [it["compute_time_s"] for it in e["iterations"]]
    nc = [int(r["paths_planned"]) for r in rs]
    er = [float(r["exploration_rate_m3_s"]) for r in rs]
    f, g = [rt(r) for r in rs], [rt(r) for r in os_]
    print(f"| {world} | {len(rs)} | {min(nc)} / {statistics.mean(nc):.1f} / {max(nc)} "
          f"| {min(er):.2f} / {statistics.mean(er):.2f} / {max(er):.2f} "
          f"| {1e3 * statistics.median(tc):.1f} | {1e3 * pct(tc, 0.95):.1f} "
          f"| {min(f):.1f} / {statistics.mean(f):.1f} / {max(f):.1f} | {min(g):.1f} / {statistics.mean(g):.1f} / {max(g):.1f} |")

print()
print("gb on the T and the square, the binaries of ec076f9 and cc1bcb0 one after the other per seed (same hour)")
print()
print("| world | seed | N_c ec076f9 | N_c cc1bcb0 | e_r ec076f9 | e_r cc1bcb0 | real time ec076f9 | real time cc1bcb0 | ratio |")
print("|---|---|---|---|---|---|---|---|---|")
pairs = here / "gb-pairs"
for world in ["t-junction", "square-circuit"]:
    ratios = []
    for seed in range(1, 6):
        a = json.load(open(pairs / "ec076f9" / f"{world}-seed{seed}" / "episode.json"))
        b = json.load(open(pairs / "cc1bcb0" / f"{world}-seed{seed}" / "episode.json"))
        ratios.append(b["realtime_factor"] / a["realtime_factor"])
        print(f"| {world} | {seed} | {a['paths_planned']} | {b['paths_planned']} | {a['exploration_rate_m3_s']:.3f} "
              f"| {b['exploration_rate_m3_s']:.3f} | {a['realtime_factor']:.1f}x | {b['realtime_factor']:.1f}x | {ratios[-1]:.3f} |")
    print(f"| {world} | ratio min / mean / max | | | | | | | {min(ratios):.3f} / {statistics.mean(ratios):.3f} / {max(ratios):.3f} |")

final = here / "final"
if (final / "gb-exact" / "runs.csv").exists():
    print()
    print("At 591ec3d (Truth's state as one enum), release, --jobs 1, charged as measured, 18:40 UTC on:")
    print("gap on the T and gb over the eval runs, seeds 1-5, against cc1bcb0's runs above")
    print()
    print("| world | planner | runs | N_c min/mean/max | N_c equal to cc1bcb0's | e_r min/mean/max | t_c median / p95 pooled [ms] | real time min/mean/max |")
    print("|---|---|---|---|---|---|---|---|")
    g = [json.load(open(final / "gap-t" / f"seed{s}" / "episode.json")) for s in range(1, 6)]
    g0 = [json.load(open(here / "gap-t" / "cc1bcb0" / f"seed{s}" / "episode.json")) for s in range(1, 6)]
    tc = [it["compute_time_s"] for e in g for it in e["iterations"]]
    nc = [e["paths_planned"] for e in g]
    er = [e["exploration_rate_m3_s"] for e in g]
    f = [e["realtime_factor"] for e in g]
    same = sum(a["paths_planned"] == b["paths_planned"] for a, b in zip(g, g0))
    print(f"| t-junction | gap | 5 | {min(nc)} / {statistics.mean(nc):.1f} / {max(nc)} | {same} of 5 "
          f"| {min(er):.3f} / {statistics.mean(er):.3f} / {max(er):.3f} | {1e3 * statistics.median(tc):.1f} / {1e3 * pct(tc, 0.95):.1f} "
          f"| {min(f):.1f} / {statistics.mean(f):.1f} / {max(f):.1f} |")
    new, old = runs(final / "gb-exact"), runs(here / "gb-exact")
    for world in ["square-circuit", "t-junction", "mine"]:
        ks = [k for k in sorted(new) if k[0] == world]
        rs = [new[k] for k in ks]
        tc = []
        for r in rs:
            e = json.load(open(final / "gb-exact" / f"{world}-seed{r['seed']}" / "episode.json"))
            tc += [it["compute_time_s"] for it in e["iterations"]]
        nc = [int(r["paths_planned"]) for r in rs]
        er = [float(r["exploration_rate_m3_s"]) for r in rs]
        f = [rt(r) for r in rs]
        same = sum(new[k]["paths_planned"] == old[k]["paths_planned"] for k in ks)
        print(f"| {world} | gb | {len(rs)} | {min(nc)} / {statistics.mean(nc):.1f} / {max(nc)} | {same} of {len(rs)} "
              f"| {min(er):.2f} / {statistics.mean(er):.2f} / {max(er):.2f} | {1e3 * statistics.median(tc):.1f} / {1e3 * pct(tc, 0.95):.1f} "
              f"| {min(f):.1f} / {statistics.mean(f):.1f} / {max(f):.1f} |")
