//! The simulator and harness of tunnelbench: the ground-truth world, the LiDAR, the quadrotor
//! and its MPC, ground-truth coverage, the planner interface and the episode loop.
//!
//! Data flow of one episode: [`World`] → [`Lidar`] sweep → [`Coverage`] and
//! [`Planner::observe`] → [`Planner::plan`] when a path is done → [`PathTracker`] MPC →
//! [`Quadrotor`] → collision check, at fixed steps owned by [`run_episode`].

pub mod bvh;
pub mod coverage;
pub mod episode;
pub mod frames;
pub mod lidar;
pub mod mcap_log;
pub mod mpc;
pub mod planner;
pub mod record;
pub mod result;
pub mod vehicle;
pub mod world;

pub use coverage::Coverage;
pub use episode::{
    ComputeCharge, EpisodeConfig, EpisodeError, EpisodeSetup, Progress, run_episode,
};
pub use frames::{Pose, Waypoint, wrap_angle};
pub use lidar::{Lidar, LidarConfig, Scan};
pub use mcap_log::{McapOptions, McapRecorder};
pub use mpc::{MpcConfig, PathTracker};
pub use planner::{CandidatePath, DebugView, Observation, Plan, PlanError, Planner};
pub use record::{NullRecorder, Recorder};
pub use result::{EpisodeResult, Provenance, Termination};
pub use vehicle::{Quadrotor, QuadrotorLimits, VehicleState};
pub use world::{RayCaster, RobotBox, World};
