//! The one voxel lattice walk of the suite: Amanatides–Woo traversal of a segment (`Dda`,
//! `dda`), shared by the ground truth (`world`'s coverage) and the expert's map (`voxmap`), so
//! both see the same voxels on the same ray.
//!
//! Voxels are world-aligned cubes of `voxel_m`: voxel `v` covers `[v * voxel_m, (v + 1) *
//! voxel_m)` per axis. The walk visits every voxel the segment passes through, in order,
//! face-connected, from the voxel of its start to the voxel of its end. It takes exactly
//! `|end - start|₁` steps (Manhattan distance of the two voxel indices), each along the axis
//! whose next face the segment crosses first among the axes that still have steps left. So it
//! always ends exactly at the end voxel, whatever the rounding, and never visits a voxel twice.
//! Where the segment passes through an edge or a corner (within rounding), it steps x before y
//! before z.
//!
//! A [`Fan`] sets up the walks of many segments from one start at once (a sweep's rays), each
//! the walk [`Dda::new`] gives: those its lanes can take in one vectorised pass, the rest by
//! `Dda::new` itself; [`Fan::jump`] advances them all as [`Dda::advance_m`] does.

use std::iter::FusedIterator;

use glam::{IVec3, Vec3};

mod fan;
mod lanes;

pub use fan::{FAN_WIDTH, Fan, LANE_MAX_VOXELS};
pub use lanes::{LANES, Lanes};

/// `p.floor().as_ivec3()` (saturating as that cast does) without a `floorf` call per axis:
/// on baseline x86-64 (no SSE4.1 `roundss`) `f32::floor` is a libm call, six per walk.
#[inline]
pub fn floor_to_voxel(p: Vec3) -> IVec3 {
    IVec3::new(floor_i32(p.x), floor_i32(p.y), floor_i32(p.z))
}

/// `x.floor() as i32`, exactly, for every `f32` (NaN gives 0 and out-of-range values saturate,
/// as the cast does).
#[inline(always)]
fn floor_i32(x: f32) -> i32 {
    // Truncation towards zero, one less below zero when it rounded up. Beyond 2^23 every
    // float is an integer, and beyond 2^31 the cast saturates either way.
    let t = x as i32;
    if (t as f32) > x {
        t.saturating_sub(1)
    } else {
        t
    }
}

/// Iterator over the voxels of the segment `a → b` (see the module documentation).
///
/// Voxel `v` covers `[v * voxel_m, (v + 1) * voxel_m)` per axis, so the first voxel is
/// `floor(a / voxel_m)` and the last `floor(b / voxel_m)`. A segment with a non-finite end
/// visits nothing.
#[derive(Debug, Clone)]
pub struct Dda {
    v: [i32; 3],
    step: [i32; 3],
    /// Segment parameter (0 at `a`, 1 at `b`) at which each axis crosses its next face;
    /// infinite once the axis has no steps left.
    t_max: [f32; 3],
    t_delta: [f32; 3],
    remaining: [u32; 3],
    left: u64,
    first_pending: bool,
    end: IVec3,
}

impl Dda {
    /// The traversal of `a → b` (world coordinates [m]) on voxels of `voxel_m` [m].
    pub fn new(a: Vec3, b: Vec3, voxel_m: f32) -> Self {
        let pa = a / voxel_m;
        let pb = b / voxel_m;
        if !(pa.is_finite() && pb.is_finite()) {
            return Dda {
                v: [0; 3],
                step: [0; 3],
                t_max: [f32::INFINITY; 3],
                t_delta: [f32::INFINITY; 3],
                remaining: [0; 3],
                left: 0,
                first_pending: false,
                end: IVec3::ZERO,
            };
        }
        let start = floor_to_voxel(pa);
        let end = floor_to_voxel(pb);
        let d = pb - pa;
        let mut walk = Dda {
            v: start.to_array(),
            step: [0; 3],
            t_max: [f32::INFINITY; 3],
            t_delta: [f32::INFINITY; 3],
            remaining: [0; 3],
            left: 0,
            first_pending: true,
            end,
        };
        for k in 0..3 {
            let diff = i64::from(end[k]) - i64::from(start[k]);
            if diff == 0 {
                continue;
            }
            // floor is monotone, so the sign of `diff` is the sign of d[k] here.
            walk.step[k] = if diff > 0 { 1 } else { -1 };
            walk.remaining[k] = u32::try_from(diff.unsigned_abs()).unwrap_or(u32::MAX);
            walk.left += u64::from(walk.remaining[k]);
            // Finite even for a denormal d[k]: an axis with steps left must stay selectable.
            let inv = (1.0 / d[k].abs()).min(f32::MAX);
            let face = if diff > 0 {
                start[k] as f32 + 1.0
            } else {
                start[k] as f32
            };
            walk.t_delta[k] = inv;
            walk.t_max[k] = ((face - pa[k]).abs() * inv).min(f32::MAX);
        }
        walk
    }

