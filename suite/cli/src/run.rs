//! `tunnelbench run`: one episode of one planner in one scenario, with a progress bar, an
//! atomically written `episode.json` (plus a README of the run) and an optional MCAP log.

use std::io::Write;
use std::path::{Path, PathBuf};

use anyhow::Context;
use clap::{Args, ValueEnum};
use indicatif::{ProgressBar, ProgressStyle};
use mcaplog::{FoxgloveRecorder, McapOptions};
use planning::Planner;
use sim::{ComputeCharge, EpisodeConfig, EpisodeResult, EpisodeSetup};

use crate::BadInput;

/// Planners `run` can fly.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum PlannerKind {
    /// Follow-the-gap: the naive reactive baseline.
    Gap,
    /// The GBPlanner-style expert (local RRG on a voxel map, global repositioning).
    Gb,
    /// The learned policy (an ONNX model, `--model`).
    Lb,
}

/// The flags that configure a planner, shared by `run` and `sweep`.
#[derive(Debug, Args)]
pub struct PlannerFiles {
    /// Planner parameters as YAML (any subset of the planner's config fields; the rest keep
    /// their paper / gbplanner1 defaults).
    #[arg(long)]
    pub planner_config: Option<PathBuf>,
    /// Policy network (ONNX) for `--planner lb` (default: the shipped `models/lbplanner.onnx`).
    #[arg(long)]
    pub model: Option<PathBuf>,
    /// Inference backend for `--planner lb`: `tract` (built in) or the path of a
    /// libonnxruntime shared library (needs a build with `--features onnxruntime`).
    #[arg(long, default_value = "tract")]
    pub backend: String,
}

/// Flags of `tunnelbench run`.
#[derive(Debug, Args)]
pub struct RunArgs {
    /// Scenario YAML file.
    #[arg(long)]
    pub scenario: PathBuf,
    /// Planner to fly.
    #[arg(long, value_enum, default_value = "gap")]
    pub planner: PlannerKind,
    /// The planner's configuration, model and backend.
    #[command(flatten)]
    pub files: PlannerFiles,
    /// Episode seed (default: the scenario's).
    #[arg(long)]
    pub seed: Option<u64>,
    /// Output folder (default: results/<UTC date>-<host>-<scenario>-<planner>-seed<N>).
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Also write an MCAP log (Foxglove) to this file.
    #[arg(long)]
    pub record: Option<PathBuf>,
    /// Keep every k-th LiDAR point in the MCAP log.
    #[arg(long, default_value_t = 4)]
    pub record_point_stride: u32,
    /// Log every k-th LiDAR sweep in the MCAP log (5 = 2 Hz; 1 logs all 10 Hz).
    #[arg(long, default_value_t = 5)]
    pub record_scan_every: u32,
    /// Serve the episode live to Foxglove (WebSocket) while it runs, paced by `--live-speed`;
    /// the same topics as `--record`, which can be given too.
    #[arg(long)]
    pub live: bool,
    /// Port of the live server (Foxglove: "Open connection", ws://localhost:PORT).
    #[arg(long, default_value_t = 8765, requires = "live")]
    pub live_port: u16,
    /// Mission seconds per wall-clock second of the live view (1 = real time, 0 = unpaced).
    #[arg(long, default_value_t = 1.0, requires = "live")]
    pub live_speed: f64,
    /// Mission budget [s] (default: the scenario's).
    #[arg(long, allow_negative_numbers = true)]
    pub budget_s: Option<f64>,
    /// How planning time is charged to the mission: measured, none, or a fixed number of seconds.
    #[arg(long, default_value = "measured", value_parser = parse_charge)]
    pub compute_charge: ComputeCharge,
    /// Run a second planner in the shadow: it maps the same scans and plans at every
    /// iteration without flying or being charged (its direction and cost go into the
    /// iteration records; the reproduction's Fig. 4 compares LB with a GB shadow).
    #[arg(long, value_enum)]
    pub shadow: Option<ShadowKind>,
    /// No progress bar.
    #[arg(long)]
    pub quiet: bool,
}

/// Planners that can run in the shadow.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum ShadowKind {
    /// The GBPlanner-style expert (default configuration, the episode's seed).
    Gb,
}

impl ShadowKind {
    /// A fresh shadow planner for an episode with `seed`.
    pub fn planner(self, seed: u64) -> anyhow::Result<Box<dyn Planner>> {
        match self {
            ShadowKind::Gb => Ok(Box::new(
                gbplanner::GbPlanner::new(gbplanner::GbConfig::default(), seed)
                    .map_err(BadInput::of)?,
            )),
        }
    }
}

