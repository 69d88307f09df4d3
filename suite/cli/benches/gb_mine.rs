//! Criterion benches of one GB iteration: on a mid-mission snapshot of the mine world (the
//! expert flies the mine for `SNAPSHOT_MISSION_S`, then `plan()` is timed from clones of that
//! state), and the first round of a mission in the square circuit (one scan in the map: the
//! slowest round of the eval runs, since almost every sample of the local box is unknown);
//! and the snapshot's newest scan mapped again into its map (the expert's mapping of a sweep).
#![allow(clippy::unwrap_used, missing_docs)]

use std::path::PathBuf;
use std::sync::Arc;

use criterion::{BatchSize, Criterion, criterion_group, criterion_main};
use planning::{Observation, Planner, Scan};
use sim::{ComputeCharge, EpisodeConfig, EpisodeSetup, Recorder};

/// Mission time flown before the snapshot [s].
const SNAPSHOT_MISSION_S: f64 = 300.0;

/// Keeps the latest scans, to rebuild the observation of the snapshot.
#[derive(Default)]
struct LastScans(Vec<Arc<Scan>>);

impl Recorder for LastScans {
    fn scan(&mut self, scan: &Scan) -> Result<(), sim::record::RecordError> {
        self.0.insert(0, Arc::new(scan.clone()));
        self.0.truncate(3);
        Ok(())
    }
}

/// An evaluation world by name, with its scenario.
fn eval_world(name: &str) -> (scenario::Scenario, world::World) {
    let file =
        PathBuf::from(env!("CARGO_MANIFEST_DIR")).join(format!("../../scenarios/eval/{name}.yaml"));
    let scenario = scenario::load(&file).unwrap();
    let world = world::World::from_scenario(&scenario, &world::RobotBox::default()).unwrap();
    (scenario, world)
}

/// Times `plan(obs)` from clones of `planner`, after printing what one such call does.
fn bench_plan(c: &mut Criterion, id: &str, planner: &gbplanner::GbPlanner, obs: &Observation) {
    let plan = planner.clone().plan(obs).unwrap();
    eprintln!(
        "{id}: one iteration: {:?}, {} candidates",
        plan.stats,
        plan.candidates.len()
    );
    c.bench_function(id, |b| {
        b.iter_batched(
            || planner.clone(),
            |mut p| p.plan(obs).unwrap(),
            BatchSize::LargeInput,
        );
    });
}

fn gb_mine(c: &mut Criterion) {
    let (scenario, world) = eval_world("mine");
    let mut planner =
        gbplanner::GbPlanner::new(gbplanner::GbConfig::default(), scenario.seed).unwrap();
    let config = EpisodeConfig {
        budget_s: Some(SNAPSHOT_MISSION_S),
        compute_charge: ComputeCharge::None,
        ..EpisodeConfig::default()
    };
    let setup = EpisodeSetup::new(&world, &scenario, scenario.seed);
    let mut scans = LastScans::default();
    let result = sim::run_episode(setup, &config, &mut planner, &mut scans, |_| {}).unwrap();
    let pose = scans.0[0].pose;
    let obs = Observation {
        time_s: result.mission_time_s,
        pose,
        velocity_m_s: glam::DVec3::ZERO,
        scans: &scans.0,
    };
    eprintln!(
        "snapshot after {:.0} s: explored {:.0} m³, {} paths",
        result.mission_time_s, result.explored_volume_m3, result.paths_planned,
    );
    bench_plan(c, "gb_iteration/mine_snapshot", &planner, &obs);
    // The newest scan mapped again into the snapshot's map, as the expert maps each sweep of
    // an episode (a place seen, a few voxels new): on two threads as it maps, and on one.
    let scan = &scans.0[0];
    let origin = scan.pose.position_m.as_vec3();
    let points: Vec<glam::Vec3> = scan
        .points_body
        .iter()
        .map(|p| scan.pose.world_from_body(p.as_dvec3()).as_vec3())
        .collect();
    for (id, two_threads) in [
        ("map_integration/mine_snapshot_2threads", true),
        ("map_integration/mine_snapshot", false),
    ] {
        c.bench_function(id, |b| {
            b.iter_batched(
                || planner.map().clone(),
                |mut map| {
                    if two_threads {
                        map.integrate_parallel(origin, &points);
                    } else {
                        map.integrate(origin, &points);
                    }
                    map
                },
                BatchSize::LargeInput,
            );
        });
    }
}

fn gb_first_round(c: &mut Criterion) {
    let (scenario, world) = eval_world("square-circuit");
    let pose = planning::Pose::new(
        glam::DVec3::from(scenario.start.position_m),
        scenario.start.yaw_rad,
    );
    let lidar = world::Lidar::new(world::LidarConfig::default()).unwrap();
    let scan = Arc::new(lidar.scan(&lidar.sweep(&world, &pose, 0, false), pose, 0.0));
    let mut planner =
        gbplanner::GbPlanner::new(gbplanner::GbConfig::default(), scenario.seed).unwrap();
    planner.observe(&scan);
    let scans = vec![scan];
    let obs = Observation {
        time_s: 0.0,
        pose,
        velocity_m_s: glam::DVec3::ZERO,
        scans: &scans,
    };
    bench_plan(c, "gb_iteration/square_first_round", &planner, &obs);
}

criterion_group! {
    name = benches;
    config = Criterion::default().sample_size(20);
    targets = gb_mine, gb_first_round
}
criterion_main!(benches);
