//! `tunnelbench report`: Table I beside the paper's, Fig. 4, 5, 8 and the cost growth, from
//! the result files of a reproduction folder only (its manifest and `episode.json` files).
//!
//! Every figure in `REPRODUCTION.md` is computed here from those files; the paper's numbers
//! come from `paper/table1.yaml` and are shown only as the reference column.

mod figures;

pub use figures::{Figure, colour, save_files};

use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use anyhow::Context;
use clap::Args;
use serde::Deserialize;
use sim::EpisodeResult;

use crate::BadInput;
use crate::reproduce::Manifest;
use crate::run::write_atomic;

/// Flags of `tunnelbench report`.
#[derive(Debug, Args)]
pub struct ReportArgs {
    /// A reproduction folder (from `reproduce` or `merge`).
    pub dir: PathBuf,
    /// Where `REPRODUCTION.md` and the figures go (default: the folder itself).
    #[arg(short, long)]
    pub out: Option<PathBuf>,
}

/// `tunnelbench report`.
pub fn run(args: &ReportArgs) -> anyhow::Result<()> {
    report(&args.dir, args.out.as_deref().unwrap_or(&args.dir))
}

/// The paper's Table I (`paper/table1.yaml`).
#[derive(Debug, Clone, Deserialize)]
pub struct PaperTable {
    /// Where the numbers come from.
    pub source: String,
    /// The machine the paper timed on.
    pub machine: String,
    /// One row per environment.
    pub rows: Vec<PaperRow>,
    /// Figures beyond the table.
    #[serde(default)]
    pub other_figures: BTreeMap<String, f64>,
}

/// One environment of the paper's table.
#[derive(Debug, Clone, Deserialize)]
pub struct PaperRow {
    /// Our scenario name for it.
    pub env: String,
    /// The paper's label.
    pub label: String,
    /// False for field data.
    pub simulated: bool,
    /// LBPlanner's figures.
    pub lb: PaperCell,
    /// GBPlanner's figures.
    pub gb: PaperCell,
}

/// e_r, t_c and N_c as the paper gives them.
#[derive(Debug, Clone, Copy, Deserialize)]
pub struct PaperCell {
    /// Exploration rate [m³/s].
    pub e_r_m3_s: f64,
    /// Compute time per iteration [s].
    pub t_c_s: f64,
    /// Paths planned.
    pub n_c: f64,
}

/// Reads the paper's table: `paper/table1.yaml` here, else in the repository of this build.
fn paper_table() -> anyhow::Result<(PaperTable, PathBuf)> {
    let here = PathBuf::from("paper/table1.yaml");
    let repo = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../paper/table1.yaml");
    let file = [here, repo]
        .into_iter()
        .find(|p| p.is_file())
        .ok_or_else(|| {
            BadInput::msg("paper/table1.yaml (the paper's reference column) not found")
        })?;
    let text = std::fs::read_to_string(&file)
        .map_err(|e| BadInput::at(format!("{}: cannot read", file.display()), e))?;
    let table =
        serde_saphyr::from_str(&text).map_err(|e| BadInput::at(file.display().to_string(), e))?;
    Ok((table, file))
}

/// The runs of a reproduction folder, in manifest order, and the ids not (yet) there.
pub struct Runs {
    /// The folder's manifest.
    pub manifest: Manifest,
    /// Finished runs.
    pub results: Vec<EpisodeResult>,
    /// Run ids without a whole result.
    pub missing: Vec<String>,
}

