//! Octant labels for the policy's training targets, from an expert plan's candidate paths, and
//! the augmentation that rolls the range images and rotates the paths together.
//!
//! A candidate is *viable* when it is still collision-free past the cut-off `delta_max_m`
//! from the robot; the expert only reports collision-free paths, so that means its polyline arc
//! length (measured from its first waypoint; `length_m` is not trusted) reaches `delta_max_m`.
//! Its direction is robot -> the point at arc length `delta_max_m`, in the body frame. Each
//! octant keeps its best-gain viable path (ties: smallest |azimuth offset|, then smallest
//! |elevation|, then the offsets' values, so the result never depends on candidate order).
//! Scores: best kept gain 1, lowest kept 0.5, linear between (all 1 when the kept gains are
//! equal or only one octant is kept); octants without a path score 0 with offsets 0.

use std::cmp::Ordering;
use std::f64::consts::{FRAC_PI_4, FRAC_PI_8, TAU};

use glam::DVec3;
use planning::{CandidatePath, Pose, Waypoint, wrap_angle};
use serde::{Deserialize, Serialize};

use crate::range_image::{RangeImage, WINDOW_LEN};

/// Number of octants.
pub const OCTANTS: usize = 8;

/// Arc length a path may fall short of `delta_max_m` by and still count as reaching it [m]
/// (summing segment lengths of an exactly 2 m path can give 1.9999999...).
const ARC_TOLERANCE_M: f64 = 1e-6;

/// One of the 8 azimuth sectors: axis `k` at `k * 45` deg counter-clockwise from ahead,
/// covering azimuths `[axis - pi/8, axis + pi/8)`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize)]
pub struct Octant(u8);

impl Octant {
    /// All octants in index order.
    pub const ALL: [Octant; OCTANTS] = [
        Octant(0),
        Octant(1),
        Octant(2),
        Octant(3),
        Octant(4),
        Octant(5),
        Octant(6),
        Octant(7),
    ];

    /// Octant `index` (0..8).
    pub fn new(index: usize) -> Option<Octant> {
        (index < OCTANTS).then_some(Octant(index as u8))
    }

    /// Index 0..8 (into scores and offsets).
    pub fn index(self) -> usize {
        self.0 as usize
    }

    /// Azimuth of the axis in the body frame, `k * pi/4` wrapped to `(-pi, pi]` [rad].
    pub fn axis_rad(self) -> f64 {
        wrap_angle(self.0 as f64 * FRAC_PI_4)
    }

    /// The octant a body-frame azimuth falls in (nearest axis; a boundary goes to the
    /// counter-clockwise octant).
    pub fn of_azimuth(azimuth_rad: f64) -> Octant {
        let k = (azimuth_rad / FRAC_PI_4 + 0.5).floor();
        Octant((k.rem_euclid(OCTANTS as f64) as usize % OCTANTS) as u8)
    }

    /// This octant turned by `m` octants counter-clockwise.
    pub fn rotated(self, m: i32) -> Octant {
        Octant(((self.0 as i64 + m as i64).rem_euclid(OCTANTS as i64)) as u8)
    }
}

/// Labelling parameters.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct LabelConfig {
    /// Cut-off distance delta_max [m]: a path is viable when it is collision-free (reported)
    /// at least this far, and its direction is taken at this arc length. 2.0 m: the policy
    /// flies 2 m per decision, so a viable label is a direction it can actually fly.
    pub delta_max_m: f64,
    /// Largest augmentation shift |k| in columns (20 = +-80 deg at 4 deg per column).
    pub max_shift_columns: u32,
}

impl Default for LabelConfig {
    fn default() -> Self {
        LabelConfig {
            delta_max_m: 2.0,
            max_shift_columns: 20,
        }
    }
}

impl LabelConfig {
    /// Checks the configuration.
    pub fn validate(&self) -> Result<(), LabelError> {
        if !(self.delta_max_m > 0.0 && self.delta_max_m.is_finite()) {
            return Err(LabelError::Config {
                field: "delta_max_m",
                reason: "must be finite and > 0".into(),
            });
        }
        Ok(())
    }
}

