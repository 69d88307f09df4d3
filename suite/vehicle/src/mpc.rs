//! Path tracking: a constrained linear MPC (clarabel QP) that follows a planned path at 0.5 m/s.
//! Owns the tracker's configuration, the solve loop and the yaw-rate law; the moving reference
//! lives in `reference`, the QP's layout and assembly in `qp`.
//!
//! # Formulation
//! Each world axis is a double integrator sampled at `step_s` (`dt`), the acceleration held
//! over a step: `p[k+1] = p[k] + dt v[k] + dt^2/2 u[k]`, `v[k+1] = v[k] + dt u[k]`. The
//! states are kept as variables with these dynamics as equality constraints (sparse form:
//! `3 N` inputs, `3 N` positions and `3 N` velocities for `k = 1..=N`; it solves faster
//! in clarabel than the condensed 60-variable form, whose constraint rows are dense). The
//! cost is `1/2 sum_k wp_k |p[k] - p_ref[k]|^2 + wv_k |v[k] - v_ref[k]|^2 + wa |u[k-1]|^2`,
//! the last step's position and velocity weights multiplied by `terminal_weight`, so the
//! Hessian is diagonal. Inequalities: per-axis boxes on the inputs (`|u_x|, |u_y| <=
//! g tan(tilt) / sqrt 2`, an inner approximation of the tilt cone; `|u_z| <=
//! max_vertical_accel`) and on the predicted velocities (`|v_i[k]| <= max_speed`). `P` and
//! `A` are built once at construction; each solve changes only the linear cost term (the
//! reference) and the first dynamics rows of `b` (the current position and velocity).

use crate::qp::{self, QpData, QpLayout};
use crate::quadrotor::{Command, LimitsError, QuadrotorLimits, VehicleState};
use crate::reference::TrackedPath;
use clarabel::solver::{
    DefaultSettings, DefaultSolver, IPSolver, NonnegativeConeT, SolverStatus, ZeroConeT,
};
use glam::DVec3;
use planning::{Waypoint, wrap_angle};
use serde::{Deserialize, Serialize};
use thiserror::Error;

/// Which heading the tracker turns the vehicle towards.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum YawReference {
    /// The heading of the waypoint at the end of the segment the reference point is on
    /// (the planner's choice).
    #[default]
    Waypoints,
    /// The horizontal direction of the segment the reference point is on (vertical segments
    /// keep the neighbouring segment's direction).
    PathDirection,
}

/// Tuning of the path tracker. The defaults track at the paper's 0.5 m/s.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct MpcConfig {
    /// Number of steps in the prediction horizon [-].
    pub horizon_steps: usize,
    /// Duration of one prediction step [s]; call [`PathTracker::command`] at this period.
    pub step_s: f64,
    /// Speed of the reference point along the path [m/s].
    pub cruise_speed_m_s: f64,
    /// Acceleration and deceleration of the reference point's speed along the path when it
    /// starts and when it stops at the last waypoint [m/s^2].
    pub reference_accel_m_s2: f64,
    /// Weight of the squared position error [1/m^2].
    pub position_weight: f64,
    /// Weight of the squared velocity error [s^2/m^2].
    pub velocity_weight: f64,
    /// Weight of the squared commanded acceleration [s^4/m^2].
    pub accel_weight: f64,
    /// Multiplier of the position and velocity weights at the last horizon step [-].
    pub terminal_weight: f64,
    /// Distance to the last waypoint under which the path counts as finished [m].
    pub goal_tolerance_m: f64,
    /// Speed under which the vehicle counts as stopped at the last waypoint [m/s].
    pub stop_speed_m_s: f64,
    /// Proportional gain from heading error to commanded yaw rate [1/s].
    pub yaw_gain_1_s: f64,
    /// Which heading to turn towards.
    pub yaw_reference: YawReference,
    /// Interior-point iteration cap of one QP solve [-].
    pub max_solver_iterations: u32,
}

impl Default for MpcConfig {
    fn default() -> Self {
        MpcConfig {
            horizon_steps: 20,
            step_s: 0.1,
            cruise_speed_m_s: 0.5,
            reference_accel_m_s2: 1.0,
            position_weight: 10.0,
            velocity_weight: 2.0,
            accel_weight: 0.2,
            terminal_weight: 5.0,
            goal_tolerance_m: 0.15,
            stop_speed_m_s: 0.1,
            yaw_gain_1_s: 2.0,
            yaw_reference: YawReference::Waypoints,
            max_solver_iterations: 100,
        }
    }
}

