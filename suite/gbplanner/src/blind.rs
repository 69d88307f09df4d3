//! The sensor's blind collar (our replacement for gbplanner1's initial motion): the thin
//! slivers of the robot's own height band that a level +-15 deg fan cannot see near itself.
//!
//! At the start the map holds one level sweep. Within planar distance r of the sensor the fan
//! observes only `|dz| <= r tan 15 deg`, so up to `r = h / tan 15 deg` (1.5 m for the 0.4 m
//! half height of the planning box) the top and bottom of every box around the robot touch
//! unknown voxels. gbplanner's `augmentFreeBox` clears the robot's box itself; every edge out of
//! it still sweeps those slivers, so the first graph can have no edge at all (square circuit
//! seed 1 and three training worlds: `planner_error` at the first plan). gbplanner1 solves it
//! with a blind initial motion (take-off and a forward move before planning starts). We move
//! nothing blind. Instead, when the root cannot be left with any planning box, the unknown
//! voxels of the collar (planar distance <= `radius_m`, height within the band) are set free
//! *per azimuth sector and side* only where the fan's edge channel in that sector travelled
//! past the collar: there the ceiling (floor) is at least `radius_m tan 15 deg` away from the
//! sensor at the collar's rim, and an obstacle would have to hang into the band from above
//! (rise from below) inside the collar without crossing the edge ray to be missed.

use std::f32::consts::TAU;

use glam::{IVec3, Vec3};
use sim::Scan;
use voxmap::{VoxelMap, VoxelState};

/// Azimuth sectors of the collar.
const SECTORS: usize = 72;

/// Points within this of the scan's highest (lowest) elevation belong to its edge channel
/// [rad] (1 deg: channels are 2 deg apart).
const EDGE_TOLERANCE_RAD: f32 = 0.0175;

/// What a clearing did.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct CollarClearing {
    /// Voxels set from unknown to free.
    pub cleared_voxels: usize,
    /// Sector sides (of `2 * SECTORS`) whose edge ray passed the collar.
    pub open_sides: usize,
}

