//! Volumetric gain with gbplanner1's ray model: rays on an azimuth x elevation grid walk the
//! map from a vertex, counting unknown and free voxels until an occupied one stops them.
//!
//! Only voxels inside the gain bound (local box + extension, intersected with the vertex's
//! +- range box) count, as `computeVolumetricGainRayModel` does. Rays are unit directions
//! (cos el cos az, cos el sin az, sin el) of length `range`; gbplanner's endpoints
//! (r cos az, r sin az, r sin el) are a hair longer off the horizontal, which we ignore.

use glam::Vec3;

use crate::config::GbConfig;
use voxmap::RayBounds;

/// What one ray saw: voxmap's own tally.
pub use voxmap::RayCounts as RayTally;

/// Anything that can walk a gain ray (the dense snapshot, the sparse map, test fakes).
pub trait RayCounter {
    /// Walks from `origin` along unit `dir` up to `max_m`, counting voxels inside `bounds`
    /// (world min, max); stops at the first occupied voxel.
    fn count_ray(&self, origin: Vec3, dir: Vec3, max_m: f32, bounds: RayBounds) -> RayTally;

    /// [`Self::count_ray`] of every ray from `origin` along `dirs`, in order, into `out`
    /// (cleared first).
    fn count_rays(
        &self,
        origin: Vec3,
        dirs: &[Vec3],
        max_m: f32,
        bounds: RayBounds,
        out: &mut Vec<RayTally>,
    ) {
        out.clear();
        out.extend(
            dirs.iter()
                .map(|d| self.count_ray(origin, *d, max_m, bounds)),
        );
    }
}

/// The collision snapshot counts ray by ray (the planner's gains read a [`voxmap::RayGrid`]).
impl RayCounter for voxmap::DenseGrid {
    fn count_ray(&self, origin: Vec3, dir: Vec3, max_m: f32, bounds: RayBounds) -> RayTally {
        self.ray_counts(origin, dir, max_m, bounds)
    }
}

/// The gain snapshot counts a vertex's rays in lockstep ([`voxmap::RayGrid::ray_counts_many`]).
impl RayCounter for voxmap::RayGrid {
    fn count_ray(&self, origin: Vec3, dir: Vec3, max_m: f32, bounds: RayBounds) -> RayTally {
        self.ray_counts(origin, dir, max_m, bounds)
    }

    fn count_rays(
        &self,
        origin: Vec3,
        dirs: &[Vec3],
        max_m: f32,
        bounds: RayBounds,
        out: &mut Vec<RayTally>,
    ) {
        self.ray_counts_many(origin, dirs, max_m, bounds, out);
    }
}

impl RayCounter for voxmap::VoxelMap {
    fn count_ray(&self, origin: Vec3, dir: Vec3, max_m: f32, bounds: RayBounds) -> RayTally {
        self.ray_counts(origin, dir, max_m, bounds)
    }
}

/// Gain of one vertex.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct VolumetricGain {
    /// Unknown voxels over all rays (a voxel crossed by two rays counts twice, as gbplanner).
    pub unknown: u32,
    /// Free voxels over all rays.
    pub free: u32,
    /// Rays stopped by an occupied voxel.
    pub occupied: u32,
    /// Weighted sum: unknown * w_u + free * w_f + occupied * w_o.
    pub gain: f64,
    /// Enough unknown space for a frontier (gbplanner's `isFrontier`).
    pub is_frontier: bool,
}

/// The ray model: directions, weights, range and frontier threshold.
#[derive(Debug, Clone)]
pub struct GainModel {
    dirs: Vec<Vec3>,
    range_m: f32,
    weights: [f64; 3],
    frontier_unknown_voxels: f64,
    gain_unknown_voxels: f64,
}

impl GainModel {
    /// The model a configuration describes; `voxel_m` converts the frontier fraction into a
    /// voxel count: unknown * voxel_m / (rays * range) >= fraction.
    pub fn new(c: &GbConfig) -> Self {
        let mut dirs = Vec::with_capacity(c.gain_rays());
        for el in &c.gain_elevations_deg {
            let el = el.to_radians();
            for a in 0..c.gain_azimuth_rays {
                // gbplanner starts at -pi and steps by the resolution.
                let az = -std::f32::consts::PI
                    + std::f32::consts::TAU * a as f32 / c.gain_azimuth_rays as f32;
                dirs.push(Vec3::new(
                    el.cos() * az.cos(),
                    el.cos() * az.sin(),
                    el.sin(),
                ));
            }
        }
        let full = dirs.len() as f64 * f64::from(c.gain_range_m);
        GainModel {
            dirs,
            range_m: c.gain_range_m,
            weights: [
                c.unknown_voxel_gain,
                c.free_voxel_gain,
                c.occupied_voxel_gain,
            ],
            frontier_unknown_voxels: c.frontier_unknown_fraction * full / f64::from(c.map.voxel_m),
            gain_unknown_voxels: c.gain_unknown_fraction * full / f64::from(c.map.voxel_m),
        }
    }

