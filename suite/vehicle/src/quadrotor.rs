//! Quadrotor model: translational dynamics with tilt, vertical-thrust, speed and yaw-rate limits.
//! Attitude dynamics are a first-order lag of the achieved acceleration; stepping is deterministic.

use glam::DVec3;
use planning::{Pose, wrap_angle};
use serde::{Deserialize, Serialize};
use thiserror::Error;

/// Standard gravity [m/s^2].
pub const GRAVITY_M_S2: f64 = 9.81;

/// The translational state of the simulated quadrotor, in the world frame.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct VehicleState {
    /// Body origin in the world frame [m].
    pub position_m: DVec3,
    /// Velocity in the world frame [m/s].
    pub velocity_m_s: DVec3,
    /// Heading [rad], counter-clockwise from world +x, in (-pi, pi].
    pub yaw_rad: f64,
}

impl VehicleState {
    /// A state at rest at `pose`.
    pub fn at_rest(pose: Pose) -> Self {
        VehicleState {
            position_m: pose.position_m,
            velocity_m_s: DVec3::ZERO,
            yaw_rad: wrap_angle(pose.yaw_rad),
        }
    }

    /// The gravity-aligned pose of this state.
    pub fn pose(&self) -> Pose {
        Pose::new(self.position_m, self.yaw_rad)
    }

    /// True when every component is finite.
    pub fn is_finite(&self) -> bool {
        self.position_m.is_finite() && self.velocity_m_s.is_finite() && self.yaw_rad.is_finite()
    }
}

/// Physical limits of the quadrotor (defaults: a DJI M100-class vehicle flown gently).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct QuadrotorLimits {
    /// Maximum tilt from vertical [rad]; bounds the horizontal acceleration to g*tan(tilt).
    pub max_tilt_rad: f64,
    /// Maximum vertical acceleration, up or down [m/s^2].
    pub max_vertical_accel_m_s2: f64,
    /// Maximum speed (magnitude of the velocity) [m/s].
    pub max_speed_m_s: f64,
    /// Maximum yaw rate [rad/s].
    pub max_yaw_rate_rad_s: f64,
    /// Time constant of the first-order lag of the achieved acceleration towards the
    /// commanded one [s]; models the attitude dynamics. Zero means no lag.
    pub accel_time_constant_s: f64,
}

impl Default for QuadrotorLimits {
    fn default() -> Self {
        QuadrotorLimits {
            max_tilt_rad: 20f64.to_radians(),
            max_vertical_accel_m_s2: 2.0,
            max_speed_m_s: 1.0,
            max_yaw_rate_rad_s: 0.8,
            accel_time_constant_s: 0.1,
        }
    }
}

/// Why a set of [`QuadrotorLimits`] was rejected.
#[derive(Debug, Clone, PartialEq, Error)]
pub enum LimitsError {
    /// A limit is out of its valid range.
    #[error("invalid quadrotor limit `{field}` = {value}: {reason}")]
    OutOfRange {
        /// The offending field.
        field: &'static str,
        /// Its value.
        value: f64,
        /// The valid range.
        reason: &'static str,
    },
}

impl QuadrotorLimits {
    /// Checks that every limit is finite and in range.
    pub fn validate(&self) -> Result<(), LimitsError> {
        let check = |field: &'static str, value: f64, ok: bool, reason: &'static str| {
            if value.is_finite() && ok {
                Ok(())
            } else {
                Err(LimitsError::OutOfRange {
                    field,
                    value,
                    reason,
                })
            }
        };
        let tilt = self.max_tilt_rad;
        check(
            "max_tilt_rad",
            tilt,
            tilt > 0.0 && tilt < std::f64::consts::FRAC_PI_2,
            "must be in (0, pi/2)",
        )?;
        let a_z = self.max_vertical_accel_m_s2;
        check("max_vertical_accel_m_s2", a_z, a_z > 0.0, "must be > 0")?;
        let v = self.max_speed_m_s;
        check("max_speed_m_s", v, v > 0.0, "must be > 0")?;
        let r = self.max_yaw_rate_rad_s;
        check("max_yaw_rate_rad_s", r, r > 0.0, "must be > 0")?;
        let tau = self.accel_time_constant_s;
        check("accel_time_constant_s", tau, tau >= 0.0, "must be >= 0")?;
        Ok(())
    }