    /// The voxel the walk ends in (`floor(b / voxel_m)`).
    pub fn end(&self) -> IVec3 {
        self.end
    }

    #[inline(always)]
    fn step_axis<const K: usize>(&mut self) {
        self.v[K] += self.step[K];
        self.remaining[K] -= 1;
        self.t_max[K] = if self.remaining[K] == 0 {
            f32::INFINITY
        } else {
            (self.t_max[K] + self.t_delta[K]).min(f32::MAX)
        };
    }

    /// Voxels still to be visited.
    pub fn len_left(&self) -> u64 {
        self.left + u64::from(self.first_pending)
    }

    /// The voxel the walk is in (its first voxel before any step). An empty walk (a segment
    /// with a non-finite end, `len_left() == 0`) has no voxel: this is then none of its voxels.
    pub fn voxel(&self) -> IVec3 {
        IVec3::from_array(self.v)
    }

    /// The direction of the walk's steps along each axis (-1, 0 or +1).
    pub fn step_signs(&self) -> IVec3 {
        IVec3::from_array(self.step)
    }

    /// The walk as moves: steps to the next voxel and returns the axis it moved along (0 = x,
    /// 1 = y, 2 = z; the sign is [`Dda::step_signs`]'s), or `None` at the end. The voxels are
    /// those of the iterator, in its order: [`Dda::voxel`] before the first call, then one
    /// per move (a caller can track a linear index by a stride per axis instead of the voxel).
    #[inline]
    pub fn step(&mut self) -> Option<usize> {
        self.first_pending = false;
        self.advance()
    }

    /// Moves the walk past every face crossing below segment parameter `t` (0 at `a`, 1 at
    /// `b`): to the voxel it is in at `t`, with the same state as the [`Dda::step`] calls that
    /// get there (a step takes the lowest (crossing, axis), so every crossing below `t` comes
    /// before every other; each axis's crossings are the same running sums). Returns the
    /// number of moves made. After it, [`Dda::voxel`] is the voxel reached, and the iterator
    /// yields that voxel next.
    pub fn advance_to(&mut self, t: f32) -> u64 {
        let before = self.left;
        while self.t_max[0] < t {
            self.step_axis::<0>();
        }
        while self.t_max[1] < t {
            self.step_axis::<1>();
        }
        while self.t_max[2] < t {
            self.step_axis::<2>();
        }
        let moved: u64 = before
            - (u64::from(self.remaining[0])
                + u64::from(self.remaining[1])
                + u64::from(self.remaining[2]));
        self.left = before - moved;
        if moved > 0 {
            self.first_pending = true;
        }
        moved
    }

    /// [`Dda::advance_to`] the parameter `skip_m` [m] along a segment of `length_m` [m]:
    /// the jump of [`jump_start_m`]'s stretch (none for a stretch or a segment of no length).
    #[inline]
    pub fn advance_m(&mut self, skip_m: f32, length_m: f32) -> u64 {
        if skip_m > 0.0 && length_m > 0.0 {
            self.advance_to(skip_m / length_m)
        } else {
            0
        }
    }

