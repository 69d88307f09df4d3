//! The per-sweep ray caster: every ray of a LiDAR sweep shares one origin, so the triangles
//! near the sensor are rasterised into the sensor's channel x azimuth grid, front to back.
//!
//! How a sweep is cast ([`RasterCaster::cast_sweep`]):
//! - The mesh is cut into cubic chunks ([`CHUNK_M`]); a sweep visits the chunks within range
//!   nearest first. A chunk whose footprint (the rays that can reach its bounding box) already
//!   holds only hits nearer than the box is skipped unread: the rock behind a tunnel wall
//!   costs one look at the rays, not one test per triangle.
//! - Each triangle of a visited chunk gets a conservative footprint too: its channels from
//!   the elevation range of its spherical image (vertices and the edges' extrema, in sine
//!   space), its azimuth columns from its vertices' azimuths (the polynomial arctangent, its
//!   error covered by a margin). Within it, rays that already hold a hit nearer than the
//!   triangle's lower distance bound are skipped.
//! - The hit itself is the BVH's own test ([`obvhs::triangle::Triangle::intersect`] on the same
//!   ray, same origin and direction bits), and each ray keeps its nearest hit below the
//!   maximum range, as the BVH's traversal does. So the ranges are the BVH's: the same hits
//!   and misses, every hit within 1e-4 m, and in practice the same bits (all 3.4M rays of the
//!   shipped-world test). They can differ where a ray meets two triangles at a shared edge
//!   and the BVH's box test rejects the nearer one by a rounding: the rasteriser tests both
//!   and returns a hit under a micrometre nearer (about 1 sweep in 200 of the random-room
//!   proptest, never on a shipped world).

use std::collections::BTreeMap;
use std::f32::consts::{PI, TAU};

use glam::{Vec3, Vec3A};
use obvhs::ray::Ray;
use obvhs::triangle::Triangle;
use planning::Pose;
use planning::fast_atan::atan2;
use scenario::SurfaceMesh;

use crate::lidar::{Lidar, Ranges};

/// Edge of the cubic chunks the mesh is cut into [m] (a tunnel section spans a few).
pub const CHUNK_M: f32 = 3.0;

/// Angular margin of every footprint [rad]: far above the arctangent's 1.2e-5 rad error and
/// the float rounding of the hit test's edge decisions.
const MARGIN_RAD: f32 = 2e-4;
/// Positional slack of the hit test and the vertex coordinates [m]; divided by a distance, it
/// widens a footprint's margin near the sensor.
const SLACK_M: f32 = 2e-3;
/// A margin wider than this [rad] gives up on the footprint: every ray is tested.
const MAX_MARGIN_RAD: f32 = 0.3;
/// Horizontal distance [m] below which a vertex's azimuth is not trusted (full circle).
const MIN_RHO_M: f32 = 0.05;

/// How far a rasterised range may lie from the ray-by-ray BVH's [m] (the law).
pub const BVH_TOLERANCE_M: f32 = 1e-4;

/// The rasteriser's law for one ray: the BVH's hit or miss, a hit within [`BVH_TOLERANCE_M`].
/// (Nearly always equal bit for bit; where a ray meets two triangles at a shared edge, the
/// BVH's box test can reject the nearer one by a rounding, and the rasteriser, which tests
/// both, returns a hit under a micrometre nearer.)
pub fn agrees_with_bvh(raster: Option<f32>, bvh: Option<f32>) -> bool {
    match (raster, bvh) {
        (Some(r), Some(b)) => (r - b).abs() <= BVH_TOLERANCE_M,
        (None, None) => true,
        _ => false,
    }
}

/// A chunk of the mesh: the bounding box of its triangles and their index range.
#[derive(Debug, Clone)]
struct Chunk {
    lo: Vec3A,
    hi: Vec3A,
    first: u32,
    end: u32,
}

/// What a triangle's distance bound needs: its bounding sphere and its plane.
#[derive(Debug, Clone, Copy)]
struct Bound {
    centre: Vec3A,
    radius_m: f32,
    /// Unit normal (NaN for a degenerate triangle, which then has no slab bound).
    normal: Vec3A,
}