    /// Largest horizontal acceleration magnitude, g*tan(max_tilt) [m/s^2].
    pub fn max_horizontal_accel_m_s2(&self) -> f64 {
        GRAVITY_M_S2 * self.max_tilt_rad.tan()
    }

    /// Clamps a commanded acceleration into the feasible set: horizontal magnitude at most
    /// g*tan(max_tilt), vertical within +-max_vertical_accel. Non-finite components become 0.
    pub fn clamp_accel(&self, accel_m_s2: DVec3) -> DVec3 {
        let finite = |x: f64| if x.is_finite() { x } else { 0.0 };
        let (ax, ay, az) = (
            finite(accel_m_s2.x),
            finite(accel_m_s2.y),
            finite(accel_m_s2.z),
        );
        let h = ax.hypot(ay);
        let h_max = self.max_horizontal_accel_m_s2();
        let scale = if h > h_max { h_max / h } else { 1.0 };
        let az_max = self.max_vertical_accel_m_s2;
        DVec3::new(ax * scale, ay * scale, az.clamp(-az_max, az_max))
    }

    /// Clamps a commanded yaw rate to +-max_yaw_rate; non-finite becomes 0.
    pub fn clamp_yaw_rate(&self, yaw_rate_rad_s: f64) -> f64 {
        if yaw_rate_rad_s.is_finite() {
            yaw_rate_rad_s.clamp(-self.max_yaw_rate_rad_s, self.max_yaw_rate_rad_s)
        } else {
            0.0
        }
    }
}

/// What the tracker asks of the vehicle: a world-frame acceleration (gravity compensated, so
/// zero means hover) and a yaw rate.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct Command {
    /// Commanded acceleration in the world frame [m/s^2].
    pub accel_m_s2: DVec3,
    /// Commanded yaw rate [rad/s], counter-clockwise.
    pub yaw_rate_rad_s: f64,
}

/// The simulated quadrotor: its state, its achieved acceleration and its limits.
#[derive(Debug, Clone, PartialEq)]
pub struct Quadrotor {
    state: VehicleState,
    achieved_accel_m_s2: DVec3,
    limits: QuadrotorLimits,
}

/// Why a [`Quadrotor`] could not be built.
#[derive(Debug, Clone, PartialEq, Error)]
pub enum VehicleError {
    /// The limits are invalid.
    #[error(transparent)]
    Limits(#[from] LimitsError),
    /// The initial state has a NaN or infinite component.
    #[error("initial vehicle state is not finite: {0:?}")]
    NonFiniteState(VehicleState),
}

impl Quadrotor {
    /// A quadrotor in `state` with zero achieved acceleration. The speed is capped at
    /// `limits.max_speed_m_s` and the yaw wrapped to (-pi, pi].
    pub fn new(state: VehicleState, limits: QuadrotorLimits) -> Result<Self, VehicleError> {
        limits.validate()?;
        if !state.is_finite() {
            return Err(VehicleError::NonFiniteState(state));
        }
        let mut state = state;
        state.velocity_m_s = state.velocity_m_s.clamp_length_max(limits.max_speed_m_s);
        state.yaw_rad = wrap_angle(state.yaw_rad);
        Ok(Quadrotor {
            state,
            achieved_accel_m_s2: DVec3::ZERO,
            limits,
        })
    }

    /// The current state.
    pub fn state(&self) -> &VehicleState {
        &self.state
    }

    /// The acceleration the vehicle currently achieves (lagging the command) [m/s^2].
    pub fn achieved_accel_m_s2(&self) -> DVec3 {
        self.achieved_accel_m_s2
    }

    /// The vehicle's limits.
    pub fn limits(&self) -> &QuadrotorLimits {
        &self.limits
    }

    /// The gravity-aligned pose.
    pub fn pose(&self) -> Pose {
        self.state.pose()
    }

