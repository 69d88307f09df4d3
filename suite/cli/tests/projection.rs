//! The policy's range images from scans recorded in flight over the evaluation worlds: a
//! window that bins the newest scan by its rays (by runs of laser groups when every ray
//! returns, ray by ray otherwise) gives, bit for bit, the by-angle projection.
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

/// Scans of a 12 s `gap` flight from the world's start, with a LiDAR of `max_range_m`.
fn flight(name: &str, max_range_m: f64) -> Vec<Arc<Scan>> {
    let file =
        Path::new(env!("CARGO_MANIFEST_DIR")).join(format!("../../scenarios/eval/{name}.yaml"));
    let scenario = scenario::load(&file).unwrap();
    let world = world::World::from_scenario(&scenario, &world::RobotBox::default()).unwrap();
    let mut planner = gap::Gap::new(gap::GapConfig::default()).unwrap();
    let config = EpisodeConfig {
        budget_s: Some(12.0),
        compute_charge: ComputeCharge::None,
        lidar: world::LidarConfig {
            max_range_m,
            ..world::LidarConfig::default()
        },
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
    // The eval worlds are closed within the VLP-16's 100 m: every ray returns. A 10 m LiDAR
    // in the mine leaves some rays without a return (binned ray by ray instead of by runs).
    let (mut every_ray_windows, mut some_ray_windows) = (0, 0);
    for (name, max_range_m) in [
        ("t-junction", 100.0),
        ("square-circuit", 100.0),
        ("mine", 100.0),
        ("mine", 10.0),
    ] {
        let scans = flight(name, max_range_m);
        assert!(scans.len() >= 100, "{name}: {} scans", scans.len());
        assert!(
            scans.iter().all(|s| s.rays.is_some()),
            "{name}: scans name their rays"
        );
        // Scans with a return on every ray, in ray order, take the by-runs path (the rest bin
        // ray by ray); both must be among the compared windows.
        let every_ray = |s: &Scan| {
            s.rays.as_ref().is_some_and(|r| {
                r.ray_of_point.len() == r.directions_body.len()
                    && r.ray_of_point.iter().zip(0u32..).all(|(&a, b)| a == b)
            })
        };
        let mut window = Window::new(RangeImageConfig::default()).unwrap();
        let (mut compared, mut newest_every_ray, mut newest_some_rays) = (0, 0, 0);
        // Every 7th window of three consecutive scans, seen from the newest scan's pose (as
        // the policy sees it) and from a pose between scans (every scan then moves).
        for i in (2..scans.len()).step_by(7) {
            let newest_first: Vec<Arc<Scan>> = (0..3).map(|k| Arc::clone(&scans[i - k])).collect();
            window.fill(&newest_first);
            if every_ray(&scans[i]) {
                newest_every_ray += 1;
            } else {
                newest_some_rays += 1;
            }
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
        every_ray_windows += newest_every_ray;
        some_ray_windows += newest_some_rays;
    }
    assert!(
        every_ray_windows >= 40 && some_ray_windows >= 10,
        "windows whose newest scan returns every ray: {every_ray_windows}, some rays: {some_ray_windows}"
    );
}