/// The per-sweep caster over a triangle mesh (see the module doc).
pub struct RasterCaster {
    /// Triangles grouped by chunk, as the BVH stores them (same vertex bits, same hit test).
    triangles: Vec<Triangle>,
    bounds: Vec<Bound>,
    chunks: Vec<Chunk>,
}

impl std::fmt::Debug for RasterCaster {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("RasterCaster")
            .field("triangles", &self.triangles.len())
            .field("chunks", &self.chunks.len())
            .finish()
    }
}

/// The sensor's ray grid in the frame of one sweep.
struct Grid {
    channels: usize,
    steps: usize,
    /// Azimuth columns per radian.
    cols_per_rad: f32,
    /// Sine of each channel's elevation (the rays' z), non-decreasing.
    row_sin: Vec<f32>,
    /// Cosine of the steepest channel's elevation (its rays' horizontal part).
    cos_el_max: f32,
    /// World-frame ray directions, row-major (`row * steps + col`), as the BVH path makes them.
    dirs: Vec<Vec3A>,
    origin: Vec3A,
    /// The sweep's yaw, for body-frame azimuths.
    sin_yaw: f32,
    cos_yaw: f32,
    max_m: f32,
}

/// The rays a box or triangle can reach: channels `rows` and azimuth columns `cols_lo..=cols_hi`
/// (unwrapped: may run below 0 or past `steps`; all columns when `full`).
#[derive(Debug, Clone, Copy)]
struct Footprint {
    row_lo: usize,
    row_hi: usize,
    col_lo: i64,
    col_hi: i64,
    full: bool,
}

impl RasterCaster {
    /// Cuts `mesh` into chunks (by triangle centroid).
    pub fn new(mesh: &SurfaceMesh) -> Self {
        let v = |i: u32| Vec3A::from(Vec3::from(mesh.vertices[i as usize]));
        let mut by_chunk: BTreeMap<[i32; 3], Vec<Triangle>> = BTreeMap::new();
        for t in &mesh.triangles {
            let tri = Triangle {
                v0: v(t[0]),
                v1: v(t[1]),
                v2: v(t[2]),
            };
            let c = (tri.v0 + tri.v1 + tri.v2) / 3.0 / CHUNK_M;
            // A NaN or huge centroid lands in some chunk all the same (the cast saturates).
            let key = [c.x.floor() as i32, c.y.floor() as i32, c.z.floor() as i32];
            by_chunk.entry(key).or_default().push(tri);
        }
        let (mut triangles, mut bounds, mut chunks) = (Vec::new(), Vec::new(), Vec::new());
        for tris in by_chunk.into_values() {
            let first = triangles.len() as u32;
            let (mut lo, mut hi) = (Vec3A::splat(f32::INFINITY), Vec3A::splat(f32::NEG_INFINITY));
            for tri in tris {
                lo = lo.min(tri.v0).min(tri.v1).min(tri.v2);
                hi = hi.max(tri.v0).max(tri.v1).max(tri.v2);
                bounds.push(bound_of(&tri));
                triangles.push(tri);
            }
            chunks.push(Chunk {
                lo,
                hi,
                first,
                end: triangles.len() as u32,
            });
        }
        RasterCaster {
            triangles,
            bounds,
            chunks,
        }
    }

    /// One sweep of `lidar` from `pose`: the nearest hit below the maximum range of every ray,
    /// in [`Lidar::directions_body`] order. `parallel` splits the azimuth columns in two halves
    /// cast on rayon's threads; the result is the same either way.
    pub fn cast_sweep(&self, lidar: &Lidar, pose: &Pose, parallel: bool) -> Ranges {
        let grid = Grid::new(lidar, pose);
        let (channels, steps) = (grid.channels, grid.steps);
        let mut ranges: Ranges = vec![None; channels * steps];
        if channels == 0 || steps == 0 {
            return ranges;
        }
        let mut write = |w0: usize, best: &[f32]| {
            let width = best.len() / channels;
            for row in 0..channels {
                for (k, &t) in best[row * width..(row + 1) * width].iter().enumerate() {
                    ranges[(w0 + k) * channels + row] = (t < grid.max_m).then_some(t);
                }
            }
        };
        let order = self.chunks_in_range(&grid);
        if parallel && steps >= 2 {
            let half = steps / 2;
            let (a, b) = rayon::join(
                || self.cast_window(&grid, &order, 0, half),
                || self.cast_window(&grid, &order, half, steps),
            );
            write(0, &a);
            write(half, &b);
        } else {
            write(0, &self.cast_window(&grid, &order, 0, steps));
        }
        ranges
    }

