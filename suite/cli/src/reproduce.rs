//! `tunnelbench reproduce` and `tunnelbench merge`: the evaluation worlds x planners x seeds
//! of Table I, one `episode.json` per run under a folder whose `manifest.json` fixes the inputs.
//!
//! A run counts as finished only when its file parses whole and matches the manifest, so an
//! interrupted reproduction restarts where it was; `--shard i/n` flies a deterministic slice.

use std::path::{Path, PathBuf};
use std::sync::Mutex;
use std::sync::atomic::{AtomicUsize, Ordering};

use anyhow::Context;
use clap::Args;
use indicatif::{ProgressBar, ProgressStyle};
use serde::{Deserialize, Serialize};
use sim::{ComputeCharge, EpisodeConfig, EpisodeResult, EpisodeSetup};

use crate::BadInput;
use crate::run::{PlannerFiles, PlannerKind, PlannerSpec, parse_charge, write_atomic};
use crate::sweep::{Seeds, parse_seeds};

/// The manifest's format name and version.
pub const MANIFEST_FORMAT: &str = "tunnelbench-reproduce";
/// Bumped when the manifest's meaning changes.
pub const MANIFEST_VERSION: u32 = 1;
/// The manifest's file name in a reproduction folder.
pub const MANIFEST: &str = "manifest.json";

/// Flags of `tunnelbench reproduce`.
#[derive(Debug, Args)]
pub struct ReproduceArgs {
    /// Worlds: names under `scenarios/eval/` or scenario files, comma separated; `all` is the
    /// three of Table I. The default pair finishes within 10 minutes on a 2-core machine; the
    /// mine's GB run alone takes 20-30 minutes there.
    #[arg(
        long,
        value_delimiter = ',',
        default_value = "t-junction,square-circuit"
    )]
    pub worlds: Vec<String>,
    /// Planners, comma separated (`lb` flies with a GB shadow for Fig. 4).
    #[arg(long, value_delimiter = ',', default_value = "lb,gb,gap")]
    pub planners: Vec<PlannerKind>,
    /// Seeds, as for `sweep` (`1-5`, `1,3`); default: each world's own scenario seed.
    #[arg(long, value_parser = parse_seeds)]
    pub seeds: Option<Seeds>,
    /// Output folder (default: results/<UTC date>-<host>-reproduce).
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Fly only slice `i` of `n` (0 <= i < n, runs taken round-robin in the manifest's order),
    /// e.g. `--shard $SLURM_ARRAY_TASK_ID/$SLURM_ARRAY_TASK_COUNT` with `--array=0-(n-1)`.
    #[arg(long, value_parser = parse_shard)]
    pub shard: Option<Shard>,
    /// Episodes run at once.
    #[arg(long, default_value_t = 2)]
    pub jobs: usize,
    /// The policy file for `lb` (default: the shipped model).
    #[arg(long)]
    pub model: Option<PathBuf>,
    /// How planning time is charged: measured, none (deterministic flight, for CI), or seconds.
    #[arg(long, default_value = "measured", value_parser = parse_charge)]
    pub compute_charge: ComputeCharge,
    /// Mission budget [s] for every run (default: each world's own; shorter budgets are for
    /// smoke tests, not for Table I).
    #[arg(long)]
    pub budget_s: Option<f64>,
    /// Fly `lb` without the GB shadow (no Fig. 4 data; faster).
    #[arg(long)]
    pub no_shadow: bool,
    /// Write the report (`REPRODUCTION.md` and figures) into the folder when the runs are done.
    #[arg(long, default_value_t = true, action = clap::ArgAction::Set)]
    pub report: bool,
}

/// Slice `index` of `count`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub struct Shard {
    /// 0-based slice.
    pub index: usize,
    /// Number of slices.
    pub count: usize,
}

fn parse_shard(s: &str) -> Result<Shard, String> {
    let bad = || format!("`{s}` is not a shard like 0/4 (slice i of n, 0 <= i < n)");
    let (i, n) = s.split_once('/').ok_or_else(bad)?;
    let index: usize = i.trim().parse().map_err(|_| bad())?;
    let count: usize = n.trim().parse().map_err(|_| bad())?;
    if count == 0 || index >= count {
        return Err(bad());
    }
    Ok(Shard { index, count })
}

