//! The episode loop under test: scripted planners end an episode every way it can end, the
//! compute charge and the iteration records are checked, and equal inputs give equal hashes.
#![allow(clippy::unwrap_used)]

use std::path::Path;

use glam::DVec3;
use planning::{Observation, Plan, PlanError, Planner, Waypoint};
use sim::{ComputeCharge, EpisodeConfig, EpisodeResult, EpisodeSetup, NullRecorder, Termination};

/// A planner that answers the `i`-th call with `script(i, observation)`.
struct Scripted<F> {
    script: F,
    calls: usize,
}

impl<F: FnMut(usize, &Observation<'_>) -> Result<Plan, PlanError> + Send> Planner for Scripted<F> {
    fn plan(&mut self, obs: &Observation<'_>) -> Result<Plan, PlanError> {
        let i = self.calls;
        self.calls += 1;
        (self.script)(i, obs)
    }

    fn name(&self) -> &str {
        "scripted"
    }
}

/// The straight training tube: radius 2 m, 60 m along +x, start at (4, 0, 2) facing +x.
fn straight() -> (scenario::Scenario, world::World) {
    let file = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../scenarios/train/straight.yaml");
    let scenario = scenario::load(&file).unwrap();
    let world = world::World::from_scenario(&scenario, &world::RobotBox::default()).unwrap();
    (scenario, world)
}

fn line_to(obs: &Observation<'_>, dx: f64, dy: f64) -> Plan {
    let p = obs.pose.position_m;
    Plan::path(vec![
        Waypoint {
            position_m: p,
            yaw_rad: 0.0,
        },
        Waypoint {
            position_m: p + DVec3::new(dx, dy, 0.0),
            yaw_rad: 0.0,
        },
    ])
}