    /// One move (see [`Dda::step`]), the first voxel's flag left as it is.
    #[inline(always)]
    fn advance(&mut self) -> Option<usize> {
        if self.left == 0 {
            return None;
        }
        // One arm per axis with constant indices keeps the state in registers (a dynamic
        // index spills it to the stack and stalls on store forwarding).
        let [tx, ty, tz] = self.t_max;
        let axis = if tx <= ty && tx <= tz {
            self.step_axis::<0>();
            0
        } else if ty <= tz {
            self.step_axis::<1>();
            1
        } else {
            self.step_axis::<2>();
            2
        };
        self.left -= 1;
        Some(axis)
    }
}

impl Iterator for Dda {
    type Item = IVec3;

    #[inline]
    fn next(&mut self) -> Option<IVec3> {
        if self.first_pending {
            self.first_pending = false;
            return Some(IVec3::from_array(self.v));
        }
        self.advance()?;
        Some(IVec3::from_array(self.v))
    }

    fn size_hint(&self) -> (usize, Option<usize>) {
        let n = usize::try_from(self.len_left()).unwrap_or(usize::MAX);
        (n, usize::try_from(self.len_left()).ok())
    }
}

impl FusedIterator for Dda {}

/// Amanatides–Woo traversal of the segment `a → b` (world coordinates [m]) on voxels of
/// `voxel_m` [m]: calls `visit` on every voxel in order, from `a`'s voxel to `b`'s voxel
/// inclusive, and stops early when `visit` returns false. See [`Dda`].
pub fn dda(a: Vec3, b: Vec3, voxel_m: f32, mut visit: impl FnMut(IVec3) -> bool) {
    for v in Dda::new(a, b, voxel_m) {
        if !visit(v) {
            break;
        }
    }
}

/// Whether the segment `a → b` [m] touches lattice voxel `v` (edge `voxel_m` [m]), its closed
/// box grown by `eps_m` [m] on every side (a slab test): the law the walks are tested by, a
/// walk never visiting a voxel the segment does not touch.
pub fn segment_touches(a: Vec3, b: Vec3, v: IVec3, voxel_m: f32, eps_m: f32) -> bool {
    let lo = v.as_vec3() * voxel_m - Vec3::splat(eps_m);
    let hi = (v + IVec3::ONE).as_vec3() * voxel_m + Vec3::splat(eps_m);
    let d = b - a;
    let (mut t0, mut t1) = (0.0f32, 1.0f32);
    for k in 0..3 {
        if d[k] == 0.0 {
            if a[k] < lo[k] || a[k] > hi[k] {
                return false;
            }
        } else {
            let (ta, tb) = ((lo[k] - a[k]) / d[k], (hi[k] - a[k]) / d[k]);
            t0 = t0.max(ta.min(tb));
            t1 = t1.min(ta.max(tb));
        }
    }
    t0 <= t1
}

/// Distance [m] beyond the rounding of a walk's face crossings, for [`done_radius_m`] and
/// [`Dda::advance_to`]: a voxel a walk enters before crossing parameter `t` holds a segment
/// point within it of `a + t (b - a)`. A twentieth of a voxel: the walk's own test holds it to
/// a thousandth, and a jump over at most a few dozen crossings rounds each by half an ulp of a
/// parameter below 1, some 3e-6 of a ray that would have to be 10^4 voxels long to matter.
pub fn jump_margin_m(voxel_m: f32) -> f32 {
    0.05 * voxel_m
}

/// How far from the lattice's origin [voxels] [`done_radius_m`] allows a jump (10^4 m at
/// 0.1 m voxels; a review's check found none wrong out to 2 x 10^5 voxels, and some from
/// 2 x 10^6).
pub const JUMP_MAX_VOXELS: f32 = 1e5;

/// Scans with fewer rays than this are walked without the jump ([`done_radius_m`]'s search
/// costs some 10^4 voxel reads, a vertical ray's 33^3).
pub const JUMP_MIN_POINTS: usize = 1024;

