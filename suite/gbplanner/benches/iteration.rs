//! One GBPlanner iteration on a mid-mission map: a branching tube world scanned from ~100
//! poses along its tunnels (full VLP-16 sweeps), then `plan()` from the junction.

use std::hint::black_box;
use std::sync::Arc;

use criterion::{Criterion, criterion_group, criterion_main};
use gbplanner::synthetic::TubeWorld;
use gbplanner::{GbConfig, GbPlanner};
use glam::{DVec3, Vec3};
use planning::{Observation, Planner, Pose};

fn mid_mission() -> (GbPlanner, Pose, Vec<Arc<planning::Scan>>) {
    // A main tunnel, a side branch and a slanted branch, radius 2.5 m.
    let world = TubeWorld {
        segments: vec![
            (Vec3::ZERO, Vec3::new(60.0, 0.0, 0.0)),
            (Vec3::new(30.0, 0.0, 0.0), Vec3::new(30.0, 40.0, 0.0)),
            (Vec3::new(45.0, 0.0, 0.0), Vec3::new(65.0, -25.0, 1.0)),
        ],
        radius_m: 2.5,
    };
    let mut planner = GbPlanner::new(GbConfig::default(), 1).expect("default config");
    let mut poses = world.poses_along(0, 0.5);
    poses.truncate(90); // 0 .. 44.5 m along the main tunnel
    poses.extend(world.poses_along(1, 0.5).into_iter().take(12));
    let mut last = None;
    for pose in poses {
        let scan = Arc::new(world.sweep(pose, 1800, 0.0));
        planner.observe(&scan);
        last = Some(scan);
    }
    let pose = Pose::new(DVec3::new(36.0, 0.0, 0.0), 0.0);
    let scans = last.into_iter().collect();
    (planner, pose, scans)
}

fn bench(c: &mut Criterion) {
    let (planner, pose, scans) = mid_mission();
    let obs = Observation {
        time_s: 0.0,
        pose,
        velocity_m_s: DVec3::ZERO,
        scans: &scans,
    };
    {
        let mut p = planner.clone();
        let plan = p.plan(&obs).expect("plan");
        eprintln!(
            "one iteration: {:?}\n  path {:.1} m, {} candidates",
            p.last_timing(),
            plan.length_m(),
            plan.candidates.len()
        );
    }
    let mut group = c.benchmark_group("gbplanner");
    group.sample_size(10);
    group.bench_function("plan_mid_mission", |b| {
        b.iter_batched(
            || planner.clone(),
            |mut p| black_box(p.plan(&obs).expect("plan")),
            criterion::BatchSize::LargeInput,
        )
    });
    group.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
