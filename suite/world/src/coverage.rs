//! Ground-truth coverage: a dense 0.2 m voxel grid of every voxel a LiDAR ray passed through
//! or hit, the world's interior on the same grid, and explored volume over time.
//!
//! The grid is a window on the world-aligned lattice of [`voxel::Dda`], and rays are walked by
//! that same walk, so ground truth and the expert's map (`voxmap`) see the same voxels of a ray.

use std::sync::atomic::{AtomicU64, Ordering};

use glam::{I64Vec3, IVec3, UVec3, Vec3};
use rayon::prelude::*;
use voxel::{Dda, FAN_WIDTH, Fan, LANES, Lanes};

use crate::world::World;

/// Voxels a walk inside the grid runs ahead of its bit tests ([`Coverage::walk_inside`]); the
/// buffer is the caller's, one per thread (zeroing 512 bytes per ray cost 2% of an episode).
const WALK_BATCH: usize = 64;

/// Lockstep rows between bit-test passes ([`Coverage::walk_lanes`]).
const LANE_ROWS: usize = 32;

/// One thread's buffers for walking rays: the fan, the batch a walk runs ahead of its bit
/// tests by, the queue of lockstep rays, the lanes and their rows.
#[derive(Debug)]
struct RayWork {
    fan: Fan,
    batch: [usize; WALK_BATCH],
    /// The fan's rays for the lockstep walk: (moves, saturated at 2^24 - 1) over the ray's
    /// place in the fan.
    queue: Vec<u32>,
    lanes: Lanes,
    rows: [[u32; LANES]; LANE_ROWS],
}

impl Default for RayWork {
    fn default() -> Self {
        RayWork {
            fan: Fan::new(),
            batch: [0; WALK_BATCH],
            queue: Vec::with_capacity(FAN_WIDTH),
            lanes: Lanes::new(),
            rows: [[0; LANES]; LANE_ROWS],
        }
    }
}

/// Counts (newly observed, of them interior, newly near) summed.
fn add(a: [u64; 3], b: [u64; 3]) -> [u64; 3] {
    [a[0] + b[0], a[1] + b[1], a[2] + b[2]]
}

/// A dense bit grid of voxels over an axis-aligned box.
#[derive(Debug)]
struct BitGrid {
    words: Vec<AtomicU64>,
}

impl BitGrid {
    fn new(len: usize) -> Self {
        BitGrid {
            words: (0..len.div_ceil(64)).map(|_| AtomicU64::new(0)).collect(),
        }
    }

    fn get(&self, i: usize) -> bool {
        self.words[i / 64].load(Ordering::Relaxed) & (1 << (i % 64)) != 0
    }

    /// Sets bit `i`; true if it was clear before. `SHARED`: other threads set bits of the
    /// grid meanwhile (an atomic read-modify-write); alone, a load and a store do (a locked
    /// RMW costs about 20 cycles, and a fresh sweep sets some 10^5 bits).
    #[inline(always)]
    fn set<const SHARED: bool>(&self, i: usize) -> bool {
        let word = &self.words[i / 64];
        let mask = 1 << (i % 64);
        // A plain load first: most voxels a ray visits are already set.
        let old = word.load(Ordering::Relaxed);
        if old & mask != 0 {
            return false;
        }
        if SHARED {
            word.fetch_or(mask, Ordering::Relaxed) & mask == 0
        } else {
            word.store(old | mask, Ordering::Relaxed);
            true
        }
    }

    /// Are bit `i` and, where `wanted` is 3, bit `i + 1` set (`i` even)? One load.
    #[inline(always)]
    fn all(&self, i: usize, wanted: u64) -> bool {
        (self.words[i / 64].load(Ordering::Relaxed) >> (i % 64)) & wanted == wanted
    }

    /// [`Self::all`] of every index of `bits` (even): one pass of loads, no branch per bit
    /// (an index past the grid reads as not set).
    #[inline(always)]
    fn all_have(&self, bits: impl Iterator<Item = usize>, wanted: u64) -> bool {
        let missing = bits.fold(0, |missing, i| {
            let word = self
                .words
                .get(i / 64)
                .map_or(0, |w| w.load(Ordering::Relaxed));
            missing | (!(word >> (i % 64)) & wanted)
        });
        missing == 0
    }

    /// Set bits at even indices.
    #[cfg(test)]
    fn count_even(&self) -> u64 {
        self.words
            .iter()
            .map(|w| u64::from((w.load(Ordering::Relaxed) & 0x5555_5555_5555_5555).count_ones()))
            .sum()
    }
}

/// Explored voxels of a world, with its interior for `coverage_fraction`.
#[derive(Debug)]
pub struct Coverage {
    /// World position of the grid's corner: `origin_voxel * voxel_m` [m].
    origin: Vec3,
    /// Lattice index of the grid's voxel 0 (the lattice of [`voxel::Dda`]).
    origin_voxel: IVec3,
    voxel_m: f32,
    dims: UVec3,
    /// Two bits per voxel: bit `2 i` observed, bit `2 i + 1` observed within the near range
    /// (one load tells a walk that a voxel has both: the common case of a revisited voxel).
    seen: BitGrid,
    interior: BitGrid,
    observed_count: u64,
    observed_interior_count: u64,
    interior_count: u64,
    near_count: u64,
    /// Squared near range [m²] (infinite: every observed voxel is near).
    near_m2: f32,
}