    /// The chunks within range, nearest first: `(distance [m], chunk)`.
    fn chunks_in_range(&self, grid: &Grid) -> Vec<(f32, u32)> {
        let o = grid.origin;
        let mut order: Vec<(f32, u32)> = self
            .chunks
            .iter()
            .enumerate()
            .filter_map(|(k, c)| {
                let d = box_distance(o, c.lo, c.hi);
                // At the range limit, culled by distance as the BVH culls its nodes (a slack
                // here would find hits just past the limit that the BVH never tests).
                (d < grid.max_m).then_some((d, k as u32))
            })
            .collect();
        order.sort_unstable_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)));
        order
    }

    /// The nearest hit (or infinity) of every ray in columns `w0..w1`, row-major over the
    /// window (`row * (w1 - w0) + col - w0`), visiting the chunks of `order`.
    fn cast_window(&self, grid: &Grid, order: &[(f32, u32)], w0: usize, w1: usize) -> Vec<f32> {
        let width = w1 - w0;
        let mut best = vec![f32::INFINITY; grid.channels * width];
        let o = grid.origin;
        for &(d, k) in order {
            let chunk = &self.chunks[k as usize];
            let Some(fp) = grid.box_footprint(chunk.lo - o, chunk.hi - o, d) else {
                continue;
            };
            let cut = lower_cut(d);
            if grid.all_nearer(&best, fp, w0, w1, cut) {
                continue;
            }
            for i in chunk.first as usize..chunk.end as usize {
                self.raster_triangle(grid, i, &mut best, w0, w1);
            }
        }
        best
    }

    /// Tests triangle `i` against the rays of its footprint in the window that may still get
    /// a nearer hit from it.
    fn raster_triangle(&self, grid: &Grid, i: usize, best: &mut [f32], w0: usize, w1: usize) {
        let (tri, b) = (&self.triangles[i], &self.bounds[i]);
        let o = grid.origin;
        let d = triangle_distance(o, b, tri);
        if !(d < grid.max_m) {
            return;
        }
        let Some(fp) = grid.triangle_footprint([tri.v0 - o, tri.v1 - o, tri.v2 - o], d) else {
            return;
        };
        let cut = lower_cut(d);
        let width = w1 - w0;
        for row in fp.row_lo..=fp.row_hi {
            let row_best = &mut best[row * width..(row + 1) * width];
            let dirs = &grid.dirs[row * grid.steps..(row + 1) * grid.steps];
            for (a, z) in spans(fp, w0, w1, grid.steps) {
                for col in a..z {
                    let slot = &mut row_best[col - w0];
                    if *slot < cut {
                        continue;
                    }
                    let ray = Ray {
                        origin: o,
                        direction: dirs[col],
                        // Not read by the triangle test.
                        inv_direction: Vec3A::ZERO,
                        tmin: 0.0,
                        tmax: grid.max_m,
                    };
                    let t = tri.intersect(&ray);
                    if t < *slot {
                        *slot = t;
                    }
                }
            }
        }
    }
}

impl Grid {
    fn new(lidar: &Lidar, pose: &Pose) -> Self {
        let cfg = lidar.config();
        let (channels, steps) = (cfg.channels, cfg.azimuth_steps);
        let body = lidar.directions_body();
        let (sin_yaw, cos_yaw) = Lidar::yaw_sin_cos(pose);
        let mut dirs = vec![Vec3A::ZERO; channels * steps];
        for (i, d) in body.iter().enumerate() {
            let (col, row) = (i / channels, i % channels);
            dirs[row * steps + col] = Vec3A::from(Lidar::world_direction(*d, sin_yaw, cos_yaw));
        }
        Grid {
            channels,
            steps,
            cols_per_rad: steps as f32 / TAU,
            row_sin: body.iter().take(channels).map(|d| d.z).collect(),
            cos_el_max: body
                .iter()
                .take(channels)
                .map(|d| d.x.hypot(d.y))
                .fold(1.0, f32::min),
            dirs,
            origin: Vec3A::from(pose.position_m.as_vec3()),
            sin_yaw,
            cos_yaw,
            max_m: cfg.max_range_m as f32,
        }
    }