/// How far [m] every ray `p → end` of a scan can jump ([`Dda::advance_m`]) past voxels
/// that are all `done`: [`done_radius_m`] for the scan's steepest ray, less twice
/// [`jump_margin_m`]. Zero (no jump) for scans under [`JUMP_MIN_POINTS`] rays.
pub fn jump_start_m(p: Vec3, ends: &[Vec3], voxel_m: f32, done: impl FnMut(IVec3) -> bool) -> f32 {
    if ends.len() < JUMP_MIN_POINTS {
        return 0.0;
    }
    done_radius_m(p, voxel_m, steepest_slope(p, ends), done) - 2.0 * jump_margin_m(voxel_m)
}

/// Voxels a side around the start [`done_radius_m`] looks (3.2 m at 0.2 m).
pub const DONE_SEARCH_VOXELS: i32 = 16;

/// The steepest slope (|dz| over horizontal distance) of the finite segments `origin → end`:
/// infinite if one is vertical, 0 for none.
///
/// The largest `dz² / rho²`, compared cross-multiplied in f64 (no division per segment, and
/// no overflow: the squares of f32 components and their products stay far inside f64's
/// range); a segment of no length (0 / 0) never wins. Only the last division rounds, by half
/// an f32 ulp, within the slack [`done_radius_m`] allows.
pub fn steepest_slope(origin: Vec3, ends: &[Vec3]) -> f32 {
    let (mut dz2, mut rho2) = (0.0f64, 1.0f64);
    for &e in ends {
        let d = (e - origin).as_dvec3();
        if !d.is_finite() {
            continue;
        }
        let (z2, r2) = (d.z * d.z, d.x * d.x + d.y * d.y);
        if z2 * rho2 > dz2 * r2 {
            (dz2, rho2) = (z2, r2);
        }
    }
    (dz2 / rho2).sqrt() as f32
}

