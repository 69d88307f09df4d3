//! `EpisodeResult`: everything one episode measured, as written to `episode.json`, plus the
//! provenance (commit, machine) and the exploration-rate definition of paper-notes.

use serde::{Deserialize, Serialize};

use crate::episode::EpisodeConfig;
use planning::Pose;

/// Version of the `episode.json` layout; bump on any incompatible change.
pub const SCHEMA_VERSION: u32 = 1;

/// Why an episode ended.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Termination {
    /// The mission budget (mission time) ran out.
    Budget,
    /// The planner reported exploration complete.
    Done,
    /// No new explored volume for the stall window.
    Stall,
    /// The robot box touched a wall.
    Collision,
    /// The planner returned an error (or an unusable path).
    PlannerError,
    /// The path tracker (MPC) failed.
    TrackerError,
    /// The user stopped the episode (SIGINT): what was measured until then.
    Interrupted,
}

/// Summary statistics of a set of durations [s].
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
pub struct TimeStats {
    /// Median [s].
    pub median: f64,
    /// Mean [s].
    pub mean: f64,
    /// 95th percentile (nearest rank) [s].
    pub p95: f64,
    /// Maximum [s].
    pub max: f64,
    /// Number of samples.
    pub count: usize,
}

impl TimeStats {
    /// Statistics of `samples` (all zero when empty).
    pub fn of(samples: &[f64]) -> Self {
        if samples.is_empty() {
            return TimeStats::default();
        }
        let mut s = samples.to_vec();
        s.sort_by(f64::total_cmp);
        let n = s.len();
        let median = if n % 2 == 1 {
            s[n / 2]
        } else {
            (s[n / 2 - 1] + s[n / 2]) / 2.0
        };
        let rank = ((0.95 * n as f64).ceil() as usize).clamp(1, n) - 1;
        TimeStats {
            median,
            mean: s.iter().sum::<f64>() / n as f64,
            p95: s[rank],
            max: s[n - 1],
            count: n,
        }
    }
}

/// One planning call.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct IterationRecord {
    /// 0-based index of the call.
    pub index: usize,
    /// Mission time when the call started [s].
    pub mission_time_s: f64,
    /// Flight time when the call started [s].
    pub flight_time_s: f64,
    /// Measured wall-clock duration of `plan()` [s].
    pub compute_time_s: f64,
    /// Time charged to the mission as hover [s] (per `compute_charge`).
    pub charged_time_s: f64,
    /// Robot pose at the call.
    pub pose: Pose,
    /// Length of the returned path [m].
    pub path_length_m: f64,
    /// Waypoints in the returned path.
    pub waypoints: usize,
    /// Candidate paths the planner reported.
    pub candidates: usize,
    /// Explored volume at the call [m³].
    pub explored_volume_m3: f64,
    /// Planner said done.
    pub done: bool,
    /// Planner error, if any.
    pub error: Option<String>,
    /// The planner's named figures for this call (see `Plan::stats`).
    pub stats: std::collections::BTreeMap<String, f64>,
    /// Body-frame `[azimuth, elevation]` [rad] of the returned path at
    /// `EpisodeConfig::direction_arc_m` (none without a path).
    #[serde(default)]
    pub direction_rad: Option<[f64; 2]>,
    /// What the shadow planner did at this call, when there is one.
    #[serde(default)]
    pub shadow: Option<ShadowRecord>,
}

/// The shadow planner at one planning call (see `sim::shadow`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ShadowRecord {
    /// Wall time of its `plan()` [s] (never charged to the mission).
    pub compute_time_s: f64,
    /// Candidate paths it reported.
    pub candidates: usize,
    /// Body-frame `[azimuth, elevation]` [rad] of its path at `direction_arc_m`.
    pub direction_rad: Option<[f64; 2]>,
    /// It said done.
    pub done: bool,
    /// Its error, if any.
    pub error: Option<String>,
    /// Its path was flown instead of the planner's.
    pub took_over: bool,
}