impl Runs {
    /// Reads `dir`: its manifest and every run's `episode.json`; a file that does not parse
    /// is refused (it is not a finished run and must not be read as one).
    pub fn read(dir: &Path) -> anyhow::Result<Self> {
        let manifest = Manifest::read(dir)?;
        let mut results = Vec::new();
        let mut missing = Vec::new();
        for id in &manifest.runs {
            let file = dir.join(id).join("episode.json");
            match std::fs::read(&file) {
                Ok(bytes) => {
                    let r: EpisodeResult = serde_json::from_slice(&bytes).map_err(|e| {
                        BadInput::msg(format!(
                            "{}: not a whole episode.json (line {}, column {}): {e}",
                            file.display(),
                            e.line(),
                            e.column()
                        ))
                    })?;
                    if let Some(why) = crate::reproduce::mismatch(&manifest, id, &r) {
                        return Err(BadInput::msg(format!(
                            "{}: not run {id} of the folder's manifest: {why}",
                            file.display()
                        ))
                        .into());
                    }
                    results.push(r);
                }
                Err(e) if e.kind() == std::io::ErrorKind::NotFound => missing.push(id.clone()),
                Err(e) => {
                    return Err(BadInput::at(format!("{}: cannot read", file.display()), e).into());
                }
            }
        }
        Ok(Runs {
            manifest,
            results,
            missing,
        })
    }

    /// The runs of `world` by `planner`.
    pub fn of<'a>(
        &'a self,
        world: &'a str,
        planner: &'a str,
    ) -> impl Iterator<Item = &'a EpisodeResult> {
        self.results
            .iter()
            .filter(move |r| r.scenario.name == world && r.planner == planner)
    }
}

/// Mean and sample standard deviation (none for fewer than two values).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Spread {
    /// Mean.
    pub mean: f64,
    /// Sample standard deviation.
    pub sd: Option<f64>,
    /// Values.
    pub n: usize,
}

impl Spread {
    /// Of `values` (none when empty).
    pub fn of(values: impl IntoIterator<Item = f64>) -> Option<Self> {
        let v: Vec<f64> = values.into_iter().collect();
        if v.is_empty() {
            return None;
        }
        let n = v.len();
        let mean = v.iter().sum::<f64>() / n as f64;
        let sd = (n > 1)
            .then(|| (v.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / (n - 1) as f64).sqrt());
        Some(Spread { mean, sd, n })
    }

    fn text(&self, digits: usize) -> String {
        match self.sd {
            Some(sd) => format!("{:.digits$} ± {sd:.digits$}", self.mean),
            None => format!("{:.digits$}", self.mean),
        }
    }
}

fn cell(s: Option<Spread>, digits: usize) -> String {
    s.map_or("–".into(), |s| s.text(digits))
}

/// One (world, planner) line of our Table I.
#[derive(Debug, Clone)]
pub struct Line {
    /// World.
    pub world: String,
    /// Planner.
    pub planner: String,
    /// Runs.
    pub runs: usize,
    /// e_r with the compute charge [m³/s].
    pub e_r: Option<Spread>,
    /// e_r over flight time only [m³/s].
    pub e_r_flight: Option<Spread>,
    /// e_r with coverage counted within the expert's integration range [m³/s].
    pub e_r_near: Option<Spread>,
    /// Median iteration time [s].
    pub t_c_median: Option<Spread>,
    /// 95th percentile iteration time [s].
    pub t_c_p95: Option<Spread>,
    /// Paths planned.
    pub n_c: Option<Spread>,
    /// Coverage fraction.
    pub coverage: Option<Spread>,
    /// Collisions summed over the runs.
    pub collisions: usize,
}

/// Our Table I: one line per world and planner in manifest order.
pub fn table(runs: &Runs) -> Vec<Line> {
    let mut lines = Vec::new();
    for w in &runs.manifest.worlds {
        for p in &runs.manifest.planners {
            let rs: Vec<&EpisodeResult> = runs.of(&w.name, &p.name).collect();
            let of = |f: &dyn Fn(&EpisodeResult) -> f64| Spread::of(rs.iter().map(|r| f(r)));
            let near: Vec<f64> = rs
                .iter()
                .filter_map(|r| r.exploration_rate_near_m3_s)
                .collect();
            lines.push(Line {
                world: w.name.clone(),
                planner: p.name.clone(),
                runs: rs.len(),
                e_r: of(&|r| r.exploration_rate_m3_s),
                e_r_flight: of(&|r| r.exploration_rate_flight_m3_s),
                e_r_near: (near.len() == rs.len()).then(|| Spread::of(near)).flatten(),
                t_c_median: of(&|r| r.compute_time_s.median),
                t_c_p95: of(&|r| r.compute_time_s.p95),
                n_c: of(&|r| r.paths_planned as f64),
                coverage: of(&|r| r.coverage_fraction),
                collisions: rs.iter().map(|r| r.collisions).sum(),
            });
        }
    }
    lines
}

