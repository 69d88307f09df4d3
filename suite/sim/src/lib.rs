//! The episode harness of tunnelbench: the loop that joins the ground truth ([`world`]), the
//! vehicle ([`vehicle`]) and a planner ([`planning::Planner`]), its results and recorder hook.
//!
//! Data flow of one episode: `World` → `Lidar` sweep → `Coverage` and
//! [`planning::Planner::observe`] → `Planner::plan` when a path is done → `PathTracker` MPC →
//! `Quadrotor` → collision check, at fixed steps owned by [`run_episode`].

pub mod episode;
mod observer;
pub mod record;
pub mod result;
pub mod runner;
mod sensors;
pub mod shadow;

pub use episode::{ComputeCharge, EpisodeConfig, EpisodeError, EpisodeSetup, Progress};
pub use record::{NullRecorder, RecordError, Recorder};
pub use result::{EpisodeResult, Provenance, Termination};
pub use runner::{End, Episode, run_episode, run_episode_with};
pub use shadow::{Extras, Flown, IterationSink, IterationView, Shadow};
