//! The planners' `observe` (their map updates): in line on the episode's thread, or on a
//! thread of its own beside the flight and the next sweep, settled before a planner is read.
//!
//! Each planner sees the same scans in the same order either way, and nothing reads a planner
//! (plan, debug view, name) or hands it the next scan before its last `observe` returned, so
//! an episode flies the same trajectory in both modes. In the background the episode thread
//! only waits where the next step needs the planner; the planners' per-sweep mapping times
//! are then measured beside the casting, coverage and MPC on the other core. A sweep whose
//! planners' last `observe` took under [`BACKGROUND_MIN_S`] is observed in line (the first
//! sweep too): for such planners the hand-over would cost more than it saves.

use std::panic::{self, AssertUnwindSafe};
use std::sync::Arc;
use std::sync::mpsc;
use std::thread::Scope;
use std::time::Instant;

use planning::{Planner, Scan};

use crate::shadow::Shadow;

/// The shortest last `observe` (both planners) [s] for which the next goes to the thread (0.1
/// ms, some ten hand-overs and wake-ups of a thread; the expert's map takes milliseconds, the
/// policy's and the gap follower's `observe` well under a microsecond).
pub(crate) const BACKGROUND_MIN_S: f64 = 1e-4;

/// The flying planner and the shadow, if any: what `observe` updates.
pub(crate) struct Planners<'a> {
    pub(crate) planner: &'a mut dyn Planner,
    pub(crate) shadow: Option<Shadow<'a>>,
}

impl Planners<'_> {
    /// Both planners observe `scan`; returns their `observe` times [s].
    fn observe(&mut self, scan: &Scan) -> (f64, Option<f64>) {
        let t = Instant::now();
        self.planner.observe(scan);
        let planner_s = t.elapsed().as_secs_f64();
        let shadow_s = self.shadow.as_mut().map(|s| {
            let t = Instant::now();
            s.planner.observe(scan);
            t.elapsed().as_secs_f64()
        });
        (planner_s, shadow_s)
    }
}

/// What the thread sends back: the planners, and their `observe` times, or the panic.
type Observed<'a> = std::thread::Result<(Planners<'a>, (f64, Option<f64>))>;

/// The channels to the observing thread (see [`Observer::spawn`]).
pub(crate) struct Observer<'a> {
    jobs: mpsc::Sender<(Planners<'a>, Arc<Scan>)>,
    done: mpsc::Receiver<Observed<'a>>,
}

impl<'a> Observer<'a> {
    /// Starts the observing thread in `scope`; it ends when the observer is dropped.
    pub(crate) fn spawn<'scope, 'env>(scope: &'scope Scope<'scope, 'env>) -> Self
    where
        'a: 'scope,
    {
        let (jobs, todo) = mpsc::channel::<(Planners<'a>, Arc<Scan>)>();
        let (send, done) = mpsc::channel();
        let thread = std::thread::Builder::new().name("observe".into());
        let spawned = thread.spawn_scoped(scope, move || {
            for (mut planners, scan) in todo {
                let observed = panic::catch_unwind(AssertUnwindSafe(move || {
                    let times = planners.observe(&scan);
                    (planners, times)
                }));
                // The receiver is gone only when the episode is (an error ended it early).
                if send.send(observed).is_err() {
                    break;
                }
            }
        });
        if let Err(e) = spawned {
            // As `std::thread::spawn` does: a machine that cannot start a thread cannot run.
            panic!("failed to spawn the observing thread: {e}");
        }
        Observer { jobs, done }
    }
}

/// Where the planners are: here, or away observing a scan.
pub(crate) struct PlannerSlot<'a> {
    here: Option<Planners<'a>>,
    thread: Option<Observer<'a>>,
    /// Each sweep's `observe` time of the flying planner [s].
    pub(crate) mapping_s: Vec<f64>,
    /// The shadow's [s].
    pub(crate) shadow_mapping_s: Vec<f64>,
    /// The episode thread's time in `observe`, or waiting for it in the background [s].
    pub(crate) episode_thread_s: f64,
    /// The thread's time in `observe` [s].
    pub(crate) background_s: f64,
    /// The last `observe` of both planners [s] (0 before the first).
    last_s: f64,
}

impl<'a> PlannerSlot<'a> {
    /// The planners, observed on `thread` when there is one (else in line).
    pub(crate) fn new(planners: Planners<'a>, thread: Option<Observer<'a>>) -> Self {
        PlannerSlot {
            here: Some(planners),
            thread,
            mapping_s: Vec::new(),
            shadow_mapping_s: Vec::new(),
            episode_thread_s: 0.0,
            background_s: 0.0,
            last_s: 0.0,
        }
    }

    /// True when there is a thread to observe on (a sweep after a quick `observe` is still
    /// observed in line: see [`BACKGROUND_MIN_S`]).
    pub(crate) fn has_thread(&self) -> bool {
        self.thread.is_some()
    }

    /// The planners, once their last `observe` has returned.
    pub(crate) fn get(&mut self) -> &mut Planners<'a> {
        self.settle();
        match &mut self.here {
            Some(planners) => planners,
            None => unreachable!("settled planners are here"),
        }
    }

    /// Both planners observe `scan`: in line, or handed to the thread (after the last scan's
    /// `observe` returned) when there is one and that `observe` took [`BACKGROUND_MIN_S`].
    pub(crate) fn observe(&mut self, scan: Arc<Scan>) {
        self.settle();
        let Some(mut planners) = self.here.take() else {
            unreachable!("settled planners are here")
        };
        let thread = self
            .thread
            .as_ref()
            .filter(|_| self.last_s >= BACKGROUND_MIN_S);
        let Some(thread) = thread else {
            let t = Instant::now();
            let times = planners.observe(&scan);
            self.episode_thread_s += t.elapsed().as_secs_f64();
            self.record(times);
            self.here = Some(planners);
            return;
        };
        if thread.jobs.send((planners, scan)).is_err() {
            // The thread keeps its receiver until this slot drops its sender (a panic in an
            // observe is caught there and raised here, in `settle`).
            unreachable!("the observing thread ended before the episode");
        }
    }

    fn record(&mut self, (planner_s, shadow_s): (f64, Option<f64>)) {
        self.mapping_s.push(planner_s);
        self.shadow_mapping_s.extend(shadow_s);
        self.last_s = planner_s + shadow_s.unwrap_or(0.0);
    }

    /// Waits for the planners to come back from the thread (a panic there is raised here).
    fn settle(&mut self) {
        if self.here.is_some() {
            return;
        }
        let Some(thread) = &self.thread else {
            unreachable!("planners are away only on the thread")
        };
        let t = Instant::now();
        let received = thread.done.recv();
        self.episode_thread_s += t.elapsed().as_secs_f64();
        match received {
            Ok(Ok((planners, times))) => {
                self.record(times);
                self.background_s += self.last_s;
                self.here = Some(planners);
            }
            Ok(Err(payload)) => panic::resume_unwind(payload),
            // The thread sends before it drops its sender, for every job it takes.
            Err(mpsc::RecvError) => unreachable!("the observing thread ended with the planners"),
        }
    }
}
