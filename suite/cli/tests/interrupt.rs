//! Interrupted work: `run` killed with SIGKILL at any moment leaves a whole `episode.json` or
//! none, and an MCAP file that is finished or clearly partial (`.mcap.part`); SIGINT ends the
//! episode as `interrupted` and writes a whole result and a finished log.
#![allow(clippy::unwrap_used, missing_docs)]

use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

fn repo() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..")
}

/// `run` of gap in the T world for 600 s of mission (minutes of wall time), logging to MCAP.
fn start(dir: &Path) -> Child {
    Command::new(env!("CARGO_BIN_EXE_tunnelbench"))
        .arg("run")
        .arg("--scenario")
        .arg(repo().join("scenarios/eval/t-junction.yaml"))
        .args([
            "--planner",
            "gap",
            "--seed",
            "1",
            "--budget-s",
            "600",
            "--quiet",
        ])
        .arg("--out")
        .arg(dir.join("run"))
        .arg("--record")
        .arg(dir.join("run.mcap"))
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap()
}

/// Wait until the episode is flying (its MCAP part file exists), then `extra` more.
fn wait_flying(dir: &Path, child: &mut Child, extra: Duration) {
    let t = Instant::now();
    while !dir.join("run.mcap.part").exists() {
        assert!(
            child.try_wait().unwrap().is_none(),
            "run ended before flying"
        );
        assert!(
            t.elapsed() < Duration::from_secs(120),
            "run never started flying"
        );
        std::thread::sleep(Duration::from_millis(20));
    }
    std::thread::sleep(extra);
}

fn signal(child: &Child, sig: &str) {
    let ok = Command::new("kill")
        .args([sig, &child.id().to_string()])
        .status()
        .unwrap();
    assert!(ok.success());
}

#[test]
fn sigkill_mid_episode_leaves_no_partial_result() {
    for wait_ms in [0, 700, 2500] {
        let tmp = tempfile::tempdir().unwrap();
        let mut child = start(tmp.path());
        wait_flying(tmp.path(), &mut child, Duration::from_millis(wait_ms));
        signal(&child, "-KILL");
        let status = child.wait().unwrap();
        assert!(!status.success());
        let episode = tmp.path().join("run/episode.json");
        // A 600 s mission takes minutes: killed within 2.5 s of flying, it has no result.
        assert!(
            !episode.exists(),
            "killed after {wait_ms} ms: no result expected yet"
        );
        // The log is only ever partial under its .part name; no finished-looking file.
        assert!(!tmp.path().join("run.mcap").exists());
        assert!(tmp.path().join("run.mcap.part").exists());
        // No stray temporary result files either.
        if let Ok(entries) = std::fs::read_dir(tmp.path().join("run")) {
            let names: Vec<_> = entries.map(|e| e.unwrap().file_name()).collect();
            assert!(names.is_empty(), "left behind: {names:?}");
        }
    }
}

#[test]
fn sigint_ends_the_episode_as_interrupted_with_a_whole_result() {
    let tmp = tempfile::tempdir().unwrap();
    let mut child = start(tmp.path());
    wait_flying(tmp.path(), &mut child, Duration::from_millis(1500));
    signal(&child, "-INT");
    let t = Instant::now();
    let out = loop {
        if let Some(s) = child.try_wait().unwrap() {
            break s;
        }
        assert!(
            t.elapsed() < Duration::from_secs(60),
            "SIGINT did not end the run"
        );
        std::thread::sleep(Duration::from_millis(20));
    };
    assert_eq!(out.code(), Some(130));
    let e: serde_json::Value =
        serde_json::from_slice(&std::fs::read(tmp.path().join("run/episode.json")).unwrap())
            .unwrap();
    assert_eq!(e["termination"], "interrupted");
    let mission = e["mission_time_s"].as_f64().unwrap();
    assert!(mission > 0.0 && mission < 600.0, "{mission}");
    assert!(e["explored_volume_m3"].as_f64().unwrap() > 0.0);
    // The log was finished and renamed into place.
    assert!(tmp.path().join("run.mcap").exists());
    assert!(!tmp.path().join("run.mcap.part").exists());
    // An interrupted run is not a result to gate.
    let gate = Command::new(env!("CARGO_BIN_EXE_tunnelbench"))
        .arg("gate")
        .arg(tmp.path().join("run"))
        .arg("--baseline")
        .arg(repo().join("baselines/ci.yaml"))
        .output()
        .unwrap();
    let said = String::from_utf8_lossy(&gate.stderr);
    assert_eq!(gate.status.code(), Some(2), "{said}");
    assert!(said.contains("an interrupted run"), "{said}");
}