    /// Advances the vehicle by `dt_s`.
    ///
    /// The command is clamped to the limits (horizontal acceleration magnitude to
    /// g*tan(max_tilt), vertical to +-max_vertical_accel, yaw rate to +-max_yaw_rate;
    /// non-finite components count as 0), the achieved acceleration follows it with a
    /// first-order lag (exact discretisation, held command), then velocity and position
    /// are integrated with semi-implicit Euler and the speed is capped at max_speed.
    /// A non-positive or non-finite `dt_s` leaves the vehicle unchanged.
    pub fn step(&mut self, cmd: &Command, dt_s: f64) {
        if !(dt_s.is_finite() && dt_s > 0.0) {
            return;
        }
        let accel_cmd = self.limits.clamp_accel(cmd.accel_m_s2);
        let yaw_rate = self.limits.clamp_yaw_rate(cmd.yaw_rate_rad_s);
        let tau = self.limits.accel_time_constant_s;
        let alpha = if tau > 0.0 {
            -(-dt_s / tau).exp_m1()
        } else {
            1.0
        };
        // A convex combination of two feasible accelerations stays feasible.
        self.achieved_accel_m_s2 += alpha * (accel_cmd - self.achieved_accel_m_s2);
        let s = &mut self.state;
        s.velocity_m_s = (s.velocity_m_s + self.achieved_accel_m_s2 * dt_s)
            .clamp_length_max(self.limits.max_speed_m_s);
        s.position_m += s.velocity_m_s * dt_s;
        s.yaw_rad = wrap_angle(s.yaw_rad + yaw_rate * dt_s);
    }