/// How far [m] from `p` the walks from `p` of segments no steeper than `slope` (see
/// [`steepest_slope`]) go through voxels that are all `done`: every voxel (on `voxel_m`
/// voxels) whose nearest point is closer than this to `p` and that comes within
/// [`jump_margin_m`] of such a segment is done. A walk can then jump to parameter
/// `(radius - 2 margin) / length` ([`Dda::advance_to`]) past voxels that are all done.
///
/// It looks [`DONE_SEARCH_VOXELS`] voxels around `p` (no more than that far), within the
/// height band such segments reach in each column.
pub fn done_radius_m(
    p: Vec3,
    voxel_m: f32,
    slope: f32,
    mut done: impl FnMut(IVec3) -> bool,
) -> f32 {
    let h = voxel_m;
    // Far from the lattice's origin a coordinate's own rounding outgrows the margin (8 mm
    // at 1e5 m): no jump there (nor from a non-finite p). Worlds are a few hundred metres
    // across.
    let pv = p / h;
    if !(pv.abs().max_element() <= JUMP_MAX_VOXELS) {
        return 0.0;
    }
    let c = floor_to_voxel(pv);
    let n = DONE_SEARCH_VOXELS;
    let mut nearest2 = (n as f32 * h).powi(2);
    // A point within the margin of the cone |dz| <= slope * rho has |dz| <= slope * rho +
    // (slope + 1) * margin; a little more for the rounding of this test.
    let slope = slope * (1.0 + 1e-4);
    let reach = (slope + 1.0) * jump_margin_m(h) * 1.01;
    let layer = |z: f32| (z / h).floor() - c.z as f32;
    for dy in -n..=n {
        for dx in -n..=n {
            // The column's voxels, relative to p: their farthest horizontal point, and the
            // height band a segment can come within the margin of there (infinite for a
            // vertical one: the whole column).
            let lo = (c + IVec3::new(dx, dy, 0)).as_vec3() * h - p;
            let far_x = lo.x.abs().max((lo.x + h).abs());
            let far_y = lo.y.abs().max((lo.y + h).abs());
            let band = slope * (far_x * far_x + far_y * far_y).sqrt() + reach;
            let z0 = layer(p.z - band).max(-n as f32) as i32;
            let z1 = layer(p.z + band).min(n as f32) as i32;
            for dz in z0..=z1 {
                let v = c + IVec3::new(dx, dy, dz);
                if done(v) {
                    continue;
                }
                let lo = v.as_vec3() * h;
                let gap = (lo - p).max(p - (lo + Vec3::splat(h))).max(Vec3::ZERO);
                nearest2 = nearest2.min(gap.length_squared());
            }
        }
    }
    nearest2.sqrt()
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;
    use std::collections::HashSet;

    fn walk(a: Vec3, b: Vec3, s: f32) -> Vec<IVec3> {
        let mut out = Vec::new();
        dda(a, b, s, |v| {
            out.push(v);
            true
        });
        out
    }

    fn in_grown_voxel(p: Vec3, v: IVec3, s: f32, eps: f32) -> bool {
        let lo = v.as_vec3() * s - Vec3::splat(eps);
        let hi = (v + IVec3::ONE).as_vec3() * s + Vec3::splat(eps);
        p.cmpge(lo).all() && p.cmple(hi).all()
    }

    #[test]
    fn the_inline_floor_is_floor_for_every_kind_of_float() {
        let mut state = 0x2545_f491_4f6c_dd1du64;
        let specials = [
            0.0f32,
            -0.0,
            0.5,
            -0.5,
            1.0,
            -1.0,
            1e-30,
            -1e-30,
            8_388_607.5,
            -8_388_607.5,
            2.1e9,
            -2.1e9,
            2.2e9,
            -2.2e9,
            3e38,
            -3e38,
            f32::MAX,
            f32::MIN,
            f32::INFINITY,
            f32::NEG_INFINITY,
            f32::NAN,
            f32::MIN_POSITIVE,
            -f32::MIN_POSITIVE,
        ];
        let random = (0..200_000).map(|_| {
            state ^= state << 13;
            state ^= state >> 7;
            state ^= state << 17;
            f32::from_bits(state as u32)
        });
        for x in specials.into_iter().chain(random) {
            assert_eq!(floor_i32(x), x.floor() as i32, "{x:e}");
        }
        let p = Vec3::new(-0.3, 7.9, -1e9);
        assert_eq!(floor_to_voxel(p), p.floor().as_ivec3());
    }

    #[test]
    fn a_single_voxel_segment_visits_one_voxel() {
        assert_eq!(
            walk(Vec3::splat(0.05), Vec3::splat(0.15), 0.2),
            vec![IVec3::ZERO]
        );
    }

    #[test]
    fn an_axis_aligned_segment_visits_its_row() {
        let got = walk(Vec3::new(-0.3, 0.1, 0.1), Vec3::new(0.5, 0.1, 0.1), 0.2);
        let want: Vec<IVec3> = (-2..=2).map(|x| IVec3::new(x, 0, 0)).collect();
        assert_eq!(got, want);
        let back = walk(Vec3::new(0.5, 0.1, 0.1), Vec3::new(-0.3, 0.1, 0.1), 0.2);
        assert_eq!(back, want.into_iter().rev().collect::<Vec<_>>());
    }

    #[test]
    fn an_exact_diagonal_steps_x_then_y() {
        let got = walk(Vec3::new(0.5, 0.5, 0.5), Vec3::new(1.5, 1.5, 0.5), 1.0);
        assert_eq!(got, vec![IVec3::ZERO, IVec3::X, IVec3::new(1, 1, 0)]);
    }

    #[test]
    fn early_stop_and_non_finite_ends() {
        let mut n = 0;
        dda(Vec3::ZERO, Vec3::new(10.0, 0.0, 0.0), 1.0, |_| {
            n += 1;
            n < 3
        });
        assert_eq!(n, 3);
        assert!(walk(Vec3::ZERO, Vec3::new(f32::NAN, 0.0, 0.0), 1.0).is_empty());
        assert!(walk(Vec3::splat(f32::INFINITY), Vec3::ZERO, 1.0).is_empty());
    }

    #[test]
    fn tiny_crossings_still_end_at_the_end_voxel() {
        // Both ends straddle faces by less than a float step in voxel units.
        let a = Vec3::new(-1e-30, 0.2 - 1e-7, 5.0);
        let b = Vec3::new(1e-30, 0.2 + 1e-7, -5.0);
        let got = walk(a, b, 0.2);
        assert_eq!(got.first().copied(), Some((a / 0.2).floor().as_ivec3()));
        assert_eq!(got.last().copied(), Some((b / 0.2).floor().as_ivec3()));
        let dda = Dda::new(a, b, 0.2);
        assert_eq!(dda.len_left() as usize, got.len());
    }

    fn pt() -> impl Strategy<Value = Vec3> {
        (-3.0..3.0f32, -3.0..3.0f32, -3.0..3.0f32).prop_map(|(x, y, z)| Vec3::new(x, y, z))
    }

    fn state(w: &Dda) -> ([i32; 3], [u32; 3], [u32; 3], u64, bool) {
        (
            w.v,
            w.t_max.map(f32::to_bits),
            w.remaining,
            w.left,
            w.first_pending,
        )
    }

    /// A point within 3 m: anywhere, or on a 0.1 m lattice (ends on faces, edges and corners,
    /// and exact diagonals, where the walk breaks ties).
    fn near() -> impl Strategy<Value = Vec3> {
        prop_oneof![
            pt(),
            (-30i32..30, -30i32..30, -30i32..30)
                .prop_map(|(x, y, z)| Vec3::new(x as f32, y as f32, z as f32) * 0.1),
        ]
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(5000))]
        #[test]
        fn advancing_to_a_parameter_is_stepping_to_it(
            a in near(),
            b in prop_oneof![near(), (-1e5f32..1e5, -1e5f32..1e5, -1e3f32..1e3).prop_map(|(x, y, z)| Vec3::new(x, y, z))],
            s in prop_oneof![Just(0.2f32), Just(0.1f32), 0.05..1.0f32],
            pre in 0usize..20,
            t in prop_oneof![-0.1f32..1.2, Just(0.0f32), Just(1.0f32), Just(f32::NAN), Just(f32::INFINITY), 0.0f32..0.05],
        ) {
            let mut walk = Dda::new(a, b, s);
            for _ in 0..pre {
                walk.step();
            }
            // The reference: step while the next move's crossing is below t.
            let mut reference = walk.clone();
            let mut moves = 0u64;
            while reference.left > 0 && reference.t_max.iter().any(|&c| c < t) {
                reference.step();
                moves += 1;
            }
            if moves > 0 {
                reference.first_pending = true;
            }
            prop_assert_eq!(walk.advance_to(t), moves);
            prop_assert_eq!(state(&walk), state(&reference));
            // And the voxel reached holds the segment's point at t (within rounding), unless
            // the walk was already past it.
            if (0.0..=1.0).contains(&t) && pre == 0 && (b - a).length() < 10.0 {
                let p = a.lerp(b, t);
                prop_assert!(in_grown_voxel(p, walk.voxel(), s, 1e-3 * s), "{:?} not in {:?}", p, walk.voxel());
            }
            // The iterator goes on from the voxel reached.
            if moves > 0 {
                prop_assert_eq!(walk.next(), Some(reference.voxel()));
            }
        }
    }

    /// A done predicate for the jump's law: every voxel done but `holes` (offsets from
    /// `c`) and, when `plane` is given, the voxels whose centre lies beyond it (`n . (v - c)
    /// > d`, offsets in voxels): irregular regions, as a real map's unknown pockets are.
    fn done_but(
        c: IVec3,
        holes: &HashSet<IVec3>,
        plane: Option<(Vec3, f32)>,
    ) -> impl Fn(IVec3) -> bool + '_ {
        move |v| {
            let o = v - c;
            !holes.contains(&o) && plane.is_none_or(|(n, d)| n.dot(o.as_vec3() + 0.5) <= d)
        }
    }

    /// Offsets of not-done voxels: anywhere in the search cube, or in the fan's few layers.
    fn holes() -> impl Strategy<Value = HashSet<IVec3>> {
        let n = DONE_SEARCH_VOXELS;
        let anywhere = (-n..=n, -n..=n, -n..=n).prop_map(|(x, y, z)| IVec3::new(x, y, z));
        let flat = (-n..=n, -n..=n, -3..=3).prop_map(|(x, y, z)| IVec3::new(x, y, z));
        proptest::collection::hash_set(prop_oneof![anywhere, flat], 0..40)
    }

    /// Ray directions no steeper than `slope` (the steepest among them exactly that steep;
    /// vertical when it is infinite), lengths from a millimetre to 25 m.
    fn rays(slope: f32) -> impl Strategy<Value = Vec<Vec3>> {
        let ray = (
            0.0..std::f32::consts::TAU,
            -1.0..1.0f32,
            prop_oneof![0.001..0.5f32, 0.5..25.0f32],
        );
        proptest::collection::vec(ray, 1..24).prop_map(move |rs| {
            let mut out: Vec<Vec3> = rs
                .iter()
                .map(|&(az, u, len)| {
                    let z = if slope.is_finite() {
                        u * slope
                    } else {
                        u * 1e3
                    };
                    Vec3::new(az.cos(), az.sin(), z).normalize() * len
                })
                .collect();
            let (az, _, len) = rs[0];
            out[0] = if slope.is_finite() {
                Vec3::new(az.cos(), az.sin(), slope).normalize() * len
            } else {
                Vec3::new(0.0, 0.0, -len)
            };
            out
        })
    }

    proptest! {
        /// The cross-multiplied steepest slope is the largest ratio of the segments, as the
        /// plain division per segment finds it (vertical, zero-length and far segments
        /// included).
        #[test]
        fn the_steepest_slope_is_the_largest_ratio(
            origin in pt(),
            ends in proptest::collection::vec(prop_oneof![
                pt(),
                (-3.0..3.0f32).prop_map(|z| Vec3::new(0.0, 0.0, z)),
                Just(Vec3::ZERO),
                (-1.0..1.0f32, -1.0..1.0f32, -1.0..1.0f32).prop_map(|(x, y, z)| Vec3::new(x, y, z) * 3e19),
            ], 0..40),
            vertical in any::<bool>(),
        ) {
            // Ends relative to the origin for the special ones (straight up, the origin itself).
            let ends: Vec<Vec3> = ends
                .iter()
                .map(|&e| if vertical && e.x == 0.0 { origin + e } else { e })
                .collect();
            let plain = ends
                .iter()
                .map(|&e| (e - origin).as_dvec3())
                .filter(|d| d.is_finite())
                .map(|d| d.z * d.z / (d.x * d.x + d.y * d.y))
                .filter(|s| !s.is_nan())
                .fold(0.0f64, f64::max)
                .sqrt() as f32;
            let got = steepest_slope(origin, &ends);
            prop_assert!(got == plain || (got - plain).abs() <= 1e-6 * plain, "{} against {}", got, plain);
        }
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(3000))]
        /// The jump's law, end to end: with the stretch [`jump_start_m`] gives, every voxel a
        /// ray's walk visits before the voxel [`Dda::advance_m`] lands on is done, for done
        /// regions of any shape, rays of any slope up to vertical, and starts out to
        /// [`JUMP_MAX_VOXELS`] from the lattice's origin.
        #[test]
        fn a_jump_passes_only_done_voxels(
            s in prop_oneof![Just(0.2f32), Just(0.1f32), 0.05..0.5f32],
            at in prop_oneof![
                (-3.0..3.0f32, -3.0..3.0f32, -3.0..3.0f32),
                (-1.0..1.0f32, -1.0..1.0f32, -1.0..1.0f32).prop_map(|(x, y, z)| (x * 0.999e5, y * 0.999e5, z * 0.999e5)),
                (-30i32..30, -30i32..30, -30i32..30).prop_map(|(x, y, z)| (x as f32 * 0.1, y as f32 * 0.1, z as f32 * 0.1)),
            ],
            on_lattice in any::<bool>(),
            far in any::<bool>(),
            holes in holes(),
            plane in proptest::option::of(((-1.0..1.0f32, -1.0..1.0f32, -1.0..1.0f32), 0.0..12.0f32)),
            dirs in prop_oneof![Just(0.0f32), 0.01..0.3f32, 0.3..3.0f32, Just(f32::INFINITY)]
                .prop_flat_map(rays),
        ) {
            // `far`: `at` is in voxels (to 10^5 from the origin), else in metres.
            let p = if far { Vec3::from(at) * s } else { Vec3::from(at) };
            let c = floor_to_voxel(p / s);
            let plane = plane
                .map(|((x, y, z), d)| (Vec3::new(x, y, z), d))
                .filter(|(n, _)| n.length() > 0.1)
                .map(|(n, d)| (n.normalize(), d));
            let done = done_but(c, &holes, plane);
            // `on_lattice`: the rays end on a 0.05 m lattice from the start (with a start on
            // one too, through faces, edges and corners, where the walk breaks ties).
            let dirs: Vec<Vec3> = if on_lattice {
                dirs.iter().map(|d| (*d * 20.0).round() * 0.05).collect()
            } else {
                dirs
            };
            let ends: Vec<Vec3> = dirs.iter().map(|&d| p + d).cycle().take(JUMP_MIN_POINTS).collect();
            let skip_m = jump_start_m(p, &ends, s, &done);
            prop_assert!(skip_m <= DONE_SEARCH_VOXELS as f32 * s);
            for &e in &ends[..dirs.len()] {
                let mut walk = Dda::new(p, e, s);
                let mut reference = walk.clone();
                let moves = walk.advance_m(skip_m, p.distance(e));
                // The voxels jumped: the first, and every one entered before the landing.
                let mut jumped = vec![reference.voxel()];
                for _ in 1..moves {
                    reference.step();
                    jumped.push(reference.voxel());
                }
                if moves > 0 {
                    for v in jumped {
                        prop_assert!(done(v), "jumped {:?} (offset {:?}), not done: {} m of {:?} -> {:?}", v, v - c, skip_m, p, e);
                    }
                }
            }
        }
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(500))]
        #[test]
        fn dda_matches_a_dense_reference(
            a in pt(),
            b in pt(),
            s in prop_oneof![Just(0.2f32), 0.05..1.0f32],
        ) {
            let got = walk(a, b, s);
            let voxel_of = |p: Vec3| (p / s).floor().as_ivec3();
            prop_assert_eq!(got.first().copied(), Some(voxel_of(a)));
            prop_assert_eq!(got.last().copied(), Some(voxel_of(b)));
            prop_assert_eq!(got.len() as i32, (voxel_of(b) - voxel_of(a)).abs().element_sum() + 1);
            for w in got.windows(2) {
                prop_assert_eq!((w[1] - w[0]).abs().element_sum(), 1, "not face-connected: {:?}", w);
            }
            let set: HashSet<IVec3> = got.iter().copied().collect();
            prop_assert_eq!(set.len(), got.len(), "a voxel visited twice");
            // Rounding: a thousandth of a voxel.
            let eps = 1e-3 * s;
            for &v in &got {
                prop_assert!(segment_touches(a, b, v, s, eps), "{:?} is off the segment", v);
            }
            // The walk as moves replays the iterator, voxel for voxel.
            let mut moves = Dda::new(a, b, s);
            let signs = moves.step_signs();
            let mut replayed = vec![moves.voxel()];
            while let Some(k) = moves.step() {
                let mut v = *replayed.last().unwrap_or(&IVec3::ZERO);
                v[k] += signs[k];
                replayed.push(v);
            }
            prop_assert_eq!(&replayed, &got);
            // Dense samples: each lies in a visited voxel, or (a corner or edge the walk went
            // round the other way) within rounding of one.
            let n = 4000;
            for i in 0..=n {
                let p = a.lerp(b, i as f32 / n as f32);
                let v = voxel_of(p);
                prop_assert!(
                    set.contains(&v) || got.iter().any(|&w| in_grown_voxel(p, w, s, eps)),
                    "sample {:?} in voxel {:?} was not visited", p, v
                );
            }
        }
    }
}
