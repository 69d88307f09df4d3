//! `tunnelbench train`: the shipped policy from nothing, in stages: expert data on the
//! training worlds, supervised epochs, DAgger rounds (novice flies, expert labels and takes
//! over), export to ONNX, loss curves and the model card. Every stage resumes from its files.

use std::path::{Path, PathBuf};
use std::time::Instant;

use anyhow::Context;
use clap::Args;
use lbplanner::LabelConfig;
use learn::{Dataset, ExportMetadata, Prepared, TrainConfig, Trainer};
use serde::{Deserialize, Serialize};

use crate::BadInput;
use crate::card::{self, RoundReport, StageTime};
use crate::collect::{CollectConfig, Flyer, fly, progress_bar};

/// DAgger rounds (the paper's Algorithm 1) after the supervised epochs.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct DaggerConfig {
    /// Rounds of novice flight, aggregation and retraining.
    pub rounds: usize,
    /// Seeds flown per training world in each round (the worlds are `collect.scenarios`);
    /// round `r` flies seed `s + 100 r` so rounds see new starts.
    pub seeds: Vec<u64>,
    /// Epochs trained on the aggregate after each round.
    pub epochs_per_round: usize,
}

impl Default for DaggerConfig {
    fn default() -> Self {
        DaggerConfig {
            rounds: 2,
            seeds: vec![1, 2],
            epochs_per_round: 3,
        }
    }
}

/// Everything `train` does, as one YAML file (`models/lbplanner.train.yaml`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct PipelineConfig {
    /// Datasets, checkpoints and curves (not shipped).
    pub work_dir: PathBuf,
    /// The exported policy.
    pub model: PathBuf,
    /// Its model card (Markdown; the loss curves go beside it as `<stem>-loss.png`).
    pub card: PathBuf,
    /// Expert data collection.
    pub collect: CollectConfig,
    /// Labelling (delta_max, augmentation range).
    pub labels: LabelConfig,
    /// The expert's parameters.
    pub expert: gbplanner::GbConfig,
    /// The policy's planner parameters (threshold, path length), used by DAgger's novice and
    /// recorded in the card.
    pub policy: lbplanner::LbConfig,
    /// Supervised training.
    pub train: TrainConfig,
    /// DAgger.
    pub dagger: DaggerConfig,
}

impl Default for PipelineConfig {
    fn default() -> Self {
        PipelineConfig {
            work_dir: PathBuf::from("target/lbplanner-train"),
            model: PathBuf::from("models/lbplanner.onnx"),
            card: PathBuf::from("models/lbplanner.md"),
            collect: CollectConfig::default(),
            labels: LabelConfig::default(),
            expert: gbplanner::GbConfig::default(),
            policy: lbplanner::LbConfig::default(),
            train: TrainConfig::default(),
            dagger: DaggerConfig::default(),
        }
    }
}

/// Flags of `tunnelbench train`.
#[derive(Debug, Args)]
pub struct TrainArgs {
    /// The pipeline's YAML configuration.
    #[arg(long, default_value = "models/lbplanner.train.yaml")]
    pub config: PathBuf,
    /// Continue from the files in the work folder (datasets, latest checkpoint) instead of
    /// starting over.
    #[arg(long)]
    pub resume: bool,
}

fn read_config(path: &Path) -> anyhow::Result<PipelineConfig> {
    let text = std::fs::read_to_string(path)
        .map_err(|e| BadInput::at(format!("cannot read {}", path.display()), e))?;
    let cfg: PipelineConfig =
        serde_saphyr::from_str(&text).map_err(|e| BadInput::at(path.display().to_string(), e))?;
    cfg.collect
        .validate()
        .map_err(|e| BadInput::at(path.display().to_string(), e))?;
    cfg.train
        .validate()
        .map_err(|e| BadInput::at(path.display().to_string(), e))?;
    cfg.labels
        .validate()
        .map_err(|e| BadInput::at(path.display().to_string(), e))?;
    if cfg.dagger.rounds > 0 && (cfg.dagger.seeds.is_empty() || cfg.dagger.epochs_per_round == 0) {
        return Err(BadInput::msg(format!(
            "{}: dagger.seeds and dagger.epochs_per_round must be non-empty / > 0 when dagger.rounds > 0",
            path.display()
        ))
        .into());
    }
    Ok(cfg)
}

/// A dataset file of the work folder: read when resuming and present, else made and written.
fn dataset_stage(
    path: &Path,
    resume: bool,
    make: impl FnOnce() -> anyhow::Result<Dataset>,
) -> anyhow::Result<(Dataset, bool)> {
    if resume && path.is_file() {
        return Ok((Dataset::read(path).map_err(BadInput::of)?, false));
    }
    let mut d = make()?;
    d.write(path)?;
    Ok((d, true))
}

