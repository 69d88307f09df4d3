//! End-to-end tests of the `tunnelbench` binary: real short episodes, the files they write,
//! and exit status 2 with a located message for each class of bad input.
#![allow(clippy::unwrap_used, missing_docs)]

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

fn bin() -> Command {
    Command::new(env!("CARGO_BIN_EXE_tunnelbench"))
}

fn repo() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..")
}

fn t_world() -> PathBuf {
    repo().join("scenarios/eval/t-junction.yaml")
}

fn run_ok(args: &[&str]) -> Output {
    let out = bin().args(args).output().unwrap();
    assert!(
        out.status.success(),
        "tunnelbench {args:?} failed: {}\n{}",
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    );
    out
}

fn episode(dir: &Path) -> serde_json::Value {
    serde_json::from_slice(&std::fs::read(dir.join("episode.json")).unwrap()).unwrap()
}

#[test]
fn gap_in_the_t_world_explores_without_collision_and_logs() {
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("run");
    let mcap_path = tmp.path().join("run.mcap");
    let t = t_world();
    let o = run_ok(&[
        "run",
        "--scenario",
        t.to_str().unwrap(),
        "--planner",
        "gap",
        "--seed",
        "1",
        "--budget-s",
        "60",
        "--quiet",
        "--out",
        out.to_str().unwrap(),
        "--record",
        mcap_path.to_str().unwrap(),
    ]);
    let line = String::from_utf8_lossy(&o.stdout);
    assert!(line.contains("t-junction gap seed 1"), "summary: {line}");
    assert!(
        line.contains("wall time") && line.contains("by stage: sensing"),
        "summary: {line}"
    );
    let e = episode(&out);
    for key in [
        "scenario",
        "planner",
        "seed",
        "mission_time_s",
        "explored_volume_m3",
        "coverage_fraction",
        "exploration_rate_m3_s",
        "exploration_rate_flight_m3_s",
        "paths_planned",
        "compute_time_s",
        "collisions",
        "termination",
        "trajectory_hash",
        "iterations",
        "volume_series",
    ] {
        assert!(e.get(key).is_some(), "episode.json lacks `{key}`");
    }
    for key in ["median", "mean", "p95"] {
        assert!(e["compute_time_s"][key].is_f64(), "compute_time_s.{key}");
    }
    for key in [
        "sensing_s",
        "coverage_s",
        "mapping_s",
        "planning_s",
        "tracking_s",
        "physics_s",
        "logging_s",
        "other_s",
        "coverage_background_s",
    ] {
        assert!(e["wall_by_stage_s"][key].is_f64(), "wall_by_stage_s.{key}");
    }
    assert_eq!(
        e["collisions"], 0,
        "termination {}",
        e["termination_detail"]
    );
    assert_eq!(e["seed"], 1);
    assert!(e["paths_planned"].as_u64().unwrap() >= 5);
    assert_eq!(
        e["iterations"].as_array().unwrap().len() as u64,
        e["paths_planned"].as_u64().unwrap() + u64::from(e["termination"] != "budget")
    );
    // Explored volume grows over the mission.
    let series = e["volume_series"].as_array().unwrap();
    let first = series.first().unwrap()["explored_volume_m3"]
        .as_f64()
        .unwrap();
    let last = series.last().unwrap()["explored_volume_m3"]
        .as_f64()
        .unwrap();
    assert!(
        last > first * 1.2 && first > 0.0,
        "volume {first} -> {last}"
    );
    assert!(
        series
            .windows(2)
            .all(|w| w[1]["explored_volume_m3"].as_f64() >= w[0]["explored_volume_m3"].as_f64())
    );
    assert!(e["config"]["lidar"]["channels"] == 16);
    // The commit is the one the binary was built from (recorded by build.rs), not read at
    // run time from whatever the checkout holds.
    assert_eq!(e["provenance"]["commit"], env!("TUNNELBENCH_COMMIT"));
    assert_eq!(e["provenance"]["build"], env!("TUNNELBENCH_BUILD"));
    assert!(
        e["provenance"]["started_utc"]
            .as_str()
            .unwrap()
            .ends_with('Z')
    );

    // The MCAP log reads back with the mcap crate, with every topic present.
    let bytes = std::fs::read(&mcap_path).unwrap();
    let mut topics = std::collections::BTreeMap::<String, usize>::new();
    for m in mcap::MessageStream::new(&bytes).unwrap() {
        let m = m.unwrap();
        *topics.entry(m.channel.topic.clone()).or_default() += 1;
        let schema = m.channel.schema.as_ref().unwrap();
        assert!(
            schema.name.starts_with("foxglove."),
            "schema {}",
            schema.name
        );
        // The Foxglove SDK's typed schemas: protobuf messages with their descriptors.
        assert_eq!(m.channel.message_encoding, "protobuf");
        assert_eq!(schema.encoding, "protobuf");
        assert!(!schema.data.is_empty() && !m.data.is_empty());
    }
    for topic in [
        "/robot/pose",
        "/lidar/points",
        "/planner/path",
        "/world/mesh",
    ] {
        assert!(
            topics.get(topic).copied().unwrap_or(0) > 0,
            "no messages on {topic}: {topics:?}"
        );
    }
    assert!(topics["/lidar/points"] >= 100, "{topics:?}");

    // The run's trajectory drawn over its world; a run of another world is refused.
    let png = tmp.path().join("t.png");
    let o = out.to_str().unwrap();
    run_ok(&[
        "render",
        t.to_str().unwrap(),
        "-o",
        png.to_str().unwrap(),
        "--trajectory",
        o,
    ]);
    assert!(std::fs::read(&png).unwrap().starts_with(b"\x89PNG"));
    let square = repo().join("scenarios/eval/square-circuit.yaml");
    fails_with_2(
        &["render", square.to_str().unwrap(), "--trajectory", o],
        &["episode.json", "a run in world `t-junction`"],
    );
    // An edited copy of the same world (same name, another file) is refused too.
    let edited = tmp.path().join("t-junction.yaml");
    let text = std::fs::read_to_string(&t).unwrap();
    std::fs::write(&edited, format!("{text}\n# edited\n")).unwrap();
    fails_with_2(
        &["render", edited.to_str().unwrap(), "--trajectory", o],
        &["episode.json", "another version of world `t-junction`"],
    );
}

