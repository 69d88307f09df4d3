//! The moving reference of the path tracker: the path polyline by arc length, the vehicle's
//! projection onto it, and the trapezoidal speed profile that eases to a stop at the goal.

use glam::DVec3;
use planning::Waypoint;

use crate::mpc::{MpcConfig, YawReference};
use crate::quadrotor::VehicleState;

/// One non-degenerate straight piece of the path polyline.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct Segment {
    start_m: DVec3,
    /// Unit direction.
    dir: DVec3,
    length_m: f64,
    /// Arc length of `start_m` from the path's first point.
    s_start_m: f64,
    /// Heading of the waypoint that ends this segment.
    end_yaw_rad: f64,
    /// Horizontal direction of travel (filled in from neighbours for vertical segments).
    direction_yaw_rad: f64,
}

/// Speed of the reference along the path: trapezoidal (or triangular) profile that starts
/// at the vehicle's speed along the path and stops exactly at the last waypoint.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub(crate) struct SpeedProfile {
    distance_m: f64,
    v_start_m_s: f64,
    v_peak_m_s: f64,
    accel_m_s2: f64,
    decel_m_s2: f64,
    t_accel_s: f64,
    t_cruise_s: f64,
    t_decel_s: f64,
    d_accel_m: f64,
    d_cruise_m: f64,
}

impl SpeedProfile {
    pub(crate) fn new(
        distance_m: f64,
        v_start_m_s: f64,
        v_cruise_m_s: f64,
        accel_m_s2: f64,
    ) -> Self {
        if distance_m <= 0.0 {
            return SpeedProfile::default();
        }
        let v0 = v_start_m_s.clamp(0.0, v_cruise_m_s);
        if v0 * v0 / (2.0 * accel_m_s2) >= distance_m {
            // Too close to stop at the nominal rate: decelerate only, a little harder.
            let decel = v0 * v0 / (2.0 * distance_m);
            return SpeedProfile {
                distance_m,
                v_start_m_s: v0,
                v_peak_m_s: v0,
                accel_m_s2,
                decel_m_s2: decel,
                t_decel_s: v0 / decel,
                ..Default::default()
            };
        }
        let v_peak = v_cruise_m_s.min(((2.0 * accel_m_s2 * distance_m + v0 * v0) / 2.0).sqrt());
        let t_accel = (v_peak - v0) / accel_m_s2;
        let d_accel = 0.5 * (v0 + v_peak) * t_accel;
        let t_decel = v_peak / accel_m_s2;
        let d_decel = 0.5 * v_peak * t_decel;
        let d_cruise = (distance_m - d_accel - d_decel).max(0.0);
        SpeedProfile {
            distance_m,
            v_start_m_s: v0,
            v_peak_m_s: v_peak,
            accel_m_s2,
            decel_m_s2: accel_m_s2,
            t_accel_s: t_accel,
            t_cruise_s: d_cruise / v_peak,
            t_decel_s: t_decel,
            d_accel_m: d_accel,
            d_cruise_m: d_cruise,
        }
    }

    /// Distance travelled along the path and speed at time `t_s` since the start.
    pub(crate) fn at(&self, t_s: f64) -> (f64, f64) {
        if self.distance_m <= 0.0 {
            return (0.0, 0.0);
        }
        let t = t_s.max(0.0);
        let t1 = self.t_accel_s;
        let t2 = t1 + self.t_cruise_s;
        let t3 = t2 + self.t_decel_s;
        let (d, v) = if t < t1 {
            (
                self.v_start_m_s * t + 0.5 * self.accel_m_s2 * t * t,
                self.v_start_m_s + self.accel_m_s2 * t,
            )
        } else if t < t2 {
            (self.d_accel_m + self.v_peak_m_s * (t - t1), self.v_peak_m_s)
        } else if t < t3 {
            let tau = t - t2;
            (
                self.d_accel_m + self.d_cruise_m + self.v_peak_m_s * tau
                    - 0.5 * self.decel_m_s2 * tau * tau,
                self.v_peak_m_s - self.decel_m_s2 * tau,
            )
        } else {
            (self.distance_m, 0.0)
        };
        (d.min(self.distance_m), v.max(0.0))
    }

    pub(crate) fn duration_s(&self) -> f64 {
        self.t_accel_s + self.t_cruise_s + self.t_decel_s
    }
}

/// The path being tracked, preprocessed for arc-length lookups.
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct TrackedPath {
    segments: Vec<Segment>,
    /// Last waypoint (the goal).
    pub(crate) goal: Waypoint,
    /// Arc length of the vehicle's projection when the path was set.
    s_start_m: f64,
    pub(crate) profile: SpeedProfile,
    /// Index of a non-finite waypoint (or of the end of a leg too long to measure), if any.
    pub(crate) non_finite: Option<usize>,
}

