//! Range images: a scan's returns binned by laser row and 4 deg azimuth column, nearest range
//! per cell over the sensor's maximum range; and the window of the last scans, all in one frame.
//!
//! The column / row / roll conventions are the crate's (see the crate docs); this module is the
//! one place that implements them: [`column_of_azimuth`], [`row_of_elevation`] and the
//! projection kernel agree by construction and by test.
//!
//! Speed: the target is one 28,800-point VLP-16 scan in at most 30 us, about a nanosecond per
//! point. Two paths give the same image, bit for bit:
//!
//! - **By ray** (the newest scan, seen from its own pose, when the scan names its rays): a
//!   per-sensor table holds each ray's cell (module `ray_table`), so binning is a lookup and
//!   a squared range per point. Rays within 1e-4 rad of a cell edge (for the VLP-16, the 5% of
//!   rays exactly on a column edge) are left to the angle kernel, which decides them as it
//!   always has.
//! - **By angle** (older scans, moved into the current frame, and scans of unknown rays): a
//!   degree-9 polynomial arctangent (Abramowitz & Stegun 4.4.47, |error| <= 1e-5 rad = 0.0006
//!   deg, 1/7000 of a column and 1/3500 of a row) for both azimuth and elevation, one shared
//!   division, squared ranges compared (the square root is taken once per *cell*), selects and
//!   float/bit arithmetic only, on per-batch coordinate arrays, so it vectorises; compiled for
//!   AVX2 and AVX-512 too and the widest the CPU has chosen at run time (the same IEEE
//!   operations, the same bits; AVX-512 took a third off both paths on the Xeon VM of
//!   2026-12-23, `results/2026-12-23-vm-s16/`). Only points
//!   within 1e-5 rad of a cell edge can land one cell off the exact f64 bin, below the
//!   sensor's angular noise and the f32 rounding of rotated points anyway.
//!
//! Each point's squared range must reach its cell, and a scalar scatter of every point cost
//! about 1 ns per point on the 2-core development VM. A VLP-16 scan with a return on every
//! ray, in ray order (the simulator's underground: 28,800 of 28,800 rays return in the eval
//! worlds), avoids most of it on both paths:
//!
//! - The angle kernel compiled for AVX-512 keeps 16 lane runs, one per VLP-16 laser: a lane
//!   holds its cell and nearest range while chunk after chunk of 16 points lands in the same
//!   cells lane for lane, and writes the cell when its laser moves on (a fifth off a moved
//!   scan on the Xeon VM, `results/2026-12-23-vm-s17/`). With AVX2 on the EPYC VM they did
//!   not pay (`results/2026-12-24-vm-s18/`), so that level and the plain one scatter point
//!   by point. A batch where fewer than 3 in 4 points repeat the cell of the point a chunk
//!   before (rays missing, other sensors) goes point by point too: the lanes would cost more
//!   there (1.4x on a moved scan with every tenth ray silent). The image is the same either
//!   way.
//! - The by-ray path skips the per-point cell update: the table cuts the rays into runs of
//!   laser groups that share their cells, and a vectorised minimum per channel over each run
//!   replaces it (module `ray_table`). A scan with rays missing is scattered per point.
//!
//! Figures: BENCHMARKS.md.

use std::collections::VecDeque;
use std::f64::consts::{PI, TAU};
use std::sync::Arc;

use glam::Vec3;
use planning::{Pose, Scan, wrap_angle};
use serde::{Deserialize, Serialize};

use crate::fast_atan::{atan_unit_pair, unfold};
use crate::ray_table::{BY_ANGLE, RayTable, Run};

/// Number of range images the policy stacks (the paper's N_L = 3).
pub const WINDOW_LEN: usize = 3;

/// Range-image geometry. Defaults: the VLP-16 / Puck LITE, 90 columns of 4 deg, N_L = 3.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct RangeImageConfig {
    /// Laser rows (16).
    pub rows: usize,
    /// Azimuth columns over 360 deg (90: 4 deg each).
    pub cols: usize,
    /// Elevation of row 0, the lowest laser [deg] (-15).
    pub elevation_min_deg: f64,
    /// Elevation of the last row, the highest laser [deg] (+15).
    pub elevation_max_deg: f64,
    /// Range that normalises to 1.0; farther returns and no return read 1.0 [m] (100).
    pub max_range_m: f64,
    /// Scans in the window (N_L). The network input is fixed at [`WINDOW_LEN`] = 3; the field is
    /// kept so the model card can state it, and any other value is rejected.
    pub window: usize,
}

impl Default for RangeImageConfig {
    fn default() -> Self {
        RangeImageConfig {
            rows: 16,
            cols: 90,
            elevation_min_deg: -15.0,
            elevation_max_deg: 15.0,
            max_range_m: 100.0,
            window: WINDOW_LEN,
        }
    }
}

impl RangeImageConfig {
    /// Checks the configuration.
    pub fn validate(&self) -> Result<(), ConfigError> {
        let bad = |field: &'static str, reason: &str| {
            Err(ConfigError {
                field,
                reason: reason.to_string(),
            })
        };
        if self.rows < 2 {
            return bad("rows", "must be at least 2");
        }
        if self.cols < 1 {
            return bad("cols", "must be at least 1");
        }
        // The kernel's float-to-index steps are exact below 2^23, the trash index included.
        if self.rows.saturating_mul(self.cols) >= 1 << 23 {
            return bad("rows", "times cols must be below 2^23");
        }
        if !(self.elevation_min_deg >= -90.0) {
            return bad("elevation_min_deg", "must be >= -90");
        }
        if !(self.elevation_max_deg <= 90.0) {
            return bad("elevation_max_deg", "must be <= 90");
        }
        if !(self.elevation_min_deg < self.elevation_max_deg) {
            return bad("elevation_min_deg", "must be below elevation_max_deg");
        }
        if !(self.max_range_m > 0.0 && self.max_range_m.is_finite()) {
            return bad("max_range_m", "must be finite and > 0");
        }
        if self.window != WINDOW_LEN {
            return bad(
                "window",
                "must be 3: the policy's input stacks exactly N_L = 3 images",
            );
        }
        Ok(())
    }

    /// Elevation step between neighbouring rows [rad].
    pub fn row_spacing_rad(&self) -> f64 {
        (self.elevation_max_deg - self.elevation_min_deg).to_radians() / (self.rows - 1) as f64
    }

    /// Azimuth width of one column [rad].
    pub fn column_width_rad(&self) -> f64 {
        TAU / self.cols as f64
    }
}

/// Why a range-image configuration is unusable, naming the field.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("range image configuration: `{field}` {reason}")]
pub struct ConfigError {
    /// The offending field (the first, when a rule ties several).
    pub field: &'static str,
    /// What the field must satisfy.
    pub reason: String,
}

/// The column azimuth `azimuth_rad` falls in: column `c` covers `[c w - pi, (c + 1) w - pi)`
/// with `w = 2 pi / cols` (the crate's edge convention; azimuth 0 is the left edge of column
/// `cols / 2`). Exact reference in f64; any angle is wrapped first.
pub fn column_of_azimuth(azimuth_rad: f64, cols: usize) -> usize {
    let u = (wrap_angle(azimuth_rad) + PI) / TAU * cols as f64;
    (u.floor().max(0.0) as usize) % cols.max(1)
}

/// Azimuth of the right (clockwise) edge of column `col` [rad]: `col * w - pi`.
pub fn column_start_rad(col: usize, cols: usize) -> f64 {
    col as f64 * TAU / cols as f64 - PI
}

/// The laser row nearest elevation `elevation_rad`, or `None` when it is more than half a row
/// outside the vertical field of view. Exact reference in f64.
pub fn row_of_elevation(elevation_rad: f64, cfg: &RangeImageConfig) -> Option<usize> {
    let u = (elevation_rad - cfg.elevation_min_deg.to_radians()) / cfg.row_spacing_rad() + 0.5;
    (u >= 0.0 && u < cfg.rows as f64).then(|| u.floor() as usize)
}

/// A range image: `rows x cols` values, row-major, each the nearest range in the cell over
/// `max_range_m` (1.0 = no return within range).
#[derive(Debug, Clone, PartialEq)]
pub struct RangeImage {
    rows: usize,
    cols: usize,
    data: Vec<f32>,
}

impl RangeImage {
    /// An image with no returns (all 1.0).
    pub fn empty(rows: usize, cols: usize) -> Self {
        RangeImage {
            rows,
            cols,
            data: vec![1.0; rows * cols],
        }
    }

    /// An image from row-major values; `None` if the length is not `rows * cols`.
    pub fn from_vec(rows: usize, cols: usize, data: Vec<f32>) -> Option<Self> {
        (data.len() == rows * cols).then_some(RangeImage { rows, cols, data })
    }

    /// Number of rows.
    pub fn rows(&self) -> usize {
        self.rows
    }

    /// Number of columns.
    pub fn cols(&self) -> usize {
        self.cols
    }

    /// The value at `(row, col)`; panics out of bounds like slice indexing.
    pub fn get(&self, row: usize, col: usize) -> f32 {
        assert!(row < self.rows && col < self.cols, "cell out of bounds");
        self.data[row * self.cols + col]
    }

    /// Row-major values (the network's input layout).
    pub fn as_slice(&self) -> &[f32] {
        &self.data
    }