#[test]
fn same_seed_gives_the_same_trajectory() {
    let tmp = tempfile::tempdir().unwrap();
    let t = t_world();
    let mut hashes = Vec::new();
    for k in 0..2 {
        let out = tmp.path().join(format!("r{k}"));
        run_ok(&[
            "run",
            "--scenario",
            t.to_str().unwrap(),
            "--seed",
            "1",
            "--budget-s",
            "30",
            "--compute-charge",
            "none",
            "--quiet",
            "--out",
            out.to_str().unwrap(),
        ]);
        let e = episode(&out);
        hashes.push((
            e["trajectory_hash"].as_str().unwrap().to_string(),
            e["explored_volume_m3"].as_f64().unwrap(),
        ));
    }
    assert_eq!(hashes[0], hashes[1]);
}

fn fails_with_2(args: &[&str], expect: &[&str]) {
    let out = bin().args(args).output().unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "args {args:?}: {stderr}");
    for e in expect {
        assert!(stderr.contains(e), "stderr lacks `{e}`: {stderr}");
    }
    assert!(!stderr.contains("panicked"), "{stderr}");
}

fn scenario_file(dir: &Path, name: &str, text: &str) -> PathBuf {
    let p = dir.join(name);
    std::fs::write(&p, text).unwrap();
    p
}

const GOOD: &str = "seed: 1
mission_budget_s: 100
start: { position_m: [2, 0, 0], yaw_deg: 0 }
tunnels:
  nodes:
    - { id: a, position_m: [0, 0, 0] }
    - { id: b, position_m: [20, 0, 0] }
  segments:
    - { from: a, to: b, section: { circle: { radius_m: 2.0 } } }
";

