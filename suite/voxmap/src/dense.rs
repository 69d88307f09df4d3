//! A dense snapshot of a region of the map (`DenseGrid`) for the planner's hot loops, with a
//! 3D summed-area table of blocked voxels so that a box check costs eight lookups.

use glam::{IVec3, Vec3};
use voxel::{Dda, LANES, Lanes};

use crate::map::{
    BLOCK_VOXELS, FREE, RayBounds, RayCounts, UNKNOWN, VoxelMap, VoxelState, count_walk, ray_walk,
    split, sweep_points, voxel_of, walk_ray,
};

/// The states of the voxels `origin .. origin + dims` of a [`VoxelMap`], copied at
/// [`VoxelMap::ray_grid`] time (later integration does not change it), for ray queries: what
/// the gain evaluation reads. [`DenseGrid`] adds the table that box checks need.
///
/// Everything outside the region reads as unknown, so queries that stay inside it answer as
/// the map would.
#[derive(Debug, Clone)]
pub struct RayGrid {
    voxel_m: f32,
    origin: IVec3,
    dims: IVec3,
    /// Voxel codes, x fastest: `(z * dims.y + y) * dims.x + x`.
    codes: Vec<u8>,
}

/// A [`RayGrid`] of a region with a 3D summed-area table of its blocked voxels, copied at
/// [`VoxelMap::dense`] time: box checks cost eight lookups. A box reaching outside the region
/// is not free.
#[derive(Debug, Clone)]
pub struct DenseGrid {
    grid: RayGrid,
    /// Blocked (not free) voxels in `free_lo + ([0, x) x [0, y) x [0, z))`, at
    /// `(z * (n.y + 1) + y) * (n.x + 1) + x` with `n = free_hi - free_lo`: the table covers
    /// only the free voxels' bounding box, since a box check reaching outside it is answered
    /// before any lookup.
    sat: Vec<u32>,
    /// The bounding box of the free voxels, `[lo, hi)` relative to `origin` (empty when none):
    /// a box reaching outside it holds a voxel that is not free.
    free_lo: IVec3,
    free_hi: IVec3,
    /// The free voxels' bounding box in x and y [m] (`lo_x, lo_y, hi_x, hi_y`), widened by
    /// far more than the rounding of [`DenseGrid::box_free`]'s voxel arithmetic: the
    /// division-free prefilter of [`DenseGrid::column_may_be_free`].
    free_xy_m: [f32; 4],
}

impl RayGrid {
    pub(crate) fn from_map(map: &VoxelMap, min: Vec3, max: Vec3) -> Self {
        // Voxels in a block's row.
        const ROW: usize = BLOCK_VOXELS as usize;
        let voxel_m = map.voxel_m();
        let (lo, hi) = if min.is_finite() && max.is_finite() {
            (voxel_of(min, voxel_m), voxel_of(max, voxel_m))
        } else {
            (IVec3::ZERO, IVec3::splat(-1))
        };
        let dims = (hi - lo + IVec3::ONE).max(IVec3::ZERO);
        let (nx, ny, nz) = (dims.x as usize, dims.y as usize, dims.z as usize);
        let mut codes = vec![UNKNOWN; nx * ny * nz];
        if nx * ny * nz > 0 {
            let (klo, khi) = (lo >> 4_i32, hi >> 4_i32);
            for kz in klo.z..=khi.z {
                for ky in klo.y..=khi.y {
                    for kx in klo.x..=khi.x {
                        let key = IVec3::new(kx, ky, kz);
                        let Some(block) = map.block(key) else {
                            continue;
                        };
                        let base = key * BLOCK_VOXELS;
                        let a = lo.max(base);
                        let b = hi.min(base + IVec3::splat(BLOCK_VOXELS - 1));
                        let run = (b.x - a.x + 1) as usize;
                        for z in a.z..=b.z {
                            for y in a.y..=b.y {
                                let (_, src) = split(IVec3::new(a.x, y, z));
                                let d = IVec3::new(a.x, y, z) - lo;
                                let dst = (d.z as usize * ny + d.y as usize) * nx + d.x as usize;
                                if run == ROW {
                                    // A whole block row: a copy of known length, not a call.
                                    codes[dst..][..ROW].copy_from_slice(&block[src..][..ROW]);
                                } else {
                                    codes[dst..dst + run].copy_from_slice(&block[src..src + run]);
                                }
                            }
                        }
                    }
                }
            }
        }
        RayGrid {
            voxel_m,
            origin: lo,
            dims,
            codes,
        }
    }