impl Coverage {
    /// The grid over the world's bounds (plus at least one voxel), on the world-aligned
    /// lattice, with the interior marked: a voxel is interior when its centre is in free space
    /// (parity of crossings along vertical rays).
    pub fn new(world: &World, voxel_m: f32) -> Self {
        let (lo, hi) = world.bounds();
        let origin_voxel = (lo / voxel_m).floor().as_ivec3() - IVec3::ONE;
        let origin = origin_voxel.as_vec3() * voxel_m;
        let dims = ((hi - origin) / voxel_m).ceil().as_uvec3() + UVec3::ONE;
        let len = dims.x as usize * dims.y as usize * dims.z as usize;
        let mut grid = Coverage {
            origin,
            origin_voxel,
            voxel_m,
            dims,
            seen: BitGrid::new(2 * len),
            interior: BitGrid::new(len),
            observed_count: 0,
            observed_interior_count: 0,
            interior_count: 0,
            near_count: 0,
            near_m2: f32::INFINITY,
        };
        grid.mark_interior(world);
        grid
    }

    fn mark_interior(&mut self, world: &World) {
        let (dims, origin, h) = (self.dims, self.origin, self.voxel_m);
        let bottom = origin.z - 1.0;
        let top = origin.z + dims.z as f32 * h + 1.0;
        let interior = &self.interior;
        let count: u64 = (0..dims.y)
            .into_par_iter()
            .map(|y| {
                let mut n = 0u64;
                for x in 0..dims.x {
                    let cx = origin.x + (x as f32 + 0.5) * h;
                    let cy = origin.y + (y as f32 + 0.5) * h;
                    // A column that grazes an edge or vertex gives an odd count; nudge it by
                    // a fraction of a voxel and retry, and leave it out if that fails too.
                    let even = [0.0, 0.013 * h, -0.029 * h].into_iter().find_map(|nudge| {
                        let at = Vec3::new(cx + nudge, cy + 0.7 * nudge, bottom);
                        world
                            .crossings(at, Vec3::Z, top - bottom)
                            .filter(|c| c.len() % 2 == 0)
                    });
                    let Some(crossings) = even else {
                        continue;
                    };
                    let crossings: Vec<f32> = crossings.into_iter().map(|t| bottom + t).collect();
                    for pair in crossings.chunks_exact(2) {
                        let z0 = ((pair[0] - origin.z) / h - 0.5).ceil().max(0.0) as u32;
                        let z1 = ((pair[1] - origin.z) / h - 0.5).floor();
                        if z1 < 0.0 {
                            continue;
                        }
                        for zi in z0..=(z1 as u32).min(dims.z - 1) {
                            let i = self.index(UVec3::new(x, y, zi));
                            n += u64::from(interior.set::<true>(i));
                        }
                    }
                }
                n
            })
            .sum();
        self.interior_count = count;
    }

    fn index(&self, v: UVec3) -> usize {
        (v.z as usize * self.dims.y as usize + v.y as usize) * self.dims.x as usize + v.x as usize
    }

    /// Grid voxel of the lattice voxel `v` ([`voxel::Dda`]'s), or `None` outside the grid.
    /// In 64 bits: a far point's lattice index saturates at the ends of `i32`, and its offset
    /// from the grid's corner need not fit in 32.
    fn grid_voxel(&self, v: IVec3) -> Option<UVec3> {
        let g = self.offset(v);
        let inside = g.cmpge(I64Vec3::ZERO).all() && g.cmplt(self.dims.as_i64vec3()).all();
        inside.then(|| g.as_uvec3())
    }

    /// The lattice voxel `v` relative to the grid's voxel 0.
    fn offset(&self, v: IVec3) -> I64Vec3 {
        v.as_i64vec3() - self.origin_voxel.as_i64vec3()
    }

    /// Is the grid offset `g` (outside the grid) beyond one of its faces on an axis the
    /// walk's `signs` move away from it (or not at all) along?
    fn moving_away(&self, g: I64Vec3, signs: IVec3) -> bool {
        let dims = self.dims.as_i64vec3();
        (0..3).any(|k| (g[k] < 0 && signs[k] <= 0) || (g[k] >= dims[k] && signs[k] >= 0))
    }

    /// Grid voxel containing `p`, or `None` outside the grid.
    fn voxel_of(&self, p: Vec3) -> Option<UVec3> {
        self.grid_voxel(voxel::floor_to_voxel(p / self.voxel_m))
    }

    /// Also counts, apart, the voxels a ray observes within `range_m` of its origin (their
    /// centres): explored volume as a sensor integrated only to that range would see it.
    pub fn with_near_range(mut self, range_m: f32) -> Self {
        self.near_m2 = range_m * range_m;
        self
    }

    /// Forgets every observation (the interior stays).
    pub fn clear_observed(&mut self) {
        for w in &mut self.seen.words {
            *w.get_mut() = 0;
        }
        self.observed_count = 0;
        self.observed_interior_count = 0;
        self.near_count = 0;
    }

    /// Volume of one voxel [m³].
    pub fn voxel_volume_m3(&self) -> f64 {
        f64::from(self.voxel_m).powi(3)
    }

    /// Explored volume: voxels any ray passed through or hit [m³].
    pub fn explored_volume_m3(&self) -> f64 {
        self.observed_count as f64 * self.voxel_volume_m3()
    }

    /// Explored volume within the near range (see [`Coverage::with_near_range`]) [m³].
    pub fn explored_near_volume_m3(&self) -> f64 {
        self.near_count as f64 * self.voxel_volume_m3()
    }

    /// The world's interior volume on this grid [m³].
    pub fn interior_volume_m3(&self) -> f64 {
        self.interior_count as f64 * self.voxel_volume_m3()
    }

    /// Fraction of the interior voxels that were observed (0..=1).
    pub fn coverage_fraction(&self) -> f64 {
        if self.interior_count == 0 {
            0.0
        } else {
            self.observed_interior_count as f64 / self.interior_count as f64
        }
    }

