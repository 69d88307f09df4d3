//! The episode's sensing: the LiDAR and what each sweep feeds (ground-truth coverage, the
//! planners' `observe`, the recorder, the scan window and the volume series).

use std::collections::VecDeque;
use std::panic::{self, AssertUnwindSafe};
use std::sync::Arc;
use std::sync::mpsc;
use std::time::Instant;

use planning::{Pose, Scan};
use world::{Coverage, Lidar, Ranges, World};

use crate::observer::PlannerSlot;
use crate::record::{RecordError, Recorder};
use crate::result::{StageWall, VolumeSample};

/// The LiDAR with what it feeds: coverage, the planner's scan window, the volume series.
pub(crate) struct Sensors {
    pub(crate) lidar: Arc<Lidar>,
    pub(crate) truth: Truth,
    pub(crate) scans: VecDeque<Arc<Scan>>,
    pub(crate) scan_index: u64,
    pub(crate) seed: u64,
    pub(crate) keep: usize,
    pub(crate) parallel: bool,
}

impl Sensors {
    /// One sweep from `pose` at (mission, flight) time: the planner's (and the shadow's)
    /// `observe`, the recorder, and coverage ([`Truth::integrate`]: with two threads it is
    /// still running when this returns). Adds its sensing and logging times to `wall` (the
    /// mapping times are in `planners`, coverage's in [`Truth`]).
    #[allow(clippy::too_many_arguments)]
    pub(crate) fn sweep(
        &mut self,
        world: &World,
        pose: Pose,
        (mission_s, flight_s): (f64, f64),
        planners: &mut PlannerSlot<'_>,
        recorder: &mut dyn Recorder,
        wall: &mut StageWall,
    ) -> Result<(), RecordError> {
        let noise_seed = self.seed.wrapping_mul(0x9E37_79B9_7F4A_7C15) ^ self.scan_index;
        self.scan_index += 1;
        let t = Instant::now();
        let ranges = self.lidar.sweep(world, &pose, noise_seed, self.parallel);
        let scan = Arc::new(self.lidar.scan(&ranges, pose, mission_s));
        wall.sensing_s += t.elapsed().as_secs_f64();
        // In line, the planners' maps read the sweep alone on the machine (their `observe`
        // time is theirs): the previous sweep's coverage is in before this one's starts. In
        // the background, `observe` runs beside this sweep's coverage and the next cast.
        if !planners.has_thread() {
            self.truth.settle();
        }
        planners.observe(Arc::clone(&scan));
        self.truth.integrate(
            Arc::clone(&self.lidar),
            ranges,
            pose,
            (mission_s, flight_s),
            self.parallel,
        );
        let t = Instant::now();
        recorder.scan(&scan)?;
        wall.logging_s += t.elapsed().as_secs_f64();
        self.scans.push_front(scan);
        self.scans.truncate(self.keep);
        Ok(())
    }
}

/// What a background integration sends back: the grid, its newly observed voxels and the
/// task's wall time [s], or the panic that stopped it.
type Integrated = std::thread::Result<(Box<Coverage>, u64, f64)>;

/// Ground truth as the episode reads it: coverage, the volume series and the stall clock.
///
/// With two threads a sweep's coverage runs on the rayon pool while the episode flies on
/// (the MPC, the physics, the next sweep's casting), and is settled before anything reads
/// it: the next sweep, a plan, the score, or a stall the clock of settled sweeps would call.
/// Every figure is the one integrating in line gives (the grid does not depend on threads).
pub(crate) struct Truth {
    grid: Grid,
    /// Explored volume after each settled sweep.
    pub(crate) series: Vec<VolumeSample>,
    /// Mission time of the last settled sweep that observed new volume [s].
    last_gain_mission_s: f64,
    /// The episode thread's time on coverage: sweeps integrated in line, and waits for
    /// sweeps integrating in the background [s].
    pub(crate) episode_thread_s: f64,
    /// The pool's time on the sweeps integrated in the background [s].
    pub(crate) background_s: f64,
}

/// Where the grid is: here, or with a sweep's integration still running.
enum Grid {
    Here(Box<Coverage>),
    Integrating {
        result: mpsc::Receiver<Integrated>,
        /// Mission and flight time of the sweep [s].
        at: (f64, f64),
    },
}

impl Truth {
    pub(crate) fn new(coverage: Coverage) -> Self {
        Truth {
            grid: Grid::Here(Box::new(coverage)),
            series: Vec::new(),
            last_gain_mission_s: 0.0,
            episode_thread_s: 0.0,
            background_s: 0.0,
        }
    }

