//! Collision queries for graph building: the `FreeSpace` trait (the planner uses it on
//! `voxmap::DenseGrid` snapshots) and `CollisionGrid`, a small self-contained implementation.
//!
//! `CollisionGrid` is a dense blocked/free grid with a summed-area table (O(1) box checks),
//! where unknown and occupied voxels both block; tests build it by hand. It can also treat
//! unknown voxels inside given boxes as free, the effect of gbplanner1's `augmentFreeBox`
//! (which the planner itself applies to its `VoxelMap`).

use glam::{IVec3, Vec3};

/// Box and swept-box queries for graph building.
pub trait FreeSpace {
    /// True if the axis-aligned box (centre, half extents) contains only free voxels.
    fn box_free(&self, center: Vec3, half_extents: Vec3) -> bool;

    /// True if the box is free at every point of the segment `a`-`b` (sampled at most half a
    /// voxel apart, both ends included).
    fn segment_free(&self, a: Vec3, b: Vec3, half_extents: Vec3) -> bool;

    /// False only when no box centred at `(x, y, any z)` can be free: a cheap reject before a
    /// sample's z is computed, never false where some box is free (it may be true where none
    /// is; `box_free` then decides). Default: always possible.
    fn column_may_be_free(&self, _x: f32, _y: f32, _half_extents: Vec3) -> bool {
        true
    }
}

/// What one voxel of the snapshot is, for collision purposes.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Cell {
    /// Seen free.
    Free,
    /// Never observed.
    Unknown,
    /// On or near a surface.
    Occupied,
}

/// Dense collision grid with a summed-area table of blocked voxels.
#[derive(Debug, Clone)]
pub struct CollisionGrid {
    origin: IVec3,
    dims: IVec3,
    voxel_m: f32,
    sat: Vec<u32>,
}

impl CollisionGrid {
    /// A grid of voxels `origin .. origin + dims` (voxel indices; voxel `v` covers
    /// `[v, v + 1) * voxel_m`), each classified by `cell(voxel index)`. Unknown voxels whose
    /// centre lies inside one of `cleared` (centre, half extents) boxes count as free.
    pub fn build(
        origin: IVec3,
        dims: IVec3,
        voxel_m: f32,
        cleared: &[(Vec3, Vec3)],
        mut cell: impl FnMut(IVec3) -> Cell,
    ) -> Self {
        let dims = dims.max(IVec3::ZERO);
        let (nx, ny, nz) = (dims.x as usize, dims.y as usize, dims.z as usize);
        let (sx, sy) = (nx + 1, ny + 1);
        let mut sat = vec![0u32; sx * sy * (nz + 1)];
        for z in 0..nz {
            for y in 0..ny {
                let mut row = 0u32;
                for x in 0..nx {
                    let v = origin + IVec3::new(x as i32, y as i32, z as i32);
                    let blocked = match cell(v) {
                        Cell::Free => false,
                        Cell::Occupied => true,
                        Cell::Unknown => {
                            let c = (v.as_vec3() + 0.5) * voxel_m;
                            !cleared
                                .iter()
                                .any(|(bc, bh)| ((c - *bc).abs() - *bh).max_element() <= 0.0)
                        }
                    };
                    row += u32::from(blocked);
                    // sat[z+1][y+1][x+1] = row + sat[z+1][y][x+1] + sat[z][y+1][x+1] - sat[z][y][x+1]
                    let i = |xx: usize, yy: usize, zz: usize| (zz * sy + yy) * sx + xx;
                    let above = sat[i(x + 1, y, z + 1)];
                    let below = sat[i(x + 1, y + 1, z)];
                    let diag = sat[i(x + 1, y, z)];
                    sat[i(x + 1, y + 1, z + 1)] = row + above + below - diag;
                }
            }
        }
        CollisionGrid {
            origin,
            dims,
            voxel_m,
            sat,
        }
    }

    /// A grid covering at least the world box `min..max` [m], classified by `cell`.
    pub fn covering(
        min: Vec3,
        max: Vec3,
        voxel_m: f32,
        cleared: &[(Vec3, Vec3)],
        cell: impl FnMut(IVec3) -> Cell,
    ) -> Self {
        let lo = (min / voxel_m).floor().as_ivec3();
        let hi = (max / voxel_m).ceil().as_ivec3();
        Self::build(lo, hi - lo, voxel_m, cleared, cell)
    }

    /// World-frame corners of the grid [m].
    pub fn bounds(&self) -> (Vec3, Vec3) {
        (
            self.origin.as_vec3() * self.voxel_m,
            (self.origin + self.dims).as_vec3() * self.voxel_m,
        )
    }

    /// Voxel edge [m].
    pub fn voxel_m(&self) -> f32 {
        self.voxel_m
    }

