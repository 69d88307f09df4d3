//! One LiDAR sweep as a planner receives it: returns in the body frame with the pose they were
//! taken from. The simulator's LiDAR fills it; planners read it and nothing else of the sensor.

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
}
