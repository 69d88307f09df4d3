//! One episode as a value: [`Episode`] holds the world, vehicle, sensors, planner and clocks,
//! with one method per stage of the loop (plan, track, step physics, sense, check limits, score).
//!
//! [`run_episode`] drives the stages in a fixed order; the order and every figure are part of
//! the episode's definition (the trajectory hash covers the flown poses and planned paths).

use std::collections::VecDeque;
use std::sync::Arc;
use std::time::Instant;

use glam::DVec3;
use planning::{Observation, Plan, PlanError, Planner, Pose, Scan};
use vehicle::{Command, PathTracker, Quadrotor, VehicleState};
use world::{Coverage, Lidar, World};

use crate::observer::{Observer, PlannerSlot, Planners};
use crate::sensors::{Sensors, Truth};

use crate::episode::{
    ComputeCharge, EpisodeConfig, EpisodeError, EpisodeSetup, Progress, validate,
};
use crate::record::Recorder;
use crate::result::{
    EpisodeResult, IterationRecord, Provenance, ScenarioInfo, ShadowRecord, ShadowSummary,
    StageWall, Termination, TimeStats, VolumeSample, exploration_rates,
};
use crate::shadow::{Extras, Flown, IterationView, path_direction, path_is_clear};

/// Step of the take-over check's sweep of the robot box along a path [m] (half a coverage
/// voxel at the default 0.2 m).
const CLEAR_CHECK_STEP_M: f64 = 0.1;

/// How an episode ended: the termination and a sentence saying why.
pub type End = (Termination, String);

/// Runs one episode to its end.
pub fn run_episode(
    setup: EpisodeSetup<'_>,
    config: &EpisodeConfig,
    planner: &mut dyn Planner,
    recorder: &mut dyn Recorder,
    on_progress: impl FnMut(&Progress),
) -> Result<EpisodeResult, EpisodeError> {
    run_episode_with(
        setup,
        config,
        planner,
        recorder,
        Extras::default(),
        on_progress,
    )
}

/// Runs one episode to its end with a shadow planner and/or an iteration sink.
pub fn run_episode_with<'a>(
    setup: EpisodeSetup<'a>,
    config: &'a EpisodeConfig,
    planner: &'a mut dyn Planner,
    recorder: &'a mut dyn Recorder,
    extras: Extras<'a>,
    on_progress: impl FnMut(&Progress),
) -> Result<EpisodeResult, EpisodeError> {
    // On a rayon worker the planners observe in line (as coverage integrates there): a
    // planner's `observe` that joins on the pool could otherwise wait on workers that all
    // wait on their observers.
    if !config.observe_in_background || rayon::current_thread_index().is_some() {
        let episode = Episode::start_with(setup, config, planner, recorder, extras)?;
        return drive(episode, on_progress);
    }
    std::thread::scope(|scope| {
        let observer = Observer::spawn(scope);
        let episode =
            Episode::start_inner(setup, config, planner, recorder, extras, Some(observer))?;
        drive(episode, on_progress)
    })
}

/// The stages in the loop's order until one ends the episode, then the score.
fn drive(
    mut episode: Episode<'_>,
    mut on_progress: impl FnMut(&Progress),
) -> Result<EpisodeResult, EpisodeError> {
    let end = loop {
        if episode.needs_plan()
            && let Some(end) = episode.plan()?
        {
            break end;
        }
        if let Some(end) = episode.track() {
            break end;
        }
        if let Some(end) = episode.step_physics()? {
            break end;
        }
        if episode.scan_due() {
            episode.sense()?;
            on_progress(&episode.progress());
        }
        if let Some(end) = episode.check_limits() {
            break end;
        }
    };
    episode.finish(end)
}

