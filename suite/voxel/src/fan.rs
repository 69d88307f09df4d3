//! A fan of walks from one start: [`Dda::new`]'s set-up for a batch of segment ends at once,
//! the shared start's work done once and the rest in one vectorised pass over lane arrays.
//!
//! Every walk a fan hands out is `Dda::new(start, end, voxel_m)` field for field (after
//! [`Fan::jump`], that walk after `Dda::advance_m`): the same IEEE operations on the same
//! values, only in lanes (no operation is fused or reordered). An end
//! the lanes cannot take (non-finite, or more than [`LANE_MAX_VOXELS`] voxels from the
//! lattice's origin, where their `i32` index arithmetic could overflow) is set up by
//! `Dda::new` itself, as is every end of a start the lanes cannot take.

use glam::Vec3;

use crate::{Dda, floor_to_voxel};

/// Segment ends a [`Fan`] sets up at once.
pub const FAN_WIDTH: usize = 64;

/// Voxels from the lattice's origin (per axis) within which both ends of a lane must lie
/// (2^28: index differences then stay far inside `i32`).
pub const LANE_MAX_VOXELS: f32 = 268_435_456.0;

/// The walks from one start to up to [`FAN_WIDTH`] ends (see the module documentation).
#[derive(Debug, Clone)]
pub struct Fan {
    start_m: Vec3,
    voxel_m: f32,
    len: usize,
    /// Can the lanes take the start at all?
    start_ok: bool,
    first: [i32; 3],
    ends_m: [Vec3; FAN_WIDTH],
    /// The stretch [m] every walk has jumped ([`Fan::jump`]; `None` after [`Fan::set`]).
    jumped_m: Option<f32>,
    setup: Setup,
}

/// The per-end state of [`Dda::new`] (after [`Fan::jump`], of the walk advanced), one lane array
/// per field and axis.
#[derive(Debug, Clone)]
struct Setup {
    ok: [bool; FAN_WIDTH],
    /// The voxel each walk is in (the start's until [`Fan::jump`]).
    v: [[i32; FAN_WIDTH]; 3],
    end: [[i32; FAN_WIDTH]; 3],
    step: [[i32; FAN_WIDTH]; 3],
    t_max: [[f32; FAN_WIDTH]; 3],
    t_delta: [[f32; FAN_WIDTH]; 3],
    remaining: [[u32; FAN_WIDTH]; 3],
    /// `start.distance(end)` [m].
    length_m: [f32; FAN_WIDTH],
}

impl Default for Fan {
    fn default() -> Self {
        Fan {
            start_m: Vec3::ZERO,
            voxel_m: 1.0,
            len: 0,
            start_ok: false,
            first: [0; 3],
            ends_m: [Vec3::ZERO; FAN_WIDTH],
            jumped_m: None,
            setup: Setup {
                ok: [false; FAN_WIDTH],
                v: [[0; FAN_WIDTH]; 3],
                end: [[0; FAN_WIDTH]; 3],
                step: [[0; FAN_WIDTH]; 3],
                t_max: [[0.0; FAN_WIDTH]; 3],
                t_delta: [[0.0; FAN_WIDTH]; 3],
                remaining: [[0; FAN_WIDTH]; 3],
                length_m: [0.0; FAN_WIDTH],
            },
        }
    }
}

impl Fan {
    /// An empty fan (set it up with [`Fan::set`]).
    pub fn new() -> Self {
        Fan::default()
    }

    /// Sets up the walks `start_m → ends_m[i]` on voxels of `voxel_m` [m] (world coordinates
    /// [m]); at most [`FAN_WIDTH`] ends (panics beyond, as slice indexing does).
    // `unsafe` here: calling a function compiled for a CPU feature, after checking that the
    // CPU has it (as the range image's kernel does).
    #[allow(unsafe_code)]
    pub fn set(&mut self, start_m: Vec3, ends_m: &[Vec3], voxel_m: f32) {
        assert!(
            ends_m.len() <= FAN_WIDTH,
            "a fan holds at most {FAN_WIDTH} ends"
        );
        self.start_m = start_m;
        self.voxel_m = voxel_m;
        self.len = ends_m.len();
        self.ends_m[..ends_m.len()].copy_from_slice(ends_m);
        let pa = start_m / voxel_m;
        self.start_ok = pa.is_finite() && pa.abs().max_element() <= LANE_MAX_VOXELS;
        self.first = floor_to_voxel(pa).to_array();
        self.jumped_m = None;
        #[cfg(target_arch = "x86_64")]
        if std::arch::is_x86_feature_detected!("avx2") {
            // SAFETY: the CPU has AVX2, the only feature `lanes_avx2` is compiled for.
            unsafe { self.lanes_avx2(pa) };
            return;
        }
        self.lanes_kernel(pa);
    }