/// Sets free the unknown voxels of the collar around `scan`'s sensor: planar distance at most
/// `radius_m`, height within `band_m` of the sensor, in the sectors and on the sides (above,
/// below) where the scan's edge channel reached past `radius_m` (or returned nothing within the
/// sensor's range).
pub fn clear_collar(map: &mut VoxelMap, scan: &Scan, radius_m: f32, band_m: f32) -> CollarClearing {
    let origin = scan.pose.position_m.as_vec3();
    let yaw = scan.pose.yaw_rad as f32;
    let elevation = |p: &Vec3| p.z.atan2(p.truncate().length());
    let (mut top, mut bottom) = (f32::NEG_INFINITY, f32::INFINITY);
    for p in &scan.points_body {
        let e = elevation(p);
        top = top.max(e);
        bottom = bottom.min(e);
    }
    if !(top.is_finite() && bottom.is_finite() && top > bottom) {
        return CollarClearing::default();
    }
    let sector_of = |azimuth: f32| {
        let a = azimuth.rem_euclid(TAU);
        ((a / TAU * SECTORS as f32) as usize).min(SECTORS - 1)
    };
    // Shortest planar range of an edge-channel return per sector, above and below.
    let mut reach_above = [f32::INFINITY; SECTORS];
    let mut reach_below = [f32::INFINITY; SECTORS];
    let mut seen_above = [false; SECTORS];
    let mut seen_below = [false; SECTORS];
    for p in &scan.points_body {
        let e = elevation(p);
        let s = sector_of(p.y.atan2(p.x) + yaw);
        let r = p.truncate().length();
        if e >= top - EDGE_TOLERANCE_RAD {
            reach_above[s] = reach_above[s].min(r);
            seen_above[s] = true;
        } else if e <= bottom + EDGE_TOLERANCE_RAD {
            reach_below[s] = reach_below[s].min(r);
            seen_below[s] = true;
        }
    }
    // A sector without any edge return saw nothing within range there: open (the points
    // that are missing are rays that went the sensor's full range).
    let open_above: Vec<bool> = (0..SECTORS)
        .map(|s| !seen_above[s] || reach_above[s] > radius_m)
        .collect();
    let open_below: Vec<bool> = (0..SECTORS)
        .map(|s| !seen_below[s] || reach_below[s] > radius_m)
        .collect();
    let mut out = CollarClearing {
        cleared_voxels: 0,
        open_sides: open_above.iter().chain(&open_below).filter(|o| **o).count(),
    };
    let reach = Vec3::new(radius_m, radius_m, band_m);
    let lo = map.voxel_of(origin - reach);
    let hi = map.voxel_of(origin + reach);
    for z in lo.z..=hi.z {
        for y in lo.y..=hi.y {
            for x in lo.x..=hi.x {
                let v = IVec3::new(x, y, z);
                let c = map.center_of(v) - origin;
                if c.truncate().length() > radius_m || c.z.abs() > band_m {
                    continue;
                }
                let s = sector_of(c.y.atan2(c.x));
                let open = if c.z >= 0.0 {
                    open_above[s]
                } else {
                    open_below[s]
                };
                if open && map.state_at(v) == VoxelState::Unknown {
                    map.set_state_at(v, VoxelState::Free);
                    out.cleared_voxels += 1;
                }
            }
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::synthetic::TubeWorld;
    use sim::Pose;
    use voxmap::MapConfig;

    fn scanned(world: &TubeWorld, pose: Pose) -> (VoxelMap, Scan) {
        let scan = world.sweep(pose, 360, 0.0);
        let mut map = VoxelMap::new(MapConfig::default()).unwrap();
        let o = pose.position_m.as_vec3();
        let pts: Vec<Vec3> = scan
            .points_body
            .iter()
            .map(|p| pose.world_from_body(p.as_dvec3()).as_vec3())
            .collect();
        map.integrate(o, &pts);
        (map, scan)
    }

    #[test]
    fn an_open_tube_clears_the_collar_but_never_a_wall() {
        let world = TubeWorld {
            segments: vec![(Vec3::new(-20.0, 0.0, 0.0), Vec3::new(20.0, 0.0, 0.0))],
            radius_m: 2.0,
        };
        let pose = Pose::new(glam::DVec3::ZERO, 0.3);
        let (mut map, scan) = scanned(&world, pose);
        let above = Vec3::new(0.5, 0.1, 0.3);
        assert_eq!(map.state(above), VoxelState::Unknown);
        let before = map.clone();
        let c = clear_collar(&mut map, &scan, 1.5, 0.5);
        assert!(c.cleared_voxels > 0, "{c:?}");
        assert_eq!(c.open_sides, 2 * SECTORS, "{c:?}");
        assert_eq!(map.state(above), VoxelState::Free);
        // Only unknown voxels of the collar change, and only to free.
        let mut changed = 0;
        for x in -15..15 {
            for y in -15..15 {
                for z in -8..8 {
                    let v = IVec3::new(x, y, z);
                    if before.state_at(v) != map.state_at(v) {
                        let c = map.center_of(v);
                        assert_eq!(before.state_at(v), VoxelState::Unknown);
                        assert_eq!(map.state_at(v), VoxelState::Free);
                        assert!(c.truncate().length() <= 1.5 && c.z.abs() <= 0.5, "{c}");
                        changed += 1;
                    }
                }
            }
        }
        assert_eq!(changed, c.cleared_voxels);
    }

    #[test]
    fn a_low_ceiling_at_the_rim_keeps_its_sector_unknown() {
        // A tube of 1.2 m radius: the +15 deg rays meet the wall within 1.5 m everywhere
        // across the tube, so the sides facing the walls stay closed.
        let world = TubeWorld {
            segments: vec![(Vec3::new(-20.0, 0.0, 0.0), Vec3::new(20.0, 0.0, 0.0))],
            radius_m: 1.2,
        };
        let pose = Pose::new(glam::DVec3::ZERO, 0.0);
        let (mut map, scan) = scanned(&world, pose);
        let c = clear_collar(&mut map, &scan, 1.5, 0.5);
        assert!(c.open_sides < 2 * SECTORS, "{c:?}");
        // Sideways (towards the near wall at 1.2 m) nothing above the fan is cleared.
        assert_ne!(map.state(Vec3::new(0.0, 0.9, 0.45)), VoxelState::Free);
        // Along the tube the edge rays run far: cleared.
        assert_eq!(map.state(Vec3::new(1.1, 0.0, 0.25)), VoxelState::Free);
    }
}