/// One world of the manifest.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct WorldEntry {
    /// Scenario name.
    pub name: String,
    /// Scenario file as given.
    pub file: String,
    /// blake3 of the scenario file.
    pub file_hash: String,
    /// blake3 of its mesh file, if it has one.
    pub mesh_file_hash: Option<String>,
    /// Seeds flown in this world.
    pub seeds: Vec<u64>,
}

/// One planner of the manifest with its configuration as flown.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PlannerEntry {
    /// `lb`, `gb` or `gap`.
    pub name: String,
    /// The planner's configuration.
    pub config: serde_json::Value,
    /// The policy file's blake3 (`lb`).
    pub model_hash: Option<String>,
    /// The policy file (`lb`).
    pub model_file: Option<String>,
    /// Planner run in the shadow (`gb` for `lb`, for Fig. 4), never charged.
    pub shadow: Option<String>,
}

/// What fixes a reproduction's inputs: two folders with equal manifests (shard and
/// provenance aside) hold runs of one reproduction.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Manifest {
    /// [`MANIFEST_FORMAT`].
    pub format: String,
    /// [`MANIFEST_VERSION`].
    pub version: u32,
    /// Commit of the binary (with `-dirty` for uncommitted code).
    pub commit: String,
    /// Worlds in order.
    pub worlds: Vec<WorldEntry>,
    /// Planners in order.
    pub planners: Vec<PlannerEntry>,
    /// Episode configuration of every run.
    pub config: EpisodeConfig,
    /// Every run of the reproduction (all shards), in order: `<world>-<planner>-seed<s>`.
    pub runs: Vec<String>,
    /// The slice this folder flew (`None`: all, or merged).
    pub shard: Option<Shard>,
    /// Machine and start time of the first invocation that wrote this folder.
    pub provenance: sim::Provenance,
}

impl Manifest {
    /// The manifest without what may differ between shards of one reproduction.
    /// Files count by their hashes, not by where they were read from (shards of one
    /// reproduction may run in different checkouts).
    fn identity(&self) -> Manifest {
        let mut m = Manifest {
            shard: None,
            provenance: sim::Provenance::default(),
            ..self.clone()
        };
        for w in &mut m.worlds {
            w.file.clear();
        }
        for p in &mut m.planners {
            p.model_file = None;
        }
        m
    }

    /// Reads `dir/manifest.json`, refusing a file of another format or version.
    pub fn read(dir: &Path) -> anyhow::Result<Manifest> {
        let file = dir.join(MANIFEST);
        let bytes = std::fs::read(&file)
            .map_err(|e| BadInput::at(format!("{}: cannot read", file.display()), e))?;
        let m: Manifest = serde_json::from_slice(&bytes).map_err(|e| {
            BadInput::msg(format!(
                "{}: not a reproduction manifest (line {}, column {}): {e}",
                file.display(),
                e.line(),
                e.column()
            ))
        })?;
        if m.format != MANIFEST_FORMAT || m.version != MANIFEST_VERSION {
            return Err(BadInput::msg(format!(
                "{}: format `{}` version {}, this build reads `{MANIFEST_FORMAT}` version \
                 {MANIFEST_VERSION}",
                file.display(),
                m.format,
                m.version
            ))
            .into());
        }
        Ok(m)
    }

    /// The first field in which `other` is another reproduction than `self`.
    fn differs(&self, other: &Manifest) -> Option<&'static str> {
        let (a, b) = (self.identity(), other.identity());
        [
            ("commit", a.commit != b.commit),
            (
                "worlds (names, files or hashes, seeds)",
                a.worlds != b.worlds,
            ),
            (
                "planners (configurations or model)",
                a.planners != b.planners,
            ),
            ("episode configuration", a.config != b.config),
            ("run list", a.runs != b.runs),
        ]
        .into_iter()
        .find(|(_, d)| *d)
        .map(|(what, _)| what)
    }

    /// The runs of `shard` (all without one).
    fn shard_runs(&self, shard: Option<Shard>) -> Vec<usize> {
        (0..self.runs.len())
            .filter(|i| shard.is_none_or(|s| i % s.count == s.index))
            .collect()
    }
}

