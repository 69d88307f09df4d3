//! Poses and frames: the gravity-aligned body frame (x forward, y left, z up) and the world.
//! Transforms are named `a_from_b`: `point_in_world = world_from_body.transform(point_in_body)`.

use glam::DVec3;
use serde::{Deserialize, Serialize};

/// A gravity-aligned pose: body origin in the world and heading about world z.
///
/// The simulated LiDAR is modelled as level (gimbal-stabilised); roll and pitch of the
/// quadrotor do not tilt the scan. Planners work in this frame, as the paper's range images do.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct Pose {
    /// Body origin in the world frame [m].
    pub position_m: DVec3,
    /// Heading [rad], counter-clockwise from world +x.
    pub yaw_rad: f64,
}

impl Pose {
    /// A pose from a position and a heading.
    pub fn new(position_m: DVec3, yaw_rad: f64) -> Self {
        Pose {
            position_m,
            yaw_rad,
        }
    }

    /// Rotates a body-frame vector into the world frame (no translation).
    pub fn rotate_to_world(&self, v_body: DVec3) -> DVec3 {
        let (s, c) = self.yaw_rad.sin_cos();
        DVec3::new(
            c * v_body.x - s * v_body.y,
            s * v_body.x + c * v_body.y,
            v_body.z,
        )
    }

    /// Rotates a world-frame vector into the body frame (no translation).
    pub fn rotate_to_body(&self, v_world: DVec3) -> DVec3 {
        let (s, c) = self.yaw_rad.sin_cos();
        DVec3::new(
            c * v_world.x + s * v_world.y,
            -s * v_world.x + c * v_world.y,
            v_world.z,
        )
    }

    /// `point_in_world = world_from_body * point_in_body`.
    pub fn world_from_body(&self, point_in_body: DVec3) -> DVec3 {
        self.position_m + self.rotate_to_world(point_in_body)
    }

    /// `point_in_body = body_from_world * point_in_world`.
    pub fn body_from_world(&self, point_in_world: DVec3) -> DVec3 {
        self.rotate_to_body(point_in_world - self.position_m)
    }

    /// Unit heading vector in the world's horizontal plane.
    pub fn heading(&self) -> DVec3 {
        let (s, c) = self.yaw_rad.sin_cos();
        DVec3::new(c, s, 0.0)
    }
}

/// Wraps an angle to (-pi, pi].
pub fn wrap_angle(a_rad: f64) -> f64 {
    let two_pi = std::f64::consts::TAU;
    let mut a = a_rad.rem_euclid(two_pi);
    if a > std::f64::consts::PI {
        a -= two_pi;
    }
    a
}

/// A point of a planned path: where to be and which way to face.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Waypoint {
    /// Position in the world frame [m].
    pub position_m: DVec3,
    /// Desired heading at this point [rad].
    pub yaw_rad: f64,
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    fn vec3() -> impl Strategy<Value = DVec3> {
        (-100.0..100.0f64, -100.0..100.0f64, -100.0..100.0f64)
            .prop_map(|(x, y, z)| DVec3::new(x, y, z))
    }

    proptest! {
        #[test]
        fn body_world_round_trip(p in vec3(), q in vec3(), yaw in -10.0..10.0f64) {
            let pose = Pose::new(p, yaw);
            let back = pose.body_from_world(pose.world_from_body(q));
            prop_assert!((back - q).length() < 1e-9);
            let back = pose.world_from_body(pose.body_from_world(q));
            prop_assert!((back - q).length() < 1e-9);
        }

        #[test]
        fn rotation_keeps_length_and_height(q in vec3(), yaw in -10.0..10.0f64) {
            let pose = Pose::new(DVec3::ZERO, yaw);
            let w = pose.rotate_to_world(q);
            prop_assert!((w.length() - q.length()).abs() < 1e-9);
            prop_assert!((w.z - q.z).abs() < 1e-12);
        }

        #[test]
        fn wrap_angle_is_in_range_and_equivalent(a in -100.0..100.0f64) {
            let w = wrap_angle(a);
            prop_assert!(w > -std::f64::consts::PI - 1e-12 && w <= std::f64::consts::PI + 1e-12);
            prop_assert!((w.sin() - a.sin()).abs() < 1e-9 && (w.cos() - a.cos()).abs() < 1e-9);
        }
    }

    #[test]
    fn heading_points_forward() {
        let pose = Pose::new(DVec3::new(1.0, 2.0, 3.0), std::f64::consts::FRAC_PI_2);
        let ahead = pose.world_from_body(DVec3::X);
        assert!((ahead - DVec3::new(1.0, 3.0, 3.0)).length() < 1e-12);
        assert!((pose.heading() - DVec3::Y).length() < 1e-12);
    }
}
