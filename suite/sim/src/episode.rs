//! The episode loop: physics at a fixed step, LiDAR at its rate, MPC at its own, planning when a
//! path is done; it measures `plan()`, charges it as hover, counts collisions and coverage.
//!
//! The episode owns time: planners read it from the `Observation`, never from a clock.
//! Only the measured planning cost depends on the machine; with `compute_charge: none` (or
//! `fixed_s`) an episode is a pure function of its inputs and seed.

use std::collections::VecDeque;
use std::sync::Arc;
use std::time::Instant;

use glam::DVec3;
use serde::{Deserialize, Serialize};

use planning::{Observation, Plan, PlanError, Planner, Pose, Scan};
use vehicle::{
    MpcConfig, MpcError, PathTracker, Quadrotor, QuadrotorLimits, VehicleError, VehicleState,
};
use world::{Coverage, Lidar, LidarConfig, LidarConfigError, RobotBox, World};

use crate::record::{RecordError, Recorder};
use crate::result::{
    EpisodeResult, IterationRecord, Provenance, ScenarioInfo, Termination, TimeStats, VolumeSample,
    exploration_rates,
};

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
    /// Give up on a path after this multiple of its nominal flight time (+5 s) and replan.
    pub path_timeout_factor: f64,
    /// Spread ray casting and coverage over rayon threads (results are identical).
    pub parallel_sensing: bool,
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
            parallel_sensing: true,
        }
    }
}