/// Why `r` is not the run `id` of `m` (another world, planner, seed, world version, model,
/// planner or episode configuration, or commit), if it is not.
pub fn mismatch(m: &Manifest, id: &str, r: &EpisodeResult) -> Option<String> {
    let world = m.worlds.iter().find(|w| w.name == r.scenario.name);
    let planner = m.planners.iter().find(|p| p.name == r.planner);
    let why = if run_id(&r.scenario.name, &r.planner, r.seed) != id {
        format!(
            "it is a run of {} / {} / seed {}",
            r.scenario.name, r.planner, r.seed
        )
    } else if r.provenance.commit != m.commit {
        format!(
            "flown by commit {}, the manifest's is {}",
            r.provenance.commit, m.commit
        )
    } else if world.is_none_or(|w| {
        w.file_hash != r.scenario.file_hash || w.mesh_file_hash != r.scenario.mesh_file_hash
    }) {
        "flown in another version of the world".to_string()
    } else if planner.is_none_or(|p| p.config != r.planner_config || p.model_hash != r.model_hash) {
        "flown with another planner configuration or model".to_string()
    } else if r.config != m.config {
        "flown with another episode configuration".to_string()
    } else {
        return None;
    };
    Some(why)
}

/// Run folder name.
pub fn run_id(world: &str, planner: &str, seed: u64) -> String {
    format!("{world}-{planner}-seed{seed}")
}

/// A scenario file for a `--worlds` entry: a path, or a name under `scenarios/eval/`.
fn world_file(entry: &str) -> anyhow::Result<PathBuf> {
    let as_path = PathBuf::from(entry);
    if entry.ends_with(".yaml") || entry.ends_with(".yml") {
        return Ok(as_path);
    }
    let named = Path::new("scenarios/eval").join(format!("{entry}.yaml"));
    let repo = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../..")
        .join(&named);
    [named.clone(), repo]
        .into_iter()
        .find(|p| p.is_file())
        .ok_or_else(|| {
            BadInput::msg(format!(
                "--worlds: `{entry}` is neither a scenario file nor a world under \
                 scenarios/eval/ (no {})",
                named.display()
            ))
            .into()
        })
}

/// The planner specs and their manifest entries.
fn planners(args: &ReproduceArgs) -> anyhow::Result<Vec<(PlannerSpec, PlannerEntry)>> {
    let mut out: Vec<(PlannerSpec, PlannerEntry)> = Vec::new();
    for kind in &args.planners {
        let files = PlannerFiles {
            planner_config: None,
            model: args.model.clone().filter(|_| *kind == PlannerKind::Lb),
            backend: "tract".into(),
        };
        let spec = PlannerSpec::load(*kind, &files)?;
        if out.iter().any(|(s, _)| s.name() == spec.name()) {
            return Err(BadInput::msg(format!("--planners names `{}` twice", spec.name())).into());
        }
        let (_, config, model_hash) = spec.build(0)?;
        let lb = *kind == PlannerKind::Lb;
        let entry = PlannerEntry {
            name: spec.name().into(),
            config,
            model_hash,
            model_file: lb.then(|| spec.model_file().display().to_string()),
            shadow: (lb && !args.no_shadow).then(|| "gb".to_string()),
        };
        out.push((spec, entry));
    }
    if out.is_empty() {
        return Err(BadInput::msg("--planners is empty").into());
    }
    Ok(out)
}