/// Where an episode's wall time went, by stage of the loop [s] (the episode thread's clock:
/// the named stages and `other_s` add up to `wall_time_s`).
///
/// With `parallel_sensing` (the default; an episode run on a thread outside the rayon pool) a
/// sweep's ground-truth coverage runs on the pool beside the flight until the next sweep:
/// `coverage_s` is then the episode's wait for it, and `coverage_background_s` the pool's own
/// time on it (overlapped with the stages, so not part of the sum). The stages it overlaps
/// (tracking, physics) share the machine with it. Likewise with `observe_in_background` (the
/// default) the planners' `observe` runs on a thread of its own from one sweep to the next:
/// `mapping_s` is the episode's wait for it, and `mapping_background_s` that thread's time.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct StageWall {
    /// Casting the LiDAR sweeps and making their scans [s]. With `parallel_sensing` the cast
    /// runs over the pool that is still integrating the previous sweep's coverage, so this
    /// includes waiting for the pool's threads: the cast and coverage share them (settling
    /// coverage before the cast instead left the pool idle at its tail: 9% more wall time).
    pub sensing_s: f64,
    /// Ground-truth coverage on the episode's thread: integrating a sweep in line, or waiting
    /// for one integrating in the background [s].
    pub coverage_s: f64,
    /// The planners' `observe` (map updates), the shadow's included, on the episode's thread:
    /// in line, or waiting for it in the background (`observe_in_background`) [s].
    pub mapping_s: f64,
    /// The planners' `plan()` calls, the shadow's included [s].
    pub planning_s: f64,
    /// Path tracking: MPC solves and path hand-overs [s].
    pub tracking_s: f64,
    /// Physics steps with their collision checks and trajectory hashing [s].
    pub physics_s: f64,
    /// The recorder (MCAP log, live view): world, poses, scans, plans [s].
    pub logging_s: f64,
    /// The rest: setup, the loop itself, limits, progress display, the iteration sink (data
    /// collection), the shadow's take-over check, plan hashing, scoring [s].
    pub other_s: f64,
    /// The rayon pool's time integrating coverage in the background, beside the stages
    /// above (0 when coverage runs in line; from each task's start to its end, so it includes
    /// any other pool work the task's threads took on meanwhile) [s].
    pub coverage_background_s: f64,
    /// The observing thread's time in the planners' `observe` beside the stages above
    /// (`observe_in_background`; 0 in line) [s].
    pub mapping_background_s: f64,
}

impl StageWall {
    /// The named stages and `other_s`, as (name, seconds), in the loop's order.
    pub fn stages(&self) -> [(&'static str, f64); 8] {
        [
            ("sensing", self.sensing_s),
            ("coverage", self.coverage_s),
            ("mapping", self.mapping_s),
            ("planning", self.planning_s),
            ("tracking", self.tracking_s),
            ("physics", self.physics_s),
            ("logging", self.logging_s),
            ("other", self.other_s),
        ]
    }

    /// Each of [`Self::stages`] as a percentage of `wall_s` (zeros for no wall time).
    pub fn shares_pct(&self, wall_s: f64) -> [(&'static str, f64); 8] {
        self.stages().map(|(name, s)| {
            let pct = if wall_s > 0.0 {
                100.0 * s / wall_s
            } else {
                0.0
            };
            (name, pct)
        })
    }

    /// The named stages' sum (everything but `other_s` and the background) [s].
    pub fn named_s(&self) -> f64 {
        let [named @ .., _other] = self.stages();
        named.iter().map(|(_, s)| s).sum()
    }
}

/// The shadow planner over an episode.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ShadowSummary {
    /// Its name.
    pub planner: String,
    /// Statistics of its `plan()` wall time [s] (apart from the planner's, never charged).
    pub compute_time_s: TimeStats,
    /// Statistics of its `observe()` wall time [s] (after the planner's, alone as it is).
    pub mapping_time_s: TimeStats,
    /// Calls at which its path was flown instead of the planner's.
    pub take_overs: usize,
}

/// One sample of explored volume over time (one per LiDAR sweep and per planning call).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct VolumeSample {
    /// Mission time [s].
    pub mission_time_s: f64,
    /// Flight time [s].
    pub flight_time_s: f64,
    /// Explored volume [m³].
    pub explored_volume_m3: f64,
    /// Explored volume within `EpisodeConfig::near_range_m` of the sensor [m³] (absent in
    /// results of builds before it was counted).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub explored_volume_near_m3: Option<f64>,
}