    /// Edge length of a voxel [m].
    pub fn voxel_m(&self) -> f32 {
        self.voxel_m
    }

    /// Index of the region's first voxel.
    pub fn origin_voxel(&self) -> IVec3 {
        self.origin
    }

    /// Voxels along each axis (zero for an empty region).
    pub fn dims(&self) -> IVec3 {
        self.dims
    }

    /// Lowest corner of the region [m].
    pub fn min(&self) -> Vec3 {
        self.origin.as_vec3() * self.voxel_m
    }

    /// Highest corner of the region [m].
    pub fn max(&self) -> Vec3 {
        (self.origin + self.dims).as_vec3() * self.voxel_m
    }

    /// The voxel containing `p` [m] (same indexing as [`VoxelMap::voxel_of`]).
    pub fn voxel_of(&self, p: Vec3) -> IVec3 {
        voxel_of(p, self.voxel_m)
    }

    /// The place of voxel `v` in `codes`, or `None` outside the region.
    #[inline]
    fn index(&self, v: IVec3) -> Option<usize> {
        let d = v - self.origin;
        if d.cmpge(IVec3::ZERO).all() && d.cmplt(self.dims).all() {
            let (nx, ny) = (self.dims.x as usize, self.dims.y as usize);
            Some((d.z as usize * ny + d.y as usize) * nx + d.x as usize)
        } else {
            None
        }
    }

    #[inline]
    fn code(&self, v: IVec3) -> u8 {
        self.index(v).map_or(UNKNOWN, |i| self.codes[i])
    }

    /// The state of voxel `v`; unknown outside the region.
    pub fn state_at(&self, v: IVec3) -> VoxelState {
        VoxelState::from_code(self.code(v))
    }

    /// The state of the voxel containing `p` [m]; unknown outside the region.
    pub fn state(&self, p: Vec3) -> VoxelState {
        self.state_at(self.voxel_of(p))
    }

    /// As [`VoxelMap::ray_counts`] (voxels outside the region read as unknown).
    pub fn ray_counts(&self, origin: Vec3, dir: Vec3, max_m: f32, bounds: RayBounds) -> RayCounts {
        walk_ray(origin, dir, max_m, bounds, self.voxel_m, |v| self.code(v))
    }

