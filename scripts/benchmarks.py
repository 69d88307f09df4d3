#!/usr/bin/env python3
"""Runs the suite's criterion benches and writes BENCHMARKS.md from criterion's own output.

    python3 scripts/benchmarks.py            # run every bench below, then write BENCHMARKS.md
    python3 scripts/benchmarks.py --no-run   # only rewrite it from target/criterion
    python3 scripts/benchmarks.py --medians results/.../after.json   # from a saved run

Before/after: run it on the old commit's checkout with `--repo OLD --json before.json
--out /dev/null`, then here with `--before before.json` (a column of the old figures). Give
the old checkout a target directory of its own (its own `target/`, the default): cargo names
workspace members' artifacts independent of their directory, so in a shared one the second
checkout finds the first one's binaries fresh and benches the old code again.

Each row is criterion's median (`target/criterion/<id>/new/estimates.json`), beside the
target of issue 12 and the paper's figure where the paper gives one (read from
paper/table1.yaml). The file names the machine, the commit and the date it was measured on.
"""

import argparse
import json
import os
import platform
import re
import subprocess
import sys
import tempfile
import time
from datetime import datetime, timezone
from pathlib import Path

REPO = Path(__file__).resolve().parent.parent

# (bench target, criterion id, what it measures, target [s] or None)
ROWS = [
    ("projection", "project_28800", "projection of one 28,800-point scan, by angle", 30e-6),
    ("projection", "project_28800_moved", "projection of one older (moved) scan, by angle", 30e-6),
    ("projection", "project_28800_by_ray", "projection of the newest scan, by ray index", 30e-6),
    ("projection", "window3_stack_and_choice", "3-scan window (newest by ray) + octant choice", None),
    ("policy", "lb_iteration/tract_via_ort/t-junction", "LB iteration (3 scans -> path), T world", 100e-6),
    ("policy", "lb_iteration/onnxruntime/t-junction", "LB iteration on ONNX Runtime (--onnxruntime)", 100e-6),
    ("policy", "inference/tract_via_ort", "inference, tract through ort (flight heads)", None),
    ("policy", "inference/onnxruntime", "inference, ONNX Runtime through ort (flight heads)", None),
    ("policy", "inference/tract_direct_heads_only", "inference, tract's own API, flight heads", None),
    ("policy", "inference/tract_direct", "inference, tract's own API, whole graph", None),
    ("sensing", "sweep_1thread/mine", "VLP-16 scan, mine world, one thread (rasteriser)", 5e-3),
    ("sensing", "sweep_parallel/mine", "VLP-16 scan, mine world, two threads (rasteriser)", None),
    ("sensing", "sweep_1thread_bvh/mine", "VLP-16 scan, mine world, one thread, wide BVH (reference)", None),
    ("sensing", "sweep_1thread/t-junction", "VLP-16 scan, T world, one thread (rasteriser)", 5e-3),
    ("sensing", "sweep_1thread_bvh/t-junction", "VLP-16 scan, T world, one thread, wide BVH (reference)", None),
    ("sensing", "coverage_1thread/mine", "coverage of one scan, mine world, one thread", 2e-3),
    ("sensing", "coverage_parallel/mine", "coverage of one scan, mine world, two threads", None),
    ("sensing", "coverage_1thread/t-junction", "coverage of one scan, T world, one thread", 2e-3),
    ("sensing", "coverage_seen_1thread/mine", "coverage of a scan of a place seen, mine, one thread (as in episodes)", 2e-3),
    ("sensing", "coverage_seen_parallel/mine", "coverage of a scan of a place seen, mine, two threads", None),
    ("sensing", "coverage_seen_1thread/t-junction", "coverage of a scan of a place seen, T, one thread", 2e-3),
    ("sensing", "coverage_seen_parallel/t-junction", "coverage of a scan of a place seen, T, two threads", None),
    ("integrate", "integrate_scan/fresh_map", "map integration of one scan", 2e-3),
    ("integrate", "integrate_scan/fresh_map_2threads", "map integration of one scan, two threads (as GB maps)", None),
    ("integrate", "integrate_scan/same_scan_again", "map integration of a scan already mapped", 2e-3),
    ("integrate", "integrate_scan/same_scan_again_2threads", "map integration of a scan already mapped, two threads", None),
    ("integrate", "integrate_scan/dda_walk_only", "the voxel walk alone of that scan (1.66M voxels)", None),
    ("integrate", "integrate_scan/fast_fresh_map", "map integration of one scan, Voxblox's fast method (gbplanner1's; not the default)", 2e-3),
    ("integrate", "integrate_scan/fast_fresh_map_2threads", "the same, two threads", None),
    ("integrate", "integrate_scan/fast_same_scan_again", "map integration of a scan already mapped, fast method", 2e-3),
    ("mpc", "mpc_solve_n20_tracking", "MPC solve, horizon 20, tracking", None),
    ("gb_mine", "gb_iteration/mine_snapshot", "GB iteration, mine mid-mission snapshot", 30e-3),
    ("gb_mine", "gb_iteration/square_first_round", "GB iteration, square, first round (one scan mapped)", 150e-3),
]