fn line<'a>(lines: &'a [Line], world: &str, planner: &str) -> Option<&'a Line> {
    lines
        .iter()
        .find(|l| l.world == world && l.planner == planner && l.runs > 0)
}

fn ratio(a: Option<Spread>, b: Option<Spread>) -> Option<f64> {
    match (a, b) {
        (Some(a), Some(b)) if b.mean > 0.0 => Some(a.mean / b.mean),
        _ => None,
    }
}

fn num(v: Option<f64>, digits: usize) -> String {
    v.map_or("–".into(), |v| format!("{v:.digits$}"))
}

/// Writes `out/REPRODUCTION.md` and its figures from the results in `dir`.
pub fn report(dir: &Path, out: &Path) -> anyhow::Result<()> {
    let runs = Runs::read(dir)?;
    if runs.results.is_empty() {
        return Err(BadInput::msg(format!("{}: no finished run to report", dir.display())).into());
    }
    let (paper, paper_file) = paper_table()?;
    std::fs::create_dir_all(out).with_context(|| format!("creating {}", out.display()))?;
    let lines = table(&runs);
    let figs = figures::draw_all(&runs, dir, out)?;
    let text = markdown(&runs, &lines, &paper, &paper_file, dir, &figs);
    let file = out.join("REPRODUCTION.md");
    write_atomic(&file, text.as_bytes())?;
    println!(
        "wrote {} ({} runs, {} figures){}",
        file.display(),
        runs.results.len(),
        figs.files.len(),
        if runs.missing.is_empty() {
            String::new()
        } else {
            format!("; {} runs not finished yet", runs.missing.len())
        }
    );
    Ok(())
}