fn run(
    config: &EpisodeConfig,
    script: impl FnMut(usize, &Observation<'_>) -> Result<Plan, PlanError> + Send,
) -> EpisodeResult {
    let (scenario, world) = straight();
    let mut planner = Scripted { script, calls: 0 };
    sim::run_episode(
        EpisodeSetup::new(&world, &scenario, 1),
        config,
        &mut planner,
        &mut NullRecorder,
        |_| {},
    )
    .unwrap()
}

fn deterministic() -> EpisodeConfig {
    EpisodeConfig {
        compute_charge: ComputeCharge::None,
        ..EpisodeConfig::default()
    }
}

/// Two 3 m legs east, then done.
fn two_legs_then_done(i: usize, obs: &Observation<'_>) -> Result<Plan, PlanError> {
    Ok(if i < 2 {
        line_to(obs, 3.0, 0.0)
    } else {
        Plan {
            done: true,
            ..Plan::default()
        }
    })
}

#[test]
fn done_ends_the_episode_with_one_record_per_call() {
    let r = run(&deterministic(), two_legs_then_done);
    assert_eq!(r.termination, Termination::Done);
    assert_eq!(r.paths_planned, 2);
    assert_eq!(r.iterations.len(), 3);
    assert!(r.iterations[2].done && !r.iterations[0].done);
    assert_eq!(r.iterations[0].waypoints, 2);
    assert!((r.iterations[0].path_length_m - 3.0).abs() < 1e-9);
    // Each leg is flown: the robot ends about 6 m east of the start.
    let end = r.iterations[2].pose.position_m;
    assert!((end.x - 10.0).abs() < 0.3, "{end}");
    assert!(r.distance_flown_m > 5.5 && r.collisions == 0);
    // Iterations are stamped in order, and coverage only grows.
    for w in r.iterations.windows(2) {
        assert!(w[1].mission_time_s > w[0].mission_time_s);
        assert!(w[1].explored_volume_m3 >= w[0].explored_volume_m3);
    }
}

#[test]
fn a_planner_error_ends_the_episode_and_is_recorded() {
    let r = run(&deterministic(), |_, _| {
        Err(PlanError::NoPath("scripted: nothing to do".into()))
    });
    assert_eq!(r.termination, Termination::PlannerError);
    assert!(r.termination_detail.contains("scripted: nothing to do"));
    assert_eq!(r.iterations.len(), 1);
    assert!(
        r.iterations[0]
            .error
            .as_deref()
            .unwrap()
            .contains("scripted")
    );
    assert_eq!(r.paths_planned, 0);
    // Degenerate plans are planner errors too, not flights.
    let r = run(&deterministic(), |_, obs| {
        Ok(Plan::path(vec![Waypoint {
            position_m: obs.pose.position_m,
            yaw_rad: 0.0,
        }]))
    });
    assert_eq!(r.termination, Termination::PlannerError);
    assert!(r.termination_detail.contains("fewer than two waypoints"));
    let r = run(&deterministic(), |_, obs| {
        let mut plan = line_to(obs, 1.0, 0.0);
        plan.path[1].position_m.x = f64::NAN;
        Ok(plan)
    });
    assert_eq!(r.termination, Termination::PlannerError);
    assert!(r.termination_detail.contains("non-finite"));
}

#[test]
fn flying_into_the_wall_is_a_collision() {
    // 5 m to the side of a 2 m tube.
    let r = run(&deterministic(), |_, obs| Ok(line_to(obs, 0.0, 5.0)));
    assert_eq!(r.termination, Termination::Collision);
    assert_eq!(r.collisions, 1);
    assert!(r.termination_detail.contains("touched a wall"));
}

#[test]
fn the_budget_ends_a_long_flight_and_a_charged_plan() {
    let config = EpisodeConfig {
        budget_s: Some(5.0),
        ..deterministic()
    };
    let r = run(&config, |_, obs| Ok(line_to(obs, 40.0, 0.0)));
    assert_eq!(r.termination, Termination::Budget);
    assert!(
        (r.mission_time_s - 5.0).abs() < 0.02,
        "{}",
        r.mission_time_s
    );
    // A fixed charge larger than the budget: the first plan is never flown.
    let config = EpisodeConfig {
        budget_s: Some(5.0),
        compute_charge: ComputeCharge::FixedS(6.0),
        ..EpisodeConfig::default()
    };
    let r = run(&config, |_, obs| Ok(line_to(obs, 40.0, 0.0)));
    assert_eq!(r.termination, Termination::Budget);
    assert_eq!((r.paths_planned, r.flight_time_s), (0, 0.0));
}

#[test]
fn no_new_volume_for_the_stall_timeout_is_a_stall() {
    let config = EpisodeConfig {
        stall_timeout_s: 3.0,
        ..deterministic()
    };
    // Shuttle 0.5 m back and forth where everything is already seen.
    let shuttle = |i: usize, obs: &Observation<'_>| {
        Ok(line_to(
            obs,
            if i.is_multiple_of(2) { 0.5 } else { -0.5 },
            0.0,
        ))
    };
    let r = run(&config, shuttle);
    assert_eq!(r.termination, Termination::Stall);
    assert!(
        r.mission_time_s >= 3.0 && r.mission_time_s < 30.0,
        "{}",
        r.mission_time_s
    );
    // Coverage integrated beside the flight (two threads) stalls on the same step, with the
    // same volume after every sweep, as coverage integrated in line.
    let serial = run(
        &EpisodeConfig {
            parallel_sensing: false,
            ..config
        },
        shuttle,
    );
    assert_eq!(serial.termination, Termination::Stall);
    assert_eq!(serial.mission_time_s, r.mission_time_s);
    assert_eq!(serial.volume_series, r.volume_series);
    assert_eq!(serial.trajectory_hash, r.trajectory_hash);
}

#[test]
fn a_path_the_tracker_cannot_follow_is_a_tracker_error() {
    // A finite waypoint whose distance overflows: the reference is not a number, the QP
    // cannot converge. (A merely far waypoint, 1e300 m, is flown like any other.)
    let r = run(&deterministic(), |_, obs| {
        Ok(line_to(obs, f64::MAX / 2.0, 0.0))
    });
    assert_eq!(
        r.termination,
        Termination::TrackerError,
        "{}",
        r.termination_detail
    );
}