/// The training targets of one sample.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct OctantLabels {
    /// Score per octant: 0 without a viable path, else in [0.5, 1] (best gain 1).
    pub scores: [f32; OCTANTS],
    /// Per octant `[azimuth - axis (wrapped, |.| <= pi/8), elevation]` of its kept path [rad];
    /// zeros without a path.
    pub offsets: [[f32; 2]; OCTANTS],
}

/// Why labels could not be made.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum LabelError {
    /// A candidate has a non-finite gain or waypoint.
    #[error("candidate {0} has a non-finite gain or waypoint")]
    NonFiniteCandidate(usize),
    /// The robot pose is not finite.
    #[error("the robot pose is not finite")]
    NonFinitePose,
    /// The augmentation shift is beyond `max_shift_columns`.
    #[error("augmentation shift {k} columns is beyond +-{max}")]
    ShiftOutOfRange {
        /// Requested shift.
        k: i32,
        /// Allowed maximum.
        max: u32,
    },
    /// The images of a stack do not share one non-empty geometry.
    #[error("the range images of the stack differ in size or have no columns")]
    ImageMismatch,
    /// A configuration field out of range.
    #[error("label configuration: `{field}` {reason}")]
    Config {
        /// The offending field.
        field: &'static str,
        /// What the field must satisfy.
        reason: String,
    },
}

/// The point at arc length `s_m` along the polyline, or `None` if it is shorter.
fn point_at_arc_length(waypoints: &[Waypoint], s_m: f64) -> Option<DVec3> {
    let mut acc_m = 0.0;
    for w in waypoints.windows(2) {
        let (a, b) = (w[0].position_m, w[1].position_m);
        let seg_m = (b - a).length();
        if acc_m + seg_m >= s_m {
            let f = if seg_m > 0.0 {
                ((s_m - acc_m) / seg_m).clamp(0.0, 1.0)
            } else {
                0.0
            };
            return Some(a + (b - a) * f);
        }
        acc_m += seg_m;
    }
    let last = waypoints.last()?;
    (waypoints.len() >= 2 && acc_m >= s_m - ARC_TOLERANCE_M).then_some(last.position_m)
}

/// The body-frame `(azimuth, elevation)` [rad] of a viable candidate (robot -> its point at
/// arc length `delta_max_m`), or `None` when it is not viable (shorter than `delta_max_m`) or
/// its point is straight above or below the robot (no azimuth).
pub fn candidate_direction(
    candidate: &CandidatePath,
    pose: &Pose,
    delta_max_m: f64,
) -> Option<(f64, f64)> {
    let p = point_at_arc_length(&candidate.waypoints, delta_max_m)?;
    let d = pose.body_from_world(p);
    let rho_m = d.x.hypot(d.y);
    (rho_m > 1e-9).then(|| (d.y.atan2(d.x), d.z.atan2(rho_m)))
}

/// What labelling needs of one candidate path, the form datasets store: its body-frame
/// direction at arc length `delta_max_m` and its gain. Rotating the robot's view about the
/// vertical axis turns `azimuth_rad` and leaves the rest, so augmentation needs no more.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct CandidateRecord {
    /// Body-frame azimuth of the path's point at `delta_max_m` [rad] (0 when not viable).
    pub azimuth_rad: f64,
    /// Body-frame elevation of that point [rad] (0 when not viable).
    pub elevation_rad: f64,
    /// The expert's expected gain for the path (planner units).
    pub gain: f64,
    /// The path reaches `delta_max_m` (see the module docs).
    pub viable: bool,
}

impl CandidateRecord {
    /// This record seen from a robot turned by `-angle_rad`: the direction turned by
    /// `angle_rad` counter-clockwise, wrapped to `(-pi, pi]`.
    pub fn rotated(self, angle_rad: f64) -> CandidateRecord {
        CandidateRecord {
            azimuth_rad: if self.viable {
                wrap_angle(self.azimuth_rad + angle_rad)
            } else {
                0.0
            },
            ..self
        }
    }
}