/// Why the tracker could not be built or could not produce a command.
#[derive(Debug, Clone, PartialEq, Error)]
pub enum MpcError {
    /// A configuration field is out of range.
    #[error("invalid MPC config `{field}` = {value}: {reason}")]
    InvalidConfig {
        /// The offending field.
        field: &'static str,
        /// Its value.
        value: f64,
        /// The valid range.
        reason: &'static str,
    },
    /// The vehicle limits are invalid.
    #[error(transparent)]
    InvalidLimits(#[from] LimitsError),
    /// clarabel rejected the QP at construction or a data update.
    #[error("MPC QP setup failed: {0}")]
    Setup(String),
    /// `command` was called before any `set_path`.
    #[error("no path to track: call set_path first")]
    NoPath,
    /// The current path has a NaN or infinite coordinate or heading, or a leg whose length
    /// is not finite.
    #[error("the path to track has a non-finite waypoint or leg (index {0})")]
    NonFinitePath(usize),
    /// The vehicle state or the time given to `command` is NaN or infinite.
    #[error("non-finite MPC input: {0}")]
    NonFiniteInput(&'static str),
    /// The QP solver did not converge.
    #[error("MPC QP did not converge: {status} after {iterations} iterations")]
    NotConverged {
        /// clarabel's final status.
        status: String,
        /// Interior-point iterations used.
        iterations: u32,
    },
}

/// Tracks a planned path with a constrained MPC; one instance per vehicle.
///
/// Usage: [`set_path`](Self::set_path) when a plan arrives, then [`command`](Self::command)
/// every `step_s` (hold the command in between) until [`finished`](Self::finished).
pub struct PathTracker {
    cfg: MpcConfig,
    limits: QuadrotorLimits,
    solver: DefaultSolver<f64>,
    /// Position weight of each horizon step.
    wp: Vec<f64>,
    /// Velocity weight of each horizon step.
    wv: Vec<f64>,
    /// Scratch: linear cost term, `9 N` (inputs, positions, velocities; axis-major).
    q: Vec<f64>,
    /// Constraint right-hand side, `18 N`: dynamics (positions, velocities), then the
    /// input and velocity boxes.
    b: Vec<f64>,
    path: Option<TrackedPath>,
}

impl std::fmt::Debug for PathTracker {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("PathTracker")
            .field("cfg", &self.cfg)
            .field("limits", &self.limits)
            .field("path", &self.path)
            .finish_non_exhaustive()
    }
}

fn config_error(field: &'static str, value: f64, reason: &'static str) -> MpcError {
    MpcError::InvalidConfig {
        field,
        value,
        reason,
    }
}

impl MpcConfig {
    /// Checks every field against its valid range and against the vehicle's limits.
    pub fn validate(&self, limits: &QuadrotorLimits) -> Result<(), MpcError> {
        let positive = |field, v: f64| {
            if v.is_finite() && v > 0.0 {
                Ok(())
            } else {
                Err(config_error(field, v, "must be finite and > 0"))
            }
        };
        let non_negative = |field, v: f64| {
            if v.is_finite() && v >= 0.0 {
                Ok(())
            } else {
                Err(config_error(field, v, "must be finite and >= 0"))
            }
        };
        if !(1..=1000).contains(&self.horizon_steps) {
            return Err(config_error(
                "horizon_steps",
                self.horizon_steps as f64,
                "must be in 1..=1000",
            ));
        }
        positive("step_s", self.step_s)?;
        positive("cruise_speed_m_s", self.cruise_speed_m_s)?;
        if self.cruise_speed_m_s > limits.max_speed_m_s {
            return Err(config_error(
                "cruise_speed_m_s",
                self.cruise_speed_m_s,
                "must not exceed the vehicle's max_speed_m_s",
            ));
        }
        positive("reference_accel_m_s2", self.reference_accel_m_s2)?;
        positive("position_weight", self.position_weight)?;
        non_negative("velocity_weight", self.velocity_weight)?;
        non_negative("accel_weight", self.accel_weight)?;
        non_negative("terminal_weight", self.terminal_weight)?;
        positive("goal_tolerance_m", self.goal_tolerance_m)?;
        positive("stop_speed_m_s", self.stop_speed_m_s)?;
        positive("yaw_gain_1_s", self.yaw_gain_1_s)?;
        if self.max_solver_iterations == 0 {
            return Err(config_error("max_solver_iterations", 0.0, "must be >= 1"));
        }
        Ok(())
    }
}

impl PathTracker {
    /// Builds the QP (constant Hessian and constraint matrix) for `cfg` and `limits`.
    pub fn new(cfg: MpcConfig, limits: QuadrotorLimits) -> Result<Self, MpcError> {
        limits.validate()?;
        cfg.validate(&limits)?;
        let layout = QpLayout {
            n: cfg.horizon_steps,
        };
        let nx = layout.variables();
        let QpData {
            wp,
            wv,
            p: p_mat,
            a: a_mat,
            b,
        } = qp::assemble(&cfg, &limits);
        let q = vec![0.0; nx];
        let settings = DefaultSettings {
            verbose: false,
            presolve_enable: false,
            input_sparse_dropzeros: false,
            max_iter: cfg.max_solver_iterations,
            time_limit: f64::INFINITY,
            ..DefaultSettings::default()
        };
        let cones = [
            ZeroConeT(layout.equality_rows()),
            NonnegativeConeT(layout.inequality_rows()),
        ];
        let solver = DefaultSolver::new(&p_mat, &q, &a_mat, &b, &cones, settings)
            .map_err(|e| MpcError::Setup(e.to_string()))?;
        if !solver.is_data_update_allowed() {
            return Err(MpcError::Setup(
                "clarabel does not allow data updates for this problem".into(),
            ));
        }
        Ok(PathTracker {
            cfg,
            limits,
            solver,
            wp,
            wv,
            q,
            b,
            path: None,
        })
    }