#[test]
fn bad_input_exits_with_status_2_and_a_location() {
    let tmp = tempfile::tempdir().unwrap();
    let d = tmp.path();
    let good = scenario_file(d, "good.yaml", GOOD);
    run_ok(&["validate", good.to_str().unwrap()]);

    let unknown = scenario_file(
        d,
        "unknown.yaml",
        &GOOD.replace("seed: 1", "seed: 1\nsede: 2"),
    );
    fails_with_2(
        &["validate", unknown.to_str().unwrap()],
        &["unknown.yaml:2:", "sede"],
    );

    let wrong_type = scenario_file(
        d,
        "type.yaml",
        &GOOD.replace("mission_budget_s: 100", "mission_budget_s: long"),
    );
    fails_with_2(
        &["validate", wrong_type.to_str().unwrap()],
        &["type.yaml:2:"],
    );

    let negative = scenario_file(
        d,
        "neg.yaml",
        &GOOD.replace("radius_m: 2.0", "radius_m: -2.0"),
    );
    fails_with_2(
        &["validate", negative.to_str().unwrap()],
        &["neg.yaml:9:", "radius_m"],
    );

    let missing = scenario_file(d, "missing.yaml", &GOOD.replace("to: b", "to: c"));
    fails_with_2(
        &["validate", missing.to_str().unwrap()],
        &["missing.yaml:9:", "to"],
    );

    let outside = scenario_file(
        d,
        "outside.yaml",
        &GOOD.replace("[2, 0, 0], yaw", "[2, 5, 0], yaw"),
    );
    fails_with_2(
        &["validate", outside.to_str().unwrap()],
        &["outside.yaml:3:", "outside the tunnels"],
    );

    let touching = scenario_file(
        d,
        "touch.yaml",
        &GOOD.replace("[2, 0, 0], yaw", "[2, 0, 1.6], yaw"),
    );
    fails_with_2(
        &["validate", touching.to_str().unwrap()],
        &["touch.yaml:3:", "touches a wall"],
    );

    let no_mesh = scenario_file(
        d,
        "nomesh.yaml",
        "seed: 1\nmission_budget_s: 10\nstart: { position_m: [0, 0, 0], yaw_deg: 0 }\nmesh: { file: nothere.obj }\n",
    );
    fails_with_2(&["validate", no_mesh.to_str().unwrap()], &["nothere.obj"]);

    fails_with_2(
        &["validate", d.join("absent.yaml").to_str().unwrap()],
        &["absent.yaml"],
    );
    fails_with_2(
        &["run", "--scenario", good.to_str().unwrap(), "--budget-s=-1"],
        &["budget"],
    );
    let bad_cfg = scenario_file(d, "gb.yaml", "bogus_field: 1\n");
    let g = good.to_str().unwrap();
    fails_with_2(
        &[
            "run",
            "--scenario",
            g,
            "--planner",
            "gb",
            "--planner-config",
            bad_cfg.to_str().unwrap(),
        ],
        &["gb.yaml", "bogus_field"],
    );
    let neg_cfg = scenario_file(d, "neg.gb.yaml", "gain_range_m: -1.0\n");
    fails_with_2(
        &[
            "run",
            "--scenario",
            g,
            "--planner",
            "gb",
            "--planner-config",
            neg_cfg.to_str().unwrap(),
        ],
        &["gain_range_m"],
    );
    fails_with_2(
        &[
            "run",
            "--scenario",
            g,
            "--planner-config",
            d.join("none.yaml").to_str().unwrap(),
        ],
        &["none.yaml"],
    );
}

#[test]
fn every_shipped_world_validates_and_renders() {
    let mut files: Vec<PathBuf> = ["eval", "train"]
        .iter()
        .flat_map(|d| std::fs::read_dir(repo().join("scenarios").join(d)).unwrap())
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|e| e == "yaml"))
        .collect();
    files.sort();
    assert_eq!(files.len(), 17, "{files:?}");
    let mut args = vec!["validate".to_string()];
    args.extend(files.iter().map(|f| f.display().to_string()));
    run_ok(&args.iter().map(String::as_str).collect::<Vec<_>>());
    let tmp = tempfile::tempdir().unwrap();
    let png = tmp.path().join("t.png");
    run_ok(&[
        "render",
        t_world().to_str().unwrap(),
        "-o",
        png.to_str().unwrap(),
    ]);
    let bytes = std::fs::read(&png).unwrap();
    assert_eq!(&bytes[1..4], b"PNG");
}

