#![allow(clippy::unwrap_used, missing_docs)]
use glam::Vec3;
use std::hint::black_box;
use std::time::Instant;
use voxmap::Dda;

fn tube_scan(origin: Vec3) -> Vec<Vec3> {
    let mut points = Vec::with_capacity(28_800);
    for a in 0..1800 {
        let az = (a as f32 * 0.2).to_radians();
        for c in 0..16 {
            let el = (-15.0 + 2.0 * c as f32).to_radians();
            let d = Vec3::new(el.cos() * az.cos(), el.cos() * az.sin(), el.sin());
            let radial = (d.y * d.y + d.z * d.z).sqrt();
            let t_wall = if radial > 1e-9 { 4.0 / radial } else { f32::INFINITY };
            let t_cap = if d.x.abs() > 1e-9 { 30.0 / d.x.abs() } else { f32::INFINITY };
            points.push(origin + d * t_wall.min(t_cap));
        }
    }
    points
}

fn main() {
    let origin = Vec3::new(0.05, 0.07, 0.03);
    let scan = tube_scan(origin);
    for round in 0..5 {
        let t = Instant::now();
        let mut moves = 0u64;
        for _ in 0..20 {
            for &p in &scan {
                let mut w = Dda::new(origin, black_box(p), 0.2);
                while let Some(k) = w.step() {
                    moves += 1 + black_box(k) as u64 * 0;
                }
            }
        }
        let walk = t.elapsed().as_secs_f64() / 20.0;
        let t = Instant::now();
        let (mut jumps, mut jm) = (0u64, 0u64);
        for _ in 0..20 {
            for &p in &scan {
                let mut w = Dda::new(origin, black_box(p), 0.2);
                while let Some(n) = w.skip_cube::<4>((w.voxel() >> 2) << 2) {
                    jumps += 1;
                    jm += n;
                }
            }
        }
        let skip = t.elapsed().as_secs_f64() / 20.0;
        let t = Instant::now();
        let mut j8 = 0u64;
        for _ in 0..20 {
            for &p in &scan {
                let mut w = Dda::new(origin, black_box(p), 0.2);
                while let Some(_) = w.skip_cube::<8>((w.voxel() >> 3) << 3) {
                    j8 += 1;
                }
            }
        }
        let skip8 = t.elapsed().as_secs_f64() / 20.0;
        let t = Instant::now();
        for _ in 0..20 {
            for &p in &scan {
                black_box(Dda::new(origin, black_box(p), 0.2));
            }
        }
        let new = t.elapsed().as_secs_f64() / 20.0;
        println!(
            "round {round}: new only {:.2} ms; walk {:.2} ms ({} moves, {:.2} ns/move net); skip4 {:.2} ms ({} jumps, {:.1} moves/jump, {:.2} ns/jump net); skip8 {:.2} ms ({} jumps, {:.2} ns/jump net)",
            new * 1e3, walk * 1e3, moves / 20, (walk - new) * 1e9 / (moves / 20) as f64,
            skip * 1e3, jumps / 20, jm as f64 / jumps as f64, (skip - new) * 1e9 / (jumps / 20) as f64,
            skip8 * 1e3, j8 / 20, (skip8 - new) * 1e9 / (j8 / 20) as f64,
        );
    }
}