/// `tunnelbench reproduce`.
pub fn reproduce(args: &ReproduceArgs) -> anyhow::Result<()> {
    if args.jobs == 0 {
        return Err(BadInput::msg("--jobs must be at least 1").into());
    }
    let mut worlds = Vec::new();
    let entries: Vec<String> = if args.worlds.iter().any(|w| w == "all") {
        ["t-junction", "square-circuit", "mine"]
            .map(String::from)
            .to_vec()
    } else {
        args.worlds.clone()
    };
    for entry in &entries {
        let file = world_file(entry)?;
        let (scenario, world) = crate::load_world(&file)?;
        if worlds
            .iter()
            .any(|(s, _): &(scenario::Scenario, world::World)| s.name == scenario.name)
        {
            return Err(BadInput::msg(format!("--worlds names `{}` twice", scenario.name)).into());
        }
        worlds.push((scenario, world));
    }
    let planners = planners(args)?;
    let provenance = crate::provenance();
    crate::run::check_budget(args.budget_s)?;
    let config = EpisodeConfig {
        compute_charge: args.compute_charge,
        budget_s: args.budget_s,
        ..EpisodeConfig::default()
    };
    let mut manifest = Manifest {
        format: MANIFEST_FORMAT.into(),
        version: MANIFEST_VERSION,
        commit: provenance.commit.clone(),
        worlds: Vec::new(),
        planners: planners.iter().map(|(_, e)| e.clone()).collect(),
        config: config.clone(),
        runs: Vec::new(),
        shard: args.shard,
        provenance: provenance.clone(),
    };
    // Runs in a fixed order: world, planner, seed.
    let mut jobs: Vec<(usize, usize, u64)> = Vec::new();
    for (w, (scenario, world)) in worlds.iter().enumerate() {
        let seeds = args
            .seeds
            .as_ref()
            .map_or_else(|| vec![scenario.seed], |s| s.0.clone());
        let setup = EpisodeSetup::new(world, scenario, 0);
        manifest.worlds.push(WorldEntry {
            name: scenario.name.clone(),
            file: scenario.path.display().to_string(),
            file_hash: setup.scenario.file_hash.clone(),
            mesh_file_hash: setup.scenario.mesh_file_hash.clone(),
            seeds: seeds.clone(),
        });
        for (p, (_, entry)) in planners.iter().enumerate() {
            for &seed in &seeds {
                manifest
                    .runs
                    .push(run_id(&scenario.name, &entry.name, seed));
                jobs.push((w, p, seed));
            }
        }
    }
    let out = args.out.clone().unwrap_or_else(|| {
        let date = provenance.started_utc.get(..10).unwrap_or("undated");
        PathBuf::from("results").join(format!("{date}-{}-reproduce", provenance.host))
    });
    if out.join(MANIFEST).is_file() {
        let there = Manifest::read(&out)?;
        if let Some(what) = there.differs(&manifest) {
            return Err(BadInput::msg(format!(
                "{} holds another reproduction (its {what} differs from this one's, commit {} \
                 there, {} here): pass another --out, or remove the folder",
                out.display(),
                there.commit,
                manifest.commit
            ))
            .into());
        }
        if there.shard != manifest.shard {
            return Err(BadInput::msg(format!(
                "{} holds shard {:?} of this reproduction, not {:?}: give each shard its own \
                 --out and join them with `tunnelbench merge`",
                out.display(),
                there.shard,
                manifest.shard
            ))
            .into());
        }
        manifest.provenance = there.provenance;
    }
    write_atomic(&out.join(MANIFEST), &serde_json::to_vec_pretty(&manifest)?)?;
    if manifest.commit.ends_with("-dirty") {
        eprintln!(
            "warning: this build's commit is `{}`: runs kept from an earlier invocation may \
             come from other uncommitted code; results meant to be cited need a clean build",
            manifest.commit
        );
    }
    let mine = manifest.shard_runs(args.shard);
    let bar = ProgressBar::new(mine.len() as u64);
    bar.set_style(
        ProgressStyle::with_template(
            "{spinner} [{elapsed_precise}] {bar:30} {pos}/{len} runs  {msg}",
        )
        .unwrap_or_else(|_| ProgressStyle::default_bar()),
    );
    let started = std::time::Instant::now();
    let next = AtomicUsize::new(0);
    let kept = AtomicUsize::new(0);
    let failures: Mutex<Vec<(String, anyhow::Error)>> = Mutex::new(Vec::new());
    std::thread::scope(|scope| {
        for _ in 0..args.jobs.min(mine.len()) {
            scope.spawn(|| {
                while let Some(&i) = mine.get(next.fetch_add(1, Ordering::SeqCst)) {
                    let (w, p, seed) = jobs[i];
                    let id = &manifest.runs[i];
                    let (scenario, world) = &worlds[w];
                    let (spec, entry) = &planners[p];
                    match fly(
                        world,
                        scenario,
                        spec,
                        entry,
                        seed,
                        &config,
                        &provenance,
                        &out.join(id),
                    ) {
                        Ok(Flown::Kept) => {
                            kept.fetch_add(1, Ordering::SeqCst);
                            bar.set_message(format!("{id}: kept"));
                        }
                        Ok(Flown::Now(r)) => bar.set_message(format!(
                            "{id}: {:.3} coverage, e_r {:.2}, {:.0} s wall",
                            r.coverage_fraction, r.exploration_rate_m3_s, r.wall_time_s
                        )),
                        Err(e) => failures
                            .lock()
                            .unwrap_or_else(|e| e.into_inner())
                            .push((id.clone(), e)),
                    }
                    bar.inc(1);
                }
            });
        }
    });
    bar.finish_and_clear();
    let failures = failures.into_inner().unwrap_or_else(|e| e.into_inner());
    let kept = kept.into_inner();
    println!(
        "{} runs in {} ({} flown, {} kept from before) in {:.0} s with {} jobs",
        mine.len(),
        out.display(),
        mine.len() - kept - failures.len(),
        kept,
        started.elapsed().as_secs_f64(),
        args.jobs
    );
    if let Some((id, e)) = failures.into_iter().next() {
        return Err(e.context(format!("run {id} failed")));
    }
    if args.report && args.shard.is_none() {
        crate::report::report(&out, &out)?;
    }
    Ok(())
}

