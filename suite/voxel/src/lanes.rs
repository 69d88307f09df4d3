//! Walks in lockstep: up to [`LANES`] [`Dda`] walks stepped together, each voxel as a linear
//! index into the caller's grid, in lane arrays the compiler vectorises.
//!
//! A lane's indices are its walk's voxels in order from the voxel it is in (each move the one
//! [`Dda::step`] makes, by the moved axis's stride); once its walk has ended a lane repeats its
//! last index. For work per voxel that depends neither on the order of the walks nor on repeats
//! (marking voxels seen, freeing a map's voxels), where one scalar walk's branches on which
//! axis moves next, unknown to the branch predictor, cost more than stepping every lane through
//! selects.

use std::array::from_fn;

use crate::{Dda, Fan};

/// Walks a [`Lanes`] steps at once (eight: one AVX2 register of `f32`).
pub const LANES: usize = 8;

/// Up to [`LANES`] walks by linear index (see the module documentation).
#[derive(Debug, Clone)]
pub struct Lanes {
    t_max: [[f32; LANES]; 3],
    t_delta: [[f32; LANES]; 3],
    remaining: [[u32; LANES]; 3],
    left: [u32; LANES],
    index: [u32; LANES],
    /// Per axis, the index change of a move (signed, as wrapping `u32`).
    stride: [[u32; LANES]; 3],
}

impl Default for Lanes {
    fn default() -> Self {
        Lanes {
            t_max: [[f32::INFINITY; LANES]; 3],
            t_delta: [[f32::INFINITY; LANES]; 3],
            remaining: [[0; LANES]; 3],
            left: [0; LANES],
            index: [0; LANES],
            stride: [[0; LANES]; 3],
        }
    }
}

impl Lanes {
    /// Lanes with no walk (each repeats index 0).
    pub fn new() -> Self {
        Lanes::default()
    }

    /// Puts `walk` in lane `lane`, from the voxel it is in, whose linear index is `index`; a
    /// move along axis `k` adds `stride[k]` to the index (wrapping: the caller's indices of the
    /// walk's voxels must all fit in `u32`, the stride carrying the move's sign). Returns false,
    /// leaving the lane parked at `index`, for a walk with more than `u32::MAX` moves left.
    pub fn load(&mut self, lane: usize, walk: &Dda, index: u32, stride: [i64; 3]) -> bool {
        let state = (walk.t_max, walk.t_delta, walk.remaining);
        self.put(lane, state, walk.left, index, stride)
    }

    /// Puts walk `i` of `fan` in lane `lane`, as [`Lanes::load`] puts `fan.walk(i)` (from its
    /// first voxel, at linear index `index`), read straight from the fan's lanes. Returns false,
    /// leaving the lane parked at `index`, for a walk the fan left to `Dda::new`
    /// ([`Fan::in_lanes`]) or one of more than `u32::MAX` moves.
    pub fn load_fan(
        &mut self,
        lane: usize,
        fan: &Fan,
        i: usize,
        index: u32,
        stride: [i64; 3],
    ) -> bool {
        if !fan.in_lanes(i) {
            self.park(lane, index);
            return false;
        }
        self.put(lane, fan.lane_state(i), fan.moves(i), index, stride)
    }

    /// A walk's crossings, their steps and moves left per axis, and its `moves` in all, into
    /// lane `lane` (see [`Lanes::load`]).
    fn put(
        &mut self,
        lane: usize,
        (t_max, t_delta, remaining): ([f32; 3], [f32; 3], [u32; 3]),
        moves: u64,
        index: u32,
        stride: [i64; 3],
    ) -> bool {
        let Ok(left) = u32::try_from(moves) else {
            self.park(lane, index);
            return false;
        };
        for (k, &s) in stride.iter().enumerate() {
            self.t_max[k][lane] = t_max[k];
            self.t_delta[k][lane] = t_delta[k];
            self.remaining[k][lane] = remaining[k];
            // Two's complement: adding the wrapped stride is subtracting for a negative one.
            self.stride[k][lane] = s as u32;
        }
        self.left[lane] = left;
        self.index[lane] = index;
        true
    }