/// Episode extras with `shadow` (if any) only watching: mapping and planning beside the
/// flying planner, never taking over (`run --shadow`, the reproduction's Fig. 4).
pub fn watching(shadow: &mut Option<Box<dyn Planner>>) -> sim::Extras<'_> {
    sim::Extras {
        shadow: shadow.as_mut().map(|p| sim::Shadow {
            planner: p.as_mut(),
            take_over: false,
        }),
        sink: None,
        interrupt: None,
    }
}

/// Refuses a `--budget-s` that is not a positive number of seconds.
pub fn check_budget(budget_s: Option<f64>) -> anyhow::Result<()> {
    if budget_s.is_some_and(|b| !(b > 0.0)) {
        return Err(BadInput::msg("--budget-s must be > 0").into());
    }
    let most = scenario::limits::MAX_MISSION_BUDGET_S;
    if budget_s.is_some_and(|b| b > most) {
        return Err(BadInput::msg(format!("--budget-s must be at most {most} s (one day)")).into());
    }
    Ok(())
}

/// Parses `--compute-charge`: `measured`, `none` or seconds >= 0.
pub fn parse_charge(s: &str) -> Result<ComputeCharge, String> {
    match s {
        "measured" => Ok(ComputeCharge::Measured),
        "none" => Ok(ComputeCharge::None),
        other => other
            .parse::<f64>()
            .ok()
            .filter(|v| v.is_finite() && *v >= 0.0)
            .map(ComputeCharge::FixedS)
            .ok_or_else(|| format!("expected `measured`, `none` or seconds >= 0, got `{other}`")),
    }
}

/// Runs the episode the flags describe and writes its results.
pub fn run(args: &RunArgs) -> anyhow::Result<()> {
    let (scenario, world) = crate::load_world(&args.scenario)?;
    let seed = args.seed.unwrap_or(scenario.seed);
    let config = EpisodeConfig {
        budget_s: args.budget_s,
        compute_charge: args.compute_charge,
        ..EpisodeConfig::default()
    };
    check_budget(args.budget_s)?;
    let spec = PlannerSpec::load(args.planner, &args.files)?;
    let (mut planner, planner_config, model_hash) = spec.build(seed)?;
    let provenance = crate::provenance();
    let out = args.out.clone().unwrap_or_else(|| {
        let date = provenance
            .started_utc
            .get(..10)
            .unwrap_or("undated")
            .to_string();
        PathBuf::from("results").join(format!(
            "{date}-{}-{}-{}-seed{seed}",
            provenance.host,
            scenario.name,
            planner.name()
        ))
    });
    let setup = EpisodeSetup {
        provenance,
        planner_config,
        model_hash,
        ..EpisodeSetup::new(&world, &scenario, seed)
    };
    let budget = args.budget_s.unwrap_or(scenario.mission_budget_s);
    let bar = if args.quiet {
        ProgressBar::hidden()
    } else {
        ProgressBar::new(budget.ceil() as u64)
    };
    bar.set_style(
        ProgressStyle::with_template(
            "{spinner} [{elapsed_precise}] {bar:30} {pos}/{len} s mission  {msg}",
        )
        .unwrap_or_else(|_| ProgressStyle::default_bar()),
    );
    // Before the log file exists: a signal from then on ends the episode, never the process.
    let stop = interrupt_flag()?;
    let mut recorder: Box<dyn sim::Recorder> = if args.record.is_some() || args.live {
        let options = McapOptions {
            point_stride: args.record_point_stride.max(1),
            scan_every_n: args.record_scan_every.max(1),
            ..McapOptions::default()
        };
        let mut r = FoxgloveRecorder::new(options);
        if let Some(path) = &args.record {
            r.record_to(path)?;
        }
        if args.live {
            serve_live(&mut r, args)?;
        }
        r.set_metadata("scenario", scenario.name.clone());
        r.set_metadata("planner", planner.name().to_string());
        r.set_metadata("seed", seed.to_string());
        r.set_metadata("commit", setup.provenance.commit.clone());
        Box::new(r)
    } else {
        Box::new(sim::NullRecorder)
    };
    let mut shadow = args.shadow.map(|k| k.planner(seed)).transpose()?;
    let mut extras = watching(&mut shadow);
    extras.interrupt = Some(&*stop);
    let result = sim::run_episode_with(
        setup,
        &config,
        planner.as_mut(),
        recorder.as_mut(),
        extras,
        |p| {
            bar.set_position(p.mission_time_s.min(p.budget_s) as u64);
            bar.set_message(format!(
                "{:.0} m³ explored, {} paths",
                p.explored_volume_m3, p.paths_planned
            ));
        },
    )?;
    bar.finish_and_clear();
    write_results(&out, &result, args)?;
    println!("{}", summary_line(&result, &out));
    println!("{}", stage_line(&result));
    if result.termination == sim::Termination::Interrupted {
        return Err(crate::Interrupted(format!(
            "the episode so far is written whole to {}",
            out.display()
        ))
        .into());
    }
    Ok(())
}