/// Why an episode could not run (as opposed to how it ended, which is a [`Termination`]).
#[derive(Debug, thiserror::Error)]
pub enum EpisodeError {
    /// A configuration value is out of range.
    #[error("episode configuration: {0}")]
    Config(String),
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

/// Runs one episode to its end.
pub fn run_episode(
    setup: EpisodeSetup<'_>,
    config: &EpisodeConfig,
    planner: &mut dyn Planner,
    recorder: &mut dyn Recorder,
    mut on_progress: impl FnMut(&Progress),
) -> Result<EpisodeResult, EpisodeError> {
    validate(config)?;
    let wall_start = Instant::now();
    let world = setup.world;
    let lidar = Lidar::new(config.lidar.clone())?;
    let steps_per_scan = (lidar.period_s() / config.physics_step_s).round().max(1.0) as u64;
    let mut sensors = Sensors {
        coverage: Coverage::new(world, config.coverage_voxel_m as f32),
        lidar,
        scans: VecDeque::new(),
        scan_index: 0,
        seed: setup.seed,
        keep: config.scans_in_observation.max(1),
        parallel: config.parallel_sensing,
        mapping_s: Vec::new(),
        series: Vec::new(),
    };
    let mut tracker = PathTracker::new(config.mpc.clone(), config.vehicle.clone())?;
    let mut quad = Quadrotor::new(
        VehicleState {
            position_m: setup.start.position_m,
            velocity_m_s: DVec3::ZERO,
            yaw_rad: setup.start.yaw_rad,
        },
        config.vehicle.clone(),
    )?;
    let budget_s = config.budget_s.unwrap_or(setup.budget_s);
    let dt = config.physics_step_s;
    let steps_per_second = (1.0 / dt).round().max(1.0) as u64;
    let steps_per_mpc = ((1.0 / config.mpc_rate_hz) / dt).round().max(1.0) as u64;

    planner.reset();
    recorder.world(world.surface())?;

    let mut hasher = blake3::Hasher::new();
    let mut mission_s = 0.0f64;
    let mut flight_s = 0.0f64;
    let mut step: u64 = 0;
    let mut last_gain_mission_s = 0.0f64;
    let mut iterations = Vec::new();
    let mut compute = Vec::new();
    let mut trajectory = Vec::new();
    let mut distance_m = 0.0f64;
    let mut paths_planned = 0usize;
    let mut path_deadline_s: Option<f64> = None;
    let mut path_started_flight_s = 0.0;
    let mut command = None;

    // First sweep before the first plan.
    sensors.sweep(world, quad.pose(), mission_s, flight_s, planner, recorder)?;

    let (termination, detail) = 'episode: loop {
        // Plan when there is no path to follow.
        if path_deadline_s.is_none() {
            let velocity_m_s = quad.state().velocity_m_s;
            quad.hover();
            let pose = quad.pose();
            let scan_refs: Vec<Arc<Scan>> = sensors.scans.iter().cloned().collect();
            let obs = Observation {
                time_s: mission_s,
                pose,
                velocity_m_s,
                scans: &scan_refs,
            };
            let t = Instant::now();
            let outcome = planner.plan(&obs);
            let took_s = t.elapsed().as_secs_f64();
            compute.push(took_s);
            let charged = match config.compute_charge {
                ComputeCharge::Measured => took_s,
                ComputeCharge::None => 0.0,
                ComputeCharge::FixedS(s) => s,
            };
            let (plan, error) = match outcome {
                Ok(plan) => (plan, None),
                Err(e) => (Plan::default(), Some(e)),
            };
            iterations.push(IterationRecord {
                index: iterations.len(),
                mission_time_s: mission_s,
                flight_time_s: flight_s,
                compute_time_s: took_s,
                charged_time_s: charged,
                pose,
                path_length_m: plan.length_m(),
                waypoints: plan.path.len(),
                candidates: plan.candidates.len(),
                explored_volume_m3: sensors.coverage.explored_volume_m3(),
                done: plan.done,
                error: error.as_ref().map(ToString::to_string),
                stats: plan.stats.clone(),
            });
            hasher.update(b"plan");
            for w in &plan.path {
                hash_pose(&mut hasher, &Pose::new(w.position_m, w.yaw_rad));
            }
            mission_s += charged;
            recorder.plan(mission_s, &plan)?;
            if recorder.wants_debug()
                && let Some(view) = planner.debug_view()
            {
                recorder.debug_view(mission_s, &view)?;
            }
            if let Some(e) = error {
                break 'episode (Termination::PlannerError, e.to_string());
            }
            if plan.done {
                break 'episode (
                    Termination::Done,
                    "the planner reported exploration complete".into(),
                );
            }
            if plan.path.len() < 2 {
                let e = PlanError::NoPath(
                    "the planner returned a path with fewer than two waypoints".into(),
                );
                break 'episode (Termination::PlannerError, e.to_string());
            }
            if plan
                .path
                .iter()
                .any(|w| !(w.position_m.is_finite() && w.yaw_rad.is_finite()))
            {
                let e = PlanError::Internal("the planner returned a non-finite waypoint".into());
                break 'episode (Termination::PlannerError, e.to_string());
            }
            // The compute charge may already have used the budget: the path is not flown.
            if mission_s >= budget_s {
                break 'episode (
                    Termination::Budget,
                    format!("mission budget of {budget_s} s used"),
                );
            }
            paths_planned += 1;
            tracker.set_path(&plan.path, quad.state());
            path_started_flight_s = flight_s;
            let nominal = plan.length_m() / config.mpc.cruise_speed_m_s;
            path_deadline_s = Some(flight_s + nominal * config.path_timeout_factor + 5.0);
            command = None;
        }

        // One physics step.
        if step.is_multiple_of(steps_per_mpc) || command.is_none() {
            match tracker.command(quad.state(), flight_s - path_started_flight_s) {
                Ok(c) => command = Some(c),
                Err(e) => break 'episode (Termination::TrackerError, e.to_string()),
            }
        }
        let before = quad.state().position_m;
        if let Some(cmd) = &command {
            quad.step(cmd, dt);
        }
        step += 1;
        flight_s += dt;
        mission_s += dt;
        let pose = quad.pose();
        distance_m += (pose.position_m - before).length();
        hash_pose(&mut hasher, &pose);
        recorder.pose(mission_s, &pose)?;
        if step.is_multiple_of(steps_per_second) {
            trajectory.push((mission_s, pose));
        }
        if world.robot_box_touches_wall(&pose, &config.robot) {
            break 'episode (
                Termination::Collision,
                format!(
                    "robot box touched a wall at {:.2?}",
                    pose.position_m.to_array()
                ),
            );
        }
        if step.is_multiple_of(steps_per_scan) {
            let grew = sensors.sweep(world, pose, mission_s, flight_s, planner, recorder)?;
            if grew {
                last_gain_mission_s = mission_s;
            }
            on_progress(&Progress {
                mission_time_s: mission_s,
                budget_s,
                explored_volume_m3: sensors.coverage.explored_volume_m3(),
                paths_planned,
            });
        }
        if tracker.finished(quad.state()) || path_deadline_s.is_some_and(|d| flight_s >= d) {
            path_deadline_s = None;
        }
        if mission_s >= budget_s {
            break 'episode (
                Termination::Budget,
                format!("mission budget of {budget_s} s used"),
            );
        }
        if mission_s - last_gain_mission_s >= config.stall_timeout_s {
            break 'episode (
                Termination::Stall,
                format!("no new explored volume for {} s", config.stall_timeout_s),
            );
        }
    };
    recorder.finish()?;
    let mut volume_series = std::mem::take(&mut sensors.series);
    volume_series.push(VolumeSample {
        mission_time_s: mission_s,
        flight_time_s: flight_s,
        explored_volume_m3: sensors.coverage.explored_volume_m3(),
    });
    let (rate, rate_flight) = exploration_rates(&volume_series);
    let wall_s = wall_start.elapsed().as_secs_f64();
    let mut scenario = setup.scenario;
    scenario.interior_volume_m3 = sensors.coverage.interior_volume_m3();
    scenario.mission_budget_s = budget_s;
    Ok(EpisodeResult {
        schema_version: crate::result::SCHEMA_VERSION,
        scenario,
        planner: planner.name().to_string(),
        planner_config: setup.planner_config,
        model_hash: setup.model_hash,
        seed: setup.seed,
        config: config.clone(),
        provenance: setup.provenance,
        mission_time_s: mission_s,
        flight_time_s: flight_s,
        explored_volume_m3: sensors.coverage.explored_volume_m3(),
        coverage_fraction: sensors.coverage.coverage_fraction(),
        exploration_rate_m3_s: rate,
        exploration_rate_flight_m3_s: rate_flight,
        paths_planned,
        compute_time_s: TimeStats::of(&compute),
        mapping_time_s: TimeStats::of(&sensors.mapping_s),
        collisions: usize::from(termination == Termination::Collision),
        termination,
        termination_detail: detail,
        trajectory_hash: hasher.finalize().to_hex().to_string(),
        distance_flown_m: distance_m,
        wall_time_s: wall_s,
        realtime_factor: if wall_s > 0.0 {
            mission_s / wall_s
        } else {
            0.0
        },
        iterations,
        volume_series,
        trajectory,
    })
}