    /// [`Dda::advance_to`]`(t[l])` in every lane `l` with a walk: each walk moves past every
    /// face crossing below its `t` (none for a `t` of 0 or NaN), axis by axis (each axis's
    /// crossings are its own running sums, so the order of the axes does not matter), its
    /// index following.
    pub fn advance_to(&mut self, t: &[f32; LANES]) {
        let [mut tx, mut ty, mut tz] = self.t_max;
        let [dx, dy, dz] = self.t_delta;
        let [mut rx, mut ry, mut rz] = self.remaining;
        let [sx, sy, sz] = self.stride;
        let (mut left, mut index) = (self.left, self.index);
        macro_rules! axis {
            ($t:ident, $d:ident, $r:ident, $s:ident) => {
                loop {
                    let m: [u32; LANES] = from_fn(|l| mask(left[l] != 0) & mask($t[l] < t[l]));
                    if m.iter().all(|&b| b == 0) {
                        break;
                    }
                    index = from_fn(|l| index[l].wrapping_add($s[l] & m[l]));
                    left = from_fn(|l| left[l].wrapping_sub(m[l] & 1));
                    ($t, $r) = axis_move($t, $d, $r, m);
                }
            };
        }
        axis!(tx, dx, rx, sx);
        axis!(ty, dy, ry, sy);
        axis!(tz, dz, rz, sz);
        self.t_max = [tx, ty, tz];
        self.remaining = [rx, ry, rz];
        (self.left, self.index) = (left, index);
    }

    /// Lane `lane` without a walk, repeating `index`.
    pub fn park(&mut self, lane: usize, index: u32) {
        self.left[lane] = 0;
        self.index[lane] = index;
    }

    /// The linear index of the voxel lane `lane` is in.
    pub fn index(&self, lane: usize) -> u32 {
        self.index[lane]
    }

    /// Moves left in lane `lane`'s walk (0 for a parked lane).
    pub fn left(&self, lane: usize) -> u32 {
        self.left[lane]
    }

    /// Moves left in the lanes' longest walk.
    pub fn longest(&self) -> u32 {
        self.left.iter().copied().max().unwrap_or(0)
    }

    /// For each row of `out` in turn: every lane's index, then one move of every walk that has
    /// moves left.
    // `unsafe` here: calling a function compiled for a CPU feature, after checking that the
    // CPU has it (as the fan does).
    #[allow(unsafe_code)]
    pub fn run(&mut self, out: &mut [[u32; LANES]]) {
        #[cfg(target_arch = "x86_64")]
        if std::arch::is_x86_feature_detected!("avx2") {
            // SAFETY: the CPU has AVX2, the only feature `run_avx2` is compiled for.
            unsafe { self.run_avx2(out) };
            return;
        }
        self.run_kernel(out);
    }

    /// [`Self::run_kernel`] compiled for AVX2 (the same IEEE operations, so the same walks).
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2")]
    fn run_avx2(&mut self, out: &mut [[u32; LANES]]) {
        self.run_kernel(out);
    }

    /// [`Dda::step`] in every lane at once: the axis picked by the same comparisons (x on
    /// ties with y or z, then y on a tie with z), its crossing moved by the same sum, clamped
    /// the same way and infinite once the axis has no moves left. Whole lane arrays as values
    /// and masks as bits: held in registers and blended, so the loop vectorises (a select into
    /// an array element became a masked store with AVX2, microcoded on AMD).
    #[inline(always)]
    fn run_kernel(&mut self, out: &mut [[u32; LANES]]) {
        let [mut tx, mut ty, mut tz] = self.t_max;
        let [dx, dy, dz] = self.t_delta;
        let [mut rx, mut ry, mut rz] = self.remaining;
        let [sx, sy, sz] = self.stride;
        let (mut left, mut index) = (self.left, self.index);
        for row in out.iter_mut() {
            *row = index;
            let go: [u32; LANES] = from_fn(|l| mask(left[l] != 0));
            let first: [u32; LANES] = from_fn(|l| mask(tx[l] <= ty[l]) & mask(tx[l] <= tz[l]));
            let x: [u32; LANES] = from_fn(|l| go[l] & first[l]);
            let y: [u32; LANES] = from_fn(|l| go[l] & !first[l] & mask(ty[l] <= tz[l]));
            let z: [u32; LANES] = from_fn(|l| go[l] & !first[l] & !mask(ty[l] <= tz[l]));
            // One mask at most is set in a lane: the sum of the masked strides is the move.
            index = from_fn(|l| {
                index[l].wrapping_add((sx[l] & x[l]) | (sy[l] & y[l]) | (sz[l] & z[l]))
            });
            left = from_fn(|l| left[l].wrapping_sub(go[l] & 1));
            (tx, rx) = axis_move(tx, dx, rx, x);
            (ty, ry) = axis_move(ty, dy, ry, y);
            (tz, rz) = axis_move(tz, dz, rz, z);
        }
        self.t_max = [tx, ty, tz];
        self.remaining = [rx, ry, rz];
        (self.left, self.index) = (left, index);
    }
}

