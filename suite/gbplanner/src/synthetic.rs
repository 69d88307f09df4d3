//! Analytic tube worlds (unions of capsules) with a sphere-traced LiDAR, for this crate's
//! tests and benchmarks, so they need neither meshes nor the scenario crate.

use glam::Vec3;
use planning::{Pose, Scan};

/// A union of capsules (segments swept by a sphere): tunnels with rounded dead ends.
#[derive(Debug, Clone)]
pub struct TubeWorld {
    /// Tube axes, world frame [m].
    pub segments: Vec<(Vec3, Vec3)>,
    /// Tube radius [m].
    pub radius_m: f32,
}

impl TubeWorld {
    /// A T: a main tube along +x from the origin and a branch along +y from its middle.
    pub fn t_junction(main_m: f32, branch_m: f32, radius_m: f32) -> Self {
        let mid = Vec3::new(main_m / 2.0, 0.0, 0.0);
        TubeWorld {
            segments: vec![
                (Vec3::ZERO, Vec3::new(main_m, 0.0, 0.0)),
                (mid, mid + Vec3::new(0.0, branch_m, 0.0)),
            ],
            radius_m,
        }
    }

    /// Signed distance to the walls: negative inside the tunnels [m].
    pub fn sdf(&self, p: Vec3) -> f32 {
        self.segments
            .iter()
            .map(|(a, b)| {
                let ab = *b - *a;
                let t = ((p - *a).dot(ab) / ab.length_squared().max(1e-12)).clamp(0.0, 1.0);
                p.distance(*a + ab * t) - self.radius_m
            })
            .fold(f32::INFINITY, f32::min)
    }

    /// Range to the wall along unit `dir` from `origin` (inside), or `None` within `max_m`.
    pub fn cast(&self, origin: Vec3, dir: Vec3, max_m: f32) -> Option<f32> {
        let mut t = 0.0f32;
        for _ in 0..4000 {
            let s = self.sdf(origin + dir * t);
            if s > -2e-3 {
                return Some(t);
            }
            t += (-s).max(2e-3);
            if t > max_m {
                return None;
            }
        }
        None
    }

    /// A level VLP-16-like sweep (16 channels, -15..+15 deg) with `azimuth_steps` columns.
    pub fn sweep(&self, pose: Pose, azimuth_steps: usize, stamp_s: f64) -> Scan {
        let origin = pose.position_m.as_vec3();
        let mut points_body = Vec::new();
        for a in 0..azimuth_steps {
            let az = std::f32::consts::TAU * a as f32 / azimuth_steps as f32;
            for ch in 0..16 {
                let el = (-15.0 + 2.0 * ch as f32).to_radians();
                let d_body = Vec3::new(el.cos() * az.cos(), el.cos() * az.sin(), el.sin());
                let d_world = pose.rotate_to_world(d_body.as_dvec3()).as_vec3();
                if let Some(r) = self.cast(origin, d_world, 100.0) {
                    points_body.push(d_body * r);
                }
            }
        }
        Scan {
            stamp_s,
            pose,
            points_body,
            max_range_m: 100.0,
            rays: None,
        }
    }

    /// Poses every `step_m` along segment `k` of the world, heading along it.
    pub fn poses_along(&self, k: usize, step_m: f32) -> Vec<Pose> {
        let (a, b) = self.segments[k];
        let n = (a.distance(b) / step_m).floor() as usize;
        let d = (b - a).normalize_or_zero();
        let yaw = f64::from(d.y.atan2(d.x));
        (0..=n)
            .map(|i| Pose::new((a + d * (i as f32 * step_m)).as_dvec3(), yaw))
            .collect()
    }
}