#[test]
fn model_init_info_and_an_lb_run_end_to_end() {
    let tmp = tempfile::tempdir().unwrap();
    let model = tmp.path().join("init.onnx");
    let m = model.to_str().unwrap();
    run_ok(&["model", "init", "--seed", "5", "-o", m]);
    let info = run_ok(&["model", "info", m, "--json"]);
    let info: serde_json::Value = serde_json::from_slice(&info.stdout).unwrap();
    let weights = info["weights"].as_u64().unwrap();
    assert!((120_000..=200_000).contains(&weights), "{weights}");
    assert!(info["float_operations"].as_u64().unwrap() > 100_000);
    assert_eq!(info["contract"], "ok");
    assert_eq!(info["inputs"][0]["name"], "range_images");
    assert_eq!(
        info["inputs"][0]["shape"],
        serde_json::json!([1, 3, 16, 90])
    );
    let text = run_ok(&["model", "info", m]);
    let text = String::from_utf8_lossy(&text.stdout);
    assert!(
        text.contains("weights") && text.contains("float operations"),
        "{text}"
    );

    // Same seed, same bytes.
    let again = tmp.path().join("again.onnx");
    run_ok(&[
        "model",
        "init",
        "--seed",
        "5",
        "-o",
        again.to_str().unwrap(),
    ]);
    assert_eq!(
        std::fs::read(&model).unwrap(),
        std::fs::read(&again).unwrap()
    );

    let t = t_world();
    let mut hashes = Vec::new();
    for k in 0..2 {
        let out = tmp.path().join(format!("lb{k}"));
        run_ok(&[
            "run",
            "--scenario",
            t.to_str().unwrap(),
            "--planner",
            "lb",
            "--model",
            m,
            "--budget-s",
            "20",
            "--compute-charge",
            "none",
            "--quiet",
            "--out",
            out.to_str().unwrap(),
        ]);
        let e = episode(&out);
        assert_eq!(e["planner"], "lb");
        let iterations = e["iterations"].as_array().unwrap();
        assert!(!iterations.is_empty());
        assert_eq!(
            e["model_hash"].as_str().unwrap(),
            blake3::hash(&std::fs::read(&model).unwrap())
                .to_hex()
                .as_str()
        );
        hashes.push(e["trajectory_hash"].as_str().unwrap().to_string());
    }
    assert_eq!(hashes[0], hashes[1], "same model and seed, same trajectory");
}

/// The shipped policy is the file its model card names (same blake3), passes the policy
/// contract, and is what `run --planner lb` flies when no `--model` is given.
#[test]
fn the_shipped_model_matches_its_card_and_is_the_default() {
    let model = repo().join("models/lbplanner.onnx");
    let card = std::fs::read_to_string(repo().join("models/lbplanner.md")).unwrap();
    let hash = blake3::hash(&std::fs::read(&model).unwrap()).to_hex();
    assert!(
        card.contains(&format!("`models/lbplanner.onnx`, blake3 `{hash}`")),
        "models/lbplanner.md does not name the shipped model's hash {hash}"
    );
    let info = run_ok(&["model", "info", model.to_str().unwrap(), "--json"]);
    let info: serde_json::Value = serde_json::from_slice(&info.stdout).unwrap();
    assert_eq!(info["contract"], "ok");

    // `run --planner lb` without --model from `cwd`: the model_hash its result records.
    let tmp = tempfile::tempdir().unwrap();
    let flown_from = |cwd: &Path, scenario: &Path, out: &str| {
        let out = tmp.path().join(out);
        let run = bin()
            .current_dir(cwd)
            .args([
                "run",
                "--scenario",
                scenario.to_str().unwrap(),
                "--planner",
                "lb",
            ])
            .args([
                "--budget-s",
                "10",
                "--compute-charge",
                "none",
                "--quiet",
                "--out",
            ])
            .arg(&out)
            .output()
            .unwrap();
        assert!(
            run.status.success(),
            "{}",
            String::from_utf8_lossy(&run.stderr)
        );
        episode(&out)["model_hash"].as_str().unwrap().to_string()
    };
    // From the repository root, as the README does: the shipped one flies.
    let relative = Path::new("scenarios/eval/t-junction.yaml");
    assert_eq!(flown_from(&repo(), relative, "lb"), hash.as_str());
    // From a folder without models/: the repository the binary was built from supplies it.
    let elsewhere = tmp.path().join("elsewhere");
    std::fs::create_dir(&elsewhere).unwrap();
    assert_eq!(
        flown_from(&elsewhere, &t_world(), "lb-elsewhere"),
        hash.as_str()
    );
}