#[test]
fn the_compute_charge_is_hover_time_on_the_mission_clock() {
    let fixed = EpisodeConfig {
        compute_charge: ComputeCharge::FixedS(0.5),
        ..EpisodeConfig::default()
    };
    let r = run(&fixed, two_legs_then_done);
    assert!(r.iterations.iter().all(|it| it.charged_time_s == 0.5));
    // Mission time = flight time + three charges.
    assert!((r.mission_time_s - r.flight_time_s - 1.5).abs() < 1e-6);
    let free = run(&deterministic(), two_legs_then_done);
    assert!(free.iterations.iter().all(|it| it.charged_time_s == 0.0));
    assert!((free.mission_time_s - free.flight_time_s).abs() < 1e-6);
    // The charge moves the clock, not the flight: the same poses are flown.
    assert_eq!(r.trajectory_hash, free.trajectory_hash);
    let measured = run(&EpisodeConfig::default(), two_legs_then_done);
    assert!(
        measured
            .iterations
            .iter()
            .all(|it| it.charged_time_s == it.compute_time_s)
    );
}

#[test]
fn equal_inputs_give_equal_trajectories_with_or_without_parallel_sensing() {
    let a = run(&deterministic(), two_legs_then_done);
    let b = run(&deterministic(), two_legs_then_done);
    assert_eq!(a.trajectory_hash, b.trajectory_hash);
    let serial = EpisodeConfig {
        parallel_sensing: false,
        observe_in_background: false,
        ..deterministic()
    };
    let c = run(&serial, two_legs_then_done);
    assert_eq!(a.trajectory_hash, c.trajectory_hash);
    assert_eq!(a.explored_volume_m3, c.explored_volume_m3);
    assert_eq!(a.volume_series, c.volume_series);
    let volumes = |r: &EpisodeResult| -> Vec<f64> {
        r.iterations
            .iter()
            .map(|it| it.explored_volume_m3)
            .collect()
    };
    assert_eq!(volumes(&a), volumes(&c));
    // A different path is a different hash.
    let d = run(&deterministic(), |i, obs| {
        Ok(if i < 2 {
            line_to(obs, 2.0, 0.0)
        } else {
            Plan {
                done: true,
                ..Plan::default()
            }
        })
    });
    assert_ne!(a.trajectory_hash, d.trajectory_hash);
}

/// A planner whose `observe` takes a while (and panics on scan `panic_at`, if set) and whose
/// every plan checks that it has observed every scan, in order, the observation's newest last
/// (what the episode owes a planner whose `observe` runs in the background), and flies a leg
/// whose length depends on how many it has observed (so a plan on fewer scans flies elsewhere).
struct Watchful {
    observed_s: Vec<f64>,
    plans: usize,
    panic_at: Option<usize>,
}

impl Planner for Watchful {
    fn observe(&mut self, scan: &planning::Scan) {
        std::thread::sleep(std::time::Duration::from_millis(3));
        assert!(
            Some(self.observed_s.len()) != self.panic_at,
            "observe failed on purpose"
        );
        assert!(self.observed_s.last().is_none_or(|&t| t < scan.stamp_s));
        self.observed_s.push(scan.stamp_s);
    }

    fn plan(&mut self, obs: &Observation<'_>) -> Result<Plan, PlanError> {
        let newest_s = obs.scans.first().map(|s| s.stamp_s);
        assert_eq!(
            self.observed_s.last().copied(),
            newest_s,
            "planned on a map behind"
        );
        self.plans += 1;
        let mut plan = two_legs_then_done(self.plans - 1, obs)?;
        if let [from, to] = plan.path.as_mut_slice() {
            let extra_m = (self.observed_s.len() % 7) as f64 * 0.25;
            to.position_m += (to.position_m - from.position_m).normalize() * extra_m;
        }
        Ok(plan)
    }

    fn name(&self) -> &str {
        "watchful"
    }
}

fn run_watchful(config: &EpisodeConfig, panic_at: Option<usize>) -> (EpisodeResult, Vec<f64>) {
    let (scenario, world) = straight();
    let mut planner = Watchful {
        observed_s: Vec::new(),
        plans: 0,
        panic_at,
    };
    let r = sim::run_episode(
        EpisodeSetup::new(&world, &scenario, 1),
        config,
        &mut planner,
        &mut NullRecorder,
        |_| {},
    )
    .unwrap();
    (r, planner.observed_s)
}

