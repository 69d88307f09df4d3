//! One LiDAR sweep as a planner receives it: returns in the body frame with the pose they were
//! taken from, and which sensor ray each return came from. Planners read it and nothing else.

use std::sync::Arc;

use glam::Vec3;

use crate::frames::Pose;

/// One LiDAR sweep: returns in the body frame, with the pose they were taken from.
#[derive(Debug, Clone, PartialEq)]
pub struct Scan {
    /// Mission time of the sweep [s].
    pub stamp_s: f64,
    /// `world_from_body` at the sweep (the sensor sits at the body origin).
    pub pose: Pose,
    /// Returns in the body frame [m]; rays without a return within range give no point.
    pub points_body: Vec<Vec3>,
    /// The sensor's maximum range [m].
    pub max_range_m: f32,
    /// Which ray of the sensor each return lies on, when the sensor says so (`None` for
    /// points of unknown origin). Lets a planner bin returns by index instead of by angle.
    pub rays: Option<ScanRays>,
}

/// The rays behind a scan's returns.
///
/// Law: `points_body[i]` is `directions_body[ray_of_point[i]]` times the return's range (one
/// f32 product), so the point's direction *is* that ray's. Whoever fills it keeps the law;
/// a planner may rely on it.
#[derive(Debug, Clone, PartialEq)]
pub struct ScanRays {
    /// The sensor's unit ray directions in the body frame, one shared table per sensor (the
    /// same `Arc` in every scan of it, so planners can cache what they derive from it).
    pub directions_body: Arc<[Vec3]>,
    /// For each point of `points_body`, its ray's index in `directions_body`.
    pub ray_of_point: Vec<u32>,
}