    /// Integrates the sweep `ranges` taken from `pose` at (mission, flight) time: on the rayon
    /// pool when `parallel` (settle it with [`Truth::settle`]), else here and now. Also here
    /// and now (over the pool when `parallel`) on a thread of the pool itself, whose wait in
    /// [`Truth::settle`] could hold the very thread the task needs.
    pub(crate) fn integrate(
        &mut self,
        lidar: Arc<Lidar>,
        ranges: Ranges,
        pose: Pose,
        at: (f64, f64),
        parallel: bool,
    ) {
        let origin = pose.position_m.as_vec3();
        if !(parallel && rayon::current_thread_index().is_none()) {
            let coverage = self.coverage_mut();
            let t = Instant::now();
            let new = coverage.integrate(origin, &lidar.ray_ends(&ranges, &pose), parallel);
            self.episode_thread_s += t.elapsed().as_secs_f64();
            self.record(new, at);
            return;
        }
        self.settle();
        let (send, result) = mpsc::sync_channel(1);
        let Grid::Here(mut coverage) =
            std::mem::replace(&mut self.grid, Grid::Integrating { result, at })
        else {
            unreachable!("a settled grid is here")
        };
        rayon::spawn(move || {
            let work = AssertUnwindSafe(|| {
                let t = Instant::now();
                let new = coverage.integrate(origin, &lidar.ray_ends(&ranges, &pose), true);
                (coverage, new, t.elapsed().as_secs_f64())
            });
            // The receiver is gone only when the episode is (an error ended it early).
            let _ = send.send(panic::catch_unwind(work));
        });
    }

    /// Waits for the integration running, if any, and records its figures. A panic in it
    /// carries on here, as it would have in line.
    pub(crate) fn settle(&mut self) {
        let Grid::Integrating { result, at } = &self.grid else {
            return;
        };
        let at = *at;
        let t = Instant::now();
        let received = result.recv();
        self.episode_thread_s += t.elapsed().as_secs_f64();
        match received {
            Ok(Ok((coverage, new, task_s))) => {
                self.background_s += task_s;
                self.grid = Grid::Here(coverage);
                self.record(new, at);
            }
            Ok(Err(payload)) => panic::resume_unwind(payload),
            // The task owns the sender and sends before it drops it.
            Err(mpsc::RecvError) => unreachable!("a coverage task ended without its result"),
        }
    }

    /// Records the sweep at (mission, flight) time that observed `new` voxels, once its
    /// integration is in the grid here.
    fn record(&mut self, new: u64, (mission_s, flight_s): (f64, f64)) {
        if new > 0 {
            self.last_gain_mission_s = mission_s;
        }
        let coverage = self.coverage();
        let sample = VolumeSample {
            mission_time_s: mission_s,
            flight_time_s: flight_s,
            explored_volume_m3: coverage.explored_volume_m3(),
            explored_volume_near_m3: Some(coverage.explored_near_volume_m3()),
        };
        self.series.push(sample);
    }

    /// The grid with every sweep so far integrated.
    pub(crate) fn coverage(&mut self) -> &Coverage {
        self.coverage_mut()
    }

    fn coverage_mut(&mut self) -> &mut Coverage {
        self.settle();
        match &mut self.grid {
            Grid::Here(c) => c,
            Grid::Integrating { .. } => unreachable!("a settled grid is here"),
        }
    }

    /// Explored volume as of the last settled sweep [m³] (for a live display: it may lag the
    /// sweep still integrating).
    pub(crate) fn settled_volume_m3(&self) -> f64 {
        self.series.last().map_or(0.0, |s| s.explored_volume_m3)
    }