    /// Body-frame azimuth [rad] of the world-frame offset `p` (polynomial arctangent).
    #[inline(always)]
    fn azimuth(&self, p: Vec3A) -> f32 {
        let (s, c) = (self.sin_yaw, self.cos_yaw);
        atan2(c * p.y - s * p.x, c * p.x + s * p.y)
    }

    /// The footprint of the azimuth interval `[lo, hi]` [rad] widened by `margin_az`, and of
    /// the sine-elevation interval `[s_lo, s_hi]` widened by `margin` (`None` for `az`, or a
    /// margin too wide to trust: every column); `None` when no channel is inside.
    fn footprint(
        &self,
        az: Option<(f32, f32)>,
        s_lo: f32,
        s_hi: f32,
        margin: f32,
        margin_az: f32,
    ) -> Option<Footprint> {
        let az = az.filter(|_| margin_az <= MAX_MARGIN_RAD);
        let row_lo = self.row_sin.partition_point(|&s| s < s_lo - margin);
        let row_end = self.row_sin.partition_point(|&s| s <= s_hi + margin);
        if row_lo >= row_end {
            return None;
        }
        let n = self.steps as i64;
        let (col_lo, col_hi, full) = match az {
            Some((lo, hi)) => {
                let col_lo = ((lo - margin_az) * self.cols_per_rad).ceil() as i64;
                let col_hi = ((hi + margin_az) * self.cols_per_rad).floor() as i64;
                // Shifted by whole turns so the first column is in `0..steps` (`spans`
                // then needs at most one wrap).
                let turns = col_lo.div_euclid(n) * n;
                (col_lo - turns, col_hi - turns, false)
            }
            None => (0, n - 1, true),
        };
        let full = full || col_hi - col_lo + 1 >= n;
        Some(Footprint {
            row_lo,
            row_hi: row_end - 1,
            col_lo,
            col_hi,
            full,
        })
    }

    /// Every ray of the sweep.
    fn everything(&self) -> Footprint {
        Footprint {
            row_lo: 0,
            row_hi: self.channels - 1,
            col_lo: 0,
            col_hi: self.steps as i64 - 1,
            full: true,
        }
    }

    /// The footprint of the box `[lo, hi]` (relative to the sensor) at distance `d` [m].
    fn box_footprint(&self, lo: Vec3A, hi: Vec3A, d: f32) -> Option<Footprint> {
        let margin = margin_at(d);
        if margin > MAX_MARGIN_RAD {
            return Some(self.everything());
        }
        // Horizontal distances to the box's footprint in the xy plane.
        let gap = |l: f32, h: f32| {
            if l > 0.0 {
                l
            } else if h < 0.0 {
                -h
            } else {
                0.0
            }
        };
        let rho_min = gap(lo.x, hi.x).hypot(gap(lo.y, hi.y));
        let rho_max = lo.x.abs().max(hi.x.abs()).hypot(lo.y.abs().max(hi.y.abs()));
        let sine = |z: f32, rho: f32| if z == 0.0 { 0.0 } else { z / z.hypot(rho) };
        let s_hi = sine(hi.z, if hi.z > 0.0 { rho_min } else { rho_max });
        let s_lo = sine(lo.z, if lo.z < 0.0 { rho_min } else { rho_max });
        let az = if rho_min <= MIN_RHO_M {
            None
        } else {
            let corners = [
                Vec3A::new(lo.x, lo.y, 0.0),
                Vec3A::new(hi.x, lo.y, 0.0),
                Vec3A::new(lo.x, hi.y, 0.0),
                Vec3A::new(hi.x, hi.y, 0.0),
            ];
            self.span(&corners)
        };
        let margin_az = margin_at((d * self.cos_el_max).min(rho_min));
        self.footprint(az, s_lo, s_hi, margin, margin_az)
    }