/// The records of an expert plan's candidates seen from `pose` (direction at `delta_max_m`).
pub fn candidate_records(
    candidates: &[CandidatePath],
    pose: &Pose,
    delta_max_m: f64,
) -> Result<Vec<CandidateRecord>, LabelError> {
    if !finite_pose(pose) {
        return Err(LabelError::NonFinitePose);
    }
    candidates
        .iter()
        .enumerate()
        .map(|(i, c)| {
            let finite = c.gain.is_finite()
                && c.waypoints
                    .iter()
                    .all(|w| w.position_m.is_finite() && w.yaw_rad.is_finite());
            if !finite {
                return Err(LabelError::NonFiniteCandidate(i));
            }
            Ok(match candidate_direction(c, pose, delta_max_m) {
                Some((azimuth_rad, elevation_rad)) => CandidateRecord {
                    azimuth_rad,
                    elevation_rad,
                    gain: c.gain,
                    viable: true,
                },
                None => CandidateRecord {
                    azimuth_rad: 0.0,
                    elevation_rad: 0.0,
                    gain: c.gain,
                    viable: false,
                },
            })
        })
        .collect()
}

/// A kept path of an octant.
#[derive(Debug, Clone, Copy)]
struct Kept {
    gain: f64,
    offsets: [f32; 2],
}

/// `Greater` when `a` should be kept over `b`: higher gain, then the order-free tie-breaks.
fn preference(a: &Kept, b: &Kept) -> Ordering {
    a.gain
        .total_cmp(&b.gain)
        .then_with(|| b.offsets[0].abs().total_cmp(&a.offsets[0].abs()))
        .then_with(|| b.offsets[1].abs().total_cmp(&a.offsets[1].abs()))
        .then_with(|| a.offsets[0].total_cmp(&b.offsets[0]))
        .then_with(|| a.offsets[1].total_cmp(&b.offsets[1]))
}

fn finite_pose(pose: &Pose) -> bool {
    pose.position_m.is_finite() && pose.yaw_rad.is_finite()
}

/// Labels an expert plan's candidates seen from `pose` (see the module docs).
pub fn label(
    candidates: &[CandidatePath],
    pose: &Pose,
    cfg: &LabelConfig,
) -> Result<OctantLabels, LabelError> {
    cfg.validate()?;
    label_records(&candidate_records(candidates, pose, cfg.delta_max_m)?)
}

/// Labels candidate records (the rule of the module docs; [`label`] is this on the records
/// of whole paths).
pub fn label_records(records: &[CandidateRecord]) -> Result<OctantLabels, LabelError> {
    let mut kept: [Option<Kept>; OCTANTS] = [None; OCTANTS];
    for (i, r) in records.iter().enumerate() {
        if !(r.gain.is_finite() && r.azimuth_rad.is_finite() && r.elevation_rad.is_finite()) {
            return Err(LabelError::NonFiniteCandidate(i));
        }
        if !r.viable {
            continue;
        }
        let o = Octant::of_azimuth(r.azimuth_rad);
        let off = wrap_angle(r.azimuth_rad - o.axis_rad()).clamp(-FRAC_PI_8, FRAC_PI_8);
        let k = Kept {
            gain: r.gain,
            offsets: [off as f32, r.elevation_rad as f32],
        };
        let slot = &mut kept[o.index()];
        if slot.is_none_or(|old| preference(&k, &old) == Ordering::Greater) {
            *slot = Some(k);
        }
    }
    let gains = kept.iter().flatten().map(|k| k.gain);
    let hi = gains.clone().fold(f64::NEG_INFINITY, f64::max);
    let lo = gains.fold(f64::INFINITY, f64::min);
    let mut labels = OctantLabels::default();
    for (o, k) in kept.iter().enumerate() {
        let Some(k) = k else { continue };
        // Halves first: the spread of two finite gains can overflow, their halves cannot.
        let spread = hi * 0.5 - lo * 0.5;
        let frac = if spread > 0.0 {
            ((k.gain * 0.5 - lo * 0.5) / spread).clamp(0.0, 1.0)
        } else {
            1.0
        };
        labels.scores[o] = (0.5 + 0.5 * frac) as f32;
        labels.offsets[o] = k.offsets;
    }
    Ok(labels)
}

