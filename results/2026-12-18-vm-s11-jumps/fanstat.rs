//! How much of a real episode's coverage walks the fan jump could skip (an example of the
//! `world` crate: copy to suite/world/examples/fanstat.rs). Replays an episode's sweeps at
//! 10 Hz from its 1 Hz trajectory (interpolated), integrates them, and every tenth sweep
//! measures the fan-seen radius (observed bit only, slope of 15 degrees) and the share of the
//! walks' visits that Dda::advance_to would jump. Usage: fanstat SCENARIO TRAJECTORY N.
#![allow(clippy::unwrap_used, missing_docs)]
use glam::{DVec3, IVec3, Vec3};
use planning::Pose;
use voxel::Dda;
use world::{Coverage, Lidar, LidarConfig, RobotBox, World};

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let scenario = scenario::load(std::path::Path::new(&args[1])).unwrap();
    let world = World::from_scenario(&scenario, &RobotBox::default()).unwrap();
    let traj: Vec<[f64; 5]> = std::fs::read_to_string(&args[2]).unwrap().lines().map(|l| {
        let v: Vec<f64> = l.split_whitespace().map(|x| x.parse().unwrap()).collect();
        [v[0], v[1], v[2], v[3], v[4]]
    }).collect();
    let n: i32 = args[3].parse().unwrap();
    let lidar = Lidar::new(LidarConfig::default()).unwrap();
    let mut cov = Coverage::new(&world, 0.2).with_near_range(50.0);
    let tan = (15.0f32 + 0.01).to_radians().tan();
    let eps = 0.013f32;
    let (mut visits, mut skippable, mut rsum, mut rn) = (0u64, 0u64, 0f64, 0u64);
    let mut k = 0u64;
    for w in traj.windows(2) {
        for j in 0..10 {
            let f = j as f64 / 10.0;
            let p = DVec3::new(w[0][1] + f * (w[1][1] - w[0][1]), w[0][2] + f * (w[1][2] - w[0][2]), w[0][3] + f * (w[1][3] - w[0][3]));
            let mut dy = w[1][4] - w[0][4];
            while dy > std::f64::consts::PI { dy -= 2.0 * std::f64::consts::PI; }
            while dy < -std::f64::consts::PI { dy += 2.0 * std::f64::consts::PI; }
            let pose = Pose::new(p, w[0][4] + f * dy);
            let ranges = lidar.sweep(&world, &pose, k, false);
            let ends = lidar.ray_ends(&ranges, &pose);
            let o = pose.position_m.as_vec3();
            if k % 10 == 5 {
                let c = (o / 0.2).floor().as_ivec3();
                let mut r2 = (n as f32 * 0.2).powi(2);
                for dz in -n..=n { for dy in -n..=n { for dx in -n..=n {
                    let v = c + IVec3::new(dx, dy, dz);
                    let lo = v.as_vec3() * 0.2 - o;
                    let hi = lo + Vec3::splat(0.2);
                    let zmin = if lo.z <= 0.0 && hi.z >= 0.0 { 0.0 } else { lo.z.abs().min(hi.z.abs()) };
                    let rho_max = (lo.x.abs().max(hi.x.abs()).powi(2) + lo.y.abs().max(hi.y.abs()).powi(2)).sqrt();
                    if zmin > tan * rho_max + eps { continue; }
                    if cov.is_observed((v.as_vec3() + 0.5) * 0.2) { continue; }
                    let gap = lo.max(-hi).max(Vec3::ZERO);
                    r2 = r2.min(gap.length_squared());
                }}}
                let r = r2.sqrt() - 0.02;
                rsum += r as f64; rn += 1;
                for &e in &ends {
                    let len = o.distance(e);
                    let t = r / len;
                    let mut w = Dda::new(o, e, 0.2);
                    let total = w.len_left();
                    let skipped = if t > 0.0 { w.advance_to(t) } else { 0 };
                    visits += total; skippable += skipped;
                }
            }
            cov.integrate(o, &ends, false);
            k += 1;
        }
    }
    println!("search {n} voxels: mean fan-seen radius {:.2} m over {rn} sweeps; visits {visits}, jumped {skippable} ({:.1}%)", rsum / rn as f64, 100.0 * skippable as f64 / visits as f64);
}