    /// Ends set up.
    pub fn len(&self) -> usize {
        self.len
    }

    /// True when no end is set up.
    pub fn is_empty(&self) -> bool {
        self.len == 0
    }

    /// Moves every walk past the face crossings of its first `skip_m` [m]: walk `i` becomes
    /// `Dda::new(start_m, ends_m[i], voxel_m)` after `advance_m(skip_m, length_m(i))`, field
    /// for field (a walk of no length, or a `skip_m` that is not above 0, stays as it is).
    /// The lanes step every axis of every walk still below its parameter at once, with the
    /// same IEEE operations as [`Dda::advance_to`], so the same bits. Once per
    /// [`Fan::set`]: a second jump panics.
    // `unsafe` here: calling a function compiled for a CPU feature, after checking that the
    // CPU has it (as `set` does).
    #[allow(unsafe_code)]
    pub fn jump(&mut self, skip_m: f32) {
        assert!(self.jumped_m.is_none(), "a fan jumps once per set");
        self.jumped_m = Some(skip_m);
        if !(skip_m > 0.0 && self.start_ok) {
            return;
        }
        #[cfg(target_arch = "x86_64")]
        if std::arch::is_x86_feature_detected!("avx2") {
            // SAFETY: the CPU has AVX2, the only feature `jump_avx2` is compiled for.
            unsafe { self.jump_avx2(skip_m) };
            return;
        }
        self.jump_kernel(skip_m);
    }

    /// The walk to end `i`: `Dda::new(start_m, ends_m[i], voxel_m)`, jumped as
    /// [`Fan::jump`] says (panics for `i >= len()`).
    #[inline]
    pub fn walk(&self, i: usize) -> Dda {
        // Read field by field (the map walks every ray through here: building it from the
        // lane getters measured 1.5-2% slower on integrate_scan).
        assert!(i < self.len, "end {i} of a fan of {}", self.len);
        let l = &self.setup;
        if !(self.start_ok && l.ok[i]) {
            let mut walk = Dda::new(self.start_m, self.ends_m[i], self.voxel_m);
            if let Some(skip_m) = self.jumped_m {
                walk.advance_m(skip_m, l.length_m[i]);
            }
            return walk;
        }
        let remaining = [l.remaining[0][i], l.remaining[1][i], l.remaining[2][i]];
        Dda {
            v: [l.v[0][i], l.v[1][i], l.v[2][i]],
            step: [l.step[0][i], l.step[1][i], l.step[2][i]],
            t_max: [l.t_max[0][i], l.t_max[1][i], l.t_max[2][i]],
            t_delta: [l.t_delta[0][i], l.t_delta[1][i], l.t_delta[2][i]],
            remaining,
            left: remaining.iter().map(|&r| u64::from(r)).sum(),
            first_pending: true,
            end: glam::IVec3::new(l.end[0][i], l.end[1][i], l.end[2][i]),
        }
    }

    /// The length of segment `i`, `start_m.distance(ends_m[i])` [m] (panics for `i >=
    /// len()`).
    #[inline]
    pub fn length_m(&self, i: usize) -> f32 {
        assert!(i < self.len, "end {i} of a fan of {}", self.len);
        self.setup.length_m[i]
    }

    /// Is walk `i` set up in the fan's lanes (not left to `Dda::new`)? Only those go into
    /// [`crate::Lanes`] straight from the fan, and only their [`Fan::end_voxel`],
    /// [`Fan::moves`] and [`Fan::step_signs`] are read from the lanes.
    #[inline]
    pub fn in_lanes(&self, i: usize) -> bool {
        assert!(i < self.len, "end {i} of a fan of {}", self.len);
        self.start_ok && self.setup.ok[i]
    }