/// All bits set for `true`, none for `false`.
#[inline(always)]
fn mask(b: bool) -> u32 {
    u32::from(b).wrapping_neg()
}

/// One axis's crossings and moves left after the lanes of `moved` (all bits set) moved along
/// it, as [`Dda`]'s `step_axis` has them.
#[inline(always)]
fn axis_move(
    t: [f32; LANES],
    d: [f32; LANES],
    r: [u32; LANES],
    moved: [u32; LANES],
) -> ([f32; LANES], [u32; LANES]) {
    let r: [u32; LANES] = from_fn(|l| r[l].wrapping_sub(moved[l] & 1));
    let t = from_fn(|l| {
        let next = t[l] + d[l];
        let next = if next < f32::MAX { next } else { f32::MAX };
        let next = if r[l] == 0 { f32::INFINITY } else { next };
        f32::from_bits((next.to_bits() & moved[l]) | (t[l].to_bits() & !moved[l]))
    });
    (t, r)
}

#[cfg(test)]
mod tests {
    use super::*;
    use glam::{IVec3, Vec3};
    use proptest::prelude::*;

    /// A box of voxels around the origin, with linear indices.
    const SIDE: i32 = 160;

    fn linear(v: IVec3) -> u32 {
        let g = v + IVec3::splat(SIDE / 2);
        ((g.z * SIDE + g.y) * SIDE + g.x) as u32
    }

    fn strides(walk: &Dda) -> [i64; 3] {
        let s = walk.step_signs();
        [
            i64::from(s.x),
            i64::from(s.y) * i64::from(SIDE),
            i64::from(s.z) * i64::from(SIDE * SIDE),
        ]
    }