    /// [`Self::ray_counts`] of the rays from `origin` along each of `dirs`, in order, into
    /// `out` (cleared first): the same counts. Rays whose walk starts and ends inside both
    /// the bounds and the region (so every voxel of it is inside them: a walk is monotone
    /// along each axis) go [`LANES`] at a time in lockstep ([`Lanes`]), the rest alone.
    pub fn ray_counts_many(
        &self,
        origin: Vec3,
        dirs: &[Vec3],
        max_m: f32,
        bounds: RayBounds,
        out: &mut Vec<RayCounts>,
    ) {
        out.clear();
        out.resize(dirs.len(), RayCounts::default());
        let last = self.origin + self.dims - IVec3::ONE;
        let (nx, ny) = (i64::from(self.dims.x), i64::from(self.dims.y));
        // A queued walk starts inside the region (see below).
        let start = |walk: &Dda| self.index(walk.voxel()).unwrap_or(0) as u32;
        let mut group: Vec<(usize, Dda)> = Vec::with_capacity(LANES);
        let mut lanes = Lanes::new();
        let mut rows = [[0u32; LANES]; 32];
        let mut run_group = |group: &mut Vec<(usize, Dda)>, out: &mut [RayCounts]| {
            // Voxels left per lane, the one it is in included; zero for a spare lane.
            let mut left = [0u32; LANES];
            for (lane, (_, walk)) in group.iter().enumerate() {
                let s = walk.step_signs();
                let stride = [
                    i64::from(s.x),
                    i64::from(s.y) * nx,
                    i64::from(s.z) * nx * ny,
                ];
                let loaded = lanes.load(lane, walk, start(walk), stride);
                debug_assert!(
                    loaded,
                    "a walk inside the region has fewer than u32::MAX moves"
                );
                left[lane] = lanes.left(lane) + 1;
            }
            for lane in group.len()..LANES {
                lanes.park(lane, 0);
            }
            let mut counts = [RayCounts::default(); LANES];
            while let Some(longest) = left.iter().copied().max().filter(|&m| m > 0) {
                let n = (longest as usize).min(rows.len());
                lanes.run(&mut rows[..n]);
                for (lane, c) in counts.iter_mut().enumerate() {
                    let k = (left[lane] as usize).min(n);
                    for row in &rows[..k] {
                        match self.codes[row[lane] as usize] {
                            UNKNOWN => c.unknown += 1,
                            FREE => c.free += 1,
                            _ => {
                                c.hit_occupied = true;
                                left[lane] = 0;
                                break;
                            }
                        }
                    }
                    left[lane] = left[lane].saturating_sub(n as u32);
                }
            }
            for (lane, (i, _)) in group.drain(..).enumerate() {
                out[i] = counts[lane];
            }
        };
        for (i, &dir) in dirs.iter().enumerate() {
            let Some((walk, lo, hi)) = ray_walk(origin, dir, max_m, bounds, self.voxel_m) else {
                // A ray that counts nothing.
                continue;
            };
            // Inside the bounds and the region at once.
            let (in_lo, in_hi) = (lo.max(self.origin), hi.min(last));
            let inside = |v: IVec3| v.cmpge(in_lo).all() && v.cmple(in_hi).all();
            if walk.len_left() > 0 && inside(walk.voxel()) && inside(walk.end()) {
                group.push((i, walk));
                if group.len() == LANES {
                    run_group(&mut group, out);
                }
            } else {
                out[i] = count_walk(walk, lo, hi, |v| self.code(v));
            }
        }
        if !group.is_empty() {
            run_group(&mut group, out);
        }
    }
}

/// A dense grid answers every query of its [`RayGrid`] (states, rays, geometry).
impl std::ops::Deref for DenseGrid {
    type Target = RayGrid;

    fn deref(&self) -> &RayGrid {
        &self.grid
    }
}

impl DenseGrid {
    pub(crate) fn from_map(map: &VoxelMap, min: Vec3, max: Vec3) -> Self {
        let grid = RayGrid::from_map(map, min, max);
        let (nx, ny, nz) = (
            grid.dims.x as usize,
            grid.dims.y as usize,
            grid.dims.z as usize,
        );
        let (free_lo, free_hi) = free_bounds(&grid.codes, nx, ny, nz);
        let sat = summed_area(&grid.codes, nx, ny, free_lo, free_hi);
        let free_xy_m = column_bounds_m(grid.origin + free_lo, grid.origin + free_hi, grid.voxel_m);
        DenseGrid {
            grid,
            sat,
            free_lo,
            free_hi,
            free_xy_m,
        }
    }

    #[inline]
    fn sat_at(&self, x: usize, y: usize, z: usize) -> i64 {
        let n = self.free_hi - self.free_lo;
        let (sx, sy) = (n.x as usize + 1, n.y as usize + 1);
        i64::from(self.sat[(z * sy + y) * sx + x])
    }

    /// As [`VoxelMap::box_free`], in O(1): every voxel the box `[center - half, center +
    /// half]` [m] touches is free. A box reaching outside the region is not free.
    pub fn box_free(&self, center: Vec3, half_extents: Vec3) -> bool {
        if !(center.is_finite() && half_extents.is_finite()) {
            return false;
        }
        let half = half_extents.abs();
        let lo = self.voxel_of(center - half) - self.grid.origin;
        let hi = self.voxel_of(center + half) - self.grid.origin + IVec3::ONE;
        // An exact shortcut before the eight table lookups (most samples of a sparse map end
        // here): the box must lie inside the free voxels' bounding box, itself inside the
        // region. (A centre-voxel test as well cost more than it saved: measured.)
        if !(lo.cmpge(self.free_lo).all() && hi.cmple(self.free_hi).all()) {
            return false;
        }
        // Table coordinates: from the free voxels' box.
        let (lo, hi) = (lo - self.free_lo, hi - self.free_lo);
        let (x0, y0, z0) = (lo.x as usize, lo.y as usize, lo.z as usize);
        let (x1, y1, z1) = (hi.x as usize, hi.y as usize, hi.z as usize);
        let blocked = self.sat_at(x1, y1, z1)
            - self.sat_at(x0, y1, z1)
            - self.sat_at(x1, y0, z1)
            - self.sat_at(x1, y1, z0)
            + self.sat_at(x0, y0, z1)
            + self.sat_at(x0, y1, z0)
            + self.sat_at(x1, y0, z0)
            - self.sat_at(x0, y0, z0);
        blocked == 0
    }