# Criterion ids whose paper figure is a planner's t_c (Table I, the paper's laptop).
PAPER_T_C = {
    "lb_iteration/tract_via_ort/t-junction": "lb",
    "lb_iteration/onnxruntime/t-junction": "lb",
    "gb_iteration/mine_snapshot": "gb",
}


def run(cmd, repo):
    print("+", " ".join(cmd), file=sys.stderr)
    subprocess.run(cmd, cwd=repo, check=True)


def medians(criterion, since):
    """Every criterion result under `criterion` written at or after `since` (a Unix time; the
    folder keeps results of benches that no longer exist): full id -> median [s]."""
    out = {}
    for bench in criterion.rglob("new/benchmark.json"):
        if bench.stat().st_mtime < since:
            continue
        with open(bench) as f:
            full_id = json.load(f)["full_id"]
        with open(bench.parent / "estimates.json") as f:
            out[full_id] = json.load(f)["median"]["point_estimate"] * 1e-9
    return out


def paper_t_c():
    """planner -> (min, max) of Table I's simulated t_c [s]."""
    text = (REPO / "paper" / "table1.yaml").read_text()
    found = {"lb": [], "gb": []}
    simulated = True
    for line in text.splitlines():
        m = re.match(r"\s*simulated:\s*(\w+)", line)
        if m:
            simulated = m.group(1) == "true"
        m = re.match(r"\s*(lb|gb):\s*\{.*t_c_s:\s*([0-9.]+)", line)
        if m and simulated:
            found[m.group(1)].append(float(m.group(2)))
    return {k: (min(v), max(v)) for k, v in found.items() if v}


def fmt(seconds):
    if seconds is None:
        return ""
    for unit, scale in (("s", 1.0), ("ms", 1e-3), ("us", 1e-6)):
        if seconds >= scale:
            return f"{seconds / scale:.3g} {unit}"
    return f"{seconds / 1e-9:.3g} ns"


def machine():
    cpu = "unknown"
    try:
        for line in open("/proc/cpuinfo"):
            if line.startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    return f"{cpu}, {os.cpu_count()} threads, {platform.system()} {platform.machine()}"


