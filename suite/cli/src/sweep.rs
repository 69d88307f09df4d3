//! `tunnelbench sweep`: one planner over scenario files x seeds, episodes in parallel, one
//! `episode.json` per run, and the table of the seed check (printed and written as Markdown/CSV).
//!
//! The table is rewritten after every run, and a run whose `episode.json` is already in the
//! output folder with the same inputs is kept, so an interrupted sweep restarts where it was.

use std::path::{Path, PathBuf};
use std::sync::Mutex;
use std::sync::atomic::{AtomicUsize, Ordering};

use anyhow::Context;
use clap::Args;
use indicatif::{ProgressBar, ProgressStyle};
use sim::{ComputeCharge, EpisodeConfig, EpisodeResult, EpisodeSetup, Termination};

use crate::BadInput;
use crate::run::{
    PlannerFiles, PlannerKind, PlannerSpec, check_budget, parse_charge, write_atomic,
};

/// Flags of `tunnelbench sweep`.
#[derive(Debug, Args)]
pub struct SweepArgs {
    /// Scenario YAML files.
    #[arg(required = true)]
    pub scenarios: Vec<PathBuf>,
    /// Planner to fly.
    #[arg(long, value_enum, default_value = "gb")]
    pub planner: PlannerKind,
    /// Seeds: a list and/or inclusive ranges, e.g. `1-10` or `1,4,7-9`.
    #[arg(long, default_value = "1-5", value_parser = parse_seeds)]
    pub seeds: Seeds,
    /// Episodes run at once (each is one thread; the expert's gain also uses rayon).
    #[arg(long, default_value_t = 1)]
    pub jobs: usize,
    /// Output folder (default: results/<UTC date>-<host>-sweep-<planner>).
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// The planner's configuration, model and backend (as for `run`).
    #[command(flatten)]
    pub files: PlannerFiles,
    /// Mission budget [s] (default: each scenario's).
    #[arg(long)]
    pub budget_s: Option<f64>,
    /// How planning time is charged: measured, none, or seconds.
    #[arg(long, default_value = "measured", value_parser = parse_charge)]
    pub compute_charge: ComputeCharge,
    /// Fly nothing: tabulate the runs already finished in the output folder (the others are
    /// listed as not run), e.g. while a sweep is still going or after one was stopped.
    #[arg(long)]
    pub table_only: bool,
    /// Exit with status 1 unless every run ends `done` with coverage >= this fraction and no
    /// collision (the expert's acceptance check); without it the sweep only reports.
    #[arg(long)]
    pub require_coverage: Option<f64>,
}

/// A run `--table-only` found no finished result for.
#[derive(Debug, thiserror::Error)]
#[error("not run yet")]
struct NotRun;

/// A sorted, deduplicated seed list.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Seeds(pub Vec<u64>);

pub fn parse_seeds(s: &str) -> Result<Seeds, String> {
    let mut out = Vec::new();
    for part in s.split(',').map(str::trim).filter(|p| !p.is_empty()) {
        let bad = || format!("`{part}` is not a seed or a range like 1-10");
        match part.split_once('-') {
            Some((a, b)) => {
                let a: u64 = a.trim().parse().map_err(|_| bad())?;
                let b: u64 = b.trim().parse().map_err(|_| bad())?;
                if b < a || b - a > 10_000 {
                    return Err(format!(
                        "range `{part}` must ascend and hold at most 10001 seeds"
                    ));
                }
                out.extend(a..=b);
            }
            None => out.push(part.parse().map_err(|_| bad())?),
        }
    }
    if out.is_empty() {
        return Err("no seeds given".into());
    }
    out.sort_unstable();
    out.dedup();
    Ok(Seeds(out))
}

/// One finished run of the sweep, as its table row.
#[derive(Debug, Clone)]
struct Row {
    scenario: String,
    seed: u64,
    termination: Termination,
    detail: String,
    mission_s: f64,
    coverage: f64,
    paths: usize,
    e_r: f64,
    e_r_flight: f64,
    t_c_median_s: f64,
    t_c_p95_s: f64,
    collisions: usize,
    wall_s: f64,
}

impl Row {
    fn of(r: &EpisodeResult) -> Self {
        Row {
            scenario: r.scenario.name.clone(),
            seed: r.seed,
            termination: r.termination.clone(),
            detail: r.termination_detail.clone(),
            mission_s: r.mission_time_s,
            coverage: r.coverage_fraction,
            paths: r.paths_planned,
            e_r: r.exploration_rate_m3_s,
            e_r_flight: r.exploration_rate_flight_m3_s,
            t_c_median_s: r.compute_time_s.median,
            t_c_p95_s: r.compute_time_s.p95,
            collisions: r.collisions,
            wall_s: r.wall_time_s,
        }
    }