    /// The voxel every walk of the fan starts in (`walk(i).voxel()` of a walk with voxels,
    /// before a [`Fan::jump`]).
    pub fn first_voxel(&self) -> glam::IVec3 {
        glam::IVec3::from_array(self.first)
    }

    /// The voxel walk `i` ends in (`walk(i).end()`).
    #[inline]
    pub fn end_voxel(&self, i: usize) -> glam::IVec3 {
        if self.in_lanes(i) {
            self.lane_end(i)
        } else {
            self.walk(i).end()
        }
    }

    /// The moves walk `i` makes (`walk(i).len_left() - 1` for a walk with voxels).
    #[inline]
    pub fn moves(&self, i: usize) -> u64 {
        if self.in_lanes(i) {
            (0..3).map(|k| u64::from(self.setup.remaining[k][i])).sum()
        } else {
            self.walk(i).len_left().saturating_sub(1)
        }
    }

    /// The step signs of walk `i` (`walk(i).step_signs()`).
    #[inline]
    pub fn step_signs(&self, i: usize) -> glam::IVec3 {
        if self.in_lanes(i) {
            self.lane_step(i)
        } else {
            self.walk(i).step_signs()
        }
    }

    /// Lane `i`'s end voxel (an end in the lanes).
    #[inline]
    fn lane_end(&self, i: usize) -> glam::IVec3 {
        let l = &self.setup;
        glam::IVec3::new(l.end[0][i], l.end[1][i], l.end[2][i])
    }

    /// Lane `i`'s step signs (an end in the lanes).
    #[inline]
    fn lane_step(&self, i: usize) -> glam::IVec3 {
        let l = &self.setup;
        glam::IVec3::new(l.step[0][i], l.step[1][i], l.step[2][i])
    }

    /// Walk `i`'s crossings, their steps and moves left per axis, as `Dda::new` sets them
    /// (from [`Fan::first_voxel`]: a fan not jumped).
    #[inline]
    pub(crate) fn lane_state(&self, i: usize) -> ([f32; 3], [f32; 3], [u32; 3]) {
        // One compare per load: a jumped fan's crossings are not those of its first voxel.
        assert!(
            self.jumped_m.is_none(),
            "the lanes load a fan's walks from its start"
        );
        let l = &self.setup;
        (
            [l.t_max[0][i], l.t_max[1][i], l.t_max[2][i]],
            [l.t_delta[0][i], l.t_delta[1][i], l.t_delta[2][i]],
            [l.remaining[0][i], l.remaining[1][i], l.remaining[2][i]],
        )
    }

    /// [`Self::lanes_kernel`] compiled for AVX2 (the same IEEE operations, so the same bits).
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2")]
    fn lanes_avx2(&mut self, pa: Vec3) {
        self.lanes_kernel(pa);
    }

    /// The lanes of [`Dda::new`], axis by axis over all [`FAN_WIDTH`] lanes (those past
    /// `len` hold leftovers and are never read): selects and float/int arithmetic only, so
    /// the loops vectorise.
    #[inline(always)]
    fn lanes_kernel(&mut self, pa: Vec3) {
        let (a, h) = (self.start_m, self.voxel_m);
        let ends = &self.ends_m;
        let l = &mut self.setup;
        l.ok = [true; FAN_WIDTH];
        let mut d2 = [0f32; FAN_WIDTH];
        for k in 0..3 {
            let mut coord = [0f32; FAN_WIDTH];
            for (c, e) in coord.iter_mut().zip(ends) {
                *c = e[k];
            }
            // `a.distance(e)`: glam's `(a - e).length()`, its dot product summed x, y, z (from
            // 0, which adds exactly).
            for (s, &c) in d2.iter_mut().zip(&coord) {
                let d = a[k] - c;
                *s += d * d;
            }
            let (pa_k, first) = (pa[k], self.first[k]);
            l.v[k] = [first; FAN_WIDTH];
            let first_f = first as f32;
            // |face - pa| for the face a walk up or down this axis crosses first.
            let (to_up, to_down) = (((first_f + 1.0) - pa_k).abs(), (first_f - pa_k).abs());
            for (i, &c) in coord.iter().enumerate() {
                let pb = c / h;
                // False for NaN and infinities too.
                let ok = pb.abs() <= LANE_MAX_VOXELS;
                let end = floor_lane(pb);
                let diff = end.wrapping_sub(first);
                let (moving, up) = (diff != 0, diff > 0);
                let r = 1.0 / (pb - pa_k).abs();
                let inv = if r < f32::MAX { r } else { f32::MAX };
                let t = if up { to_up } else { to_down } * inv;
                let t = if t < f32::MAX { t } else { f32::MAX };
                l.ok[i] &= ok;
                l.end[k][i] = end;
                l.step[k][i] = if up {
                    1
                } else if moving {
                    -1
                } else {
                    0
                };
                l.remaining[k][i] = diff.unsigned_abs();
                l.t_delta[k][i] = if moving { inv } else { f32::INFINITY };
                l.t_max[k][i] = if moving { t } else { f32::INFINITY };
            }
        }
        for (len, &s) in l.length_m.iter_mut().zip(&d2) {
            *len = s.sqrt();
        }
    }