    /// False when no box of `half_extents` [m] centred at `(x, y, z)`, for any `z`, can be
    /// free: its x or y extent leaves the free voxels' bounding box. Compared in metres against
    /// that box widened by a margin (no division), so it is true wherever
    /// [`DenseGrid::box_free`]'s voxel bounds hold: `box_free(c, h)` implies
    /// `column_may_be_free(c.x, c.y, h)` (a sampler can skip the z of a sample this rejects).
    pub fn column_may_be_free(&self, x: f32, y: f32, half_extents: Vec3) -> bool {
        let half = half_extents.abs();
        let [lo_x, lo_y, hi_x, hi_y] = self.free_xy_m;
        x - half.x >= lo_x && y - half.y >= lo_y && x + half.x < hi_x && y + half.y < hi_y
    }

    /// The exact voxel-bound form of [`DenseGrid::column_may_be_free`] (`box_free`'s
    /// arithmetic), which the prefilter must never reject where this accepts (tested).
    #[cfg(test)]
    fn column_within_free_voxels(&self, x: f32, y: f32, half_extents: Vec3) -> bool {
        let half = half_extents.abs();
        let v = self.grid.voxel_m;
        let lo = (self.grid.origin + self.free_lo).as_vec3();
        let hi = (self.grid.origin + self.free_hi).as_vec3();
        (x - half.x) / v >= lo.x
            && (y - half.y) / v >= lo.y
            && (x + half.x) / v < hi.x
            && (y + half.y) / v < hi.y
    }

    /// Is the box of `half_extents` [m] swept from `a` to `b` free? Checked with
    /// [`DenseGrid::box_free`] at `a`, `b` and evenly spaced points between them at most half
    /// a voxel apart (`ceil(|b - a| / (voxel_m / 2))` steps), so a voxel the continuous sweep
    /// only grazes by less than a quarter voxel can be missed: inflate the box to be strict.
    pub fn segment_free(&self, a: Vec3, b: Vec3, half_extents: Vec3) -> bool {
        sweep_points(a, b, self.grid.voxel_m).all(|p| self.box_free(p, half_extents))
    }
}

/// `[lo_x, lo_y, hi_x, hi_y]` [m] of the free voxels `[lo, hi)` (world voxel indices), each
/// side moved out by 1e-3 m plus 1e-6 of its distance from 0: many times the rounding of
/// `(x -+ half) / voxel_m` in f32 (half an ulp, 6e-8 relative). With no free voxel
/// (`lo == hi`) the box is empty and nothing passes.
fn column_bounds_m(lo: IVec3, hi: IVec3, voxel_m: f32) -> [f32; 4] {
    if lo.x >= hi.x || lo.y >= hi.y {
        return [
            f32::INFINITY,
            f32::INFINITY,
            f32::NEG_INFINITY,
            f32::NEG_INFINITY,
        ];
    }
    let out = |m: f64, sign: f64| (m + sign * (1e-3 + 1e-6 * m.abs())) as f32;
    let (v, lo, hi) = (f64::from(voxel_m), lo.as_dvec3(), hi.as_dvec3());
    [
        out(lo.x * v, -1.0),
        out(lo.y * v, -1.0),
        out(hi.x * v, 1.0),
        out(hi.y * v, 1.0),
    ]
}