    fn pt() -> impl Strategy<Value = Vec3> {
        prop_oneof![
            3 => (-6.0..6.0f32, -6.0..6.0f32, -6.0..6.0f32).prop_map(|(x, y, z)| Vec3::new(x, y, z)),
            // On the lattice: faces, edges, corners and exact diagonals, where ties break.
            1 => (-30i32..30, -30i32..30, -30i32..30)
                .prop_map(|(x, y, z)| Vec3::new(x as f32, y as f32, z as f32) * 0.1),
        ]
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(2000))]
        /// The law of the lanes: each lane's indices are its walk's voxels, in order, as
        /// `Dda` gives them from where it is, then its last one repeated; from the lanes the CPU
        /// runs and from the plain (non-AVX2) ones alike, over rows cut anywhere.
        #[test]
        fn each_lane_walks_its_dda(
            a in pt(),
            ends in proptest::collection::vec(pt(), 1..=LANES),
            skips in proptest::collection::vec(0usize..6, LANES),
            cut in 1usize..40,
            h in prop_oneof![Just(0.2f32), Just(0.1f32), 0.1..0.5f32],
        ) {
            let mut lanes = Lanes::new();
            let mut expected = Vec::new();
            for (l, &e) in ends.iter().enumerate() {
                let mut walk = Dda::new(a, e, h);
                for _ in 0..skips[l] {
                    walk.step();
                }
                prop_assert!(lanes.load(l, &walk, linear(walk.voxel()), strides(&walk)));
                let mut voxels = vec![linear(walk.voxel())];
                let mut rest = walk.clone();
                while rest.step().is_some() {
                    voxels.push(linear(rest.voxel()));
                }
                expected.push(voxels);
            }
            for l in ends.len()..LANES {
                lanes.park(l, 7);
            }
            let rows = lanes.longest() as usize + 3;
            let mut plain = lanes.clone();
            let mut got = vec![[0u32; LANES]; rows];
            for chunk in got.chunks_mut(cut) {
                lanes.run(chunk);
            }
            let mut got_plain = vec![[0u32; LANES]; rows];
            for chunk in got_plain.chunks_mut(cut) {
                plain.run_kernel(chunk);
            }
            prop_assert_eq!(&got, &got_plain);
            for (l, voxels) in expected.iter().enumerate() {
                let lane: Vec<u32> = got.iter().map(|row| row[l]).collect();
                let last = *voxels.last().unwrap_or(&0);
                let want: Vec<u32> = (0..rows).map(|n| voxels.get(n).copied().unwrap_or(last)).collect();
                prop_assert_eq!(lane, want, "lane {}", l);
            }
            for row in &got {
                prop_assert!(row[ends.len()..].iter().all(|&i| i == 7));
            }
            prop_assert_eq!(lanes.longest(), 0);
        }
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(1000))]
        /// Lanes loaded from a fan and advanced walk as `Dda::new` and `Dda::advance_to` do:
        /// the same voxels from the one reached, whatever each lane's parameter (none, NaN,
        /// beyond the end); a walk the fan left to `Dda::new` does not load.
        #[test]
        fn lanes_from_a_fan_advance_as_the_walks_do(
            a in pt(),
            ends in proptest::collection::vec(prop_oneof![
                9 => pt(),
                1 => Just(Vec3::new(f32::NAN, 0.0, 0.0)),
            ], 1..=LANES),
            ts in proptest::collection::vec(prop_oneof![
                Just(0.0f32), Just(f32::NAN), Just(1.5f32), Just(-0.5f32), Just(f32::INFINITY),
                Just(f32::NEG_INFINITY), 0.0..1.0f32, 0.0..0.2f32,
            ], LANES),
            h in prop_oneof![Just(0.2f32), 0.1..0.5f32],
            before in proptest::collection::vec(pt(), 0..=LANES),
        ) {
            // Lanes used before (the state a group leaves behind), reloaded or parked now.
            let mut lanes = Lanes::new();
            let mut fan = Fan::new();
            fan.set(a + Vec3::splat(0.3), &before, h);
            for l in 0..before.len() {
                lanes.load_fan(l, &fan, l, 5, [1, 2, 3]);
            }
            lanes.advance_to(&[0.3; LANES]);
            lanes.run(&mut [[0; LANES]; 3]);
            fan.set(a, &ends, h);
            let mut expected = Vec::new();
            let mut t = [0.0f32; LANES];
            for (l, &e) in ends.iter().enumerate() {
                let mut walk = Dda::new(a, e, h);
                let loaded = lanes.load_fan(l, &fan, l, linear(walk.voxel()), strides(&walk));
                prop_assert_eq!(loaded, fan.in_lanes(l));
                prop_assert_eq!(loaded, e.is_finite());
                if !loaded {
                    expected.push(vec![linear(walk.voxel())]);
                    continue;
                }
                prop_assert_eq!(fan.end_voxel(l), walk.end());
                prop_assert_eq!(fan.moves(l) + 1, walk.len_left());
                prop_assert_eq!(fan.step_signs(l), walk.step_signs());
                t[l] = ts[l];
                walk.advance_to(ts[l]);
                let mut voxels = vec![linear(walk.voxel())];
                while walk.step().is_some() {
                    voxels.push(linear(walk.voxel()));
                }
                expected.push(voxels);
            }
            for l in ends.len()..LANES {
                lanes.park(l, 9);
            }
            lanes.advance_to(&t);
            let rows = lanes.longest() as usize + 2;
            let mut got = vec![[0u32; LANES]; rows];
            lanes.run(&mut got);
            for (l, voxels) in expected.iter().enumerate() {
                let lane: Vec<u32> = got.iter().map(|row| row[l]).collect();
                let last = *voxels.last().unwrap_or(&0);
                let want: Vec<u32> = (0..rows).map(|n| voxels.get(n).copied().unwrap_or(last)).collect();
                prop_assert_eq!(lane, want, "lane {}", l);
            }
        }
    }
}
