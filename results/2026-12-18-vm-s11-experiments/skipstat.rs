#![allow(clippy::unwrap_used, missing_docs)]
use std::collections::HashMap;
use glam::{DVec3, IVec3, Vec3};
use planning::Pose;
use voxel::Dda;
use voxmap::{MapConfig, VoxelMap, VoxelState};
use world::{Coverage, Lidar, LidarConfig, RobotBox, World};

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let scenario = scenario::load(std::path::Path::new(&args[1])).unwrap();
    let world = World::from_scenario(&scenario, &RobotBox::default()).unwrap();
    let traj: Vec<[f64; 5]> = std::fs::read_to_string(&args[2]).unwrap().lines().map(|l| {
        let v: Vec<f64> = l.split_whitespace().map(|x| x.parse().unwrap()).collect();
        [v[0], v[1], v[2], v[3], v[4]]
    }).collect();
    let shift: i32 = args[3].parse().unwrap();
    let lidar = Lidar::new(LidarConfig::default()).unwrap();
    let mut cov = Coverage::new(&world, 0.2).with_near_range(50.0);
    let mut map = VoxelMap::new(MapConfig::default()).unwrap();
    let side = 1 << shift;
    let (mut cv, mut cs, mut cj, mut mv, mut ms, mut mj) = (0u64, 0u64, 0u64, 0u64, 0u64, 0u64);
    let mut k = 0;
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
                let mut cmemo: HashMap<IVec3, bool> = HashMap::new();
                let mut mmemo: HashMap<IVec3, bool> = HashMap::new();
                for &e in &ends {
                    let mut prev_skip = false;
                    for v in Dda::new(o, e, 0.2) {
                        let key = v >> shift;
                        let s = *cmemo.entry(key).or_insert_with(|| {
                            let base = key * side;
                            (0..side * side * side).all(|i| {
                                let l = IVec3::new(i % side, (i / side) % side, i / (side * side));
                                cov.is_observed(((base + l).as_vec3() + 0.5) * 0.2)
                            })
                        });
                        cv += 1;
                        if s { cs += 1; if !prev_skip { cj += 1; } }
                        prev_skip = s;
                    }
                    let d = e - o;
                    let len = d.length();
                    let (b, excl) = if len <= 50.0 { (e, true) } else { (o + d * (50.0 / len), false) };
                    let walk: Vec<IVec3> = Dda::new(o, b, 0.2).collect();
                    let n = walk.len() - usize::from(excl);
                    let mut prev_skip = false;
                    for &v in &walk[..n] {
                        let key = v >> shift;
                        let s = *mmemo.entry(key).or_insert_with(|| {
                            let base = key * side;
                            (0..side * side * side).all(|i| {
                                let l = IVec3::new(i % side, (i / side) % side, i / (side * side));
                                map.state_at(base + l) != VoxelState::Unknown
                            })
                        });
                        mv += 1;
                        if s { ms += 1; if !prev_skip { mj += 1; } }
                        prev_skip = s;
                    }
                }
            }
            cov.integrate(o, &ends, false);
            map.integrate(o, &ends);
            k += 1;
        }
    }
    let _ = Vec3::ZERO;
    println!("sub-block {side}^3, {k} sweeps, sampled {}", k / 10);
    println!("coverage: visits {cv}, in fully-seen sub-blocks {cs} ({:.1}%), jumps {cj} (visits walked {} + jumps {} per ray)", 100.0 * cs as f64 / cv as f64, (cv - cs) as f64 / (k as f64 / 10.0 * 28800.0), cj as f64 / (k as f64 / 10.0 * 28800.0));
    println!("map: visits {mv}, in fully-known sub-blocks {ms} ({:.1}%), jumps {mj} (visits walked {} + jumps {} per ray)", 100.0 * ms as f64 / mv as f64, (mv - ms) as f64 / (k as f64 / 10.0 * 28800.0), mj as f64 / (k as f64 / 10.0 * 28800.0));
}
