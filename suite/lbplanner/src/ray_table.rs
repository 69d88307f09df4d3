//! The range-image cell of each ray of a sensor, so that a scan naming its rays is binned by
//! index, with no trigonometry per point; rays within a hair of a cell edge stay with the kernel.
//!
//! A spinning LiDAR fires its lasers in groups (the VLP-16: 16 lasers per azimuth step), and
//! neighbouring groups mostly fall in the same cells. The table finds that period and cuts the
//! rays into runs of groups whose rays share their cells channel for channel, so a scan with a
//! return on every ray is binned by a vector minimum over each run (no scatter per point).

use std::f64::consts::{PI, TAU};
use std::sync::Arc;

use glam::Vec3;
use planning::wrap_angle;

use crate::range_image::RangeImageConfig;

/// Marks a ray the angle kernel must bin (it lies within [`EDGE_MARGIN_RAD`] of a cell edge).
pub(crate) const BY_ANGLE: u32 = u32::MAX;

/// How far from every cell edge a ray must lie to be binned by index [rad]: ten times the
/// kernel's arctangent error (1e-5 rad), far above the f32 rounding of a point on the ray
/// (~1e-7 rad), so the kernel and the table agree on every ray the table bins.
pub(crate) const EDGE_MARGIN_RAD: f64 = 1e-4;

/// Per ray of one sensor: its cell `row * cols + col`, the trash index `rows * cols` (outside
/// the vertical field of view), or [`BY_ANGLE`].
#[derive(Debug, Clone)]
pub(crate) struct RayTable {
    directions: Arc<[Vec3]>,
    cells: Vec<u32>,
    /// Rays per group (the period of `cells`; 1 when none was found).
    group: usize,
    /// Consecutive groups whose rays have the same cells, channel for channel.
    runs: Vec<Run>,
}

/// Groups `first_group..first_group + groups` of a [`RayTable`]: ray `g * group + c` of the
/// run has the cell of ray `first_group * group + c`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) struct Run {
    /// The run's first group.
    pub(crate) first_group: u32,
    /// Groups in the run (at least 1).
    pub(crate) groups: u32,
}

/// The longest group period tried [rays] (a 128-laser sensor).
const MAX_GROUP: usize = 128;

/// The period of `cells` in rays: the smallest `g` dividing the ray count for which the most
/// rays have the cell of the ray `g` before them (1 if no period repeats a quarter of them).
fn group_period(cells: &[u32]) -> usize {
    let n = cells.len();
    let mut best = (1, 0usize);
    for g in 1..=MAX_GROUP.min(n / 2) {
        if !n.is_multiple_of(g) {
            continue;
        }
        let same = cells
            .iter()
            .zip(&cells[g..])
            .filter(|(a, b)| a == b)
            .count();
        if same > best.1 {
            best = (g, same);
        }
    }
    if best.1 * 4 >= n { best.0 } else { 1 }
}

/// Cuts `cells` (whole groups of `group` rays) into runs of groups with equal cells.
fn runs_of(cells: &[u32], group: usize) -> Vec<Run> {
    let mut runs: Vec<Run> = Vec::new();
    let groups: Vec<&[u32]> = cells.chunks_exact(group).collect();
    for (g, rays) in groups.iter().enumerate() {
        match runs.last_mut() {
            Some(run) if groups[run.first_group as usize] == *rays => run.groups += 1,
            _ => runs.push(Run {
                first_group: g as u32,
                groups: 1,
            }),
        }
    }
    runs
}

/// Distance from `u` to the nearest integer.
fn to_integer(u: f64) -> f64 {
    (u - u.round()).abs()
}

impl RayTable {
    /// The table of `directions` (unit rays, body frame) in the geometry `cfg`.
    pub(crate) fn new(directions: Arc<[Vec3]>, cfg: &RangeImageConfig) -> Self {
        let trash = (cfg.rows * cfg.cols) as u32;
        let width_rad = cfg.column_width_rad();
        let spacing_rad = cfg.row_spacing_rad();
        let el_min_rad = cfg.elevation_min_deg.to_radians();
        let cells = directions
            .iter()
            .map(|d| {
                let d = d.as_dvec3();
                let rho = d.x.hypot(d.y);
                if !(d.is_finite() && rho > 0.0) {
                    return BY_ANGLE;
                }
                let u_col = (wrap_angle(d.y.atan2(d.x)) + PI) / TAU * cfg.cols as f64;
                let u_row = (d.z.atan2(rho) - el_min_rad) / spacing_rad + 0.5;
                // An azimuth error of e moves the point rho * e sideways: the margin is in
                // arc length on the unit sphere, so rays near the poles go to the kernel.
                let col_clear = to_integer(u_col) * width_rad * rho >= EDGE_MARGIN_RAD;
                let row_clear = to_integer(u_row) * spacing_rad >= EDGE_MARGIN_RAD;
                if !(col_clear && row_clear) {
                    return BY_ANGLE;
                }
                if !(u_row >= 0.0 && u_row < cfg.rows as f64) {
                    return trash;
                }
                let col = (u_col.floor() as usize) % cfg.cols;
                (u_row.floor() as usize * cfg.cols + col) as u32
            })
            .collect::<Vec<u32>>();
        let group = group_period(&cells);
        let runs = runs_of(&cells, group);
        RayTable {
            directions,
            cells,
            group,
            runs,
        }
    }

