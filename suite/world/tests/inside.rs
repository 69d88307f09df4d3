//! Regression test for the ground-truth inside test on the mine mesh: a single parity ray
//! miscounted on a thin sheet of positions (it grazed a shared triangle edge), which ended a
//! mission with a false collision at [50.29, 30.81, 2.36]. The three-ray majority must not.
#![allow(clippy::unwrap_used, missing_docs)]

use std::path::PathBuf;

use glam::DVec3;
use planning::Pose;
use world::{RobotBox, World};

#[test]
fn inside_test_is_stable_where_one_ray_grazed_an_edge() {
    let file = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../scenarios/eval/mine.yaml");
    let scenario = scenario::load(&file).unwrap();
    let world = World::from_scenario(&scenario, &RobotBox::default()).unwrap();
    let centre = DVec3::new(50.29, 30.81, 2.36);
    let mut outside = 0;
    for i in -10..=10 {
        for j in -10..=10 {
            for k in -10..=10 {
                let p = centre + DVec3::new(f64::from(i), f64::from(j), f64::from(k)) * 0.001;
                outside += usize::from(!world.contains_point(p));
            }
        }
    }
    assert_eq!(
        outside, 0,
        "{outside} of 9261 points near the drift centre reported outside"
    );
    let pose = Pose::new(centre, 0.9);
    assert!(world.robot_box_free(&pose, &RobotBox::default()));
}