def commit(repo):
    head = subprocess.run(["git", "rev-parse", "HEAD"], cwd=repo, capture_output=True, text=True)
    dirty = subprocess.run(
        ["git", "status", "--porcelain", "--untracked-files=no", "--", "suite", "Cargo.toml", "Cargo.lock"],
        cwd=repo, capture_output=True, text=True,
    )
    c = head.stdout.strip() or "unknown"
    return c + ("-dirty" if dirty.stdout.strip() else "")


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--no-run", action="store_true", help="only rewrite BENCHMARKS.md from target/criterion")
    ap.add_argument("--out", default=str(REPO / "BENCHMARKS.md"))
    ap.add_argument("--repo", default=str(REPO), help="the checkout to bench (default: this one)")
    ap.add_argument("--json", help="also write the medians, commit and machine to this JSON file")
    ap.add_argument("--before", help="a --json file of an earlier run: shown as a 'before' column")
    ap.add_argument("--note", action="append", default=[], help="a line to print under the table")
    ap.add_argument("--medians", help="render from this --json file instead of running or reading criterion")
    ap.add_argument("--onnxruntime", metavar="LIB",
                    help="also bench the policy on ONNX Runtime from this libonnxruntime (a build with "
                         "--features learn/onnxruntime; for example the library of the PyPI wheel)")
    ap.add_argument("--since", type=float, default=0.0,
                    help="with --no-run: ignore criterion results older than this Unix time")
    args = ap.parse_args()
    since = args.since if args.no_run else time.time()
    repo = Path(args.repo).resolve()
    target = Path(os.environ.get("CARGO_TARGET_DIR", repo / "target"))
    if not args.no_run and not args.medians:
        if args.onnxruntime:
            # First, so the workspace ends built with its default features.
            os.environ["ORT_DYLIB_PATH"] = str(Path(args.onnxruntime).resolve())
            run(["cargo", "bench", "--workspace", "--features", "learn/onnxruntime", "--bench", "policy", "--",
                 "--warm-up-time", "1", "--measurement-time", "5"], repo)
            del os.environ["ORT_DYLIB_PATH"]
        for bench in dict.fromkeys(b for b, *_ in ROWS):
            run(["cargo", "bench", "--workspace", "--bench", bench, "--", "--warm-up-time", "1", "--measurement-time", "5"], repo)
    if args.medians:
        with open(args.medians) as f:
            saved = json.load(f)
        got, measured_at, measured_on = saved["medians_s"], saved["commit"], saved["machine"]
        stamp = saved.get("measured_utc") or datetime.fromtimestamp(
            os.path.getmtime(args.medians), timezone.utc).strftime("%Y-%m-%d %H:%M UTC")
    else:
        got, measured_at, measured_on = medians(target / "criterion", since), commit(repo), machine()
        stamp = datetime.now(timezone.utc).strftime("%Y-%m-%d %H:%M UTC")
    if args.json:
        write_atomic(Path(args.json), json.dumps({"commit": measured_at, "machine": measured_on, "measured_utc": stamp, "medians_s": got}, indent=1) + "\n")
    before = None
    if args.before:
        with open(args.before) as f:
            before = json.load(f)
    paper = paper_t_c()
    lines = [
        "# Benchmarks",
        "",
        "Criterion medians, one thread unless the row says otherwise, written by",
        "`python3 scripts/benchmarks.py` (it runs the benches, then reads `target/criterion`).",
        "Targets are issue 12's; the paper's figures are its Table I planner times on its own",
        "laptop (an Intel i7-7820HQ, with ROS and a full planner stack around them).",
        "",
        f"- machine: {measured_on}",
        f"- commit: {measured_at}",
        f"- measured: {stamp}",
        "",
    ]
    if before:
        where = "same machine" if before["machine"] == measured_on else f"machine: {before['machine']}"
        lines.insert(-1, f"- before: commit {before['commit']}, {where}")
    head = "| what | criterion id |" + (" before |" if before else "") + " median | target | met | paper |"
    lines += [head, "|" + "---|" * (head.count("|") - 1)]
    missing = []
    for _, cid, what, target in ROWS:
        m = got.get(cid)
        if m is None:
            missing.append(cid)
        met = "" if target is None or m is None else ("yes" if m <= target else "no")
        p = paper.get(PAPER_T_C.get(cid, ""))
        paper_text = f"{fmt(p[0])} - {fmt(p[1])}" if p else ""
        was = ""
        if before:
            b = before["medians_s"].get(cid)
            was = f" {fmt(b) if b is not None else 'not run'} |"
        lines.append(
            f"| {what} | `{cid}` |{was} {fmt(m) if m is not None else 'not run'} | "
            f"{'<= ' + fmt(target) if target else ''} | {met} | {paper_text} |"
        )
    ratio = [got.get("inference/tract_via_ort"), got.get("inference/tract_direct_heads_only")]
    if all(ratio):
        lines += ["", f"tract through `ort` / tract's own API, the same flight heads, same run: "
                      f"{ratio[0] / ratio[1]:.2f}x (target <= 1.1x)."]
    for world in ("mine", "t-junction"):
        pair = [got.get(f"sweep_1thread_bvh/{world}"), got.get(f"sweep_1thread/{world}")]
        if all(pair):
            lines += ["", f"VLP-16 scan, {world}, wide BVH / rasteriser, same run: {pair[0] / pair[1]:.1f}x "
                          "(the same hits, within 1e-4 m; bit for bit on the shipped worlds)."]
    for note in args.note:
        lines += ["", note]
    if missing:
        lines += ["", "Not measured in this run: " + ", ".join(f"`{m}`" for m in missing) + "."]
    text = "\n".join(lines) + "\n"
    if args.out != "/dev/null":
        write_atomic(Path(args.out), text)
    print(text)


def write_atomic(path, text):
    """Writes `text` to `path` whole or not at all (a temporary file, then a rename)."""
    with tempfile.NamedTemporaryFile("w", dir=path.parent, delete=False, suffix=".tmp") as f:
        f.write(text)
    os.chmod(f.name, 0o644)
    os.replace(f.name, path)


if __name__ == "__main__":
    main()
