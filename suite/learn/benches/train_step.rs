//! Criterion bench of one training step of the policy (forward, loss, backward, Adam) on a
//! batch of 600 augmented items, as `tunnelbench train` takes it. Issue target: at most 0.8 s
//! on one core. Run with `RAYON_NUM_THREADS=1 cargo bench -p learn --bench train_step`.
#![allow(clippy::unwrap_used, missing_docs)]

use criterion::{Criterion, criterion_group, criterion_main};
use lbplanner::{CandidateRecord, LabelConfig};
use learn::dataset::{EpisodeInfo, IMAGE_LEN, WorldFile};
use learn::{Dataset, Prepared, Sample, TrainConfig, Trainer};
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// 30 samples of seeded noise in 3 episodes with 6 candidates each: 41 shifts give 1230 items.
fn dataset() -> Dataset {
    let mut rng = ChaCha8Rng::seed_from_u64(7);
    let mut d = Dataset::new("bench", serde_json::Value::Null, LabelConfig::default());
    d.header.worlds.push(WorldFile {
        name: "noise".into(),
        file: "none".into(),
        hash: "none".into(),
    });
    for e in 0..3u32 {
        d.header.episodes.push(EpisodeInfo {
            world: 0,
            seed: u64::from(e),
            start_yaw_rad: 0.0,
            source: "expert".into(),
            termination: "done".into(),
            coverage_fraction: 1.0,
            samples: 10,
            iterations: 10,
            take_overs: None,
        });
        for i in 0..10 {
            d.samples.push(Sample {
                images: (0..IMAGE_LEN).map(|_| rng.random_range(0.0..1.0)).collect(),
                position_m: [0.0; 3],
                yaw_rad: 0.0,
                velocity_m_s: [0.0; 3],
                episode: e,
                mission_time_s: f64::from(i),
                candidates: (0..6)
                    .map(|_| CandidateRecord {
                        azimuth_rad: rng.random_range(-3.1..3.1),
                        elevation_rad: rng.random_range(-0.3..0.3),
                        gain: rng.random_range(0.0..10.0),
                        viable: rng.random_range(0.0..1.0) < 0.8,
                    })
                    .collect(),
                expert_direction: None,
                novice_direction: None,
            });
        }
    }
    d
}

fn train_step(c: &mut Criterion) {
    let d = dataset();
    let cfg = TrainConfig::default();
    let p = Prepared::new(&d, &d.header.labels, &cfg).unwrap();
    let batch: Vec<(u32, i32)> = p.train.iter().copied().take(cfg.batch_size).collect();
    assert_eq!(batch.len(), 600);
    let mut trainer = Trainer::new(cfg).unwrap();
    let mut g = c.benchmark_group("train");
    g.sample_size(10);
    g.bench_function("step_batch_600", |b| {
        b.iter(|| trainer.step(&p, &batch).unwrap())
    });
    g.finish();
}

criterion_group!(benches, train_step);
criterion_main!(benches);