    /// Is the voxel containing `p` observed?
    pub fn is_observed(&self, p: Vec3) -> bool {
        self.voxel_of(p)
            .is_some_and(|v| self.seen.get(2 * self.index(v)))
    }

    /// Is the voxel containing `p` interior?
    pub fn is_interior(&self, p: Vec3) -> bool {
        self.voxel_of(p)
            .is_some_and(|v| self.interior.get(self.index(v)))
    }

    /// The interior projected along `axis` (0 = x, 1 = y, 2 = z) onto the other two axes, in
    /// their order: per cell, the lowest interior voxel index along `axis` (for drawing views).
    pub fn interior_projection(&self, axis: usize) -> Projection {
        let axis = axis.min(2);
        let (a, b) = match axis {
            0 => (1, 2),
            1 => (0, 2),
            _ => (0, 1),
        };
        let dims = self.dims;
        let mut lowest = vec![None; dims[a] as usize * dims[b] as usize];
        for z in 0..dims.z {
            for y in 0..dims.y {
                for x in 0..dims.x {
                    let v = UVec3::new(x, y, z);
                    if self.interior.get(self.index(v)) {
                        let cell = &mut lowest[v[b] as usize * dims[a] as usize + v[a] as usize];
                        let along = v[axis];
                        if cell.is_none_or(|c| along < c) {
                            *cell = Some(along);
                        }
                    }
                }
            }
        }
        Projection {
            origin_m: [self.origin[a], self.origin[b]],
            depth_origin_m: self.origin[axis],
            voxel_m: self.voxel_m,
            width: dims[a],
            height: dims[b],
            lowest,
        }
    }

    /// Marks the voxels of every ray `origin → end` (the end voxel included). Returns the
    /// number of newly observed voxels. Runs in parallel over rays; the result does not
    /// depend on the thread count.
    pub fn integrate(&mut self, origin: Vec3, ends: &[Vec3], parallel: bool) -> u64 {
        self.integrate_by(origin, ends, parallel, true)
    }

    /// [`Self::integrate`], the rays inside the grid walked in lockstep when `lanes` (else each
    /// alone: the scalar path the lanes must agree with, bit for bit).
    fn integrate_by(&mut self, origin: Vec3, ends: &[Vec3], parallel: bool, lanes: bool) -> u64 {
        let this = &*self;
        // Every ray's first `seen_m` are through voxels this sweep cannot change: jump them.
        let seen_m = voxel::jump_start_m(origin, ends, this.voxel_m, |v| this.is_done(v));
        // Rays go by fans: their walks set up together, then walked in lockstep or alone.
        let [new, new_interior, new_near] = if parallel {
            ends.par_chunks(FAN_WIDTH)
                .with_min_len(512 / FAN_WIDTH)
                .map_init(Box::<RayWork>::default, |work, rays| {
                    this.walk_fan::<true>(origin, rays, seen_m, lanes, work)
                })
                .reduce(|| [0; 3], add)
        } else {
            let mut work = Box::<RayWork>::default();
            ends.chunks(FAN_WIDTH)
                .map(|rays| this.walk_fan::<false>(origin, rays, seen_m, lanes, &mut work))
                .fold([0; 3], add)
        };
        self.observed_count += new;
        self.observed_interior_count += new_interior;
        self.near_count += new_near;
        new
    }

    /// [`Self::walk`] of the rays `origin → ends` (at most [`FAN_WIDTH`]), set up as a fan;
    /// with `lanes`, those inside the grid that set the same bits on every voxel (near all
    /// along, or no near range counted: the common case) are queued and walked in lockstep
    /// ([`Self::walk_lanes`]) instead. Grids of more than `u32::MAX` voxels (a 325 m cube at
    /// 0.2 m) have no lanes: their rays all walk alone.
    fn walk_fan<const SHARED: bool>(
        &self,
        origin: Vec3,
        ends: &[Vec3],
        seen_m: f32,
        lanes_on: bool,
        work: &mut RayWork,
    ) -> [u64; 3] {
        let RayWork {
            fan,
            batch,
            queue,
            lanes,
            rows,
        } = work;
        fan.set(origin, ends, self.voxel_m);
        queue.clear();
        // Lanes index the grid's voxels in u32, from the grid voxel every walk starts in.
        let start = self
            .grid_voxel(fan.first_voxel())
            .filter(|_| lanes_on && self.len() <= u32::MAX as usize);
        let near_finite = self.near_m2.is_finite();
        let mut sum = [0; 3];
        for i in 0..fan.len() {
            let length_m = fan.length_m(i);
            if start.is_some()
                && fan.in_lanes(i)
                && (!near_finite || self.all_near(length_m))
                && self.grid_voxel(fan.end_voxel(i)).is_some()
            {
                queue.push((fan.moves(i).min(0xff_ffff) as u32) << 8 | i as u32);
                continue;
            }
            sum = add(
                sum,
                self.walk::<SHARED>(origin, fan.walk(i), length_m, seen_m, batch),
            );
        }
        if let Some(start) = start {
            sum = add(
                sum,
                self.walk_lanes::<SHARED>(fan, queue, start, seen_m, lanes, rows),
            );
        }
        sum
    }

    /// Voxels in the grid.
    fn len(&self) -> usize {
        self.dims.x as usize * self.dims.y as usize * self.dims.z as usize
    }

