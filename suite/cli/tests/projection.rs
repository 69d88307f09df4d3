//! The policy's range images from scans recorded in flight over the evaluation worlds: a
//! window that bins the newest scan by its rays gives, bit for bit, the by-angle projection.
#![allow(clippy::unwrap_used, missing_docs)]

use std::path::Path;
use std::sync::Arc;

use lbplanner::{Projector, RangeImageConfig, Window};
use planning::Scan;
use sim::{ComputeCharge, EpisodeConfig, EpisodeSetup, Recorder};

/// Every scan of the flight.
#[derive(Default)]
struct AllScans(Vec<Arc<Scan>>);

impl Recorder for AllScans {
    fn scan(&mut self, scan: &Scan) -> Result<(), sim::record::RecordError> {
        self.0.push(Arc::new(scan.clone()));
        Ok(())
    }
}

/// Scans of a 12 s `gap` flight from the world's start.
fn flight(name: &str) -> Vec<Arc<Scan>> {
    let file =
        Path::new(env!("CARGO_MANIFEST_DIR")).join(format!("../../scenarios/eval/{name}.yaml"));
    let scenario = scenario::load(&file).unwrap();
    let world = world::World::from_scenario(&scenario, &world::RobotBox::default()).unwrap();
    let mut planner = gap::Gap::new(gap::GapConfig::default()).unwrap();
    let config = EpisodeConfig {
        budget_s: Some(12.0),
        compute_charge: ComputeCharge::None,
        ..EpisodeConfig::default()
    };
    let setup = EpisodeSetup::new(&world, &scenario, scenario.seed);
    let mut scans = AllScans::default();
    sim::run_episode(setup, &config, &mut planner, &mut scans, |_| {}).unwrap();
    scans.0
}

#[test]
fn binning_by_ray_equals_binning_by_angle_on_recorded_scans() {
    let projector = Projector::new(RangeImageConfig::default()).unwrap();
    for name in ["t-junction", "square-circuit", "mine"] {
        let scans = flight(name);
        assert!(scans.len() >= 100, "{name}: {} scans", scans.len());
        assert!(
            scans.iter().all(|s| s.rays.is_some()),
            "{name}: scans name their rays"
        );
        let mut window = Window::new(RangeImageConfig::default()).unwrap();
        let mut compared = 0;
        // Every 7th window of three consecutive scans, seen from the newest scan's pose (as
        // the policy sees it) and from a pose between scans (every scan then moves).
        for i in (2..scans.len()).step_by(7) {
            let newest_first: Vec<Arc<Scan>> = (0..3).map(|k| Arc::clone(&scans[i - k])).collect();
            window.fill(&newest_first);
            let mid = planning::Pose::new(
                (scans[i].pose.position_m + scans[i - 1].pose.position_m) / 2.0,
                scans[i].pose.yaw_rad,
            );
            for current in [scans[i].pose, mid] {
                let stack = window.stack(&current);
                for (image, scan) in stack.iter().zip(&newest_first) {
                    let reference = projector.project_scan(scan, &current);
                    assert!(
                        image.as_slice() == reference.as_slice(),
                        "{name}: scan {i} from {current:?}: images differ"
                    );
                    compared += 1;
                }
            }
        }
        assert!(compared >= 80, "{name}: {compared} images compared");
    }
}
