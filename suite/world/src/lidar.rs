//! The simulated LiDAR (VLP-16 / Puck LITE geometry), producing `planning::Scan`s.
//! Rays are cast against the world mesh; points are returned in the body frame with the pose.

use std::sync::Arc;

use glam::{DVec3, Vec3};
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use planning::{Pose, Scan, ScanRays};

use crate::world::RayCaster;

/// LiDAR geometry and noise. Defaults: Velodyne VLP-16 / Puck LITE as in the paper.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct LidarConfig {
    /// Number of laser channels (rows), evenly spread in elevation. VLP-16: 16.
    pub channels: usize,
    /// Elevation of the lowest channel [deg]. VLP-16: -15.
    pub elevation_min_deg: f64,
    /// Elevation of the highest channel [deg]. VLP-16: +15.
    pub elevation_max_deg: f64,
    /// Azimuth steps per revolution. VLP-16 at 10 Hz: about 1800 (0.2 deg).
    pub azimuth_steps: usize,
    /// Sweeps per second [Hz]. VLP-16: 10.
    pub rate_hz: f64,
    /// Maximum range [m]; rays without a return within it give no point. VLP-16: 100.
    pub max_range_m: f64,
    /// Standard deviation of additive Gaussian range noise [m] (0 = exact; VLP-16 ~0.03).
    pub range_noise_std_m: f64,
}

impl Default for LidarConfig {
    fn default() -> Self {
        LidarConfig {
            channels: 16,
            elevation_min_deg: -15.0,
            elevation_max_deg: 15.0,
            azimuth_steps: 1800,
            rate_hz: 10.0,
            max_range_m: 100.0,
            range_noise_std_m: 0.0,
        }
    }
}

/// Why a LiDAR configuration is unusable, naming the field.
#[derive(Debug, thiserror::Error)]
#[error("lidar configuration: `{field}` {reason}")]
pub struct LidarConfigError {
    /// The offending field (the first, when a rule ties several).
    pub field: &'static str,
    /// What the field must satisfy.
    pub reason: &'static str,
}

/// The sensor: precomputed unit ray directions in the body frame, azimuth-major (all
/// channels of one azimuth are consecutive, which keeps neighbouring rays coherent).
#[derive(Debug, Clone)]
pub struct Lidar {
    config: LidarConfig,
    /// Shared with every scan's [`ScanRays`], so planners can key caches on it.
    dirs_body: Arc<[Vec3]>,
    /// Casting order: channel-major (one laser's whole revolution, then the next), so that
    /// consecutive rays are 0.2 deg apart and walk the same BVH nodes.
    cast_order: Vec<u32>,
}

/// Ranges of one sweep, one per ray in [`Lidar::directions_body`] order; `None` = no return.
pub type Ranges = Vec<Option<f32>>;

impl Lidar {
    /// A sensor from its configuration.
    pub fn new(config: LidarConfig) -> Result<Self, LidarConfigError> {
        let c = &config;
        let bad = |field, reason| Err(LidarConfigError { field, reason });
        if c.channels == 0 || c.azimuth_steps == 0 {
            return bad("channels", "and azimuth_steps must be at least 1");
        }
        if !(c.elevation_min_deg <= c.elevation_max_deg
            && c.elevation_min_deg >= -90.0
            && c.elevation_max_deg <= 90.0)
        {
            return bad(
                "elevation_min_deg",
                "and elevation_max_deg must satisfy -90 <= min <= max <= 90",
            );
        }
        if !(c.rate_hz > 0.0 && c.max_range_m > 0.0 && c.range_noise_std_m >= 0.0) {
            return bad(
                "rate_hz",
                "and max_range_m must be > 0, range_noise_std_m >= 0",
            );
        }
        let mut dirs_body = Vec::with_capacity(c.channels * c.azimuth_steps);
        for a in 0..c.azimuth_steps {
            let az = std::f64::consts::TAU * a as f64 / c.azimuth_steps as f64;
            for ch in 0..c.channels {
                let el = if c.channels == 1 {
                    0.0
                } else {
                    c.elevation_min_deg
                        + (c.elevation_max_deg - c.elevation_min_deg) * ch as f64
                            / (c.channels - 1) as f64
                }
                .to_radians();
                dirs_body
                    .push(DVec3::new(el.cos() * az.cos(), el.cos() * az.sin(), el.sin()).as_vec3());
            }
        }
        let (channels, steps) = (c.channels, c.azimuth_steps);
        let cast_order = (0..channels)
            .flat_map(|ch| (0..steps).map(move |a| (a * channels + ch) as u32))
            .collect();
        Ok(Lidar {
            config,
            dirs_body: dirs_body.into(),
            cast_order,
        })
    }

    /// The configuration.
    pub fn config(&self) -> &LidarConfig {
        &self.config
    }

    /// Unit ray directions in the body frame (azimuth-major).
    pub fn directions_body(&self) -> &[Vec3] {
        &self.dirs_body
    }

