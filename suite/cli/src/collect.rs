//! Policy data from flown episodes: every planning iteration becomes a dataset sample, flown
//! by the expert (`tunnelbench collect`) or by the novice with the expert in the shadow (the
//! DAgger rounds of `tunnelbench train`), on the training worlds, in parallel episodes.

use std::path::{Path, PathBuf};
use std::sync::Mutex;
use std::sync::atomic::{AtomicUsize, Ordering};

use anyhow::Context;
use clap::Args;
use indicatif::{ProgressBar, ProgressStyle};
use lbplanner::{LabelConfig, RangeImageConfig, Window, candidate_records};
use learn::{Dataset, EpisodeInfo, Sample, WorldFile};
use planning::{Plan, Planner};
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};
use sim::shadow::path_direction;
use sim::{ComputeCharge, EpisodeConfig, EpisodeSetup, Extras, IterationSink, IterationView};

use crate::BadInput;

/// Where and how data is flown. Defaults: the paper's trigger (2 m), 4 seeds per world.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct CollectConfig {
    /// Scenario files to fly (the 14 training tunnels).
    pub scenarios: Vec<PathBuf>,
    /// Episode seeds flown in every world.
    pub seeds: Vec<u64>,
    /// The start yaw is the scenario's turned by a seeded draw in ±this [deg] (0 keeps it),
    /// kept only if the robot box fits there.
    pub start_yaw_spread_deg: f64,
    /// Replan (and record a sample) after this far along a path [m]: the paper's expert was
    /// triggered about every 2 m.
    pub trigger_m: f64,
    /// Mission budget per episode [s]; `None` uses each scenario's.
    pub budget_s: Option<f64>,
    /// Episodes flown at once.
    pub jobs: usize,
}

impl Default for CollectConfig {
    fn default() -> Self {
        CollectConfig {
            scenarios: Vec::new(),
            seeds: vec![1, 2, 3, 4],
            start_yaw_spread_deg: 30.0,
            trigger_m: 2.0,
            budget_s: None,
            jobs: 2,
        }
    }
}

impl CollectConfig {
    /// Checks the ranges (errors name the field).
    pub fn validate(&self) -> Result<(), BadInput> {
        let bad =
            |field: &str, reason: &str| Err(BadInput::msg(format!("collect.{field}: {reason}")));
        if self.scenarios.is_empty() {
            return bad("scenarios", "must list at least one scenario file");
        }
        if self.seeds.is_empty() {
            return bad("seeds", "must list at least one seed");
        }
        if !(self.start_yaw_spread_deg >= 0.0 && self.start_yaw_spread_deg <= 180.0) {
            return bad("start_yaw_spread_deg", "must be in [0, 180]");
        }
        if !(self.trigger_m > 0.0 && self.trigger_m.is_finite()) {
            return bad("trigger_m", "must be finite and > 0");
        }
        if self.budget_s.is_some_and(|b| !(b > 0.0)) {
            return bad("budget_s", "must be > 0");
        }
        if self.jobs == 0 {
            return bad("jobs", "must be at least 1");
        }
        Ok(())
    }
}

/// Who flies the episodes.
#[derive(Clone)]
pub enum Flyer<'a> {
    /// The expert; its own candidates label the samples.
    Expert,
    /// The novice policy (ONNX bytes) with the expert in the shadow: the expert labels the
    /// novice's observations and takes over when the novice's path is not clear.
    Novice {
        /// The policy's ONNX bytes.
        model: &'a [u8],
        /// The policy's configuration.
        config: &'a lbplanner::LbConfig,
    },
}

/// Turns planning iterations into samples.
struct Collector {
    window: Window,
    labels: LabelConfig,
    samples: Vec<Sample>,
    error: Option<String>,
}

