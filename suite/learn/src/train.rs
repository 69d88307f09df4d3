//! Supervised training of the policy on a [`Dataset`]: the split by whole episodes, the
//! augmented items (every sample at every column shift), Adam on burn's autodiff CPU backend,
//! validation per head with top-1 octant agreement, and per-epoch checkpoints to resume from.
//!
//! Deterministic by seed: the network's initial weights, the split and every epoch's batch
//! order derive from [`TrainConfig::seed`], so a resumed run takes the same steps.

use std::path::{Path, PathBuf};

use burn::module::Module;
use burn::optim::{AdamConfig, GradientsParams, ModuleOptimizer};
use burn::store::ModuleRecord;
use burn::tensor::{Device, Tensor, TensorData};
use lbplanner::policy::{COLS, ROWS};
use lbplanner::{LabelConfig, OCTANTS, OctantLabels, RangeImage, WINDOW_LEN, augment_records};
use rand::SeedableRng;
use rand::seq::SliceRandom;
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

use crate::LearnError;
use crate::dataset::{Dataset, IMAGE_LEN};
use crate::loss::{LossWeights, Targets, loss};
use crate::net::{NetConfig, PolicyNet};

/// Training parameters. The paper gives batch 600, Adam and a learning rate of 5e-6; the rest
/// are ours (paper-notes: "choose, document").
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct TrainConfig {
    /// Passes over the augmented training items.
    pub epochs: usize,
    /// Items per Adam step (600, as the paper).
    pub batch_size: usize,
    /// Adam's learning rate. Ours is 1e-3, not the paper's 5e-6: at 5e-6 our network barely
    /// moves in the few epochs a 2-hour budget on two cores allows.
    pub learning_rate: f64,
    /// Loss weights alpha, beta, gamma.
    pub loss: LossWeights,
    /// Share of samples held out for validation, taken as whole episodes (0.05, as the paper).
    pub validation_fraction: f64,
    /// Seed of the initial weights, the split and the batch order.
    pub seed: u64,
    /// Layer sizes.
    pub net: NetConfig,
}

impl Default for TrainConfig {
    fn default() -> Self {
        TrainConfig {
            epochs: 12,
            batch_size: 600,
            learning_rate: 1e-3,
            loss: LossWeights::default(),
            validation_fraction: 0.05,
            seed: 1,
            net: NetConfig::default(),
        }
    }
}

impl TrainConfig {
    /// Checks the ranges.
    pub fn validate(&self) -> Result<(), LearnError> {
        let bad = |field: &'static str, reason: &str| {
            Err(LearnError::Config {
                field,
                reason: reason.into(),
            })
        };
        if self.batch_size == 0 {
            return bad("batch_size", "must be at least 1");
        }
        if !(self.learning_rate > 0.0 && self.learning_rate.is_finite()) {
            return bad("learning_rate", "must be finite and > 0");
        }
        if !(self.validation_fraction > 0.0 && self.validation_fraction < 0.5) {
            return bad("validation_fraction", "must be in (0, 0.5)");
        }
        for (field, w) in [
            ("loss.alpha", self.loss.alpha),
            ("loss.beta", self.loss.beta),
            ("loss.gamma", self.loss.gamma),
        ] {
            if !(w >= 0.0 && w.is_finite()) {
                return bad(field, "must be finite and >= 0");
            }
        }
        Ok(())
    }
}

/// The dataset as training items: images, and the labels of every (sample, shift).
#[derive(Debug, Clone)]
pub struct Prepared {
    images: Vec<f32>,
    /// Per sample, per shift index (`shift + max_shift`): the labels.
    labels: Vec<Vec<OctantLabels>>,
    max_shift: i32,
    /// Training items: (sample, shift).
    pub train: Vec<(u32, i32)>,
    /// Validation items: every validation sample unshifted.
    pub validation: Vec<(u32, i32)>,
    /// Episodes held out for validation.
    pub validation_episodes: Vec<u32>,
}

