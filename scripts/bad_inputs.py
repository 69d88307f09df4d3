#!/usr/bin/env python3
"""Feed tunnelbench one bad input of every class we guard against and write the table of what it
said: suite/fuzz/BAD_INPUTS.md (class, command, exit status, first error line).

Every row is measured by running the binary; nothing is typed in. Run from the repository root
after `cargo build --release --workspace` (or pass --bin):

    python3 scripts/bad_inputs.py [--bin target/release/tunnelbench] [--out suite/fuzz/BAD_INPUTS.md]
"""
import argparse
import os
import platform
import struct
import subprocess
import sys
import tempfile

HEAD = "seed: 1\nmission_budget_s: 600\nstart: { position_m: [1, 0, 0], yaw_deg: 0 }\n"
TWO_NODES = (
    "tunnels:\n  nodes:\n    - { id: a, position_m: [0, 0, 0] }\n"
    "    - { id: b, position_m: [10, 0, 0] }\n  segments:\n"
)
SEG = "    - { from: a, to: b, section: { circle: { radius_m: 2.0 } } }\n"


def scenarios():
    """(class, file name, bytes) of bad scenario files."""
    good = HEAD + TWO_NODES + SEG
    return [
        ("not YAML", "syntax.yaml", (HEAD + "tunnels: [\n").encode()),
        ("unknown key (typo)", "typo.yaml", (HEAD + TWO_NODES + SEG + "  mesh_resolutoin_m: 0.1\n").encode()),
        ("wrong type", "type.yaml", (HEAD + TWO_NODES + "    - { from: a, to: b, section: { circle: { radius_m: big } } }\n").encode()),
        ("missing required field", "missing.yaml", ("seed: 1\nstart: { position_m: [1, 0, 0], yaw_deg: 0 }\n" + TWO_NODES + SEG).encode()),
        ("NaN as text", "nan.yaml", (HEAD + TWO_NODES + "    - { from: a, to: b, section: { circle: { radius_m: .nan } } }\n").encode()),
        ("infinity as text", "inf.yaml", good.replace("yaw_deg: 0", "yaw_deg: .inf").encode()),
        ("negative size", "negative.yaml", (HEAD + TWO_NODES + "    - { from: a, to: b, section: { circle: { radius_m: -2 } } }\n").encode()),
        ("zero budget", "zero-budget.yaml", good.replace("mission_budget_s: 600", "mission_budget_s: 0").encode()),
        ("budget over a day", "long-budget.yaml", good.replace("mission_budget_s: 600", "mission_budget_s: 1e9").encode()),
        ("resolution out of range", "resolution.yaml", (HEAD + "tunnels:\n  mesh_resolution_m: 0.001\n" + TWO_NODES[len("tunnels:\n"):] + SEG).encode()),
        ("duplicate key", "dup-key.yaml", (HEAD + "seed: 2\n" + TWO_NODES + SEG).encode()),
        ("duplicate node id", "dup-node.yaml", (HEAD + TWO_NODES.replace("id: b", "id: a") + SEG).encode()),
        ("segment to a missing node", "missing-node.yaml", (HEAD + TWO_NODES + "    - { from: a, to: c, section: { circle: { radius_m: 2.0 } } }\n").encode()),
        ("segment too steep", "steep.yaml", (HEAD + TWO_NODES.replace("[10, 0, 0]", "[1, 0, 9]") + SEG).encode()),
        ("10 km tunnel at 2 cm (memory)", "huge-mesh.yaml", (HEAD + "tunnels:\n  mesh_resolution_m: 0.02\n" + TWO_NODES[len("tunnels:\n"):].replace("[10, 0, 0]", "[10000, 0, 0]") + SEG).encode()),
        ("5 km x 5 km bounding box (memory)", "huge-grid.yaml", (HEAD + "tunnels:\n  mesh_resolution_m: 0.5\n" + TWO_NODES[len("tunnels:\n"):].replace("[10, 0, 0]", "[5000, 5000, 0]") + SEG).encode()),
        ("file over 4 MiB", "big.yaml", (good + "#" + "x" * (5 << 20) + "\n").encode()),
        ("not UTF-8", "latin1.yaml", (HEAD + "name: galer\xeda\n" + TWO_NODES + SEG).encode("latin-1")),
        ("UTF-16", "utf16.yaml", b"\xff\xfe" + good.encode("utf-16-le")),
        ("deep nesting", "deep.yaml", (HEAD + TWO_NODES + "    - " + "[" * 100000 + "]" * 100000 + "\n").encode()),
        ("alias bomb (9^12 nodes in segments)", "bomb.yaml", (HEAD + TWO_NODES + "    - " + bomb(11) + "\n").encode()),
        ("no world", "no-world.yaml", HEAD.encode()),
    ]