impl TrackedPath {
    pub(crate) fn new(path: &[Waypoint], state: &VehicleState, cfg: &MpcConfig) -> Self {
        let hold = Waypoint {
            position_m: state.position_m,
            yaw_rad: state.yaw_rad,
        };
        // A non-finite waypoint, or a leg whose length overflows (finite ends ~1e308 m apart:
        // its direction would be zero and the reference would silently stand still).
        let non_finite = path
            .iter()
            .position(|w| !(w.position_m.is_finite() && w.yaw_rad.is_finite()))
            .or_else(|| {
                path.windows(2)
                    .position(|p| !(p[1].position_m - p[0].position_m).length().is_finite())
                    .map(|i| i + 1)
            });
        let goal = match (non_finite, path.last()) {
            (None, Some(last)) => *last,
            _ => hold,
        };
        let mut segments = Vec::with_capacity(path.len().saturating_sub(1));
        if non_finite.is_none() {
            let mut s = 0.0;
            for pair in path.windows(2) {
                let (a, b) = (pair[0], pair[1]);
                let delta = b.position_m - a.position_m;
                let length_m = delta.length();
                if length_m <= 1e-9 {
                    if let Some(last) = segments.last_mut() {
                        let last: &mut Segment = last;
                        last.end_yaw_rad = b.yaw_rad;
                    }
                    continue;
                }
                segments.push(Segment {
                    start_m: a.position_m,
                    dir: delta / length_m,
                    length_m,
                    s_start_m: s,
                    end_yaw_rad: b.yaw_rad,
                    direction_yaw_rad: f64::NAN,
                });
                s += length_m;
            }
        }
        // Horizontal direction of each segment; vertical ones borrow from a neighbour.
        let horizontal: Vec<Option<f64>> = segments
            .iter()
            .map(|seg| {
                let h = seg.dir.x.hypot(seg.dir.y);
                (h > 1e-3).then(|| seg.dir.y.atan2(seg.dir.x))
            })
            .collect();
        let first_known = horizontal.iter().flatten().next().copied();
        let mut previous = first_known.unwrap_or(state.yaw_rad);
        for (seg, h) in segments.iter_mut().zip(&horizontal) {
            previous = h.unwrap_or(previous);
            seg.direction_yaw_rad = previous;
        }
        let total_m = segments.last().map_or(0.0, |s| s.s_start_m + s.length_m);
        let (s_start_m, tangent) = project(&segments, state.position_m);
        let v_along = state.velocity_m_s.dot(tangent);
        let profile = SpeedProfile::new(
            total_m - s_start_m,
            v_along,
            cfg.cruise_speed_m_s,
            cfg.reference_accel_m_s2,
        );
        TrackedPath {
            segments,
            goal,
            s_start_m,
            profile,
            non_finite,
        }
    }

    /// Index of the segment containing arc length `s_m` (segments must be non-empty).
    pub(crate) fn segment_at(&self, s_m: f64) -> &Segment {
        let i = self
            .segments
            .partition_point(|seg| seg.s_start_m + seg.length_m < s_m)
            .min(self.segments.len() - 1);
        &self.segments[i]
    }

    /// Reference position, velocity and heading at `t_s` since the path was set.
    pub(crate) fn reference(&self, t_s: f64, yaw_reference: YawReference) -> (DVec3, DVec3, f64) {
        if self.segments.is_empty() {
            return (self.goal.position_m, DVec3::ZERO, self.goal.yaw_rad);
        }
        let (d, v) = self.profile.at(t_s);
        let s = self.s_start_m + d;
        let seg = self.segment_at(s);
        let along = (s - seg.s_start_m).clamp(0.0, seg.length_m);
        let position = seg.start_m + seg.dir * along;
        let arrived = t_s >= self.profile.duration_s();
        let yaw = match (yaw_reference, arrived) {
            (YawReference::Waypoints, true) => self.goal.yaw_rad,
            (YawReference::Waypoints, false) => seg.end_yaw_rad,
            (YawReference::PathDirection, _) => seg.direction_yaw_rad,
        };
        (position, seg.dir * v, yaw)
    }
}

/// Arc length of the point of the polyline nearest to `p` and the tangent there. The first
/// of equally near points wins. An empty polyline gives `(0, 0)`.
fn project(segments: &[Segment], p: DVec3) -> (f64, DVec3) {
    let mut best = (f64::INFINITY, 0.0, DVec3::ZERO);
    for seg in segments {
        let along = (p - seg.start_m).dot(seg.dir).clamp(0.0, seg.length_m);
        let d2 = (seg.start_m + seg.dir * along - p).length_squared();
        if d2 < best.0 {
            best = (d2, seg.s_start_m + along, seg.dir);
        }
    }
    (best.1, best.2)
}