    /// Walks the queued rays of `fan` (inside the grid, from its voxel `start`) [`LANES`] at a
    /// time in lockstep, longest first so that the walks of a group end about together, each
    /// jumped its first `seen_m` [m] as [`Self::walk`] jumps it, and marks their voxels as
    /// [`Self::walk_inside`] does (a voxel's bits do not depend on the order of the rays, nor on
    /// a lane repeating its last voxel once its walk has ended, nor on the spare lanes of a
    /// group repeating the first lane's voxel).
    fn walk_lanes<const SHARED: bool>(
        &self,
        fan: &Fan,
        queue: &mut [u32],
        start: UVec3,
        seen_m: f32,
        lanes: &mut Lanes,
        rows: &mut [[u32; LANES]; LANE_ROWS],
    ) -> [u64; 3] {
        queue.sort_unstable_by(|a, b| b.cmp(a));
        let index = self.index(start) as u32;
        let all_near = self.near_m2.is_finite();
        // The bits a voxel of these rays ends with (as [`Self::mark`] gives them).
        let wanted = if all_near { 3 } else { 1 };
        // Whether the last rows marked had no new voxels (see below).
        let mut seen_so_far = true;
        let mut sum = [0; 3];
        for group in queue.chunks(LANES) {
            let mut t = [0.0; LANES];
            for (lane, &key) in group.iter().enumerate() {
                let i = (key & 0xff) as usize;
                let stride = self.strides(fan.step_signs(i));
                // Always loads: the queue holds walks in the fan's lanes, of fewer moves than
                // the grid has voxels.
                let loaded = lanes.load_fan(lane, fan, i, index, stride);
                debug_assert!(loaded, "a queued ray is in the fan's lanes");
                // Dda::advance_m's parameter (none for a stretch or a ray of no length).
                let length_m = fan.length_m(i);
                if seen_m > 0.0 && length_m > 0.0 {
                    t[lane] = seen_m / length_m;
                }
            }
            lanes.advance_to(&t);
            // The spare lanes repeat the first lane's voxel (one it walks anyway).
            for lane in group.len()..LANES {
                lanes.park(lane, lanes.index(0));
            }
            let mut todo = lanes.longest() as usize + 1;
            while todo > 0 {
                let n = todo.min(LANE_ROWS);
                lanes.run(&mut rows[..n]);
                let voxels = rows[..n].iter().flatten().map(|&i| 2 * i as usize);
                // Rows whose voxels all have their bits already (most, in a place seen) need
                // no marking: a pass of loads without branches finds them. After rows that
                // marked new voxels (a place not seen yet), the next ones are marked unchecked.
                if seen_so_far && self.seen.all_have(voxels, wanted) {
                    todo -= n;
                    continue;
                }
                let marked =
                    self.mark::<SHARED>(rows[..n].iter().flatten().map(|&i| i as usize), all_near);
                seen_so_far = marked == [0; 3];
                sum = add(sum, marked);
                todo -= n;
            }
        }
        sum
    }

    /// Is a ray `length_m` long near all along (every voxel it visits holds a point of it, so
    /// its centre lies within half a voxel diagonal of it)?
    fn all_near(&self, length_m: f32) -> bool {
        let half_diagonal = 0.5 * 3f32.sqrt() * self.voxel_m;
        self.near_m2.is_finite() && (length_m + half_diagonal).powi(2) <= self.near_m2
    }

    /// Has lattice voxel `v` every bit a walk inside the grid sets ([`Self::inside_bits`])?
    /// A voxel off the grid has not.
    fn is_done(&self, v: IVec3) -> bool {
        self.grid_voxel(v)
            .is_some_and(|g| self.seen.all(2 * self.index(g), self.inside_bits()))
    }

    /// The bits a walk inside the grid sets on a voxel ([`Self::walk_inside`]'s rays: near all
    /// along, or no near range counted).
    fn inside_bits(&self) -> u64 {
        if self.near_m2.is_finite() { 3 } else { 1 }
    }

    /// Marks the grid voxels of a ray from `a` observed, walked by `walk`, its [`voxel::Dda`]
    /// (the expert map's walk), `length_m` long; returns newly observed, of
    /// them interior, and newly observed within the near range. The voxels of its first
    /// `seen_m` [m] (see [`voxel::jump_start_m`]) are jumped when the ray is inside the grid.
    fn walk<const SHARED: bool>(
        &self,
        a: Vec3,
        walk: Dda,
        length_m: f32,
        seen_m: f32,
        batch: &mut [usize; WALK_BATCH],
    ) -> [u64; 3] {
        let all_near = self.all_near(length_m);
        if walk.len_left() == 0 {
            // A segment with a non-finite end: no voxels (and `walk.voxel()` is none of them).
            return [0; 3];
        }
        // The walk moves monotonically along each axis, so it stays in the box of its first
        // and last voxels: with both in the grid, every voxel is (no test per voxel).
        let start = self.grid_voxel(walk.voxel());
        let inside = start.is_some() && self.grid_voxel(walk.end()).is_some();
        match start {
            Some(start) if inside && (all_near || !self.near_m2.is_finite()) => {
                // Every voxel entered in the first seen_m is done already (the bits it would
                // set); the walk goes on from its grid voxel (in the box of its ends).
                let first = walk.voxel();
                let mut walk = walk;
                walk.advance_m(seen_m, length_m);
                let at = (start.as_ivec3() + (walk.voxel() - first)).as_uvec3();
                self.walk_inside::<SHARED>(walk, at, all_near, batch)
            }
            _ => self.walk_clipped::<SHARED>(walk, a, inside, all_near),
        }
    }