def bomb(levels):
    """Nested flow lists where each level repeats the previous one nine times by alias."""
    text = "&l0 [1, 1, 1, 1, 1, 1, 1, 1, 1]"
    for k in range(1, levels + 1):
        text = f"&l{k} [{text}, " + ", ".join([f"*l{k-1}"] * 8) + "]"
    return text


def binary_stl(triangles, declared=None):
    b = b"\0" * 80 + struct.pack("<I", len(triangles) if declared is None else declared)
    for t in triangles:
        b += b"\0" * 12 + b"".join(struct.pack("<3f", *p) for p in t) + b"\0\0"
    return b


CUBE_OBJ = (
    "v 0 0 0\nv 4 0 0\nv 0 3 0\nv 4 3 0\nv 0 0 2\nv 4 0 2\nv 0 3 2\nv 4 3 2\n"
    "f 1 3 2\nf 2 3 4\nf 5 6 7\nf 6 8 7\nf 1 2 5\nf 2 6 5\nf 3 7 4\nf 4 7 8\nf 1 5 3\nf 3 5 7\nf 2 4 6\nf 4 8 6\n"
)


def meshes():
    """(class, mesh file name, bytes or None for missing) of bad mesh files."""
    return [
        ("mesh file missing", "missing.obj", None),
        ("unknown extension", "cube.dae", CUBE_OBJ.encode()),
        ("empty file", "empty.stl", b""),
        ("truncated binary STL", "truncated.stl", binary_stl([[(0, 0, 0), (1, 0, 0), (0, 1, 0)]] * 12)[:300]),
        ("STL declaring 4e9 facets", "count.stl", binary_stl([[(0, 0, 0), (1, 0, 0), (0, 1, 0)]], declared=0xFFFFFFFF)),
        ("OBJ face past the vertices", "index.obj", CUBE_OBJ.replace("f 4 8 6", "f 4 8 99").encode()),
        ("OBJ NaN vertex", "nan.obj", CUBE_OBJ.replace("v 4 3 2", "v nan 3 2").encode()),
        ("PLY declaring 1e9 vertices", "count.ply", b"ply\nformat ascii 1.0\nelement vertex 1000000000\nproperty float x\nproperty float y\nproperty float z\nend_header\n0 0 0\n"),
        ("PLY element without properties", "noprops.ply", b"ply\nformat binary_little_endian 1.0\nelement vertex 3\nproperty float x\nproperty float y\nproperty float z\nelement face 4294967295\nend_header\n"),
        ("open surface (a face missing)", "open.obj", CUBE_OBJ.replace("f 4 8 6\n", "").encode()),
    ]


def run(cmd):
    p = subprocess.run(cmd, capture_output=True, text=True, errors="replace", timeout=600)
    text = (p.stderr.strip() or p.stdout.strip()).splitlines()
    line = next((l for l in text if l.strip()), "")
    if len(line) > 220:
        line = line[:220] + "…"
    return p.returncode, line