enum Flown {
    Kept,
    Now(Box<EpisodeResult>),
}

/// Flies one run into `dir`, unless a whole result of the same inputs is there.
#[allow(clippy::too_many_arguments)]
fn fly(
    world: &world::World,
    scenario: &scenario::Scenario,
    spec: &PlannerSpec,
    entry: &PlannerEntry,
    seed: u64,
    config: &EpisodeConfig,
    provenance: &sim::Provenance,
    dir: &Path,
) -> anyhow::Result<Flown> {
    let (mut planner, setup) = spec.episode(world, scenario, seed, provenance)?;
    // A run is kept only from the same commit (under `-dirty`, `reproduce` warns that the
    // code may have changed between invocations without the commit saying so).
    if let Some(done) = crate::sweep::finished(dir, &setup, config, spec.name())
        && done.provenance.commit == provenance.commit
        && done.shadow.is_some() == entry.shadow.is_some()
    {
        drop(done);
        return Ok(Flown::Kept);
    }
    let mut shadow = entry
        .shadow
        .as_ref()
        .map(|_| crate::run::ShadowKind::Gb.planner(seed))
        .transpose()?;
    let extras = crate::run::watching(&mut shadow);
    let result = sim::run_episode_with(
        setup,
        config,
        planner.as_mut(),
        &mut sim::NullRecorder,
        extras,
        |_| {},
    )
    .with_context(|| format!("{} {} seed {seed}", scenario.name, spec.name()))?;
    write_atomic(
        &dir.join("episode.json"),
        &serde_json::to_vec_pretty(&result)?,
    )?;
    Ok(Flown::Now(Box::new(result)))
}

/// Flags of `tunnelbench merge`.
#[derive(Debug, Args)]
pub struct MergeArgs {
    /// Shard folders of one reproduction.
    #[arg(required = true)]
    pub shards: Vec<PathBuf>,
    /// The merged folder (written; must not hold another reproduction).
    #[arg(long)]
    pub out: PathBuf,
    /// Write the report into the merged folder.
    #[arg(long, default_value_t = true, action = clap::ArgAction::Set)]
    pub report: bool,
}