    /// [`Self::walk`] of a ray inside the grid, near all along or with no near range, by linear
    /// index: one add per move (the lanes' work, for a ray that is not in them). The walk runs
    /// ahead of the bit tests by a batch of voxels: its branches mispredict often, and apart
    /// from them the loads of a batch overlap.
    #[inline(always)]
    fn walk_inside<const SHARED: bool>(
        &self,
        mut walk: Dda,
        start: UVec3,
        all_near: bool,
        batch: &mut [usize; WALK_BATCH],
    ) -> [u64; 3] {
        let stride = self.strides(walk.step_signs());
        let mut i = self.index(start) as i64;
        let mut sum = [0; 3];
        let mut done = false;
        while !done {
            let mut n = 0;
            while n < batch.len() {
                batch[n] = i as usize;
                n += 1;
                match walk.step() {
                    Some(k) => i += stride[k],
                    None => {
                        done = true;
                        break;
                    }
                }
            }
            sum = add(
                sum,
                self.mark::<SHARED>(batch[..n].iter().copied(), all_near),
            );
        }
        sum
    }

    /// The linear index change of a move along each axis, of a walk with step `signs`.
    fn strides(&self, signs: IVec3) -> [i64; 3] {
        let signs = signs.as_i64vec3();
        let (dx, dy) = (i64::from(self.dims.x), i64::from(self.dims.y));
        [signs.x, signs.y * dx, signs.z * dx * dy]
    }

    /// Marks the grid voxels of linear indices `voxels` observed, and near when `all_near`
    /// (else, with no near range, every observed voxel counts as near); returns newly
    /// observed, of them interior, and newly near. A voxel given twice counts once.
    #[inline(always)]
    fn mark<const SHARED: bool>(
        &self,
        voxels: impl Iterator<Item = usize>,
        all_near: bool,
    ) -> [u64; 3] {
        let (mut new, mut new_interior, mut new_near) = (0u64, 0u64, 0u64);
        // The bits a revisited voxel has: observed, and near when near is counted apart.
        let wanted = if all_near { 3 } else { 1 };
        for at in voxels {
            if self.seen.all(2 * at, wanted) {
                continue;
            }
            if self.seen.set::<SHARED>(2 * at) {
                new += 1;
                new_interior += u64::from(self.interior.get(at));
            }
            if all_near {
                new_near += u64::from(self.seen.set::<SHARED>(2 * at + 1));
            }
        }
        if !all_near {
            // Without a near range every observed voxel is near: count it once.
            new_near = new;
        }
        [new, new_interior, new_near]
    }

    /// [`Self::walk`] of any ray: voxels outside the grid are skipped (none when `inside`: both
    /// ends in the grid), and the near range is tested per voxel unless `all_near`.
    fn walk_clipped<const SHARED: bool>(
        &self,
        walk: Dda,
        a: Vec3,
        inside: bool,
        all_near: bool,
    ) -> [u64; 3] {
        let (mut new, mut new_interior, mut new_near) = (0u64, 0u64, 0u64);
        let mut entered = false;
        let signs = walk.step_signs();
        for v in walk {
            let g = if inside {
                (v - self.origin_voxel).as_uvec3()
            } else if let Some(g) = self.grid_voxel(v) {
                g
            } else {
                // The grid is a box and the walk moves one way per axis: once it has left the
                // grid, or is beyond a face it moves away from, it never comes back.
                if entered || self.moving_away(self.offset(v), signs) {
                    break;
                }
                continue;
            };
            entered = true;
            let i = self.index(g);
            if self.seen.set::<SHARED>(2 * i) {
                new += 1;
                new_interior += u64::from(self.interior.get(i));
            }
            if all_near {
                new_near += u64::from(self.seen.set::<SHARED>(2 * i + 1));
            } else if self.near_m2.is_finite() {
                let centre = (v.as_vec3() + 0.5) * self.voxel_m;
                if centre.distance_squared(a) <= self.near_m2 {
                    new_near += u64::from(self.seen.set::<SHARED>(2 * i + 1));
                }
            } else {
                // Without a near range every observed voxel is near: count it once.
                new_near = new;
            }
        }
        [new, new_interior, new_near]
    }
}

/// A 2D projection of the interior (see [`Coverage::interior_projection`]).
#[derive(Debug, Clone)]
pub struct Projection {
    /// World coordinates of the grid corner on the two kept axes [m].
    pub origin_m: [f32; 2],
    /// World coordinate of voxel 0 along the dropped axis [m].
    pub depth_origin_m: f32,
    /// Voxel size [m].
    pub voxel_m: f32,
    /// Cells along the first kept axis.
    pub width: u32,
    /// Cells along the second kept axis.
    pub height: u32,
    /// Row-major (`row * width + col`): lowest interior voxel index along the dropped axis.
    pub lowest: Vec<Option<u32>>,
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::world::tests::box_room;
    use proptest::prelude::*;
    use std::collections::HashSet;

    fn grid() -> Coverage {
        let world = World::new(box_room([6.0, 4.0, 3.0])).unwrap();
        Coverage::new(&world, 0.2)
    }

    #[test]
    fn the_near_count_stops_at_its_range() {
        let world = World::new(box_room([6.0, 4.0, 3.0])).unwrap();
        let origin = Vec3::new(0.5, 1.0, 1.0);
        let end = Vec3::new(5.5, 1.0, 1.0);
        // The whole ray is within 10 m: near and explored agree.
        let mut far = Coverage::new(&world, 0.2).with_near_range(10.0);
        far.integrate(origin, &[end], false);
        assert!(far.explored_volume_m3() > 0.0);
        assert_eq!(far.explored_near_volume_m3(), far.explored_volume_m3());
        // Within 2 m of the origin: the voxels whose centres lie in [0.5, 2.5] m of x.
        let mut near = Coverage::new(&world, 0.2).with_near_range(2.0);
        let new = near.integrate(origin, &[end], false);
        assert_eq!(new, 26, "voxels 0.4..5.6 m along x");
        let voxels = (near.explored_near_volume_m3() / near.voxel_volume_m3()).round();
        assert_eq!(voxels, 10.0, "centres 0.5..2.3 m, within 2 m of 0.5 m");
        // Counting again adds nothing; clearing forgets both.
        near.integrate(origin, &[end], true);
        assert_eq!(
            (near.explored_near_volume_m3() / near.voxel_volume_m3()).round(),
            10.0
        );
        near.clear_observed();
        assert_eq!(near.explored_near_volume_m3(), 0.0);
    }