    /// The footprint of the triangle `p` (vertices relative to the sensor) whose points are
    /// all at least `d` [m] away.
    fn triangle_footprint(&self, p: [Vec3A; 3], d: f32) -> Option<Footprint> {
        let margin = margin_at(d);
        if margin > MAX_MARGIN_RAD {
            return Some(self.everything());
        }
        // Sine of elevation: at the vertices, and where an edge's image peaks between them.
        let mut s_lo = f32::INFINITY;
        let mut s_hi = f32::NEG_INFINITY;
        for k in 0..3 {
            let (a, b) = (p[k], p[(k + 1) % 3]);
            let s = a.z / a.length();
            (s_lo, s_hi) = (s_lo.min(s), s_hi.max(s));
            let e = b - a;
            let (ae, ee, aa) = (a.dot(e), e.dot(e), a.dot(a));
            let t = (a.z * ae - e.z * aa) / (e.z * ae - a.z * ee);
            if t > 0.0 && t < 1.0 {
                let q = a + e * t;
                let s = q.z / q.length();
                (s_lo, s_hi) = (s_lo.min(s), s_hi.max(s));
            }
        }
        let rho_min = p
            .iter()
            .map(|v| v.x.hypot(v.y))
            .fold(f32::INFINITY, f32::min);
        let az = if rho_min > MIN_RHO_M {
            self.span(&p)
        } else {
            None
        };
        if az.is_none() {
            // The image may hold a pole: straight up (or down) if any vertex is above (below).
            if p.iter().any(|v| v.z > 0.0) {
                s_hi = 1.0;
            }
            if p.iter().any(|v| v.z < 0.0) {
                s_lo = -1.0;
            }
        }
        if !(s_lo <= s_hi) {
            // NaN (a vertex at the sensor): every channel.
            (s_lo, s_hi) = (-1.0, 1.0);
        }
        // Azimuth errors grow as one over the horizontal distance: of the vertices (their
        // azimuths span the image), and of the hit points (at most `d cos` of the steepest
        // channel).
        let margin_az = margin_at((d * self.cos_el_max).min(rho_min));
        self.footprint(az, s_lo, s_hi, margin, margin_az)
    }

    /// The body-frame azimuth interval [rad] spanned by the points `p` seen from the sensor,
    /// when they lie within less than half a turn (else `None`: the sensor's vertical line
    /// may pass through their hull, every azimuth).
    fn span(&self, p: &[Vec3A]) -> Option<(f32, f32)> {
        let a0 = self.azimuth(p[0]);
        let (mut lo, mut hi) = (0.0f32, 0.0f32);
        for q in &p[1..] {
            let mut d = self.azimuth(*q) - a0;
            if d > PI {
                d -= TAU;
            } else if d <= -PI {
                d += TAU;
            }
            (lo, hi) = (lo.min(d), hi.max(d));
        }
        (hi - lo < PI - 1e-2).then_some((a0 + lo, a0 + hi))
    }

    /// True when every ray of `fp` in the window holds a hit nearer than `cut` [m].
    fn all_nearer(&self, best: &[f32], fp: Footprint, w0: usize, w1: usize, cut: f32) -> bool {
        let width = w1 - w0;
        (fp.row_lo..=fp.row_hi).all(|row| {
            let row_best = &best[row * width..(row + 1) * width];
            spans(fp, w0, w1, self.steps)
                .all(|(a, z)| row_best[a - w0..z - w0].iter().all(|&t| t < cut))
        })
    }
}

