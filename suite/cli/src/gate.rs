//! `tunnelbench gate`: result files checked against an accepted baseline (`baselines/*.yaml`):
//! deterministic metrics within bands, timings only as ratios measured in the same results.
//!
//! A gate fails (exit 1) with a table of every check when a run collided, lost coverage, moved
//! its flight-only e_r or path count out of band, or when the expert/policy cost ratio fell
//! below its floor. `--update` rewrites the baseline from the results and prints what moved.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use clap::Args;
use serde::{Deserialize, Serialize};
use sim::{ComputeCharge, EpisodeResult};

use crate::BadInput;
use crate::run::write_atomic;

/// Flags of `tunnelbench gate`.
#[derive(Debug, Args)]
pub struct GateArgs {
    /// Result folders (searched for `episode.json`, recursively) or `episode.json` files.
    #[arg(required = true)]
    pub results: Vec<PathBuf>,
    /// The accepted baseline (YAML).
    #[arg(long, default_value = "baselines/ci.yaml")]
    pub baseline: PathBuf,
    /// Write the baseline from these results (keeping its bands) and print what moved,
    /// instead of checking.
    #[arg(long)]
    pub update: bool,
}

/// How far a result may move from its baseline before the gate fails.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Bands {
    /// Coverage may fall this far below the baseline's (fraction of the interior).
    pub coverage_margin: f64,
    /// Flight-only e_r and the planned path count may move this fraction either way.
    pub relative: f64,
    /// The expert/policy median iteration time ratio must stay at least this fraction of the
    /// baseline's (both timed in the same results, so machine speed cancels).
    pub timing_ratio_floor: f64,
}

impl Default for Bands {
    fn default() -> Self {
        Bands {
            coverage_margin: 0.02,
            relative: 0.10,
            timing_ratio_floor: 0.5,
        }
    }
}

/// One accepted run.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct BaselineRun {
    /// Scenario name.
    pub scenario: String,
    /// Planner name (`gap`, `gb`, `lb`).
    pub planner: String,
    /// Episode seed.
    pub seed: u64,
    /// How planning time was charged (the gate compares only runs charged alike).
    pub compute_charge: ComputeCharge,
    /// Mission budget [s], when the run overrode the scenario's.
    pub budget_s: Option<f64>,
    /// blake3 of the policy file, for learned planners.
    pub model_hash: Option<String>,
    /// Explored fraction of the interior.
    pub coverage: f64,
    /// Flight-only exploration rate [m³/s].
    pub e_r_flight_m3_s: f64,
    /// Planned paths (N_c).
    pub paths: usize,
    /// blake3 of the flown poses, for the reader: equal means the very same flight.
    pub trajectory_hash: String,
}

/// A cost ratio measured within one results set: `slow`'s median iteration time over
/// `fast`'s, in the same world and seed.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TimingRatio {
    /// Scenario name.
    pub scenario: String,
    /// Episode seed.
    pub seed: u64,
    /// The costly planner (the expert, `gb`).
    pub slow: String,
    /// The cheap planner (the policy, `lb`).
    pub fast: String,
    /// Median `plan()` time of `slow` over that of `fast`.
    pub ratio: f64,
}

/// The baseline file.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Baseline {
    /// Commit of the binary that flew the accepted runs (several if they differ).
    pub commits: Vec<String>,
    /// How that binary was built (profile, opt-level, rustc wrapper). The timing ratios hold
    /// only for runs from an equal build: clippy-driver's unoptimised MIR alone cut the GB/LB
    /// ratio from ~41-68 to ~19 in the same dev profile, on the same machine.
    #[serde(default)]
    pub builds: Vec<String>,
    /// The command that wrote this file.
    pub command: String,
    /// How far results may move.
    #[serde(default)]
    pub bands: Bands,
    /// The accepted runs.
    pub runs: Vec<BaselineRun>,
    /// The accepted cost ratios.
    #[serde(default)]
    pub timing_ratios: Vec<TimingRatio>,
}