/// The episodes held out for validation: whole episodes, drawn in a seeded order until they
/// hold at least `fraction` of the samples (at least one episode, never all of them).
///
/// Each source (`expert`, `dagger-1`, ...) is split on its own, in an order that depends only
/// on that source's episodes: aggregating a DAgger round's data never moves an episode the
/// earlier rounds trained on into validation, nor a validation episode into training.
pub fn validation_episodes(dataset: &Dataset, fraction: f64, seed: u64) -> Vec<u32> {
    let episodes = &dataset.header.episodes;
    let mut count = vec![0usize; episodes.len()];
    for s in &dataset.samples {
        count[s.episode as usize] += 1;
    }
    let mut sources: Vec<&str> = episodes.iter().map(|e| e.source.as_str()).collect();
    sources.sort_unstable();
    sources.dedup();
    let mut held = Vec::new();
    for source in sources {
        let mut order: Vec<u32> = (0..episodes.len() as u32)
            .filter(|e| episodes[*e as usize].source == source && count[*e as usize] > 0)
            .collect();
        let salt = u64::from_le_bytes(
            blake3::hash(source.as_bytes()).as_bytes()[..8]
                .try_into()
                .unwrap_or([0; 8]),
        );
        order.shuffle(&mut ChaCha8Rng::seed_from_u64(seed ^ 0x5EED_5A17 ^ salt));
        let total: usize = order.iter().map(|e| count[*e as usize]).sum();
        let mut n = 0usize;
        for e in order.iter().take(order.len().saturating_sub(1)) {
            if n as f64 >= fraction * total as f64 {
                break;
            }
            held.push(*e);
            n += count[*e as usize];
        }
    }
    held.sort_unstable();
    held
}

impl Prepared {
    /// Labels every sample at every shift and splits by episode.
    pub fn new(
        dataset: &Dataset,
        labels: &LabelConfig,
        config: &TrainConfig,
    ) -> Result<Self, LearnError> {
        config.validate()?;
        let label_err = |e: lbplanner::LabelError| LearnError::Config {
            field: "labels",
            reason: e.to_string(),
        };
        labels.validate().map_err(label_err)?;
        let max_shift = labels.max_shift_columns as i32;
        let mut all = Vec::with_capacity(dataset.samples.len());
        let mut images = Vec::with_capacity(dataset.samples.len() * IMAGE_LEN);
        for s in &dataset.samples {
            let per = (-max_shift..=max_shift)
                .map(|k| augment_records(&s.candidates, k, COLS, labels))
                .collect::<Result<Vec<_>, _>>()
                .map_err(label_err)?;
            all.push(per);
            images.extend_from_slice(&s.images);
        }
        let held = validation_episodes(dataset, config.validation_fraction, config.seed);
        let mut train = Vec::new();
        let mut validation = Vec::new();
        for (i, s) in dataset.samples.iter().enumerate() {
            if held.binary_search(&s.episode).is_ok() {
                validation.push((i as u32, 0));
            } else {
                train.extend((-max_shift..=max_shift).map(|k| (i as u32, k)));
            }
        }
        Ok(Prepared {
            images,
            labels: all,
            max_shift,
            train,
            validation,
            validation_episodes: held,
        })
    }

    fn item_labels(&self, (i, k): (u32, i32)) -> &OctantLabels {
        &self.labels[i as usize][(k + self.max_shift) as usize]
    }

    /// The input tensor and targets of a batch of items.
    fn batch(&self, items: &[(u32, i32)], device: &Device) -> (Tensor<4>, Targets) {
        let b = items.len();
        let mut x: Vec<f32> = Vec::with_capacity(b * IMAGE_LEN);
        let mut scores: Vec<f32> = Vec::with_capacity(b * OCTANTS);
        let mut offsets: Vec<f32> = Vec::with_capacity(b * OCTANTS * 2);
        for &(i, k) in items {
            let src = &self.images[i as usize * IMAGE_LEN..(i as usize + 1) * IMAGE_LEN];
            for ch in src.chunks_exact(ROWS * COLS) {
                match RangeImage::from_vec(ROWS, COLS, ch.to_vec()) {
                    Some(img) => x.extend_from_slice(img.roll_columns(k).as_slice()),
                    None => x.extend_from_slice(ch),
                }
            }
            let l = self.item_labels((i, k));
            scores.extend_from_slice(&l.scores);
            offsets.extend(l.offsets.iter().flatten());
        }
        let images =
            Tensor::<4>::from_data(TensorData::new(x, [b, WINDOW_LEN, ROWS, COLS]), device);
        let targets = Targets {
            scores: Tensor::from_data(TensorData::new(scores, [b, OCTANTS]), device),
            offsets: Tensor::from_data(TensorData::new(offsets, [b, OCTANTS, 2]), device),
            images: images.clone(),
        };
        (images, targets)
    }
}

