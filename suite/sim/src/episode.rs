//! What an episode is made of: its configuration (physics, LiDAR and MPC rates, compute charge,
//! limits), its setup (world, start, seed, provenance) and why it can fail to run.
//!
//! The episode owns time: planners read it from the `Observation`, never from a clock.
//! Only the measured planning cost depends on the machine; with `compute_charge: none` (or
//! `fixed_s`) an episode is a pure function of its inputs and seed.

use glam::DVec3;
use serde::{Deserialize, Serialize};

use planning::Pose;
use vehicle::{MpcConfig, MpcError, QuadrotorLimits, VehicleError};
use world::{LidarConfig, LidarConfigError, RobotBox, World};

use crate::record::RecordError;
use crate::result::{Provenance, ScenarioInfo};

/// How the wall time of `plan()` is charged to mission time (the robot hovers meanwhile).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum ComputeCharge {
    /// The measured wall time (the paper's setting: a slow planner pays for its thinking).
    #[default]
    Measured,
    /// Nothing: planning is free (deterministic mission time).
    None,
    /// A fixed time per call [s] (deterministic, models a known planner cost).
    FixedS(f64),
}

/// Episode parameters. Defaults follow the paper's setup.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct EpisodeConfig {
    /// Physics step [s] (100 Hz).
    pub physics_step_s: f64,
    /// MPC solves per second [Hz]; the command is held between solves.
    pub mpc_rate_hz: f64,
    /// The LiDAR.
    pub lidar: LidarConfig,
    /// Vehicle limits.
    pub vehicle: QuadrotorLimits,
    /// Path tracking.
    pub mpc: MpcConfig,
    /// Collision box of the robot.
    pub robot: RobotBox,
    /// Ground-truth coverage voxel size [m] (0.2, as the expert's map).
    pub coverage_voxel_m: f64,
    /// How planning time is charged.
    pub compute_charge: ComputeCharge,
    /// End the episode after this long without new explored volume [s] (60).
    pub stall_timeout_s: f64,
    /// Mission budget [s]; `None` uses the scenario's.
    pub budget_s: Option<f64>,
    /// Scans handed to the planner, newest first (the policy's window N_L = 3).
    pub scans_in_observation: usize,
    /// Give up on a path after this multiple of its nominal flight time (plus
    /// `path_timeout_slack_s`) and replan.
    pub path_timeout_factor: f64,
    /// Added to every path's time allowance [s] (5: the time to accelerate, stop and turn to
    /// the path's headings, which a short path's nominal time does not cover).
    pub path_timeout_slack_s: f64,
    /// Spread ray casting and coverage over rayon threads (results are identical).
    pub parallel_sensing: bool,
    /// Run the planners' `observe` (their map updates) on a thread of its own, beside the
    /// flight, the sweep's coverage and the next cast, and wait for it only before the
    /// planners are read (a plan) or given the next scan (true). The same trajectory either
    /// way; the planners' mapping times then share the machine with the episode's other work.
    /// Planners whose last `observe` took under 0.1 ms observe in line all the same (the
    /// hand-over would cost more), as do episodes run on a rayon worker.
    pub observe_in_background: bool,
    /// Replan once this far along the current path [m], whatever its length: the expert's
    /// trigger during data collection ("about every 2 m", as the paper). `None` (the
    /// default) flies every path to its end.
    pub replan_after_m: Option<f64>,
    /// Arc length at which an iteration's path direction is taken for the records [m] (2.0:
    /// the policy's path length and the labels' delta_max).
    pub direction_arc_m: f64,
    /// Coverage is also counted apart within this range of the sensor [m] (50: the expert's
    /// integration range, as gbplanner1's mine configs set it), for `e_r` comparable with
    /// a map that integrates rays only that far. Planners never see it.
    pub near_range_m: f64,
}