#[test]
fn bad_models_exit_with_2_and_say_what_is_wrong() {
    let tmp = tempfile::tempdir().unwrap();
    let junk = tmp.path().join("junk.onnx");
    std::fs::write(&junk, b"not a protobuf at all").unwrap();
    let j = junk.to_str().unwrap();
    fails_with_2(&["model", "info", j], &["junk.onnx"]);
    let t = t_world();
    let t = t.to_str().unwrap();
    fails_with_2(
        &["run", "--scenario", t, "--planner", "lb", "--model", j],
        &["junk.onnx", "not a usable ONNX model"],
    );
    let missing = tmp.path().join("missing.onnx");
    fails_with_2(
        &[
            "run",
            "--scenario",
            t,
            "--planner",
            "lb",
            "--model",
            missing.to_str().unwrap(),
        ],
        &["missing.onnx", "cannot read the model"],
    );
    // A backend that is neither `tract` nor a library file, and a backend without lb.
    fails_with_2(
        &[
            "run",
            "--scenario",
            t,
            "--planner",
            "lb",
            "--model",
            j,
            "--backend",
            "onnxrt",
        ],
        &[
            "--backend must be `tract` or the path of a libonnxruntime",
            "`onnxrt`",
        ],
    );
    fails_with_2(
        &[
            "run",
            "--scenario",
            t,
            "--planner",
            "gap",
            "--backend",
            "tract2",
        ],
        &["--backend is only used with --planner lb"],
    );
}

/// A straight tube (radius 2 m) with the robot stopped 1.15 m off its axis: the yawed body
/// box is clear of the wall (its corners reach 1.87 m), but every planning box touches the
/// occupied margin, the pose where mine seed 7 turned in place into the wall.
const STUCK: &str = "seed: 1
mission_budget_s: 12
start: { position_m: [6, 1.15, 2], yaw_deg: 0 }
tunnels:
  nodes:
    - { id: a, position_m: [0, 0, 2] }
    - { id: b, position_m: [30, 0, 2] }
  segments:
    - { from: a, to: b, section: { circle: { radius_m: 2.0 } } }
";

#[test]
fn gb_moves_out_of_the_wall_margin_before_it_plans() {
    let tmp = tempfile::tempdir().unwrap();
    let world = scenario_file(tmp.path(), "stuck.yaml", STUCK);
    let run = |name: &str, extra: &[&str]| {
        let out = tmp.path().join(name);
        let mut args = vec![
            "run",
            "--scenario",
            world.to_str().unwrap(),
            "--planner",
            "gb",
            "--compute-charge",
            "none",
            "--quiet",
            "--out",
            out.to_str().unwrap(),
        ];
        args.extend_from_slice(extra);
        run_ok(&args);
        episode(&out)
    };
    let e = run("recover", &[]);
    let its = e["iterations"].as_array().unwrap();
    let first = &its[0]["stats"];
    let moved = first["recovery_m"].as_f64().unwrap_or(0.0);
    assert!(moved > 0.0 && moved <= 0.8, "first round: {first}");
    let level = first["recovery_box_level"].as_f64().unwrap();
    assert!((0.0..=2.0).contains(&level), "{first}");
    // The move holds the yaw and heads away from the wall (towards the axis, -y).
    let start_y = its[0]["pose"]["position_m"][1].as_f64().unwrap();
    let next_y = its[1]["pose"]["position_m"][1].as_f64().unwrap();
    assert!(next_y < start_y - 0.1, "{start_y} -> {next_y}");
    // From there a local graph has a root.
    assert!(its[1]["stats"].get("recovery_m").is_none(), "{}", its[1]);
    assert!(
        its[1]["stats"]["graph_vertices"].as_f64().unwrap() > 10.0,
        "{}",
        its[1]
    );
    assert_eq!(e["collisions"], 0);
    assert!(its.iter().all(|i| i["error"].is_null()), "{its:?}");

    // Without the move no graph has a root there and no frontier has a start.
    let cfg = scenario_file(tmp.path(), "off.gb.yaml", "root_recovery_m: 0.0\n");
    let off = run("off", &["--planner-config", cfg.to_str().unwrap()]);
    assert_eq!(
        off["termination"], "planner_error",
        "{}",
        off["termination_detail"]
    );
}