/// A flag SIGINT and SIGTERM set, so that `run` ends its episode as `interrupted`, writes what
/// it has and exits with 130; a second signal exits at once (130), for a user who cannot wait.
fn interrupt_flag() -> anyhow::Result<std::sync::Arc<std::sync::atomic::AtomicBool>> {
    use signal_hook::consts::{SIGINT, SIGTERM};
    let stop = std::sync::Arc::new(std::sync::atomic::AtomicBool::new(false));
    for sig in [SIGINT, SIGTERM] {
        // Registered first, so it sees the flag as the previous signal left it.
        signal_hook::flag::register_conditional_shutdown(sig, 130, std::sync::Arc::clone(&stop))
            .context("installing the signal handler")?;
        signal_hook::flag::register(sig, std::sync::Arc::clone(&stop))
            .context("installing the signal handler")?;
    }
    Ok(stop)
}

/// Starts the live server of `run --live` and tells the user where to connect.
#[cfg(feature = "live")]
fn serve_live(r: &mut FoxgloveRecorder, args: &RunArgs) -> anyhow::Result<()> {
    if !(args.live_speed.is_finite() && args.live_speed >= 0.0) {
        return Err(BadInput::msg(format!(
            "--live-speed must be >= 0 (0 = unpaced), got {}",
            args.live_speed
        ))
        .into());
    }
    let options = mcaplog::LiveOptions {
        port: args.live_port,
        speed: args.live_speed,
        ..mcaplog::LiveOptions::default()
    };
    let url = r.serve_live(&options)?;
    eprintln!(
        "live: serving on {url}; in Foxglove: Open connection → Foxglove WebSocket → {url} \
         (3D panel, display frame `world`)"
    );
    Ok(())
}

/// Without the `live` feature, `--live` is refused with how to get it.
#[cfg(not(feature = "live"))]
fn serve_live(_: &mut FoxgloveRecorder, _: &RunArgs) -> anyhow::Result<()> {
    Err(BadInput::msg(
        "this build has no live view: rebuild with `cargo build --release --features live`",
    )
    .into())
}

/// A planner as the flags describe it, checked once and built per episode.
#[derive(Debug, Clone)]
pub struct PlannerSpec {
    kind: PlannerKind,
    gap: gap::GapConfig,
    gb: gbplanner::GbConfig,
    lb: Option<LbSpec>,
}

/// The learned planner's parts: its config, the model file's bytes and where they came from.
#[derive(Debug, Clone)]
struct LbSpec {
    config: lbplanner::LbConfig,
    bytes: Vec<u8>,
    path: PathBuf,
    backend: lbplanner::Backend,
    hash: String,
}

impl PlannerSpec {
    /// Reads the planner config file (if any) and, for `lb`, the model; checks both by
    /// building one planner, so that bad input fails before any episode runs.
    pub fn load(kind: PlannerKind, files: &PlannerFiles) -> anyhow::Result<Self> {
        let (config_file, model, backend) = (
            files.planner_config.as_deref(),
            files.model.as_deref(),
            files.backend.as_str(),
        );
        if model.is_some() && kind != PlannerKind::Lb {
            return Err(BadInput::msg("--model is only used with --planner lb").into());
        }
        if backend != "tract" && kind != PlannerKind::Lb {
            return Err(BadInput::msg("--backend is only used with --planner lb").into());
        }
        let mut spec = PlannerSpec {
            kind,
            gap: gap::GapConfig::default(),
            gb: gbplanner::GbConfig::default(),
            lb: None,
        };
        match kind {
            PlannerKind::Gap => spec.gap = planner_config(config_file)?,
            PlannerKind::Gb => spec.gb = planner_config(config_file)?,
            PlannerKind::Lb => {
                let shipped;
                let path = match model {
                    Some(path) => path,
                    None => {
                        shipped = shipped_model()?;
                        shipped.as_path()
                    }
                };
                let config = planner_config(config_file)?;
                let bytes = std::fs::read(path).map_err(|e| {
                    BadInput::at(format!("{}: cannot read the model", path.display()), e)
                })?;
                let hash = blake3::hash(&bytes).to_hex().to_string();
                crate::card::check_model(path, &hash)?;
                spec.lb = Some(LbSpec {
                    config,
                    hash,
                    bytes,
                    path: path.to_path_buf(),
                    backend: parse_backend(backend)?,
                });
            }
        }
        spec.build(0)?;
        Ok(spec)
    }

