//! Criterion benches of one GB iteration: on a mid-mission snapshot of the mine world (the
//! expert flies the mine for `SNAPSHOT_MISSION_S`, then `plan()` is timed from clones of that
//! state), and the first round of a mission in the square circuit (one scan in the map: the
//! slowest round of the eval runs, since almost every sample of the local box is unknown).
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

fn gb_mine(c: &mut Criterion) {
    let file = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../scenarios/eval/mine.yaml");
    let scenario = scenario::load(&file).unwrap();
    let world = world::World::from_scenario(&scenario, &world::RobotBox::default()).unwrap();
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
    let mut probe = planner.clone();
    let plan = probe.plan(&obs).unwrap();
    eprintln!(
        "snapshot after {:.0} s: explored {:.0} m³, {} paths; one iteration: {:?}, {} candidates",
        result.mission_time_s,
        result.explored_volume_m3,
        result.paths_planned,
        plan.stats,
        plan.candidates.len()
    );
    c.bench_function("gb_iteration/mine_snapshot", |b| {
        b.iter_batched(
            || planner.clone(),
            |mut p| p.plan(&obs).unwrap(),
            BatchSize::LargeInput,
        );
    });
}

fn gb_first_round(c: &mut Criterion) {
    let file =
        PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../scenarios/eval/square-circuit.yaml");
    let scenario = scenario::load(&file).unwrap();
    let world = world::World::from_scenario(&scenario, &world::RobotBox::default()).unwrap();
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
    let mut probe = planner.clone();
    let plan = probe.plan(&obs).unwrap();
    eprintln!(
        "first round: {:?}, {} candidates",
        plan.stats,
        plan.candidates.len()
    );
    c.bench_function("gb_iteration/square_first_round", |b| {
        b.iter_batched(
            || planner.clone(),
            |mut p| p.plan(&obs).unwrap(),
            BatchSize::LargeInput,
        );
    });
}

criterion_group! {
    name = benches;
    config = Criterion::default().sample_size(20);
    targets = gb_mine, gb_first_round
}
criterion_main!(benches);