/// The bounding box `[lo, hi)` of the free voxels of `codes` (`nx * ny * nz`, x fastest),
/// `(0, 0)` when there is none.
fn free_bounds(codes: &[u8], nx: usize, ny: usize, nz: usize) -> (IVec3, IVec3) {
    let (mut lo, mut hi) = (IVec3::MAX, IVec3::MIN);
    // The x bounds so far, `[x_lo, x_hi)`.
    let (mut x_lo, mut x_hi) = (nx, 0);
    if nx == 0 {
        return (IVec3::ZERO, IVec3::ZERO);
    }
    for (r, row) in codes.chunks_exact(nx).take(ny * nz).enumerate() {
        // Most rows of a sparse map have no free voxel: one word-wise search says so.
        if !row.contains(&FREE) {
            continue;
        }
        // Only a free voxel outside the x bounds so far can widen them.
        if let Some(first) = row[..x_lo].iter().position(|&c| c == FREE) {
            x_lo = first;
        }
        if let Some(last) = row[x_hi..].iter().rposition(|&c| c == FREE) {
            x_hi += last + 1;
        }
        let (y, z) = ((r % ny) as i32, (r / ny) as i32);
        lo = lo.min(IVec3::new(x_lo as i32, y, z));
        hi = hi.max(IVec3::new(x_hi as i32, y + 1, z + 1));
    }
    if lo.x > hi.x {
        (IVec3::ZERO, IVec3::ZERO)
    } else {
        (lo, hi)
    }
}