    /// The policy file `lb` flies (empty for the other planners).
    pub fn model_file(&self) -> &Path {
        self.lb
            .as_ref()
            .map_or(Path::new(""), |lb| lb.path.as_path())
    }

    /// A fresh planner for an episode in `scenario`'s world with `seed`, and the episode's
    /// setup recording its configuration, model hash and `provenance`.
    pub fn episode<'w>(
        &self,
        world: &'w world::World,
        scenario: &scenario::Scenario,
        seed: u64,
        provenance: &sim::Provenance,
    ) -> anyhow::Result<(Box<dyn Planner>, EpisodeSetup<'w>)> {
        let (planner, planner_config, model_hash) = self.build(seed)?;
        let setup = EpisodeSetup {
            provenance: provenance.clone(),
            planner_config,
            model_hash,
            ..EpisodeSetup::new(world, scenario, seed)
        };
        Ok((planner, setup))
    }

    /// The planner's name as results record it.
    pub fn name(&self) -> &'static str {
        match self.kind {
            PlannerKind::Gap => "gap",
            PlannerKind::Gb => "gb",
            PlannerKind::Lb => "lb",
        }
    }

    /// A fresh planner for an episode with `seed`: the planner, its configuration as JSON and
    /// the model hash (learned planners only).
    #[allow(clippy::type_complexity)]
    pub fn build(
        &self,
        seed: u64,
    ) -> anyhow::Result<(Box<dyn Planner>, serde_json::Value, Option<String>)> {
        Ok(match (self.kind, &self.lb) {
            (PlannerKind::Gap, _) => (
                Box::new(gap::Gap::new(self.gap.clone()).map_err(BadInput::of)?),
                serde_json::to_value(&self.gap)?,
                None,
            ),
            (PlannerKind::Gb, _) => (
                Box::new(gbplanner::GbPlanner::new(self.gb.clone(), seed).map_err(BadInput::of)?),
                serde_json::to_value(&self.gb)?,
                None,
            ),
            (PlannerKind::Lb, Some(lb)) => {
                let policy =
                    lbplanner::OnnxPolicy::from_bytes(&lb.bytes, &lb.path, lb.backend.clone())
                        .map_err(BadInput::of)?;
                let planner = lbplanner::LbPlanner::with_policy(lb.config.clone(), policy)
                    .map_err(BadInput::of)?;
                (
                    Box::new(planner),
                    serde_json::to_value(&lb.config)?,
                    Some(lb.hash.clone()),
                )
            }
            (PlannerKind::Lb, None) => {
                return Err(BadInput::msg("--planner lb needs --model FILE.onnx").into());
            }
        })
    }
}

/// The shipped policy, relative to the repository root.
pub const SHIPPED_MODEL: &str = "models/lbplanner.onnx";

/// Where `--planner lb` without `--model` finds the shipped policy: `models/lbplanner.onnx`
/// under the working directory (the README's commands run from the repository root), else in
/// the repository this binary was built from.
pub fn shipped_model() -> Result<PathBuf, BadInput> {
    let here = PathBuf::from(SHIPPED_MODEL);
    let repo = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../..")
        .join(SHIPPED_MODEL);
    [here, repo]
        .into_iter()
        .find(|p| p.is_file())
        .map(|p| p.canonicalize().unwrap_or(p))
        .ok_or_else(|| {
            BadInput::msg(format!(
                "--planner lb without --model flies the shipped policy {SHIPPED_MODEL}, which is \
             not here (nor in the repository this binary was built from); pass --model \
             FILE.onnx or make it with `tunnelbench train --config models/lbplanner.train.yaml`"
            ))
        })
}

/// The inference backend a `--backend` flag names: `tract`, or an existing shared library
/// file (ONNX Runtime); anything else is refused here rather than failing to load later.
pub fn parse_backend(flag: &str) -> Result<lbplanner::Backend, BadInput> {
    if flag == "tract" {
        return Ok(lbplanner::Backend::Tract);
    }
    let lib = PathBuf::from(flag);
    if lib.is_file() {
        Ok(lbplanner::Backend::OnnxRuntime(lib))
    } else {
        Err(BadInput::msg(format!(
            "--backend must be `tract` or the path of a libonnxruntime shared library; \
             `{flag}` is neither (no such file)"
        )))
    }
}