    fn passes(&self, min_coverage: f64) -> bool {
        self.termination == Termination::Done
            && self.coverage >= min_coverage
            && self.collisions == 0
    }
}

pub(crate) fn termination_name(t: &Termination) -> String {
    serde_json::to_value(t)
        .ok()
        .and_then(|v| v.as_str().map(str::to_string))
        .unwrap_or_else(|| format!("{t:?}"))
}

/// Runs the sweep the flags describe.
pub fn sweep(args: &SweepArgs) -> anyhow::Result<()> {
    if args.jobs == 0 {
        return Err(BadInput::msg("--jobs must be at least 1").into());
    }
    check_budget(args.budget_s)?;
    if args
        .require_coverage
        .is_some_and(|c| !(0.0..=1.0).contains(&c))
    {
        return Err(BadInput::msg("--require-coverage must be in [0, 1]").into());
    }
    let spec = PlannerSpec::load(args.planner, &args.files)?;
    let mut worlds: Vec<(scenario::Scenario, world::World)> = Vec::new();
    for file in &args.scenarios {
        let (scenario, world) = crate::load_world(file)?;
        if let Some((other, _)) = worlds.iter().find(|(s, _)| s.name == scenario.name) {
            return Err(BadInput::msg(format!(
                "{} and {} both name scenario `{}`: their runs would share a folder",
                other.path.display(),
                file.display(),
                scenario.name
            ))
            .into());
        }
        worlds.push((scenario, world));
    }
    let provenance = crate::provenance();
    let out = args.out.clone().unwrap_or_else(|| {
        let date = provenance.started_utc.get(..10).unwrap_or("undated");
        PathBuf::from("results").join(format!("{date}-{}-sweep-{}", provenance.host, spec.name()))
    });
    let config = EpisodeConfig {
        budget_s: args.budget_s,
        compute_charge: args.compute_charge,
        ..EpisodeConfig::default()
    };
    let jobs: Vec<(usize, u64)> = (0..worlds.len())
        .flat_map(|w| args.seeds.0.iter().map(move |s| (w, *s)))
        .collect();
    let bar = ProgressBar::new(jobs.len() as u64);
    bar.set_style(
        ProgressStyle::with_template(
            "{spinner} [{elapsed_precise}] {bar:30} {pos}/{len} runs  {msg}",
        )
        .unwrap_or_else(|_| ProgressStyle::default_bar()),
    );
    let next = AtomicUsize::new(0);
    let rows: Mutex<Vec<(usize, Row)>> = Mutex::new(Vec::new());
    let failures: Mutex<Vec<(usize, anyhow::Error)>> = Mutex::new(Vec::new());
    std::thread::scope(|scope| {
        for _ in 0..args.jobs.min(jobs.len()) {
            scope.spawn(|| {
                loop {
                    let i = next.fetch_add(1, Ordering::SeqCst);
                    let Some(&(w, seed)) = jobs.get(i) else { break };
                    let (scenario, world) = &worlds[w];
                    let outcome = (|| -> anyhow::Result<Row> {
                        let dir = out.join(format!("{}-seed{seed}", scenario.name));
                        let (mut planner, setup) =
                            spec.episode(world, scenario, seed, &provenance)?;
                        if let Some(done) = finished(&dir, &setup, &config, spec.name()) {
                            return Ok(Row::of(&done));
                        }
                        if args.table_only {
                            return Err(NotRun.into());
                        }
                        let result = sim::run_episode(
                            setup,
                            &config,
                            planner.as_mut(),
                            &mut sim::NullRecorder,
                            |_| {},
                        )
                        .with_context(|| format!("{} seed {seed}", scenario.name))?;
                        write_atomic(
                            &dir.join("episode.json"),
                            &serde_json::to_vec_pretty(&result)?,
                        )?;
                        Ok(Row::of(&result))
                    })();
                    match outcome {
                        Ok(row) => {
                            bar.set_message(format!(
                                "{} seed {}: {} {:.3}",
                                row.scenario,
                                row.seed,
                                termination_name(&row.termination),
                                row.coverage
                            ));
                            let mut rows = rows.lock().unwrap_or_else(|e| e.into_inner());
                            rows.push((i, row));
                            // The table so far, so that an interrupted sweep keeps it.
                            let mut sorted = rows.clone();
                            sorted.sort_by_key(|(i, _)| *i);
                            let sorted: Vec<Row> = sorted.into_iter().map(|(_, r)| r).collect();
                            let partial = format!(
                                "# Sweep in progress: {} of {} runs\n\n{}",
                                sorted.len(),
                                jobs.len(),
                                markdown(&sorted, args.require_coverage)
                            );
                            if let Err(e) = write_atomic(&out.join("SWEEP.md"), partial.as_bytes())
                            {
                                tracing::warn!("writing the partial sweep table: {e:#}");
                            }
                        }
                        Err(e) => failures
                            .lock()
                            .unwrap_or_else(|e| e.into_inner())
                            .push((i, e)),
                    }
                    bar.inc(1);
                }
            });
        }
    });
    bar.finish_and_clear();
    let mut rows: Vec<(usize, Row)> = rows.into_inner().unwrap_or_else(|e| e.into_inner());
    rows.sort_by_key(|(i, _)| *i);
    let rows: Vec<Row> = rows.into_iter().map(|(_, r)| r).collect();
    let mut failures = failures.into_inner().unwrap_or_else(|e| e.into_inner());
    failures.sort_by_key(|(i, _)| *i);
    let command: Vec<String> = std::env::args().collect();
    let mut table = markdown(&rows, args.require_coverage);
    let not_run: Vec<usize> = failures
        .iter()
        .filter(|(_, e)| e.is::<NotRun>())
        .map(|(i, _)| *i)
        .collect();
    failures.retain(|(_, e)| !e.is::<NotRun>());
    if !not_run.is_empty() {
        table.push_str(&format!("\nNot run yet ({}):", not_run.len()));
        for i in &not_run {
            let (w, seed) = jobs[*i];
            table.push_str(&format!(" {} seed {seed};", worlds[w].0.name));
        }
        table.push('\n');
    }
    if !failures.is_empty() {
        table.push_str("\nRuns that failed to run:\n\n");
        for (i, e) in &failures {
            let (w, seed) = jobs[*i];
            table.push_str(&format!("- {} seed {seed}: {e:#}\n", worlds[w].0.name));
        }
    }
    let text = format!(
        "# Sweep: {} over {} scenario(s) x seeds {}\n\nCommand: `{}`\n\n- commit: {}\n- machine: {} ({}, {} threads, {})\n- started: {}\n- jobs: {}\n\n{table}",
        spec.name(),
        worlds.len(),
        seed_text(&args.seeds.0),
        command.join(" "),
        provenance.commit,
        provenance.host,
        provenance.cpu,
        provenance.threads,
        provenance.os,
        provenance.started_utc,
        args.jobs,
    );
    write_atomic(&out.join("SWEEP.md"), text.as_bytes())?;
    write_atomic(&out.join("runs.csv"), csv(&rows).as_bytes())?;
    println!("{table}");
    println!("-> {}", out.join("SWEEP.md").display());
    if let Some((_, e)) = failures.into_iter().next() {
        return Err(e.context("a sweep episode failed to run"));
    }
    if !not_run.is_empty() {
        anyhow::bail!(
            "{} of {} runs are not in {} yet",
            not_run.len(),
            jobs.len(),
            out.display()
        );
    }
    if let Some(min) = args.require_coverage {
        let bad = rows.iter().filter(|r| !r.passes(min)).count();
        if bad > 0 {
            anyhow::bail!(
                "{bad} of {} runs did not end `done` with coverage >= {min} and no collision",
                rows.len()
            );
        }
    }
    Ok(())
}