/// The state of a running episode (see the module documentation).
pub struct Episode<'a> {
    world: &'a World,
    config: &'a EpisodeConfig,
    /// The planner and the shadow (taken out of the extras), and where they observe.
    planners: PlannerSlot<'a>,
    recorder: &'a mut dyn Recorder,
    extras: Extras<'a>,
    shadow_compute: Vec<f64>,
    take_overs: usize,
    scenario: ScenarioInfo,
    provenance: Provenance,
    planner_config: serde_json::Value,
    model_hash: Option<String>,
    seed: u64,
    wall_start: Instant,
    /// The episode thread's wall time by stage so far (planning's is in `compute` and
    /// `shadow_compute`, mapping's in `planners`, coverage's in `sensors.truth`).
    wall: StageWall,
    sensors: Sensors,
    tracker: PathTracker,
    quad: Quadrotor,
    budget_s: f64,
    steps_per_second: u64,
    steps_per_mpc: u64,
    steps_per_scan: u64,
    hasher: blake3::Hasher,
    mission_s: f64,
    flight_s: f64,
    step: u64,
    iterations: Vec<IterationRecord>,
    compute: Vec<f64>,
    trajectory: Vec<(f64, Pose)>,
    distance_m: f64,
    paths_planned: usize,
    /// Flight time by which the current path must be done; `None` = no path (plan next).
    path_deadline_s: Option<f64>,
    path_started_flight_s: f64,
    /// Distance flown since the current path started [m] (for `replan_after_m`).
    path_flown_m: f64,
    command: Option<Command>,
}

impl<'a> Episode<'a> {
    /// Checks the config, builds sensors, tracker and vehicle at the start pose, resets the
    /// planner, hands the world to the recorder and takes the first sweep (before any plan).
    pub fn start(
        setup: EpisodeSetup<'a>,
        config: &'a EpisodeConfig,
        planner: &'a mut dyn Planner,
        recorder: &'a mut dyn Recorder,
    ) -> Result<Self, EpisodeError> {
        Self::start_with(setup, config, planner, recorder, Extras::default())
    }

    /// [`Episode::start`] with a shadow planner and/or an iteration sink (the shadow is reset
    /// and sees the first sweep too). The planners observe in line, whatever
    /// `observe_in_background` says ([`run_episode_with`] gives them a thread of their own):
    /// the result's `wall_by_stage_s.mapping_background_s` is then 0.
    pub fn start_with(
        setup: EpisodeSetup<'a>,
        config: &'a EpisodeConfig,
        planner: &'a mut dyn Planner,
        recorder: &'a mut dyn Recorder,
        extras: Extras<'a>,
    ) -> Result<Self, EpisodeError> {
        Self::start_inner(setup, config, planner, recorder, extras, None)
    }