    /// The configuration in use.
    pub fn config(&self) -> &MpcConfig {
        &self.cfg
    }

    /// The vehicle limits the QP respects.
    pub fn limits(&self) -> &QuadrotorLimits {
        &self.limits
    }

    /// Starts tracking `path` (which starts near the vehicle). The reference starts at the
    /// vehicle's projection onto the polyline, at the vehicle's speed along it, accelerates
    /// to the cruise speed and eases to a stop at the last waypoint. Time for
    /// [`command`](Self::command) counts from this call. An empty path holds the current
    /// position and heading; a path with a non-finite waypoint makes `command` fail.
    pub fn set_path(&mut self, path: &[Waypoint], state: &VehicleState) {
        self.path = Some(TrackedPath::new(path, state, &self.cfg));
    }

    /// Drops the current path; `command` fails with [`MpcError::NoPath`] until the next one.
    pub fn clear_path(&mut self) {
        self.path = None;
    }

    /// Time the reference needs from the start of the current path to its end [s]
    /// (zero without a path).
    pub fn reference_duration_s(&self) -> f64 {
        self.path.as_ref().map_or(0.0, |p| p.profile.duration_s())
    }

    /// The reference position, velocity and heading `time_since_path_start_s` after the
    /// current path was set, or `None` without a path.
    pub fn reference(&self, time_since_path_start_s: f64) -> Option<(DVec3, DVec3, f64)> {
        self.path
            .as_ref()
            .map(|p| p.reference(time_since_path_start_s, self.cfg.yaw_reference))
    }