    /// The image of the scene rotated by `+k` columns (counter-clockwise): column `c` moves to
    /// column `c + k` mod `cols`. Negative `k` rolls clockwise.
    pub fn roll_columns(&self, k: i32) -> RangeImage {
        let cols = self.cols;
        if cols == 0 {
            return self.clone();
        }
        let shift = (k as i64).rem_euclid(cols as i64) as usize;
        let mut data = Vec::with_capacity(self.data.len());
        for row in self.data.chunks_exact(cols) {
            // new[c] = old[c - shift]: the last `shift` old columns wrap to the front.
            data.extend_from_slice(&row[cols - shift..]);
            data.extend_from_slice(&row[..cols - shift]);
        }
        RangeImage {
            rows: self.rows,
            cols,
            data,
        }
    }
}

/// A planar rigid motion about z plus a translation, applied as `R(yaw) p + t` (f32).
#[derive(Debug, Clone, Copy)]
struct Motion {
    cos: f32,
    sin: f32,
    t: Vec3,
}

impl Motion {
    /// `current.body_from_world * scan.world_from_body`, or `None` when it is the identity.
    fn between(scan: &Pose, current: &Pose) -> Option<Motion> {
        let dyaw = scan.yaw_rad - current.yaw_rad;
        let dp = scan.position_m - current.position_m;
        if dyaw == 0.0 && dp == glam::DVec3::ZERO {
            return None;
        }
        let (s, c) = dyaw.sin_cos();
        Some(Motion {
            cos: c as f32,
            sin: s as f32,
            t: current.rotate_to_body(dp).as_vec3(),
        })
    }

    #[inline(always)]
    fn apply(&self, p: Vec3) -> Vec3 {
        Vec3::new(
            self.cos * p.x - self.sin * p.y + self.t.x,
            self.sin * p.x + self.cos * p.y + self.t.y,
            p.z + self.t.z,
        )
    }
}

/// The vector extensions the kernels are also compiled for, as levels only detection makes.
mod simd {
    /// Proof that the CPU has AVX2: only this module's detection makes one.
    #[derive(Debug, Clone, Copy, PartialEq, Eq)]
    pub(super) struct Avx2Detected(());

    /// Proof that the CPU has AVX-512 F, VL, BW and DQ: only this module's detection makes
    /// one. A type per level, so a token of one level cannot be moved into another.
    #[derive(Debug, Clone, Copy, PartialEq, Eq)]
    pub(super) struct Avx512Detected(());

    /// The level the kernels run at: a `Simd` other than `Plain` names features the CPU has.
    #[derive(Debug, Clone, Copy, PartialEq, Eq)]
    pub(super) enum Simd {
        Plain,
        #[cfg(target_arch = "x86_64")]
        Avx2(Avx2Detected),
        /// AVX-512 F, VL, BW and DQ.
        #[cfg(target_arch = "x86_64")]
        Avx512(Avx512Detected),
    }

    impl Simd {
        /// The widest level this CPU runs.
        pub(super) fn best() -> Simd {
            #[cfg(target_arch = "x86_64")]
            {
                if has_avx512() {
                    return Simd::Avx512(Avx512Detected(()));
                }
                if std::arch::is_x86_feature_detected!("avx2") {
                    return Simd::Avx2(Avx2Detected(()));
                }
            }
            Simd::Plain
        }

        /// Whether the angle kernel's lane runs pay at this level. Measured with the same
        /// bench binaries alternated: a fifth off a scan with AVX-512 (the Xeon VM,
        /// `results/2026-12-23-vm-s17/`), but with AVX2 on the EPYC VM the lanes were slower
        /// than the scatter: 107.6-108.4 against 93.8-95.5 us on a scan, 114.0-117.2 against
        /// 98.1-111.2 us on a moved one (`results/2026-12-24-vm-s18/`).
        pub(super) fn lane_runs_pay(self) -> bool {
            #[cfg(target_arch = "x86_64")]
            if let Simd::Avx512(_) = self {
                return true;
            }
            false
        }

        /// The levels this CPU runs, narrowest first (the tests run each).
        #[cfg(test)]
        pub(super) fn available() -> Vec<Simd> {
            #[allow(unused_mut)]
            let mut levels = vec![Simd::Plain];
            #[cfg(target_arch = "x86_64")]
            {
                if std::arch::is_x86_feature_detected!("avx2") {
                    levels.push(Simd::Avx2(Avx2Detected(())));
                }
                if has_avx512() {
                    levels.push(Simd::Avx512(Avx512Detected(())));
                }
            }
            levels
        }
    }

    /// Does the CPU have the AVX-512 features the kernels are compiled for?
    #[cfg(target_arch = "x86_64")]
    fn has_avx512() -> bool {
        std::arch::is_x86_feature_detected!("avx512f")
            && std::arch::is_x86_feature_detected!("avx512vl")
            && std::arch::is_x86_feature_detected!("avx512bw")
            && std::arch::is_x86_feature_detected!("avx512dq")
    }
}
use simd::Simd;

/// Points processed per kernel batch (vectorised pass, then binning pass).
const BATCH: usize = 256;
const _: () = assert!(
    BATCH.is_multiple_of(LANES),
    "lanes stay aligned from batch to batch"
);

/// 2^23: adding it to a float in [0, 2^23) rounds it to an integer held in the mantissa.
const MAGIC: f32 = 8_388_608.0;

/// `floor(u)` for `u` in `[0, 2^23)` (vectorisable; `f32::floor` is a libm call on SSE2):
/// below 2^23 `u + 2^23` rounds to an integer, and the step back corrects a round-up.
#[inline(always)]
fn floor_small(u: f32) -> f32 {
    let r = (u + MAGIC) - MAGIC;
    if r > u { r - 1.0 } else { r }
}

/// `floor(u)` for `u` in `[0, 2^23)`, exact either way: one instruction where the level
/// rounds (`ROUND`: SSE4.1's `roundps`, which AVX2 implies, or AArch64's `frintm`), else
/// [`floor_small`] (where `f32::floor` is a libm call, which stops the loop vectorising).
#[inline(always)]
fn floor_at<const ROUND: bool>(u: f32) -> f32 {
    if ROUND { u.floor() } else { floor_small(u) }
}

/// An integer-valued float in `[0, 2^23)` as `u32`, by its mantissa bits (no saturating cast).
#[inline(always)]
fn small_to_u32(f: f32) -> u32 {
    (f + MAGIC).to_bits().wrapping_sub(MAGIC.to_bits())
}