/// The result already in `dir`, if it was written whole by an episode with the same scenario
/// file (and mesh file), planner, planner configuration, seed and episode configuration (then the sweep keeps
/// it instead of flying the run again).
pub(crate) fn finished(
    dir: &Path,
    setup: &EpisodeSetup<'_>,
    config: &EpisodeConfig,
    planner: &str,
) -> Option<EpisodeResult> {
    let bytes = std::fs::read(dir.join("episode.json")).ok()?;
    let json: serde_json::Value = serde_json::from_slice(&bytes).ok()?;
    // Results of builds before the planners observed in the background lack the flag (it
    // reads as the default, true), and their mapping times were measured in line.
    json.pointer("/config/observe_in_background")?;
    let r: EpisodeResult = serde_json::from_value(json).ok()?;
    (r.schema_version == sim::result::SCHEMA_VERSION
        && r.termination != sim::Termination::Interrupted
        && r.planner == planner
        && r.seed == setup.seed
        && r.scenario.file_hash == setup.scenario.file_hash
        && r.scenario.mesh_file_hash == setup.scenario.mesh_file_hash
        && r.planner_config == setup.planner_config
        && r.model_hash == setup.model_hash
        && r.config == *config
        // Results of builds before the near-range coverage lack its figure.
        && r.exploration_rate_near_m3_s.is_some())
    .then_some(r)
}