/// The facts of one result the gate uses, with the file it came from.
#[derive(Debug, Clone)]
struct Facts {
    file: PathBuf,
    commit: String,
    build: String,
    run: BaselineRun,
    collisions: usize,
    t_c_median_s: f64,
}

impl Facts {
    fn of(file: PathBuf, r: &EpisodeResult) -> Self {
        Facts {
            file,
            commit: r.provenance.commit.clone(),
            build: r.provenance.build.clone(),
            run: BaselineRun {
                scenario: r.scenario.name.clone(),
                planner: r.planner.clone(),
                seed: r.seed,
                compute_charge: r.config.compute_charge,
                budget_s: r.config.budget_s,
                model_hash: r.model_hash.clone(),
                coverage: r.coverage_fraction,
                e_r_flight_m3_s: r.exploration_rate_flight_m3_s,
                paths: r.paths_planned,
                trajectory_hash: r.trajectory_hash.clone(),
            },
            collisions: r.collisions,
            t_c_median_s: r.compute_time_s.median,
        }
    }

    fn key(&self) -> (String, String, u64) {
        key(&self.run)
    }
}

fn key(r: &BaselineRun) -> (String, String, u64) {
    (r.scenario.clone(), r.planner.clone(), r.seed)
}

/// One line of the gate's table.
#[derive(Debug, Clone, PartialEq)]
struct Check {
    run: String,
    what: &'static str,
    baseline: String,
    now: String,
    band: String,
    pass: bool,
}

/// Every `episode.json` under `paths`, read and keyed by (scenario, planner, seed).
fn read_results(paths: &[PathBuf]) -> anyhow::Result<Vec<Facts>> {
    let mut files = Vec::new();
    for p in paths {
        if p.is_dir() {
            find_episodes(p, &mut files)?;
        } else if p.is_file() {
            files.push(p.clone());
        } else {
            return Err(BadInput::msg(format!("{}: no such file or folder", p.display())).into());
        }
    }
    files.sort();
    let mut out: Vec<Facts> = Vec::new();
    for file in files {
        let bytes = std::fs::read(&file)
            .map_err(|e| BadInput::at(format!("{}: cannot read", file.display()), e))?;
        let r: EpisodeResult = serde_json::from_slice(&bytes)
            .map_err(|e| BadInput::at(format!("{}: not an episode.json", file.display()), e))?;
        if r.schema_version != sim::result::SCHEMA_VERSION {
            return Err(BadInput::msg(format!(
                "{}: result layout version {}, this binary reads {}",
                file.display(),
                r.schema_version,
                sim::result::SCHEMA_VERSION
            ))
            .into());
        }
        if r.termination == sim::Termination::Interrupted {
            return Err(BadInput::msg(format!(
                "{}: an interrupted run ({}); fly it again to gate it",
                file.display(),
                r.termination_detail
            ))
            .into());
        }
        let f = Facts::of(file, &r);
        if let Some(other) = out.iter().find(|o| o.key() == f.key()) {
            return Err(BadInput::msg(format!(
                "{} and {} are both {} {} seed {}: give one results set",
                other.file.display(),
                f.file.display(),
                f.run.scenario,
                f.run.planner,
                f.run.seed
            ))
            .into());
        }
        out.push(f);
    }
    if out.is_empty() {
        return Err(BadInput::msg("no episode.json in the results given").into());
    }
    Ok(out)
}

fn find_episodes(dir: &Path, out: &mut Vec<PathBuf>) -> anyhow::Result<()> {
    let entries = std::fs::read_dir(dir)
        .map_err(|e| BadInput::at(format!("{}: cannot list", dir.display()), e))?;
    for entry in entries {
        let path = entry
            .map_err(|e| BadInput::at(format!("{}: cannot list", dir.display()), e))?
            .path();
        if path.is_dir() {
            find_episodes(&path, out)?;
        } else if path.file_name().is_some_and(|n| n == "episode.json") {
            out.push(path);
        }
    }
    Ok(())
}