/// The labels of `records` augmented by `k` columns of `cols` (the images rolled by `k`
/// columns see the world turned by `k * 360 / cols` deg counter-clockwise): the records turned
/// by that angle, relabelled. The image side is [`RangeImage::roll_columns`] with the same `k`.
pub fn augment_records(
    records: &[CandidateRecord],
    k: i32,
    cols: usize,
    cfg: &LabelConfig,
) -> Result<OctantLabels, LabelError> {
    if k.unsigned_abs() > cfg.max_shift_columns {
        return Err(LabelError::ShiftOutOfRange {
            k,
            max: cfg.max_shift_columns,
        });
    }
    if cols == 0 {
        return Err(LabelError::ImageMismatch);
    }
    let angle_rad = k as f64 * TAU / cols as f64;
    let turned: Vec<CandidateRecord> = records.iter().map(|r| r.rotated(angle_rad)).collect();
    label_records(&turned)
}

/// The candidates rotated by `angle_rad` (counter-clockwise) about the vertical axis through
/// the robot: positions turn about `pose.position_m`, headings turn by the same angle.
pub fn rotate_candidates(
    candidates: &[CandidatePath],
    pose: &Pose,
    angle_rad: f64,
) -> Vec<CandidatePath> {
    let (s, c) = angle_rad.sin_cos();
    let o = pose.position_m;
    candidates
        .iter()
        .map(|cand| CandidatePath {
            waypoints: cand
                .waypoints
                .iter()
                .map(|w| {
                    let d = w.position_m - o;
                    Waypoint {
                        position_m: o + DVec3::new(c * d.x - s * d.y, s * d.x + c * d.y, d.z),
                        yaw_rad: wrap_angle(w.yaw_rad + angle_rad),
                    }
                })
                .collect(),
            gain: cand.gain,
            length_m: cand.length_m,
        })
        .collect()
}

/// One augmented sample.
#[derive(Debug, Clone, PartialEq)]
pub struct Augmented {
    /// The stack rolled by `k` columns (newest first, as given).
    pub images: [RangeImage; WINDOW_LEN],
    /// The candidates rotated by `k` columns' worth of azimuth.
    pub candidates: Vec<CandidatePath>,
    /// Labels of the rotated candidates.
    pub labels: OctantLabels,
}

