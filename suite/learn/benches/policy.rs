//! Criterion benches of the policy at flight time, on one thread: one LB iteration (three scans
//! → range images → inference → choice → 2 m path) in the T world, and inference alone with
//! tract through `ort` (the planner's path) and with tract's own API, side by side. Built with
//! `--features onnxruntime` and `ORT_DYLIB_PATH=/path/libonnxruntime.so`, the `ort` rows run on
//! ONNX Runtime instead (one `ort` backend per process), beside tract's own API.
//! Measured 2026-12-13 on the 2-core dev VM, idle: LB iteration 921 us (target 150: missed; the
//! three range-image projections take ~830 us of it), inference via ort/tract 94 us, tract's own
//! API 85 us.
#![allow(clippy::unwrap_used, missing_docs)]

use std::hint::black_box;
use std::path::{Path, PathBuf};
use std::sync::Arc;

use criterion::{Criterion, criterion_group, criterion_main};
use glam::DVec3;
use lbplanner::policy::{INPUT_LEN, INPUT_SHAPE};
use lbplanner::{Backend, LbConfig, LbPlanner, OnnxPolicy};
use planning::{Observation, Planner, Pose};
use tract_onnx::prelude::*;
use world::{Lidar, LidarConfig, RobotBox, World};

fn backend() -> (Backend, &'static str) {
    match std::env::var("ORT_DYLIB_PATH") {
        Ok(lib) if cfg!(feature = "onnxruntime") => {
            (Backend::OnnxRuntime(lib.into()), "onnxruntime")
        }
        _ => (Backend::Tract, "tract_via_ort"),
    }
}

fn policy(c: &mut Criterion) {
    let (_, bytes) = learn::init_onnx(&learn::NetConfig::default(), 1).unwrap();
    let (chosen, label) = backend();

    // Three consecutive sweeps 5 cm apart at the T world's start.
    let file =
        PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../scenarios/eval/t-junction.yaml");
    let scenario = scenario::load(&file).unwrap();
    let world = World::from_scenario(&scenario, &RobotBox::default()).unwrap();
    let start = Pose::new(
        DVec3::from(scenario.start.position_m),
        scenario.start.yaw_rad,
    );
    let lidar = Lidar::new(LidarConfig::default()).unwrap();
    let policy = OnnxPolicy::from_bytes(&bytes, Path::new("init-1.onnx"), chosen.clone()).unwrap();
    let mut planner = LbPlanner::with_policy(LbConfig::default(), policy).unwrap();
    let mut pose = start;
    let mut scans = Vec::new();
    for i in 0..3 {
        pose = Pose::new(
            start.position_m + DVec3::new(0.05 * i as f64, 0.0, 0.0),
            start.yaw_rad,
        );
        let ranges = lidar.sweep(&world, &pose, i, false);
        // Newest first, as the harness hands them over.
        scans.insert(0, Arc::new(lidar.scan(&ranges, pose, 0.1 * i as f64)));
    }
    let obs = Observation {
        time_s: 0.2,
        pose,
        velocity_m_s: DVec3::ZERO,
        scans: &scans,
    };
    c.bench_function(&format!("lb_iteration/{label}/t-junction"), |b| {
        b.iter(|| planner.plan(black_box(&obs)).unwrap())
    });

    let input: Vec<f32> = (0..INPUT_LEN).map(|i| (i % 97) as f32 / 97.0).collect();
    let mut policy = OnnxPolicy::from_bytes(&bytes, Path::new("init-1.onnx"), chosen).unwrap();
    c.bench_function(&format!("inference/{label}"), |b| {
        b.iter(|| policy.infer(black_box(&input)).unwrap())
    });

    let model = tract_onnx::onnx()
        .model_for_read(&mut bytes.as_slice())
        .unwrap()
        .into_optimized()
        .unwrap()
        .into_runnable()
        .unwrap();
    let tensor: Tensor = tract_ndarray::Array4::from_shape_vec(INPUT_SHAPE, input.clone())
        .unwrap()
        .into();
    c.bench_function("inference/tract_direct", |b| {
        b.iter(|| model.run(tvec!(tensor.clone().into())).unwrap())
    });
    let mut heads_only = tract_onnx::onnx()
        .model_for_read(&mut bytes.as_slice())
        .unwrap();
    heads_only
        .select_outputs_by_name(["scores", "offsets"])
        .unwrap();
    let heads_only = heads_only
        .into_optimized()
        .unwrap()
        .into_runnable()
        .unwrap();
    c.bench_function("inference/tract_direct_heads_only", |b| {
        b.iter(|| heads_only.run(tvec!(tensor.clone().into())).unwrap())
    });
}

criterion_group! {
    name = benches;
    config = Criterion::default().sample_size(30);
    targets = policy
}
criterion_main!(benches);