    /// [`Episode::start_with`], the planners observing on `observer`'s thread if given.
    fn start_inner(
        setup: EpisodeSetup<'a>,
        config: &'a EpisodeConfig,
        planner: &'a mut dyn Planner,
        recorder: &'a mut dyn Recorder,
        mut extras: Extras<'a>,
        observer: Option<Observer<'a>>,
    ) -> Result<Self, EpisodeError> {
        validate(config)?;
        let wall_start = Instant::now();
        let world = setup.world;
        let lidar = Lidar::new(config.lidar.clone())?;
        let dt = config.physics_step_s;
        let steps_per_scan = (lidar.period_s() / dt).round().max(1.0) as u64;
        let sensors = Sensors {
            truth: Truth::new(
                Coverage::new(world, config.coverage_voxel_m as f32)
                    .with_near_range(config.near_range_m as f32),
            ),
            lidar: Arc::new(lidar),
            scans: VecDeque::new(),
            scan_index: 0,
            seed: setup.seed,
            keep: config.scans_in_observation.max(1),
            parallel: config.parallel_sensing,
        };
        let tracker = PathTracker::new(config.mpc.clone(), config.vehicle.clone())?;
        let quad = Quadrotor::new(
            VehicleState {
                position_m: setup.start.position_m,
                velocity_m_s: DVec3::ZERO,
                yaw_rad: setup.start.yaw_rad,
            },
            config.vehicle.clone(),
        )?;
        planner.reset();
        let mut shadow = extras.shadow.take();
        if let Some(shadow) = shadow.as_mut() {
            shadow.planner.reset();
        }
        let planners = PlannerSlot::new(Planners { planner, shadow }, observer);
        let mut episode = Episode {
            world,
            config,
            planners,
            recorder,
            extras,
            shadow_compute: Vec::new(),
            take_overs: 0,
            scenario: setup.scenario,
            provenance: setup.provenance,
            planner_config: setup.planner_config,
            model_hash: setup.model_hash,
            seed: setup.seed,
            wall_start,
            wall: StageWall::default(),
            sensors,
            tracker,
            quad,
            budget_s: config.budget_s.unwrap_or(setup.budget_s),
            steps_per_second: (1.0 / dt).round().max(1.0) as u64,
            steps_per_mpc: ((1.0 / config.mpc_rate_hz) / dt).round().max(1.0) as u64,
            steps_per_scan,
            hasher: blake3::Hasher::new(),
            mission_s: 0.0,
            flight_s: 0.0,
            step: 0,
            iterations: Vec::new(),
            compute: Vec::new(),
            trajectory: Vec::new(),
            distance_m: 0.0,
            paths_planned: 0,
            path_deadline_s: None,
            path_started_flight_s: 0.0,
            path_flown_m: 0.0,
            command: None,
        };
        let t = Instant::now();
        episode.recorder.world(world.surface())?;
        episode.wall.logging_s += t.elapsed().as_secs_f64();
        episode.sense()?;
        Ok(episode)
    }

    /// True when there is no path to follow.
    pub fn needs_plan(&self) -> bool {
        self.path_deadline_s.is_none()
    }