/// `tunnelbench merge`: joins shard folders into one, refusing folders of different
/// reproductions and runs that are missing or given twice with different results.
pub fn merge(args: &MergeArgs) -> anyhow::Result<()> {
    let manifests = args
        .shards
        .iter()
        .map(|d| Manifest::read(d))
        .collect::<anyhow::Result<Vec<_>>>()?;
    let first = &manifests[0];
    for (m, dir) in manifests.iter().zip(&args.shards).skip(1) {
        if let Some(what) = first.differs(m) {
            return Err(BadInput::msg(format!(
                "{} and {} are shards of different reproductions: their {what} differs",
                args.shards[0].display(),
                dir.display()
            ))
            .into());
        }
    }
    if args.out.join(MANIFEST).is_file() {
        let there = Manifest::read(&args.out)?;
        if let Some(what) = there.differs(first) {
            return Err(BadInput::msg(format!(
                "{} holds another reproduction (its {what} differs): merge into a new folder",
                args.out.display()
            ))
            .into());
        }
    }
    // Every run found, checked against the manifest, before anything is written.
    let mut chosen: Vec<(&str, Vec<u8>)> = Vec::new();
    let mut missing = Vec::new();
    for id in &first.runs {
        let mut found: Option<(Vec<u8>, EpisodeResult, &Path)> = None;
        for dir in &args.shards {
            let file = dir.join(id).join("episode.json");
            let Ok(bytes) = std::fs::read(&file) else {
                continue;
            };
            let r: EpisodeResult = serde_json::from_slice(&bytes).map_err(|_| {
                BadInput::msg(format!(
                    "{}: not a whole episode.json (an interrupted shard? re-run it)",
                    file.display()
                ))
            })?;
            if let Some(why) = mismatch(first, id, &r) {
                return Err(BadInput::msg(format!(
                    "{}: not run {id} of this reproduction: {why}",
                    file.display()
                ))
                .into());
            }
            match &found {
                // The same run twice must be the same flight (wall times may differ).
                Some((_, r0, at))
                    if r0.trajectory_hash != r.trajectory_hash
                        || r0.exploration_rate_m3_s != r.exploration_rate_m3_s =>
                {
                    return Err(BadInput::msg(format!(
                        "run {id} is in {} and {} with different results",
                        at.display(),
                        dir.display()
                    ))
                    .into());
                }
                Some(_) => {}
                None => found = Some((bytes, r, dir.as_path())),
            }
        }
        match found {
            Some((bytes, _, _)) => chosen.push((id.as_str(), bytes)),
            None => missing.push(id.as_str()),
        }
    }
    if !missing.is_empty() {
        return Err(BadInput::msg(format!(
            "{} of {} runs are in none of the shards: {}",
            missing.len(),
            first.runs.len(),
            missing.join(", ")
        ))
        .into());
    }
    let copied = chosen.len();
    for (id, bytes) in &chosen {
        write_atomic(&args.out.join(id).join("episode.json"), bytes)?;
    }
    let merged = Manifest {
        shard: None,
        ..first.clone()
    };
    write_atomic(
        &args.out.join(MANIFEST),
        &serde_json::to_vec_pretty(&merged)?,
    )?;
    println!(
        "merged {} shard folders: {copied} runs -> {}",
        args.shards.len(),
        args.out.display()
    );
    if args.report {
        crate::report::report(&args.out, &args.out)?;
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn shards_parse_and_partition_the_runs() {
        assert_eq!(parse_shard("1/3").unwrap(), Shard { index: 1, count: 3 });
        assert!(parse_shard("3/3").is_err());
        assert!(parse_shard("0/0").is_err());
        assert!(parse_shard("x").is_err());
        let m = Manifest {
            format: MANIFEST_FORMAT.into(),
            version: MANIFEST_VERSION,
            commit: "c".into(),
            worlds: vec![],
            planners: vec![],
            config: EpisodeConfig::default(),
            runs: (0..7).map(|i| format!("r{i}")).collect(),
            shard: None,
            provenance: sim::Provenance::default(),
        };
        let mut all: Vec<usize> = (0..3)
            .flat_map(|index| m.shard_runs(Some(Shard { index, count: 3 })))
            .collect();
        all.sort_unstable();
        assert_eq!(all, m.shard_runs(None));
        let other = Manifest {
            commit: "d".into(),
            ..m.clone()
        };
        assert_eq!(m.differs(&other), Some("commit"));
        let shard = Manifest {
            shard: Some(Shard { index: 0, count: 2 }),
            ..m.clone()
        };
        assert_eq!(m.differs(&shard), None);
    }
}