    /// Ray indices in casting order (channel-major: consecutive rays are 0.2 deg apart).
    /// Walking rays in this order keeps BVH nodes and voxel rows in cache.
    pub fn cast_order(&self) -> &[u32] {
        &self.cast_order
    }

    /// World-frame end points of a sweep's rays (azimuth-major, as [`Lidar::directions_body`]),
    /// each at its return or, without one, at the maximum range: every ray observes its length.
    pub fn ray_ends(&self, ranges: &Ranges, pose: &Pose) -> Vec<Vec3> {
        let origin = pose.position_m.as_vec3();
        let max = self.config.max_range_m as f32;
        let (s, c) = Self::yaw_sin_cos(pose);
        self.dirs_body
            .iter()
            .zip(ranges)
            .map(|(d, r)| origin + Self::world_direction(*d, s, c) * r.unwrap_or(max))
            .collect()
    }

    /// Sweep period [s].
    pub fn period_s(&self) -> f64 {
        1.0 / self.config.rate_hz
    }

    /// Casts every ray from `pose` (through [`RayCaster::cast_sweep`]). `parallel` spreads the
    /// work over rayon's threads; the result is the same either way. Noise (if configured) is
    /// drawn from `noise_seed` in ray order.
    pub fn sweep(
        &self,
        caster: &impl RayCaster,
        pose: &Pose,
        noise_seed: u64,
        parallel: bool,
    ) -> Ranges {
        let mut ranges = caster.cast_sweep(self, pose, parallel);
        if self.config.range_noise_std_m > 0.0 {
            let max = self.config.max_range_m as f32;
            let mut rng = ChaCha8Rng::seed_from_u64(noise_seed);
            let std = self.config.range_noise_std_m as f32;
            for r in ranges.iter_mut().flatten() {
                // Box-Muller; one normal per return keeps the stream aligned with the rays.
                let u1: f32 = rng.random::<f32>().max(f32::MIN_POSITIVE);
                let u2: f32 = rng.random();
                let n = (-2.0 * u1.ln()).sqrt() * (std::f32::consts::TAU * u2).cos();
                *r = (*r + std * n).clamp(0.0, max);
            }
        }
        ranges
    }

    /// Every ray from `pose`, one [`RayCaster::cast`] each, in casting order (over rayon's
    /// threads when `parallel`): the default of [`RayCaster::cast_sweep`], and its reference.
    pub fn cast_each<C: RayCaster + ?Sized>(
        &self,
        caster: &C,
        pose: &Pose,
        parallel: bool,
    ) -> Ranges {
        let origin = pose.position_m.as_vec3();
        let (s, c) = Self::yaw_sin_cos(pose);
        let max = self.config.max_range_m as f32;
        let cast = |&i: &u32| {
            caster.cast(
                origin,
                Self::world_direction(self.dirs_body[i as usize], s, c),
                max,
            )
        };
        let in_cast_order: Ranges = if parallel {
            self.cast_order
                .par_iter()
                .with_min_len(256)
                .map(cast)
                .collect()
        } else {
            self.cast_order.iter().map(cast).collect()
        };
        let mut ranges: Ranges = vec![None; in_cast_order.len()];
        for (&i, r) in self.cast_order.iter().zip(in_cast_order) {
            ranges[i as usize] = r;
        }
        ranges
    }

    /// `(sin, cos)` of the pose's yaw, as every caster rotates the rays by it.
    pub fn yaw_sin_cos(pose: &Pose) -> (f32, f32) {
        (pose.yaw_rad as f32).sin_cos()
    }

    /// The world-frame direction of body direction `d` at yaw `(s, c)` (the same bits for
    /// every caster, so their ranges can be compared exactly).
    #[inline(always)]
    pub fn world_direction(d: Vec3, s: f32, c: f32) -> Vec3 {
        Vec3::new(c * d.x - s * d.y, s * d.x + c * d.y, d.z)
    }

