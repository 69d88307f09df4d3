//! Benchmark of one MPC solve (the tracker's QP) at a typical tracking state.
//! Run with `cargo bench -p vehicle --bench mpc`.

use criterion::{Criterion, criterion_group, criterion_main};
use glam::DVec3;
use planning::Waypoint;
use std::hint::black_box;
use vehicle::{MpcConfig, PathTracker};
use vehicle::{QuadrotorLimits, VehicleState};

fn mpc_solve(c: &mut Criterion) {
    let limits = QuadrotorLimits::default();
    let Ok(mut tracker) = PathTracker::new(MpcConfig::default(), limits) else {
        panic!("default MPC config must build");
    };
    let wp = |x: f64, y: f64, z: f64| Waypoint {
        position_m: DVec3::new(x, y, z),
        yaw_rad: 0.0,
    };
    let path = [wp(0.0, 0.0, 1.0), wp(5.0, 0.0, 1.0), wp(5.0, 2.0, 1.5)];
    let state = VehicleState {
        position_m: DVec3::new(0.0, 0.05, 1.0),
        velocity_m_s: DVec3::new(0.3, 0.0, 0.0),
        yaw_rad: 0.0,
    };
    tracker.set_path(&path, &state);
    // On the reference (the usual case): a few interior-point iterations.
    let mut t_s = 0.0;
    c.bench_function("mpc_solve_n20_tracking", |b| {
        b.iter(|| {
            t_s = (t_s + 0.1) % 16.0;
            let Some((position_m, velocity_m_s, yaw_rad)) = tracker.reference(t_s) else {
                panic!("path is set");
            };
            let on_ref = VehicleState {
                position_m: position_m + DVec3::new(0.02, -0.03, 0.01),
                velocity_m_s,
                yaw_rad,
            };
            black_box(tracker.command(black_box(&on_ref), t_s))
        })
    });
    // Far from the reference: input and velocity constraints active.
    let mut t_s = 0.0;
    c.bench_function("mpc_solve_n20_saturated", |b| {
        b.iter(|| {
            t_s = (t_s + 0.1) % 16.0;
            black_box(tracker.command(black_box(&state), t_s))
        })
    });
}

criterion_group!(benches, mpc_solve);
criterion_main!(benches);