/// A tiny `train` configuration in `dir`: one training world, short missions, 1 epoch and one
/// DAgger round of 1 epoch.
fn tiny_train_config(dir: &Path) -> PathBuf {
    let world = repo().join("scenarios/train/straight.yaml");
    let text = format!(
        "work_dir: {work}\nmodel: {model}\ncard: {card}\n\
         collect:\n  scenarios: [{world}]\n  seeds: [1]\n  budget_s: 30\n  jobs: 1\n\
         train:\n  epochs: 1\n  batch_size: 64\n\
         dagger:\n  rounds: 1\n  seeds: [1]\n  epochs_per_round: 1\n",
        work = dir.join("work").display(),
        model = dir.join("tiny.onnx").display(),
        card = dir.join("tiny.md").display(),
        world = world.display(),
    );
    let path = dir.join("tiny.train.yaml");
    std::fs::write(&path, text).unwrap();
    path
}

#[test]
fn train_end_to_end_exports_a_model_that_loads_and_flies() {
    let tmp = tempfile::tempdir().unwrap();
    let config = tiny_train_config(tmp.path());
    let o = run_ok(&["train", "--config", config.to_str().unwrap()]);
    let line = String::from_utf8_lossy(&o.stdout);
    assert!(line.contains("tiny.onnx"), "{line}");
    let model = tmp.path().join("tiny.onnx");
    // The card states the model's hash and the measured figures.
    let card = std::fs::read_to_string(tmp.path().join("tiny.md")).unwrap();
    let hash = blake3::hash(&std::fs::read(&model).unwrap())
        .to_hex()
        .to_string();
    assert!(card.contains(&hash), "card without the model hash:\n{card}");
    for needle in [
        "Top-1 octant agreement",
        "DAgger rounds",
        "| 1 |",
        "take-over",
    ] {
        assert!(card.contains(needle), "card without `{needle}`:\n{card}");
    }
    assert!(tmp.path().join("tiny-loss.png").is_file());
    let csv = std::fs::read_to_string(tmp.path().join("work/loss.csv")).unwrap();
    assert_eq!(csv.lines().count(), 3, "{csv}");
    // The dataset files are real safetensors with our header.
    for f in ["expert.safetensors", "dagger-1.safetensors"] {
        let bytes = std::fs::read(tmp.path().join("work").join(f)).unwrap();
        let n = u64::from_le_bytes(bytes[..8].try_into().unwrap()) as usize;
        let header: serde_json::Value = serde_json::from_slice(&bytes[8..8 + n]).unwrap();
        assert!(header["images"]["shape"][1] == 3, "{f}: {header}");
        assert!(header["__metadata__"]["tunnelbench"].is_string());
    }
    // The exported policy passes the contract and flies.
    run_ok(&["model", "info", model.to_str().unwrap()]);
    let out = tmp.path().join("lb");
    let w = repo().join("scenarios/train/straight.yaml");
    run_ok(&[
        "run",
        "--scenario",
        w.to_str().unwrap(),
        "--planner",
        "lb",
        "--model",
        model.to_str().unwrap(),
        "--budget-s",
        "10",
        "--quiet",
        "--out",
        out.to_str().unwrap(),
    ]);
    let e = episode(&out);
    assert!(!e["iterations"].as_array().unwrap().is_empty(), "{e}");
    let model_hash = e["model_hash"].as_str().unwrap();
    assert_eq!(model_hash, hash);
    // Resuming a finished run redoes nothing and gives the same model.
    run_ok(&["train", "--config", config.to_str().unwrap(), "--resume"]);
    let again = blake3::hash(&std::fs::read(&model).unwrap())
        .to_hex()
        .to_string();
    assert_eq!(again, hash);
}

