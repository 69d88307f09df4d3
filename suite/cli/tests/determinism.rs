//! Determinism everywhere: with `--compute-charge none`, every planner gives the same
//! trajectory hash for the same seed across runs, with one or two threads, and with the MCAP
//! recording on or off (recording and thread count must never change what is flown).
#![allow(clippy::unwrap_used, missing_docs)]

use std::path::{Path, PathBuf};
use std::process::Command;

fn repo() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..")
}

/// One short `run` in the T world; returns (trajectory hash, explored volume, paths planned).
fn fly(dir: &Path, planner: &str, seed: u64, threads: usize, record: bool) -> (String, f64, u64) {
    let out = dir.join(format!("{planner}-s{seed}-t{threads}-r{record}"));
    let mut cmd = Command::new(env!("CARGO_BIN_EXE_tunnelbench"));
    cmd.env("RAYON_NUM_THREADS", threads.to_string())
        .arg("run")
        .arg("--scenario")
        .arg(repo().join("scenarios/eval/t-junction.yaml"))
        .args(["--planner", planner, "--seed", &seed.to_string()])
        .args(["--budget-s", "25", "--compute-charge", "none", "--quiet"])
        .arg("--out")
        .arg(&out);
    if record {
        cmd.arg("--record").arg(out.with_extension("mcap"));
    }
    let o = cmd.output().unwrap();
    assert!(
        o.status.success(),
        "{planner}: {}",
        String::from_utf8_lossy(&o.stderr)
    );
    let e: serde_json::Value =
        serde_json::from_slice(&std::fs::read(out.join("episode.json")).unwrap()).unwrap();
    (
        e["trajectory_hash"].as_str().unwrap().to_string(),
        e["explored_volume_m3"].as_f64().unwrap(),
        e["paths_planned"].as_u64().unwrap(),
    )
}

fn same_everywhere(planner: &str) -> (String, f64, u64) {
    let tmp = tempfile::tempdir().unwrap();
    let base = fly(tmp.path(), planner, 1, 2, false);
    assert!(base.2 > 0, "{planner} planned no path");
    assert_eq!(
        fly(tmp.path(), planner, 1, 2, true),
        base,
        "{planner}: recording on"
    );
    assert_eq!(
        fly(tmp.path(), planner, 1, 1, false),
        base,
        "{planner}: one thread"
    );
    base
}

#[test]
fn gap_is_deterministic_across_runs_threads_and_recording() {
    same_everywhere("gap");
}

#[test]
fn gb_is_deterministic_across_runs_threads_and_recording() {
    let base = same_everywhere("gb");
    // The hash does see the seed: GB samples its graph from it.
    let tmp = tempfile::tempdir().unwrap();
    assert_ne!(fly(tmp.path(), "gb", 2, 2, false).0, base.0);
}

#[test]
fn lb_is_deterministic_across_runs_threads_and_recording() {
    same_everywhere("lb");
}