fn read_baseline(path: &Path) -> anyhow::Result<Baseline> {
    let text = std::fs::read_to_string(path)
        .map_err(|e| BadInput::at(format!("{}: cannot read", path.display()), e))?;
    let b: Baseline =
        serde_saphyr::from_str(&text).map_err(|e| BadInput::at(path.display().to_string(), e))?;
    let bands = &b.bands;
    if !(bands.coverage_margin >= 0.0 && bands.relative >= 0.0 && bands.timing_ratio_floor > 0.0) {
        return Err(BadInput::msg(format!(
            "{}: bands must be non-negative (timing_ratio_floor positive)",
            path.display()
        ))
        .into());
    }
    Ok(b)
}

/// Cost ratios for every world and seed where both `gb` and `lb` ran.
fn timing_ratios(results: &[Facts]) -> Vec<TimingRatio> {
    let mut out = Vec::new();
    for slow in results.iter().filter(|f| f.run.planner == "gb") {
        let fast = results.iter().find(|f| {
            f.run.planner == "lb"
                && f.run.scenario == slow.run.scenario
                && f.run.seed == slow.run.seed
        });
        if let Some(fast) = fast.filter(|f| f.t_c_median_s > 0.0) {
            out.push(TimingRatio {
                scenario: slow.run.scenario.clone(),
                seed: slow.run.seed,
                slow: "gb".into(),
                fast: "lb".into(),
                ratio: slow.t_c_median_s / fast.t_c_median_s,
            });
        }
    }
    out
}

fn within(now: f64, base: f64, rel: f64) -> bool {
    (now - base).abs() <= rel * base.abs() + 1e-12
}

/// Every check of `results` against `baseline`.
fn checks(baseline: &Baseline, results: &[Facts]) -> Vec<Check> {
    let bands = &baseline.bands;
    let pct = |r: f64| format!("±{:.0}%", 100.0 * r);
    let mut out = Vec::new();
    for b in &baseline.runs {
        let name = format!("{} {} seed {}", b.scenario, b.planner, b.seed);
        let Some(f) = results.iter().find(|f| f.key() == key(b)) else {
            out.push(Check {
                run: name,
                what: "present",
                baseline: "yes".into(),
                now: "missing".into(),
                band: "-".into(),
                pass: false,
            });
            continue;
        };
        let n = &f.run;
        if n.compute_charge != b.compute_charge
            || n.budget_s != b.budget_s
            || n.model_hash != b.model_hash
        {
            out.push(Check {
                run: name,
                what: "same inputs",
                baseline: format!("{:?}, budget {:?}", b.compute_charge, b.budget_s),
                now: format!(
                    "{:?}, budget {:?}{}",
                    n.compute_charge,
                    n.budget_s,
                    if n.model_hash != b.model_hash {
                        ", another model"
                    } else {
                        ""
                    }
                ),
                band: "equal".into(),
                pass: false,
            });
            continue;
        }
        out.push(Check {
            run: name.clone(),
            what: "collisions",
            baseline: "0".into(),
            now: f.collisions.to_string(),
            band: "0".into(),
            pass: f.collisions == 0,
        });
        out.push(Check {
            run: name.clone(),
            what: "coverage",
            baseline: format!("{:.4}", b.coverage),
            now: format!("{:.4}", n.coverage),
            band: format!("≥ {:.4}", b.coverage - bands.coverage_margin),
            pass: n.coverage >= b.coverage - bands.coverage_margin,
        });
        out.push(Check {
            run: name.clone(),
            what: "e_r flight [m³/s]",
            baseline: format!("{:.3}", b.e_r_flight_m3_s),
            now: format!("{:.3}", n.e_r_flight_m3_s),
            band: pct(bands.relative),
            pass: within(n.e_r_flight_m3_s, b.e_r_flight_m3_s, bands.relative),
        });
        out.push(Check {
            run: name,
            what: "N_c",
            baseline: b.paths.to_string(),
            now: n.paths.to_string(),
            band: pct(bands.relative),
            pass: within(n.paths as f64, b.paths as f64, bands.relative),
        });
    }
    if !baseline.timing_ratios.is_empty() {
        let now = builds(results);
        let shown = |b: &[String]| {
            if b.is_empty() {
                "unrecorded".to_string()
            } else {
                b.join("; ")
            }
        };
        out.push(Check {
            run: "timing".into(),
            what: "same build",
            baseline: shown(&baseline.builds),
            now: shown(&now),
            band: "equal".into(),
            // One known build on each side: a ratio of runs from two builds, or from a binary
            // that did not record its build, is not comparable.
            pass: one_known_build(&now) && now == baseline.builds,
        });
    }
    let now = timing_ratios(results);
    for b in &baseline.timing_ratios {
        let name = format!("{} seed {}", b.scenario, b.seed);
        let what = "t_c ratio gb/lb";
        let floor = bands.timing_ratio_floor * b.ratio;
        let found = now
            .iter()
            .find(|r| r.scenario == b.scenario && r.seed == b.seed && r.slow == b.slow);
        out.push(Check {
            run: name,
            what,
            baseline: format!("{:.1}", b.ratio),
            now: found.map_or_else(|| "missing".into(), |r| format!("{:.1}", r.ratio)),
            band: format!("≥ {floor:.1}"),
            pass: found.is_some_and(|r| r.ratio >= floor),
        });
    }
    out
}

