//! What CI checks of every shipped scenario (and of a contributed one): it validates, the
//! robot starts and flies 30 s with `gap` without a collision or a panic, and the committed
//! render of each evaluation world is what `tunnelbench render` draws today.
#![allow(clippy::unwrap_used, missing_docs)]

use std::path::{Path, PathBuf};
use std::process::Command;

fn repo() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..")
}

fn scenario_files() -> Vec<PathBuf> {
    let mut files: Vec<PathBuf> = std::fs::read_dir(repo().join("scenarios"))
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|d| d.is_dir())
        .flat_map(|d| std::fs::read_dir(d).unwrap())
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|e| e == "yaml"))
        .collect();
    files.sort();
    files
}

fn pixels(file: &Path) -> (u32, u32, Vec<u8>) {
    let decoder = png::Decoder::new(std::fs::File::open(file).unwrap());
    let mut reader = decoder.read_info().unwrap();
    let mut buf = vec![0; reader.output_buffer_size()];
    let info = reader.next_frame(&mut buf).unwrap();
    buf.truncate(info.buffer_size());
    (info.width, info.height, buf)
}

#[test]
fn every_scenario_flies_30_s_with_gap_from_its_start() {
    let files = scenario_files();
    assert!(files.len() >= 17, "{files:?}");
    let tmp = tempfile::tempdir().unwrap();
    let mut cmd = Command::new(env!("CARGO_BIN_EXE_tunnelbench"));
    cmd.args([
        "sweep",
        "--planner",
        "gap",
        "--seeds",
        "1",
        "--budget-s",
        "30",
        "--jobs",
        "2",
    ])
    .args(["--compute-charge", "none", "--out"])
    .arg(tmp.path())
    .args(&files);
    let out = cmd.output().unwrap();
    assert!(
        out.status.success(),
        "{}\n{}",
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    );
    let csv = std::fs::read_to_string(tmp.path().join("runs.csv")).unwrap();
    let rows: Vec<&str> = csv.lines().skip(1).collect();
    assert_eq!(rows.len(), files.len(), "{csv}");
    for row in rows {
        let cells: Vec<&str> = row.split(',').collect();
        assert_eq!(cells[10], "0", "a collision in 30 s of gap: {row}");
        assert!(
            matches!(cells[2], "budget" | "done" | "stall"),
            "ended otherwise: {row}"
        );
        let coverage: f64 = cells[4].parse().unwrap();
        assert!(coverage > 0.0, "saw nothing: {row}");
    }
}

#[test]
fn committed_renders_are_current() {
    let dir = repo().join("scenarios/eval/renders");
    let tmp = tempfile::tempdir().unwrap();
    let mut checked = 0;
    for file in scenario_files() {
        let stem = file.file_stem().unwrap().to_string_lossy().into_owned();
        let committed = dir.join(format!("{stem}.png"));
        if !committed.is_file() {
            continue;
        }
        let fresh = tmp.path().join(format!("{stem}.png"));
        let out = Command::new(env!("CARGO_BIN_EXE_tunnelbench"))
            .arg("render")
            .arg(&file)
            .arg("-o")
            .arg(&fresh)
            .output()
            .unwrap();
        assert!(
            out.status.success(),
            "{}",
            String::from_utf8_lossy(&out.stderr)
        );
        let (a, b) = (pixels(&committed), pixels(&fresh));
        assert!(
            a == b,
            "{} is stale ({}x{} committed, {}x{} now): re-render with `tunnelbench render {} -o {}`",
            committed.display(),
            a.0,
            a.1,
            b.0,
            b.1,
            file.display(),
            committed.display()
        );
        checked += 1;
    }
    assert_eq!(checked, 3, "one committed render per evaluation world");
}