    /// [`Self::jump_kernel`] compiled for AVX2 (the same IEEE operations, so the same bits).
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2")]
    fn jump_avx2(&mut self, skip_m: f32) {
        self.jump_kernel(skip_m);
    }

    /// [`Dda::advance_to`] of every walk in the lanes to `skip_m / length_m`, axis by axis:
    /// each pass steps the lanes still below their parameter (selects, so it vectorises),
    /// until none is. A lane steps as `Dda::step_axis` does, so it ends with the same bits.
    #[inline(always)]
    fn jump_kernel(&mut self, skip_m: f32) {
        let l = &mut self.setup;
        // The parameter per lane; NaN (never above a crossing) for the lanes that stay.
        let t: [f32; FAN_WIDTH] = std::array::from_fn(|i| {
            let length_m = l.length_m[i];
            if i < self.len && l.ok[i] && length_m > 0.0 {
                skip_m / length_m
            } else {
                f32::NAN
            }
        });
        for k in 0..3 {
            let (step, t_delta) = (&l.step[k], &l.t_delta[k]);
            let (remaining, v) = (&mut l.remaining[k], &mut l.v[k]);
            // The crossings pass from one array to the other and back: a lane that stays is
            // copied, not kept in place, which LLVM compiles to a masked store (slow on AMD's
            // cores: the jump took 4% of an episode's CPU so).
            let mut crossings = [l.t_max[k], [0.0; FAN_WIDTH]];
            let mut from = 0;
            loop {
                let [a, b] = &mut crossings;
                let (t_max, to) = if from == 0 { (&*a, b) } else { (&*b, a) };
                let mut stepped = false;
                for i in 0..FAN_WIDTH {
                    let go = t_max[i] < t[i];
                    let left = remaining[i].wrapping_sub(u32::from(go));
                    let next = t_max[i] + t_delta[i];
                    let next = if next < f32::MAX { next } else { f32::MAX };
                    let next = if left == 0 { f32::INFINITY } else { next };
                    to[i] = if go { next } else { t_max[i] };
                    remaining[i] = left;
                    v[i] = v[i].wrapping_add(if go { step[i] } else { 0 });
                    stepped |= go;
                }
                from ^= 1;
                if !stepped {
                    break;
                }
            }
            l.t_max[k] = crossings[from];
        }
    }
}