/// Defines `fn $on(&self, simd: Simd, args)`: the `#[inline(always)]` kernel `$kernel`
/// compiled for `simd`, through one `#[target_feature]` function per level with the kernel
/// inlined into it (IEEE operations whose results do not depend on the level, so the same
/// bits). The kernel takes `const ROUND: bool`, whether the level rounds to an integer in
/// one instruction ([`floor_at`]: either floor is exact).
macro_rules! compiled_for_each_level {
    (
        $(#[$doc:meta])*
        fn $on:ident => $kernel:ident($($arg:ident: $ty:ty),* $(,)?) $(-> $ret:ty)?
    ) => {
        $(#[$doc])*
        // `unsafe`: calling a function compiled for CPU features, once detection has shown
        // the CPU has them (the alternative, `-C target-cpu`, would bind the binary to a CPU).
        #[allow(unsafe_code, clippy::too_many_arguments)]
        fn $on(&self, simd: Simd, $($arg: $ty),*) $(-> $ret)? {
            #[cfg(target_arch = "x86_64")]
            #[target_feature(enable = "avx512f,avx512vl,avx512bw,avx512dq")]
            fn avx512(projector: &Projector, $($arg: $ty),*) $(-> $ret)? {
                projector.$kernel::<true>($($arg),*)
            }
            #[cfg(target_arch = "x86_64")]
            #[target_feature(enable = "avx2")]
            fn avx2(projector: &Projector, $($arg: $ty),*) $(-> $ret)? {
                projector.$kernel::<true>($($arg),*)
            }
            match simd {
                // SAFETY (both): `Avx512` holds an `Avx512Detected` and `Avx2` an
                // `Avx2Detected`, which only the detection in `simd` makes, each for its own
                // level's features, found on this CPU.
                #[cfg(target_arch = "x86_64")]
                Simd::Avx512(_) => unsafe { avx512(self, $($arg),*) },
                #[cfg(target_arch = "x86_64")]
                Simd::Avx2(_) => unsafe { avx2(self, $($arg),*) },
                // x86-64's baseline (SSE2) has no rounding instruction (a build for a CPU
                // with SSE4.1 has), nor have some other targets (armv7, RISC-V without Zfa).
                _ => self.$kernel::<
                    { cfg!(any(target_arch = "aarch64", target_feature = "sse4.1")) },
                >($($arg),*),
            }
        }
    };
}

/// A validated configuration with the projection constants precomputed.
#[derive(Debug, Clone)]
pub struct Projector {
    cfg: RangeImageConfig,
    rows_f: f32,
    cols_f: f32,
    trash_f: f32,
    half_cols: f32,
    el_min_rad: f32,
    rows_per_rad: f32,
    cols_per_rad: f32,
    max_range2_m2: f32,
    inv_max_range: f32,
}

impl Projector {
    /// A projector for `cfg`.
    pub fn new(cfg: RangeImageConfig) -> Result<Self, ConfigError> {
        cfg.validate()?;
        let max_range_m = cfg.max_range_m as f32;
        Ok(Projector {
            rows_f: cfg.rows as f32,
            cols_f: cfg.cols as f32,
            trash_f: (cfg.rows * cfg.cols) as f32,
            half_cols: cfg.cols as f32 / 2.0,
            el_min_rad: cfg.elevation_min_deg.to_radians() as f32,
            rows_per_rad: (1.0 / cfg.row_spacing_rad()) as f32,
            cols_per_rad: (1.0 / cfg.column_width_rad()) as f32,
            max_range2_m2: max_range_m * max_range_m,
            inv_max_range: 1.0 / max_range_m,
            cfg,
        })
    }

    /// The configuration.
    pub fn config(&self) -> &RangeImageConfig {
        &self.cfg
    }

    /// An image with no returns in this geometry.
    pub fn empty(&self) -> RangeImage {
        RangeImage::empty(self.cfg.rows, self.cfg.cols)
    }

    /// Projects body-frame points (see the module docs for the method and its accuracy).
    pub fn project(&self, points_body: &[Vec3]) -> RangeImage {
        self.image(|out| {
            let mut cells = vec![self.max_range2_m2; out.len() + 1];
            self.bin_by_angle(points_body, None, &mut cells);
            self.finish(&cells, out);
        })
    }

    /// Projects a scan expressed in the body frame of `current` (the scan's own pose may differ:
    /// its points go through `scan.pose.world_from_body`, then `current.body_from_world`), by
    /// angle. [`Window`] bins a scan by its rays where it can, to the same image.
    pub fn project_scan(&self, scan: &Scan, current: &Pose) -> RangeImage {
        self.image(|out| {
            self.project_into(scan, current, None, &mut Scratch::default(), out);
        })
    }

    /// The cell index (or the trash index `rows * cols`) and squared range of one point.
    ///
    /// Written with selects and float/bit arithmetic only (no `min`/`max` with their NaN rules,
    /// no saturating float-to-int casts, no libm `floor` call: [`floor_at`]), so the batch
    /// loop vectorises.
    #[inline(always)]
    fn cell<const ROUND: bool>(&self, p: Vec3) -> (u32, f32) {
        let rho2 = p.x * p.x + p.y * p.y;
        let r2 = squared_range(p);
        let rho = rho2.sqrt();
        let (ax, ay, az) = (p.x.abs(), p.y.abs(), p.z.abs());
        let (mn_a, mx_a) = if ax < ay { (ax, ay) } else { (ay, ax) };
        let (mn_e, mx_e) = if az < rho { (az, rho) } else { (rho, az) };
        let (a_unit, e_unit) = atan_unit_pair(mn_a, mx_a, mn_e, mx_e);
        // Azimuth in [-pi, pi] -> column (edge convention). Offsetting from the exact half
        // count keeps azimuth 0 exactly on column cols/2's left edge; +pi wraps to column 0 and
        // -pi (or NaN) clamps to 0.
        let u_col = self.half_cols + unfold(a_unit, p.x, p.y) * self.cols_per_rad;
        let col = floor_at::<ROUND>(if u_col > 0.0 { u_col } else { 0.0 });
        let col = if col >= self.cols_f {
            col - self.cols_f
        } else {
            col
        };
        let col = if col < self.cols_f { col } else { 0.0 };
        // Elevation -> nearest laser row; NaN (degenerate point) fails the range test.
        let el = if az > rho {
            std::f32::consts::FRAC_PI_2 - e_unit
        } else {
            e_unit
        };
        let el = if p.z < 0.0 { -el } else { el };
        let u_row = (el - self.el_min_rad) * self.rows_per_rad + 0.5;
        let valid = u_row >= 0.0 && u_row < self.rows_f;
        let idx = if valid {
            floor_at::<ROUND>(u_row) * self.cols_f + col
        } else {
            self.trash_f
        };
        (small_to_u32(idx), r2)
    }

    /// Bins `points` (moved by `motion`, if any) into `cells`: squared range, nearest per cell,
    /// trash at index `rows * cols`. On x86-64 CPUs with AVX2 or AVX-512 the same code runs
    /// compiled for it (more lanes, and one-instruction floors; the same bits).
    fn bin_by_angle(&self, points: &[Vec3], motion: Option<&Motion>, cells: &mut [f32]) {
        let simd = Simd::best();
        self.bin_by_angle_on(simd, simd.lane_runs_pay(), points, motion, cells);
    }

    compiled_for_each_level! {
        /// [`Self::bin_by_angle`] compiled for `simd`, with lane runs where `lane_runs` and a
        /// batch's points repeat their cells (the same bits either way).
        fn bin_by_angle_on => bin_moved(
            lane_runs: bool,
            points: &[Vec3],
            motion: Option<&Motion>,
            cells: &mut [f32],
        )
    }

    /// The kernel with the motion (or none) inlined into its loop.
    #[inline(always)]
    fn bin_moved<const ROUND: bool>(
        &self,
        lane_runs: bool,
        points: &[Vec3],
        motion: Option<&Motion>,
        cells: &mut [f32],
    ) {
        match motion {
            None => self.bin_kernel::<ROUND>(lane_runs, points, |p| p, cells),
            Some(m) => self.bin_kernel::<ROUND>(lane_runs, points, |p| m.apply(p), cells),
        }
    }

    #[inline(always)]
    fn bin_kernel<const ROUND: bool>(
        &self,
        lane_runs: bool,
        points: &[Vec3],
        xf: impl Fn(Vec3) -> Vec3,
        cells: &mut [f32],
    ) {
        let mut idx = [0u32; BATCH];
        let mut r2 = [0f32; BATCH];
        let (mut xs, mut ys, mut zs) = ([0f32; BATCH], [0f32; BATCH], [0f32; BATCH]);
        let mut runs = LaneRuns::new(self.trash_f as u32);
        for batch in points.chunks(BATCH) {
            // Moved points, one coordinate per array: the kernel loop then reads contiguous
            // lanes and vectorises (selects and float/bit arithmetic only).
            for (k, p) in batch.iter().enumerate() {
                let q = xf(*p);
                (xs[k], ys[k], zs[k]) = (q.x, q.y, q.z);
            }
            let n = batch.len();
            for k in 0..n {
                (idx[k], r2[k]) = self.cell::<ROUND>(Vec3::new(xs[k], ys[k], zs[k]));
            }
            let by_lanes_end = if lane_runs { lanes_end(&idx[..n]) } else { 0 };
            let (idx_chunks, _) = idx[..by_lanes_end].as_chunks::<LANES>();
            let (r2_chunks, _) = r2[..by_lanes_end].as_chunks::<LANES>();
            for (i, d) in idx_chunks.iter().zip(r2_chunks) {
                runs.add(i, d, cells);
            }
            for (&i, &d) in idx[by_lanes_end..n].iter().zip(&r2[by_lanes_end..n]) {
                if let Some(c) = cells.get_mut(i as usize) {
                    keep_nearer(c, d);
                }
            }
        }
        runs.flush(cells);
    }

    /// Bins the points of a scan taken at the current pose by their rays' cells in `table`;
    /// the points the table leaves to the angle kernel go through it.
    fn bin_by_ray(
        &self,
        points: &[Vec3],
        ray_of_point: &[u32],
        table: &RayTable,
        cells: &mut [f32],
        run_nearest: &mut Vec<f32>,
        by_angle: &mut Vec<Vec3>,
    ) {
        by_angle.clear();
        let lut = table.cells();
        let simd = Simd::best();
        if let Some(runs) = table.binning_runs()
            && points.len() == lut.len()
            && self.is_identity_on(simd, ray_of_point)
        {
            self.bin_every_ray_on(simd, points, table, runs, cells, run_nearest, by_angle);
            return;
        }
        for (p, &ray) in points.iter().zip(ray_of_point) {
            let r2 = squared_range(*p);
            let cell = lut.get(ray as usize).copied().unwrap_or(BY_ANGLE);
            // Below a millimetre the kernel drops a point (its direction is undefined at 0).
            if cell == BY_ANGLE || !(r2 >= MIN_BY_RAY_R2_M2) {
                by_angle.push(*p);
            } else if let Some(c) = cells.get_mut(cell as usize) {
                keep_nearer(c, r2);
            }
        }
        self.bin_by_angle(by_angle, None, cells);
    }

    /// [`Self::bin_by_ray`] for a scan with a return on every ray, in ray order, compiled for
    /// `simd`: per run of groups a minimum of the squared ranges over the groups, channel for
    /// channel (vectorised, taken from the points as it goes: [`run_minimum`]), and one
    /// update per channel and run. The same points reach the same cells as by the scatter, so the image
    /// is the same, bit for bit (a minimum does not depend on the order it is taken in).
    #[allow(clippy::too_many_arguments)]
    fn bin_every_ray_on(
        &self,
        simd: Simd,
        points: &[Vec3],
        table: &RayTable,
        runs: &[Run],
        cells: &mut [f32],
        run_nearest: &mut Vec<f32>,
        by_angle: &mut Vec<Vec3>,
    ) {
        self.runs_on(simd, points, table, runs, cells, run_nearest, by_angle);
        self.bin_by_angle_on(simd, simd.lane_runs_pay(), by_angle, None, cells);
    }

    compiled_for_each_level! {
        /// Whether `rays` is `0, 1, 2, ...` ([`is_identity`]), compiled for `simd` (as SSE2
        /// code it took a tenth of a scan's binning by ray).
        fn is_identity_on => identity_kernel(rays: &[u32]) -> bool
    }

    #[inline(always)]
    fn identity_kernel<const ROUND: bool>(&self, rays: &[u32]) -> bool {
        is_identity(rays)
    }

    compiled_for_each_level! {
        /// [`Self::runs_kernel`] compiled for `simd`.
        fn runs_on => runs_kernel(
            points: &[Vec3],
            table: &RayTable,
            runs: &[Run],
            cells: &mut [f32],
            run_nearest: &mut Vec<f32>,
            by_angle: &mut Vec<Vec3>,
        )
    }

    /// The per-run minima of [`Self::bin_every_ray_on`] (each run's, per channel, in
    /// `run_nearest`); the points it leaves to the kernel are pushed to `by_angle`.
    #[inline(always)]
    fn runs_kernel<const ROUND: bool>(
        &self,
        points: &[Vec3],
        table: &RayTable,
        runs: &[Run],
        cells: &mut [f32],
        run_nearest: &mut Vec<f32>,
        by_angle: &mut Vec<Vec3>,
    ) {
        // One loop per group size, so the minimum's own is known in it.
        match table.group() {
            16 => self.runs_in_groups::<16>(points, table, runs, cells, run_nearest, by_angle),
            32 => self.runs_in_groups::<32>(points, table, runs, cells, run_nearest, by_angle),
            _ => self.runs_in_groups::<0>(points, table, runs, cells, run_nearest, by_angle),
        }
    }

    /// [`Self::runs_kernel`] for groups of `G` rays, or of the table's group when `G` is 0.
    #[inline(always)]
    fn runs_in_groups<const G: usize>(
        &self,
        points: &[Vec3],
        table: &RayTable,
        runs: &[Run],
        cells: &mut [f32],
        run_nearest: &mut Vec<f32>,
        by_angle: &mut Vec<Vec3>,
    ) {
        let lut = table.cells();
        let g = table.group();
        run_nearest.clear();
        run_nearest.resize(g, f32::INFINITY);
        for run in runs {
            let first = run.first_group as usize * g;
            let rays = &points[first..first + run.groups as usize * g];
            let degenerate = run_minimum::<G>(rays, run_nearest);
            let channels = &lut[first..first + g];
            for (c, (&cell, &nearest)) in channels.iter().zip(run_nearest.iter()).enumerate() {
                if cell == BY_ANGLE {
                    by_angle.extend((0..run.groups as usize).map(|k| rays[k * g + c]));
                } else if let Some(slot) = cells.get_mut(cell as usize) {
                    keep_nearer(slot, nearest);
                }
            }
            if degenerate {
                // Those points read infinity in the minimum; the kernel decides them.
                by_angle.extend(
                    rays.iter()
                        .enumerate()
                        .filter(|&(k, p)| channels[k % g] != BY_ANGLE && by_ray_r2(*p).1)
                        .map(|(_, p)| *p),
                );
            }
        }
    }

    /// Normalised ranges of `cells` (squared, trash last) into `out` (`rows * cols` values).
    fn finish(&self, cells: &[f32], out: &mut [f32]) {
        let inv = self.inv_max_range;
        for (o, &d) in out.iter_mut().zip(cells) {
            *o = (d.sqrt() * inv).min(1.0);
        }
    }

    /// Projects `scan` into the body frame of `current`, writing `rows * cols` values to `out`,
    /// with reused buffers in `scratch`. A scan at the current pose whose rays `table`
    /// covers is binned by ray index, anything else by angle; the image is the same.
    fn project_into(
        &self,
        scan: &Scan,
        current: &Pose,
        table: Option<&RayTable>,
        scratch: &mut Scratch,
        out: &mut [f32],
    ) {
        let cells = &mut scratch.cells;
        cells.clear();
        cells.resize(self.cfg.rows * self.cfg.cols + 1, self.max_range2_m2);
        let motion = Motion::between(&scan.pose, current);
        match (&motion, &scan.rays, table) {
            // A ray list that does not match the points is not trusted: bin by angle.
            (None, Some(rays), Some(t))
                if t.is_for(&rays.directions_body)
                    && rays.ray_of_point.len() == scan.points_body.len() =>
            {
                self.bin_by_ray(
                    &scan.points_body,
                    &rays.ray_of_point,
                    t,
                    cells,
                    &mut scratch.run_nearest,
                    &mut scratch.by_angle,
                )
            }
            _ => self.bin_by_angle(&scan.points_body, motion.as_ref(), cells),
        }
        self.finish(cells, out);
    }

    fn image(&self, f: impl FnOnce(&mut [f32])) -> RangeImage {
        let mut data = vec![1.0; self.cfg.rows * self.cfg.cols];
        f(&mut data);
        RangeImage {
            rows: self.cfg.rows,
            cols: self.cfg.cols,
            data,
        }
    }
}

/// A point's squared range as binning by ray takes it, and whether the point is degenerate
/// (below [`MIN_BY_RAY_R2_M2`], or NaN): it then reads infinity, which never wins a cell.
#[inline(always)]
fn by_ray_r2(p: Vec3) -> (f32, bool) {
    let r2 = squared_range(p);
    if r2 >= MIN_BY_RAY_R2_M2 {
        (r2, false)
    } else {
        (f32::INFINITY, true)
    }
}

/// The nearest squared range per channel over a run's groups, into `acc`: `rays` holds whole
/// groups of `acc.len()` points (`G`, when it is not 0), read by [`by_ray_r2`]; and whether
/// any was degenerate.
#[inline(always)]
fn run_minimum<const G: usize>(rays: &[Vec3], acc: &mut [f32]) -> bool {
    if G == 0 {
        acc.fill(f32::INFINITY);
        return fold_groups(rays, acc);
    }
    // For groups of `G` rays (the VLP-16's 16 and 32) the running minimum is a local array
    // the loop holds in registers (as a select on a slice, it became a masked store with
    // AVX2, microcoded on AMD: 3x slower), with no array of the squared ranges in between
    // (storing and reloading one was a fifth of the time).
    let mut nearest = [f32::INFINITY; G];
    let degenerate = fold_groups(rays, &mut nearest);
    acc.copy_from_slice(&nearest);
    degenerate
}

/// Folds the groups of `rays` (each `nearest.len()` points) into the running minimum
/// `nearest`; whether any point was degenerate.
#[inline(always)]
fn fold_groups(rays: &[Vec3], nearest: &mut [f32]) -> bool {
    let mut degenerate = false;
    for group in rays.chunks_exact(nearest.len()) {
        for (m, p) in nearest.iter_mut().zip(group) {
            let (d, odd) = by_ray_r2(*p);
            degenerate |= odd;
            keep_nearer(m, d);
        }
    }
    degenerate
}

/// Lanes of [`LaneRuns`]: 16, the VLP-16's channel count, so that with its rays in
/// azimuth-major order a lane holds one laser. Other layouts give the same cells; their
/// batches seldom pass [`lanes_end`]'s test and go point by point.
const LANES: usize = 16;

/// How many of a batch's points (cells `idx`) go through the lanes: its whole chunks when at
/// least 3 in 4 of their points fall in the cell of the point one chunk (16 points) before
/// (rays in ray order, all returning), else none (rays missing, other orders: the lanes would
/// cost more than the scatter). Either way the cells get the same minima.
#[inline(always)]
fn lanes_end(idx: &[u32]) -> usize {
    let whole = idx.len() - idx.len() % LANES;
    // (Counted without a branch on the batch's size: a guarded count compiled to other,
    // larger code.)
    let repeats = idx[LANES.min(whole)..whole]
        .iter()
        .zip(&idx[..whole.saturating_sub(LANES)])
        .fold(0usize, |k, (a, b)| k + usize::from(a == b));
    if whole >= 2 * LANES && 4 * repeats >= 3 * (whole - LANES) {
        whole
    } else {
        0
    }
}

/// Per lane, the cell of the points it has seen since its last change and their nearest
/// squared range: consecutive chunks of `LANES` points mostly hit the same cells lane for
/// lane (a laser sweeps ~20 azimuth steps per column), so the cells get one update per run
/// instead of one per point. A minimum does not depend on the order it is taken in, so the
/// cells end the same, bit for bit, whatever the order of the points.
struct LaneRuns {
    cell: [u32; LANES],
    nearest_r2_m2: [f32; LANES],
}

impl LaneRuns {
    /// Empty runs, parked on the trash cell `trash` with nothing nearer than infinity.
    #[inline(always)]
    fn new(trash: u32) -> Self {
        LaneRuns {
            cell: [trash; LANES],
            nearest_r2_m2: [f32::INFINITY; LANES],
        }
    }

    /// Adds one chunk of points: their cells `idx` and squared ranges `r2_m2` [m²].
    #[inline(always)]
    fn add(&mut self, idx: &[u32; LANES], r2_m2: &[f32; LANES], cells: &mut [f32]) {
        // `&`, not `&&` (no early exit), so the comparison vectorises.
        let same = idx
            .iter()
            .zip(&self.cell)
            .fold(true, |all, (a, b)| all & (a == b));
        if same {
            for (m, &d) in self.nearest_r2_m2.iter_mut().zip(r2_m2) {
                keep_nearer(m, d);
            }
            return;
        }
        for l in 0..LANES {
            if idx[l] != self.cell[l] {
                if let Some(c) = cells.get_mut(self.cell[l] as usize) {
                    keep_nearer(c, self.nearest_r2_m2[l]);
                }
                // A NaN range (only ever in the trash cell) never wins, here as in a cell.
                (self.cell[l], self.nearest_r2_m2[l]) = (idx[l], f32::INFINITY);
            }
            keep_nearer(&mut self.nearest_r2_m2[l], r2_m2[l]);
        }
    }

    /// Writes every lane's run into `cells`.
    #[inline(always)]
    fn flush(&self, cells: &mut [f32]) {
        for (&i, &d) in self.cell.iter().zip(&self.nearest_r2_m2) {
            if let Some(c) = cells.get_mut(i as usize) {
                keep_nearer(c, d);
            }
        }
    }
}

/// A point's squared range [m²], as every path computes it (the same bits, so the paths agree).
#[inline(always)]
fn squared_range(p: Vec3) -> f32 {
    (p.x * p.x + p.y * p.y) + p.z * p.z
}

/// Squared range below which a point is binned by angle, never by ray (1 mm) [m^2].
const MIN_BY_RAY_R2_M2: f32 = 1e-6;

/// Keeps the nearer squared range, branch-free (a data-dependent branch mispredicts often
/// here); NaN ranges never win (the comparison is false). On squared ranges (never -0.0)
/// this is a minimum whose result does not depend on the order of the updates.
#[inline(always)]
fn keep_nearer(c: &mut f32, d: f32) {
    *c = if d < *c { d } else { *c };
}

/// Reused buffers of a projection.
#[derive(Debug, Clone, Default)]
struct Scratch {
    cells: Vec<f32>,
    /// One run's nearest squared range per channel (the every-ray path) [m²].
    run_nearest: Vec<f32>,
    by_angle: Vec<Vec3>,
}

/// True when `rays` is `0, 1, 2, ...` (a return on every ray, in ray order); one vectorised
/// pass, no early exit.
#[inline(always)]
fn is_identity(rays: &[u32]) -> bool {
    rays.len() <= u32::MAX as usize
        && rays
            .iter()
            .zip(0u32..)
            .fold(true, |ok, (&r, i)| ok & (r == i))
}

/// Projects body-frame points with `cfg` (validates it; reuse a [`Projector`] in loops).
pub fn project(points_body: &[Vec3], cfg: &RangeImageConfig) -> Result<RangeImage, ConfigError> {
    Ok(Projector::new(cfg.clone())?.project(points_body))
}

/// The last [`WINDOW_LEN`] scans, newest first, projected on demand into the current frame.
#[derive(Debug, Clone)]
pub struct Window {
    projector: Projector,
    scans: VecDeque<Arc<Scan>>,
    /// The cells of the rays of the sensor last seen (built once per sensor).
    table: Option<RayTable>,
    scratch: Scratch,
}

impl Window {
    /// An empty window for `cfg`.
    pub fn new(cfg: RangeImageConfig) -> Result<Self, ConfigError> {
        Ok(Window {
            projector: Projector::new(cfg)?,
            scans: VecDeque::with_capacity(WINDOW_LEN + 1),
            table: None,
            scratch: Scratch::default(),
        })
    }

    /// The projector (geometry) of this window.
    pub fn projector(&self) -> &Projector {
        &self.projector
    }

    /// Adds the newest scan, forgetting the oldest beyond [`WINDOW_LEN`].
    pub fn push(&mut self, scan: impl Into<Arc<Scan>>) {
        self.scans.push_front(scan.into());
        self.scans.truncate(WINDOW_LEN);
    }

    /// Scans held (at most [`WINDOW_LEN`]).
    pub fn len(&self) -> usize {
        self.scans.len()
    }

    /// True before the first scan.
    pub fn is_empty(&self) -> bool {
        self.scans.is_empty()
    }

    /// Holds exactly the first [`WINDOW_LEN`] of `scans` (newest first, as an `Observation`
    /// hands them over), forgetting the rest.
    pub fn fill(&mut self, scans: &[Arc<Scan>]) {
        self.scans.clear();
        self.scans.extend(scans.iter().take(WINDOW_LEN).cloned());
    }

    /// Forgets all scans (new episode).
    pub fn clear(&mut self) {
        self.scans.clear();
    }

    /// The stacked images, newest first, every scan expressed in `current`'s gravity-aligned
    /// body frame. Slots without a scan yet (first calls of an episode) are empty images.
    pub fn stack(&mut self, current: &Pose) -> [RangeImage; WINDOW_LEN] {
        let (rows, cols) = (self.projector.cfg.rows, self.projector.cfg.cols);
        let mut data = vec![1.0; WINDOW_LEN * rows * cols];
        self.stack_into(current, &mut data);
        let mut planes = data.chunks_exact(rows * cols);
        std::array::from_fn(|_| RangeImage {
            rows,
            cols,
            data: planes.next().map(<[f32]>::to_vec).unwrap_or_default(),
        })
    }

    /// [`Self::stack`] written into `out` (window-major, then rows, then columns: the
    /// network's input), without allocating once the window has seen its sensor.
    ///
    /// # Panics
    /// If `out` does not hold `WINDOW_LEN * rows * cols` values.
    pub fn stack_into(&mut self, current: &Pose, out: &mut [f32]) {
        let plane = self.projector.cfg.rows * self.projector.cfg.cols;
        assert_eq!(
            out.len(),
            WINDOW_LEN * plane,
            "stack_into: wrong output length"
        );
        if let Some(rays) = self.scans.front().and_then(|s| s.rays.as_ref())
            && !self
                .table
                .as_ref()
                .is_some_and(|t| t.is_for(&rays.directions_body))
        {
            let dirs = Arc::clone(&rays.directions_body);
            self.table = Some(RayTable::new(dirs, &self.projector.cfg));
        }
        for (i, slot) in out.chunks_exact_mut(plane).enumerate() {
            match self.scans.get(i) {
                Some(scan) => self.projector.project_into(
                    scan,
                    current,
                    self.table.as_ref(),
                    &mut self.scratch,
                    slot,
                ),
                None => slot.fill(1.0),
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use glam::DVec3;
    use proptest::prelude::*;

    fn dir(az_rad: f64, el_rad: f64) -> DVec3 {
        DVec3::new(
            el_rad.cos() * az_rad.cos(),
            el_rad.cos() * az_rad.sin(),
            el_rad.sin(),
        )
    }

    /// A xorshift64 stream of 64-bit words from `seed` (tests draw many points cheaply).
    fn xorshift(mut state: u64) -> impl FnMut() -> u64 {
        move || {
            state ^= state << 13;
            state ^= state >> 7;
            state ^= state << 17;
            state
        }
    }

    /// Margin kept from cell edges in property tests [rad]: 1000 x the kernel's angular error.
    const EDGE_MARGIN_RAD: f64 = 0.01;

    /// An angle within a cell, at least `EDGE_MARGIN_RAD` from its edges.
    fn inside(cell: usize, start_rad: f64, width_rad: f64, frac: f64) -> f64 {
        start_rad
            + cell as f64 * width_rad
            + EDGE_MARGIN_RAD
            + frac * (width_rad - 2.0 * EDGE_MARGIN_RAD)
    }

    fn cfg() -> RangeImageConfig {
        RangeImageConfig::default()
    }

    #[test]
    fn conventions_on_named_directions() {
        let c = cfg();
        let proj = Projector::new(c.clone()).unwrap();
        let d = 10.0;
        // Straight ahead: azimuth 0 is the left edge of column 45, so it is in column 45.
        // (Elevation 0 is the edge between the -1 deg (row 7) and +1 deg (row 8) lasers; the
        // points sit a little above it, in row 8.)
        let up = 0.01;
        let img = proj.project(&[Vec3::new(d, 0.0, up)]);
        assert!((img.get(8, 45) - 0.1).abs() < 1e-6);
        // A hair to the right of ahead is column 44, a hair below level is row 7.
        let img = proj.project(&[Vec3::new(d, -0.01, up), Vec3::new(d, 0.01, -up)]);
        assert!((img.get(8, 44) - 0.1).abs() < 1e-6);
        assert!((img.get(7, 45) - 0.1).abs() < 1e-6);
        // Left (+90 deg) is column 45 + 22.5 -> 67; right (-90 deg) is column 22.
        assert_eq!(column_of_azimuth(std::f64::consts::FRAC_PI_2, 90), 67);
        assert_eq!(column_of_azimuth(-std::f64::consts::FRAC_PI_2, 90), 22);
        let img = proj.project(&[Vec3::new(0.0, d, up), Vec3::new(0.0, -d, up)]);
        assert!((img.get(8, 67) - 0.1).abs() < 1e-6 && (img.get(8, 22) - 0.1).abs() < 1e-6);
        // Behind (+180 deg == -180 deg, either sign of y) is column 0; just left of behind
        // (179.9 deg) is column 89.
        for y in [0.0, -0.0, -1e-4] {
            let img = proj.project(&[Vec3::new(-d, y, up)]);
            assert!((img.get(8, 0) - 0.1).abs() < 1e-6, "{y}");
        }
        let img = proj.project(&[Vec3::new(-d, 0.02, up)]);
        assert!((img.get(8, 89) - 0.1).abs() < 1e-5);
        assert_eq!(column_of_azimuth(PI, 90), 0);
        assert_eq!(column_of_azimuth(-PI, 90), 0);
        // The lowest laser is row 0, the highest row 15.
        let low = dir(0.02, (-15f64).to_radians()).as_vec3() * 5.0;
        let high = dir(0.02, 15f64.to_radians()).as_vec3() * 5.0;
        let img = proj.project(&[low, high]);
        assert!((img.get(0, 45) - 0.05).abs() < 1e-6);
        assert!((img.get(15, 45) - 0.05).abs() < 1e-6);
        // Half a row beyond the field of view is dropped.
        let out = dir(0.02, (-16.1f64).to_radians()).as_vec3() * 5.0;
        let img = proj.project(&[out, Vec3::new(0.0, 0.0, 3.0), Vec3::ZERO]);
        assert!(img.as_slice().iter().all(|&v| v == 1.0));
        assert_eq!(row_of_elevation((-16.1f64).to_radians(), &c), None);
        assert_eq!(row_of_elevation((-15.9f64).to_radians(), &c), Some(0));
        assert_eq!(row_of_elevation(15.9f64.to_radians(), &c), Some(15));
        assert_eq!(row_of_elevation(16.1f64.to_radians(), &c), None);
    }

    #[test]
    fn far_and_missing_returns_read_one_and_nan_points_are_ignored() {
        let proj = Projector::new(cfg()).unwrap();
        let img = proj.project(&[
            Vec3::new(250.0, 0.5, 0.0),
            Vec3::new(f32::NAN, 1.0, 0.0),
            Vec3::new(f32::INFINITY, 1.0, 0.0),
            Vec3::new(1e30, 1e30, 0.0),
        ]);
        assert!(img.as_slice().iter().all(|&v| v == 1.0));
        assert_eq!(img.as_slice().len(), 16 * 90);
    }

    #[test]
    fn config_validation() {
        assert!(cfg().validate().is_ok());
        for (bad, field) in [
            (RangeImageConfig { rows: 1, ..cfg() }, "rows"),
            (RangeImageConfig { cols: 0, ..cfg() }, "cols"),
            (
                RangeImageConfig {
                    rows: 2048,
                    cols: 4096,
                    ..cfg()
                },
                "rows",
            ),
            (RangeImageConfig { window: 4, ..cfg() }, "window"),
            (
                RangeImageConfig {
                    max_range_m: f64::NAN,
                    ..cfg()
                },
                "max_range_m",
            ),
            (
                RangeImageConfig {
                    elevation_min_deg: 15.0,
                    ..cfg()
                },
                "elevation_min_deg",
            ),
            (
                RangeImageConfig {
                    elevation_max_deg: 91.0,
                    ..cfg()
                },
                "elevation_max_deg",
            ),
        ] {
            let err = Projector::new(bad.clone()).unwrap_err();
            assert_eq!(err.field, field, "{bad:?}");
            assert!(err.to_string().contains(&format!("`{field}`")), "{err}");
            assert!(project(&[], &bad).is_err());
        }
    }

    #[test]
    fn roll_moves_columns_counter_clockwise() {
        let data: Vec<f32> = (0..2 * 5).map(|v| v as f32).collect();
        let img = RangeImage::from_vec(2, 5, data).unwrap();
        let r = img.roll_columns(2);
        for row in 0..2 {
            for c in 0..5 {
                assert_eq!(r.get(row, (c + 2) % 5), img.get(row, c));
            }
        }
        assert_eq!(img.roll_columns(-2).roll_columns(2), img);
        assert_eq!(img.roll_columns(5), img);
        assert!(RangeImage::from_vec(2, 5, vec![0.0; 9]).is_none());
    }

    #[test]
    fn window_keeps_three_newest_first_in_the_current_frame() {
        let mut w = Window::new(cfg()).unwrap();
        let cur = Pose::new(DVec3::new(10.0, 5.0, 2.0), 0.7);
        assert!(
            w.stack(&cur)
                .iter()
                .all(|i| *i == RangeImage::empty(16, 90))
        );
        // Each scan sees one wall point; express it in the world, then check where the stack
        // puts it relative to the current pose.
        let world_pts = [
            DVec3::new(20.0, 5.0, 2.5),
            DVec3::new(10.0, 12.0, 1.5),
            DVec3::new(3.0, 5.0, 2.5),
            DVec3::new(10.0, -4.0, 2.7),
        ];
        let poses = [
            Pose::new(DVec3::new(1.0, 0.0, 2.0), -1.0),
            Pose::new(DVec3::new(4.0, 2.0, 2.0), 0.2),
            Pose::new(DVec3::new(8.0, 4.0, 2.0), 0.5),
            cur,
        ];
        for (i, (p, pose)) in world_pts.iter().zip(&poses).enumerate() {
            w.push(Scan {
                stamp_s: i as f64 * 0.1,
                pose: *pose,
                points_body: vec![pose.body_from_world(*p).as_vec3()],
                max_range_m: 100.0,
                rays: None,
            });
        }
        assert_eq!(w.len(), 3);
        let stack = w.stack(&cur);
        // Newest first: scans 3, 2, 1 (scan 0 was forgotten).
        for (img, p) in stack.iter().zip([world_pts[3], world_pts[2], world_pts[1]]) {
            let b = cur.body_from_world(p);
            let col = column_of_azimuth(b.y.atan2(b.x), 90);
            let row = row_of_elevation(b.z.atan2(b.x.hypot(b.y)), &cfg()).unwrap();
            let expect = (b.length() / 100.0) as f32;
            assert!((img.get(row, col) - expect).abs() < 1e-5, "{row} {col}");
            assert_eq!(img.as_slice().iter().filter(|&&v| v < 1.0).count(), 1);
        }
        w.clear();
        assert!(w.is_empty());
    }

    fn point_strategy() -> impl Strategy<Value = (usize, usize, f64, f64, f64)> {
        (
            0usize..16,
            0usize..90,
            0.0..1.0f64,
            0.0..1.0f64,
            0.3..99.0f64,
        )
    }

    /// The body-frame point at the given range in cell (row, col), away from the cell's edges.
    fn point_in_cell(row: usize, col: usize, fa: f64, fe: f64, range_m: f64) -> Vec3 {
        let c = cfg();
        let w = c.column_width_rad();
        let s = c.row_spacing_rad();
        let az = inside(col, -PI, w, fa);
        let el = inside(row, c.elevation_min_deg.to_radians() - s / 2.0, s, fe);
        (dir(az, el) * range_m).as_vec3()
    }

    /// Many points (full batches, all strands of the kernel loop, a partial last batch) give
    /// the same image as the per-point reference.
    #[test]
    fn large_point_sets_match_the_reference() {
        let mut bits = xorshift(0x9e37_79b9_7f4a_7c15);
        let mut next = move || (bits() >> 11) as f64 / (1u64 << 53) as f64;
        let mut expect = vec![1.0f32; 16 * 90];
        let mut points = Vec::new();
        for _ in 0..5_000 + 37 {
            let (row, col) = ((next() * 16.0) as usize, (next() * 90.0) as usize);
            let p = point_in_cell(row, col, next(), next(), 0.3 + 120.0 * next());
            let e = &mut expect[row * 90 + col];
            *e = e.min((p.length() / 100.0).min(1.0));
            points.push(p);
        }
        let img = project(&points, &cfg()).unwrap();
        for (got, want) in img.as_slice().iter().zip(&expect) {
            assert!((got - want).abs() < 1e-5, "{got} vs {want}");
        }
    }

    /// VLP-16 rays (1800 azimuth steps x 16 lasers, azimuth-major, as the simulator's).
    fn vlp16() -> Arc<[Vec3]> {
        (0..1800)
            .flat_map(|a| {
                let az = TAU * f64::from(a) / 1800.0;
                (0..16).map(move |ch| dir(az, (-15.0 + 2.0 * f64::from(ch)).to_radians()).as_vec3())
            })
            .collect()
    }

    /// A scan of `rays` whose ray `i` returns at `range(i)` (none when it gives `None`).
    fn scan_of(rays: &Arc<[Vec3]>, pose: Pose, range: impl Fn(usize) -> Option<f32>) -> Scan {
        let (mut points_body, mut ray_of_point) = (Vec::new(), Vec::new());
        for (i, d) in rays.iter().enumerate() {
            if let Some(r) = range(i) {
                points_body.push(*d * r);
                ray_of_point.push(i as u32);
            }
        }
        Scan {
            stamp_s: 0.0,
            pose,
            points_body,
            max_range_m: 100.0,
            rays: Some(planning::ScanRays {
                directions_body: Arc::clone(rays),
                ray_of_point,
            }),
        }
    }

    #[test]
    fn the_vlp16_table_leaves_only_the_rays_on_column_edges_to_the_kernel() {
        let t = RayTable::new(vlp16(), &cfg());
        let by_angle = t.cells().iter().filter(|&&c| c == BY_ANGLE).count();
        // Every 20th azimuth step (4 deg / 0.2 deg) lies exactly on a column edge.
        assert_eq!(by_angle, 90 * 16);
        assert!(t.cells().iter().all(|&c| c == BY_ANGLE || c < 16 * 90));
    }

    /// Ranges from 0 (a degenerate return) to beyond the maximum, NaN, and a fraction
    /// `silent` of rays without a return.
    fn test_ranges(n: usize, silent: f32, seed: u64) -> Vec<Option<f32>> {
        let mut bits = xorshift(seed);
        let mut next = move || (bits() >> 40) as f32 / (1u64 << 24) as f32;
        (0..n)
            .map(|i| match i % 97 {
                0 => Some(0.0),
                1 => Some(1e-4),
                2 => Some(150.0),
                3 => Some(f32::NAN),
                _ => (next() >= silent).then(|| 0.3 + 99.0 * next()),
            })
            .collect()
    }

    #[test]
    fn a_scan_with_every_ray_returned_bins_by_runs_to_the_image_of_the_angle_kernel() {
        let rays = vlp16();
        for seed in [1u64, 0x2545_f491_4f6c_dd1d, 77] {
            let ranges = test_ranges(rays.len(), 0.0, seed);
            let pose = Pose::new(DVec3::new(-1.0, 4.0, 0.5), -2.0);
            let scan = Arc::new(scan_of(&rays, pose, |i| ranges[i]));
            assert_eq!(scan.points_body.len(), rays.len());
            let mut w = Window::new(cfg()).unwrap();
            w.push(Arc::clone(&scan));
            let by_runs = w.stack(&pose);
            let by_angle = Projector::new(cfg()).unwrap().project_scan(&scan, &pose);
            assert!(
                same_bits(by_runs[0].as_slice(), by_angle.as_slice()),
                "seed {seed}"
            );
            assert_eq!(w.table.as_ref().map(RayTable::group), Some(16));
            // Each level the CPU runs, not only the widest the window picks.
            let proj = w.projector();
            let table = w.table.as_ref().unwrap();
            let runs = table.binning_runs().unwrap();
            for simd in Simd::available() {
                let mut cells = vec![proj.max_range2_m2; 16 * 90 + 1];
                let (mut r2, mut rest) = (Vec::new(), Vec::new());
                let points = &scan.points_body;
                proj.bin_every_ray_on(simd, points, table, runs, &mut cells, &mut r2, &mut rest);
                let mut image = vec![0f32; 16 * 90];
                proj.finish(&cells, &mut image);
                assert!(
                    same_bits(&image, by_angle.as_slice()),
                    "seed {seed}, {simd:?}"
                );
            }
        }
    }

    /// A sensor of 8 lasers (every other VLP-16 row) and 1800 azimuths: groups of 8 rays,
    /// which the runs' minimum takes by its general path (not the 16- or 32-ray one).
    #[test]
    fn a_scan_in_groups_of_eight_rays_bins_by_runs_to_the_image_of_the_angle_kernel() {
        let rays: Arc<[Vec3]> = (0..1800)
            .flat_map(|a| {
                let az = TAU * f64::from(a) / 1800.0;
                (0..8).map(move |ch| dir(az, (-15.0 + 4.0 * f64::from(ch)).to_radians()).as_vec3())
            })
            .collect();
        let ranges = test_ranges(rays.len(), 0.0, 5);
        let pose = Pose::new(DVec3::new(2.0, 1.0, 0.5), 1.0);
        let scan = Arc::new(scan_of(&rays, pose, |i| ranges[i]));
        let mut w = Window::new(cfg()).unwrap();
        w.push(Arc::clone(&scan));
        let by_runs = w.stack(&pose);
        let table = w.table.as_ref().unwrap();
        assert_eq!(table.group(), 8);
        assert!(table.binning_runs().is_some());
        let by_angle = Projector::new(cfg()).unwrap().project_scan(&scan, &pose);
        assert!(same_bits(by_runs[0].as_slice(), by_angle.as_slice()));
    }

    #[test]
    fn a_window_bins_by_ray_to_the_image_of_the_angle_kernel() {
        let rays = vlp16();
        let pose = Pose::new(DVec3::new(3.0, -2.0, 1.0), 0.4);
        // A tenth of rays silent: the scatter path.
        let ranges = test_ranges(rays.len(), 0.1, 0x2545_f491_4f6c_dd1d);
        let scan = Arc::new(scan_of(&rays, pose, |i| ranges[i]));
        let mut w = Window::new(cfg()).unwrap();
        w.push(Arc::clone(&scan));
        let by_ray = w.stack(&pose);
        let by_angle = Projector::new(cfg()).unwrap().project_scan(&scan, &pose);
        assert!(by_ray[0].as_slice() == by_angle.as_slice());
        assert!(by_ray[0].as_slice().iter().filter(|&&v| v < 1.0).count() > 1400);
        // A ray list shorter than the points is not trusted: the scan is binned by angle.
        let mut short = (*scan).clone();
        if let Some(r) = short.rays.as_mut() {
            r.ray_of_point.truncate(100);
        }
        let mut w2 = Window::new(cfg()).unwrap();
        w2.push(Arc::new(short));
        assert!(w2.stack(&pose)[0].as_slice() == by_angle.as_slice());
        // The table is kept for the same sensor and rebuilt for another one.
        let first = w.table.as_ref().map(|t| t.cells().as_ptr());
        w.stack(&pose);
        assert_eq!(w.table.as_ref().map(|t| t.cells().as_ptr()), first);
        let other: Arc<[Vec3]> = rays.iter().map(|d| -*d).collect();
        w.push(Arc::new(scan_of(&other, pose, |i| ranges[i])));
        w.stack(&pose);
        assert!(w.table.as_ref().is_some_and(|t| t.is_for(&other)));
    }

    /// Equal bit for bit (NaN payloads and the sign of zero included).
    fn same_bits(a: &[f32], b: &[f32]) -> bool {
        a.len() == b.len() && a.iter().zip(b).all(|(x, y)| x.to_bits() == y.to_bits())
    }

    /// The scatter the kernel's runs replace: one cell update per point.
    fn scatter_per_point(proj: &Projector, points: &[Vec3], m: Option<&Motion>) -> Vec<f32> {
        let mut cells = vec![1e4f32; 16 * 90 + 1];
        for &p in points {
            let (i, d) = proj.cell::<false>(m.map_or(p, |m| m.apply(p)));
            keep_nearer(&mut cells[i as usize], d);
        }
        cells
    }

    #[test]
    fn the_angle_kernels_lane_runs_give_the_per_point_scatters_bits_in_any_order() {
        let proj = Projector::new(cfg()).unwrap();
        let mut bits = xorshift(0x2545_f491_4f6c_dd1d);
        let mut next = move || (bits() >> 40) as f32 / (1u64 << 24) as f32;
        let tube = |d: Vec3| d * (2.5 / (d.y * d.y + d.z * d.z).sqrt()).min(40.0);
        let scan: Vec<Vec3> = vlp16().iter().map(|&d| tube(d)).collect();
        // Every ray in order (runs last ~20 steps), rays missing (lanes shift off their
        // lasers: point by point), reversed, random points (a new cell nearly every point),
        // and a mix, with partial batches and odd points.
        let mut gappy: Vec<Vec3> = scan.iter().copied().filter(|_| next() > 0.1).collect();
        // Odd points: zero, NaN, infinite, and finite with an infinite squared range in a
        // real cell; in whole chunks of the scan (through the lanes), of the gappy scan (point
        // by point), and in the tail.
        let odd = [
            Vec3::ZERO,
            Vec3::NAN,
            Vec3::INFINITY,
            Vec3::new(1e20, 0.0, 0.0),
        ];
        let mut odd_scan = scan.clone();
        for (k, p) in odd.iter().enumerate() {
            gappy.insert(1000 + 37 * k, *p);
            odd_scan[1000 + 37 * k] = *p;
        }
        gappy.truncate(gappy.len() - gappy.len() % LANES);
        gappy.extend(odd);
        odd_scan.extend(odd);
        // A batch by lanes that ends in a partial chunk (28,795 = 112 batches + 123 points),
        // its 11 tail points pulled nearer, so that each is its cell's nearest.
        let mut lanes_and_tail = scan[..28_795].to_vec();
        for p in &mut lanes_and_tail[28_784..] {
            *p *= 0.5;
        }
        let lanes_and_tail = &lanes_and_tail[..];
        let reversed: Vec<Vec3> = scan.iter().rev().copied().collect();
        let random: Vec<Vec3> = (0..2 * BATCH + 7)
            .map(|_| Vec3::new(next() - 0.5, next() - 0.5, 0.2 * next() - 0.1) * 60.0)
            .collect();
        let motion = Motion::between(
            &Pose::new(DVec3::new(1.0, 2.0, 0.5), 0.3),
            &Pose::new(DVec3::new(1.3, 2.05, 0.5), 0.26),
        );
        // Batches by lanes, then point by point, then by lanes again (held runs across).
        let mixed: Vec<Vec3> = (scan[..4100].iter())
            .chain(&gappy[..3000])
            .chain(&scan[9000..])
            .copied()
            .collect();
        // The lanes are taken where the test means them to be: on every batch of the scan in
        // ray order (the odd points' batch and the partial last one too), on none of the
        // random points'.
        let lane_batches = |points: &[Vec3], m: Option<&Motion>| -> (usize, usize) {
            let batches: Vec<_> = points.chunks(BATCH).collect();
            let by_lanes = (batches.iter())
                .filter(|b| {
                    let idx: Vec<u32> = (b.iter())
                        .map(|&p| proj.cell::<false>(m.map_or(p, |m| m.apply(p))).0)
                        .collect();
                    lanes_end(&idx) > 0
                })
                .count();
            (by_lanes, batches.len())
        };
        for m in [None, motion.as_ref()] {
            for points in [&scan[..], &odd_scan[..28_800], lanes_and_tail, &reversed] {
                let (by_lanes, all) = lane_batches(points, m);
                assert_eq!(
                    by_lanes,
                    all,
                    "{} points, moved {}",
                    points.len(),
                    m.is_some()
                );
            }
            assert_eq!(lane_batches(&random, m).0, 0);
        }
        for points in [
            &scan[..],
            &odd_scan,
            lanes_and_tail,
            &gappy,
            &reversed,
            &random,
            &mixed,
        ] {
            for m in [None, motion.as_ref()] {
                let want = scatter_per_point(&proj, points, m);
                for simd in Simd::available() {
                    for lanes in [false, true] {
                        let mut got = vec![1e4f32; 16 * 90 + 1];
                        proj.bin_by_angle_on(simd, lanes, points, m, &mut got);
                        let n = points.len();
                        assert!(
                            same_bits(&got, &want),
                            "{simd:?}, lanes {lanes}, {n} points"
                        );
                    }
                }
            }
        }
    }

    #[test]
    fn the_dispatched_kernel_gives_the_portable_kernels_bits() {
        let proj = Projector::new(cfg()).unwrap();
        let mut bits = xorshift(0x9e37_79b9_7f4a_7c15);
        let mut next = move || (bits() >> 40) as f32 / (1u64 << 24) as f32 * 2.0 - 1.0;
        let mut points: Vec<Vec3> = (0..3 * BATCH + 11)
            .map(|_| Vec3::new(next(), next(), 0.3 * next()) * 120.0)
            .collect();
        points.extend([
            Vec3::ZERO,
            Vec3::NAN,
            Vec3::INFINITY,
            Vec3::new(-5.0, 0.0, 0.1),
        ]);
        let motion = Motion::between(
            &Pose::new(DVec3::new(1.0, 2.0, 0.5), 0.3),
            &Pose::new(DVec3::new(1.4, 2.1, 0.6), 0.25),
        );
        for m in [None, motion.as_ref()] {
            let n = 16 * 90 + 1;
            let mut b = vec![1e4f32; n];
            proj.bin_moved::<false>(false, &points, m, &mut b);
            // The episodes' level is the widest the tests run.
            assert_eq!(Simd::available().last(), Some(&Simd::best()));
            for simd in Simd::available() {
                for lanes in [false, true] {
                    let mut a = vec![1e4f32; n];
                    proj.bin_by_angle_on(simd, lanes, &points, m, &mut a);
                    assert!(same_bits(&a, &b), "{simd:?}, lanes {lanes}");
                }
            }
        }
    }

    #[test]
    fn both_floors_agree_on_their_domain() {
        let mut bits = xorshift(0x5851_f42d_4c95_7f2d);
        let mut samples: Vec<f32> = (0..100_000)
            .map(|_| f32::from_bits((bits() >> 33) as u32 % MAGIC.to_bits()))
            .collect();
        // Integers, and the floats either side of them, over the cell indices' range.
        for k in (0..2_000u32).chain([1 << 22, (1 << 23) - 1]) {
            let f = k as f32;
            samples.extend([f, f.next_down(), f.next_up()]);
        }
        samples.retain(|u| (0.0..MAGIC).contains(u));
        let portable: Vec<f32> = samples.iter().map(|&u| floor_at::<false>(u)).collect();
        let mut rounded: Vec<f32> = samples.iter().map(|&u| floor_at::<true>(u)).collect();
        // And as the AVX2 level compiles it (roundps, vectorised).
        #[cfg(target_arch = "x86_64")]
        #[target_feature(enable = "avx2")]
        fn floors_avx2(us: &[f32], out: &mut [f32]) {
            for (o, &u) in out.iter_mut().zip(us) {
                *o = floor_at::<true>(u);
            }
        }
        let mut levels = vec![rounded.clone()];
        #[cfg(target_arch = "x86_64")]
        if std::arch::is_x86_feature_detected!("avx2") {
            // SAFETY: the CPU has AVX2, detected just above.
            #[allow(unsafe_code)]
            unsafe {
                floors_avx2(&samples, &mut rounded)
            };
            levels.push(rounded);
        }
        for level in levels {
            for ((u, a), b) in samples.iter().zip(&level).zip(&portable) {
                assert_eq!(a.to_bits(), b.to_bits(), "{u}");
            }
        }
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(500))]

        /// A point at azimuth a and elevation e lands where the convention says, and the
        /// kernel agrees with the f64 reference functions.
        #[test]
        fn point_lands_in_its_cell((row, col, fa, fe, r) in point_strategy()) {
            let c = cfg();
            let p = point_in_cell(row, col, fa, fe, r);
            let pd = p.as_dvec3();
            prop_assert_eq!(column_of_azimuth(pd.y.atan2(pd.x), 90), col);
            prop_assert_eq!(row_of_elevation(pd.z.atan2(pd.x.hypot(pd.y)), &c), Some(row));
            let img = project(&[p], &c).unwrap();
            for rr in 0..16 {
                for cc in 0..90 {
                    let v = img.get(rr, cc);
                    if (rr, cc) == (row, col) {
                        prop_assert!((v - (r / 100.0) as f32).abs() < 1e-5);
                    } else {
                        prop_assert_eq!(v, 1.0);
                    }
                }
            }
        }

        /// Each cell keeps the nearest of its returns, whatever the order.
        #[test]
        fn cell_keeps_nearest_return(
            pts in prop::collection::vec(point_strategy(), 1..60),
            row in 0usize..16, col in 0usize..90,
        ) {
            // Half the points go to one shared cell so cells really collect several returns.
            let pts: Vec<_> = pts.into_iter().enumerate()
                .map(|(i, (r0, c0, fa, fe, rng))| if i % 2 == 0 { (row, col, fa, fe, rng) } else { (r0, c0, fa, fe, rng) })
                .collect();
            let points: Vec<Vec3> = pts.iter().map(|&(r, c, fa, fe, rng)| point_in_cell(r, c, fa, fe, rng)).collect();
            let img = project(&points, &cfg()).unwrap();
            let mut expect = vec![1.0f32; 16 * 90];
            for (&(r, c, ..), p) in pts.iter().zip(&points) {
                let e = &mut expect[r * 90 + c];
                *e = e.min(p.length() / 100.0);
            }
            for (got, want) in img.as_slice().iter().zip(&expect) {
                prop_assert!((got - want).abs() < 1e-5, "{} vs {}", got, want);
            }
            let mut rev = points.clone();
            rev.reverse();
            prop_assert_eq!(project(&rev, &cfg()).unwrap(), img);
        }

        /// Rolling by k columns equals projecting the points rotated by k x 4 deg.
        #[test]
        fn roll_equals_rotating_points(
            pts in prop::collection::vec(point_strategy(), 0..80),
            k in -90i32..=90,
        ) {
            let points: Vec<Vec3> = pts.iter().map(|&(r, c, fa, fe, rng)| point_in_cell(r, c, fa, fe, rng)).collect();
            let angle = k as f64 * 4f64.to_radians();
            let (s, c) = angle.sin_cos();
            let rotated: Vec<Vec3> = points
                .iter()
                .map(|p| {
                    let p = p.as_dvec3();
                    DVec3::new(c * p.x - s * p.y, s * p.x + c * p.y, p.z).as_vec3()
                })
                .collect();
            let a = project(&points, &cfg()).unwrap().roll_columns(k);
            let b = project(&rotated, &cfg()).unwrap();
            for (x, y) in a.as_slice().iter().zip(b.as_slice()) {
                prop_assert!((x - y).abs() < 1e-5, "{} vs {}", x, y);
            }
        }

        /// The stacked image of an older scan equals projecting its points moved into the
        /// current frame through the world (the fused f32 motion matches the f64 chain).
        #[test]
        fn old_scan_matches_world_round_trip(
            pts in prop::collection::vec(point_strategy(), 1..40),
            (x, y, yaw) in (-50.0..50.0f64, -50.0..50.0f64, -4.0..4.0f64),
            (dx, dy, dz, dyaw) in (-0.5..0.5f64, -0.5..0.5f64, -0.2..0.2f64, -0.2..0.2f64),
        ) {
            let scan_pose = Pose::new(DVec3::new(x, y, 1.0), yaw);
            let cur = Pose::new(DVec3::new(x + dx, y + dy, 1.0 + dz), yaw + dyaw);
            // Points chosen in cells of the current frame, then expressed in the scan's frame.
            let in_cur: Vec<Vec3> = pts.iter().map(|&(r, c, fa, fe, rng)| point_in_cell(r, c, fa, fe, rng.max(5.0))).collect();
            let in_scan: Vec<Vec3> = in_cur
                .iter()
                .map(|p| scan_pose.body_from_world(cur.world_from_body(p.as_dvec3())).as_vec3())
                .collect();
            let scan = Scan { stamp_s: 0.0, pose: scan_pose, points_body: in_scan, max_range_m: 100.0, rays: None };
            let proj = Projector::new(cfg()).unwrap();
            let a = proj.project_scan(&scan, &cur);
            let b = proj.project(&in_cur);
            for (u, v) in a.as_slice().iter().zip(b.as_slice()) {
                prop_assert!((u - v).abs() < 1e-4, "{} vs {}", u, v);
            }
        }
    }
}