/// Where and with what a result was produced.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct Provenance {
    /// `git rev-parse HEAD` of the suite (with `-dirty` if the tree had changes), or `unknown`.
    pub commit: String,
    /// Host name.
    pub host: String,
    /// CPU model.
    pub cpu: String,
    /// Logical CPUs.
    pub threads: usize,
    /// OS and architecture.
    pub os: String,
    /// tunnelbench version.
    pub version: String,
    /// How the binary was built: profile, opt-level and rustc wrapper (`unknown` in results
    /// written before it was recorded). Timings compare only between equal builds.
    #[serde(default = "unknown")]
    pub build: String,
    /// UTC time the episode started (RFC 3339).
    pub started_utc: String,
}

impl Provenance {
    /// The machine and the clock now, with `commit` the code the running binary was built
    /// from and `build` how (the binary records both at build time). Reads files only, runs
    /// no program, never fails: what cannot be read is "unknown".
    pub fn detect(commit: &str, build: &str) -> Self {
        let read = |path: &str| {
            std::fs::read_to_string(path)
                .ok()
                .map(|s| s.trim().to_string())
                .filter(|s| !s.is_empty())
        };
        let host = read("/proc/sys/kernel/hostname")
            .or_else(|| read("/etc/hostname"))
            .unwrap_or_else(|| "unknown".into());
        let cpu = std::fs::read_to_string("/proc/cpuinfo")
            .ok()
            .and_then(|s| {
                s.lines()
                    .find(|l| l.starts_with("model name"))
                    .and_then(|l| l.split(':').nth(1))
                    .map(|m| m.trim().to_string())
            })
            .unwrap_or_else(|| "unknown".into());
        Provenance {
            commit: commit.to_string(),
            host,
            cpu,
            threads: std::thread::available_parallelism().map_or(1, |n| n.get()),
            os: format!("{} {}", std::env::consts::OS, std::env::consts::ARCH),
            version: env!("CARGO_PKG_VERSION").to_string(),
            build: build.to_string(),
            started_utc: humantime::format_rfc3339_seconds(std::time::SystemTime::now())
                .to_string(),
        }
    }
}

fn unknown() -> String {
    "unknown".into()
}

/// The scenario as recorded in a result.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ScenarioInfo {
    /// Scenario name.
    pub name: String,
    /// Scenario file as given.
    pub file: String,
    /// blake3 of the scenario file's bytes.
    pub file_hash: String,
    /// blake3 of the mesh file a mesh world reads (`null` for a tunnel world).
    #[serde(default)]
    pub mesh_file_hash: Option<String>,
    /// Mission budget used [s].
    pub mission_budget_s: f64,
    /// Interior volume of the world on the coverage grid [m³].
    pub interior_volume_m3: f64,
    /// Triangles in the world mesh.
    pub mesh_triangles: usize,
}