    /// True when this is the table of that very ray set (the same shared allocation).
    pub(crate) fn is_for(&self, directions: &Arc<[Vec3]>) -> bool {
        Arc::ptr_eq(&self.directions, directions)
    }

    /// The cells, indexed by ray.
    pub(crate) fn cells(&self) -> &[u32] {
        &self.cells
    }

    /// Rays per group.
    pub(crate) fn group(&self) -> usize {
        self.group
    }

    /// The runs of groups with equal cells, in ray order, covering every ray.
    #[cfg(test)]
    pub(crate) fn runs(&self) -> &[Run] {
        &self.runs
    }

    /// The runs, when they are long enough to bin by (the VLP-16: 180 runs over 28,800 rays);
    /// `None` for a sensor whose groups hardly repeat, which keeps the scatter.
    pub(crate) fn binning_runs(&self) -> Option<&[Run]> {
        (self.runs.len() * 4 <= self.cells.len()).then_some(&self.runs[..])
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn dir(az_deg: f64, el_deg: f64) -> Vec3 {
        let (a, e) = (az_deg.to_radians(), el_deg.to_radians());
        glam::DVec3::new(e.cos() * a.cos(), e.cos() * a.sin(), e.sin()).as_vec3()
    }

    #[test]
    fn the_vlp16_is_found_in_groups_of_16_and_cut_at_every_column_edge() {
        let dirs: Arc<[Vec3]> = (0..1800)
            .flat_map(|a| {
                (0..16).map(move |ch| dir(f64::from(a) * 0.2, -15.0 + 2.0 * f64::from(ch)))
            })
            .collect();
        let t = RayTable::new(dirs, &RangeImageConfig::default());
        assert_eq!(t.group(), 16);
        // 90 columns of 19 steps inside, and the 90 steps on the column edges alone.
        assert_eq!(t.runs().len(), 180);
        let mut next = 0;
        for run in t.runs() {
            assert_eq!(run.first_group, next, "runs cover every group in order");
            next += run.groups;
            let first = run.first_group as usize * 16;
            for g in 0..run.groups as usize {
                assert_eq!(
                    t.cells()[first..first + 16],
                    t.cells()[first + 16 * g..first + 16 * (g + 1)]
                );
            }
            assert!(run.groups == 19 || (run.groups == 1 && t.cells()[first] == BY_ANGLE));
        }
        assert_eq!(next, 1800);
    }

    #[test]
    fn a_ray_set_without_a_period_is_one_ray_per_group() {
        // Channel-major: consecutive rays share cells, so runs still form, one ray wide.
        let dirs: Arc<[Vec3]> = (0..16)
            .flat_map(|ch| {
                (0..1800).map(move |a| dir(f64::from(a) * 0.2, -15.0 + 2.0 * f64::from(ch)))
            })
            .collect();
        let t = RayTable::new(dirs, &RangeImageConfig::default());
        assert_eq!(t.group(), 1);
        assert_eq!(t.runs().iter().map(|r| r.groups).sum::<u32>(), 28_800);
        assert!(t.runs().len() < 16 * 90 * 2 + 16);
    }

    #[test]
    fn rays_on_or_near_edges_go_to_the_kernel_and_the_rest_to_their_cell() {
        let cfg = RangeImageConfig::default();
        let dirs: Arc<[Vec3]> = vec![
            // On a column edge (azimuth 0 is column 45's left edge), and 0.003 deg off it.
            dir(0.0, 1.0),
            dir(0.003, 1.0),
            // Well inside column 45, rows 8 (+1 deg) and 0 (-15 deg).
            dir(2.0, 1.0),
            dir(2.0, -15.0),
            // On the edge between rows 7 and 8 (0 deg), and far outside the field of view.
            dir(2.0, 0.0),
            dir(2.0, -41.0),
            // Straight up (no azimuth) and a zero vector.
            Vec3::Z,
            Vec3::ZERO,
        ]
        .into();
        let t = RayTable::new(Arc::clone(&dirs), &cfg);
        assert!(t.is_for(&dirs));
        assert!(!t.is_for(&Arc::from(dirs.to_vec())));
        let trash = 16 * 90;
        assert_eq!(
            t.cells(),
            &[
                BY_ANGLE,
                BY_ANGLE,
                8 * 90 + 45,
                45,
                BY_ANGLE,
                trash,
                BY_ANGLE,
                BY_ANGLE
            ]
        );
    }
}