/// Mean losses over an epoch or a validation pass (unweighted heads and the weighted total).
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct Losses {
    /// alpha · scores + beta · offsets + gamma · reconstruction.
    pub total: f64,
    /// MSE of the scores.
    pub scores: f64,
    /// MSE of the offsets.
    pub offsets: f64,
    /// MSE of the reconstruction.
    pub reconstruction: f64,
}

/// One epoch's record.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct EpochRecord {
    /// Epoch number, from 1.
    pub epoch: usize,
    /// Mean training losses.
    pub train: Losses,
    /// Validation losses.
    pub validation: Losses,
    /// Share of validation samples whose best predicted octant is a best expert octant
    /// (`None` without a validation sample that has a viable octant).
    pub validation_top1: Option<f64>,
    /// Wall time of the epoch [s].
    pub wall_s: f64,
}

/// A step's report for a progress display.
#[derive(Debug, Clone, Copy)]
pub struct StepReport {
    /// Step within the epoch, from 1.
    pub step: usize,
    /// Steps in the epoch.
    pub steps: usize,
    /// The step's total loss.
    pub loss: f64,
}

fn scalar(x: Tensor<1>) -> f64 {
    x.into_data()
        .iter::<f32>()
        .next()
        .map(f64::from)
        .unwrap_or(f64::NAN)
}

/// The network, its optimizer and the epochs done.
pub struct Trainer {
    config: TrainConfig,
    device: Device,
    net: PolicyNet,
    optim: ModuleOptimizer,
    /// Epochs done, with their records.
    pub history: Vec<EpochRecord>,
}

/// What a checkpoint holds besides the weights and the optimizer.
#[derive(Debug, Clone, Serialize, Deserialize)]
struct CheckpointState {
    config: TrainConfig,
    history: Vec<EpochRecord>,
}

impl Trainer {
    /// A fresh network (seeded by `config.seed`) with Adam.
    pub fn new(config: TrainConfig) -> Result<Self, LearnError> {
        config.validate()?;
        let net = crate::export::seeded_net(&config.net, config.seed)?;
        let device = crate::device().autodiff();
        Ok(Trainer {
            net: net.fork(&device).train(),
            optim: AdamConfig::new().init(),
            config,
            device,
            history: Vec::new(),
        })
    }

    /// The configuration.
    pub fn config(&self) -> &TrainConfig {
        &self.config
    }

    /// Epochs done.
    pub fn epochs_done(&self) -> usize {
        self.history.len()
    }

    /// One pass over the shuffled training items; `on_step` sees every step.
    pub fn train_epoch(
        &mut self,
        data: &Prepared,
        mut on_step: impl FnMut(&StepReport),
    ) -> Result<EpochRecord, LearnError> {
        let start = std::time::Instant::now();
        let epoch = self.history.len() + 1;
        let mut items = data.train.clone();
        items.shuffle(&mut ChaCha8Rng::seed_from_u64(
            self.config.seed.wrapping_mul(0x9E37_79B9_7F4A_7C15) ^ epoch as u64,
        ));
        let steps = items.len().div_ceil(self.config.batch_size);
        let mut sum = Losses::default();
        let mut weight = 0.0;
        for (step, chunk) in items.chunks(self.config.batch_size).enumerate() {
            let l = self.step(data, chunk).map_err(|_| LearnError::Diverged {
                epoch,
                step: step + 1,
            })?;
            let n = chunk.len() as f64;
            sum.total += l.total * n;
            sum.scores += l.scores * n;
            sum.offsets += l.offsets * n;
            sum.reconstruction += l.reconstruction * n;
            weight += n;
            on_step(&StepReport {
                step: step + 1,
                steps,
                loss: l.total,
            });
        }
        let w = weight.max(1.0);
        let train = Losses {
            total: sum.total / w,
            scores: sum.scores / w,
            offsets: sum.offsets / w,
            reconstruction: sum.reconstruction / w,
        };
        let (validation, validation_top1) = self.evaluate(data, &data.validation)?;
        let record = EpochRecord {
            epoch,
            train,
            validation,
            validation_top1,
            wall_s: start.elapsed().as_secs_f64(),
        };
        self.history.push(record);
        Ok(record)
    }