impl Collector {
    fn sample(
        &mut self,
        view: &IterationView<'_>,
    ) -> Result<Option<Sample>, lbplanner::LabelError> {
        // The labelling expert: the flying planner alone, or the shadow beside the novice.
        let (expert, novice): (&Plan, Option<&Plan>) = match view.shadow {
            Some(shadow) => (shadow, Some(view.plan)),
            None => (view.plan, None),
        };
        if expert.candidates.is_empty() {
            return Ok(None);
        }
        let pose = view.obs.pose;
        let candidates = candidate_records(&expert.candidates, &pose, self.labels.delta_max_m)?;
        self.window.fill(view.obs.scans);
        let images = self.window.stack(&pose);
        let arc = self.labels.delta_max_m;
        Ok(Some(Sample {
            images: images
                .iter()
                .flat_map(|i| i.as_slice().iter().copied())
                .collect(),
            position_m: pose.position_m.to_array(),
            yaw_rad: pose.yaw_rad,
            velocity_m_s: view.obs.velocity_m_s.to_array(),
            episode: 0,
            mission_time_s: view.obs.time_s,
            candidates,
            expert_direction: path_direction(&pose, &expert.path, arc),
            novice_direction: novice.and_then(|p| path_direction(&pose, &p.path, arc)),
        }))
    }
}

impl IterationSink for Collector {
    fn iteration(&mut self, view: &IterationView<'_>) {
        match self.sample(view) {
            Ok(Some(s)) => self.samples.push(s),
            Ok(None) => {}
            Err(e) => {
                self.error.get_or_insert_with(|| e.to_string());
            }
        }
    }
}

/// The start yaw flown for `seed`: the scenario's turned by a seeded draw within the spread,
/// or the scenario's own when the robot box would touch a wall there.
fn start_yaw(world: &world::World, setup: &EpisodeSetup<'_>, spread_deg: f64, seed: u64) -> f64 {
    let mut rng = ChaCha8Rng::seed_from_u64(seed ^ 0x57A2_7000_0000_0000);
    let offset = if spread_deg > 0.0 {
        rng.random_range(-spread_deg..=spread_deg).to_radians()
    } else {
        0.0
    };
    let turned = planning::Pose::new(
        setup.start.position_m,
        planning::wrap_angle(setup.start.yaw_rad + offset),
    );
    if world.robot_box_touches_wall(&turned, &world::RobotBox::default()) {
        setup.start.yaw_rad
    } else {
        turned.yaw_rad
    }
}

/// blake3 of a scenario file and the mesh it references.
fn world_hash(scenario: &scenario::Scenario) -> String {
    let mut h = blake3::Hasher::new();
    if let Ok(bytes) = std::fs::read(&scenario.path) {
        h.update(&bytes);
    }
    if let scenario::WorldSpec::Mesh(m) = &scenario.world {
        h.update(m.file_hash.as_bytes());
    }
    h.finalize().to_hex().to_string()
}