fn markdown(
    runs: &Runs,
    lines: &[Line],
    paper: &PaperTable,
    paper_file: &Path,
    dir: &Path,
    figs: &figures::Drawn,
) -> String {
    let m = &runs.manifest;
    let mut s = String::new();
    let first = runs.results.first();
    let _ = writeln!(s, "# Reproduction of Table I and Fig. 4, 5, 8\n");
    let _ = writeln!(
        s,
        "Written by `tunnelbench report` from the result files in `{}` only; the paper's \
         numbers are read from `{}` ({}). Nothing here is typed in.\n",
        dir.display(),
        paper_file.display(),
        paper.source
    );
    let _ = writeln!(s, "- commit: `{}`", m.commit);
    for p in &m.planners {
        let model = p
            .model_hash
            .as_ref()
            .map(|h| {
                format!(
                    ", model `{}` blake3 `{}`",
                    p.model_file.as_deref().unwrap_or("?"),
                    h.get(..16).unwrap_or(h)
                )
            })
            .unwrap_or_default();
        let shadow = p
            .shadow
            .as_ref()
            .map(|sh| format!(", with a `{sh}` shadow (never charged)"))
            .unwrap_or_default();
        let _ = writeln!(s, "- planner `{}`{model}{shadow}", p.name);
    }
    for w in &m.worlds {
        let _ = writeln!(
            s,
            "- world `{}`: `{}` blake3 `{}`, seeds {:?}",
            w.name,
            w.file,
            w.file_hash.get(..16).unwrap_or(&w.file_hash),
            w.seeds
        );
    }
    let _ = writeln!(
        s,
        "- compute charge: `{}`; machine: {} ({}, {} threads), started {}",
        serde_json::to_value(m.config.compute_charge)
            .map(|v| v.to_string())
            .unwrap_or_default(),
        m.provenance.host,
        m.provenance.cpu,
        m.provenance.threads,
        m.provenance.started_utc
    );
    if let Some(r) = first {
        let _ = writeln!(
            s,
            "- first run's binary: {} on {}",
            r.provenance.commit, r.provenance.os
        );
    }
    if !runs.missing.is_empty() {
        let _ = writeln!(
            s,
            "- **{} of {} runs are not finished**: {}",
            runs.missing.len(),
            m.runs.len(),
            runs.missing.join(", ")
        );
    }
    let _ = writeln!(s, "\n## Table I\n");
    let _ = writeln!(
        s,
        "Ours: mean ± sd over seeds (sd only with two or more). e_r counts the compute charge; \
         'flight' leaves it out; 'near' counts only voxels within {:.0} m of the sensor (the \
         expert's integration range). t_c is the planning call's wall time here; the paper's \
         t_c includes its ROS map upkeep, timed on {}.\n",
        m.config.near_range_m, paper.machine
    );
    let _ = writeln!(
        s,
        "| world | planner | runs | e_r [m³/s] | e_r flight | e_r near | t_c median [ms] | t_c p95 [ms] | N_c | coverage | collisions | paper e_r | paper t_c [s] | paper N_c |"
    );
    let _ = writeln!(
        s,
        "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|"
    );
    let ms = |x: Option<Spread>| {
        x.map(|x| Spread {
            mean: 1e3 * x.mean,
            sd: x.sd.map(|v| 1e3 * v),
            n: x.n,
        })
    };
    for l in lines {
        let reference =
            paper
                .rows
                .iter()
                .find(|r| r.env == l.world)
                .and_then(|r| match l.planner.as_str() {
                    "lb" => Some(r.lb),
                    "gb" => Some(r.gb),
                    _ => None,
                });
        let (pe, pt, pn) = reference.map_or(("–".into(), "–".into(), "–".into()), |c| {
            (
                format!("{:.2}", c.e_r_m3_s),
                format!("{:.3}", c.t_c_s),
                format!("{:.0}", c.n_c),
            )
        });
        let _ = writeln!(
            s,
            "| {} | {} | {} | {} | {} | {} | {} | {} | {} | {} | {} | {pe} | {pt} | {pn} |",
            l.world,
            l.planner,
            l.runs,
            cell(l.e_r, 2),
            cell(l.e_r_flight, 2),
            cell(l.e_r_near, 2),
            cell(ms(l.t_c_median), 1),
            cell(ms(l.t_c_p95), 1),
            cell(l.n_c, 0),
            cell(l.coverage, 3),
            l.collisions,
        );
    }
    for r in paper.rows.iter().filter(|r| !r.simulated) {
        for (name, c) in [("lb", r.lb), ("gb", r.gb)] {
            let _ = writeln!(
                s,
                "| {} (field data, paper only) | {name} | – | – | – | – | – | – | – | – | – | {:.2} | {:.3} | {:.0} |",
                r.label, c.e_r_m3_s, c.t_c_s, c.n_c
            );
        }
    }
    let _ = writeln!(s, "\n### LB against GB, ours and the paper's\n");
    let _ = writeln!(
        s,
        "| world | e_r LB/GB ours | paper | e_r flight LB/GB | e_r near LB/GB | t_c GB/LB ours | paper | N_c LB/GB ours | paper |"
    );
    let _ = writeln!(s, "|---|---|---|---|---|---|---|---|---|");
    for w in &m.worlds {
        let (Some(lb), Some(gb)) = (line(lines, &w.name, "lb"), line(lines, &w.name, "gb")) else {
            continue;
        };
        let p = paper.rows.iter().find(|r| r.env == w.name);
        let _ = writeln!(
            s,
            "| {} | {} | {} | {} | {} | {} | {} | {} | {} |",
            w.name,
            num(ratio(lb.e_r, gb.e_r), 2),
            num(p.map(|p| p.lb.e_r_m3_s / p.gb.e_r_m3_s), 2),
            num(ratio(lb.e_r_flight, gb.e_r_flight), 2),
            num(ratio(lb.e_r_near, gb.e_r_near), 2),
            num(ratio(gb.t_c_median, lb.t_c_median), 0),
            num(p.map(|p| p.gb.t_c_s / p.lb.t_c_s), 0),
            num(ratio(lb.n_c, gb.n_c), 2),
            num(p.map(|p| p.lb.n_c / p.gb.n_c), 2),
        );
    }
    figs.markdown(&mut s, paper);
    let _ = writeln!(s, "\n## What differs from the paper, and why\n");
    differences(&mut s, runs, lines, paper, figs);
    let _ = writeln!(s, "\n## Runs\n");
    let _ = writeln!(
        s,
        "| run | termination | mission [s] | coverage | e_r | N_c | t_c median [ms] | collisions | wall [s] | trajectory |"
    );
    let _ = writeln!(s, "|---|---|---|---|---|---|---|---|---|---|");
    for r in &runs.results {
        let _ = writeln!(
            s,
            "| {} | {} | {:.1} | {:.3} | {:.2} | {} | {:.1} | {} | {:.0} | `{}` |",
            crate::reproduce::run_id(&r.scenario.name, &r.planner, r.seed),
            crate::sweep::termination_name(&r.termination),
            r.mission_time_s,
            r.coverage_fraction,
            r.exploration_rate_m3_s,
            r.paths_planned,
            1e3 * r.compute_time_s.median,
            r.collisions,
            r.wall_time_s,
            r.trajectory_hash.get(..16).unwrap_or(&r.trajectory_hash)
        );
    }
    wall_by_stage(&mut s, runs);
    s
}