/// The summed-area table of the blocked (not free) voxels of `codes` (`nx * ny * nz`, x
/// fastest) over the box `[lo, hi)` (the free voxels' bounds), laid out as
/// [`DenseGrid`]'s `sat`: one zero plane, row and column before the box's voxels.
fn summed_area(codes: &[u8], nx: usize, ny: usize, lo: IVec3, hi: IVec3) -> Vec<u32> {
    let n = (hi - lo).max(IVec3::ZERO);
    let (bx, by, bz) = (n.x as usize, n.y as usize, n.z as usize);
    let (sx, sy) = (bx + 1, by + 1);
    let plane = sx * sy;
    let mut sat = vec![0u32; plane * (bz + 1)];
    let (x0, y0, z0) = (lo.x as usize, lo.y as usize, lo.z as usize);
    for z in 0..bz {
        // The planes z (done: the `behind` and `corner` rows) and z + 1 (being written).
        let (done, rest) = sat.split_at_mut((z + 1) * plane);
        let (back, this) = (&done[z * plane..], &mut rest[..plane]);
        for y in 0..by {
            let row = &codes[((z0 + z) * ny + y0 + y) * nx + x0..][..bx];
            // The rows y (`below`, written) and y + 1 (`out`) of plane z + 1.
            let (written, out) = this.split_at_mut((y + 1) * sx);
            let below = &written[y * sx + 1..][..bx];
            let (behind, corner) = (&back[(y + 1) * sx + 1..][..bx], &back[y * sx + 1..][..bx]);
            // Slices of one length: no index checks in the loop.
            let cells = out[1..sx].iter_mut().zip(below);
            let mut run = 0u32;
            for (((o, &b), (&bh, &c)), &code) in cells.zip(behind.iter().zip(corner)).zip(row) {
                run += u32::from(code != FREE);
                // P(x,y,z) = R(x,y,z) + P(x,y-1,z) + P(x,y,z-1) - P(x,y-1,z-1).
                *o = run + b + bh - c;
            }
        }
    }
    sat
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::MapConfig;
    use proptest::prelude::*;

    #[test]
    fn the_snapshot_copies_the_region() {
        let mut m = VoxelMap::new(MapConfig::default()).unwrap();
        m.integrate(Vec3::new(0.1, 0.1, 0.1), &[Vec3::new(5.1, 3.1, -0.5)]);
        let d = m.dense(Vec3::splat(-4.0), Vec3::splat(6.0));
        assert_eq!(d.origin_voxel(), IVec3::splat(-20));
        assert_eq!(d.dims(), IVec3::splat(51));
        assert_eq!(d.min(), Vec3::splat(-4.0));
        assert!((d.max() - Vec3::splat(6.2)).length() < 1e-5);
        for z in -20..=30 {
            for y in -20..=30 {
                for x in -20..=30 {
                    let v = IVec3::new(x, y, z);
                    assert_eq!(d.state_at(v), m.state_at(v), "{v}");
                }
            }
        }
        assert_eq!(d.state_at(IVec3::splat(100)), VoxelState::Unknown);
        assert_eq!(d.state(Vec3::new(0.1, 0.1, 0.1)), VoxelState::Free);
        let empty = m.dense(Vec3::splat(1.0), Vec3::splat(-1.0));
        assert_eq!(empty.dims(), IVec3::ZERO);
        assert!(!empty.box_free(Vec3::ZERO, Vec3::splat(0.01)));
        assert_eq!(empty.state_at(IVec3::ZERO), VoxelState::Unknown);
    }

    fn pt(r: f32) -> impl Strategy<Value = Vec3> {
        (-r..r, -r..r, -r..r).prop_map(|(x, y, z)| Vec3::new(x, y, z))
    }

    /// A map from rays out of a few origins to a sphere of returns, some of them beyond range.
    fn random_map(origins: &[Vec3], seed: u32) -> VoxelMap {
        let mut m = VoxelMap::new(MapConfig {
            max_ray_m: 3.5,
            ..MapConfig::default()
        })
        .unwrap();
        for (k, &o) in origins.iter().enumerate() {
            let hits: Vec<Vec3> = (0..400u32)
                .map(|i| {
                    let a = (i as f32) * 2.399_963 + seed as f32 + k as f32;
                    let z = 1.0 - 2.0 * (i as f32 + 0.5) / 400.0;
                    let r = (1.0 - z * z).sqrt();
                    let range = 1.5 + 2.5 * (((i * 7919 + seed) % 97) as f32 / 97.0);
                    o + Vec3::new(r * a.cos(), r * a.sin(), z) * range
                })
                .collect();
            m.integrate(o, &hits);
        }
        m
    }

    #[test]
    fn the_column_prefilter_accepts_every_column_the_voxel_bounds_accept() {
        let m = random_map(&[Vec3::new(0.3, -0.2, 0.1)], 7);
        let (lo, hi) = m.block_bounds().unwrap();
        let s = m.voxel_m();
        let d = m.dense(
            (lo - IVec3::ONE).as_vec3() * s,
            (hi + IVec3::ONE).as_vec3() * s,
        );
        let (flo, fhi) = (
            (d.grid.origin + d.free_lo).as_vec3() * s,
            (d.grid.origin + d.free_hi).as_vec3() * s,
        );
        let half = Vec3::new(0.35, 0.25, 0.2);
        let (mut accepted, mut state) = (0, 0x9e37_79b9u32);
        // Box sides on and a few ulps around every bound of the free voxels.
        for base in [flo.x + half.x, fhi.x - half.x] {
            for k in -64i32..=64 {
                state = state.wrapping_mul(1_664_525).wrapping_add(1_013_904_223);
                let x = f32::from_bits(base.to_bits().wrapping_add_signed(k));
                let y = flo.y
                    + half.y
                    + (fhi.y - flo.y - 2.0 * half.y) * (state >> 8) as f32 / (1u32 << 24) as f32;
                if d.column_within_free_voxels(x, y, half) {
                    accepted += 1;
                    assert!(d.column_may_be_free(x, y, half), "({x}, {y})");
                }
            }
        }
        assert!(
            accepted > 64,
            "the bounds were sampled on both sides: {accepted}"
        );
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(24))]
        #[test]
        fn dense_answers_equal_map_answers(
            origins in proptest::collection::vec(pt(1.5), 1..4),
            seed in 0u32..1000,
            queries in proptest::collection::vec((pt(5.0), pt(5.0), pt(0.6)), 60),
        ) {
            let m = random_map(&origins, seed);
            // The region covers every block, so outside it both read unknown.
            let (lo, hi) = m.block_bounds().unwrap();
            let s = m.voxel_m();
            let d = m.dense((lo - IVec3::ONE).as_vec3() * s, (hi + IVec3::ONE).as_vec3() * s);
            let mut free_boxes = 0;
            for (a, b, half) in queries {
                // Start the sweeps and rays from free space often enough to matter.
                let a = if m.state(a) == VoxelState::Free { a } else { origins[0] + (a - origins[0]) * 0.3 };
                prop_assert_eq!(d.state(a), m.state(a));
                let small = half.abs() * 0.5;
                let bf = m.box_free(a, small);
                free_boxes += usize::from(bf);
                prop_assert_eq!(d.box_free(a, small), bf, "box at {:?} half {:?}", a, small);
                // The column test never rejects a free box, nor any column the exact voxel
                // bounds accept (sampled at and next to the bounds, where rounding decides).
                prop_assert!(!bf || d.column_may_be_free(a.x, a.y, small));
                for p in [a, b] {
                    prop_assert!(!d.column_within_free_voxels(p.x, p.y, half) || d.column_may_be_free(p.x, p.y, half));
                }
                prop_assert_eq!(d.box_free(b, half), m.box_free(b, half));
                prop_assert_eq!(d.segment_free(a, b, small), m.segment_free(a, b, small));
                let dir = b - a;
                prop_assert_eq!(d.ray_counts(a, dir, 6.0, None), m.ray_counts(a, dir, 6.0, None));
                let bounds = Some((a - half.abs() * 4.0, a + half.abs() * 4.0));
                prop_assert_eq!(d.ray_counts(a, dir, 6.0, bounds), m.ray_counts(a, dir, 6.0, bounds));
            }
            // Not asserted (random), but the comparison usually sees free boxes too.
            let _ = free_boxes;
        }

        /// Rays in lockstep count as each ray alone: rays from one origin (fans of all
        /// directions, some of no length), in regions that cut through the map and bounds that
        /// cut through the region, so that some rays stay inside both (the lanes) and some
        /// leave them (walked alone), and without bounds.
        #[test]
        fn rays_in_lockstep_count_as_each_ray_alone(
            origins in proptest::collection::vec(pt(1.5), 1..4),
            seed in 0u32..1000,
            cut in (pt(1.0), pt(1.0)),
            from in pt(0.9),
            dirs in proptest::collection::vec(pt(1.0), 1..40),
            max_m in 0.0f32..4.0,
            bound in (pt(2.5), pt(2.5)),
            unbounded in proptest::bool::weighted(0.2),
        ) {
            let m = random_map(&origins, seed);
            let d = m.dense(cut.0.min(cut.1) - Vec3::splat(1.5), cut.0.max(cut.1) + Vec3::splat(1.5));
            let bounds = (!unbounded).then(|| (bound.0.min(bound.1), bound.0.max(bound.1)));
            let mut many = Vec::new();
            d.ray_counts_many(from, &dirs, max_m, bounds, &mut many);
            let alone: Vec<RayCounts> = dirs.iter().map(|&dir| d.ray_counts(from, dir, max_m, bounds)).collect();
            prop_assert_eq!(many, alone);
        }

        /// A region that cuts through the map: its table covers only the free voxels' box, so
        /// a box answers as the map does where the region holds it and is not free elsewhere
        /// (boxes of up to 1 m around the region's free voxels, within the free box or past it).
        #[test]
        fn a_region_cut_through_the_map_answers_as_the_map_within_it(
            origins in proptest::collection::vec(pt(1.5), 1..4),
            seed in 0u32..1000,
            cut in (pt(1.0), pt(1.0)),
            halves in proptest::collection::vec(pt(0.5), 40),
        ) {
            let m = random_map(&origins, seed);
            let s = m.voxel_m();
            let (lo_m, hi_m) = (cut.0 - Vec3::splat(1.5), cut.1 + Vec3::splat(1.5));
            let d = m.dense(lo_m, hi_m);
            let (lo, hi) = (voxel_of(lo_m, s), voxel_of(hi_m, s));
            let free: Vec<Vec3> = (lo.z..=hi.z)
                .flat_map(|z| (lo.y..=hi.y).flat_map(move |y| (lo.x..=hi.x).map(move |x| IVec3::new(x, y, z))))
                .filter(|&v| m.state_at(v) == VoxelState::Free)
                .map(|v| (v.as_vec3() + 0.5) * s)
                .collect();
            prop_assume!(!free.is_empty());
            for (k, half) in halves.iter().enumerate() {
                let c = free[k * 7919 % free.len()];
                let half = half.abs();
                let inside = voxel_of(c - half, s).cmpge(lo).all() && voxel_of(c + half, s).cmple(hi).all();
                let expected = inside && m.box_free(c, half);
                prop_assert_eq!(d.box_free(c, half), expected, "box at {:?} half {:?}", c, half);
            }
        }
    }
}
