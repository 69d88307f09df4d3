//! The shadow planner and the iteration sink: a second planner that maps the same scans and
//! plans at every iteration without being charged or flown (unless it takes over), and an
//! observer that sees each iteration's observation and plans (data collection, DAgger).
//!
//! DAgger (the paper's Algorithm 1) is this with the novice flying and the expert in the
//! shadow: the harness, never the policy, checks the novice's path against the ground truth
//! and flies the expert's path instead when it is not clear.

use glam::DVec3;
use planning::{Observation, Plan, Planner, Pose, Waypoint};
use world::{RobotBox, World};

/// A planner run beside the flying one on the same scans.
pub struct Shadow<'a> {
    /// The shadow planner (for example the expert beside the learned policy).
    pub planner: &'a mut dyn Planner,
    /// Fly the shadow's path when the flying planner failed or its path is not clear of the
    /// ground-truth walls (a planner's "done" is kept); otherwise the shadow only plans.
    pub take_over: bool,
}

/// Which plan an iteration flies.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Flown {
    /// The flying planner's path.
    Planner,
    /// The shadow's path (a take-over).
    Shadow,
}

/// One planning iteration as a sink sees it.
pub struct IterationView<'a> {
    /// What both planners saw.
    pub obs: &'a Observation<'a>,
    /// The flying planner's plan (empty if it failed).
    pub plan: &'a Plan,
    /// The shadow's plan, when there is a shadow and it planned.
    pub shadow: Option<&'a Plan>,
    /// Which plan is flown.
    pub flown: Flown,
}

/// Observer of planning iterations (called once per iteration, after the decision).
pub trait IterationSink {
    /// One iteration.
    fn iteration(&mut self, view: &IterationView<'_>);
}

/// The optional parts of an episode: a shadow planner, an iteration sink and a stop flag.
#[derive(Default)]
pub struct Extras<'a> {
    /// The shadow planner.
    pub shadow: Option<Shadow<'a>>,
    /// The iteration sink.
    pub sink: Option<&'a mut dyn IterationSink>,
    /// Set (by a signal handler, say) to end the episode at the next step as `Interrupted`.
    pub interrupt: Option<&'a std::sync::atomic::AtomicBool>,
}

/// The point at arc length `arc_m` along `path` (its end when shorter), or `None` for a path
/// of fewer than two waypoints.
fn point_at(path: &[Waypoint], arc_m: f64) -> Option<DVec3> {
    if path.len() < 2 {
        return None;
    }
    let mut acc = 0.0;
    for w in path.windows(2) {
        let (a, b) = (w[0].position_m, w[1].position_m);
        let seg = (b - a).length();
        if acc + seg >= arc_m && seg > 0.0 {
            return Some(a + (b - a) * ((arc_m - acc) / seg).clamp(0.0, 1.0));
        }
        acc += seg;
    }
    path.last().map(|w| w.position_m)
}

/// Body-frame `[azimuth, elevation]` [rad] of `path`'s point at arc length `arc_m` (its end
/// when shorter) seen from `pose`; `None` for a path without length or a point straight above.
pub fn path_direction(pose: &Pose, path: &[Waypoint], arc_m: f64) -> Option<[f64; 2]> {
    let d = pose.body_from_world(point_at(path, arc_m)?);
    let rho = d.x.hypot(d.y);
    (rho > 1e-9).then(|| [d.y.atan2(d.x), d.z.atan2(rho)])
}

/// True when the robot box, swept along `path` in steps of at most `step_m` (yaw of each
/// segment's end waypoint), never touches a wall of the ground truth.
pub fn path_is_clear(world: &World, robot: &RobotBox, path: &[Waypoint], step_m: f64) -> bool {
    if path.len() < 2 {
        return false;
    }
    let step_m = step_m.max(1e-3);
    for w in path.windows(2) {
        let (a, b) = (w[0].position_m, w[1].position_m);
        let n = ((b - a).length() / step_m).ceil().max(1.0) as usize;
        for i in 0..=n {
            let p = a + (b - a) * (i as f64 / n as f64);
            if world.robot_box_touches_wall(&Pose::new(p, w[1].yaw_rad), robot) {
                return false;
            }
        }
    }
    true
}