    /// Has no sweep observed new volume for `timeout_s` of mission up to `mission_s`? Settles
    /// the running integration only when the settled sweeps alone say so (its sweep may have
    /// seen something; it can only move the last gain later).
    pub(crate) fn stalled(&mut self, mission_s: f64, timeout_s: f64) -> bool {
        if mission_s - self.last_gain_mission_s < timeout_s {
            return false;
        }
        self.settle();
        mission_s - self.last_gain_mission_s >= timeout_s
    }
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]

    use std::path::Path;

    use glam::DVec3;
    use world::LidarConfig;

    use super::*;

    /// The straight training tube (radius 2 m, 60 m along +x) with a 20 m LiDAR, so that a
    /// sweep from 10 m further along sees new volume.
    fn tube() -> (World, Arc<Lidar>) {
        let file =
            Path::new(env!("CARGO_MANIFEST_DIR")).join("../../scenarios/train/straight.yaml");
        let scenario = scenario::load(&file).unwrap();
        let world = World::from_scenario(&scenario, &world::RobotBox::default()).unwrap();
        let lidar = Lidar::new(LidarConfig {
            max_range_m: 20.0,
            range_noise_std_m: 0.0,
            ..LidarConfig::default()
        })
        .unwrap();
        (world, Arc::new(lidar))
    }

    fn integrating(truth: &Truth) -> bool {
        matches!(truth.grid, Grid::Integrating { .. })
    }

    fn truth(world: &World) -> Truth {
        Truth::new(Coverage::new(world, 0.2).with_near_range(50.0))
    }

    fn at(x_m: f64) -> Pose {
        Pose::new(DVec3::new(x_m, 0.0, 2.0), 0.0)
    }

    #[test]
    fn background_integration_gives_the_figures_of_integration_in_line() {
        let (world, lidar) = tube();
        let (mut inline, mut background) = (truth(&world), truth(&world));
        for (i, x_m) in [4.0, 9.0, 9.0, 16.0].into_iter().enumerate() {
            let ranges = lidar.sweep(&world, &at(x_m), 0, true);
            let when = (i as f64 * 0.1, i as f64 * 0.1);
            inline.integrate(Arc::clone(&lidar), ranges.clone(), at(x_m), when, false);
            background.integrate(Arc::clone(&lidar), ranges, at(x_m), when, true);
        }
        let (a, b) = (inline.coverage(), background.coverage());
        assert!(a.explored_volume_m3() > 0.0);
        assert_eq!(a.explored_volume_m3(), b.explored_volume_m3());
        assert_eq!(a.explored_near_volume_m3(), b.explored_near_volume_m3());
        assert_eq!(a.coverage_fraction(), b.coverage_fraction());
        assert_eq!(inline.series.len(), 4);
        assert_eq!(inline.series, background.series);
        assert_eq!(inline.last_gain_mission_s, background.last_gain_mission_s);
    }

    #[test]
    fn episodes_on_the_pool_s_own_threads_integrate_in_line() {
        let (world, lidar) = tube();
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(1)
            .build()
            .unwrap();
        let volume = pool.install(|| {
            let mut truth = truth(&world);
            for x_m in [4.0, 14.0] {
                let ranges = lidar.sweep(&world, &at(x_m), 0, true);
                truth.integrate(Arc::clone(&lidar), ranges, at(x_m), (0.0, 0.0), true);
                assert!(!integrating(&truth), "no task waited for on its own thread");
            }
            truth.coverage().explored_volume_m3()
        });
        let mut alone = truth(&world);
        for x_m in [4.0, 14.0] {
            let ranges = lidar.sweep(&world, &at(x_m), 0, true);
            alone.integrate(Arc::clone(&lidar), ranges, at(x_m), (0.0, 0.0), true);
        }
        assert_eq!(alone.coverage().explored_volume_m3(), volume);
    }

    #[test]
    fn a_stall_waits_for_the_sweep_still_integrating() {
        let (world, lidar) = tube();
        let mut truth = truth(&world);
        let sweep = |x_m| lidar.sweep(&world, &at(x_m), 0, true);
        truth.integrate(Arc::clone(&lidar), sweep(4.0), at(4.0), (0.0, 0.0), true);
        truth.settle();
        // 10 m on, at 10 s: new volume, still integrating when the clock is read at 10.05 s.
        truth.integrate(
            Arc::clone(&lidar),
            sweep(14.0),
            at(14.0),
            (10.0, 10.0),
            true,
        );
        assert!(integrating(&truth));
        assert_eq!(
            truth.last_gain_mission_s, 0.0,
            "only settled sweeps count yet"
        );
        assert!(
            !truth.stalled(10.05, 5.0),
            "the 10 s sweep gained: no stall"
        );
        assert_eq!(truth.last_gain_mission_s, 10.0);
        assert!(!integrating(&truth));
        // The same sweep again at 12 s gains nothing: the clock runs from 10 s.
        truth.integrate(
            Arc::clone(&lidar),
            sweep(14.0),
            at(14.0),
            (12.0, 12.0),
            true,
        );
        assert!(!truth.stalled(14.9, 5.0));
        assert!(truth.stalled(15.0, 5.0));
        assert_eq!(truth.last_gain_mission_s, 10.0);
        assert_eq!(truth.series.len(), 3);
        assert_eq!(
            truth.settled_volume_m3(),
            truth.series[1].explored_volume_m3
        );
    }
}