    /// Stops the vehicle in place: velocity and achieved acceleration become zero
    /// (used while the planner computes; the hover itself is not simulated).
    pub fn hover(&mut self) {
        self.state.velocity_m_s = DVec3::ZERO;
        self.achieved_accel_m_s2 = DVec3::ZERO;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn quad() -> Quadrotor {
        Quadrotor::new(VehicleState::default(), QuadrotorLimits::default()).unwrap()
    }

    #[test]
    fn default_limits_are_valid_and_documented_values() {
        let l = QuadrotorLimits::default();
        l.validate().unwrap();
        assert!((l.max_tilt_rad - 20f64.to_radians()).abs() < 1e-15);
        assert!((l.max_horizontal_accel_m_s2() - 3.5705).abs() < 1e-3);
    }

    #[test]
    fn bad_limits_are_rejected() {
        let bad = [
            QuadrotorLimits {
                max_tilt_rad: 0.0,
                ..Default::default()
            },
            QuadrotorLimits {
                max_tilt_rad: 2.0,
                ..Default::default()
            },
            QuadrotorLimits {
                max_vertical_accel_m_s2: -1.0,
                ..Default::default()
            },
            QuadrotorLimits {
                max_speed_m_s: f64::NAN,
                ..Default::default()
            },
            QuadrotorLimits {
                max_yaw_rate_rad_s: 0.0,
                ..Default::default()
            },
            QuadrotorLimits {
                accel_time_constant_s: -0.1,
                ..Default::default()
            },
        ];
        for l in bad {
            assert!(l.validate().is_err(), "{l:?}");
            assert!(Quadrotor::new(VehicleState::default(), l).is_err());
        }
        let nan_state = VehicleState {
            yaw_rad: f64::NAN,
            ..Default::default()
        };
        assert!(matches!(
            Quadrotor::new(nan_state, QuadrotorLimits::default()),
            Err(VehicleError::NonFiniteState(_))
        ));
    }

    #[test]
    fn limits_serde_round_trip_and_defaults_fill_in() {
        let l = QuadrotorLimits::default();
        let json = serde_json::to_string(&l).unwrap();
        let back: QuadrotorLimits = serde_json::from_str(&json).unwrap();
        assert_eq!(l, back);
        let partial: QuadrotorLimits = serde_json::from_str(r#"{"max_speed_m_s": 2.0}"#).unwrap();
        assert_eq!(partial.max_speed_m_s, 2.0);
        assert_eq!(partial.max_vertical_accel_m_s2, 2.0);
    }

    #[test]
    fn accel_lag_converges_to_command() {
        let mut q = quad();
        let cmd = Command {
            accel_m_s2: DVec3::new(1.0, 0.0, 0.5),
            yaw_rate_rad_s: 0.0,
        };
        // After one time constant the lag reaches 1 - 1/e of the step.
        for _ in 0..10 {
            q.step(&cmd, 0.01);
        }
        let a = q.achieved_accel_m_s2();
        assert!((a.x - (1.0 - (-1.0f64).exp())).abs() < 1e-9, "{a:?}");
        for _ in 0..100 {
            q.step(&cmd, 0.01);
        }
        assert!((q.achieved_accel_m_s2() - cmd.accel_m_s2).length() < 1e-4);
    }

    #[test]
    fn commands_are_clamped_to_limits() {
        let mut q = quad();
        let l = q.limits().clone();
        let cmd = Command {
            accel_m_s2: DVec3::new(30.0, 40.0, -50.0),
            yaw_rate_rad_s: 10.0,
        };
        let yaw0 = q.state().yaw_rad;
        for i in 0..500 {
            q.step(&cmd, 0.01);
            let a = q.achieved_accel_m_s2();
            assert!(a.x.hypot(a.y) <= l.max_horizontal_accel_m_s2() + 1e-12);
            assert!(a.z.abs() <= l.max_vertical_accel_m_s2 + 1e-12);
            assert!(q.state().velocity_m_s.length() <= l.max_speed_m_s + 1e-12);
            if i == 0 {
                let dyaw = wrap_angle(q.state().yaw_rad - yaw0);
                assert!((dyaw - l.max_yaw_rate_rad_s * 0.01).abs() < 1e-12);
            }
        }
        // Horizontal direction of the command is preserved by the clamp.
        let a = q.achieved_accel_m_s2();
        assert!((a.y / a.x - 40.0 / 30.0).abs() < 1e-9);
        assert!((q.state().velocity_m_s.length() - l.max_speed_m_s).abs() < 1e-9);
        assert!(
            q.state().yaw_rad > -std::f64::consts::PI && q.state().yaw_rad <= std::f64::consts::PI
        );
    }

    #[test]
    fn non_finite_inputs_do_not_poison_the_state() {
        let mut q = quad();
        let cmd = Command {
            accel_m_s2: DVec3::new(f64::NAN, 1.0, f64::INFINITY),
            yaw_rate_rad_s: f64::NAN,
        };
        q.step(&cmd, 0.01);
        q.step(&cmd, f64::NAN);
        q.step(&cmd, -1.0);
        assert!(q.state().is_finite());
        assert!(q.achieved_accel_m_s2().is_finite());
        assert_eq!(q.achieved_accel_m_s2().x, 0.0);
        assert!(q.achieved_accel_m_s2().y > 0.0);
    }

    #[test]
    fn semi_implicit_euler_under_constant_accel() {
        let l = QuadrotorLimits {
            accel_time_constant_s: 0.0,
            max_speed_m_s: 100.0,
            ..Default::default()
        };
        let mut q = Quadrotor::new(VehicleState::default(), l).unwrap();
        let cmd = Command {
            accel_m_s2: DVec3::new(1.0, 0.0, 0.0),
            yaw_rate_rad_s: 0.0,
        };
        let dt = 0.01;
        for _ in 0..100 {
            q.step(&cmd, dt);
        }
        // v = a t; semi-implicit Euler gives x = a dt^2 n (n + 1) / 2.
        assert!((q.state().velocity_m_s.x - 1.0).abs() < 1e-12);
        assert!((q.state().position_m.x - 0.5 * dt * dt * 100.0 * 101.0).abs() < 1e-12);
    }

    #[test]
    fn hover_stops_and_stepping_is_deterministic() {
        let run = || {
            let mut q = quad();
            for i in 0..300 {
                let t = i as f64 * 0.01;
                let cmd = Command {
                    accel_m_s2: DVec3::new(t.sin(), (2.0 * t).cos(), 0.3 * t.sin()),
                    yaw_rate_rad_s: 0.5 * t.cos(),
                };
                q.step(&cmd, 0.01);
            }
            q
        };
        let (a, b) = (run(), run());
        assert_eq!(a, b);
        let mut a = a;
        let p = a.state().position_m;
        a.hover();
        assert_eq!(a.state().velocity_m_s, DVec3::ZERO);
        assert_eq!(a.achieved_accel_m_s2(), DVec3::ZERO);
        a.step(&Command::default(), 0.01);
        assert_eq!(a.state().position_m, p);
        assert_eq!(a.pose().position_m, p);
    }
}