/// Everything an episode measured. Written as `episode.json`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct EpisodeResult {
    /// Layout version ([`SCHEMA_VERSION`]).
    pub schema_version: u32,
    /// The world.
    pub scenario: ScenarioInfo,
    /// Planner name.
    pub planner: String,
    /// Planner configuration as the planner reports it (JSON).
    pub planner_config: serde_json::Value,
    /// blake3 of the model file, for learned planners.
    pub model_hash: Option<String>,
    /// Episode seed.
    pub seed: u64,
    /// Full effective episode configuration.
    pub config: EpisodeConfig,
    /// Commit and machine.
    pub provenance: Provenance,
    /// Mission time at the end (flight + charged compute) [s].
    pub mission_time_s: f64,
    /// Flight time at the end [s].
    pub flight_time_s: f64,
    /// Final explored volume [m³].
    pub explored_volume_m3: f64,
    /// Explored fraction of the interior (0..=1).
    pub coverage_fraction: f64,
    /// e_r = V(t*) / t*, t* = first mission time with 99% of the final volume [m³/s].
    pub exploration_rate_m3_s: f64,
    /// The same with flight time only (deterministic) [m³/s].
    pub exploration_rate_flight_m3_s: f64,
    /// e_r with coverage counted within `EpisodeConfig::near_range_m` of the sensor only
    /// (mission time, same 99% rule) [m³/s]; absent in results of earlier builds.
    #[serde(default)]
    pub exploration_rate_near_m3_s: Option<f64>,
    /// Number of `plan()` calls that returned a path.
    pub paths_planned: usize,
    /// Statistics of `plan()` wall time [s].
    pub compute_time_s: TimeStats,
    /// Statistics of `observe()` wall time (map building) [s]. In line, measured alone (the
    /// previous sweep's ground-truth coverage is settled before it, this sweep's starts after
    /// it); with `observe_in_background` (the default) on the planners' own thread, beside
    /// this sweep's coverage and the next cast, which share the machine (and the thread pool
    /// a planner's `observe` may use) with it.
    pub mapping_time_s: TimeStats,
    /// Collisions counted (an episode ends at the first).
    pub collisions: usize,
    /// Why the episode ended.
    pub termination: Termination,
    /// Human-readable detail of the termination.
    pub termination_detail: String,
    /// blake3 over the flown pose sequence (every physics step): equal for equal runs.
    pub trajectory_hash: String,
    /// Total path length flown [m].
    pub distance_flown_m: f64,
    /// Wall-clock duration of the episode [s].
    pub wall_time_s: f64,
    /// Mission seconds simulated per wall second.
    pub realtime_factor: f64,
    /// Where the wall time went, by stage; absent (all zero) in results of earlier builds.
    #[serde(default)]
    pub wall_by_stage_s: StageWall,
    /// One record per `plan()` call.
    pub iterations: Vec<IterationRecord>,
    /// Explored volume over time.
    pub volume_series: Vec<VolumeSample>,
    /// Robot poses at 1 Hz of flight time, with their mission time [s].
    pub trajectory: Vec<(f64, Pose)>,
    /// The shadow planner's summary, when one ran.
    #[serde(default)]
    pub shadow: Option<ShadowSummary>,
}

/// Exploration rates `(with compute, flight only)` of a volume series: V(t*) / t*, t* the
/// first sample reaching 99% of the final volume.
pub fn exploration_rates(series: &[VolumeSample]) -> (f64, f64) {
    let Some(last) = series.last() else {
        return (0.0, 0.0);
    };
    let target = 0.99 * last.explored_volume_m3;
    let Some(s) = series
        .iter()
        .find(|s| s.explored_volume_m3 >= target && s.mission_time_s > 0.0)
    else {
        return (0.0, 0.0);
    };
    let rate = |t: f64| {
        if t > 0.0 {
            s.explored_volume_m3 / t
        } else {
            0.0
        }
    };
    (rate(s.mission_time_s), rate(s.flight_time_s))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn time_stats_by_hand() {
        let s = TimeStats::of(&[4.0, 1.0, 3.0, 2.0]);
        assert_eq!(s.median, 2.5);
        assert_eq!(s.mean, 2.5);
        assert_eq!(s.p95, 4.0);
        assert_eq!(s.max, 4.0);
        let s = TimeStats::of(&(1..=100).map(f64::from).collect::<Vec<_>>());
        assert_eq!(s.p95, 95.0);
    }

    #[test]
    fn rate_ignores_the_stall_tail() {
        let sample = |t: f64, v: f64| VolumeSample {
            mission_time_s: t,
            flight_time_s: t / 2.0,
            explored_volume_m3: v,
            explored_volume_near_m3: None,
        };
        let series = vec![
            sample(0.0, 0.0),
            sample(10.0, 50.0),
            sample(20.0, 100.0),
            sample(80.0, 100.0),
        ];
        let (e, f) = exploration_rates(&series);
        assert_eq!(e, 5.0);
        assert_eq!(f, 10.0);
    }
}