    #[test]
    fn interior_of_a_box_room() {
        let cov = grid();
        // 6 x 4 x 3 m = 72 m³ = 9000 voxels of 0.2 m.
        let v = cov.interior_volume_m3();
        assert!((v - 72.0).abs() < 72.0 * 0.03, "interior {v} m³");
        assert!(cov.is_interior(Vec3::new(3.0, 2.0, 1.5)));
        assert!(!cov.is_interior(Vec3::new(3.0, 2.0, 3.3)));
    }

    #[test]
    fn a_ray_marks_exactly_its_voxels() {
        let mut cov = grid();
        let new = cov.integrate(Vec3::new(0.5, 0.5, 0.5), &[Vec3::new(2.5, 0.5, 0.5)], false);
        assert_eq!(new, 11, "0.4 .. 2.6 in x covers 11 voxels");
        assert!(cov.is_observed(Vec3::new(1.5, 0.5, 0.5)));
        assert!(!cov.is_observed(Vec3::new(1.5, 0.9, 0.5)));
    }

    /// Dense reference: every voxel a finely sampled segment passes through.
    fn dense(cov: &Coverage, a: Vec3, b: Vec3) -> std::collections::BTreeSet<usize> {
        let n = 20_000;
        (0..=n)
            .filter_map(|i| {
                let p = a + (b - a) * (i as f32 / n as f32);
                cov.voxel_of(p).map(|v| cov.index(v))
            })
            .collect()
    }

    /// Whether the segment a-b touches grid voxel `i`'s closed box, grown by 1e-4 m for the
    /// rounding of an f32 walk.
    fn touches(cov: &Coverage, i: usize, a: Vec3, b: Vec3) -> bool {
        let (nx, ny) = (cov.dims.x as usize, cov.dims.y as usize);
        let g = IVec3::new(
            (i % nx) as i32,
            ((i / nx) % ny) as i32,
            (i / (nx * ny)) as i32,
        );
        voxel::segment_touches(a, b, g + cov.origin_voxel, cov.voxel_m, 1e-4)
    }

    #[test]
    fn the_touch_test_sees_a_corner_and_nothing_beyond() {
        let cov = grid();
        let index = |v: IVec3| cov.index((v - cov.origin_voxel).as_uvec3());
        // Through the corner (0.2, 0.2) of lattice voxels (0,0) and (1,1) in z-layer 0.
        let (a, b) = (Vec3::new(0.1, 0.3, 0.1), Vec3::new(0.3, 0.1, 0.1));
        assert!(touches(&cov, index(IVec3::new(0, 0, 0)), a, b));
        assert!(touches(&cov, index(IVec3::new(1, 1, 0)), a, b));
        assert!(!touches(&cov, index(IVec3::new(1, 1, 1)), a, b));
        let b = Vec3::new(0.3, 0.11, 0.1);
        assert!(!touches(&cov, index(IVec3::new(0, 0, 0)), a, b));
    }

    /// The case that failed CI once under a cap of two extra voxels: slope 2/5 in y-z through
    /// four lattice corners, where the walk marks one corner-touched voxel at each.
    #[test]
    fn a_segment_through_lattice_corners_marks_only_voxels_it_touches() {
        let (a, b) = (
            Vec3::new(0.0, 3.3239205, 1.8495687),
            Vec3::new(0.0, -0.8029819, 0.19884159),
        );
        let mut cov = grid();
        cov.integrate(a, &[b], false);
        let reference = dense(&cov, a, b);
        let marked: Vec<usize> = (0..cov.len()).filter(|&i| cov.seen.get(2 * i)).collect();
        assert!(reference.iter().all(|i| marked.contains(i)));
        let extra: Vec<_> = marked.iter().filter(|i| !reference.contains(i)).collect();
        assert_eq!(
            extra.len(),
            4,
            "one corner voxel at each of the four corners"
        );
        assert!(extra.iter().all(|&&i| touches(&cov, i, a, b)));
    }

    fn pt() -> impl Strategy<Value = Vec3> {
        (-1.0..7.0f32, -1.0..5.0f32, -1.0..4.0f32).prop_map(|(x, y, z)| Vec3::new(x, y, z))
    }

    /// Points on the half-voxel lattice (voxel faces, edges, corners and centres), where a
    /// walk's tie-breaking decides which voxels a ray crosses.
    fn lattice_pt() -> impl Strategy<Value = Vec3> {
        (-10..70i32, -10..50i32, -10..40i32)
            .prop_map(|(x, y, z)| Vec3::new(x as f32, y as f32, z as f32) * 0.1)
    }

    fn any_pt() -> impl Strategy<Value = Vec3> {
        prop_oneof![pt(), lattice_pt()]
    }

    /// Ends a sensor can hand over besides ordinary ones: far beyond the grid (a lattice index
    /// that saturates `i32`), and non-finite.
    fn odd_pt() -> impl Strategy<Value = Vec3> {
        let far = prop_oneof![
            Just(1e10f32),
            Just(-1e10),
            Just(1e30),
            Just(-3e38),
            Just(120.0)
        ];
        let bad = prop_oneof![Just(f32::NAN), Just(f32::INFINITY), Just(f32::NEG_INFINITY)];
        prop_oneof![
            4 => any_pt(),
            2 => (pt(), 0..3usize, far).prop_map(|(mut p, k, x)| {
                p[k] = x;
                p
            }),
            1 => (pt(), 0..3usize, bad).prop_map(|(mut p, k, x)| {
                p[k] = x;
                p
            }),
        ]
    }