    /// Number of blocked voxels in the inclusive voxel range `lo..=hi` (grid-local indices).
    fn blocked_in(&self, lo: IVec3, hi: IVec3) -> u32 {
        let (sx, sy) = (self.dims.x as usize + 1, self.dims.y as usize + 1);
        let at =
            |x: i32, y: i32, z: i32| self.sat[(z as usize * sy + y as usize) * sx + x as usize];
        let (x0, y0, z0) = (lo.x, lo.y, lo.z);
        let (x1, y1, z1) = (hi.x + 1, hi.y + 1, hi.z + 1);
        // Inclusion-exclusion over the 8 corners (wrapping keeps intermediate sums in u32).
        at(x1, y1, z1)
            .wrapping_sub(at(x0, y1, z1))
            .wrapping_sub(at(x1, y0, z1))
            .wrapping_sub(at(x1, y1, z0))
            .wrapping_add(at(x0, y0, z1))
            .wrapping_add(at(x0, y1, z0))
            .wrapping_add(at(x1, y0, z0))
            .wrapping_sub(at(x0, y0, z0))
    }
}

impl FreeSpace for voxmap::DenseGrid {
    fn box_free(&self, center: Vec3, half_extents: Vec3) -> bool {
        voxmap::DenseGrid::box_free(self, center, half_extents)
    }

    fn segment_free(&self, a: Vec3, b: Vec3, half_extents: Vec3) -> bool {
        voxmap::DenseGrid::segment_free(self, a, b, half_extents)
    }

    fn column_may_be_free(&self, x: f32, y: f32, half_extents: Vec3) -> bool {
        voxmap::DenseGrid::column_may_be_free(self, x, y, half_extents)
    }
}

impl FreeSpace for CollisionGrid {
    fn box_free(&self, center: Vec3, half_extents: Vec3) -> bool {
        let inv = 1.0 / self.voxel_m;
        // Voxels overlapping the closed box; a face exactly on a voxel boundary does not
        // reach into the next voxel.
        let lo = ((center - half_extents) * inv).floor().as_ivec3() - self.origin;
        let hi = ((center + half_extents) * inv).ceil().as_ivec3() - IVec3::ONE - self.origin;
        if lo.min_element() < 0 || (hi - self.dims).max_element() >= 0 {
            return false; // outside the snapshot counts as blocked
        }
        let hi = hi.max(lo);
        self.blocked_in(lo, hi) == 0
    }

    fn segment_free(&self, a: Vec3, b: Vec3, half_extents: Vec3) -> bool {
        let len = a.distance(b);
        let steps = (len / (0.5 * self.voxel_m)).ceil().max(1.0) as u32;
        (0..=steps).all(|i| self.box_free(a.lerp(b, i as f32 / steps as f32), half_extents))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A 4 x 4 x 2 m grid of 0.2 m voxels around the origin, free except `blocked`.
    fn grid(blocked: impl Fn(IVec3) -> Option<Cell>, cleared: &[(Vec3, Vec3)]) -> CollisionGrid {
        CollisionGrid::covering(
            Vec3::new(-2.0, -2.0, -1.0),
            Vec3::new(2.0, 2.0, 1.0),
            0.2,
            cleared,
            |v| blocked(v).unwrap_or(Cell::Free),
        )
    }

    #[test]
    fn a_box_sees_exactly_the_voxels_it_overlaps() {
        // One occupied voxel covering x in [1.0, 1.2), y, z in [0, 0.2).
        let g = grid(
            |v| (v == IVec3::new(5, 0, 0)).then_some(Cell::Occupied),
            &[],
        );
        let h = Vec3::new(0.5, 0.5, 0.3);
        assert!(
            g.box_free(Vec3::new(0.0, 0.0, 0.0), h),
            "box ends at x = 0.5"
        );
        assert!(
            g.box_free(Vec3::new(0.5, 0.0, 0.0), h),
            "face at x = 1.0 touches only"
        );
        assert!(!g.box_free(Vec3::new(0.51, 0.0, 0.0), h));
        assert!(!g.box_free(Vec3::new(1.1, 0.1, 0.1), Vec3::splat(0.01)));
        assert!(!g.box_free(Vec3::new(1.8, 0.0, 0.0), h), "leaves the grid");
    }

    #[test]
    fn sweeps_are_blocked_by_occupied_and_unknown_voxels() {
        let wall = grid(|v| (v.x == 0 && v.y >= 0).then_some(Cell::Occupied), &[]);
        let fog = grid(|v| (v.x == 0 && v.y >= 0).then_some(Cell::Unknown), &[]);
        let h = Vec3::splat(0.1);
        for g in [&wall, &fog] {
            // Across the slab x in [0, 0.2) at y = 0.5: blocked.
            assert!(!g.segment_free(Vec3::new(-1.0, 0.5, 0.0), Vec3::new(1.0, 0.5, 0.0), h));
            // Parallel to it, below y = 0: free.
            assert!(g.segment_free(Vec3::new(-1.0, -0.5, 0.0), Vec3::new(1.0, -0.5, 0.0), h));
        }
    }

    #[test]
    fn cleared_boxes_free_unknown_but_not_occupied_voxels() {
        let robot = (Vec3::new(0.1, 0.1, 0.1), Vec3::splat(0.5));
        let fog = grid(|_| Some(Cell::Unknown), &[robot]);
        assert!(fog.box_free(robot.0, Vec3::splat(0.3)));
        assert!(!fog.box_free(robot.0, Vec3::splat(0.7)));
        let rock = grid(|_| Some(Cell::Occupied), &[robot]);
        assert!(!rock.box_free(robot.0, Vec3::splat(0.3)));
    }
}