/// Reads a planner configuration file (YAML), or the defaults without one.
pub fn planner_config<T: Default + serde::de::DeserializeOwned>(
    file: Option<&Path>,
) -> anyhow::Result<T> {
    let Some(file) = file else {
        return Ok(T::default());
    };
    let text = std::fs::read_to_string(file).map_err(|e| {
        BadInput::at(
            format!("cannot read the planner config {}", file.display()),
            e,
        )
    })?;
    serde_saphyr::from_str(&text).map_err(|e| BadInput::at(file.display().to_string(), e).into())
}

/// The one-line summary printed after a run.
pub fn summary_line(r: &EpisodeResult, out: &Path) -> String {
    format!(
        "{} {} seed {}: {:?} after {:.1} s mission ({:.1} s flight), explored {:.1} m³ ({:.1}% of {:.0} m³), e_r {:.3} m³/s (flight {:.3}), {} paths, plan median {:.3} ms, {} collisions, {:.1}x real time -> {}",
        r.scenario.name,
        r.planner,
        r.seed,
        r.termination,
        r.mission_time_s,
        r.flight_time_s,
        r.explored_volume_m3,
        100.0 * r.coverage_fraction,
        r.scenario.interior_volume_m3,
        r.exploration_rate_m3_s,
        r.exploration_rate_flight_m3_s,
        r.paths_planned,
        1e3 * r.compute_time_s.median,
        r.collisions,
        r.realtime_factor,
        out.join("episode.json").display()
    )
}

/// Where the run's wall time went: each stage's share of the episode's wall time, and the
/// coverage the rayon pool integrated beside them.
pub fn stage_line(r: &EpisodeResult) -> String {
    let w = &r.wall_by_stage_s;
    let stages: Vec<String> = w
        .stages()
        .iter()
        .zip(w.shares_pct(r.wall_time_s))
        .map(|((name, s), (_, pct))| format!("{name} {s:.2} s ({pct:.0}%)"))
        .collect();
    let mut line = format!(
        "wall time {:.2} s by stage: {}",
        r.wall_time_s,
        stages.join(", ")
    );
    if w.coverage_background_s > 0.0 {
        line.push_str(&format!(
            "; coverage on the thread pool beside them {:.2} s",
            w.coverage_background_s
        ));
    }
    if w.mapping_background_s > 0.0 {
        line.push_str(&format!(
            "; mapping on its own thread beside them {:.2} s",
            w.mapping_background_s
        ));
    }
    line
}

/// Writes `bytes` to `path` atomically (a temporary file in the same folder, then rename).
pub fn write_atomic(path: &Path, bytes: &[u8]) -> anyhow::Result<()> {
    let dir = path
        .parent()
        .filter(|p| !p.as_os_str().is_empty())
        .unwrap_or(Path::new("."));
    std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
    let tmp = path.with_extension("part");
    let mut f =
        std::fs::File::create(&tmp).with_context(|| format!("creating {}", tmp.display()))?;
    f.write_all(bytes)
        .and_then(|()| f.sync_all())
        .with_context(|| format!("writing {}", tmp.display()))?;
    std::fs::rename(&tmp, path)
        .with_context(|| format!("renaming {} to {}", tmp.display(), path.display()))?;
    Ok(())
}

fn write_results(out: &Path, r: &EpisodeResult, args: &RunArgs) -> anyhow::Result<()> {
    let json = serde_json::to_vec_pretty(r)?;
    write_atomic(&out.join("episode.json"), &json)?;
    let command: Vec<String> = std::env::args().collect();
    let readme = format!(
        "# {} / {} / seed {}\n\nCommand: `{}`\n\n- commit: {}\n- machine: {} ({}, {} threads, {})\n- started: {}\n- scenario file: {} (blake3 {})\n- MCAP log: {}\n\n{}\n\n{}\n",
        r.scenario.name,
        r.planner,
        r.seed,
        command.join(" "),
        r.provenance.commit,
        r.provenance.host,
        r.provenance.cpu,
        r.provenance.threads,
        r.provenance.os,
        r.provenance.started_utc,
        r.scenario.file,
        r.scenario.file_hash,
        args.record
            .as_ref()
            .map_or("none".to_string(), |p| p.display().to_string()),
        summary_line(r, out),
        stage_line(r),
    );
    write_atomic(&out.join("README.md"), readme.as_bytes())
}
