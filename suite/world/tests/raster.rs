//! The per-sweep rasteriser against the wide BVH on every shipped world: full VLP-16 sweeps
//! from the start pose and from random poses inside the tunnels give the BVH's hits and
//! misses, every hit within 1e-4 m (it also counts the rays that are not bit-identical: 0 on
//! the worlds shipped today).
#![allow(clippy::unwrap_used, missing_docs)]

use std::path::Path;

use glam::DVec3;
use planning::Pose;
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use world::{Lidar, LidarConfig, RayCaster, RobotBox, World};

/// Every scenario file under `scenarios/eval` and `scenarios/train`.
fn shipped() -> Vec<std::path::PathBuf> {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../scenarios");
    let mut files: Vec<_> = ["eval", "train"]
        .iter()
        .flat_map(|dir| std::fs::read_dir(root.join(dir)).unwrap())
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|x| x == "yaml"))
        .collect();
    files.sort();
    files
}

#[test]
fn sweeps_equal_the_bvh_on_every_shipped_world() {
    let lidar = Lidar::new(LidarConfig::default()).unwrap();
    let files = shipped();
    assert!(files.len() >= 17, "{} scenario files", files.len());
    for file in files {
        let scenario = scenario::load(&file).unwrap();
        let world = World::from_scenario(&scenario, &RobotBox::default()).unwrap();
        let (lo, hi) = world.bounds();
        let mut rng = ChaCha8Rng::seed_from_u64(scenario.seed);
        let mut poses = vec![Pose::new(
            DVec3::from(scenario.start.position_m),
            scenario.start.yaw_rad,
        )];
        // Random poses inside the tunnels (near walls too).
        while poses.len() < 7 {
            let p = DVec3::new(
                rng.random_range(f64::from(lo.x)..f64::from(hi.x)),
                rng.random_range(f64::from(lo.y)..f64::from(hi.y)),
                rng.random_range(f64::from(lo.z)..f64::from(hi.z)),
            );
            if world.contains_point(p) {
                poses.push(Pose::new(p, rng.random_range(-3.2..3.2)));
            }
        }
        let (mut rays, mut hits, mut inexact) = (0usize, 0usize, 0usize);
        for (k, pose) in poses.iter().enumerate() {
            let reference = lidar.cast_each(world.bvh(), pose, false);
            let raster = world.cast_sweep(&lidar, pose, k % 2 == 1);
            for (i, (r, b)) in raster.iter().zip(&reference).enumerate() {
                // The BVH's hits and misses, each hit within 1e-4 m (the same triangle test
                // on the same rays: nearly always the same bits).
                let close = world::raster::agrees_with_bvh(*r, *b);
                assert!(
                    close,
                    "{}: ray {i} from {pose:?}: raster {r:?}, BVH {b:?}",
                    file.display()
                );
                inexact += usize::from(r != b);
            }
            rays += raster.len();
            hits += raster.iter().flatten().count();
        }
        assert!(
            hits > rays / 2,
            "{}: {hits} of {rays} rays hit",
            file.display()
        );
        eprintln!(
            "{}: {rays} rays, {hits} hits, {inexact} not bit-identical to the BVH",
            file.file_name().unwrap().to_string_lossy()
        );
    }
}
