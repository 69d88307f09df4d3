//! Follow-the-gap: a naive, memoryless exploration baseline. From the latest scan it picks the
//! azimuth within +-90 deg of the heading with the deepest corridor the robot box fits in.
//!
//! For every candidate azimuth the planner sweeps the robot's cross-section (box width plus a
//! margin, box height plus a margin) along the ray and finds the nearest return inside that
//! corridor: the corridor's free depth. It flies `step_m` towards the deepest one, levelling
//! between the floor and ceiling it sees ahead. If nothing ahead is deep enough it turns back
//! (best azimuth behind). It has no map and no memory, so it can oscillate or revisit; it is
//! the honest floor under the other planners, not a strawman.

use glam::{DVec3, Vec3};
use planning::{Observation, Plan, PlanError, Planner, Pose, Waypoint, wrap_angle};
use serde::{Deserialize, Serialize};

/// Parameters of the follow-the-gap planner.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct GapConfig {
    /// Robot box, full size x, y, z [m] (default: [`planning::RobotBox`], the paper's
    /// 1.4 x 1.4 x 0.5, the box the simulator tests collisions with).
    pub robot_size_m: [f64; 3],
    /// Clearance added on each side of the box, laterally and vertically [m].
    pub margin_m: f64,
    /// Length of each planned path [m] (2 m, as the learned policy's paths).
    pub step_m: f64,
    /// Azimuth resolution of the search [deg].
    pub azimuth_step_deg: f64,
    /// Half-width of the forward sector searched first [deg] (90 = the front half).
    pub forward_half_angle_deg: f64,
    /// A direction is open when its corridor is free this far beyond the path end [m].
    pub lookahead_m: f64,
    /// Horizontal window ahead in which floor and ceiling are measured [m].
    pub level_window_m: [f64; 2],
    /// Largest climb or descent angle of a path [deg].
    pub max_climb_deg: f64,
}

impl Default for GapConfig {
    fn default() -> Self {
        GapConfig {
            robot_size_m: planning::RobotBox::default().size_m,
            margin_m: 0.3,
            step_m: 2.0,
            azimuth_step_deg: 2.0,
            forward_half_angle_deg: 90.0,
            lookahead_m: 1.5,
            level_window_m: [1.0, 6.0],
            max_climb_deg: 30.0,
        }
    }
}

/// A bad gap configuration, naming the field.
#[derive(Debug, thiserror::Error)]
#[error("gap planner configuration: `{field}` {reason}")]
pub struct GapConfigError {
    /// The offending field (the first, when a rule ties several).
    pub field: &'static str,
    /// What the field must satisfy.
    pub reason: String,
}

/// The follow-the-gap planner.
#[derive(Debug, Clone)]
pub struct Gap {
    config: GapConfig,
}

impl Gap {
    /// A planner with checked parameters.
    pub fn new(config: GapConfig) -> Result<Self, GapConfigError> {
        let c = &config;
        let positive = c.robot_size_m.iter().all(|s| *s > 0.0)
            && c.step_m > 0.0
            && c.azimuth_step_deg > 0.0
            && c.margin_m >= 0.0
            && c.lookahead_m >= 0.0;
        let bad = |field: &'static str, reason: &str| {
            Err(GapConfigError {
                field,
                reason: reason.to_string(),
            })
        };
        if !positive {
            return bad(
                "robot_size_m",
                "and step_m, azimuth_step_deg must be > 0; margin_m and lookahead_m >= 0",
            );
        }
        if !(c.forward_half_angle_deg > 0.0 && c.forward_half_angle_deg <= 180.0) {
            return bad("forward_half_angle_deg", "must be in (0, 180]");
        }
        if !(c.level_window_m[0] >= 0.0 && c.level_window_m[1] > c.level_window_m[0]) {
            return bad("level_window_m", "must be [near, far] with 0 <= near < far");
        }
        if !(c.max_climb_deg >= 0.0 && c.max_climb_deg < 90.0) {
            return bad("max_climb_deg", "must be in [0, 90)");
        }
        Ok(Gap { config })
    }

    /// The configuration.
    pub fn config(&self) -> &GapConfig {
        &self.config
    }

    /// Free depth [m] of the corridor at body azimuth `az` (0 = ahead, counter-clockwise):
    /// the along-track distance to the nearest point inside the robot's swept cross-section.
    pub fn corridor_depth_m(&self, points: &[Vec3], az: f64) -> f64 {
        let half_w = (self.config.robot_size_m[1] / 2.0 + self.config.margin_m) as f32;
        let half_h = (self.config.robot_size_m[2] / 2.0 + self.config.margin_m) as f32;
        let (s, c) = (az as f32).sin_cos();
        let mut depth = f32::INFINITY;
        for p in points {
            let along = c * p.x + s * p.y;
            if along <= 0.0 || along >= depth || p.z.abs() > half_h {
                continue;
            }
            let lateral = -s * p.x + c * p.y;
            if lateral.abs() <= half_w {
                depth = along;
            }
        }
        f64::from(depth)
    }

    /// Height change [m] to centre a path of length `len_m` at azimuth `az` between the floor
    /// and ceiling seen ahead (0 when either is unseen), limited by `max_climb_deg`.
    fn level_dz(&self, points: &[Vec3], az: f64, len_m: f64) -> f64 {
        let half_w = (self.config.robot_size_m[1] / 2.0) as f32;
        let [near, far] = self.config.level_window_m.map(|v| v as f32);
        let (s, c) = (az as f32).sin_cos();
        let (mut floor, mut ceiling) = (f32::NEG_INFINITY, f32::INFINITY);
        for p in points {
            let along = c * p.x + s * p.y;
            let lateral = -s * p.x + c * p.y;
            if along < near || along > far || lateral.abs() > half_w {
                continue;
            }
            if p.z < 0.0 {
                floor = floor.max(p.z);
            } else {
                ceiling = ceiling.min(p.z);
            }
        }
        if !(floor.is_finite() && ceiling.is_finite()) {
            return 0.0;
        }
        let limit = len_m * self.config.max_climb_deg.to_radians().tan();
        f64::from((floor + ceiling) / 2.0).clamp(-limit, limit)
    }

    /// The best azimuth among `candidates` by corridor depth (ties: smallest |azimuth|).
    fn deepest(
        &self,
        points: &[Vec3],
        candidates: impl Iterator<Item = f64>,
    ) -> Option<(f64, f64)> {
        candidates
            .map(|az| (az, self.corridor_depth_m(points, az)))
            .max_by(|a, b| a.1.total_cmp(&b.1).then(b.0.abs().total_cmp(&a.0.abs())))
    }
}