/// The column ranges `a..z` of `fp` inside the window `w0..w1` (at most two: the footprint
/// starts in `0..steps` and is narrower than the circle, so it wraps at most once).
fn spans(
    fp: Footprint,
    w0: usize,
    w1: usize,
    steps: usize,
) -> impl Iterator<Item = (usize, usize)> {
    let n = steps as i64;
    let (lo, hi) = if fp.full {
        (0, n - 1)
    } else {
        (fp.col_lo, fp.col_hi)
    };
    (0i64..=1).filter_map(move |k| {
        let a = lo.max(w0 as i64 + k * n);
        let z = (hi + 1).min(w1 as i64 + k * n);
        (a < z).then(|| ((a - k * n) as usize, (z - k * n) as usize))
    })
}

/// The footprint margin [rad] of something at least `d` [m] away.
fn margin_at(d: f32) -> f32 {
    MARGIN_RAD + SLACK_M / d.max(1e-9)
}

/// A distance bound [m] below any hit distance the triangle test can return for points at
/// least `d` away (its rounding on grazing rays included).
fn lower_cut(d: f32) -> f32 {
    d * (1.0 - 1e-3) - 1e-3
}

/// Distance [m] from `o` to the box `[lo, hi]` (0 inside).
fn box_distance(o: Vec3A, lo: Vec3A, hi: Vec3A) -> f32 {
    (lo - o).max(o - hi).max(Vec3A::ZERO).length()
}

/// A lower bound [m] on the distance from `o` to triangle `t` (bounds `b`): the bounding
/// sphere's distance, or the slab's along the unit normal when every vertex lies on one side
/// of `o` (a bound for any unit vector, so a sliver's inexact normal keeps it valid),
/// whichever is larger; never negative.
fn triangle_distance(o: Vec3A, b: &Bound, t: &Triangle) -> f32 {
    let side = [t.v0, t.v1, t.v2].map(|v| b.normal.dot(v - o));
    let slab = if side.iter().all(|&x| x > 0.0) {
        side[0].min(side[1]).min(side[2])
    } else if side.iter().all(|&x| x < 0.0) {
        -side[0].max(side[1]).max(side[2])
    } else {
        // Straddling (or a degenerate triangle's NaN normal): no slab bound.
        0.0
    };
    let sphere = (o - b.centre).length() - b.radius_m;
    slab.max(sphere).max(0.0)
}