/// The network's ONNX bytes with the pipeline's facts attached.
fn export(trainer: &Trainer, cfg: &PipelineConfig, dataset_hash: &str) -> anyhow::Result<Vec<u8>> {
    let meta = ExportMetadata::default()
        .with("tunnelbench.kind", "trained")
        .with("tunnelbench.commit", env!("TUNNELBENCH_COMMIT"))
        .with("tunnelbench.epochs", trainer.epochs_done())
        .with("tunnelbench.expert_dataset_blake3", dataset_hash)
        .with(
            "tunnelbench.net_config",
            serde_json::to_string(&cfg.train.net)?,
        )
        .with("tunnelbench.threshold", cfg.policy.threshold);
    Ok(learn::export_onnx(
        &trainer.network(),
        &learn::device(),
        &meta,
    )?)
}

/// Trains until `target` epochs are done, with a progress bar, a checkpoint and the loss CSV
/// after every epoch.
fn train_to(
    trainer: &mut Trainer,
    data: &Prepared,
    target: usize,
    cfg: &PipelineConfig,
) -> anyhow::Result<()> {
    let checkpoints = cfg.work_dir.join("checkpoints");
    while trainer.epochs_done() < target {
        let bar = progress_bar("steps");
        let epoch = trainer.epochs_done() + 1;
        let record = trainer.train_epoch(data, |s| {
            bar.set_length(s.steps as u64);
            bar.set_position(s.step as u64);
            bar.set_message(format!("epoch {epoch}/{target}, loss {:.5}", s.loss));
        })?;
        bar.finish_and_clear();
        eprintln!(
            "epoch {epoch}: train {:.5} (scores {:.5}, offsets {:.5}, recon {:.5}), validation {:.5}, top-1 {:?}, {:.0} s",
            record.train.total,
            record.train.scores,
            record.train.offsets,
            record.train.reconstruction,
            record.validation.total,
            record.validation_top1,
            record.wall_s
        );
        trainer.save_checkpoint(&checkpoints)?;
        card::write_loss_csv(&cfg.work_dir.join("loss.csv"), &trainer.history)?;
    }
    Ok(())
}

/// A fresh run reuses nothing of an earlier one: removes the work folder's datasets, episode
/// caches, checkpoints and loss CSV (and nothing else).
fn clear_work_dir(work_dir: &Path) -> anyhow::Result<()> {
    let entries =
        std::fs::read_dir(work_dir).with_context(|| format!("reading {}", work_dir.display()))?;
    for entry in entries.flatten() {
        let name = entry.file_name().to_string_lossy().into_owned();
        let ours = name == "checkpoints"
            || name == "loss.csv"
            || name.ends_with("-episodes")
            || name.ends_with(".safetensors");
        if !ours {
            continue;
        }
        let p = entry.path();
        let removed = if p.is_dir() {
            std::fs::remove_dir_all(&p)
        } else {
            std::fs::remove_file(&p)
        };
        removed.with_context(|| format!("clearing {}", p.display()))?;
    }
    Ok(())
}