impl Planner for Gap {
    fn plan(&mut self, obs: &Observation<'_>) -> Result<Plan, PlanError> {
        let scan = obs
            .scans
            .first()
            .ok_or_else(|| PlanError::Internal("no scan in the observation".into()))?;
        // The scan in the current body frame.
        let points: Vec<Vec3> = scan
            .points_body
            .iter()
            .map(|p| {
                let world = scan.pose.world_from_body(p.as_dvec3());
                obs.pose.body_from_world(world).as_vec3()
            })
            .collect();
        let c = &self.config;
        let step = c.azimuth_step_deg.to_radians();
        let n = (c.forward_half_angle_deg.to_radians() / step).floor() as i64;
        let forward = (-n..=n).map(|k| k as f64 * step);
        let back_n = (std::f64::consts::PI / step).floor() as i64;
        let backward = (n + 1..=back_n).flat_map(|k| [k as f64 * step, -(k as f64) * step]);
        let need = c.step_m + c.robot_size_m[0] / 2.0 + c.lookahead_m;
        // Ahead if it is open; otherwise turn back if that is open; otherwise the deeper of
        // the two (a short step is better than giving up).
        let ahead = self.deepest(&points, forward);
        let (az, depth) = match ahead {
            Some((az, d)) if d >= need => (az, d),
            _ => {
                let behind = self.deepest(&points, backward);
                [ahead, behind]
                    .into_iter()
                    .flatten()
                    .max_by(|a, b| a.1.total_cmp(&b.1))
                    .ok_or_else(|| PlanError::NoPath("no azimuth to search".into()))?
            }
        };
        let len = c.step_m.min(depth - c.robot_size_m[0] / 2.0 - c.margin_m);
        if len < 0.2 {
            return Err(PlanError::NoPath(format!(
                "boxed in: the deepest corridor is {depth:.2} m, the robot needs more than {:.2} m",
                c.robot_size_m[0] / 2.0 + c.margin_m + 0.2
            )));
        }
        let dz = self.level_dz(&points, az, len);
        let yaw = wrap_angle(obs.pose.yaw_rad + az);
        let end_body = DVec3::new(len * az.cos(), len * az.sin(), dz);
        let pieces = (len / 0.5).ceil().max(1.0) as usize;
        let path = (0..=pieces)
            .map(|i| {
                let f = i as f64 / pieces as f64;
                Waypoint {
                    position_m: obs.pose.world_from_body(end_body * f),
                    yaw_rad: yaw,
                }
            })
            .collect();
        Ok(Plan::path(path))
    }

    fn name(&self) -> &str {
        "gap"
    }
}

/// The pose a plan ends at (for tests and diagnostics).
pub fn plan_end(plan: &Plan) -> Option<Pose> {
    plan.path.last().map(|w| Pose::new(w.position_m, w.yaw_rad))
}

#[cfg(test)]
mod tests {
    use std::sync::Arc;

    use super::*;
    use planning::Scan;