/// Flies every (world, seed) of `cfg` with `flyer` and returns the samples as one dataset, in
/// job order (so the same inputs give the same dataset whatever the thread timing). Flight is
/// deterministic: planning time is not charged (`compute_charge: none`). With `cache`, each
/// finished episode is written there as its own dataset and read back instead of flown again,
/// so an interrupted collection loses at most the episodes in flight.
pub fn fly(
    cfg: &CollectConfig,
    flyer: &Flyer<'_>,
    expert: &gbplanner::GbConfig,
    labels: &LabelConfig,
    source: &str,
    cache: Option<&Path>,
    bar: &ProgressBar,
) -> anyhow::Result<Dataset> {
    cfg.validate()?;
    let mut worlds = Vec::new();
    for file in &cfg.scenarios {
        worlds.push(crate::load_world(file)?);
    }
    let config = EpisodeConfig {
        compute_charge: ComputeCharge::None,
        budget_s: cfg.budget_s,
        replan_after_m: Some(cfg.trigger_m),
        ..EpisodeConfig::default()
    };
    let jobs: Vec<(usize, u64)> = (0..worlds.len())
        .flat_map(|w| cfg.seeds.iter().map(move |s| (w, *s)))
        .collect();
    bar.set_length(jobs.len() as u64);
    bar.set_position(0);
    let next = AtomicUsize::new(0);
    let done: Mutex<Vec<(usize, anyhow::Result<Dataset>)>> = Mutex::new(Vec::new());
    let provenance = crate::provenance();
    std::thread::scope(|scope| {
        for _ in 0..cfg.jobs.min(jobs.len()) {
            scope.spawn(|| {
                loop {
                    let i = next.fetch_add(1, Ordering::SeqCst);
                    let Some(&(w, seed)) = jobs.get(i) else { break };
                    let (scenario, world) = &worlds[w];
                    let cached =
                        cache.map(|c| c.join(format!("{}-seed{seed}.safetensors", scenario.name)));
                    let outcome = (|| -> anyhow::Result<Dataset> {
                        if let Some(file) = cached.as_ref().filter(|f| f.is_file()) {
                            return Ok(Dataset::read(file).map_err(BadInput::of)?);
                        }
                        let mut setup = EpisodeSetup {
                            provenance: provenance.clone(),
                            planner_config: serde_json::to_value(expert)?,
                            ..EpisodeSetup::new(world, scenario, seed)
                        };
                        let yaw = start_yaw(world, &setup, cfg.start_yaw_spread_deg, seed);
                        setup.start.yaw_rad = yaw;
                        let mut collector = Collector {
                            window: Window::new(RangeImageConfig::default())
                                .map_err(BadInput::of)?,
                            labels: labels.clone(),
                            samples: Vec::new(),
                            error: None,
                        };
                        let mut gb: Box<dyn Planner> = Box::new(
                            gbplanner::GbPlanner::new(expert.clone(), seed)
                                .map_err(BadInput::of)?,
                        );
                        let result = match flyer {
                            Flyer::Expert => sim::run_episode_with(
                                setup,
                                &config,
                                gb.as_mut(),
                                &mut sim::NullRecorder,
                                Extras {
                                    shadow: None,
                                    sink: Some(&mut collector),
                                    interrupt: None,
                                },
                                |_| {},
                            ),
                            Flyer::Novice { model, config: lb } => {
                                let policy = lbplanner::OnnxPolicy::from_bytes(
                                    model,
                                    Path::new("novice.onnx"),
                                    lbplanner::Backend::Tract,
                                )?;
                                let mut novice =
                                    lbplanner::LbPlanner::with_policy((*lb).clone(), policy)?;
                                sim::run_episode_with(
                                    setup,
                                    &config,
                                    &mut novice,
                                    &mut sim::NullRecorder,
                                    Extras {
                                        shadow: Some(sim::Shadow {
                                            planner: gb.as_mut(),
                                            take_over: true,
                                        }),
                                        sink: Some(&mut collector),
                                        interrupt: None,
                                    },
                                    |_| {},
                                )
                            }
                        }
                        .with_context(|| format!("{} seed {seed}", scenario.name))?;
                        if let Some(e) = collector.error {
                            anyhow::bail!("{} seed {seed}: labelling failed: {e}", scenario.name);
                        }
                        let mut d = Dataset::new(
                            env!("TUNNELBENCH_COMMIT"),
                            serde_json::to_value(expert)?,
                            labels.clone(),
                        );
                        d.header.worlds.push(WorldFile {
                            name: scenario.name.clone(),
                            file: scenario.path.display().to_string(),
                            hash: world_hash(scenario),
                        });
                        d.header.episodes.push(EpisodeInfo {
                            world: 0,
                            seed,
                            start_yaw_rad: yaw,
                            source: source.to_string(),
                            termination: format!("{:?}", result.termination).to_lowercase(),
                            coverage_fraction: result.coverage_fraction,
                            samples: collector.samples.len(),
                            take_overs: result.shadow.as_ref().map(|s| s.take_overs),
                            iterations: result.iterations.len(),
                        });
                        d.samples = collector.samples;
                        if let Some(file) = &cached {
                            d.write(file)?;
                        }
                        Ok(d)
                    })();
                    // A cached file holds one episode of one world; one that does not is
                    // reported by the read below, never indexed blindly here.
                    if let Ok(d) = &outcome
                        && let (Some(e), Some(w)) =
                            (d.header.episodes.first(), d.header.worlds.first())
                    {
                        let msg = format!(
                            "{} seed {}: {} samples, {} coverage {:.3}",
                            w.name, e.seed, e.samples, e.termination, e.coverage_fraction
                        );
                        if bar.is_hidden() {
                            // No terminal (a log file, CI): one line per episode instead.
                            eprintln!("{source} episode done: {msg}");
                        }
                        bar.set_message(msg);
                    }
                    done.lock()
                        .unwrap_or_else(|e| e.into_inner())
                        .push((i, outcome));
                    bar.inc(1);
                }
            });
        }
    });
    let mut done = done.into_inner().unwrap_or_else(|e| e.into_inner());
    done.sort_by_key(|(i, _)| *i);
    let mut all = Dataset::new(
        env!("TUNNELBENCH_COMMIT"),
        serde_json::to_value(expert)?,
        labels.clone(),
    );
    for (_, d) in done {
        all.extend(d?);
    }
    Ok(all)
}

