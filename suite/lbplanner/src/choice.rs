//! The policy's action from the network's outputs: pick an octant (forward first, backward when
//! no forward score reaches the threshold), add its offsets to the axis, and fly 2 m that way.
//!
//! Forward octants are those whose axis is within `[-pi/2, pi/2]` of the last chosen
//! direction (expressed in the current body frame; inclusive, with 1e-9 rad of slack so the
//! +-90 deg axes count as forward despite rounding). The best forward octant is taken unless its
//! score is below the threshold; then the best backward one. Score ties go to the octant whose
//! axis is nearest the last direction, then to the lower index. Non-finite scores, offsets,
//! last direction or threshold are an error ([`planning::PlanError::Internal`] at the planner
//! level), never a path.

use std::f64::consts::FRAC_PI_2;

use glam::DVec3;
use planning::{PlanError, Pose, Waypoint, wrap_angle};

use crate::labels::{OCTANTS, Octant};

/// Slack on the forward half-angle [rad].
const FORWARD_SLACK_RAD: f64 = 1e-9;

/// Spacing of the waypoints of a chosen path [m] (as the gap baseline's paths).
const WAYPOINT_SPACING_M: f64 = 0.5;

/// The chosen action.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Choice {
    /// The octant taken.
    pub octant: Octant,
    /// Whether it was a forward octant.
    pub forward: bool,
    /// Direction to fly: axis + azimuth offset, body frame, wrapped to (-pi, pi] [rad].
    pub azimuth_rad: f64,
    /// Elevation to fly: the elevation offset [rad].
    pub elevation_rad: f64,
}

