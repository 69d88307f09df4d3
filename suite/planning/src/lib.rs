//! The planning interface of tunnelbench: what a planner sees ([`Observation`], [`Scan`],
//! [`Pose`]) and what it returns ([`Plan`], [`Waypoint`], [`PlanError`]).
//!
//! Planners depend on this crate only, never on the simulator, so they *cannot* name the
//! ground-truth world or its coverage: a planner knows the robot's own state and its scans.

pub mod fast_atan;
pub mod frames;
pub mod planner;
pub mod robot;
pub mod scan;

pub use frames::{Pose, Waypoint, wrap_angle};
pub use planner::{CandidatePath, DebugView, Observation, Plan, PlanError, Planner};
pub use robot::RobotBox;
pub use scan::{Scan, ScanRays};