impl Default for EpisodeConfig {
    fn default() -> Self {
        EpisodeConfig {
            physics_step_s: 0.01,
            mpc_rate_hz: 10.0,
            lidar: LidarConfig::default(),
            vehicle: QuadrotorLimits::default(),
            mpc: MpcConfig::default(),
            robot: RobotBox::default(),
            coverage_voxel_m: 0.2,
            compute_charge: ComputeCharge::Measured,
            stall_timeout_s: 60.0,
            budget_s: None,
            scans_in_observation: 3,
            path_timeout_factor: 3.0,
            path_timeout_slack_s: 5.0,
            parallel_sensing: true,
            observe_in_background: true,
            replan_after_m: None,
            direction_arc_m: 2.0,
            near_range_m: 50.0,
        }
    }
}

/// Why an episode could not run (as opposed to how it ended, which is a [`Termination`]).
#[derive(Debug, thiserror::Error)]
pub enum EpisodeError {
    /// A configuration value is out of range.
    #[error("episode configuration: `{field}` {reason}")]
    Config {
        /// The offending field (the first, when a rule ties several).
        field: &'static str,
        /// What the field must satisfy.
        reason: &'static str,
    },
    /// The LiDAR configuration is unusable.
    #[error(transparent)]
    Lidar(#[from] LidarConfigError),
    /// The MPC failed.
    #[error(transparent)]
    Mpc(#[from] MpcError),
    /// The vehicle limits are unusable.
    #[error(transparent)]
    Vehicle(#[from] VehicleError),
    /// The recorder lost data.
    #[error(transparent)]
    Record(#[from] RecordError),
}

/// Live numbers for a progress display.
#[derive(Debug, Clone, Copy)]
pub struct Progress {
    /// Mission time [s].
    pub mission_time_s: f64,
    /// Budget [s].
    pub budget_s: f64,
    /// Explored volume [m³].
    pub explored_volume_m3: f64,
    /// Paths planned so far.
    pub paths_planned: usize,
}

/// What an episode runs on.
pub struct EpisodeSetup<'a> {
    /// The world (ground truth).
    pub world: &'a World,
    /// Scenario facts for the result.
    pub scenario: ScenarioInfo,
    /// Start pose.
    pub start: Pose,
    /// Scenario budget [s] (overridden by `EpisodeConfig::budget_s`).
    pub budget_s: f64,
    /// Episode seed.
    pub seed: u64,
    /// Provenance to record.
    pub provenance: Provenance,
    /// Planner configuration to record.
    pub planner_config: serde_json::Value,
    /// Model hash to record.
    pub model_hash: Option<String>,
}

impl<'a> EpisodeSetup<'a> {
    /// The setup of an episode in `scenario`'s world with `seed`: scenario facts (file and its
    /// blake3, budget, mesh size), its start pose and budget; provenance, planner config and
    /// model hash empty, for the caller to fill.
    pub fn new(world: &'a World, scenario: &scenario::Scenario, seed: u64) -> Self {
        let file_hash = std::fs::read(&scenario.path)
            .map(|bytes| blake3::hash(&bytes).to_hex().to_string())
            .unwrap_or_default();
        EpisodeSetup {
            world,
            scenario: ScenarioInfo {
                name: scenario.name.clone(),
                file: scenario.path.display().to_string(),
                file_hash,
                mesh_file_hash: match &scenario.world {
                    scenario::WorldSpec::Mesh(m) => Some(m.file_hash.clone()),
                    scenario::WorldSpec::Tunnels(_) => None,
                },
                mission_budget_s: scenario.mission_budget_s,
                interior_volume_m3: 0.0,
                mesh_triangles: world.triangle_count(),
            },
            start: Pose::new(
                DVec3::from(scenario.start.position_m),
                scenario.start.yaw_rad,
            ),
            budget_s: scenario.mission_budget_s,
            seed,
            provenance: Provenance::default(),
            planner_config: serde_json::Value::Null,
            model_hash: None,
        }
    }
}

pub(crate) fn validate(c: &EpisodeConfig) -> Result<(), EpisodeError> {
    let bad = |field, reason| Err(EpisodeError::Config { field, reason });
    if !(c.physics_step_s > 0.0 && c.physics_step_s <= 0.05) {
        return bad("physics_step_s", "must be in (0, 0.05]");
    }
    if !(c.mpc_rate_hz > 0.0 && c.mpc_rate_hz <= 1.0 / c.physics_step_s) {
        return bad("mpc_rate_hz", "must be > 0 and at most the physics rate");
    }
    let steps = 1.0 / c.mpc_rate_hz / c.physics_step_s;
    if (steps - steps.round()).abs() > 1e-6 * steps {
        return bad(
            "mpc_rate_hz",
            "must divide the physics rate (a whole number of physics steps per command)",
        );
    }
    // The MPC predicts in steps of `mpc.step_s` and its command is held for 1 / mpc_rate_hz:
    // a mismatch would track a model of the wrong time scale.
    if !((c.mpc.step_s * c.mpc_rate_hz - 1.0).abs() <= 1e-9) {
        return bad(
            "mpc.step_s",
            "must equal 1 / mpc_rate_hz (the MPC's step is the command period)",
        );
    }
    if !(c.coverage_voxel_m >= 0.05 && c.coverage_voxel_m <= 1.0) {
        return bad("coverage_voxel_m", "must be in [0.05, 1]");
    }
    if !(c.stall_timeout_s > 0.0) {
        return bad("stall_timeout_s", "must be > 0");
    }
    if c.budget_s.is_some_and(|b| !(b > 0.0)) {
        return bad("budget_s", "must be > 0");
    }
    if let ComputeCharge::FixedS(s) = c.compute_charge
        && !(s >= 0.0)
    {
        return bad("compute_charge", "fixed_s must be >= 0");
    }
    if c.scans_in_observation == 0 {
        return bad("scans_in_observation", "must be at least 1");
    }
    if c.robot.size_m.iter().any(|s| !(*s > 0.0)) {
        return bad("robot.size_m", "must be > 0 on every axis");
    }
    if !(c.path_timeout_factor >= 1.0) {
        return bad("path_timeout_factor", "must be >= 1");
    }
    if !(c.path_timeout_slack_s >= 0.0 && c.path_timeout_slack_s.is_finite()) {
        return bad("path_timeout_slack_s", "must be finite and >= 0");
    }
    if c.replan_after_m
        .is_some_and(|d| !(d > 0.0 && d.is_finite()))
    {
        return bad("replan_after_m", "must be finite and > 0");
    }
    if !(c.direction_arc_m > 0.0 && c.direction_arc_m.is_finite()) {
        return bad("direction_arc_m", "must be finite and > 0");
    }
    if !(c.near_range_m > 0.0 && c.near_range_m.is_finite()) {
        return bad("near_range_m", "must be finite and > 0");
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn refused(c: EpisodeConfig, field: &str) {
        match validate(&c) {
            Err(e @ EpisodeError::Config { .. }) => {
                let m = e.to_string();
                assert!(m.contains(field), "{field}: {m}");
            }
            other => panic!("{field}: expected a config error, got {other:?}"),
        }
    }

    #[test]
    fn the_defaults_validate_and_inconsistent_rates_do_not() {
        assert!(validate(&EpisodeConfig::default()).is_ok());
        // 20 Hz commands with the default 0.1 s MPC step: the model's time scale is wrong.
        refused(
            EpisodeConfig {
                mpc_rate_hz: 20.0,
                ..EpisodeConfig::default()
            },
            "mpc.step_s",
        );
        // Both at 20 Hz is consistent.
        let fast = EpisodeConfig {
            mpc_rate_hz: 20.0,
            mpc: MpcConfig {
                step_s: 0.05,
                ..MpcConfig::default()
            },
            ..EpisodeConfig::default()
        };
        assert!(validate(&fast).is_ok());
        // 30 Hz does not divide the 100 Hz physics rate.
        refused(
            EpisodeConfig {
                mpc_rate_hz: 30.0,
                mpc: MpcConfig {
                    step_s: 1.0 / 30.0,
                    ..MpcConfig::default()
                },
                ..EpisodeConfig::default()
            },
            "divide the physics rate",
        );
        refused(
            EpisodeConfig {
                path_timeout_slack_s: -1.0,
                ..EpisodeConfig::default()
            },
            "path_timeout_slack_s",
        );
    }
}
