//! The `tunnelbench` command line: validate scenarios, render them, run episodes and seed
//! sweeps, make and inspect policy files, gate results against a baseline.
//! Exit status: 0 success, 1 failure while running, 2 bad input (scenario, config, flags).

mod card;
mod collect;
mod gate;
mod model;
mod render;
mod report;
mod reproduce;
mod run;
mod sweep;
mod train;

use std::path::PathBuf;
use std::process::ExitCode;

use clap::{Parser, Subcommand};

/// This machine, now, and the binary's commit and build, for a result's provenance.
fn provenance() -> sim::Provenance {
    sim::Provenance::detect(env!("TUNNELBENCH_COMMIT"), env!("TUNNELBENCH_BUILD"))
}

/// tunnelbench: autonomous subterranean exploration benchmarks for aerial robots.
#[derive(Debug, Parser)]
#[command(name = "tunnelbench", version, about)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Debug, Subcommand)]
enum Command {
    /// Check scenario files: schema, geometry, mesh files and the start pose.
    Validate {
        /// Scenario YAML files.
        #[arg(required = true)]
        files: Vec<PathBuf>,
    },
    /// Draw a top view and a side view of a scenario's world with the start pose.
    Render {
        /// Scenario YAML file.
        file: PathBuf,
        /// Output PNG.
        #[arg(short, long, default_value = "world.png")]
        out: PathBuf,
        /// Draw the flown trajectory of a run over both views: its `episode.json` or its run
        /// folder (repeat for several runs, e.g. `--trajectory lb-run --trajectory gb-run`).
        #[arg(long)]
        trajectory: Vec<PathBuf>,
    },
    /// Fly one episode and write `episode.json` (and optionally an MCAP log).
    Run(run::RunArgs),
    /// Fly one planner over scenario files x seeds (in parallel) and print the seed table.
    Sweep(sweep::SweepArgs),
    /// Fly the expert on training worlds and write its samples as a dataset (safetensors).
    Collect(collect::CollectArgs),
    /// Make the shipped policy from nothing: expert data, training, DAgger, export, model card.
    Train(train::TrainArgs),
    /// Reproduce Table I: the evaluation worlds x planners x seeds, in parallel, resumable
    /// and shardable, then the report.
    Reproduce(reproduce::ReproduceArgs),
    /// Join the shard folders of one reproduction (and write its report).
    Merge(reproduce::MergeArgs),
    /// Write REPRODUCTION.md (Table I beside the paper's, Fig. 4, 5, 8, cost growth) from a
    /// reproduction folder's result files.
    Report(report::ReportArgs),
    /// Check result files against an accepted baseline (bands on deterministic metrics,
    /// timings as ratios); `--update` rewrites the baseline.
    Gate(gate::GateArgs),
    /// Policy network files: write a random one, describe one.
    #[command(subcommand)]
    Model(model::ModelCommand),
}

/// An error that is the user's input, not the program's failure (exit status 2). Library
/// errors about a file or value the user gave are wrapped where the input is read, keeping
/// the library's error as the source; `main` looks for this one type in the chain.
#[derive(Debug, thiserror::Error)]
pub enum BadInput {
    /// A check of the command line itself.
    #[error("{0}")]
    Message(String),
    /// A library's error about the user's input, as it is.
    #[error(transparent)]
    Of(Box<dyn std::error::Error + Send + Sync>),
    /// A library's error about the user's input, after what was being read.
    #[error("{context}")]
    At {
        /// What was being read (a file name, a flag).
        context: String,
        /// The error that found the fault.
        #[source]
        source: Box<dyn std::error::Error + Send + Sync>,
    },
}

impl BadInput {
    /// A command-line check's message.
    pub fn msg(m: impl Into<String>) -> Self {
        BadInput::Message(m.into())
    }

    /// `e` is about the user's input.
    pub fn of(e: impl std::error::Error + Send + Sync + 'static) -> Self {
        BadInput::Of(Box::new(e))
    }

    /// `e` is about the user's input named by `context`.
    pub fn at(
        context: impl Into<String>,
        e: impl std::error::Error + Send + Sync + 'static,
    ) -> Self {
        BadInput::At {
            context: context.into(),
            source: Box::new(e),
        }
    }
}

/// The user stopped the command (SIGINT, SIGTERM) after it wrote what it had (exit status 130).
#[derive(Debug, thiserror::Error)]
#[error("interrupted: {0}")]
pub struct Interrupted(pub String);

fn is_bad_input(e: &anyhow::Error) -> bool {
    e.chain().any(|c| c.is::<BadInput>())
}

fn main() -> ExitCode {
    tracing_subscriber::fmt()
        .with_env_filter(
            tracing_subscriber::EnvFilter::try_from_default_env().unwrap_or_else(|_| "warn".into()),
        )
        .with_writer(std::io::stderr)
        .init();
    let cli = Cli::parse();
    let result = match cli.command {
        Command::Validate { files } => validate(&files),
        Command::Render {
            file,
            out,
            trajectory,
        } => render::render(&file, &out, &trajectory),
        Command::Run(args) => run::run(&args),
        Command::Sweep(args) => sweep::sweep(&args),
        Command::Collect(args) => collect::collect(&args),
        Command::Train(args) => train::train(&args),
        Command::Gate(args) => gate::gate(&args),
        Command::Reproduce(args) => reproduce::reproduce(&args),
        Command::Merge(args) => reproduce::merge(&args),
        Command::Report(args) => report::run(&args),
        Command::Model(cmd) => model::model(&cmd),
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) if e.is::<Interrupted>() => {
            eprintln!("{e}");
            ExitCode::from(130)
        }
        Err(e) => {
            eprintln!("error: {e:#}");
            if is_bad_input(&e) {
                ExitCode::from(2)
            } else {
                ExitCode::FAILURE
            }
        }
    }
}

/// Loads a scenario and builds its world (which checks the start pose).
pub fn load_world(file: &std::path::Path) -> anyhow::Result<(scenario::Scenario, world::World)> {
    // Both are about the user's files: a scenario that does not validate, or a mesh that
    // parry3d refuses.
    let scenario = scenario::load(file).map_err(BadInput::of)?;
    let world = world::World::from_scenario(&scenario, &world::RobotBox::default())
        .map_err(BadInput::of)?;
    Ok((scenario, world))
}

fn validate(files: &[PathBuf]) -> anyhow::Result<()> {
    let mut failed = Vec::new();
    for file in files {
        let t = std::time::Instant::now();
        match load_world(file) {
            Ok((s, w)) => println!(
                "ok    {}  ({}, {} triangles, budget {} s, seed {}, {:.1} s)",
                file.display(),
                s.name,
                w.triangle_count(),
                s.mission_budget_s,
                s.seed,
                t.elapsed().as_secs_f64()
            ),
            Err(e) => {
                println!("FAIL  {}", file.display());
                eprintln!("error: {e:#}");
                failed.push(e);
            }
        }
    }
    match failed.len() {
        0 => Ok(()),
        n => {
            let bad = failed.iter().all(is_bad_input);
            let msg = format!("{n} of {} scenario files failed validation", files.len());
            if bad {
                Err(BadInput::msg(msg).into())
            } else {
                Err(anyhow::anyhow!(msg))
            }
        }
    }
}
