//! Criterion benches of the sensing hot path: one full VLP-16 sweep (28,800 rays; the world's
//! rasteriser, the wide BVH alone, parry3d) and its coverage integration (a fresh grid, and one
//! that has seen the place, as in an episode), in the T and the mine.
#![allow(clippy::unwrap_used, missing_docs)]

use std::path::PathBuf;

use criterion::{Criterion, criterion_group, criterion_main};
use glam::DVec3;
use planning::Pose;
use world::{Coverage, Lidar, LidarConfig, RobotBox, World};

fn world(name: &str) -> (World, Pose) {
    let file = PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("../../scenarios/eval")
        .join(name);
    let scenario = scenario::load(&file).unwrap();
    let world = World::from_scenario(&scenario, &RobotBox::default()).unwrap();
    let start = Pose::new(
        DVec3::from(scenario.start.position_m),
        scenario.start.yaw_rad,
    );
    (world, start)
}

/// parry3d's TriMesh as the caster, for the same-run comparison with the default wide BVH.
struct Parry<'a>(&'a World);

impl world::RayCaster for Parry<'_> {
    fn cast(&self, origin: glam::Vec3, dir: glam::Vec3, max_m: f32) -> Option<f32> {
        self.0.cast_parry(origin, dir, max_m)
    }
}

fn sensing(c: &mut Criterion) {
    let lidar = Lidar::new(LidarConfig::default()).unwrap();
    for name in ["t-junction.yaml", "mine.yaml"] {
        let (world, pose) = world(name);
        let label = name.trim_end_matches(".yaml");
        c.bench_function(&format!("sweep_1thread/{label}"), |b| {
            b.iter(|| lidar.sweep(&world, &pose, 0, false));
        });
        c.bench_function(&format!("sweep_1thread_bvh/{label}"), |b| {
            b.iter(|| lidar.sweep(world.bvh(), &pose, 0, false));
        });
        c.bench_function(&format!("sweep_1thread_parry/{label}"), |b| {
            b.iter(|| lidar.sweep(&Parry(&world), &pose, 0, false));
        });
        c.bench_function(&format!("sweep_parallel/{label}"), |b| {
            b.iter(|| lidar.sweep(&world, &pose, 0, true));
        });
        let ranges = lidar.sweep(&world, &pose, 0, false);
        let origin = pose.position_m.as_vec3();
        let ends = lidar.ray_ends(&ranges, &pose);
        // As in an episode: the 50 m near range counted apart, and a place already seen (every
        // voxel of the sweep observed before: the walk and the bit tests are the whole cost).
        let mut seen = Coverage::new(&world, 0.2).with_near_range(50.0);
        seen.integrate(origin, &ends, false);
        for (mode, parallel) in [("1thread", false), ("parallel", true)] {
            c.bench_function(&format!("coverage_seen_{mode}/{label}"), |b| {
                b.iter(|| seen.integrate(origin, &ends, parallel));
            });
        }
        let mut cov = Coverage::new(&world, 0.2);
        for (mode, parallel) in [("1thread", false), ("parallel", true)] {
            // A fresh grid each time: every voxel of the sweep is new (the costly case).
            c.bench_function(&format!("coverage_{mode}/{label}"), |b| {
                b.iter_custom(|iters| {
                    let mut total = std::time::Duration::ZERO;
                    for _ in 0..iters {
                        cov.clear_observed();
                        let t = std::time::Instant::now();
                        std::hint::black_box(cov.integrate(origin, &ends, parallel));
                        total += t.elapsed();
                    }
                    total
                });
            });
        }
    }
}

criterion_group! {
    name = benches;
    config = Criterion::default().sample_size(20);
    targets = sensing
}
criterion_main!(benches);