    /// Points of a straight corridor along body +x (and -x), walls at y = +-2, floor/ceiling
    /// at z = -1.5 / +1.5, closed at x = `end_m` ahead and x = -`back_m` behind.
    fn corridor(end_m: f32, back_m: f32) -> Vec<Vec3> {
        let mut pts = Vec::new();
        let mut x = -back_m;
        while x <= end_m {
            for z in [-1.0f32, -0.1, 0.1, 1.0] {
                pts.push(Vec3::new(x, 2.0, z));
                pts.push(Vec3::new(x, -2.0, z));
            }
            pts.push(Vec3::new(x, 0.0, -1.5));
            pts.push(Vec3::new(x, 0.0, 1.5));
            x += 0.1;
        }
        for y in [-1.5f32, -0.5, 0.0, 0.5, 1.5] {
            pts.push(Vec3::new(end_m, y, 0.0));
            pts.push(Vec3::new(-back_m, y, 0.0));
        }
        pts
    }

    fn observe(points: Vec<Vec3>, pose: Pose) -> Vec<Arc<Scan>> {
        vec![Arc::new(Scan {
            stamp_s: 0.0,
            pose,
            points_body: points,
            max_range_m: 100.0,
            rays: None,
        })]
    }

    #[test]
    fn goes_down_an_open_corridor() {
        let mut gap = Gap::new(GapConfig::default()).unwrap();
        let pose = Pose::new(DVec3::new(1.0, 1.0, 1.0), 0.5);
        let scans = observe(corridor(20.0, 5.0), pose);
        let obs = Observation {
            time_s: 0.0,
            pose,
            velocity_m_s: DVec3::ZERO,
            scans: &scans,
        };
        let plan = gap.plan(&obs).unwrap();
        let end = plan_end(&plan).unwrap();
        let moved = pose.body_from_world(end.position_m);
        assert!((moved.x - 2.0).abs() < 1e-6 && moved.y.abs() < 1e-6 && moved.z.abs() < 1e-6);
        assert!((plan.length_m() - 2.0).abs() < 1e-9);
    }

    #[test]
    fn a_bad_config_names_its_field() {
        let e = Gap::new(GapConfig {
            forward_half_angle_deg: 270.0,
            ..GapConfig::default()
        })
        .unwrap_err();
        assert_eq!(e.field, "forward_half_angle_deg");
        assert!(
            e.to_string()
                .contains("`forward_half_angle_deg` must be in (0, 180]"),
            "{e}"
        );
    }

    #[test]
    fn corridor_depth_is_the_nearest_blocking_point() {
        let gap = Gap::new(GapConfig::default()).unwrap();
        let pts = corridor(10.0, 5.0);
        assert!((gap.corridor_depth_m(&pts, 0.0) - 10.0).abs() < 1e-4);
        // Sideways the wall at 2 m blocks.
        assert!((gap.corridor_depth_m(&pts, std::f64::consts::FRAC_PI_2) - 2.0).abs() < 1e-4);
    }

    #[test]
    fn turns_back_at_a_dead_end() {
        let mut gap = Gap::new(GapConfig::default()).unwrap();
        let pose = Pose::new(DVec3::ZERO, 0.0);
        let scans = observe(corridor(2.5, 15.0), pose);
        let obs = Observation {
            time_s: 0.0,
            pose,
            velocity_m_s: DVec3::ZERO,
            scans: &scans,
        };
        let plan = gap.plan(&obs).unwrap();
        let end = plan_end(&plan).unwrap();
        assert!(
            end.position_m.x < -1.9,
            "should head back, went to {:?}",
            end.position_m
        );
    }

    #[test]
    fn levels_between_floor_and_ceiling() {
        let gap = Gap::new(GapConfig::default()).unwrap();
        // Floor at -2.0, ceiling at +1.0: the middle is 0.5 m down.
        let pts: Vec<Vec3> = (10..60)
            .flat_map(|i| {
                let x = i as f32 * 0.1;
                [Vec3::new(x, 0.0, -2.0), Vec3::new(x, 0.0, 1.0)]
            })
            .collect();
        assert!((gap.level_dz(&pts, 0.0, 2.0) + 0.5).abs() < 1e-6);
    }

    #[test]
    fn boxed_in_is_an_error_not_a_path() {
        let mut gap = Gap::new(GapConfig::default()).unwrap();
        let pts: Vec<Vec3> = (0..360)
            .map(|d| {
                let a = (d as f32).to_radians();
                Vec3::new(0.6 * a.cos(), 0.6 * a.sin(), 0.0)
            })
            .collect();
        let pose = Pose::default();
        let scans = observe(pts, pose);
        let obs = Observation {
            time_s: 0.0,
            pose,
            velocity_m_s: DVec3::ZERO,
            scans: &scans,
        };
        assert!(matches!(gap.plan(&obs), Err(PlanError::NoPath(_))));
    }

    #[test]
    fn bad_config_is_rejected() {
        assert!(
            Gap::new(GapConfig {
                step_m: 0.0,
                ..GapConfig::default()
            })
            .is_err()
        );
        assert!(
            Gap::new(GapConfig {
                level_window_m: [3.0, 1.0],
                ..GapConfig::default()
            })
            .is_err()
        );
    }
}