/// The LiDAR with what it feeds: coverage, the planner's scan window, the volume series.
struct Sensors {
    lidar: Lidar,
    coverage: Coverage,
    scans: VecDeque<Arc<Scan>>,
    scan_index: u64,
    seed: u64,
    keep: usize,
    parallel: bool,
    mapping_s: Vec<f64>,
    series: Vec<VolumeSample>,
}

impl Sensors {
    /// One sweep from `pose`: coverage, the planner's `observe`, the recorder. True if the
    /// sweep observed new volume.
    fn sweep(
        &mut self,
        world: &World,
        pose: Pose,
        mission_s: f64,
        flight_s: f64,
        planner: &mut dyn Planner,
        recorder: &mut dyn Recorder,
    ) -> Result<bool, RecordError> {
        let noise_seed = self.seed.wrapping_mul(0x9E37_79B9_7F4A_7C15) ^ self.scan_index;
        self.scan_index += 1;
        let ranges = self.lidar.sweep(world, &pose, noise_seed, self.parallel);
        let ends = self.lidar.ray_ends(&ranges, &pose);
        let new = self
            .coverage
            .integrate(pose.position_m.as_vec3(), &ends, self.parallel);
        let scan = Arc::new(self.lidar.scan(&ranges, pose, mission_s));
        let t = Instant::now();
        planner.observe(&scan);
        self.mapping_s.push(t.elapsed().as_secs_f64());
        recorder.scan(&scan)?;
        self.scans.push_front(scan);
        self.scans.truncate(self.keep);
        self.series.push(VolumeSample {
            mission_time_s: mission_s,
            flight_time_s: flight_s,
            explored_volume_m3: self.coverage.explored_volume_m3(),
        });
        Ok(new > 0)
    }
}

fn hash_pose(hasher: &mut blake3::Hasher, pose: &Pose) {
    for v in [
        pose.position_m.x,
        pose.position_m.y,
        pose.position_m.z,
        pose.yaw_rad,
    ] {
        hasher.update(&v.to_le_bytes());
    }
}

fn validate(c: &EpisodeConfig) -> Result<(), EpisodeError> {
    let bad = |m: &str| Err(EpisodeError::Config(m.to_string()));
    if !(c.physics_step_s > 0.0 && c.physics_step_s <= 0.05) {
        return bad("physics_step_s must be in (0, 0.05]");
    }
    if !(c.mpc_rate_hz > 0.0 && c.mpc_rate_hz <= 1.0 / c.physics_step_s) {
        return bad("mpc_rate_hz must be > 0 and at most the physics rate");
    }
    if !(c.coverage_voxel_m >= 0.05 && c.coverage_voxel_m <= 1.0) {
        return bad("coverage_voxel_m must be in [0.05, 1]");
    }
    if !(c.stall_timeout_s > 0.0) {
        return bad("stall_timeout_s must be > 0");
    }
    if c.budget_s.is_some_and(|b| !(b > 0.0)) {
        return bad("budget_s must be > 0");
    }
    if let ComputeCharge::FixedS(s) = c.compute_charge
        && !(s >= 0.0)
    {
        return bad("compute_charge fixed_s must be >= 0");
    }
    if c.scans_in_observation == 0 {
        return bad("scans_in_observation must be at least 1");
    }
    if c.robot.size_m.iter().any(|s| !(*s > 0.0)) {
        return bad("robot.size_m must be > 0 on every axis");
    }
    if !(c.path_timeout_factor >= 1.0) {
        return bad("path_timeout_factor must be >= 1");
    }
    Ok(())
}