fn table(checks: &[Check], extra: &[String]) -> String {
    let mut s =
        String::from("| run | check | baseline | now | band | |\n|---|---|---|---|---|---|\n");
    for c in checks {
        s.push_str(&format!(
            "| {} | {} | {} | {} | {} | {} |\n",
            c.run,
            c.what,
            c.baseline,
            c.now,
            c.band,
            if c.pass { "ok" } else { "FAIL" }
        ));
    }
    if !extra.is_empty() {
        s.push_str(&format!(
            "\nNot in the baseline (not gated): {}\n",
            extra.join(", ")
        ));
    }
    s
}

/// True for exactly one build, and a recorded one.
fn one_known_build(builds: &[String]) -> bool {
    matches!(builds, [b] if b != "unknown")
}

/// The distinct builds of `results`, sorted.
fn builds(results: &[Facts]) -> Vec<String> {
    let mut b: Vec<String> = results.iter().map(|f| f.build.clone()).collect();
    b.sort();
    b.dedup();
    b
}

/// The baseline these results make, keeping `bands`.
fn baseline_of(results: &[Facts], bands: Bands) -> Baseline {
    let mut commits: Vec<String> = results.iter().map(|f| f.commit.clone()).collect();
    commits.sort();
    commits.dedup();
    Baseline {
        commits,
        builds: builds(results),
        command: std::env::args().collect::<Vec<_>>().join(" "),
        bands,
        runs: results.iter().map(|f| f.run.clone()).collect(),
        timing_ratios: timing_ratios(results),
    }
}

/// What moved between two baselines, one line per changed figure.
fn diff(old: &Baseline, new: &Baseline) -> Vec<String> {
    let flat = |b: &Baseline| -> BTreeMap<String, String> {
        let mut m = BTreeMap::new();
        for r in &b.runs {
            let k = format!("{} {} seed {}", r.scenario, r.planner, r.seed);
            m.insert(format!("{k}: coverage"), format!("{:.4}", r.coverage));
            m.insert(
                format!("{k}: e_r flight"),
                format!("{:.3}", r.e_r_flight_m3_s),
            );
            m.insert(format!("{k}: N_c"), r.paths.to_string());
            m.insert(format!("{k}: trajectory"), r.trajectory_hash.clone());
        }
        m.insert("builds".into(), b.builds.join("; "));
        for t in &b.timing_ratios {
            m.insert(
                format!(
                    "{} seed {}: t_c ratio {}/{}",
                    t.scenario, t.seed, t.slow, t.fast
                ),
                format!("{:.1}", t.ratio),
            );
        }
        m
    };
    let (a, b) = (flat(old), flat(new));
    let mut out = Vec::new();
    for (k, v) in &a {
        match b.get(k) {
            Some(w) if w != v => out.push(format!("{k}: {v} -> {w}")),
            None => out.push(format!("{k}: {v} -> (gone)")),
            _ => {}
        }
    }
    for (k, w) in &b {
        if !a.contains_key(k) {
            out.push(format!("{k}: (new) {w}"));
        }
    }
    out
}