    /// The planning stage: hover, observe, call `plan()` and time it, charge the time, record
    /// the iteration, then end the episode (done, planner error, budget) or start the path.
    pub fn plan(&mut self) -> Result<Option<End>, EpisodeError> {
        // Every sweep's coverage and every `observe` is in before the plan: the iteration
        // records the coverage, the planners plan on every scan, and the planner's time is
        // measured alone on the machine.
        let explored_volume_m3 = self.sensors.truth.coverage().explored_volume_m3();
        let planners = self.planners.get();
        let velocity_m_s = self.quad.state().velocity_m_s;
        self.quad.hover();
        let pose = self.quad.pose();
        let scan_refs: Vec<Arc<Scan>> = self.sensors.scans.iter().cloned().collect();
        let obs = Observation {
            time_s: self.mission_s,
            pose,
            velocity_m_s,
            scans: &scan_refs,
        };
        let t = Instant::now();
        let outcome = planners.planner.plan(&obs);
        let took_s = t.elapsed().as_secs_f64();
        self.compute.push(took_s);
        let charged = match self.config.compute_charge {
            ComputeCharge::Measured => took_s,
            ComputeCharge::None => 0.0,
            ComputeCharge::FixedS(s) => s,
        };
        let (plan, error) = match outcome {
            Ok(plan) => (plan, None),
            Err(e) => (Plan::default(), Some(e)),
        };
        // The shadow plans on the same observation; its time is never charged.
        let shadow = planners.shadow.as_mut().map(|s| {
            let t = Instant::now();
            let out = s.planner.plan(&obs);
            (out, t.elapsed().as_secs_f64(), s.take_over)
        });
        let mut shadow_record = None;
        let mut shadow_out = None;
        let mut flown = Flown::Planner;
        if let Some((out, took, take_over)) = shadow {
            self.shadow_compute.push(took);
            let (splan, serror) = match out {
                Ok(p) => (p, None),
                Err(e) => (Plan::default(), Some(e)),
            };
            // A failed plan or a path into a wall is taken over; "done" is the planner's call.
            let planner_ok = error.is_none()
                && (plan.done
                    || path_is_clear(
                        self.world,
                        &self.config.robot,
                        &plan.path,
                        CLEAR_CHECK_STEP_M,
                    ));
            if take_over && !planner_ok && serror.is_none() {
                flown = Flown::Shadow;
                self.take_overs += 1;
            }
            shadow_record = Some(ShadowRecord {
                compute_time_s: took,
                candidates: splan.candidates.len(),
                direction_rad: path_direction(&pose, &splan.path, self.config.direction_arc_m),
                done: splan.done,
                error: serror.as_ref().map(ToString::to_string),
                took_over: flown == Flown::Shadow,
            });
            shadow_out = Some((splan, serror));
        }
        self.iterations.push(IterationRecord {
            index: self.iterations.len(),
            mission_time_s: self.mission_s,
            flight_time_s: self.flight_s,
            compute_time_s: took_s,
            charged_time_s: charged,
            pose,
            path_length_m: plan.length_m(),
            waypoints: plan.path.len(),
            candidates: plan.candidates.len(),
            explored_volume_m3,
            done: plan.done,
            error: error.as_ref().map(ToString::to_string),
            stats: plan.stats.clone(),
            direction_rad: path_direction(&pose, &plan.path, self.config.direction_arc_m),
            shadow: shadow_record,
        });
        if let Some(sink) = self.extras.sink.as_mut() {
            sink.iteration(&IterationView {
                obs: &obs,
                plan: &plan,
                shadow: shadow_out.as_ref().map(|(p, _)| p),
                flown,
            });
        }
        let (plan, error) = match (flown, shadow_out) {
            (Flown::Shadow, Some(taken)) => taken,
            _ => (plan, error),
        };
        self.hasher.update(b"plan");
        for w in &plan.path {
            hash_pose(&mut self.hasher, &Pose::new(w.position_m, w.yaw_rad));
        }
        self.mission_s += charged;
        let t = Instant::now();
        self.recorder.plan(self.mission_s, &plan)?;
        if self.recorder.wants_debug()
            && let Some(view) = self.planners.get().planner.debug_view()
        {
            self.recorder.debug_view(self.mission_s, &view)?;
        }
        self.wall.logging_s += t.elapsed().as_secs_f64();
        let who = if flown == Flown::Shadow {
            "the shadow planner (taking over)"
        } else {
            "the planner"
        };
        if let Some(e) = error {
            return Ok(Some((Termination::PlannerError, e.to_string())));
        }
        if plan.done {
            return Ok(Some((
                Termination::Done,
                format!("{who} reported exploration complete"),
            )));
        }
        if plan.path.len() < 2 {
            let e = PlanError::NoPath(format!(
                "{who} returned a path with fewer than two waypoints"
            ));
            return Ok(Some((Termination::PlannerError, e.to_string())));
        }
        if plan
            .path
            .iter()
            .any(|w| !(w.position_m.is_finite() && w.yaw_rad.is_finite()))
        {
            let e = PlanError::Internal(format!("{who} returned a non-finite waypoint"));
            return Ok(Some((Termination::PlannerError, e.to_string())));
        }
        // The compute charge may already have used the budget: the path is not flown.
        if self.mission_s >= self.budget_s {
            return Ok(Some(self.budget_end()));
        }
        self.paths_planned += 1;
        let t = Instant::now();
        self.tracker.set_path(&plan.path, self.quad.state());
        self.wall.tracking_s += t.elapsed().as_secs_f64();
        self.path_started_flight_s = self.flight_s;
        self.path_flown_m = 0.0;
        let nominal = plan.length_m() / self.config.mpc.cruise_speed_m_s;
        self.path_deadline_s = Some(
            self.flight_s
                + nominal * self.config.path_timeout_factor
                + self.config.path_timeout_slack_s,
        );
        self.command = None;
        Ok(None)
    }

    /// The tracking stage: a new MPC command every `1 / mpc_rate_hz` (held in between).
    pub fn track(&mut self) -> Option<End> {
        if self.step.is_multiple_of(self.steps_per_mpc) || self.command.is_none() {
            let t = Instant::now();
            let command = self.tracker.command(
                self.quad.state(),
                self.flight_s - self.path_started_flight_s,
            );
            self.wall.tracking_s += t.elapsed().as_secs_f64();
            match command {
                Ok(c) => self.command = Some(c),
                Err(e) => return Some((Termination::TrackerError, e.to_string())),
            }
        }
        None
    }

