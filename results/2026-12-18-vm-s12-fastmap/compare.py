"""Exact against fast map integration for gb: per world, over the seeds of both sweeps
(runs.csv of each), the spread of N_c, e_r, t_c p95 and the real-time factor (mission time
over wall time, both episodes alone on the machine, --jobs 1, the same hour)."""
import csv
import statistics
import sys
from pathlib import Path

here = Path(__file__).parent


def load(name):
    with open(here / name / "runs.csv") as f:
        return list(csv.DictReader(f))


def spread(xs, fmt):
    return f"{fmt.format(min(xs))} / {fmt.format(statistics.mean(xs))} / {fmt.format(max(xs))}"


rows = {"exact": load("exact"), "fast": load("fast")}
print("| world | map | runs | coverage | N_c | e_r [m³/s] | t_c p95 [s] | first t_c [s] | real-time factor |")
print("|---|---|---|---|---|---|---|---|---|")
import json
for world in ["square-circuit", "t-junction", "mine"]:
    for name, runs in rows.items():
        rs = [r for r in runs if r["scenario"] == world]
        if not rs:
            continue
        first = []
        for r in rs:
            e = json.load(open(here / name / f"{world}-seed{r['seed']}" / "episode.json"))
            first.append(e["iterations"][0]["compute_time_s"])
        rtf = [float(r["mission_time_s"]) / float(r["wall_time_s"]) for r in rs]
        print(
            f"| {world} | {name} | {len(rs)} | {spread([float(r['coverage_fraction']) for r in rs], '{:.4f}')} "
            f"| {spread([int(r['paths_planned']) for r in rs], '{:.0f}')} "
            f"| {spread([float(r['exploration_rate_m3_s']) for r in rs], '{:.2f}')} "
            f"| {spread([float(r['compute_p95_s']) for r in rs], '{:.3f}')} "
            f"| {spread(first, '{:.3f}')} "
            f"| {spread(rtf, '{:.1f}')} |"
        )
