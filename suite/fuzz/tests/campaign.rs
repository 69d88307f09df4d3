//! The CI slice of the fuzzing campaigns (fixed seed, a few thousand inputs each), and proof
//! that the supervisor catches each kind of failure it exists for, with a file that replays it.

#![allow(clippy::unwrap_used)] // tests may unwrap

use std::path::{Path, PathBuf};
use std::process::Command;

fn corpus() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../../scenarios")
}

fn fuzz(args: &[&str], out: &Path) -> (i32, String) {
    let o = Command::new(env!("CARGO_BIN_EXE_tunnelbench-fuzz"))
        .arg("run")
        .args(args)
        .arg("--corpus")
        .arg(corpus())
        .arg("--out")
        .arg(out)
        .output()
        .unwrap();
    let text = String::from_utf8_lossy(&o.stdout).into_owned();
    (o.status.code().unwrap_or(-1), text)
}

#[test]
fn scenario_slice_has_no_panic_hang_or_unlocated_error() {
    let dir = tempfile::tempdir().unwrap();
    let (code, report) = fuzz(
        &["--target", "scenario", "--inputs", "3000", "--seed", "7"],
        dir.path(),
    );
    assert_eq!(code, 0, "{report}");
    assert!(
        report.contains("3000 inputs") && report.contains(" 0 failures"),
        "{report}"
    );
    // The slice reaches both sides: valid documents and refused ones.
    assert!(
        !report.contains(": 0 accepted") && !report.contains(", 0 refused"),
        "{report}"
    );
}

#[test]
fn mesh_slice_has_no_panic_hang_or_silent_garbage() {
    let dir = tempfile::tempdir().unwrap();
    let (code, report) = fuzz(
        &["--target", "mesh", "--inputs", "5000", "--seed", "7"],
        dir.path(),
    );
    assert_eq!(code, 0, "{report}");
    assert!(
        report.contains("5000 inputs") && report.contains(" 0 failures"),
        "{report}"
    );
}

/// Each failure kind injected at input 5 of 12: the campaign fails, names it, saves input 5
/// with a replay note, and still runs the other 11 inputs.
#[test]
fn the_supervisor_catches_panics_hangs_allocations_and_stack_overflows() {
    for (kind, says) in [
        ("panic", "panic: injected panic"),
        ("hang", "hang: no verdict within 500 ms"),
        ("alloc", "allocation over the bound"),
        ("stack", "stack overflow"),
    ] {
        let dir = tempfile::tempdir().unwrap();
        let inject = format!("{kind}@5");
        let (code, report) = fuzz(
            &[
                "--target",
                "mesh",
                "--inputs",
                "12",
                "--time-limit-ms",
                "500",
                "--inject",
                &inject,
            ],
            dir.path(),
        );
        assert_eq!(code, 1, "{kind}: {report}");
        assert!(
            report.contains("12 inputs") && report.contains("1 failures"),
            "{kind}: {report}"
        );
        assert!(
            report.contains(&format!("FAILED input 5: {says}")),
            "{kind}: {report}"
        );
        let saved = std::fs::read_dir(dir.path()).unwrap().count();
        assert_eq!(saved, 2, "{kind}: the input and its note");
        let note = std::fs::read_to_string(dir.path().join("mesh-seed1-input5.txt")).unwrap();
        assert!(
            note.contains("replay: tunnelbench-fuzz replay --target mesh"),
            "{note}"
        );
    }
}

#[test]
fn inputs_are_made_from_seed_and_index_alone() {
    let a = fuzz::mesh::input(&mut fuzz::input_rng(3, 41));
    let b = fuzz::mesh::input(&mut fuzz::input_rng(3, 41));
    let c = fuzz::mesh::input(&mut fuzz::input_rng(3, 42));
    assert_eq!(a.bytes, b.bytes);
    assert_ne!(a.bytes, c.bytes);
    let corpus = fuzz::yaml::Corpus::from_dir(&corpus()).unwrap();
    let x = fuzz::yaml::input(&corpus, &mut fuzz::input_rng(3, 41));
    let y = fuzz::yaml::input(&corpus, &mut fuzz::input_rng(3, 41));
    assert_eq!(x.bytes, y.bytes);
    assert!(x.bytes.len() <= fuzz::yaml::MAX_INPUT_BYTES);
}