    /// One physics step: fly the command, advance the clocks, hash and record the pose, and
    /// end the episode if the robot box touches a wall.
    pub fn step_physics(&mut self) -> Result<Option<End>, EpisodeError> {
        let start = Instant::now();
        let dt = self.config.physics_step_s;
        let before = self.quad.state().position_m;
        if let Some(cmd) = &self.command {
            self.quad.step(cmd, dt);
        }
        self.step += 1;
        self.flight_s += dt;
        self.mission_s += dt;
        let pose = self.quad.pose();
        let moved_m = (pose.position_m - before).length();
        self.distance_m += moved_m;
        self.path_flown_m += moved_m;
        hash_pose(&mut self.hasher, &pose);
        let logging = Instant::now();
        self.recorder.pose(self.mission_s, &pose)?;
        let logged = Instant::now();
        self.wall.logging_s += (logged - logging).as_secs_f64();
        if self.step.is_multiple_of(self.steps_per_second) {
            self.trajectory.push((self.mission_s, pose));
        }
        let touches = self.world.robot_box_touches_wall(&pose, &self.config.robot);
        self.wall.physics_s += ((logging - start) + logged.elapsed()).as_secs_f64();
        if touches {
            return Ok(Some((
                Termination::Collision,
                format!(
                    "robot box touched a wall at {:.2?}",
                    pose.position_m.to_array()
                ),
            )));
        }
        Ok(None)
    }

    /// True on the physics steps that take a LiDAR sweep.
    pub fn scan_due(&self) -> bool {
        self.step.is_multiple_of(self.steps_per_scan)
    }

    /// The sensing stage: one sweep from the current pose into coverage, the planner's
    /// `observe` and the recorder; new volume restarts the stall timer.
    pub fn sense(&mut self) -> Result<(), EpisodeError> {
        Ok(self.sensors.sweep(
            self.world,
            self.quad.pose(),
            (self.mission_s, self.flight_s),
            &mut self.planners,
            &mut *self.recorder,
            &mut self.wall,
        )?)
    }

    /// Live numbers for a progress display (the explored volume may lag by the sweep whose
    /// coverage is still integrating).
    pub fn progress(&self) -> Progress {
        Progress {
            mission_time_s: self.mission_s,
            budget_s: self.budget_s,
            explored_volume_m3: self.sensors.truth.settled_volume_m3(),
            paths_planned: self.paths_planned,
        }
    }

    /// The limits after a step: a finished or timed-out path asks for a plan; the budget and
    /// the stall timer end the episode.
    pub fn check_limits(&mut self) -> Option<End> {
        if self.tracker.finished(self.quad.state())
            || self.path_deadline_s.is_some_and(|d| self.flight_s >= d)
            || self
                .config
                .replan_after_m
                .is_some_and(|d| self.path_deadline_s.is_some() && self.path_flown_m >= d)
        {
            self.path_deadline_s = None;
        }
        if self
            .extras
            .interrupt
            .is_some_and(|f| f.load(std::sync::atomic::Ordering::Relaxed))
        {
            return Some((
                Termination::Interrupted,
                format!(
                    "interrupted by the user at {:.1} s of mission",
                    self.mission_s
                ),
            ));
        }
        if self.mission_s >= self.budget_s {
            return Some(self.budget_end());
        }
        if self
            .sensors
            .truth
            .stalled(self.mission_s, self.config.stall_timeout_s)
        {
            return Some((
                Termination::Stall,
                format!(
                    "no new explored volume for {} s",
                    self.config.stall_timeout_s
                ),
            ));
        }
        None
    }

    fn budget_end(&self) -> End {
        (
            Termination::Budget,
            format!("mission budget of {} s used", self.budget_s),
        )
    }

