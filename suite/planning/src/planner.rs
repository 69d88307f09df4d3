//! The planner interface: what a planner sees (`Observation`) and what it returns (`Plan`).
//! Planners never see the world; they get scans in the body frame and the robot's own state.

use std::collections::BTreeMap;
use std::sync::Arc;

use glam::{DVec3, Vec3};
use serde::{Deserialize, Serialize};

use crate::frames::{Pose, Waypoint};
use crate::scan::Scan;

/// Everything a planner may know at a planning call.
#[derive(Debug, Clone)]
pub struct Observation<'a> {
    /// Mission time [s] (simulated flight plus charged compute).
    pub time_s: f64,
    /// Current pose of the robot.
    pub pose: Pose,
    /// Current velocity in the world frame [m/s].
    pub velocity_m_s: DVec3,
    /// The most recent scans, newest first (at most `EpisodeConfig::scans_in_observation`).
    pub scans: &'a [Arc<Scan>],
}

/// A candidate path an expert scored, kept for diagnostics and policy labels.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct CandidatePath {
    /// Waypoints in the world frame, starting at the robot.
    pub waypoints: Vec<Waypoint>,
    /// Expected gain the planner assigned to the path (planner units).
    pub gain: f64,
    /// Path length [m].
    pub length_m: f64,
}

/// What a planner returns.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct Plan {
    /// Path to fly, starting near the robot's position. Empty with `done` set ends the mission.
    pub path: Vec<Waypoint>,
    /// The planner considers exploration complete.
    pub done: bool,
    /// Candidate paths the planner scored (experts), possibly empty.
    pub candidates: Vec<CandidatePath>,
    /// Octant scores a policy predicted, if any.
    pub octant_scores: Option<[f32; 8]>,
    /// Named per-iteration figures (compute split in seconds with an `_s` suffix, graph and
    /// map sizes...), copied into the episode's iteration records.
    pub stats: BTreeMap<String, f64>,
}

/// What a planner can show of its internals in a log. Only asked for when a recorder wants
/// it, so building it costs nothing in unrecorded runs.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct DebugView {
    /// Voxel size of `occupied_voxels` [m].
    pub voxel_m: f32,
    /// Centres of the planner's occupied voxels, world frame [m].
    pub occupied_voxels: Vec<Vec3>,
    /// Edges of the planner's graph, world frame [m].
    pub graph_edges: Vec<[Vec3; 2]>,
}

impl Plan {
    /// A plan that just flies `path`.
    pub fn path(path: Vec<Waypoint>) -> Self {
        Plan {
            path,
            ..Plan::default()
        }
    }

    /// Total length of the path [m].
    pub fn length_m(&self) -> f64 {
        self.path
            .windows(2)
            .map(|w| (w[1].position_m - w[0].position_m).length())
            .sum()
    }
}

/// Why a planner could not plan.
#[derive(Debug, thiserror::Error)]
pub enum PlanError {
    /// The planner found no admissible path (the episode ends with this reason).
    #[error("no admissible path: {0}")]
    NoPath(String),
    /// The planner's own computation failed (bad model output, numeric failure...).
    #[error("planner failure: {0}")]
    Internal(String),
}

/// A exploration planner. Only `plan` is required; the hooks default to no-ops.
///
/// `Send`: the harness runs `observe` on one core while it integrates ground truth on the
/// other.
pub trait Planner: Send {
    /// Plans the next path from what the robot has seen.
    fn plan(&mut self, obs: &Observation<'_>) -> Result<Plan, PlanError>;

    /// Called with every new scan (10 Hz), for planners that build a map. Its cost is measured
    /// and reported apart from `plan`.
    fn observe(&mut self, _scan: &Scan) {}

    /// The planner's map and graph for logs (default: nothing to show).
    fn debug_view(&self) -> Option<DebugView> {
        None
    }

    /// Forget everything before a new episode.
    fn reset(&mut self) {}

    /// Short name used in results (`gap`, `gb`, `lb`).
    fn name(&self) -> &str;
}