/// `floor(x)` as `i32` for `|x| <=` [`LANE_MAX_VOXELS`] (the lanes' `floor_to_voxel`, without
/// its saturation, which such values never reach).
#[inline(always)]
fn floor_lane(x: f32) -> i32 {
    let t = x as i32;
    if (t as f32) > x { t.wrapping_sub(1) } else { t }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    /// Every field of a walk, floats by their bits.
    fn state(w: &Dda) -> Vec<u64> {
        let end = w.end.to_array();
        let ints = w.v.iter().chain(&w.step).chain(&end).map(|&x| x as u64);
        let floats = w
            .t_max
            .iter()
            .chain(&w.t_delta)
            .map(|x| u64::from(x.to_bits()));
        let counts = w.remaining.iter().map(|&r| u64::from(r));
        ints.chain(floats)
            .chain(counts)
            .chain([w.left, u64::from(w.first_pending)])
            .collect()
    }

    /// Ends of every kind: near the start, on the lattice (faces, edges, corners), far,
    /// beyond the lanes' range, and non-finite.
    fn end() -> impl Strategy<Value = Vec3> {
        let v = |(x, y, z)| Vec3::new(x, y, z);
        prop_oneof![
            4 => (-8.0..8.0f32, -8.0..8.0f32, -3.0..3.0f32).prop_map(v),
            2 => (-40i32..40, -40i32..40, -40i32..40)
                .prop_map(|(x, y, z)| Vec3::new(x as f32, y as f32, z as f32) * 0.1),
            1 => (-1e5f32..1e5, -1e5f32..1e5, -1e3f32..1e3).prop_map(v),
            1 => (-1e9f32..1e9, -1e9f32..1e9, -1e9f32..1e9).prop_map(v),
            1 => prop_oneof![
                Just(Vec3::new(f32::NAN, 1.0, 0.0)),
                Just(Vec3::new(0.0, f32::INFINITY, 0.0)),
                Just(Vec3::new(0.0, 0.0, f32::NEG_INFINITY)),
                Just(Vec3::splat(f32::MAX)),
                // Signed zeros and denormals (an axis that barely moves).
                Just(Vec3::new(-0.0, 0.0, -0.0)),
                Just(Vec3::new(1e-45, -1e-45, 0.0)),
                // At and just past the lanes' range (at 1 m voxels).
                Just(Vec3::new(LANE_MAX_VOXELS, 0.5, -0.5)),
                Just(Vec3::new(0.5, -LANE_MAX_VOXELS, 0.5)),
                Just(Vec3::new(0.5, 0.5, LANE_MAX_VOXELS * (1.0 + f32::EPSILON))),
            ],
        ]
    }

    fn start() -> impl Strategy<Value = Vec3> {
        prop_oneof![
            8 => (-5.0..5.0f32, -5.0..5.0f32, -2.0..2.0f32).prop_map(|(x, y, z)| Vec3::new(x, y, z)),
            2 => (-30i32..30, -30i32..30, -30i32..30)
                .prop_map(|(x, y, z)| Vec3::new(x as f32, y as f32, z as f32) * 0.1),
            1 => prop_oneof![
                Just(Vec3::new(6e7, 0.0, 0.0)),
                Just(Vec3::new(0.0, -6e7, 0.0)),
                Just(Vec3::new(0.0, 0.0, -LANE_MAX_VOXELS)),
                Just(Vec3::new(-1e-45, -0.0, 0.0)),
            ],
            1 => Just(Vec3::new(0.0, f32::NAN, 0.0)),
        ]
    }

    /// Voxel sizes [m]: the maps' and some far from them.
    fn voxel_m() -> impl Strategy<Value = f32> {
        prop_oneof![
            4 => prop_oneof![Just(0.2f32), Just(0.1f32), 0.05..1.0f32],
            1 => prop_oneof![Just(1.0f32), Just(1e-3f32), Just(50.0f32)],
        ]
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(3000))]
        /// The law of the fan: each walk is `Dda::new`'s, field for field and bit for bit,
        /// from the lanes the CPU runs and from the plain (non-AVX2) ones alike, whatever the
        /// fan held before.
        #[test]
        fn each_walk_of_a_fan_is_the_walk_dda_new_sets_up(
            a in start(),
            ends in proptest::collection::vec(end(), 0..=FAN_WIDTH),
            before in proptest::collection::vec(end(), 0..=FAN_WIDTH),
            h in voxel_m(),
        ) {
            let mut fan = Fan::new();
            fan.set(a + Vec3::ONE, &before, h * 0.5);
            fan.set(a, &ends, h);
            let mut plain = fan.clone();
            plain.lanes_kernel(a / h);
            prop_assert_eq!(fan.len(), ends.len());
            for (i, &e) in ends.iter().enumerate() {
                let reference = state(&Dda::new(a, e, h));
                prop_assert_eq!(&state(&fan.walk(i)), &reference, "end {}: {:?}", i, e);
                prop_assert_eq!(&state(&plain.walk(i)), &reference, "plain lanes, end {}: {:?}", i, e);
                prop_assert_eq!(fan.length_m(i).to_bits(), a.distance(e).to_bits());
                // And the walk goes as Dda::new's does.
                let ours: Vec<_> = fan.walk(i).take(64).collect();
                let theirs: Vec<_> = Dda::new(a, e, h).take(64).collect();
                prop_assert_eq!(ours, theirs);
            }
        }
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(2000))]
        /// The law of the jump: each walk of a jumped fan is `Dda::new`'s walk after
        /// `advance_m(skip_m, length)`, field for field and bit for bit, from the lanes the
        /// CPU runs and from the plain ones alike, and it goes on as that walk does.
        #[test]
        fn each_walk_of_a_jumped_fan_is_the_walk_advanced_alone(
            a in start(),
            ends in proptest::collection::vec(end(), 0..=FAN_WIDTH),
            before in proptest::collection::vec(end(), 0..=FAN_WIDTH),
            h in voxel_m(),
            skip_m in prop_oneof![
                6 => 0.0..4.0f32,
                1 => 4.0..200.0f32,
                1 => prop_oneof![Just(0.0f32), Just(-1.0f32), Just(f32::NAN), Just(1e-30f32)],
            ],
        ) {
            let mut fan = Fan::new();
            fan.set(a + Vec3::ONE, &before, h * 0.5);
            fan.jump(1.0);
            fan.set(a, &ends, h);
            let mut plain = fan.clone();
            fan.jump(skip_m);
            plain.jumped_m = Some(skip_m);
            if skip_m > 0.0 && plain.start_ok {
                plain.jump_kernel(skip_m);
            }
            for (i, &e) in ends.iter().enumerate() {
                let mut alone = Dda::new(a, e, h);
                alone.advance_m(skip_m, a.distance(e));
                let reference = state(&alone);
                prop_assert_eq!(&state(&fan.walk(i)), &reference, "end {}: {:?}", i, e);
                prop_assert_eq!(&state(&plain.walk(i)), &reference, "plain lanes, end {}: {:?}", i, e);
                prop_assert_eq!(fan.moves(i) + 1, alone.len_left().max(1));
                let ours: Vec<_> = fan.walk(i).take(64).collect();
                let theirs: Vec<_> = alone.take(64).collect();
                prop_assert_eq!(ours, theirs);
            }
        }
    }

    /// Jumps that end exactly on a crossing (`t == t_max`), where the walk alone does not
    /// step (`<`, not `<=`), and one past every crossing of a short ray.
    #[test]
    fn a_jump_to_a_crossing_stops_before_it_as_the_walk_alone_does() {
        let a = Vec3::splat(0.5);
        let ends = [
            Vec3::new(8.5, 0.5, 0.5),
            Vec3::new(0.5, -7.5, 0.5),
            Vec3::new(0.5, 0.5, 4.5),
            Vec3::new(8.5, 8.5, 0.5),
            Vec3::new(1.5, 0.5, 0.5),
        ];
        for skip_m in [0.5, 1.0, 1.5, 2.5, 20.0] {
            let mut fan = Fan::new();
            fan.set(a, &ends, 1.0);
            fan.jump(skip_m);
            for (i, &e) in ends.iter().enumerate() {
                let mut alone = Dda::new(a, e, 1.0);
                alone.advance_m(skip_m, a.distance(e));
                assert_eq!(state(&fan.walk(i)), state(&alone), "{skip_m} m to {e}");
            }
        }
        // On the x ray, 0.5 m is exactly its first crossing: no move yet.
        let mut fan = Fan::new();
        fan.set(a, &ends, 1.0);
        fan.jump(0.5);
        assert_eq!(fan.walk(0).voxel(), glam::IVec3::ZERO);
    }

    #[test]
    #[should_panic(expected = "the lanes load a fan's walks from its start")]
    fn a_jumped_fan_does_not_load_into_lanes() {
        let mut fan = Fan::new();
        fan.set(Vec3::ZERO, &[Vec3::ONE; 4], 0.2);
        fan.jump(0.0);
        let _ = fan.lane_state(0);
    }

    #[test]
    #[should_panic(expected = "a fan jumps once per set")]
    fn a_fan_refuses_a_second_jump() {
        let mut fan = Fan::new();
        fan.set(Vec3::ZERO, &[Vec3::ONE; 4], 0.2);
        fan.jump(0.5);
        fan.jump(0.5);
    }

    #[test]
    #[should_panic(expected = "at most 64 ends")]
    fn a_fan_refuses_more_ends_than_its_width() {
        Fan::new().set(Vec3::ZERO, &[Vec3::ONE; FAN_WIDTH + 1], 0.2);
    }
}