#[test]
fn observing_in_the_background_flies_the_trajectory_of_observing_in_line() {
    let inline = EpisodeConfig {
        observe_in_background: false,
        ..deterministic()
    };
    let (a, seen_a) = run_watchful(&inline, None);
    let (b, seen_b) = run_watchful(&deterministic(), None);
    assert_eq!(a.termination, Termination::Done);
    assert_eq!(a.trajectory_hash, b.trajectory_hash);
    assert_eq!(a.volume_series, b.volume_series);
    // Every sweep observed once, in order, in both modes (the last one too, before the score).
    assert_eq!(seen_a, seen_b);
    assert_eq!(seen_a.len(), a.volume_series.len() - 1);
    assert_eq!(a.mapping_time_s.count, seen_a.len());
    assert_eq!(b.mapping_time_s.count, seen_b.len());
    // In line, observe is the episode thread's; in the background, the observing thread's.
    let (wa, wb) = (a.wall_by_stage_s, b.wall_by_stage_s);
    assert_eq!(wa.mapping_background_s, 0.0);
    assert!(wa.mapping_s >= seen_a.len() as f64 * 0.003, "{wa:?}");
    assert!(
        wb.mapping_background_s >= (seen_b.len() - 1) as f64 * 0.003,
        "{wb:?}"
    );
}

#[test]
fn a_planner_whose_observe_is_quick_observes_in_line() {
    // The scripted planner's `observe` is the trait's empty default.
    let r = run(&deterministic(), two_legs_then_done);
    assert_eq!(r.wall_by_stage_s.mapping_background_s, 0.0);
    assert!(r.mapping_time_s.count > 10);
}

#[test]
fn on_a_rayon_worker_the_planners_observe_in_line() {
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(1)
        .build()
        .unwrap();
    let (r, seen) = pool.install(|| run_watchful(&deterministic(), None));
    assert_eq!(r.wall_by_stage_s.mapping_background_s, 0.0);
    assert!(r.wall_by_stage_s.mapping_s >= seen.len() as f64 * 0.003);
    let (background, _) = run_watchful(&deterministic(), None);
    assert_eq!(r.trajectory_hash, background.trajectory_hash);
}

#[test]
#[should_panic(expected = "observe failed on purpose")]
fn a_panic_in_a_background_observe_reaches_the_episode_s_caller() {
    run_watchful(&deterministic(), Some(5));
}

/// A planner that takes `observe_s` per `observe` and `plan_s` per `plan` (then the script).
struct Slow<F> {
    inner: Scripted<F>,
    observe_s: f64,
    plan_s: f64,
}

impl<F: FnMut(usize, &Observation<'_>) -> Result<Plan, PlanError> + Send> Planner for Slow<F> {
    fn observe(&mut self, _scan: &planning::Scan) {
        std::thread::sleep(std::time::Duration::from_secs_f64(self.observe_s));
    }

    fn plan(&mut self, obs: &Observation<'_>) -> Result<Plan, PlanError> {
        std::thread::sleep(std::time::Duration::from_secs_f64(self.plan_s));
        self.inner.plan(obs)
    }

    fn name(&self) -> &str {
        "slow"
    }
}