/// Each run's wall time by stage of the episode loop, as shares of its wall time (runs of
/// builds that did not time the stages are left out).
fn wall_by_stage(s: &mut String, runs: &Runs) {
    let timed: Vec<&EpisodeResult> = runs
        .results
        .iter()
        .filter(|r| r.wall_time_s > 0.0 && r.wall_by_stage_s.named_s() > 0.0)
        .collect();
    if timed.is_empty() {
        return;
    }
    let _ = writeln!(s, "\n## Where the wall time went\n");
    let _ = writeln!(
        s,
        "Shares of each run's wall time on its episode thread (they add up to 100%); coverage \
         is the episode's wait for the ground-truth integration running on the thread pool \
         beside the flight, whose own time is the last column.\n"
    );
    let names = timed[0].wall_by_stage_s.stages().map(|(name, _)| name);
    let _ = writeln!(
        s,
        "| run | wall [s] | {} | coverage beside [s] |",
        names.join(" | ")
    );
    let _ = writeln!(s, "|---|---|{}---|", "---|".repeat(names.len()));
    for r in timed {
        let w = &r.wall_by_stage_s;
        let shares: Vec<String> = w
            .shares_pct(r.wall_time_s)
            .iter()
            .map(|(_, pct)| format!("{pct:.0}%"))
            .collect();
        let _ = writeln!(
            s,
            "| {} | {:.0} | {} | {:.0} |",
            crate::reproduce::run_id(&r.scenario.name, &r.planner, r.seed),
            r.wall_time_s,
            shares.join(" | "),
            w.coverage_background_s
        );
    }
}