fn seed_text(seeds: &[u64]) -> String {
    match (seeds.first(), seeds.last()) {
        (Some(a), Some(b)) if b - a == seeds.len() as u64 - 1 => format!("{a}..{b}"),
        _ => seeds
            .iter()
            .map(u64::to_string)
            .collect::<Vec<_>>()
            .join(","),
    }
}

fn markdown(rows: &[Row], min_coverage: Option<f64>) -> String {
    let mut s = String::from(
        "| world | seed | termination | end [s] | coverage | N_c | e_r [m³/s] | e_r flight | t_c median [s] | t_c p95 [s] | collisions | wall [s] |\n|---|---|---|---|---|---|---|---|---|---|---|---|\n",
    );
    for r in rows {
        let flag = match min_coverage {
            Some(min) if !r.passes(min) => " **FAIL**",
            _ => "",
        };
        let mut cells = run_cells(r, true);
        cells[2].push_str(flag);
        s.push_str(&format!("| {} |\n", cells.join(" | ")));
    }
    s.push_str("\nPer world (min / mean / max over seeds):\n\n| world | runs | done | coverage | N_c | e_r [m³/s] | t_c median [s] | collisions |\n|---|---|---|---|---|---|---|---|\n");
    let mut names: Vec<&str> = rows.iter().map(|r| r.scenario.as_str()).collect();
    names.dedup();
    for name in names {
        let rs: Vec<&Row> = rows.iter().filter(|r| r.scenario == name).collect();
        let spread = |f: &dyn Fn(&Row) -> f64, digits: usize| {
            let v: Vec<f64> = rs.iter().map(|r| f(r)).collect();
            let min = v.iter().copied().fold(f64::INFINITY, f64::min);
            let max = v.iter().copied().fold(f64::NEG_INFINITY, f64::max);
            let mean = v.iter().sum::<f64>() / v.len() as f64;
            format!("{min:.digits$} / {mean:.digits$} / {max:.digits$}")
        };
        s.push_str(&format!(
            "| {name} | {} | {} | {} | {} | {} | {} | {} |\n",
            rs.len(),
            rs.iter()
                .filter(|r| r.termination == Termination::Done)
                .count(),
            spread(&|r| r.coverage, 3),
            spread(&|r| r.paths as f64, 0),
            spread(&|r| r.e_r, 2),
            spread(&|r| r.t_c_median_s, 3),
            rs.iter().map(|r| r.collisions).sum::<usize>(),
        ));
    }
    let odd: Vec<&Row> = rows
        .iter()
        .filter(|r| !matches!(r.termination, Termination::Done | Termination::Budget))
        .collect();
    if !odd.is_empty() {
        s.push_str("\nRuns that ended otherwise:\n\n");
        for r in odd {
            s.push_str(&format!(
                "- {} seed {}: {} ({})\n",
                r.scenario,
                r.seed,
                termination_name(&r.termination),
                r.detail
            ));
        }
    }
    s
}

/// One run's columns, in the order of both tables: rounded for reading (`SWEEP.md`) or at full
/// precision (`runs.csv`).
fn run_cells(r: &Row, rounded: bool) -> [String; 12] {
    let num = |v: f64, digits: usize| {
        if rounded {
            format!("{v:.digits$}")
        } else {
            v.to_string()
        }
    };
    [
        r.scenario.clone(),
        r.seed.to_string(),
        termination_name(&r.termination),
        num(r.mission_s, 1),
        num(r.coverage, 4),
        r.paths.to_string(),
        num(r.e_r, 2),
        num(r.e_r_flight, 2),
        num(r.t_c_median_s, 3),
        num(r.t_c_p95_s, 3),
        r.collisions.to_string(),
        num(r.wall_s, 0),
    ]
}

fn csv(rows: &[Row]) -> String {
    let mut s = String::from(
        "scenario,seed,termination,mission_time_s,coverage_fraction,paths_planned,exploration_rate_m3_s,exploration_rate_flight_m3_s,compute_median_s,compute_p95_s,collisions,wall_time_s\n",
    );
    for r in rows {
        s.push_str(&run_cells(r, false).join(","));
        s.push('\n');
    }
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn seed_lists_and_ranges() {
        assert_eq!(parse_seeds("1-3").unwrap().0, vec![1, 2, 3]);
        assert_eq!(parse_seeds("5, 1,3-4,3").unwrap().0, vec![1, 3, 4, 5]);
        assert!(parse_seeds("3-1").is_err());
        assert!(parse_seeds("x").is_err());
        assert!(parse_seeds("").is_err());
        assert!(parse_seeds("0-99999").is_err());
        assert_eq!(seed_text(&[1, 2, 3]), "1..3");
        assert_eq!(seed_text(&[1, 3]), "1,3");
    }
}