    /// One Adam step on the batch `items`; its losses before the step. A non-finite loss is
    /// refused (`Diverged` with epoch and step 0) and leaves the network as it was.
    pub fn step(&mut self, data: &Prepared, items: &[(u32, i32)]) -> Result<Losses, LearnError> {
        let (x, target) = data.batch(items, &self.device);
        let out = self.net.forward(x);
        let parts = loss(&out, &target, &self.config.loss);
        let total = scalar(parts.total.clone());
        if !total.is_finite() {
            return Err(LearnError::Diverged { epoch: 0, step: 0 });
        }
        let losses = Losses {
            total,
            scores: scalar(parts.scores),
            offsets: scalar(parts.offsets),
            reconstruction: scalar(parts.reconstruction),
        };
        let grads = GradientsParams::from_grads(parts.total.backward(), &self.net);
        // Module clones share their tensors: this is a handle, not a copy.
        self.net = self
            .optim
            .step(self.config.learning_rate, self.net.clone(), grads);
        Ok(losses)
    }

    /// Mean losses and top-1 octant agreement of the network on `items` (no gradient).
    pub fn evaluate(
        &self,
        data: &Prepared,
        items: &[(u32, i32)],
    ) -> Result<(Losses, Option<f64>), LearnError> {
        let net = self.net.valid();
        let device = crate::device();
        let mut sum = Losses::default();
        let (mut agree, mut counted) = (0usize, 0usize);
        for chunk in items.chunks(self.config.batch_size.max(1)) {
            let (x, target) = data.batch(chunk, &device);
            let out = net.forward(x);
            let n = chunk.len() as f64;
            let predicted: Vec<f32> = out.scores.clone().into_data().iter::<f32>().collect();
            let parts = loss(&out, &target, &self.config.loss);
            sum.total += scalar(parts.total) * n;
            sum.scores += scalar(parts.scores) * n;
            sum.offsets += scalar(parts.offsets) * n;
            sum.reconstruction += scalar(parts.reconstruction) * n;
            for (row, item) in predicted.chunks_exact(OCTANTS).zip(chunk) {
                let l = data.item_labels(*item);
                let best = l.scores.iter().copied().fold(0.0f32, f32::max);
                if best <= 0.0 {
                    continue;
                }
                counted += 1;
                let top = (0..OCTANTS)
                    .max_by(|a, b| row[*a].total_cmp(&row[*b]))
                    .unwrap_or(0);
                if l.scores[top] >= best {
                    agree += 1;
                }
            }
        }
        let w = items.len().max(1) as f64;
        let losses = Losses {
            total: sum.total / w,
            scores: sum.scores / w,
            offsets: sum.offsets / w,
            reconstruction: sum.reconstruction / w,
        };
        let top1 = (counted > 0).then(|| agree as f64 / counted as f64);
        Ok((losses, top1))
    }

    /// The trained network (no gradient tracking), for export.
    pub fn network(&self) -> PolicyNet {
        self.net.valid()
    }

    /// Writes a checkpoint folder `dir/epoch-NNN` (weights, optimizer, history); the state
    /// file is written last and atomically, so a folder without it is not a checkpoint.
    pub fn save_checkpoint(&self, dir: &Path) -> Result<PathBuf, LearnError> {
        let folder = dir.join(format!("epoch-{:03}", self.history.len()));
        let io = |e: std::io::Error| LearnError::Checkpoint(format!("{}: {e}", folder.display()));
        std::fs::create_dir_all(&folder).map_err(io)?;
        let rec = |e: burn::store::RecordError| {
            LearnError::Checkpoint(format!("{}: {e}", folder.display()))
        };
        self.net
            .clone()
            .into_record()
            .save(folder.join("model.bpk"))
            .map_err(rec)?;
        self.optim.save(folder.join("optimizer.bpk")).map_err(rec)?;
        let state = CheckpointState {
            config: self.config.clone(),
            history: self.history.clone(),
        };
        let json = serde_json::to_vec_pretty(&state)?;
        let part = folder.join("state.json.part");
        std::fs::write(&part, json).map_err(io)?;
        std::fs::rename(&part, folder.join("state.json")).map_err(io)?;
        Ok(folder)
    }