    /// The plain walk the grid's fast paths must agree with: each ray's grid voxels observed,
    /// near by the voxel centre's distance from the ray's start (all of a ray short enough
    /// for every centre to be within range, the documented shortcut; all without a range).
    /// Returns [observed, observed interior, near].
    /// `cov`'s counts (and `new`, what its integrations returned) are those of the plain
    /// walk of every ray `origin → ends`.
    fn counts_are_the_plain_walks(
        cov: &Coverage,
        new: u64,
        origin: Vec3,
        ends: &[Vec3],
        near_m: f32,
    ) -> Result<(), TestCaseError> {
        let (seen, near_seen) = reference_voxels(cov, origin, ends, near_m * near_m);
        let interior = seen.iter().filter(|&&i| cov.interior.get(i)).count() as u64;
        let (observed, near) = (seen.len() as u64, near_seen.len() as u64);
        prop_assert_eq!(new, observed);
        prop_assert_eq!(cov.observed_count, observed);
        prop_assert_eq!(cov.observed_interior_count, interior);
        prop_assert_eq!(cov.near_count, near);
        prop_assert_eq!(cov.seen.count_even(), observed);
        // Voxel for voxel: the observed bits, and the near bits where near is counted apart.
        for i in 0..cov.len() {
            prop_assert_eq!(
                cov.seen.get(2 * i),
                seen.contains(&i),
                "observed bit of voxel {}",
                i
            );
            if near_m.is_finite() {
                prop_assert_eq!(
                    cov.seen.get(2 * i + 1),
                    near_seen.contains(&i),
                    "near bit of voxel {}",
                    i
                );
            }
        }
        Ok(())
    }

    /// The grid voxels the plain walks observe, and of them those within the near range.
    fn reference_voxels(
        cov: &Coverage,
        origin: Vec3,
        ends: &[Vec3],
        near_m2: f32,
    ) -> (HashSet<usize>, HashSet<usize>) {
        let (mut observed, mut near) = (HashSet::new(), HashSet::new());
        let half_diagonal = 0.5 * 3f32.sqrt() * cov.voxel_m;
        for &b in ends {
            let short = (origin.distance(b) + half_diagonal).powi(2) <= near_m2;
            // Origins lie within a metre of the grid (a few dozen voxels a side): every grid
            // voxel of a walk comes within its first 10,000 steps (a far end's walk has 2^31).
            for v in Dda::new(origin, b, cov.voxel_m).take(10_000) {
                let Some(g) = cov.grid_voxel(v) else {
                    continue;
                };
                let i = cov.index(g);
                observed.insert(i);
                let centre = (v.as_vec3() + 0.5) * cov.voxel_m;
                if !near_m2.is_finite() || short || centre.distance_squared(origin) <= near_m2 {
                    near.insert(i);
                }
            }
        }
        (observed, near)
    }