/// Augments a sample by `k` columns: rolls every image by `k` ([`RangeImage::roll_columns`])
/// and rotates the candidates by `k * 360 / cols` deg counter-clockwise about the robot's
/// vertical axis (4 deg per column by default), then relabels. Pure: same inputs, same output.
pub fn augment(
    images: &[RangeImage; WINDOW_LEN],
    candidates: &[CandidatePath],
    pose: &Pose,
    k: i32,
    cfg: &LabelConfig,
) -> Result<Augmented, LabelError> {
    if k.unsigned_abs() > cfg.max_shift_columns {
        return Err(LabelError::ShiftOutOfRange {
            k,
            max: cfg.max_shift_columns,
        });
    }
    let (rows, cols) = (images[0].rows(), images[0].cols());
    if cols == 0 || images.iter().any(|i| i.rows() != rows || i.cols() != cols) {
        return Err(LabelError::ImageMismatch);
    }
    let candidates = rotate_candidates(candidates, pose, k as f64 * TAU / cols as f64);
    let labels = label(&candidates, pose, cfg)?;
    Ok(Augmented {
        images: std::array::from_fn(|i| images[i].roll_columns(k)),
        candidates,
        labels,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::range_image::{RangeImageConfig, project};
    use glam::Vec3;
    use proptest::prelude::*;
    use std::f64::consts::{FRAC_PI_2, PI};

    fn wp(p: DVec3) -> Waypoint {
        Waypoint {
            position_m: p,
            yaw_rad: 0.0,
        }
    }

    fn path(points: &[DVec3], gain: f64) -> CandidatePath {
        let waypoints: Vec<_> = points.iter().copied().map(wp).collect();
        let length_m = waypoints
            .windows(2)
            .map(|w| (w[1].position_m - w[0].position_m).length())
            .sum();
        CandidatePath {
            waypoints,
            gain,
            length_m,
        }
    }

    /// A straight body-frame path of `len_m` along (az, el) from the robot, in the world.
    fn straight(pose: &Pose, az: f64, el: f64, len_m: f64, gain: f64) -> CandidatePath {
        let d = DVec3::new(el.cos() * az.cos(), el.cos() * az.sin(), el.sin());
        path(&[pose.position_m, pose.world_from_body(d * len_m)], gain)
    }

    #[test]
    fn octant_geometry() {
        assert_eq!(Octant::of_azimuth(0.0).index(), 0);
        assert_eq!(Octant::of_azimuth(FRAC_PI_2).index(), 2);
        assert_eq!(Octant::of_azimuth(-FRAC_PI_2).index(), 6);
        assert_eq!(Octant::of_azimuth(PI).index(), 4);
        assert_eq!(Octant::of_azimuth(-PI).index(), 4);
        assert_eq!(Octant::of_azimuth(FRAC_PI_8 - 1e-9).index(), 0);
        assert_eq!(Octant::of_azimuth(FRAC_PI_8 + 1e-9).index(), 1);
        assert_eq!(Octant::of_azimuth(-FRAC_PI_8 + 1e-9).index(), 0);
        assert_eq!(Octant::of_azimuth(-FRAC_PI_8 - 1e-9).index(), 7);
        assert!((Octant(2).axis_rad() - FRAC_PI_2).abs() < 1e-15);
        assert!((Octant(7).axis_rad() + FRAC_PI_4).abs() < 1e-15);
        assert_eq!(Octant(7).rotated(3), Octant(2));
        assert_eq!(Octant(1).rotated(-3), Octant(6));
        assert_eq!(Octant::new(8), None);
    }

    #[test]
    fn direction_is_taken_at_delta_max_along_a_bent_path() {
        let pose = Pose::new(DVec3::new(3.0, 4.0, 1.0), FRAC_PI_2);
        // Body: 1 m ahead, then 1 m left, then on: the point at 2 m is (1, 1, 0) -> 45 deg.
        let body = [
            DVec3::ZERO,
            DVec3::new(1.0, 0.0, 0.0),
            DVec3::new(1.0, 1.0, 0.0),
            DVec3::new(1.0, 5.0, 0.0),
        ];
        let world: Vec<_> = body.iter().map(|p| pose.world_from_body(*p)).collect();
        let c = path(&world, 3.0);
        let (az, el) = candidate_direction(&c, &pose, 2.0).unwrap();
        assert!((az - FRAC_PI_4).abs() < 1e-12 && el.abs() < 1e-12);
        let l = label(&[c], &pose, &LabelConfig::default()).unwrap();
        assert_eq!(l.scores, [0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0]);
        assert!(l.offsets[1][0].abs() < 1e-6);
    }

    #[test]
    fn short_paths_are_not_viable_and_exact_length_is() {
        let pose = Pose::default();
        let cfg = LabelConfig::default();
        let short = straight(&pose, 0.0, 0.0, 1.99, 10.0);
        let exact = path(
            &[
                DVec3::ZERO,
                DVec3::new(0.1, 0.7, 0.0),
                DVec3::new(0.2, 1.4, 0.0),
                DVec3::new(0.3, 2.1, 0.0),
            ],
            1.0,
        );
        let exact_len = exact.length_m;
        let scaled = CandidatePath {
            waypoints: exact
                .waypoints
                .iter()
                .map(|w| wp(w.position_m * (2.0 / exact_len)))
                .collect(),
            ..exact
        };
        let single = path(&[DVec3::new(5.0, 0.0, 0.0)], 50.0);
        let l = label(&[short, scaled, single], &pose, &cfg).unwrap();
        assert_eq!(l.scores, [0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 0.0]);
        assert_eq!(label(&[], &pose, &cfg).unwrap(), OctantLabels::default());
    }

    #[test]
    fn scores_are_linear_between_lowest_and_best() {
        let pose = Pose::new(DVec3::new(1.0, 1.0, 1.0), 0.3);
        let cfg = LabelConfig::default();
        let c = [
            straight(&pose, 0.0, 0.1, 5.0, 10.0),
            straight(&pose, FRAC_PI_2 + 0.1, -0.2, 5.0, 20.0),
            straight(&pose, PI, 0.0, 5.0, 15.0),
            straight(&pose, 0.05, 0.0, 5.0, 12.0), // beats the first in octant 0
        ];
        let l = label(&c, &pose, &cfg).unwrap();
        // Kept gains 12 (octant 0), 20 and 15: 15 scores 0.5 + 0.5 * 3 / 8.
        assert_eq!(l.scores, [0.5, 0.0, 1.0, 0.0, 0.6875, 0.0, 0.0, 0.0]);
        assert!((l.offsets[0][0] - 0.05).abs() < 1e-6 && l.offsets[0][1].abs() < 1e-6);
        assert!((l.offsets[2][0] - 0.1).abs() < 1e-6 && (l.offsets[2][1] + 0.2).abs() < 1e-6);
        // Equal gains: all 1; one octant: 1; huge opposite gains do not overflow.
        let eq = [
            straight(&pose, 0.0, 0.0, 3.0, 7.0),
            straight(&pose, -FRAC_PI_2, 0.0, 3.0, 7.0),
        ];
        assert_eq!(label(&eq, &pose, &cfg).unwrap().scores[0], 1.0);
        assert_eq!(label(&eq, &pose, &cfg).unwrap().scores[6], 1.0);
        let huge = [
            straight(&pose, 0.0, 0.0, 3.0, f64::MAX),
            straight(&pose, PI, 0.0, 3.0, -f64::MAX),
        ];
        let l = label(&huge, &pose, &cfg).unwrap();
        assert_eq!((l.scores[0], l.scores[4]), (1.0, 0.5));
    }

    #[test]
    fn bad_inputs_are_errors() {
        let pose = Pose::default();
        let cfg = LabelConfig::default();
        let mut c = straight(&pose, 0.0, 0.0, 3.0, f64::NAN);
        assert_eq!(
            label(
                &[straight(&pose, 0.0, 0.0, 3.0, 1.0), c.clone()],
                &pose,
                &cfg
            ),
            Err(LabelError::NonFiniteCandidate(1))
        );
        c.gain = 1.0;
        c.waypoints[1].position_m.x = f64::INFINITY;
        assert!(label(&[c], &pose, &cfg).is_err());
        let nan_pose = Pose::new(DVec3::splat(f64::NAN), 0.0);
        assert_eq!(label(&[], &nan_pose, &cfg), Err(LabelError::NonFinitePose));
        let bad = LabelConfig {
            delta_max_m: 0.0,
            ..cfg.clone()
        };
        assert!(label(&[], &pose, &bad).is_err());
        let imgs = std::array::from_fn(|_| RangeImage::empty(16, 90));
        assert!(matches!(
            augment(&imgs, &[], &pose, 21, &cfg),
            Err(LabelError::ShiftOutOfRange { k: 21, max: 20 })
        ));
        let mixed = [
            RangeImage::empty(16, 90),
            RangeImage::empty(16, 90),
            RangeImage::empty(16, 45),
        ];
        assert_eq!(
            augment(&mixed, &[], &pose, 1, &cfg),
            Err(LabelError::ImageMismatch)
        );
    }

    #[test]
    fn augment_by_zero_is_identity_and_rotates_headings() {
        let pose = Pose::new(DVec3::new(2.0, -1.0, 0.5), 1.0);
        let cfg = LabelConfig::default();
        let c = vec![straight(&pose, 0.3, 0.1, 4.0, 2.0)];
        let imgs: [RangeImage; 3] = std::array::from_fn(|i| {
            project(
                &[Vec3::new(3.0, i as f32, 0.1)],
                &RangeImageConfig::default(),
            )
            .unwrap()
        });
        let a = augment(&imgs, &c, &pose, 0, &cfg).unwrap();
        assert_eq!(a.images, imgs);
        assert_eq!(a.labels, label(&c, &pose, &cfg).unwrap());
        let b = augment(&imgs, &c, &pose, -5, &cfg).unwrap();
        let turned = -20f64.to_radians();
        assert!((b.candidates[0].waypoints[1].yaw_rad - turned).abs() < 1e-12);
        let (az, _) = candidate_direction(&b.candidates[0], &pose, 2.0).unwrap();
        assert!((az - (0.3 + turned)).abs() < 1e-9);
        assert_eq!(b.images[1], imgs[1].roll_columns(-5));
    }

    // ---- property tests ----

    fn pose_strategy() -> impl Strategy<Value = Pose> {
        (-50.0..50.0f64, -50.0..50.0f64, -5.0..5.0f64, -4.0..4.0f64)
            .prop_map(|(x, y, z, yaw)| Pose::new(DVec3::new(x, y, z), yaw))
    }

    /// Body-frame polylines from the robot: 1-4 segments of random direction and length, and a
    /// gain that is often tied with another's.
    fn candidates_strategy(pose: Pose) -> impl Strategy<Value = Vec<CandidatePath>> {
        let segment = (-PI..PI, -0.5..0.5f64, 0.2..2.5f64);
        let gain = prop_oneof![(-10.0..100.0f64), prop::sample::select(vec![1.0, 2.0, 5.0])];
        let cand = (prop::collection::vec(segment, 1..5), gain).prop_map(move |(segs, gain)| {
            let mut p = DVec3::ZERO;
            let mut pts = vec![pose.world_from_body(p)];
            for (az, el, len) in segs {
                p += DVec3::new(el.cos() * az.cos(), el.cos() * az.sin(), el.sin()) * len;
                pts.push(pose.world_from_body(p));
            }
            path(&pts, gain)
        });
        prop::collection::vec(cand, 0..16)
    }

    fn sample_strategy() -> impl Strategy<Value = (Pose, Vec<CandidatePath>)> {
        pose_strategy().prop_flat_map(|pose| (Just(pose), candidates_strategy(pose)))
    }

    /// True when no viable candidate lies within `margin` of an octant boundary.
    fn clear_of_boundaries(c: &[CandidatePath], pose: &Pose, margin: f64) -> bool {
        c.iter().all(|c| match candidate_direction(c, pose, 2.0) {
            Some((az, _)) => {
                let off = wrap_angle(az - Octant::of_azimuth(az).axis_rad());
                FRAC_PI_8 - off.abs() > margin
            }
            None => true,
        })
    }

    fn assert_shifted(a: &OctantLabels, b: &OctantLabels, m: usize) -> Result<(), TestCaseError> {
        for o in 0..OCTANTS {
            let r = (o + m) % OCTANTS;
            prop_assert_eq!(b.scores[r], a.scores[o], "octant {} -> {}", o, r);
            for j in 0..2 {
                prop_assert!((b.offsets[r][j] - a.offsets[o][j]).abs() < 1e-5);
            }
        }
        Ok(())
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(400))]

        /// Rotating all candidates by m x 45 deg shifts the scores by m octants and keeps the
        /// offsets.
        #[test]
        fn rotation_by_octants_shifts_labels((pose, cands) in sample_strategy(), m in -8i32..=8) {
            prop_assume!(clear_of_boundaries(&cands, &pose, 1e-6));
            let cfg = LabelConfig::default();
            let a = label(&cands, &pose, &cfg).unwrap();
            let rot = rotate_candidates(&cands, &pose, m as f64 * FRAC_PI_4);
            let b = label(&rot, &pose, &cfg).unwrap();
            assert_shifted(&a, &b, m.rem_euclid(8) as usize)?;
        }

        /// Rolling the images by 45 columns with the paths turned 180 deg shifts the labels by
        /// 4 octants, and the rolled image is the projection of the points turned 180 deg.
        #[test]
        fn half_turn_augmentation(
            (pose, cands) in sample_strategy(),
            pts in prop::collection::vec((-PI..PI, -0.25..0.25f64, 0.5..90.0f64), 0..200),
        ) {
            prop_assume!(clear_of_boundaries(&cands, &pose, 1e-6));
            let icfg = RangeImageConfig::default();
            let points: Vec<Vec3> = pts
                .iter()
                .map(|&(az, el, r)| (DVec3::new(el.cos() * az.cos(), el.cos() * az.sin(), el.sin()) * r).as_vec3())
                .collect();
            // Keep away from the cell edges (the kernel's 1e-5 rad error can flip those).
            let w = icfg.column_width_rad();
            let s = icfg.row_spacing_rad();
            let points: Vec<Vec3> = points.into_iter().filter(|p| {
                let p = p.as_dvec3();
                let u = (p.y.atan2(p.x) + PI) / w;
                let v = (p.z.atan2(p.x.hypot(p.y)) - icfg.elevation_min_deg.to_radians()) / s + 0.5;
                (u - u.round()).abs() > 1e-3 && (v - v.round()).abs() > 1e-3
            }).collect();
            let turned: Vec<Vec3> = points.iter().map(|p| Vec3::new(-p.x, -p.y, p.z)).collect();
            let img = project(&points, &icfg).unwrap();
            let imgs = [img.clone(), img.roll_columns(3), RangeImage::empty(16, 90)];
            let cfg = LabelConfig { max_shift_columns: 45, ..LabelConfig::default() };
            let aug = augment(&imgs, &cands, &pose, 45, &cfg).unwrap();
            prop_assert_eq!(&aug.images[0], &project(&turned, &icfg).unwrap());
            prop_assert_eq!(&aug.images[1], &imgs[1].roll_columns(45));
            assert_shifted(&label(&cands, &pose, &cfg).unwrap(), &aug.labels, 4)?;
        }

        /// Augmenting the stored records (what a dataset keeps of each path) gives the labels
        /// of augmenting the whole paths, for every shift in +-80 deg.
        #[test]
        fn records_augment_as_the_paths_do((pose, cands) in sample_strategy(), k in -20i32..=20) {
            let cfg = LabelConfig::default();
            let turn = k as f64 * TAU / 90.0;
            prop_assume!(clear_of_boundaries(&cands, &pose, 1e-6));
            prop_assume!(clear_of_boundaries(&rotate_candidates(&cands, &pose, turn), &pose, 1e-6));
            let imgs: [RangeImage; 3] = std::array::from_fn(|_| RangeImage::empty(16, 90));
            let whole = augment(&imgs, &cands, &pose, k, &cfg).unwrap().labels;
            let records = candidate_records(&cands, &pose, cfg.delta_max_m).unwrap();
            prop_assert_eq!(records.len(), cands.len());
            let stored = augment_records(&records, k, 90, &cfg).unwrap();
            prop_assert_eq!(stored.scores, whole.scores);
            for o in 0..OCTANTS {
                for j in 0..2 {
                    prop_assert!((stored.offsets[o][j] - whole.offsets[o][j]).abs() < 1e-5);
                }
            }
            prop_assert_eq!(label_records(&records).unwrap(), label(&cands, &pose, &cfg).unwrap());
        }

        /// Score and offset invariants, and independence of candidate order.
        #[test]
        fn label_invariants((pose, cands) in sample_strategy(), seed in any::<u64>()) {
            let cfg = LabelConfig::default();
            let l = label(&cands, &pose, &cfg).unwrap();
            // Reference: which octants hold a viable path, and the best gain overall.
            let mut viable = [false; OCTANTS];
            let mut best: Option<(f64, usize)> = None;
            for c in &cands {
                if let Some((az, _)) = candidate_direction(c, &pose, cfg.delta_max_m) {
                    let o = Octant::of_azimuth(az).index();
                    viable[o] = true;
                    if best.is_none_or(|(g, _)| c.gain > g) {
                        best = Some((c.gain, o));
                    }
                }
            }
            for ((&s, off), &v) in l.scores.iter().zip(&l.offsets).zip(&viable) {
                prop_assert!(s == 0.0 || (0.5..=1.0).contains(&s), "score {}", s);
                prop_assert_eq!(s > 0.0, v);
                prop_assert!(off[0].abs() as f64 <= FRAC_PI_8 + 1e-6);
                if !v {
                    prop_assert_eq!(*off, [0.0, 0.0]);
                }
            }
            let max = l.scores.iter().copied().fold(0.0f32, f32::max);
            match best {
                Some((_, o)) => {
                    prop_assert_eq!(max, 1.0);
                    prop_assert_eq!(l.scores[o], 1.0, "the best-gain path's octant tops");
                }
                None => prop_assert_eq!(max, 0.0),
            }
            // Any permutation (a rotation by `seed`, then a reversal) gives the same labels.
            let mut perm = cands.clone();
            if !perm.is_empty() {
                let n = perm.len();
                perm.rotate_left((seed % n as u64) as usize);
            }
            perm.reverse();
            prop_assert_eq!(label(&perm, &pose, &cfg).unwrap(), l);
        }

        /// Labels are order-independent under arbitrary shuffles too.
        #[test]
        fn labels_ignore_candidate_order(
            (pose, cands) in sample_strategy().prop_flat_map(|(p, c)| (Just(p), Just(c.clone()), Just(c).prop_shuffle()))
                .prop_map(|(p, a, b)| (p, (a, b))),
        ) {
            let cfg = LabelConfig::default();
            prop_assert_eq!(label(&cands.0, &pose, &cfg).unwrap(), label(&cands.1, &pose, &cfg).unwrap());
        }
    }
}