    /// Solves the MPC for the current state and returns the first input of the optimal
    /// sequence plus a yaw-rate command (proportional to the heading error, clamped).
    pub fn command(
        &mut self,
        state: &VehicleState,
        time_since_path_start_s: f64,
    ) -> Result<Command, MpcError> {
        if !state.is_finite() {
            return Err(MpcError::NonFiniteInput("vehicle state"));
        }
        if !time_since_path_start_s.is_finite() {
            return Err(MpcError::NonFiniteInput("time since path start"));
        }
        let path = self.path.as_ref().ok_or(MpcError::NoPath)?;
        if let Some(i) = path.non_finite {
            return Err(MpcError::NonFinitePath(i));
        }
        let n = self.cfg.horizon_steps;
        let l = QpLayout { n };
        let dt = self.cfg.step_s;
        let p0 = state.position_m.to_array();
        let v0 = state.velocity_m_s.to_array();
        for r in 0..n {
            let t_k = (r + 1) as f64 * dt;
            let (p_ref, v_ref, _) =
                path.reference(time_since_path_start_s + t_k, self.cfg.yaw_reference);
            let (p_ref, v_ref) = (p_ref.to_array(), v_ref.to_array());
            for axis in 0..3 {
                self.q[l.position(axis, r)] = -self.wp[r] * p_ref[axis];
                self.q[l.velocity(axis, r)] = -self.wv[r] * v_ref[axis];
            }
        }
        // The first step's dynamics rows carry the current state: p[1] - dt^2/2 u[0] =
        // p0 + dt v0 and v[1] - dt u[0] = v0.
        for axis in 0..3 {
            self.b[l.position_dynamics_row(axis, 0)] = p0[axis] + dt * v0[axis];
            self.b[l.velocity_dynamics_row(axis, 0)] = v0[axis];
        }
        self.solver
            .update_q(&self.q)
            .map_err(|e| MpcError::Setup(e.to_string()))?;
        self.solver
            .update_b(&self.b)
            .map_err(|e| MpcError::Setup(e.to_string()))?;
        self.solver.solve();
        let solution = &self.solver.solution;
        let converged = matches!(
            solution.status,
            SolverStatus::Solved | SolverStatus::AlmostSolved
        );
        let u = [0, 1, 2].map(|axis| solution.x[l.input(axis, 0)]);
        if !converged || !u.iter().all(|x| x.is_finite()) {
            return Err(MpcError::NotConverged {
                status: format!("{:?}", solution.status),
                iterations: solution.iterations,
            });
        }
        let (_, _, yaw_target) = path.reference(time_since_path_start_s, self.cfg.yaw_reference);
        let yaw_error = wrap_angle(yaw_target - state.yaw_rad);
        Ok(Command {
            accel_m_s2: DVec3::from_array(u),
            yaw_rate_rad_s: self
                .limits
                .clamp_yaw_rate(self.cfg.yaw_gain_1_s * yaw_error),
        })
    }

