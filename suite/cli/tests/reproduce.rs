//! End-to-end tests of `reproduce`, `merge` and `report` on real short episodes: resume after
//! an interruption, a half-written result, shards merged, the report's table and figures.
#![allow(clippy::unwrap_used, missing_docs)]

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

fn bin() -> Command {
    Command::new(env!("CARGO_BIN_EXE_tunnelbench"))
}

fn repo() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..")
}

fn tunnelbench(args: &[&str]) -> Output {
    bin().current_dir(repo()).args(args).output().unwrap()
}

fn ok(args: &[&str]) -> String {
    let out = tunnelbench(args);
    assert!(
        out.status.success(),
        "tunnelbench {args:?} failed: {}\n{}",
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    );
    String::from_utf8_lossy(&out.stdout).into_owned()
}

fn json(file: &Path) -> serde_json::Value {
    serde_json::from_slice(&std::fs::read(file).unwrap()).unwrap()
}

const RUNS: [&str; 4] = [
    "straight-gap-seed1",
    "straight-gap-seed2",
    "straight-lb-seed1",
    "straight-lb-seed2",
];

/// The flight of every run in `dir` (deterministic with `--compute-charge none`).
fn flights(dir: &Path) -> Vec<(String, serde_json::Value, serde_json::Value)> {
    RUNS.iter()
        .map(|id| {
            let e = json(&dir.join(id).join("episode.json"));
            (
                id.to_string(),
                e["trajectory_hash"].clone(),
                e["exploration_rate_flight_m3_s"].clone(),
            )
        })
        .collect()
}

/// A manifest without what shards may differ in.
fn identity(dir: &Path) -> serde_json::Value {
    let mut m = json(&dir.join("manifest.json"));
    let o = m.as_object_mut().unwrap();
    o.remove("provenance");
    o.remove("shard");
    m
}

fn png_size(file: &Path) -> (u32, u32) {
    let decoder = png::Decoder::new(std::fs::File::open(file).unwrap());
    let mut reader = decoder.read_info().unwrap();
    let mut buf = vec![0; reader.output_buffer_size()];
    let info = reader.next_frame(&mut buf).unwrap();
    (info.width, info.height)
}