#[test]
fn the_wall_time_by_stage_adds_up_and_names_where_it_went() {
    let (scenario, world) = straight();
    for (parallel_sensing, observe_in_background) in
        [(false, false), (true, false), (false, true), (true, true)]
    {
        let config = EpisodeConfig {
            parallel_sensing,
            observe_in_background,
            ..deterministic()
        };
        let (observe_s, plan_s) = (0.001, 0.004);
        let mut planner = Slow {
            inner: Scripted {
                script: two_legs_then_done,
                calls: 0,
            },
            observe_s,
            plan_s,
        };
        let r = sim::run_episode(
            EpisodeSetup::new(&world, &scenario, 1),
            &config,
            &mut planner,
            &mut NullRecorder,
            |_| {},
        )
        .unwrap();
        let w = r.wall_by_stage_s;
        for (name, s) in w.stages() {
            assert!(s >= 0.0 && s.is_finite(), "{name} {s}");
        }
        // The stages are disjoint stretches of the episode's wall time, the rest is "other".
        assert!(w.named_s() <= r.wall_time_s, "{w:?} {}", r.wall_time_s);
        let total: f64 = w.stages().iter().map(|(_, s)| s).sum();
        assert!(
            (total - r.wall_time_s).abs() < 1e-9,
            "{total} {}",
            r.wall_time_s
        );
        // Each stage is timed where it runs: the planner's sleeps land in their stages.
        let sweeps = r.mapping_time_s.count as f64;
        assert!(sweeps >= 10.0, "{sweeps}");
        // In the background, every sweep's but the first (observed in line, as is any after an
        // observe under 0.1 ms).
        if observe_in_background {
            assert!(
                w.mapping_background_s >= (sweeps - 1.0) * observe_s,
                "{w:?}"
            );
        } else {
            assert!(w.mapping_s >= sweeps * observe_s, "{w:?}");
            assert_eq!(w.mapping_background_s, 0.0);
        }
        assert!(w.planning_s >= r.iterations.len() as f64 * plan_s, "{w:?}");
        assert!(w.mapping_s < 0.9 * r.wall_time_s && w.planning_s < 0.9 * r.wall_time_s);
        assert!(
            w.sensing_s > 0.0 && w.tracking_s > 0.0 && w.physics_s > 0.0,
            "{w:?}"
        );
        assert!(w.coverage_s > 0.0, "{w:?}");
        // In line, coverage is all on the episode's thread; beside the flight, on the pool.
        assert_eq!(w.coverage_background_s > 0.0, parallel_sensing, "{w:?}");
    }
}

/// The layout of `episode.json` as sorted `path: type` lines (arrays by their first element).
fn layout(v: &serde_json::Value, path: &str, out: &mut Vec<String>) {
    use serde_json::Value;
    match v {
        Value::Object(map) => {
            out.push(format!("{path}: object"));
            for (k, x) in map {
                layout(x, &format!("{path}.{k}"), out);
            }
        }
        Value::Array(items) => {
            out.push(format!("{path}: array"));
            if let Some(first) = items.first() {
                layout(first, &format!("{path}[]"), out);
            }
        }
        Value::String(_) => out.push(format!("{path}: string")),
        Value::Number(_) => out.push(format!("{path}: number")),
        Value::Bool(_) => out.push(format!("{path}: bool")),
        Value::Null => out.push(format!("{path}: null")),
    }
}

#[test]
fn the_episode_json_layout_is_the_golden_one() {
    let r = run(&deterministic(), two_legs_then_done);
    let mut lines = Vec::new();
    layout(&serde_json::to_value(&r).unwrap(), "", &mut lines);
    lines.sort();
    let text = lines.join("\n") + "\n";
    let golden = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/episode_layout.txt");
    if std::env::var_os("TUNNELBENCH_BLESS").is_some() {
        std::fs::write(&golden, &text).unwrap();
    }
    let expected = std::fs::read_to_string(&golden).unwrap_or_default();
    assert!(
        text == expected,
        "episode.json changed layout; if intended (and SCHEMA_VERSION bumped where readers \
         break), re-bless with TUNNELBENCH_BLESS=1 cargo test -p sim --test episode.\n\
         new layout:\n{text}"
    );
}

/// Counts the iterations a sink sees and which plan each flew.
#[derive(Default)]
struct Tally {
    flown: Vec<sim::Flown>,
    shadow_seen: usize,
}

impl sim::IterationSink for Tally {
    fn iteration(&mut self, view: &sim::IterationView<'_>) {
        self.flown.push(view.flown);
        self.shadow_seen += usize::from(view.shadow.is_some());
    }
}