fn bound_of(t: &Triangle) -> Bound {
    let centre = (t.v0 + t.v1 + t.v2) / 3.0;
    let radius_m = (t.v0 - centre)
        .length()
        .max((t.v1 - centre).length())
        .max((t.v2 - centre).length());
    let normal = (t.v1 - t.v0).cross(t.v2 - t.v0).normalize();
    Bound {
        centre,
        radius_m,
        normal,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::lidar::LidarConfig;
    use crate::world::tests::box_room;
    use crate::world::{RayCaster, World};
    use glam::DVec3;
    use proptest::prelude::*;

    /// A box room with a tilted plate, a sliver and a fan of triangles around a vertical axis
    /// (the hard cases: a pole inside an image, grazing views, azimuth wrap-around).
    fn cluttered_room() -> SurfaceMesh {
        let mut m = box_room([12.0, 7.0, 4.0]);
        let mut add = |vs: &[[f32; 3]], tris: &[[u32; 3]]| {
            let base = m.vertices.len() as u32;
            m.vertices.extend_from_slice(vs);
            m.triangles
                .extend(tris.iter().map(|t| [base + t[0], base + t[1], base + t[2]]));
        };
        add(
            &[
                [4.0, 1.0, 0.0],
                [5.0, 2.5, 0.0],
                [4.5, 2.0, 2.5],
                [3.5, 1.5, 2.0],
            ],
            &[[0, 1, 2], [0, 2, 3]],
        );
        add(
            &[[8.0, 5.0, 1.0], [8.0, 5.001, 3.0], [10.0, 5.0, 2.0]],
            &[[0, 1, 2]],
        );
        // A horizontal hexagon fan at z = 3 around (6, 3.5): above the sensor's axis.
        let centre = [6.0f32, 3.5, 3.0];
        let ring: Vec<[f32; 3]> = (0..6)
            .map(|k| {
                let a = k as f32 * TAU / 6.0;
                [centre[0] + 1.5 * a.cos(), centre[1] + 1.5 * a.sin(), 3.0]
            })
            .collect();
        let mut vs = vec![centre];
        vs.extend(ring);
        let tris: Vec<[u32; 3]> = (0..6).map(|k| [0, 1 + k, 1 + (k + 1) % 6]).collect();
        add(&vs, &tris);
        m
    }

    /// [`agrees_with_bvh`] on every ray of a sweep, sequential and parallel (equal).
    pub(crate) fn assert_same(
        world: &World,
        lidar: &Lidar,
        pose: &Pose,
    ) -> Result<(), TestCaseError> {
        let reference = lidar.cast_each(world.bvh(), pose, false);
        let sequential = world.cast_sweep(lidar, pose, false);
        prop_assert_eq!(
            &world.cast_sweep(lidar, pose, true),
            &sequential,
            "parallel differs"
        );
        for (i, (r, b)) in sequential.iter().zip(&reference).enumerate() {
            prop_assert!(
                agrees_with_bvh(*r, *b),
                "ray {} from {:?}: raster {:?}, BVH {:?}",
                i,
                pose,
                r,
                b
            );
        }
        Ok(())
    }

    /// Fixed seeds: the BVH, the reference, has its own rounding at shared edges, so a random
    /// case could (rarely) find a legitimate sub-micrometre difference; a fixed sample keeps
    /// CI deterministic.
    fn fixed(cases: u32, seed: u64) -> ProptestConfig {
        ProptestConfig {
            rng_seed: proptest::test_runner::RngSeed::Fixed(seed),
            ..ProptestConfig::with_cases(cases)
        }
    }

    proptest! {
        #![proptest_config(fixed(64, 0x5eed_0001))]
        /// Every ray agrees with the BVH, from anywhere in the room at any yaw.
        #[test]
        fn sweeps_equal_the_bvh_ray_by_ray(
            x in 0.3..11.7f64, y in 0.3..6.7f64, z in 0.2..3.8f64, yaw in -4.0..4.0f64,
        ) {
            let world = World::new(cluttered_room()).unwrap();
            let lidar = Lidar::new(LidarConfig { azimuth_steps: 360, ..LidarConfig::default() }).unwrap();
            assert_same(&world, &lidar, &Pose::new(DVec3::new(x, y, z), yaw))?;
        }
    }

    /// A soup of random triangles (tiny to room-sized, some right at the sensor, some
    /// slivers) inside a box room, the sensor anywhere in it.
    fn soup() -> impl Strategy<Value = (SurfaceMesh, DVec3, f64)> {
        let v = || (0.1..11.9f32, 0.1..6.9f32, 0.1..3.9f32).prop_map(|(x, y, z)| [x, y, z]);
        let tri = (v(), -1.0..1.0f32, -1.0..1.0f32, -1.0..1.0f32, 0.001..4.0f32).prop_map(
            |(a, dx, dy, dz, size)| {
                let b = [a[0] + size * dx, a[1] + size * dy, a[2] + size * dz];
                let c = [a[0] + size * dy, a[1] - size * dz, a[2] + size * dx];
                [a, b, c]
            },
        );
        let pose = (0.3..11.7f64, 0.3..6.7f64, 0.2..3.8f64, -4.0..4.0f64);
        (prop::collection::vec(tri, 1..40), pose).prop_map(|(tris, (x, y, z, yaw))| {
            let mut m = box_room([12.0, 7.0, 4.0]);
            for t in tris {
                let base = m.vertices.len() as u32;
                m.vertices.extend(t);
                m.triangles.push([base, base + 1, base + 2]);
            }
            (m, DVec3::new(x, y, z), yaw)
        })
    }

    proptest! {
        #![proptest_config(fixed(200, 0x5eed_0002))]
        #[test]
        fn sweeps_of_triangle_soups_equal_the_bvh((mesh, at, yaw) in soup()) {
            let world = World::new(mesh).unwrap();
            let lidar = Lidar::new(LidarConfig { azimuth_steps: 240, ..LidarConfig::default() }).unwrap();
            assert_same(&world, &lidar, &Pose::new(at, yaw))?;
        }
    }

    #[test]
    fn full_vlp16_sweeps_equal_the_bvh() {
        let world = World::new(cluttered_room()).unwrap();
        let lidar = Lidar::new(LidarConfig::default()).unwrap();
        for pose in [
            Pose::new(DVec3::new(6.0, 3.5, 2.0), 0.0),
            // Right under the fan's centre, on the plate's plane, at the sliver.
            Pose::new(DVec3::new(6.0, 3.5, 2.9), 1.3),
            Pose::new(DVec3::new(4.2, 1.6, 1.0), -2.0),
            Pose::new(DVec3::new(9.0, 5.0, 2.0), 3.1),
        ] {
            assert_same(&world, &lidar, &pose).unwrap();
        }
    }

    #[test]
    fn a_short_range_and_a_single_channel_are_honoured() {
        let world = World::new(cluttered_room()).unwrap();
        let pose = Pose::new(DVec3::new(2.0, 3.0, 2.0), 0.7);
        for cfg in [
            LidarConfig {
                max_range_m: 3.0,
                ..LidarConfig::default()
            },
            LidarConfig {
                channels: 1,
                azimuth_steps: 7,
                ..LidarConfig::default()
            },
            LidarConfig {
                channels: 3,
                elevation_min_deg: -90.0,
                elevation_max_deg: 90.0,
                azimuth_steps: 1,
                ..LidarConfig::default()
            },
        ] {
            let lidar = Lidar::new(cfg).unwrap();
            assert_same(&world, &lidar, &pose).unwrap();
        }
        let short = Lidar::new(LidarConfig {
            max_range_m: 3.0,
            ..LidarConfig::default()
        })
        .unwrap();
        let ranges = world.cast_sweep(&short, &pose, false);
        assert!(ranges.iter().any(Option::is_none) && ranges.iter().any(Option::is_some));
    }

    /// A footprint reaching past a whole turn below zero (a wide margin near the sensor)
    /// still covers each of its columns, once.
    #[test]
    fn footprints_below_a_turn_keep_every_column() {
        let lidar = Lidar::new(LidarConfig {
            azimuth_steps: 1800,
            ..LidarConfig::default()
        })
        .unwrap();
        let grid = Grid::new(&lidar, &Pose::new(DVec3::ZERO, 0.3));
        for (lo, hi, margin) in [
            (-6.0f32, -5.5f32, 0.29f32),
            (-3.0, 2.9, 0.2),
            (1.0, 3.1, 0.1),
        ] {
            let fp = grid
                .footprint(Some((lo, hi)), -1.0, 1.0, 0.0, margin)
                .unwrap();
            assert!((0..1800).contains(&fp.col_lo), "{fp:?}");
            let k = 1800.0 / TAU;
            let want: std::collections::BTreeSet<i64> = (((lo - margin) * k).ceil() as i64
                ..=((hi + margin) * k).floor() as i64)
                .map(|c| c.rem_euclid(1800))
                .collect();
            let mut got = Vec::new();
            for (w0, w1) in [(0, 900), (900, 1800)] {
                got.extend(spans(fp, w0, w1, 1800).flat_map(|(a, z)| (a as i64)..(z as i64)));
            }
            got.sort_unstable();
            assert_eq!(
                got,
                want.into_iter().collect::<Vec<_>>(),
                "{lo} {hi} {margin}"
            );
        }
    }

    #[test]
    fn spans_wrap_and_clip_to_the_window() {
        let fp = |lo, hi| Footprint {
            row_lo: 0,
            row_hi: 0,
            col_lo: lo,
            col_hi: hi,
            full: false,
        };
        let all = |fp, w0, w1| spans(fp, w0, w1, 10).collect::<Vec<_>>();
        assert_eq!(all(fp(2, 4), 0, 10), [(2, 5)]);
        assert_eq!(all(fp(8, 11), 0, 10), [(8, 10), (0, 2)]);
        assert_eq!(all(fp(8, 11), 0, 5), [(0, 2)]);
        assert_eq!(all(fp(8, 11), 5, 10), [(8, 10)]);
        assert_eq!(
            all(
                Footprint {
                    full: true,
                    ..fp(3, 3)
                },
                5,
                10
            ),
            [(5, 10)]
        );
    }
}