    /// The scan (returns only, body frame) of a sweep, with the ray of each return.
    pub fn scan(&self, ranges: &Ranges, pose: Pose, stamp_s: f64) -> Scan {
        let returns = ranges.iter().filter(|r| r.is_some()).count();
        let mut points_body = Vec::with_capacity(returns);
        let mut ray_of_point = Vec::with_capacity(returns);
        for (i, (d, r)) in self.dirs_body.iter().zip(ranges).enumerate() {
            if let Some(r) = r {
                // The law of `ScanRays`: the point is its ray's direction times its range.
                points_body.push(*d * *r);
                ray_of_point.push(i as u32);
            }
        }
        Scan {
            stamp_s,
            pose,
            points_body,
            max_range_m: self.config.max_range_m as f32,
            rays: Some(ScanRays {
                directions_body: Arc::clone(&self.dirs_body),
                ray_of_point,
            }),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::world::World;
    use crate::world::tests::box_room;
    use proptest::prelude::*;

    #[test]
    fn a_bad_config_names_its_field() {
        let e = Lidar::new(LidarConfig {
            channels: 0,
            ..LidarConfig::default()
        })
        .unwrap_err();
        assert_eq!(e.field, "channels");
        let e = Lidar::new(LidarConfig {
            max_range_m: -1.0,
            ..LidarConfig::default()
        })
        .unwrap_err();
        assert_eq!(e.field, "rate_hz");
        assert!(e.to_string().contains("max_range_m"), "{e}");
    }

    #[test]
    fn vlp16_geometry() {
        let lidar = Lidar::new(LidarConfig::default()).unwrap();
        let d = lidar.directions_body();
        assert_eq!(d.len(), 28_800);
        assert!(
            (d[0].z - (-15f32).to_radians().sin()).abs() < 1e-6,
            "first ray is the lowest laser"
        );
        assert!((d[15].z - 15f32.to_radians().sin()).abs() < 1e-6);
        assert!(
            (d[7].z - (-1f32).to_radians().sin()).abs() < 1e-6,
            "2 deg spacing"
        );
        assert!(
            d[0].y.abs() < 1e-6 && d[0].x > 0.0,
            "azimuth 0 is straight ahead"
        );
        assert!(d.iter().all(|v| (v.length() - 1.0).abs() < 1e-5));
    }

    #[test]
    fn bad_config_is_rejected() {
        for c in [
            LidarConfig {
                channels: 0,
                ..LidarConfig::default()
            },
            LidarConfig {
                max_range_m: 0.0,
                ..LidarConfig::default()
            },
            LidarConfig {
                elevation_min_deg: 20.0,
                ..LidarConfig::default()
            },
        ] {
            assert!(Lidar::new(c).is_err());
        }
    }

    #[test]
    fn parallel_and_noise_are_deterministic() {
        let world = World::new(box_room([20.0, 6.0, 4.0])).unwrap();
        let cfg = LidarConfig {
            range_noise_std_m: 0.03,
            ..LidarConfig::default()
        };
        let lidar = Lidar::new(cfg).unwrap();
        let pose = Pose::new(DVec3::new(5.0, 3.0, 2.0), 0.4);
        let a = lidar.sweep(&world, &pose, 7, true);
        let b = lidar.sweep(&world, &pose, 7, false);
        assert_eq!(a, b);
        assert!(
            a.iter().all(|r| r.is_some()),
            "a closed room returns every ray"
        );
    }

    /// Brute-force nearest ray/triangle hit (Möller–Trumbore) over all triangles.
    fn brute_force(mesh: &scenario::SurfaceMesh, o: Vec3, d: Vec3) -> Option<f32> {
        let mut best: Option<f32> = None;
        for t in &mesh.triangles {
            let [a, b, c] = t.map(|i| Vec3::from(mesh.vertices[i as usize]));
            let (e1, e2) = (b - a, c - a);
            let p = d.cross(e2);
            let det = e1.dot(p);
            if det.abs() < 1e-9 {
                continue;
            }
            let inv = 1.0 / det;
            let s = o - a;
            let u = s.dot(p) * inv;
            let q = s.cross(e1);
            let v = d.dot(q) * inv;
            let tt = e2.dot(q) * inv;
            if u >= -1e-6 && v >= -1e-6 && u + v <= 1.0 + 1e-6 && tt > 0.0 {
                best = Some(best.map_or(tt, |b| b.min(tt)));
            }
        }
        best
    }

    fn small_mesh() -> scenario::SurfaceMesh {
        // A room with a pillar-like bump: a tilted extra quad inside gives non-trivial hits.
        let mut m = box_room([8.0, 5.0, 3.0]);
        let base = m.vertices.len() as u32;
        m.vertices.extend([
            [4.0, 1.0, 0.0],
            [5.0, 2.5, 0.0],
            [4.5, 2.0, 2.5],
            [3.5, 1.5, 2.0],
        ]);
        m.triangles
            .extend([[base, base + 1, base + 2], [base, base + 2, base + 3]]);
        m
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(1000))]
        #[test]
        fn hits_lie_on_the_mesh_and_none_is_nearer(
            x in 0.5..7.5f32, y in 0.5..4.5f32, z in 0.3..2.7f32,
            az in 0.0..std::f32::consts::TAU, el in -1.4..1.4f32,
        ) {
            let mesh = small_mesh();
            let world = World::new(mesh.clone()).unwrap();
            let o = Vec3::new(x, y, z);
            let d = Vec3::new(el.cos() * az.cos(), el.cos() * az.sin(), el.sin());
            let reference = brute_force(&mesh, o, d);
            for (caster, hit) in [("bvh", world.cast(o, d, 100.0)), ("parry", world.cast_parry(o, d, 100.0))] {
                match (hit, reference) {
                    (Some(h), Some(r)) => prop_assert!((h - r).abs() < 1e-3, "{caster} {h} vs brute force {r}"),
                    (h, r) => prop_assert!(false, "{caster} {h:?} vs brute force {r:?}"),
                }
            }
        }
    }
}