#[test]
fn reproduce_resumes_shards_merge_and_the_report_holds_the_results() {
    let tmp = tempfile::tempdir().unwrap();
    let at = |name: &str| tmp.path().join(name).display().to_string();
    let (full, s0, s1, merged, other) = (at("full"), at("s0"), at("s1"), at("m"), at("o"));
    let base = [
        "reproduce",
        "--worlds",
        "scenarios/train/straight.yaml",
        "--planners",
        "gap,lb",
        "--seeds",
        "1,2",
        "--budget-s",
        "15",
        "--compute-charge",
        "none",
        "--jobs",
        "2",
    ];
    let with = |extra: &[&str]| -> Vec<String> {
        base.iter()
            .chain(extra)
            .map(|s| s.to_string())
            .collect::<Vec<_>>()
    };
    let strs = |v: &[String]| v.iter().map(String::as_str).collect::<Vec<_>>().join("\n");
    let run = |extra: &[&str]| {
        let v = with(extra);
        ok(&v.iter().map(String::as_str).collect::<Vec<_>>())
    };

    let first = run(&["--out", &full]);
    assert!(
        first.contains("4 runs") && first.contains("4 flown"),
        "{first}"
    );
    let full_dir = PathBuf::from(&full);
    let before = flights(&full_dir);

    // Restarted: every run is kept.
    let again = run(&["--out", &full]);
    assert!(again.contains("0 flown, 4 kept"), "{again}");

    // A half-written result is not a finished run: it is flown again, to the same flight.
    let half = full_dir.join("straight-lb-seed1/episode.json");
    let bytes = std::fs::read(&half).unwrap();
    std::fs::write(&half, &bytes[..bytes.len() / 2]).unwrap();
    let redo = run(&["--out", &full]);
    assert!(redo.contains("1 flown, 3 kept"), "{redo}");
    assert_eq!(flights(&full_dir), before);

    // Two shards merged equal the unsharded folder.
    let a = run(&["--out", &s0, "--shard", "0/2"]);
    let b = run(&["--out", &s1, "--shard", "1/2"]);
    assert!(a.contains("2 runs") && b.contains("2 runs"), "{a}{b}");
    ok(&["merge", &s0, &s1, "--out", &merged]);
    let merged_dir = PathBuf::from(&merged);
    assert_eq!(flights(&merged_dir), before);
    assert_eq!(identity(&merged_dir), identity(&full_dir));
    assert!(json(&merged_dir.join("manifest.json"))["shard"].is_null());

    // A shard of another reproduction (LB without its shadow) is refused, naming what differs.
    run(&["--out", &other, "--shard", "1/2", "--no-shadow"]);
    let refused = tunnelbench(&["merge", &s0, &other, "--out", &at("bad")]);
    assert_eq!(refused.status.code(), Some(2));
    let err = String::from_utf8_lossy(&refused.stderr);
    assert!(
        err.contains("different reproductions") && err.contains("planners"),
        "{err}"
    );
    // So is a shard folder reused for another slice.
    let v = with(&["--out", &s0, "--shard", "1/2"]);
    let reused = tunnelbench(&v.iter().map(String::as_str).collect::<Vec<_>>());
    assert_eq!(reused.status.code(), Some(2), "{}", strs(&v));

    // The report: the table holds the runs' own numbers, every figure decodes.
    let report = std::fs::read_to_string(full_dir.join("REPRODUCTION.md")).unwrap();
    let e_r: Vec<f64> = ["straight-gap-seed1", "straight-gap-seed2"]
        .iter()
        .map(|id| {
            json(&full_dir.join(id).join("episode.json"))["exploration_rate_m3_s"]
                .as_f64()
                .unwrap()
        })
        .collect();
    let mean = (e_r[0] + e_r[1]) / 2.0;
    let sd = ((e_r[0] - mean).powi(2) + (e_r[1] - mean).powi(2)).sqrt();
    let row = format!("| straight | gap | 2 | {mean:.2} ± {sd:.2} |");
    assert!(report.contains(&row), "no row `{row}` in\n{report}");
    assert!(
        report.contains("| Mine real (field data, paper only) | lb |"),
        "{report}"
    );
    for stem in [
        "fig4-direction-angle",
        "fig5-straight",
        "fig8-explored-volume",
        "cost-growth",
    ] {
        assert!(report.contains(&format!("{stem}.png")), "{stem} not linked");
        let (w, h) = png_size(&full_dir.join(format!("{stem}.png")));
        assert!(w >= 400 && h >= 300, "{stem}: {w} x {h}");
        let svg = std::fs::read_to_string(full_dir.join(format!("{stem}.svg"))).unwrap();
        assert!(
            svg.contains("<svg") && svg.trim_end().ends_with("</svg>"),
            "{stem}.svg"
        );
    }
    // Each run's wall time by stage: shares of its own wall time that add up to 100%.
    let stages = report
        .split("## Where the wall time went")
        .nth(1)
        .expect("no wall-time section");
    for id in ["straight-gap-seed1", "straight-lb-seed2"] {
        let row = stages
            .lines()
            .find(|l| l.starts_with(&format!("| {id} | ")))
            .unwrap_or_else(|| panic!("no wall-time row for {id} in\n{stages}"));
        let shares: Vec<f64> = row
            .split('|')
            .filter_map(|c| c.trim().strip_suffix('%'))
            .map(|c| c.parse().unwrap())
            .collect();
        assert_eq!(shares.len(), 8, "{row}");
        let total: f64 = shares.iter().sum();
        assert!((total - 100.0).abs() <= 4.0, "{row}");
    }
    // The LB runs flew with the GB shadow: Fig. 4 has their iterations.
    assert!(report.contains("| straight | "), "{report}");
    let fig4_rows = report
        .lines()
        .filter(|l| l.starts_with("| straight | ") && l.split('|').count() == 5)
        .count();
    assert_eq!(fig4_rows, 1, "{report}");
    // A run file that is not the run its folder names is refused, not tabulated.
    std::fs::copy(
        PathBuf::from(&merged).join("straight-gap-seed1/episode.json"),
        PathBuf::from(&merged).join("straight-gap-seed2/episode.json"),
    )
    .unwrap();
    let wrong = tunnelbench(&["report", &merged]);
    assert_eq!(wrong.status.code(), Some(2));
    let err = String::from_utf8_lossy(&wrong.stderr);
    assert!(err.contains("not run straight-gap-seed2"), "{err}");
    // `report` alone writes the same file from the same results.
    ok(&["report", &full, "-o", &at("again")]);
    let again = std::fs::read_to_string(tmp.path().join("again/REPRODUCTION.md")).unwrap();
    assert_eq!(
        again
            .lines()
            .filter(|l| l.starts_with("| straight |"))
            .collect::<Vec<_>>(),
        report
            .lines()
            .filter(|l| l.starts_with("| straight |"))
            .collect::<Vec<_>>()
    );
}