/// `tunnelbench train`.
pub fn train(args: &TrainArgs) -> anyhow::Result<()> {
    let cfg = read_config(&args.config)?;
    let t_all = Instant::now();
    let mut stages: Vec<StageTime> = Vec::new();
    std::fs::create_dir_all(&cfg.work_dir)
        .with_context(|| format!("creating {}", cfg.work_dir.display()))?;
    if !args.resume {
        clear_work_dir(&cfg.work_dir)?;
    }

    // 1. Expert data.
    let t = Instant::now();
    let expert_file = cfg.work_dir.join("expert.safetensors");
    let (mut data, made) = dataset_stage(&expert_file, args.resume, || {
        let bar = progress_bar("expert episodes");
        let d = fly(
            &cfg.collect,
            &Flyer::Expert,
            &cfg.expert,
            &cfg.labels,
            "expert",
            Some(&cfg.work_dir.join("expert-episodes")),
            &bar,
        );
        bar.finish_and_clear();
        d
    })?;
    let expert_bytes = std::fs::read(&expert_file)
        .with_context(|| format!("reading {}", expert_file.display()))?;
    let dataset_hash = blake3::hash(&expert_bytes).to_hex().to_string();
    let expert_counts = data.header.counts;
    stages.push(StageTime::new("expert data", t, made));
    eprintln!(
        "expert data: {} samples ({} augmented) from {} episodes, blake3 {}",
        expert_counts.samples,
        expert_counts.augmented,
        data.header.episodes.len(),
        &dataset_hash[..16]
    );

    // 2. Supervised epochs, resumed from the latest checkpoint when asked.
    let checkpoints = cfg.work_dir.join("checkpoints");
    let mut trainer = match Trainer::latest_checkpoint(&checkpoints).filter(|_| args.resume) {
        Some(folder) => Trainer::resume(cfg.train.clone(), &folder)?,
        None => Trainer::new(cfg.train.clone())?,
    };
    let mut rounds: Vec<RoundReport> = Vec::new();
    let mut prepared = None;
    for round in 0..=cfg.dagger.rounds {
        if round > 0 {
            // 3. A DAgger round: the novice (the network so far) flies, the expert labels.
            let t = Instant::now();
            let file = cfg.work_dir.join(format!("dagger-{round}.safetensors"));
            let model = export(&trainer, &cfg, &dataset_hash)?;
            let dagger_collect = CollectConfig {
                seeds: cfg
                    .dagger
                    .seeds
                    .iter()
                    .map(|s| s + 100 * round as u64)
                    .collect(),
                ..cfg.collect.clone()
            };
            let (d, made) = dataset_stage(&file, args.resume, || {
                let bar = progress_bar(&format!("DAgger round {round} episodes"));
                let flyer = Flyer::Novice {
                    model: &model,
                    config: &cfg.policy,
                };
                let d = fly(
                    &dagger_collect,
                    &flyer,
                    &cfg.expert,
                    &cfg.labels,
                    &format!("dagger-{round}"),
                    Some(&cfg.work_dir.join(format!("dagger-{round}-episodes"))),
                    &bar,
                );
                bar.finish_and_clear();
                d
            })?;
            stages.push(StageTime::new(
                &format!("DAgger round {round}: novice flights"),
                t,
                made,
            ));
            let report = RoundReport::of(round, &d);
            eprintln!(
                "DAgger round {round}: {} samples, expert took over at {:.1}% of iterations, novice coverage mean {:.3}",
                d.samples.len(),
                100.0 * report.take_over_rate,
                report.novice_coverage_mean
            );
            rounds.push(report);
            data.extend(d);
        }
        let t = Instant::now();
        let p = prepared.insert(Prepared::new(&data, &cfg.labels, &cfg.train)?);
        let target = cfg.train.epochs + round * cfg.dagger.epochs_per_round;
        let before = trainer.epochs_done();
        train_to(&mut trainer, p, target, &cfg)?;
        if let Some(r) = rounds.last_mut().filter(|_| round > 0) {
            r.validation = trainer
                .history
                .last()
                .map(|h| (h.validation, h.validation_top1));
        }
        let what = if round == 0 {
            "supervised epochs".to_string()
        } else {
            format!("DAgger round {round}: retraining")
        };
        stages.push(StageTime::new(&what, t, trainer.epochs_done() > before));
    }

    // 4. Export, contract check, curves and card.
    let t = Instant::now();
    let bytes = export(&trainer, &cfg, &dataset_hash)?;
    crate::run::write_atomic(&cfg.model, &bytes)?;
    lbplanner::OnnxPolicy::from_bytes(&bytes, &cfg.model, lbplanner::Backend::Tract).with_context(
        || {
            format!(
                "the exported {} fails the policy contract",
                cfg.model.display()
            )
        },
    )?;
    let info = lbplanner::model_info(&cfg.model)?;
    let png = card::loss_png_path(&cfg.card);
    card::draw_loss_curves(&trainer.history, cfg.train.epochs, &png)?;
    stages.push(StageTime::new("export and card", t, true));
    // The last stage's items are the final aggregate's: its split is the card's.
    let (validation_samples, validation_episodes) = prepared.as_ref().map_or((0, 0), |p| {
        (p.validation.len(), p.validation_episodes.len())
    });
    let angle = card::mean_direction_angle_deg(&data);
    card::write_card(&card::Card {
        command: std::env::args().collect::<Vec<_>>().join(" "),
        config_file: args.config.clone(),
        config: &cfg,
        dataset_hash: &dataset_hash,
        expert_counts,
        total_samples: data.samples.len(),
        validation_samples,
        validation_episodes,
        history: &trainer.history,
        rounds: &rounds,
        info: &info,
        model_hash: blake3::hash(&bytes).to_hex().to_string(),
        stages: &stages,
        total_wall_s: t_all.elapsed().as_secs_f64(),
        resumed: args.resume,
        direction_angle_deg: angle,
        loss_png: png,
    })?;
    println!(
        "wrote {} ({} epochs, validation top-1 {:?}) and {} in {:.0} s",
        cfg.model.display(),
        trainer.epochs_done(),
        trainer.history.last().and_then(|h| h.validation_top1),
        cfg.card.display(),
        t_all.elapsed().as_secs_f64()
    );
    Ok(())
}