    /// The latest complete checkpoint under `dir`, if any.
    pub fn latest_checkpoint(dir: &Path) -> Option<PathBuf> {
        let mut found: Vec<PathBuf> = std::fs::read_dir(dir)
            .ok()?
            .flatten()
            .map(|e| e.path())
            .filter(|p| p.join("state.json").is_file())
            .collect();
        found.sort();
        found.pop()
    }

    /// Resumes from a checkpoint folder written by [`Trainer::save_checkpoint`] with the same
    /// configuration (a different one is refused: its steps would not be the ones resumed).
    pub fn resume(config: TrainConfig, folder: &Path) -> Result<Self, LearnError> {
        let bad = |what: String| LearnError::Checkpoint(format!("{}: {what}", folder.display()));
        let state: CheckpointState = serde_json::from_slice(
            &std::fs::read(folder.join("state.json")).map_err(|e| bad(e.to_string()))?,
        )
        .map_err(|e| bad(format!("state.json: {e}")))?;
        if state.config != config {
            return Err(bad("was written with another training configuration".into()));
        }
        let mut trainer = Trainer::new(config)?;
        let record =
            ModuleRecord::load(folder.join("model.bpk")).map_err(|e| bad(e.to_string()))?;
        trainer.net = trainer
            .net
            .clone()
            .try_load_record(record)
            .map_err(|e| bad(e.to_string()))?;
        trainer.optim = AdamConfig::new()
            .init()
            .load(folder.join("optimizer.bpk"))
            .map_err(|e| bad(e.to_string()))?;
        trainer.history = state.history;
        Ok(trainer)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::dataset::{EpisodeInfo, Sample, WorldFile};
    use lbplanner::CandidateRecord;

    /// A small dataset whose labels follow its images: each sample's range image is short
    /// (a wall) everywhere but a gap at the azimuth of its best candidate.
    fn synthetic(episodes: usize, per_episode: usize) -> Dataset {
        let labels = LabelConfig {
            max_shift_columns: 2,
            ..LabelConfig::default()
        };
        let mut d = Dataset::new("test", serde_json::Value::Null, labels);
        d.header.worlds.push(WorldFile {
            name: "synthetic".into(),
            file: "none".into(),
            hash: "h".into(),
        });
        for e in 0..episodes {
            d.header.episodes.push(EpisodeInfo {
                world: 0,
                seed: e as u64,
                start_yaw_rad: 0.0,
                source: "expert".into(),
                termination: "done".into(),
                coverage_fraction: 1.0,
                samples: per_episode,
                iterations: per_episode,
                take_overs: None,
            });
            for i in 0..per_episode {
                let k = (e * per_episode + i) % 8;
                let az = lbplanner::Octant::new(k).map_or(0.0, |o| o.axis_rad());
                let col = lbplanner::column_of_azimuth(az, COLS);
                let mut images = vec![0.1f32; IMAGE_LEN];
                for ch in 0..WINDOW_LEN {
                    for r in 0..ROWS {
                        for dc in 0..6 {
                            images[ch * ROWS * COLS + r * COLS + (col + dc + COLS - 3) % COLS] =
                                0.9;
                        }
                    }
                }
                d.samples.push(Sample {
                    images,
                    position_m: [0.0; 3],
                    yaw_rad: 0.0,
                    velocity_m_s: [0.0; 3],
                    episode: e as u32,
                    mission_time_s: i as f64,
                    candidates: vec![
                        CandidateRecord {
                            azimuth_rad: az,
                            elevation_rad: 0.0,
                            gain: 10.0,
                            viable: true,
                        },
                        CandidateRecord {
                            azimuth_rad: az + 1.6,
                            elevation_rad: 0.0,
                            gain: 1.0,
                            viable: true,
                        },
                    ],
                    expert_direction: Some([az, 0.0]),
                    novice_direction: None,
                });
            }
        }
        d
    }

    fn small_config() -> TrainConfig {
        TrainConfig {
            epochs: 3,
            batch_size: 16,
            learning_rate: 3e-3,
            ..TrainConfig::default()
        }
    }

    #[test]
    fn the_split_holds_out_whole_episodes_and_no_augmented_copy_of_them() {
        let d = synthetic(20, 7);
        let cfg = TrainConfig::default();
        let p = Prepared::new(&d, &d.header.labels, &cfg).unwrap();
        assert!(!p.validation_episodes.is_empty());
        let held: std::collections::BTreeSet<u32> = p
            .validation
            .iter()
            .map(|(i, _)| d.samples[*i as usize].episode)
            .collect();
        assert_eq!(held, p.validation_episodes.iter().copied().collect());
        // Every sample of a held-out episode is validation, none of its shifts is trained on.
        for (i, s) in d.samples.iter().enumerate() {
            let in_val = p.validation_episodes.contains(&s.episode);
            let trained = p.train.iter().any(|(j, _)| *j as usize == i);
            assert_ne!(in_val, trained, "sample {i}");
        }
        assert!(p.validation.len() as f64 >= 0.05 * d.samples.len() as f64);
        // Each training sample appears once per shift.
        assert_eq!(p.train.len(), (d.samples.len() - p.validation.len()) * 5);
        // The split is a function of the seed.
        let again = Prepared::new(&d, &d.header.labels, &cfg).unwrap();
        assert_eq!(again.validation_episodes, p.validation_episodes);
    }

    #[test]
    fn aggregating_a_dagger_round_keeps_every_episode_on_its_side_of_the_split() {
        let expert = synthetic(20, 7);
        let cfg = TrainConfig::default();
        let before = validation_episodes(&expert, cfg.validation_fraction, cfg.seed);
        let mut round = synthetic(20, 7);
        for e in &mut round.header.episodes {
            e.source = "dagger-1".into();
        }
        let mut all = expert.clone();
        all.extend(round);
        let after = validation_episodes(&all, cfg.validation_fraction, cfg.seed);
        let n = expert.header.episodes.len() as u32;
        // The expert episodes held out (and trained on) are the same before and after.
        let kept: Vec<u32> = after.iter().copied().filter(|e| *e < n).collect();
        assert_eq!(kept, before);
        // The round is split on its own: some of it validates, most of it trains.
        let round_held = after.len() - kept.len();
        assert!((1..20).contains(&round_held), "{after:?}");
    }

    #[test]
    fn the_loss_falls_on_a_fixed_small_set() {
        let d = synthetic(6, 10);
        let cfg = small_config();
        let p = Prepared::new(&d, &d.header.labels, &cfg).unwrap();
        let mut t = Trainer::new(cfg).unwrap();
        let (before, _) = t.evaluate(&p, &p.train).unwrap();
        for _ in 0..3 {
            t.train_epoch(&p, |_| {}).unwrap();
        }
        let (after, _) = t.evaluate(&p, &p.train).unwrap();
        assert!(
            after.total < 0.7 * before.total,
            "loss {} -> {}",
            before.total,
            after.total
        );
        assert_eq!(t.epochs_done(), 3);
    }

    #[test]
    fn resuming_from_a_checkpoint_gives_the_same_next_epoch() {
        let d = synthetic(6, 8);
        let cfg = small_config();
        let p = Prepared::new(&d, &d.header.labels, &cfg).unwrap();
        let dir = tempfile::tempdir().unwrap();
        let mut straight = Trainer::new(cfg.clone()).unwrap();
        straight.train_epoch(&p, |_| {}).unwrap();
        let folder = straight.save_checkpoint(dir.path()).unwrap();
        assert_eq!(Trainer::latest_checkpoint(dir.path()), Some(folder.clone()));
        let next = straight.train_epoch(&p, |_| {}).unwrap();
        let mut resumed = Trainer::resume(cfg.clone(), &folder).unwrap();
        assert_eq!(resumed.epochs_done(), 1);
        let again = resumed.train_epoch(&p, |_| {}).unwrap();
        let rel = (again.train.total - next.train.total).abs() / next.train.total;
        assert!(rel < 1e-5, "{} vs {}", again.train.total, next.train.total);
        assert!((again.validation.total - next.validation.total).abs() < 1e-6);
        // Another configuration does not resume this checkpoint.
        let other = TrainConfig {
            learning_rate: 1e-2,
            ..cfg
        };
        assert!(matches!(
            Trainer::resume(other, &folder),
            Err(LearnError::Checkpoint(_))
        ));
    }
}