/// Why no action could be chosen.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ChoiceError {
    /// A network output is NaN or infinite.
    #[error("non-finite network output: {what} of octant {octant}")]
    NonFiniteOutput {
        /// "score", "azimuth offset" or "elevation offset".
        what: &'static str,
        /// Octant index.
        octant: usize,
    },
    /// The last direction or the threshold is NaN or infinite.
    #[error("non-finite {0}")]
    NonFiniteInput(&'static str),
    /// The pose, the choice or the length of a path to build is unusable.
    #[error("cannot build the path: {0}")]
    BadPath(&'static str),
}

impl From<ChoiceError> for PlanError {
    fn from(e: ChoiceError) -> Self {
        PlanError::Internal(e.to_string())
    }
}

/// True when octant `o`'s axis is within +-pi/2 of `last_direction_body_az_rad`.
pub fn is_forward(o: Octant, last_direction_body_az_rad: f64) -> bool {
    wrap_angle(o.axis_rad() - last_direction_body_az_rad).abs() <= FRAC_PI_2 + FORWARD_SLACK_RAD
}

/// Chooses the octant and direction from the network outputs (see the module docs).
pub fn choose(
    scores: &[f32; OCTANTS],
    offsets: &[[f32; 2]; OCTANTS],
    last_direction_body_az_rad: f64,
    threshold: f32,
) -> Result<Choice, ChoiceError> {
    for o in 0..OCTANTS {
        let checks = [
            (scores[o], "score"),
            (offsets[o][0], "azimuth offset"),
            (offsets[o][1], "elevation offset"),
        ];
        if let Some((_, what)) = checks.iter().find(|(v, _)| !v.is_finite()) {
            return Err(ChoiceError::NonFiniteOutput { what, octant: o });
        }
    }
    if !last_direction_body_az_rad.is_finite() {
        return Err(ChoiceError::NonFiniteInput("last direction"));
    }
    if !threshold.is_finite() {
        return Err(ChoiceError::NonFiniteInput("threshold"));
    }
    let last = last_direction_body_az_rad;
    // Best of a half: highest score, then nearest the last direction, then lowest index.
    let best = |forward: bool| {
        Octant::ALL
            .into_iter()
            .filter(|&o| is_forward(o, last) == forward)
            .map(|o| (o, scores[o.index()], wrap_angle(o.axis_rad() - last).abs()))
            .reduce(|a, b| {
                if b.1 > a.1 || (b.1 == a.1 && b.2 < a.2) {
                    b
                } else {
                    a
                }
            })
    };
    let pick = match (best(true), best(false)) {
        (Some(f), _) if f.1 >= threshold => (f.0, true),
        (_, Some(b)) => (b.0, false),
        (Some(f), None) => (f.0, true),
        // Forward and backward halves partition 8 octants, so one is never empty.
        (None, None) => return Err(ChoiceError::NonFiniteInput("octant partition")),
    };
    let (octant, forward) = pick;
    let off = offsets[octant.index()];
    Ok(Choice {
        octant,
        forward,
        azimuth_rad: wrap_angle(octant.axis_rad() + off[0] as f64),
        elevation_rad: off[1] as f64,
    })
}

/// The path for `choice` from `pose`: `length_m` (2 m for the policy) along the chosen
/// direction, waypoints every 0.5 m from the robot, all facing the direction's azimuth.
pub fn path_2m(pose: &Pose, choice: &Choice, length_m: f64) -> Result<Vec<Waypoint>, ChoiceError> {
    if !(pose.position_m.is_finite() && pose.yaw_rad.is_finite()) {
        return Err(ChoiceError::BadPath("non-finite pose"));
    }
    if !(choice.azimuth_rad.is_finite() && choice.elevation_rad.is_finite()) {
        return Err(ChoiceError::BadPath("non-finite direction"));
    }
    if !(length_m > 0.0 && length_m.is_finite()) {
        return Err(ChoiceError::BadPath("length must be finite and > 0"));
    }
    let (az, el) = (choice.azimuth_rad, choice.elevation_rad);
    let end_body = DVec3::new(el.cos() * az.cos(), el.cos() * az.sin(), el.sin()) * length_m;
    let yaw_rad = wrap_angle(pose.yaw_rad + az);
    let pieces = (length_m / WAYPOINT_SPACING_M).ceil().clamp(1.0, 1e6) as usize;
    Ok((0..=pieces)
        .map(|i| Waypoint {
            position_m: pose.world_from_body(end_body * (i as f64 / pieces as f64)),
            yaw_rad,
        })
        .collect())
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;
    use std::f64::consts::{FRAC_PI_4, PI};

    const Z: [[f32; 2]; 8] = [[0.0; 2]; 8];

    #[test]
    fn forward_half_is_five_octants_around_the_last_direction() {
        let fw: Vec<_> = Octant::ALL
            .into_iter()
            .filter(|&o| is_forward(o, 0.0))
            .map(|o| o.index())
            .collect();
        assert_eq!(fw, vec![0, 1, 2, 6, 7]);
        let fw: Vec<_> = Octant::ALL
            .into_iter()
            .filter(|&o| is_forward(o, PI))
            .map(|o| o.index())
            .collect();
        assert_eq!(fw, vec![2, 3, 4, 5, 6]);
    }

    #[test]
    fn takes_best_forward_else_best_backward() {
        let s = [0.6, 0.9, 0.0, 0.0, 1.0, 0.0, 0.0, 0.7];
        let c = choose(&s, &Z, 0.0, 0.5).unwrap();
        assert_eq!((c.octant.index(), c.forward), (1, true));
        let c = choose(&s, &Z, 0.0, 0.95).unwrap();
        assert_eq!((c.octant.index(), c.forward), (4, false));
        // Ties go to the axis nearest the last direction.
        let s = [0.8, 0.0, 0.0, 0.0, 0.0, 0.0, 0.8, 0.8];
        assert_eq!(choose(&s, &Z, -0.5, 0.5).unwrap().octant.index(), 7);
        assert_eq!(choose(&s, &Z, -0.3, 0.5).unwrap().octant.index(), 0);
        assert_eq!(choose(&s, &Z, 0.1, 0.5).unwrap().octant.index(), 0);
    }

    #[test]
    fn direction_adds_offsets_and_path_is_2m() {
        let mut off = Z;
        off[2] = [0.1, -0.05];
        let s = [0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 0.0];
        let c = choose(&s, &off, 0.0, 0.5).unwrap();
        assert!((c.azimuth_rad - (FRAC_PI_2 + 0.1f32 as f64)).abs() < 1e-12);
        assert!((c.elevation_rad - (-0.05f32) as f64).abs() < 1e-12);
        let pose = Pose::new(DVec3::new(1.0, 2.0, 3.0), 0.5);
        let p = path_2m(&pose, &c, 2.0).unwrap();
        assert_eq!(p.len(), 5);
        assert!((p[0].position_m - pose.position_m).length() < 1e-12);
        let d = p[4].position_m - pose.position_m;
        assert!((d.length() - 2.0).abs() < 1e-12);
        let b = pose.rotate_to_body(d);
        assert!((b.y.atan2(b.x) - c.azimuth_rad).abs() < 1e-12);
        assert!(
            p.iter()
                .all(|w| (w.yaw_rad - wrap_angle(0.5 + c.azimuth_rad)).abs() < 1e-12)
        );
        // Behind wraps.
        let s = [0.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0];
        let mut off = Z;
        off[4] = [0.2, 0.0];
        let c = choose(&s, &off, 0.0, 0.5).unwrap();
        assert!((c.azimuth_rad - (-PI + 0.2f32 as f64)).abs() < 1e-9);
    }

    #[test]
    fn non_finite_values_are_errors_never_paths() {
        let s = [0.5f32; 8];
        for bad in [f32::NAN, f32::INFINITY, f32::NEG_INFINITY] {
            let mut t = s;
            t[3] = bad;
            let e = choose(&t, &Z, 0.0, 0.5).unwrap_err();
            assert_eq!(
                e,
                ChoiceError::NonFiniteOutput {
                    what: "score",
                    octant: 3
                }
            );
            assert!(matches!(PlanError::from(e), PlanError::Internal(_)));
            for j in 0..2 {
                let mut o = Z;
                o[6][j] = bad;
                assert!(choose(&s, &o, 0.0, 0.5).is_err());
            }
            assert!(choose(&s, &Z, bad as f64, 0.5).is_err());
            assert!(choose(&s, &Z, 0.0, bad).is_err());
        }
        let c = choose(&s, &Z, 0.0, 0.5).unwrap();
        let pose = Pose::default();
        assert!(path_2m(&pose, &c, f64::NAN).is_err());
        assert!(path_2m(&pose, &c, 0.0).is_err());
        assert!(path_2m(&Pose::new(DVec3::splat(f64::NAN), 0.0), &c, 2.0).is_err());
        let nan = Choice {
            azimuth_rad: f64::NAN,
            ..c
        };
        assert!(path_2m(&pose, &nan, 2.0).is_err());
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(2000))]

        /// The choice never takes a backward octant while a forward score is at or above the
        /// threshold, takes the best forward one then, and the best backward one otherwise.
        #[test]
        fn never_backward_while_a_forward_score_reaches_threshold(
            scores in prop::array::uniform8(prop_oneof![Just(0.0f32), Just(0.5f32), 0.0..1.0f32]),
            offsets in prop::array::uniform8(prop::array::uniform2(-0.4..0.4f32)),
            last in -4.0..4.0f64,
            threshold in prop_oneof![Just(0.5f32), 0.0..1.1f32],
        ) {
            let c = choose(&scores, &offsets, last, threshold).unwrap();
            let fwd: Vec<usize> = (0..8).filter(|&o| is_forward(Octant::ALL[o], last)).collect();
            let best_fwd = fwd.iter().map(|&o| scores[o]).fold(f32::NEG_INFINITY, f32::max);
            let o = c.octant.index();
            prop_assert_eq!(c.forward, is_forward(c.octant, last));
            if best_fwd >= threshold {
                prop_assert!(c.forward, "took backward octant {} with forward best {}", o, best_fwd);
                prop_assert_eq!(scores[o], best_fwd);
            } else {
                prop_assert!(!c.forward);
                let best_bwd = (0..8).filter(|o| !fwd.contains(o)).map(|o| scores[o]).fold(f32::NEG_INFINITY, f32::max);
                prop_assert_eq!(scores[o], best_bwd);
            }
            let axis = o as f64 * FRAC_PI_4;
            prop_assert!(wrap_angle(c.azimuth_rad - axis - offsets[o][0] as f64).abs() < 1e-9);
            let path = path_2m(&Pose::default(), &c, 2.0).unwrap();
            prop_assert!(path.iter().all(|w| w.position_m.is_finite()));
        }
    }
}
