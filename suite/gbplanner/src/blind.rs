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
//! *per azimuth sector and side* only where the fan's edge channel shows the ceiling (floor)
//! above (below) the band, and only nearer than the nearest return on that side: an obstacle
//! would have to hang into the band from above (rise from below) inside the collar, between
//! the fan's rays, to be missed.

use std::f32::consts::TAU;

use glam::{IVec3, Vec3};
use planning::Scan;
use voxmap::{VoxelMap, VoxelState};

/// Azimuth sectors of the collar.
const SECTORS: usize = 72;

/// Points within this of the scan's highest (lowest) elevation belong to its edge channel
/// [rad] (1 deg: channels are 2 deg apart). Sectors are 5 deg wide: a VLP-16 sweep (0.2 deg
/// steps) puts 25 columns in each; a sector without an edge return stays closed.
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
/// `radius_m`, height within `band_m` of the sensor. Per azimuth sector (and its two
/// neighbours) and side (above, below):
/// - the side is open only when the scan's edge channel returned there and its nearest
///   return is far enough for the edge ray to clear the band at that range
///   (`planar range * tan(edge elevation) >= band_m`): a ceiling (floor) lower than the band
///   anywhere the edge ray could see keeps the side closed;
/// - only voxels nearer than the nearest return of that side (any channel) are cleared, so
///   nothing behind or inside an obstacle the fan did see is ever freed.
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
    if !(top.is_finite() && bottom.is_finite() && top > 0.0 && bottom < 0.0) {
        return CollarClearing::default();
    }
    let sector_of = |azimuth: f32| {
        let a = azimuth.rem_euclid(TAU);
        ((a / TAU * SECTORS as f32) as usize).min(SECTORS - 1)
    };
    // Per sector and side: nearest planar range of an edge-channel return, and of any return.
    let mut edge = [[f32::INFINITY; SECTORS]; 2];
    let mut nearest = [[f32::INFINITY; SECTORS]; 2];
    let mut edge_seen = [[false; SECTORS]; 2];
    for p in &scan.points_body {
        let e = elevation(p);
        let s = sector_of(p.y.atan2(p.x) + yaw);
        let r = p.truncate().length();
        let side = usize::from(e < 0.0);
        nearest[side][s] = nearest[side][s].min(r);
        let is_edge = if side == 0 {
            e >= top - EDGE_TOLERANCE_RAD
        } else {
            e <= bottom + EDGE_TOLERANCE_RAD
        };
        if is_edge {
            edge[side][s] = edge[side][s].min(r);
            edge_seen[side][s] = true;
        }
    }
    let tan_edge = [top.tan(), (-bottom).tan()];
    // How far from the sensor a side of a sector may be cleared (0 = closed).
    let mut clear_to = [[0.0f32; SECTORS]; 2];
    let mut open_sides = 0;
    for side in 0..2 {
        for s in 0..SECTORS {
            if edge_seen[side][s] && edge[side][s] * tan_edge[side] >= band_m {
                clear_to[side][s] = radius_m.min(nearest[side][s] - map.voxel_m());
                open_sides += 1;
            }
        }
    }
    let mut out = CollarClearing {
        cleared_voxels: 0,
        open_sides,
    };
    let reach = Vec3::new(radius_m, radius_m, band_m);
    let lo = map.voxel_of(origin - reach);
    let hi = map.voxel_of(origin + reach);
    for z in lo.z..=hi.z {
        for y in lo.y..=hi.y {
            for x in lo.x..=hi.x {
                let v = IVec3::new(x, y, z);
                let c = map.center_of(v) - origin;
                let r = c.truncate().length();
                if r > radius_m || c.z.abs() > band_m {
                    continue;
                }
                let side = usize::from(c.z < 0.0);
                let s = sector_of(c.y.atan2(c.x));
                // The voxel may straddle sectors: its own and both neighbours must allow it.
                let allowed = [SECTORS - 1, 0, 1]
                    .iter()
                    .all(|d| r <= clear_to[side][(s + d) % SECTORS]);
                if allowed && map.state_at(v) == VoxelState::Unknown {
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
    use planning::Pose;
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
        assert!(c.open_sides > SECTORS, "{c:?}");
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

    /// States of every voxel within 2 m of the origin.
    fn states(map: &VoxelMap) -> Vec<(IVec3, VoxelState)> {
        let mut out = Vec::new();
        for x in -10..10 {
            for y in -10..10 {
                for z in -5..5 {
                    let v = IVec3::new(x, y, z);
                    out.push((v, map.state_at(v)));
                }
            }
        }
        out
    }

    #[test]
    fn a_low_ceiling_at_the_rim_keeps_its_sector_unknown() {
        // A tube of 1.2 m radius: across the tube the +15 deg rays meet the wall 0.31 m above
        // the sensor, below the 0.5 m band, so the sides facing the walls stay closed; along
        // the tube they run 4.5 m and those sectors open.
        let world = TubeWorld {
            segments: vec![(Vec3::new(-20.0, 0.0, 0.0), Vec3::new(20.0, 0.0, 0.0))],
            radius_m: 1.2,
        };
        let pose = Pose::new(glam::DVec3::ZERO, 0.0);
        let (mut map, scan) = scanned(&world, pose);
        let before = states(&map);
        let c = clear_collar(&mut map, &scan, 1.5, 0.5);
        assert!(c.open_sides > 0 && c.open_sides < 2 * SECTORS, "{c:?}");
        let mut along = 0;
        for (v, old) in before {
            let new = map.state_at(v);
            if new == old {
                continue;
            }
            let p = map.center_of(v);
            let azimuth = p.y.atan2(p.x).to_degrees().abs();
            assert!(
                !(60.0..=120.0).contains(&azimuth),
                "cleared {p} towards the near wall"
            );
            along += usize::from(p.x.abs() > 0.5 && p.y.abs() < 0.3);
        }
        assert!(along > 0, "nothing cleared along the tube");
    }

    /// A level sweep (360 columns) in a 4 m wide, 3 m high drift with a low post at
    /// (1, 0) of 0.2 m radius whose top is 0.1 m above the sensor: the middle channels hit
    /// its face, the upper ones pass over it.
    fn drift_with_post() -> Scan {
        let mut points_body = Vec::new();
        for a in 0..360 {
            let az = (a as f32).to_radians();
            for ch in 0..16 {
                let el = (-15.0 + 2.0 * ch as f32).to_radians();
                let d = Vec3::new(el.cos() * az.cos(), el.cos() * az.sin(), el.sin());
                let mut t = if d.z > 0.0 { 1.5 / d.z } else { -1.5 / d.z };
                if d.y.abs() > 1e-6 {
                    t = t.min(2.0 / d.y.abs());
                }
                // Post: circle of 0.2 m around (1, 0) in the plane, up to z = 0.1.
                let (px, py) = (1.0f32, 0.0f32);
                let (dx, dy) = (d.x, d.y);
                let a2 = dx * dx + dy * dy;
                let b = -2.0 * (dx * px + dy * py);
                let c = px * px + py * py - 0.04;
                let disc = b * b - 4.0 * a2 * c;
                if a2 > 1e-9 && disc >= 0.0 {
                    let tp = (-b - disc.sqrt()) / (2.0 * a2);
                    if tp > 0.0 && d.z * tp <= 0.1 {
                        t = t.min(tp);
                    }
                }
                points_body.push(d * t);
            }
        }
        Scan {
            stamp_s: 0.0,
            pose: Pose::default(),
            points_body,
            max_range_m: 100.0,
            rays: None,
        }
    }

    #[test]
    fn nothing_behind_or_inside_a_seen_obstacle_is_cleared() {
        let scan = drift_with_post();
        let mut map = VoxelMap::new(MapConfig::default()).unwrap();
        map.integrate(Vec3::ZERO, &scan.points_body);
        let before = states(&map);
        let c = clear_collar(&mut map, &scan, 1.7, 0.6);
        assert!(c.cleared_voxels > 0, "{c:?}");
        for (v, old) in before {
            if map.state_at(v) == old {
                continue;
            }
            let p = map.center_of(v);
            // Towards the post (within 20 deg of +x) nothing at or beyond its face (0.8 m)
            // may be freed, above or below the sensor.
            let azimuth = p.y.atan2(p.x).to_degrees().abs();
            if azimuth < 20.0 {
                assert!(p.truncate().length() < 0.8, "cleared {p} at the post");
            }
            // Ceiling and floor are 1.5 m away: the 0.6 m band never reaches them.
            assert!(p.z.abs() <= 0.6);
        }
        // The other way the collar opens: a voxel above the fan at 1 m is freed.
        let back = Vec3::new(-1.0, 0.1, 0.5);
        let v = map.voxel_of(back);
        assert_eq!(before_state(&scan, v), VoxelState::Unknown);
        assert_eq!(map.state_at(v), VoxelState::Free);
    }

    fn before_state(scan: &Scan, v: IVec3) -> VoxelState {
        let mut map = VoxelMap::new(MapConfig::default()).unwrap();
        map.integrate(Vec3::ZERO, &scan.points_body);
        map.state_at(v)
    }
}