    /// The scoring stage: closes the recorder and computes the result.
    pub fn finish(mut self, (termination, detail): End) -> Result<EpisodeResult, EpisodeError> {
        let planners = self.planners.get();
        let (planner_name, shadow_name) = (
            planners.planner.name().to_string(),
            planners
                .shadow
                .as_ref()
                .map(|s| s.planner.name().to_string()),
        );
        let t = Instant::now();
        self.recorder.finish()?;
        self.wall.logging_s += t.elapsed().as_secs_f64();
        let coverage = self.sensors.truth.coverage();
        let (explored_m3, near_m3) = (
            coverage.explored_volume_m3(),
            coverage.explored_near_volume_m3(),
        );
        let (interior_m3, coverage_fraction) =
            (coverage.interior_volume_m3(), coverage.coverage_fraction());
        let mut volume_series = std::mem::take(&mut self.sensors.truth.series);
        volume_series.push(VolumeSample {
            mission_time_s: self.mission_s,
            flight_time_s: self.flight_s,
            explored_volume_m3: explored_m3,
            explored_volume_near_m3: Some(near_m3),
        });
        let (rate, rate_flight) = exploration_rates(&volume_series);
        let near_series: Vec<VolumeSample> = volume_series
            .iter()
            .map(|v| VolumeSample {
                explored_volume_m3: v.explored_volume_near_m3.unwrap_or(0.0),
                ..*v
            })
            .collect();
        let rate_near = exploration_rates(&near_series).0;
        let wall_s = self.wall_start.elapsed().as_secs_f64();
        let sum = |a: &[f64], b: &[f64]| a.iter().chain(b).sum::<f64>();
        let mut wall = StageWall {
            planning_s: sum(&self.compute, &self.shadow_compute),
            mapping_s: self.planners.episode_thread_s,
            mapping_background_s: self.planners.background_s,
            coverage_s: self.sensors.truth.episode_thread_s,
            coverage_background_s: self.sensors.truth.background_s,
            ..self.wall
        };
        // The stages are disjoint stretches of this thread's wall time: the rest is the loop's.
        wall.other_s = (wall_s - wall.named_s()).max(0.0);
        let mut scenario = self.scenario;
        scenario.interior_volume_m3 = interior_m3;
        scenario.mission_budget_s = self.budget_s;
        let mission_s = self.mission_s;
        let shadow = shadow_name.map(|planner| ShadowSummary {
            planner,
            compute_time_s: TimeStats::of(&self.shadow_compute),
            mapping_time_s: TimeStats::of(&self.planners.shadow_mapping_s),
            take_overs: self.take_overs,
        });
        Ok(EpisodeResult {
            schema_version: crate::result::SCHEMA_VERSION,
            scenario,
            planner: planner_name,
            planner_config: self.planner_config,
            model_hash: self.model_hash,
            seed: self.seed,
            config: self.config.clone(),
            provenance: self.provenance,
            mission_time_s: mission_s,
            flight_time_s: self.flight_s,
            explored_volume_m3: explored_m3,
            coverage_fraction,
            exploration_rate_m3_s: rate,
            exploration_rate_flight_m3_s: rate_flight,
            exploration_rate_near_m3_s: Some(rate_near),
            paths_planned: self.paths_planned,
            compute_time_s: TimeStats::of(&self.compute),
            mapping_time_s: TimeStats::of(&self.planners.mapping_s),
            collisions: usize::from(termination == Termination::Collision),
            termination,
            termination_detail: detail,
            trajectory_hash: self.hasher.finalize().to_hex().to_string(),
            distance_flown_m: self.distance_m,
            wall_time_s: wall_s,
            realtime_factor: if wall_s > 0.0 {
                mission_s / wall_s
            } else {
                0.0
            },
            wall_by_stage_s: wall,
            iterations: self.iterations,
            volume_series,
            trajectory: self.trajectory,
            shadow,
        })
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