    #[test]
    fn a_non_finite_or_far_ray_marks_only_its_grid_voxels() {
        let origin = Vec3::new(0.5, 0.5, 0.5);
        for near in [None, Some(2.0)] {
            let mut cov = grid();
            if let Some(r) = near {
                cov = cov.with_near_range(r);
            }
            let bad = [
                Vec3::new(f32::NAN, 0.5, 0.5),
                Vec3::new(0.5, f32::INFINITY, 0.5),
            ];
            assert_eq!(cov.integrate(origin, &bad, false), 0);
            assert_eq!((cov.observed_count, cov.near_count), (0, 0));
            // Along +x, a far end and one just past the grid mark the same voxels.
            let far = cov.integrate(origin, &[Vec3::new(1e10, 0.5, 0.5)], false);
            let mut past = grid();
            let near_edge = past.integrate(origin, &[Vec3::new(120.0, 0.5, 0.5)], false);
            assert_eq!(far, near_edge);
            assert!(far > 0);
        }
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(300))]
        #[test]
        fn traversal_matches_dense_sampling(a in pt(), b in pt()) {
            let mut cov = grid();
            cov.integrate(a, &[b], false);
            let reference = dense(&cov, a, b);
            let marked: std::collections::BTreeSet<usize> =
                (0..cov.dims.x as usize * cov.dims.y as usize * cov.dims.z as usize)
                    .filter(|&i| cov.seen.get(2 * i))
                    .collect();
            // Dense sampling (a step of at most 0.6 mm) can miss a voxel the segment only
            // clips, at a corner or an edge or along less than a step (a segment through
            // lattice corners touches one at each); DDA never marks a voxel the segment does
            // not touch.
            let missed: Vec<_> = reference.difference(&marked).collect();
            prop_assert!(missed.is_empty(), "DDA missed {missed:?}");
            for &i in marked.difference(&reference) {
                prop_assert!(touches(&cov, i, a, b), "voxel {i} is off the segment");
            }
        }

        /// The one-walk law: on any segment, the ground truth marks exactly the voxels of the
        /// grid that the expert's map learns (free or occupied) from the same ray.
        #[test]
        fn ground_truth_and_the_expert_map_see_the_same_voxels(a in any_pt(), b in any_pt()) {
            let mut cov = grid();
            cov.integrate(a, &[b], false);
            let mut map = voxmap::VoxelMap::new(voxmap::MapConfig {
                voxel_m: cov.voxel_m,
                occupied_margin_voxels: 0,
                ..voxmap::MapConfig::default()
            })
            .unwrap();
            map.integrate(a, &[b]);
            let dims = cov.dims;
            for z in 0..dims.z {
                for y in 0..dims.y {
                    for x in 0..dims.x {
                        let g = UVec3::new(x, y, z);
                        let known = map.state_at(g.as_ivec3() + cov.origin_voxel)
                            != voxmap::VoxelState::Unknown;
                        prop_assert_eq!(cov.seen.get(2 * cov.index(g)), known, "voxel {}", g);
                    }
                }
            }
        }

        /// Every path of `integrate` (inside the grid or clipped, near all along, tested per
        /// voxel or uncounted, one thread or shared, a place seen or not) counts as the plain
        /// walk does.
        #[test]
        fn integrate_counts_as_the_plain_walk(
            origin in any_pt(),
            ends in proptest::collection::vec(odd_pt(), 1..24),
            split in 0..24usize,
            near_m in prop_oneof![Just(f32::INFINITY), Just(0.5f32), Just(2.0), Just(50.0)],
            parallel in any::<bool>(),
            lanes in any::<bool>(),
        ) {
            let mut cov = grid();
            if near_m.is_finite() {
                cov = cov.with_near_range(near_m);
            }
            // In two goes: the second walks voxels the first already counted.
            let split = split.min(ends.len());
            let new = cov.integrate_by(origin, &ends[..split], parallel, lanes)
                + cov.integrate_by(origin, &ends[split..], parallel, lanes);
            counts_are_the_plain_walks(&cov, new, origin, &ends, near_m)?;
        }

        /// A place seen around the sensor (a dense bubble of rays first), then more rays:
        /// their first metre or so is jumped (the seen radius), and the counts are the plain
        /// walk's all the same. Either rays in every direction (the seen radius is a ball's),
        /// or a LiDAR's fan within 15 degrees of horizontal (only the fan is seen, and the
        /// radius is the fan's).
        #[test]
        fn a_jumped_start_counts_as_the_plain_walk(
            origin in prop_oneof![
                (1.6..4.4f32, 1.6..2.4f32, 1.3..1.7f32).prop_map(|(x, y, z)| Vec3::new(x, y, z)),
                (16..44i32, 16..24i32, 13..17i32)
                    .prop_map(|(x, y, z)| Vec3::new(x as f32, y as f32, z as f32) * 0.1),
            ],
            bubble_m in 1.0..1.4f32,
            fan in any::<bool>(),
            steep in any::<bool>(),
            odd in proptest::collection::vec(odd_pt(), 1..40),
            fan_rays in proptest::collection::vec((0.0..6.3f32, -0.26..0.26f32, 0.05..6.0f32), 1..60),
            near_m in prop_oneof![Just(f32::INFINITY), Just(2.0f32), Just(50.0)],
            parallel in any::<bool>(),
            lanes in any::<bool>(),
        ) {
            let mut cov = grid();
            if near_m.is_finite() {
                cov = cov.with_near_range(near_m);
            }
            let toward = |az: f32, el: f32| Vec3::new(el.cos() * az.cos(), el.cos() * az.sin(), el.sin());
            // 4000 directions on a golden spiral (rays ~7 cm apart at the bubble's radius), or
            // 21 channels 2 degrees apart x 900 azimuths, a little beyond the fan's 15 degrees
            // (the voxels the fan's rays come within a margin of, above and below it).
            let bubble: Vec<Vec3> = if fan {
                (0..21 * 900)
                    .map(|i| {
                        let el = (-20.0 + 2.0 * (i % 21) as f32).to_radians();
                        let az = (i / 21) as f32 * 0.4f32.to_radians();
                        origin + toward(az, el) * bubble_m
                    })
                    .collect()
            } else {
                let n = 4000;
                (0..n)
                    .map(|i| {
                        let z = 1.0 - 2.0 * (i as f32 + 0.5) / n as f32;
                        let r = (1.0 - z * z).sqrt();
                        let phi = i as f32 * 2.399_963;
                        origin + Vec3::new(r * phi.cos(), r * phi.sin(), z) * bubble_m
                    })
                    .collect()
            };
            // Steep: the rays climb to 34 degrees, beyond the 20 the bubble saw (a fan too
            // narrow for the rays would jump voxels they must mark).
            let climb = if steep { 2.3 } else { 1.0 };
            // Each ray repeated, enough for the jump (a scan of a few rays does not search).
            let ends: Vec<Vec3> = if fan {
                fan_rays.iter().map(|&(az, el, r)| origin + toward(az, el * climb) * r).collect()
            } else {
                odd
            };
            let ends: Vec<Vec3> = ends.iter().cycle().take(voxel::JUMP_MIN_POINTS).copied().collect();
            let first = cov.integrate(origin, &bubble, parallel);
            let seen_m = voxel::done_radius_m(origin, cov.voxel_m, voxel::steepest_slope(origin, &ends), |v| cov.is_done(v));
            if !(fan && steep) {
                prop_assert!(seen_m > 0.6, "the bubble left only {seen_m} m seen");
            }
            let new = first + cov.integrate_by(origin, &ends, parallel, lanes);
            let all: Vec<Vec3> = bubble.iter().chain(&ends).copied().collect();
            counts_are_the_plain_walks(&cov, new, origin, &all, near_m)?;
        }

        #[test]
        fn coverage_never_decreases(rays in proptest::collection::vec((pt(), pt()), 1..20)) {
            let mut cov = grid();
            let mut last = 0.0;
            for (a, b) in rays {
                cov.integrate(a, &[b], true);
                let v = cov.explored_volume_m3();
                prop_assert!(v >= last);
                prop_assert!(cov.coverage_fraction() <= 1.0);
                prop_assert_eq!(cov.seen.count_even(), cov.observed_count, "running count drifted");
                last = v;
            }
        }
    }
}
