//! Criterion benches of the policy's hot path: projecting one 28,800-point VLP-16 scan into a
//! range image by angle and by ray (target <= 30 us), and the 3-scan window stack plus the
//! octant choice. Figures: BENCHMARKS.md.
#![allow(clippy::unwrap_used, missing_docs)]

use std::hint::black_box;
use std::sync::Arc;

use criterion::{Criterion, criterion_group, criterion_main};
use glam::{DVec3, Vec3};
use lbplanner::{Projector, RangeImageConfig, Window, choose};
use planning::{Pose, Scan, ScanRays};

/// A scan from inside a straight tubular tunnel (radius 2.5 m along body x, end walls at
/// +-40 m): every ray returns, as underground.
fn tunnel_scan(pose: Pose, stamp_s: f64) -> Scan {
    // VLP-16 ray directions, azimuth-major: 1800 azimuth steps x 16 channels, -15..+15 deg
    // (the bench stays off the simulator; planner crates never depend on it).
    let dirs: Arc<[Vec3]> = (0..1800)
        .flat_map(|a| {
            let az = std::f64::consts::TAU * f64::from(a) / 1800.0;
            (0..16).map(move |ch| {
                let el = (-15.0 + 2.0 * f64::from(ch)).to_radians();
                DVec3::new(el.cos() * az.cos(), el.cos() * az.sin(), el.sin()).as_vec3()
            })
        })
        .collect();
    let points_body: Vec<Vec3> = dirs
        .iter()
        .map(|&d| {
            let radial = (d.y * d.y + d.z * d.z).sqrt();
            let to_wall = if radial > 0.0 { 2.5 / radial } else { f32::MAX };
            let to_end = if d.x.abs() > 0.0 {
                40.0 / d.x.abs()
            } else {
                f32::MAX
            };
            d * to_wall.min(to_end)
        })
        .collect();
    assert_eq!(points_body.len(), 28_800);
    Scan {
        stamp_s,
        pose,
        points_body,
        max_range_m: 100.0,
        rays: Some(ScanRays {
            ray_of_point: (0..dirs.len() as u32).collect(),
            directions_body: dirs,
        }),
    }
}

fn projection(c: &mut Criterion) {
    let proj = Projector::new(RangeImageConfig::default()).unwrap();
    let scan = tunnel_scan(Pose::default(), 0.0);
    c.bench_function("project_28800", |b| {
        b.iter(|| proj.project(black_box(&scan.points_body)))
    });
    // An older scan goes through the fused body -> world -> current-body motion.
    let current = Pose::new(DVec3::new(0.3, 0.05, 0.0), 0.04);
    c.bench_function("project_28800_moved", |b| {
        b.iter(|| proj.project_scan(black_box(&scan), black_box(&current)))
    });
    // The same with every 10th ray silent (the lanes shift off their lasers at each gap): a
    // bad case for the angle kernel's lane runs.
    let mut gaps = scan.clone();
    gaps.points_body = scan
        .points_body
        .iter()
        .enumerate()
        .filter(|(i, _)| i % 10 != 3)
        .map(|(_, p)| *p)
        .collect();
    gaps.rays = None;
    c.bench_function("project_moved_tenth_of_rays_silent", |b| {
        b.iter(|| proj.project_scan(black_box(&gaps), black_box(&current)))
    });
    // The newest scan in a window: binned by its rays (the table is built on the first call).
    let mut window = Window::new(RangeImageConfig::default()).unwrap();
    window.push(Arc::new(scan.clone()));
    let mut out = vec![0f32; 3 * 16 * 90];
    c.bench_function("project_28800_by_ray", |b| {
        b.iter(|| window.stack_into(black_box(&Pose::default()), &mut out))
    });
}

fn window_and_choice(c: &mut Criterion) {
    let mut window = Window::new(RangeImageConfig::default()).unwrap();
    for i in 0..3 {
        let pose = Pose::new(DVec3::new(0.15 * i as f64, 0.0, 0.0), 0.02 * i as f64);
        window.push(Arc::new(tunnel_scan(pose, 0.1 * i as f64)));
    }
    let current = Pose::new(DVec3::new(0.3, 0.0, 0.0), 0.04);
    // Fixed stand-in network outputs.
    let scores = [0.9f32, 0.7, 0.1, 0.0, 0.3, 0.0, 0.2, 0.8];
    let offsets = [[0.05f32, -0.02]; 8];
    // As the policy sees it: the newest scan at the current pose, the two older ones moved.
    let mut out = vec![0f32; 3 * 16 * 90];
    c.bench_function("window3_stack_and_choice", |b| {
        b.iter(|| {
            window.stack_into(black_box(&current), &mut out);
            choose(black_box(&scores), black_box(&offsets), 0.0, 0.5).unwrap()
        })
    });
}

criterion_group!(benches, projection, window_and_choice);
criterion_main!(benches);