/// Flags of `tunnelbench collect`.
#[derive(Debug, Args)]
pub struct CollectArgs {
    /// Scenario files to fly.
    #[arg(required = true)]
    pub scenarios: Vec<PathBuf>,
    /// Seeds, e.g. `1..4` or `1,2,5`.
    #[arg(long, default_value = "1..4", value_parser = crate::sweep::parse_seeds)]
    pub seeds: crate::sweep::Seeds,
    /// Episodes at once.
    #[arg(long, default_value_t = 2)]
    pub jobs: usize,
    /// Mission budget per episode [s] (default: each scenario's).
    #[arg(long)]
    pub budget_s: Option<f64>,
    /// The expert's parameters (YAML; the rest keep their defaults).
    #[arg(long)]
    pub planner_config: Option<PathBuf>,
    /// Output dataset (safetensors).
    #[arg(short, long, default_value = "expert.safetensors")]
    pub out: PathBuf,
}

/// `tunnelbench collect`: expert data on the given worlds.
pub fn collect(args: &CollectArgs) -> anyhow::Result<()> {
    let cfg = CollectConfig {
        scenarios: args.scenarios.clone(),
        seeds: args.seeds.0.clone(),
        budget_s: args.budget_s,
        jobs: args.jobs,
        ..CollectConfig::default()
    };
    let expert: gbplanner::GbConfig = crate::run::planner_config(args.planner_config.as_deref())?;
    let bar = progress_bar("episodes");
    let t = std::time::Instant::now();
    let mut data = fly(
        &cfg,
        &Flyer::Expert,
        &expert,
        &LabelConfig::default(),
        "expert",
        None,
        &bar,
    )?;
    bar.finish_and_clear();
    data.write(&args.out)?;
    let wall = t.elapsed().as_secs_f64();
    println!(
        "{} samples ({} after augmentation) from {} episodes in {:.0} s ({:.2} samples/s) -> {}",
        data.header.counts.samples,
        data.header.counts.augmented,
        data.header.episodes.len(),
        wall,
        data.header.counts.samples as f64 / wall.max(1e-9),
        args.out.display()
    );
    Ok(())
}

/// A progress bar counting `what`.
pub fn progress_bar(what: &str) -> ProgressBar {
    let bar = ProgressBar::new(0);
    bar.set_style(
        ProgressStyle::with_template(&format!(
            "{{spinner}} [{{elapsed_precise}}] {{bar:30}} {{pos}}/{{len}} {what} (ETA {{eta}})  {{msg}}"
        ))
        .unwrap_or_else(|_| ProgressStyle::default_bar()),
    );
    bar
}