fn run_with_shadow(
    config: &EpisodeConfig,
    main: impl FnMut(usize, &Observation<'_>) -> Result<Plan, PlanError> + Send,
    shadow: impl FnMut(usize, &Observation<'_>) -> Result<Plan, PlanError> + Send,
    take_over: bool,
) -> (EpisodeResult, Tally) {
    let (scenario, world) = straight();
    let mut planner = Scripted {
        script: main,
        calls: 0,
    };
    let mut expert = Scripted {
        script: shadow,
        calls: 0,
    };
    let mut tally = Tally::default();
    let r = sim::run_episode_with(
        EpisodeSetup::new(&world, &scenario, 1),
        config,
        &mut planner,
        &mut NullRecorder,
        sim::Extras {
            shadow: Some(sim::Shadow {
                planner: &mut expert,
                take_over,
            }),
            sink: Some(&mut tally),
            interrupt: None,
        },
        |_| {},
    )
    .unwrap();
    (r, tally)
}

/// Into the tube's wall: 6 m to the side.
fn into_the_wall(_: usize, obs: &Observation<'_>) -> Result<Plan, PlanError> {
    Ok(line_to(obs, 0.0, 6.0))
}

#[test]
fn the_shadow_takes_over_a_path_into_a_wall_and_never_changes_a_clear_one() {
    // The novice steers into the wall; with take-over the expert's legs are flown instead.
    let (r, tally) = run_with_shadow(&deterministic(), into_the_wall, two_legs_then_done, true);
    assert_eq!(r.termination, Termination::Done, "{}", r.termination_detail);
    assert!(r.termination_detail.contains("shadow"));
    assert_eq!(r.collisions, 0);
    assert_eq!(tally.flown, vec![sim::Flown::Shadow; 3]);
    assert_eq!(tally.shadow_seen, 3);
    let summary = r.shadow.as_ref().unwrap();
    assert_eq!(summary.take_overs, 3);
    assert_eq!(summary.compute_time_s.count, 3);
    assert!(
        r.iterations
            .iter()
            .all(|i| i.shadow.as_ref().unwrap().took_over)
    );
    // The records keep both directions: the novice's to the side, the expert's ahead.
    let first = &r.iterations[0];
    let novice = first.direction_rad.unwrap();
    let expert = first.shadow.as_ref().unwrap().direction_rad.unwrap();
    assert!(
        (novice[0] - std::f64::consts::FRAC_PI_2).abs() < 0.05,
        "{novice:?}"
    );
    assert!(expert[0].abs() < 0.05, "{expert:?}");
    // Without take-over the shadow only watches: the novice flies into the wall.
    let (r, tally) = run_with_shadow(&deterministic(), into_the_wall, two_legs_then_done, false);
    assert_eq!(r.termination, Termination::Collision);
    assert_eq!(tally.flown, vec![sim::Flown::Planner]);
    // A clear novice path is flown even with take-over on, and the flight equals a run
    // without any shadow (same hash): the shadow costs the mission nothing.
    let (with, _) = run_with_shadow(&deterministic(), two_legs_then_done, into_the_wall, true);
    let alone = run(&deterministic(), two_legs_then_done);
    assert_eq!(with.shadow.as_ref().unwrap().take_overs, 0);
    assert_eq!(with.trajectory_hash, alone.trajectory_hash);
}

#[test]
fn replan_after_m_triggers_a_new_plan_every_leg() {
    // One 30 m path, asked again after every 2 m of flight.
    let config = EpisodeConfig {
        replan_after_m: Some(2.0),
        budget_s: Some(40.0),
        ..deterministic()
    };
    let r = run(&config, |_, obs| Ok(line_to(obs, 30.0, 0.0)));
    assert!(r.iterations.len() >= 8, "{} iterations", r.iterations.len());
    for w in r.iterations.windows(2).skip(1) {
        let leg = (w[1].pose.position_m - w[0].pose.position_m).length();
        assert!((1.9..2.6).contains(&leg), "leg of {leg} m");
    }
    let alone = run(
        &EpisodeConfig {
            budget_s: Some(40.0),
            ..deterministic()
        },
        |_, obs| Ok(line_to(obs, 30.0, 0.0)),
    );
    assert_eq!(alone.iterations.len(), 1);
    let bad = EpisodeConfig {
        replan_after_m: Some(0.0),
        ..deterministic()
    };
    let (scenario, world) = straight();
    let mut p = Scripted {
        script: two_legs_then_done,
        calls: 0,
    };
    let e = sim::run_episode(
        EpisodeSetup::new(&world, &scenario, 1),
        &bad,
        &mut p,
        &mut NullRecorder,
        |_| {},
    )
    .unwrap_err();
    assert!(e.to_string().contains("replan_after_m"), "{e}");
}