#[test]
fn a_corrupt_or_truncated_dataset_is_refused_with_2() {
    let tmp = tempfile::tempdir().unwrap();
    let config = tiny_train_config(tmp.path());
    let work = tmp.path().join("work");
    std::fs::create_dir_all(&work).unwrap();
    let data = work.join("expert.safetensors");
    std::fs::write(&data, b"\x10\0\0\0\0\0\0\0{\"x\": 1}").unwrap();
    fails_with_2(
        &["train", "--config", config.to_str().unwrap(), "--resume"],
        &["expert.safetensors", "not a valid tunnelbench dataset"],
    );
}

#[test]
fn gate_passes_its_own_baseline_and_fails_a_doctored_result() {
    let tmp = tempfile::tempdir().unwrap();
    let results = tmp.path().join("results");
    let t = t_world();
    run_ok(&[
        "sweep",
        t.to_str().unwrap(),
        "--planner",
        "gap",
        "--seeds",
        "1",
        "--budget-s",
        "20",
        "--compute-charge",
        "none",
        "--out",
        results.to_str().unwrap(),
    ]);
    let baseline = tmp.path().join("ci.yaml");
    let (r, b) = (results.to_str().unwrap(), baseline.to_str().unwrap());
    let o = run_ok(&["gate", r, "--baseline", b, "--update"]);
    assert!(String::from_utf8_lossy(&o.stdout).contains("written (1 runs)"));
    let o = run_ok(&["gate", r, "--baseline", b]);
    assert!(String::from_utf8_lossy(&o.stdout).contains("all 4 checks pass"));

    let file = results.join("t-junction-seed1/episode.json");
    let good = std::fs::read_to_string(&file).unwrap();
    let doctor = |edit: &dyn Fn(&mut serde_json::Value)| {
        let mut v: serde_json::Value = serde_json::from_str(&good).unwrap();
        edit(&mut v);
        std::fs::write(&file, serde_json::to_vec(&v).unwrap()).unwrap();
        let out = bin().args(["gate", r, "--baseline", b]).output().unwrap();
        assert_eq!(out.status.code(), Some(1));
        String::from_utf8_lossy(&out.stdout).to_string()
    };
    let table = doctor(&|v| v["collisions"] = 1.into());
    assert!(
        table.contains("| collisions | 0 | 1 | 0 | FAIL |"),
        "{table}"
    );
    let table = doctor(&|v| {
        let e = v["exploration_rate_flight_m3_s"].as_f64().unwrap();
        v["exploration_rate_flight_m3_s"] = (0.8 * e).into();
    });
    assert!(table.contains("e_r flight [m³/s]"), "{table}");
    assert_eq!(table.matches("FAIL").count(), 1, "{table}");

    // The same result twice, or a baseline that is not one, is bad input.
    std::fs::write(&file, &good).unwrap();
    fails_with_2(
        &["gate", r, file.to_str().unwrap(), "--baseline", b],
        &["both t-junction gap seed 1"],
    );
    std::fs::write(&baseline, "runs: 7\n").unwrap();
    fails_with_2(&["gate", r, "--baseline", b], &["ci.yaml"]);
}

/// A flipped byte in a model's weights still loads (a different policy): the card beside the
/// model records its blake3, so the run is refused rather than flying it silently.
#[test]
fn a_model_that_is_not_its_cards_is_refused_with_2() {
    let tmp = tempfile::tempdir().unwrap();
    let model = tmp.path().join("lbplanner.onnx");
    let mut bytes = std::fs::read(repo().join("models/lbplanner.onnx")).unwrap();
    std::fs::copy(
        repo().join("models/lbplanner.md"),
        tmp.path().join("lbplanner.md"),
    )
    .unwrap();
    let at = bytes.len() - 1000; // inside the weights
    bytes[at] ^= 0x01;
    std::fs::write(&model, &bytes).unwrap();
    let t = t_world();
    fails_with_2(
        &[
            "run",
            "--scenario",
            t.to_str().unwrap(),
            "--planner",
            "lb",
            "--model",
            model.to_str().unwrap(),
        ],
        &[
            "lbplanner.onnx",
            "is not the model its card",
            "lbplanner.md",
        ],
    );
}
