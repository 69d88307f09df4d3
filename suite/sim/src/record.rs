//! The `Recorder` observer: hooks the episode calls as it runs, all defaulting to no-ops.
//! `mcaplog::McapRecorder` writes them to an MCAP file Foxglove can open.

use scenario::SurfaceMesh;

use planning::{DebugView, Plan, Pose, Scan};

/// Why a recorder could not record (the episode stops: lost data is an error).
#[derive(Debug, thiserror::Error)]
pub enum RecordError {
    /// Writing the log failed.
    #[error("cannot write the log {path}: {message}")]
    Write {
        /// The log file.
        path: String,
        /// What failed.
        message: String,
    },
}

/// Observer of an episode. Every hook has a no-op default.
pub trait Recorder {
    /// The world's surface, once at the start.
    fn world(&mut self, _mesh: &SurfaceMesh) -> Result<(), RecordError> {
        Ok(())
    }
    /// The robot's pose at mission time `time_s` (called at the physics rate, decimate inside).
    fn pose(&mut self, _time_s: f64, _pose: &Pose) -> Result<(), RecordError> {
        Ok(())
    }
    /// A LiDAR scan (body-frame points with the scan pose).
    fn scan(&mut self, _scan: &Scan) -> Result<(), RecordError> {
        Ok(())
    }
    /// A plan returned by the planner at mission time `time_s`.
    fn plan(&mut self, _time_s: f64, _plan: &Plan) -> Result<(), RecordError> {
        Ok(())
    }
    /// Whether the recorder wants the planner's [`DebugView`] after the next plan (asked
    /// before every plan call; building a view can be costly).
    fn wants_debug(&self) -> bool {
        false
    }
    /// The planner's map and graph at mission time `time_s`.
    fn debug_view(&mut self, _time_s: f64, _view: &DebugView) -> Result<(), RecordError> {
        Ok(())
    }
    /// The episode ended; flush everything.
    fn finish(&mut self) -> Result<(), RecordError> {
        Ok(())
    }
}

/// A recorder that records nothing.
#[derive(Debug, Default, Clone, Copy)]
pub struct NullRecorder;

impl Recorder for NullRecorder {}