    /// True when the vehicle is within `goal_tolerance_m` of the last waypoint and slower
    /// than `stop_speed_m_s`. Also true when no path is set (nothing left to track).
    pub fn finished(&self, state: &VehicleState) -> bool {
        let Some(path) = &self.path else {
            return true;
        };
        state.position_m.distance(path.goal.position_m) <= self.cfg.goal_tolerance_m
            && state.velocity_m_s.length() < self.cfg.stop_speed_m_s
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::quadrotor::Quadrotor;
    use crate::reference::SpeedProfile;
    use std::time::Instant;

    const PHYSICS_DT_S: f64 = 0.01;
    const STEPS_PER_MPC: usize = 10;

    fn wp(x: f64, y: f64, z: f64, yaw_rad: f64) -> Waypoint {
        Waypoint {
            position_m: DVec3::new(x, y, z),
            yaw_rad,
        }
    }

    fn path_length_m(path: &[Waypoint]) -> f64 {
        path.windows(2)
            .map(|w| w[0].position_m.distance(w[1].position_m))
            .sum()
    }

    fn distance_to_polyline_m(path: &[Waypoint], p: DVec3) -> f64 {
        path.windows(2)
            .map(|w| {
                let (a, b) = (w[0].position_m, w[1].position_m);
                let ab = b - a;
                let t = ((p - a).dot(ab) / ab.length_squared()).clamp(0.0, 1.0);
                (a + ab * t).distance(p)
            })
            .fold(f64::INFINITY, f64::min)
    }

    struct Run {
        states: Vec<VehicleState>,
        finish_time_s: Option<f64>,
        max_deviation_m: f64,
        max_speed_m_s: f64,
        max_horizontal_accel_m_s2: f64,
        max_vertical_accel_m_s2: f64,
        max_yaw_step_rad: f64,
        solve_times_ms: Vec<f64>,
    }

    /// Closed loop: physics at 100 Hz, MPC at 10 Hz holding its command in between.
    fn fly(path: &[Waypoint], start: VehicleState, max_time_s: f64) -> Run {
        let limits = QuadrotorLimits::default();
        let mut quad = Quadrotor::new(start, limits.clone()).unwrap();
        let mut tracker = PathTracker::new(MpcConfig::default(), limits).unwrap();
        tracker.set_path(path, quad.state());
        let mut run = Run {
            states: vec![*quad.state()],
            finish_time_s: None,
            max_deviation_m: 0.0,
            max_speed_m_s: 0.0,
            max_horizontal_accel_m_s2: 0.0,
            max_vertical_accel_m_s2: 0.0,
            max_yaw_step_rad: 0.0,
            solve_times_ms: Vec::new(),
        };
        let mut cmd = Command::default();
        let steps = (max_time_s / PHYSICS_DT_S).round() as usize;
        for i in 0..steps {
            let t = i as f64 * PHYSICS_DT_S;
            if i % STEPS_PER_MPC == 0 {
                if tracker.finished(quad.state()) {
                    run.finish_time_s = Some(t);
                    break;
                }
                let start = Instant::now();
                cmd = tracker.command(quad.state(), t).unwrap();
                run.solve_times_ms.push(start.elapsed().as_secs_f64() * 1e3);
            }
            let yaw_before = quad.state().yaw_rad;
            quad.step(&cmd, PHYSICS_DT_S);
            let s = *quad.state();
            let a = quad.achieved_accel_m_s2();
            run.max_deviation_m = run
                .max_deviation_m
                .max(distance_to_polyline_m(path, s.position_m));
            run.max_speed_m_s = run.max_speed_m_s.max(s.velocity_m_s.length());
            run.max_horizontal_accel_m_s2 = run.max_horizontal_accel_m_s2.max(a.x.hypot(a.y));
            run.max_vertical_accel_m_s2 = run.max_vertical_accel_m_s2.max(a.z.abs());
            run.max_yaw_step_rad = run
                .max_yaw_step_rad
                .max(wrap_angle(s.yaw_rad - yaw_before).abs());
            run.states.push(s);
        }
        run
    }

    fn check_run(name: &str, path: &[Waypoint], run: &Run) {
        let limits = QuadrotorLimits::default();
        let length_m = path_length_m(path);
        let finish_s = run
            .finish_time_s
            .unwrap_or_else(|| panic!("{name}: did not finish"));
        let avg_speed = length_m / finish_s;
        println!(
            "{name}: {length_m:.2} m in {finish_s:.2} s, average {avg_speed:.3} m/s, \
             max deviation {:.3} m, max speed {:.3} m/s, max accel h {:.2} v {:.2} m/s^2",
            run.max_deviation_m,
            run.max_speed_m_s,
            run.max_horizontal_accel_m_s2,
            run.max_vertical_accel_m_s2
        );
        assert!(
            finish_s <= length_m / 0.5 + 4.0,
            "{name}: took {finish_s} s"
        );
        assert!((0.4..=0.6).contains(&avg_speed), "{name}: {avg_speed} m/s");
        assert!(run.max_deviation_m < 0.3, "{name}: {}", run.max_deviation_m);
        assert!(run.max_speed_m_s <= limits.max_speed_m_s + 1e-12);
        assert!(run.max_horizontal_accel_m_s2 <= limits.max_horizontal_accel_m_s2() + 1e-12);
        assert!(run.max_vertical_accel_m_s2 <= limits.max_vertical_accel_m_s2 + 1e-12);
        assert!(run.max_yaw_step_rad <= limits.max_yaw_rate_rad_s * PHYSICS_DT_S + 1e-12);
        let last = path[path.len() - 1];
        let end = run.states[run.states.len() - 1];
        assert!(end.position_m.distance(last.position_m) <= 0.15);
        assert!(end.velocity_m_s.length() < 0.1);
    }

    fn at(x: f64, y: f64, z: f64, yaw_rad: f64) -> VehicleState {
        VehicleState {
            position_m: DVec3::new(x, y, z),
            velocity_m_s: DVec3::ZERO,
            yaw_rad,
        }
    }

    #[test]
    fn straight_path_at_cruise_speed() {
        let path = [wp(0.0, 0.0, 1.0, 0.0), wp(10.0, 0.0, 1.0, 0.0)];
        let run = fly(&path, at(0.0, 0.0, 1.0, 0.0), 40.0);
        check_run("straight 10 m", &path, &run);
        // Cruising mid-path at the reference speed.
        let mid = run.states[1000];
        assert!((mid.velocity_m_s.x - 0.5).abs() < 0.02, "{mid:?}");
    }

    #[test]
    fn l_shaped_path_turns_the_corner() {
        use std::f64::consts::FRAC_PI_2;
        let path = [
            wp(0.0, 0.0, 1.0, 0.0),
            wp(5.0, 0.0, 1.0, 0.0),
            wp(5.0, 2.0, 1.0, FRAC_PI_2),
        ];
        let run = fly(&path, at(0.0, 0.0, 1.0, 0.0), 40.0);
        check_run("L 5 + 2 m", &path, &run);
        let end = run.states[run.states.len() - 1];
        assert!(wrap_angle(end.yaw_rad - FRAC_PI_2).abs() < 0.05, "{end:?}");
    }

    #[test]
    fn sloped_path_climbs() {
        let slope = 10f64.to_radians();
        let (h, v) = (10.0 * slope.cos(), 10.0 * slope.sin());
        let dir = DVec3::new(1.0, 1.0, 0.0).normalize() * h;
        let yaw = std::f64::consts::FRAC_PI_4;
        let path = [
            wp(0.0, 0.0, 1.0, yaw),
            wp(dir.x, dir.y, 1.0 + v, yaw),
            wp(
                dir.x,
                dir.y + 2.0,
                1.0 + v - 2.0 * slope.tan(),
                std::f64::consts::FRAC_PI_2,
            ),
        ];
        let run = fly(&path, at(0.0, 0.0, 1.0, 0.0), 50.0);
        check_run("10 deg slope up and down", &path, &run);
        let end = run.states[run.states.len() - 1];
        assert!((end.position_m.z - path[2].position_m.z).abs() < 0.15);
    }

    #[test]
    fn short_two_metre_path() {
        // The learned planner's paths are 2 m long.
        let path = [wp(0.0, 0.0, 1.0, 0.0), wp(1.2, 1.6, 1.0, 0.9)];
        let run = fly(&path, at(0.0, 0.0, 1.0, 0.0), 20.0);
        check_run("short 2 m", &path, &run);
    }

    #[test]
    fn starts_from_the_projection_onto_the_path() {
        // The robot is 0.2 m beside the path and 0.5 m past its first waypoint.
        let path = [wp(-0.5, 0.0, 1.0, 0.0), wp(4.0, 0.0, 1.0, 0.0)];
        let run = fly(&path, at(0.0, 0.2, 1.0, 0.0), 30.0);
        let finish_s = run.finish_time_s.unwrap();
        assert!(finish_s < 4.0 / 0.5 + 3.0, "{finish_s}");
        assert!(run.max_deviation_m <= 0.2 + 1e-9);
        // It never goes back towards the first waypoint.
        assert!(run.states.iter().all(|s| s.position_m.x > -0.02));
    }

    #[test]
    fn replanning_while_moving_keeps_the_speed() {
        let limits = QuadrotorLimits::default();
        let mut quad = Quadrotor::new(at(0.0, 0.0, 1.0, 0.0), limits.clone()).unwrap();
        let mut tracker = PathTracker::new(MpcConfig::default(), limits).unwrap();
        tracker.set_path(
            &[wp(0.0, 0.0, 1.0, 0.0), wp(10.0, 0.0, 1.0, 0.0)],
            quad.state(),
        );
        let mut cmd = Command::default();
        for i in 0..500 {
            if i % STEPS_PER_MPC == 0 {
                cmd = tracker
                    .command(quad.state(), i as f64 * PHYSICS_DT_S)
                    .unwrap();
            }
            quad.step(&cmd, PHYSICS_DT_S);
        }
        let s = *quad.state();
        tracker.set_path(
            &[wp(s.position_m.x, 0.0, 1.0, 0.0), wp(8.0, 0.0, 1.0, 0.0)],
            &s,
        );
        let (_, v_ref, _) = tracker.reference(0.0).unwrap();
        assert!((v_ref.x - s.velocity_m_s.x.min(0.5)).abs() < 1e-9);
        let cmd = tracker.command(&s, 0.0).unwrap();
        assert!(cmd.accel_m_s2.x.abs() < 0.5, "{cmd:?}");
    }

    #[test]
    fn closed_loop_is_deterministic() {
        let path = [
            wp(0.0, 0.0, 1.0, 0.0),
            wp(3.0, 1.0, 1.5, 0.3),
            wp(4.0, 3.0, 1.0, 1.2),
        ];
        let a = fly(&path, at(0.1, -0.1, 1.0, 0.5), 20.0);
        let b = fly(&path, at(0.1, -0.1, 1.0, 0.5), 20.0);
        assert_eq!(a.states.len(), b.states.len());
        let bits = |s: &VehicleState| {
            let mut v: Vec<u64> = s
                .position_m
                .to_array()
                .iter()
                .map(|x| x.to_bits())
                .collect();
            v.extend(s.velocity_m_s.to_array().iter().map(|x| x.to_bits()));
            v.push(s.yaw_rad.to_bits());
            v
        };
        for (x, y) in a.states.iter().zip(&b.states) {
            assert_eq!(bits(x), bits(y));
        }
        assert_eq!(a.finish_time_s, b.finish_time_s);
    }

    #[test]
    fn bad_configs_are_rejected() {
        let limits = QuadrotorLimits::default();
        let bad = [
            MpcConfig {
                horizon_steps: 0,
                ..Default::default()
            },
            MpcConfig {
                step_s: 0.0,
                ..Default::default()
            },
            MpcConfig {
                step_s: f64::NAN,
                ..Default::default()
            },
            MpcConfig {
                cruise_speed_m_s: 1.5,
                ..Default::default()
            },
            MpcConfig {
                cruise_speed_m_s: -0.5,
                ..Default::default()
            },
            MpcConfig {
                position_weight: 0.0,
                ..Default::default()
            },
            MpcConfig {
                accel_weight: -1.0,
                ..Default::default()
            },
            MpcConfig {
                goal_tolerance_m: 0.0,
                ..Default::default()
            },
            MpcConfig {
                max_solver_iterations: 0,
                ..Default::default()
            },
        ];
        for cfg in bad {
            let err = PathTracker::new(cfg, limits.clone()).unwrap_err();
            assert!(matches!(err, MpcError::InvalidConfig { .. }), "{err}");
        }
        let bad_limits = QuadrotorLimits {
            max_speed_m_s: 0.0,
            ..Default::default()
        };
        assert!(matches!(
            PathTracker::new(MpcConfig::default(), bad_limits),
            Err(MpcError::InvalidLimits(_))
        ));
        let err = PathTracker::new(
            MpcConfig {
                horizon_steps: 0,
                ..Default::default()
            },
            limits,
        )
        .unwrap_err();
        assert!(err.to_string().contains("horizon_steps"), "{err}");
    }

    #[test]
    fn config_serde_round_trip() {
        let cfg = MpcConfig::default();
        let json = serde_json::to_string(&cfg).unwrap();
        assert_eq!(serde_json::from_str::<MpcConfig>(&json).unwrap(), cfg);
        let partial: MpcConfig =
            serde_json::from_str(r#"{"cruise_speed_m_s": 0.7, "yaw_reference": "path_direction"}"#)
                .unwrap();
        assert_eq!(partial.cruise_speed_m_s, 0.7);
        assert_eq!(partial.yaw_reference, YawReference::PathDirection);
        assert_eq!(partial.horizon_steps, 20);
    }

    #[test]
    fn errors_instead_of_panics() {
        let limits = QuadrotorLimits::default();
        let mut tracker = PathTracker::new(MpcConfig::default(), limits).unwrap();
        let s = at(0.0, 0.0, 1.0, 0.0);
        assert_eq!(tracker.command(&s, 0.0), Err(MpcError::NoPath));
        assert!(tracker.finished(&s));
        tracker.set_path(&[wp(0.0, 0.0, 1.0, 0.0), wp(f64::NAN, 0.0, 1.0, 0.0)], &s);
        assert_eq!(tracker.command(&s, 0.0), Err(MpcError::NonFinitePath(1)));
        tracker.set_path(&[wp(0.0, 0.0, 1.0, 0.0), wp(1.0, 0.0, 1.0, 0.0)], &s);
        let nan_state = VehicleState {
            velocity_m_s: DVec3::new(f64::NAN, 0.0, 0.0),
            ..s
        };
        assert!(matches!(
            tracker.command(&nan_state, 0.0),
            Err(MpcError::NonFiniteInput(_))
        ));
        assert!(matches!(
            tracker.command(&s, f64::INFINITY),
            Err(MpcError::NonFiniteInput(_))
        ));
        // At the speed limit the QP stays feasible.
        let fast = VehicleState {
            velocity_m_s: DVec3::new(1.0, 0.0, 0.0),
            ..s
        };
        let cmd = tracker.command(&fast, 0.0).unwrap();
        assert!(cmd.accel_m_s2.x < 0.0);
        tracker.clear_path();
        assert_eq!(tracker.command(&s, 0.0), Err(MpcError::NoPath));
    }

    #[test]
    fn empty_and_single_point_paths_hold_position() {
        let limits = QuadrotorLimits::default();
        let mut tracker = PathTracker::new(MpcConfig::default(), limits).unwrap();
        let s = VehicleState {
            velocity_m_s: DVec3::new(0.3, 0.0, 0.0),
            ..at(1.0, 2.0, 3.0, 0.4)
        };
        tracker.set_path(&[], &s);
        let (p, v, yaw) = tracker.reference(5.0).unwrap();
        assert_eq!((p, v, yaw), (s.position_m, DVec3::ZERO, s.yaw_rad));
        let cmd = tracker.command(&s, 0.0).unwrap();
        assert!(cmd.accel_m_s2.x < 0.0, "brakes: {cmd:?}");
        assert_eq!(cmd.yaw_rate_rad_s, 0.0);
        let target = wp(1.5, 2.0, 3.0, 0.0);
        tracker.set_path(&[target, target], &s);
        assert_eq!(tracker.reference(0.0).unwrap().0, target.position_m);
        assert!(!tracker.finished(&s));
        assert!(tracker.finished(&at(1.45, 2.0, 3.05, 0.0)));
    }

    #[test]
    fn speed_profile_is_continuous_and_ends_at_the_goal() {
        for (d, v0) in [(10.0, 0.0), (0.1, 0.0), (2.0, 0.5), (0.05, 0.5), (0.0, 0.3)] {
            let prof = SpeedProfile::new(d, v0, 0.5, 1.0);
            let (mut d_prev, mut v_prev) = prof.at(0.0);
            assert!((v_prev - if d > 0.0 { v0 } else { 0.0 }).abs() < 1e-12);
            let mut t = 0.0;
            while t < prof.duration_s() + 1.0 {
                t += 1e-3;
                let (dd, vv) = prof.at(t);
                assert!(dd >= d_prev - 1e-12 && dd <= d + 1e-12);
                assert!((vv - v_prev).abs() < 0.01, "d {d} v0 {v0} t {t}");
                assert!(vv <= 0.5 + 1e-12);
                (d_prev, v_prev) = (dd, vv);
            }
            assert!((d_prev - d).abs() < 1e-9 && v_prev == 0.0);
        }
    }

    #[test]
    fn yaw_follows_path_direction_when_asked() {
        let limits = QuadrotorLimits::default();
        let cfg = MpcConfig {
            yaw_reference: YawReference::PathDirection,
            ..Default::default()
        };
        let mut tracker = PathTracker::new(cfg, limits.clone()).unwrap();
        let s = at(0.0, 0.0, 1.0, 0.0);
        // Up a vertical shaft, then along +y: the vertical leg borrows the +y heading.
        tracker.set_path(
            &[
                wp(0.0, 0.0, 1.0, 0.0),
                wp(0.0, 0.0, 3.0, 0.0),
                wp(0.0, 2.0, 3.0, 0.0),
            ],
            &s,
        );
        let (_, _, yaw) = tracker.reference(0.5).unwrap();
        assert!((yaw - std::f64::consts::FRAC_PI_2).abs() < 1e-12);
        let cmd = tracker.command(&s, 0.0).unwrap();
        assert_eq!(cmd.yaw_rate_rad_s, limits.max_yaw_rate_rad_s);
    }

    #[test]
    fn solve_time() {
        // Timing is only meaningful in release: `cargo test --release -p vehicle solve_time -- --nocapture`.
        use std::f64::consts::FRAC_PI_2;
        let path = [
            wp(0.0, 0.0, 1.0, 0.0),
            wp(5.0, 0.0, 1.0, 0.0),
            wp(5.0, 2.0, 1.5, FRAC_PI_2),
        ];
        let run = fly(&path, at(0.0, 0.0, 1.0, 0.0), 30.0);
        let mut times = run.solve_times_ms;
        times.sort_by(f64::total_cmp);
        let n = MpcConfig::default().horizon_steps;
        println!(
            "MPC solve ({} inputs, {} variables), {} closed-loop solves: median {:.3} ms, \
             p90 {:.3} ms, max {:.3} ms",
            3 * n,
            9 * n,
            times.len(),
            times[times.len() / 2],
            times[times.len() * 9 / 10],
            times[times.len() - 1],
        );
    }
}