/// The "what differs" list, from the data where it can be.
fn differences(
    s: &mut String,
    runs: &Runs,
    lines: &[Line],
    paper: &PaperTable,
    figs: &figures::Drawn,
) {
    let _ = writeln!(
        s,
        "- **Worlds and volume.** Our worlds are our reconstructions of the paper's, not its \
         meshes, and our explored volume is ground-truth ray coverage out to the LiDAR's {:.0} m. \
         Absolute e_r therefore differs; compare the LB/GB ratios, and the 'near' column, \
         which counts coverage only within {:.0} m (the expert's integration range).",
        runs.manifest.config.lidar.max_range_m, runs.manifest.config.near_range_m
    );
    for w in &runs.manifest.worlds {
        let (Some(lb), Some(gb)) = (line(lines, &w.name, "lb"), line(lines, &w.name, "gb")) else {
            continue;
        };
        let Some(p) = paper.rows.iter().find(|r| r.env == w.name) else {
            continue;
        };
        if let Some(ours) = ratio(lb.e_r, gb.e_r) {
            let theirs = p.lb.e_r_m3_s / p.gb.e_r_m3_s;
            let _ = writeln!(
                s,
                "- **{}: e_r LB/GB {ours:.2} here, {theirs:.2} in the paper** ({}).",
                w.name,
                if (ours - theirs).abs() <= 0.15 * theirs {
                    "within 15%"
                } else if ours > theirs {
                    "LB does relatively better here"
                } else {
                    "LB does relatively worse here"
                }
            );
        }
        if let Some(speed) = ratio(gb.t_c_median, lb.t_c_median) {
            let theirs = p.gb.t_c_s / p.lb.t_c_s;
            let _ = writeln!(
                s,
                "- **{}: GB's iteration takes {speed:.0}x LB's here, {theirs:.0}x in the paper.** \
                 Our GB times only its planning call (the paper's includes ROS and map upkeep) \
                 and our LB iteration includes the range-image projection.",
                w.name
            );
        }
    }
    let lb_seeds: Vec<(&str, usize, usize)> = runs
        .manifest
        .worlds
        .iter()
        .map(|w| {
            let rs: Vec<&EpisodeResult> = runs.of(&w.name, "lb").collect();
            let mut hashes: Vec<&str> = rs.iter().map(|r| r.trajectory_hash.as_str()).collect();
            hashes.sort_unstable();
            hashes.dedup();
            (w.name.as_str(), rs.len(), hashes.len())
        })
        .filter(|(_, n, _)| *n > 1)
        .collect();
    for (w, n, distinct) in lb_seeds {
        let _ = writeln!(
            s,
            "- **{w}: {n} LB runs give {distinct} distinct trajectories.** The policy and the \
             simulator are deterministic and the start pose is the scenario's; the seed moves \
             LB only through the LiDAR's range noise (σ = {} m here) and the measured compute \
             charge, while GB's sampling follows it.",
            runs.manifest.config.lidar.range_noise_std_m
        );
    }
    if let Some(mean) = figs.fig4_paper_worlds_deg {
        let theirs = paper
            .other_figures
            .get("lb_gb_mean_abs_direction_difference_deg")
            .copied();
        let _ = writeln!(
            s,
            "- **Fig. 4: mean angle between LB's and the shadow GB's directions over T and square \
             {mean:.1}° here{}.** \
             The shadow maps the same scans but plans its own exploration from a map LB's \
             flight built, so a GB that would have flown elsewhere disagrees by design.",
            theirs.map_or(String::new(), |t| format!(", {t:.0}° in the paper"))
        );
    }
    let collided: usize = lines.iter().map(|l| l.collisions).sum();
    let _ = writeln!(
        s,
        "- **Collisions: {collided} over {} runs.** The paper reports none for either planner.",
        runs.results.len()
    );
    let _ = writeln!(
        s,
        "- **Not reproduced: the field row** ('Mine real', Lucerne mine): it is field data and \
         no simulation here stands in for it; it is shown as the paper's only."
    );
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn spread_is_mean_and_sample_sd() {
        let s = Spread::of([1.0, 2.0, 3.0]).unwrap();
        assert!((s.mean - 2.0).abs() < 1e-12);
        assert!((s.sd.unwrap() - 1.0).abs() < 1e-12);
        assert_eq!(Spread::of([4.0]).unwrap().sd, None);
        assert!(Spread::of(std::iter::empty()).is_none());
        assert_eq!(Spread::of([1.0, 3.0]).unwrap().text(1), "2.0 ± 1.4");
    }
}