/// Runs the gate the flags describe.
pub fn gate(args: &GateArgs) -> anyhow::Result<()> {
    let results = read_results(&args.results)?;
    if args.update {
        let old = if args.baseline.is_file() {
            Some(read_baseline(&args.baseline)?)
        } else {
            None
        };
        let bands = old.as_ref().map(|b| b.bands.clone()).unwrap_or_default();
        let new = baseline_of(&results, bands);
        if !new.timing_ratios.is_empty() && !one_known_build(&new.builds) {
            return Err(BadInput::msg(format!(
                "the results come from builds [{}]: a baseline with timing ratios needs runs of \
                 one recorded build",
                new.builds.join("; ")
            ))
            .into());
        }
        let text = format!(
            "# The runs CI's gate accepts; rewrite with `tunnelbench gate RESULTS --update`.\n{}",
            serde_saphyr::to_string(&new)?
        );
        write_atomic(&args.baseline, text.as_bytes())?;
        match old {
            Some(old) => {
                let moved = diff(&old, &new);
                if moved.is_empty() {
                    println!("{}: nothing moved", args.baseline.display());
                }
                for line in moved {
                    println!("{line}");
                }
            }
            None => println!(
                "{}: written ({} runs)",
                args.baseline.display(),
                new.runs.len()
            ),
        }
        return Ok(());
    }
    let baseline = read_baseline(&args.baseline)?;
    let checks = checks(&baseline, &results);
    let gated: Vec<_> = baseline.runs.iter().map(key).collect();
    let extra: Vec<String> = results
        .iter()
        .filter(|f| !gated.contains(&f.key()))
        .map(|f| format!("{} {} seed {}", f.run.scenario, f.run.planner, f.run.seed))
        .collect();
    println!("{}", table(&checks, &extra));
    let failed = checks.iter().filter(|c| !c.pass).count();
    if failed > 0 {
        anyhow::bail!(
            "gate: {failed} of {} checks failed against {} (made at {})",
            checks.len(),
            args.baseline.display(),
            baseline.commits.join(", ")
        );
    }
    println!(
        "gate: all {} checks pass against {}",
        checks.len(),
        args.baseline.display()
    );
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn facts(scenario: &str, planner: &str, seed: u64, e_r: f64, t_c: f64) -> Facts {
        Facts {
            file: PathBuf::from(format!("{scenario}-{planner}-{seed}/episode.json")),
            commit: "c0ffee".into(),
            build: "debug opt-level 1".into(),
            run: BaselineRun {
                scenario: scenario.into(),
                planner: planner.into(),
                seed,
                compute_charge: ComputeCharge::None,
                budget_s: Some(60.0),
                model_hash: (planner == "lb").then(|| "m0".to_string()),
                coverage: 0.9,
                e_r_flight_m3_s: e_r,
                paths: 10,
                trajectory_hash: "t0".into(),
            },
            collisions: 0,
            t_c_median_s: t_c,
        }
    }

    fn set() -> Vec<Facts> {
        vec![
            facts("t", "gb", 1, 10.0, 0.040),
            facts("t", "lb", 1, 8.0, 0.001),
        ]
    }

    fn failing(b: &Baseline, r: &[Facts]) -> Vec<(String, &'static str)> {
        checks(b, r)
            .into_iter()
            .filter(|c| !c.pass)
            .map(|c| (c.run, c.what))
            .collect()
    }

    #[test]
    fn the_results_pass_their_own_baseline() {
        let b = baseline_of(&set(), Bands::default());
        assert_eq!(b.timing_ratios.len(), 1);
        assert!((b.timing_ratios[0].ratio - 40.0).abs() < 1e-9);
        assert!(failing(&b, &set()).is_empty());
        assert!(diff(&b, &b).is_empty());
    }

    #[test]
    fn a_collision_an_e_r_drop_and_a_lost_path_fail() {
        let b = baseline_of(&set(), Bands::default());
        let mut r = set();
        r[0].collisions = 1;
        r[1].run.e_r_flight_m3_s *= 0.8;
        assert_eq!(
            failing(&b, &r),
            vec![
                ("t gb seed 1".to_string(), "collisions"),
                ("t lb seed 1".to_string(), "e_r flight [m³/s]"),
            ]
        );
        // 9% off stays in the ±10% band; a path less of 10 is exactly on it.
        let mut r = set();
        r[1].run.e_r_flight_m3_s *= 0.91;
        r[1].run.paths = 9;
        assert!(failing(&b, &r).is_empty());
        r[1].run.paths = 8;
        assert_eq!(failing(&b, &r), vec![("t lb seed 1".to_string(), "N_c")]);
    }

    #[test]
    fn timing_is_gated_as_a_ratio_only() {
        let b = baseline_of(&set(), Bands::default());
        // A machine twice as slow: both costs double, the ratio holds.
        let mut r = set();
        r[0].t_c_median_s *= 2.0;
        r[1].t_c_median_s *= 2.0;
        assert!(failing(&b, &r).is_empty());
        // The policy three times costlier: 40 -> 13.3, below half of 40.
        r[1].t_c_median_s *= 3.0;
        assert_eq!(
            failing(&b, &r),
            vec![("t seed 1".to_string(), "t_c ratio gb/lb")]
        );
    }

    #[test]
    fn timing_from_another_build_fails_even_when_the_ratio_holds() {
        let b = baseline_of(&set(), Bands::default());
        let mut r = set();
        r[1].build = "release opt-level 3".into();
        assert_eq!(failing(&b, &r), vec![("timing".to_string(), "same build")]);
        // A baseline written before builds were recorded cannot vouch for any timing.
        let mut old = b.clone();
        old.builds.clear();
        assert_eq!(
            failing(&old, &set()),
            vec![("timing".to_string(), "same build")]
        );
        // Runs of two builds, or of an unrecorded one, cannot make or pass a timing check.
        let mut mixed = set();
        mixed[0].build = "release opt-level 3".into();
        assert!(!one_known_build(&builds(&mixed)));
        let mut old_runs = set();
        for f in &mut old_runs {
            f.build = "unknown".into();
        }
        let unrecorded = baseline_of(&old_runs, Bands::default());
        assert_eq!(
            failing(&unrecorded, &old_runs),
            vec![("timing".to_string(), "same build")]
        );
        // An update that only changes the build says so.
        let rebuilt = baseline_of(&mixed, Bands::default());
        assert!(diff(&b, &rebuilt).iter().any(|l| l.starts_with("builds:")));
        // Without timing ratios the build is not checked.
        let mut no_timing = b;
        no_timing.timing_ratios.clear();
        let mut r = set();
        r[0].build = "release opt-level 3".into();
        assert!(failing(&no_timing, &r).is_empty());
    }

    #[test]
    fn missing_runs_and_other_inputs_fail() {
        let b = baseline_of(&set(), Bands::default());
        let r = vec![set()[0].clone()];
        assert_eq!(
            failing(&b, &r),
            vec![
                ("t lb seed 1".to_string(), "present"),
                ("t seed 1".to_string(), "t_c ratio gb/lb"),
            ]
        );
        let mut r = set();
        r[1].run.model_hash = Some("another".into());
        r[0].run.compute_charge = ComputeCharge::Measured;
        assert_eq!(
            failing(&b, &r),
            vec![
                ("t gb seed 1".to_string(), "same inputs"),
                ("t lb seed 1".to_string(), "same inputs"),
            ]
        );
    }

    #[test]
    fn the_baseline_round_trips_through_yaml_and_diffs_by_figure() {
        let b = baseline_of(&set(), Bands::default());
        let text = serde_saphyr::to_string(&b).unwrap();
        let back: Baseline = serde_saphyr::from_str(&text).unwrap();
        assert_eq!(back, b);
        let mut r = set();
        r[1].run.paths = 12;
        let moved = diff(&b, &baseline_of(&r, Bands::default()));
        assert_eq!(moved, vec!["t lb seed 1: N_c: 10 -> 12".to_string()]);
    }
}