    /// Unit ray directions.
    pub fn directions(&self) -> &[Vec3] {
        &self.dirs
    }

    /// Unknown voxels a vertex needs to be a frontier.
    pub fn frontier_unknown_voxels(&self) -> f64 {
        self.frontier_unknown_voxels
    }

    /// Unknown voxels a vertex needs to count as exploration gain (`gain_unknown_fraction`).
    pub fn gain_unknown_voxels(&self) -> f64 {
        self.gain_unknown_voxels
    }

    /// True if a vertex saw enough unknown voxels to count as exploration gain.
    pub fn has_gain(&self, g: &VolumetricGain) -> bool {
        f64::from(g.unknown) >= self.gain_unknown_voxels
    }

    /// Gain at `p`, counting only voxels inside `bound` (intersected with p +- range); `None`
    /// bound means the range box alone (gbplanner's `NoBound` variant for global frontiers).
    pub fn evaluate(
        &self,
        map: &(impl RayCounter + ?Sized),
        p: Vec3,
        bound: Option<(Vec3, Vec3)>,
    ) -> VolumetricGain {
        let r = Vec3::splat(self.range_m);
        let (mut lo, mut hi) = (p - r, p + r);
        if let Some((bmin, bmax)) = bound {
            lo = lo.max(bmin);
            hi = hi.min(bmax);
        }
        let mut g = VolumetricGain::default();
        let mut tallies = Vec::with_capacity(self.dirs.len());
        map.count_rays(p, &self.dirs, self.range_m, Some((lo, hi)), &mut tallies);
        for t in &tallies {
            g.unknown += t.unknown;
            g.free += t.free;
            g.occupied += u32::from(t.hit_occupied);
        }
        g.gain = f64::from(g.unknown) * self.weights[0]
            + f64::from(g.free) * self.weights[1]
            + f64::from(g.occupied) * self.weights[2];
        g.is_frontier = f64::from(g.unknown) >= self.frontier_unknown_voxels;
        g
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A fake map: free up to a wall at x = 3 (for rays going +x), unknown elsewhere; one
    /// 0.2 m voxel per 0.2 m of ray.
    struct Fake;
    impl RayCounter for Fake {
        fn count_ray(&self, _: Vec3, d: Vec3, max_m: f32, _: RayBounds) -> RayTally {
            if d.x > 0.9999 {
                RayTally {
                    unknown: 0,
                    free: 15,
                    hit_occupied: true,
                }
            } else {
                RayTally {
                    unknown: (max_m / 0.2).round() as u32,
                    free: 0,
                    hit_occupied: false,
                }
            }
        }
    }

    #[test]
    fn rays_follow_the_gbplanner_grid() {
        let m = GainModel::new(&GbConfig::default());
        assert_eq!(m.directions().len(), 144);
        // Elevation 0 row contains +x (azimuth 0 = index 36) and -x (index 0).
        assert!(m.directions()[72 + 36].distance(Vec3::X) < 1e-6);
        assert!(m.directions()[72].distance(-Vec3::X) < 1e-6);
        let el = m.directions()[0].z.asin().to_degrees();
        assert!((el + 5.0).abs() < 1e-4);
        // 10 % of 144 rays x 20 m at 0.2 m voxels.
        assert!((m.frontier_unknown_voxels() - 1440.0).abs() < 1e-3);
    }

    #[test]
    fn weights_and_frontier_flag() {
        let m = GainModel::new(&GbConfig::default());
        let g = m.evaluate(&Fake, Vec3::ZERO, None);
        // One ray (elevation 0, azimuth 0) hits the wall: 15 free, 1 occupied.
        assert_eq!(g.free, 15);
        assert_eq!(g.occupied, 1);
        assert_eq!(g.unknown, 143 * 100);
        assert!((g.gain - (143.0 * 100.0 * 50.0 + 15.0 * 2.0)).abs() < 1e-9);
        assert!(g.is_frontier);
    }
}
