//! Criterion benches of the map's hot paths: integrating one full synthetic VLP-16 scan (28,800
//! rays from the centre of a 4 m radius, 60 m tube; one thread and two), a 34 x 34 x 6 m dense
//! snapshot, box checks; the scan by Voxblox's fast integration too.
#![allow(clippy::unwrap_used, missing_docs)]

use std::hint::black_box;

use criterion::{BatchSize, Criterion, criterion_group, criterion_main};
use glam::Vec3;
use voxmap::{Dda, Integration, MapConfig, VoxelMap};

const TUBE_RADIUS_M: f32 = 4.0;
const TUBE_HALF_LENGTH_M: f32 = 30.0;

/// Returns of one sweep (16 channels -15..15 deg x 1800 azimuths) from `origin` on the tube's
/// axis (x), against the tube wall and its end caps, computed analytically.
fn tube_scan(origin: Vec3) -> Vec<Vec3> {
    let mut points = Vec::with_capacity(28_800);
    for a in 0..1800 {
        let az = (a as f32 * 0.2).to_radians();
        for c in 0..16 {
            let el = (-15.0 + 2.0 * c as f32).to_radians();
            let d = Vec3::new(el.cos() * az.cos(), el.cos() * az.sin(), el.sin());
            let radial = (d.y * d.y + d.z * d.z).sqrt();
            let t_wall = if radial > 1e-9 {
                TUBE_RADIUS_M / radial
            } else {
                f32::INFINITY
            };
            let t_cap = if d.x.abs() > 1e-9 {
                (TUBE_HALF_LENGTH_M - origin.x * d.x.signum()) / d.x.abs()
            } else {
                f32::INFINITY
            };
            points.push(origin + d * t_wall.min(t_cap));
        }
    }
    points
}

fn benches(c: &mut Criterion) {
    let origin = Vec3::ZERO;
    let scan = tube_scan(origin);
    assert_eq!(scan.len(), 28_800);
    let steps: u64 = scan
        .iter()
        .map(|&p| Dda::new(origin, p, 0.2).len_left())
        .sum();
    eprintln!("one tube scan: {steps} voxel visits along its rays");

    c.bench_function("integrate_scan/dda_walk_only", |b| {
        b.iter(|| {
            scan.iter()
                .map(|&p| {
                    Dda::new(origin, black_box(p), 0.2).fold(0i32, |a, v| a ^ v.x ^ v.y ^ v.z)
                })
                .fold(0, |a, b| a ^ b)
        });
    });
    c.bench_function("integrate_scan/fresh_map", |b| {
        b.iter_batched(
            || VoxelMap::new(MapConfig::default()).unwrap(),
            |mut map| {
                map.integrate(origin, &scan);
                map
            },
            BatchSize::LargeInput,
        );
    });

    c.bench_function("integrate_scan/fresh_map_2threads", |b| {
        b.iter_batched(
            || VoxelMap::new(MapConfig::default()).unwrap(),
            |mut map| {
                map.integrate_parallel(origin, &scan);
                map
            },
            BatchSize::LargeInput,
        );
    });

    let mut map = VoxelMap::new(MapConfig::default()).unwrap();
    map.integrate(origin, &scan);
    let (free, occupied) = map.counts();
    eprintln!(
        "one tube scan: {free} free, {occupied} occupied voxels, {} blocks",
        map.block_count()
    );
    c.bench_function("integrate_scan/same_scan_again", |b| {
        b.iter(|| map.integrate(origin, black_box(&scan)));
    });
    c.bench_function("integrate_scan/same_scan_again_2threads", |b| {
        b.iter(|| map.integrate_parallel(origin, black_box(&scan)));
    });

    // Voxblox's fast integration (gbplanner1's `method: fast`), the same scan.
    let fast = MapConfig {
        integration: Integration::Fast,
        ..MapConfig::default()
    };
    c.bench_function("integrate_scan/fast_fresh_map", |b| {
        b.iter_batched(
            || VoxelMap::new(fast.clone()).unwrap(),
            |mut map| {
                map.integrate(origin, &scan);
                map
            },
            BatchSize::LargeInput,
        );
    });
    c.bench_function("integrate_scan/fast_fresh_map_2threads", |b| {
        b.iter_batched(
            || VoxelMap::new(fast.clone()).unwrap(),
            |mut map| {
                map.integrate_parallel(origin, &scan);
                map
            },
            BatchSize::LargeInput,
        );
    });
    let mut fast_map = VoxelMap::new(fast.clone()).unwrap();
    fast_map.integrate(origin, &scan);
    let (fast_free, fast_occupied) = fast_map.counts();
    eprintln!("one tube scan, fast integration: {fast_free} free, {fast_occupied} occupied voxels");
    c.bench_function("integrate_scan/fast_same_scan_again", |b| {
        b.iter(|| fast_map.integrate(origin, black_box(&scan)));
    });

    let half_region = Vec3::new(17.0, 17.0, 3.0);
    c.bench_function("dense/34x34x6m", |b| {
        b.iter(|| map.dense(origin - half_region, origin + half_region));
    });

    // 10,000 robot boxes (1.5 x 1.5 x 0.8 m) at pseudo-random points of the tube.
    let mut state = 0x2545_f491_u32;
    let mut unit = move || {
        state ^= state << 13;
        state ^= state >> 17;
        state ^= state << 5;
        state as f32 / u32::MAX as f32
    };
    let centres: Vec<Vec3> = (0..10_000)
        .map(|_| {
            Vec3::new(
                (unit() - 0.5) * 30.0,
                (unit() - 0.5) * 6.0,
                (unit() - 0.5) * 6.0,
            )
        })
        .collect();
    let half = Vec3::new(0.75, 0.75, 0.4);
    let dense = map.dense(origin - half_region, origin + half_region);
    let free_count = centres.iter().filter(|&&p| dense.box_free(p, half)).count();
    eprintln!("box checks: {free_count} of 10000 free");
    c.bench_function("box_free_10k/dense", |b| {
        b.iter(|| {
            centres
                .iter()
                .filter(|&&p| dense.box_free(black_box(p), half))
                .count()
        });
    });
    c.bench_function("box_free_10k/map", |b| {
        b.iter(|| {
            centres
                .iter()
                .filter(|&&p| map.box_free(black_box(p), half))
                .count()
        });
    });
    // 144 gain rays of 20 m (the notes' 72 x 2) from one vertex.
    let dirs: Vec<Vec3> = (0..72)
        .flat_map(|i| {
            let az = (i as f32 * 5.0).to_radians();
            [-5.0f32, 5.0].map(|el| {
                let el = el.to_radians();
                Vec3::new(el.cos() * az.cos(), el.cos() * az.sin(), el.sin())
            })
        })
        .collect();
    c.bench_function("gain_rays_144x20m/dense", |b| {
        b.iter(|| {
            dirs.iter()
                .map(|&d| dense.ray_counts(origin, d, 20.0, None).unknown)
                .sum::<u32>()
        });
    });
}

criterion_group!(voxmap_benches, benches);
criterion_main!(voxmap_benches);