def row(cls, cmd, shown):
    code, line = run(cmd)
    return f"| {cls} | `{shown}` | {code} | {line.replace('|', '/')} |"


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--bin", default="target/release/tunnelbench")
    ap.add_argument("--examples", default="target/release/examples/corrupt_models",
                    help="the corrupt_models example binary of lbplanner")
    ap.add_argument("--out", default="suite/fuzz/BAD_INPUTS.md")
    a = ap.parse_args()
    tb = a.bin
    commit = subprocess.run(["git", "rev-parse", "--short", "HEAD"], capture_output=True, text=True).stdout.strip()
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        rows.append("\n## Scenario files (`tunnelbench validate FILE`)\n")
        rows.append("| class | file | exit | first line |\n|---|---|---|---|")
        for cls, name, data in scenarios():
            path = os.path.join(tmp, name)
            with open(path, "wb") as f:
                f.write(data)
            rows.append(row(cls, [tb, "validate", path], name))
        rows.append(row("file missing", [tb, "validate", os.path.join(tmp, "nowhere.yaml")], "nowhere.yaml"))

        rows.append("\n## Mesh files (a scenario with `mesh: { file: NAME }`, `tunnelbench validate`)\n")
        rows.append("| class | mesh file | exit | first line |\n|---|---|---|---|")
        for cls, name, data in meshes():
            if data is not None:
                with open(os.path.join(tmp, name), "wb") as f:
                    f.write(data)
            scen = os.path.join(tmp, f"mesh-{name}.yaml")
            with open(scen, "w") as f:
                f.write(HEAD + f"mesh: {{ file: {name} }}\n")
            rows.append(row(cls, [tb, "validate", scen], name))

        rows.append("\n## Policy models (`tunnelbench run --planner lb --model FILE`)\n")
        rows.append("| class | model | exit | first line |\n|---|---|---|---|")
        mdir = os.path.join(tmp, "models")
        subprocess.run([a.examples, mdir], check=True, capture_output=True)
        t = "scenarios/eval/t-junction.yaml"
        for cls, name in [
            ("not ONNX", "junk.onnx"),
            ("truncated", "truncated.onnx"),
            ("a byte of the graph flipped", "flipped-structure.onnx"),
            ("input renamed", "renamed-input.onnx"),
            ("input of the wrong shape", "wrong-shape.onnx"),
            ("a NaN weight", "nan-weights.onnx"),
            ("a weight byte flipped (card beside it)", "lbplanner.onnx"),
            ("file missing", "missing.onnx"),
        ]:
            rows.append(row(cls, [tb, "run", "--scenario", t, "--planner", "lb", "--model",
                                  os.path.join(mdir, name), "--budget-s", "1", "--quiet",
                                  "--out", os.path.join(tmp, "out")], name))

        rows.append("\n## Command-line flags\n")
        rows.append("| class | flags | exit | first line |\n|---|---|---|---|")
        flags = [
            ("negative budget", ["run", "--scenario", t, "--budget-s", "-1"]),
            ("NaN budget", ["run", "--scenario", t, "--budget-s", "nan"]),
            ("unknown compute charge", ["run", "--scenario", t, "--compute-charge", "fast"]),
            ("unknown planner", ["run", "--scenario", t, "--planner", "astar"]),
            ("seed not a number", ["run", "--scenario", t, "--seed", "one"]),
            ("backend neither tract nor a library", ["run", "--scenario", t, "--planner", "lb", "--backend", "onnxrt"]),
            ("backend without lb", ["run", "--scenario", t, "--planner", "gap", "--backend", "tract2"]),
            ("seed range backwards", ["sweep", t, "--seeds", "5-1"]),
            ("shard past its count", ["reproduce", "--shard", "3/2"]),
            ("zero jobs", ["reproduce", "--jobs", "0", "--out", os.path.join(tmp, "r0")]),
            ("unknown world", ["reproduce", "--worlds", "moon", "--out", os.path.join(tmp, "r1")]),
            ("training config missing", ["train", "--config", os.path.join(tmp, "none.yaml")]),
            ("gate on a folder without results", ["gate", tmp]),
        ]
        for cls, args in flags:
            shown = " ".join(x if not x.startswith(tmp) else "…" for x in args)
            rows.append(row(cls, [tb] + args, shown))
        # Temporary paths change from run to run: show the files by name.
        rows = [r.replace(tmp + "/", "") for r in rows]
    head = (
        "# Bad inputs and what tunnelbench says\n\n"
        "Written by `python3 scripts/bad_inputs.py`, which runs the binary on one input of each class; "
        f"nothing here is typed in. Commit `{commit}`, binary `{tb}`, {platform.system()} {platform.machine()}.\n"
        "Exit status 2 is bad input (the message names the file, and the line, column and field where "
        "there are any); 1 is a failure while running. The fuzzers' figures are in "
        "[README.md](README.md).\n"
    )
    text = head + "\n".join(rows) + "\n"
    tmp_out = a.out + ".part"
    with open(tmp_out, "w") as f:
        f.write(text)
    os.replace(tmp_out, a.out)
    print(f"wrote {a.out} ({sum(1 for r in rows if r.startswith('| ') and not r.startswith('| class'))} rows)")


if __name__ == "__main__":
    sys.exit(main())
