//! `FoxgloveRecorder`: an episode as Foxglove messages (the Foxglove SDK's typed, protobuf-encoded
//! schemas), written to an MCAP file and, with the `live` feature, served to Foxglove as it runs.
//!
//! Topics: `/robot/pose` (`foxglove.PoseInFrame`), `/lidar/points` (`foxglove.PointCloud`,
//! body-frame points with the scan pose), `/planner/path` (`foxglove.SceneUpdate`),
//! `/world/mesh` (`foxglove.SceneUpdate`, once at time 0) and, every few plans, `/planner/map`
//! and `/planner/graph`. Log and message times are mission time (the mission starts at 0).

use std::collections::BTreeMap;
use std::path::Path;
use std::sync::Arc;

use foxglove::messages::{PointCloud, PoseInFrame, SceneUpdate};
use foxglove::{Channel, Context, PartialMetadata};
use scenario::SurfaceMesh;
use serde::{Deserialize, Serialize};

use planning::{DebugView, Plan, Pose, Scan};
use sim::{RecordError, Recorder};

mod file;
#[cfg(feature = "live")]
mod live;
mod messages;
#[cfg(test)]
mod tests;

use file::{FileSink, write_error};
#[cfg(feature = "live")]
pub use live::LiveOptions;
use messages::nanos;

/// Topic of the robot's pose (`foxglove.PoseInFrame`).
pub const TOPIC_POSE: &str = "/robot/pose";
/// Topic of the LiDAR scans (`foxglove.PointCloud`, body-frame points with the scan pose).
pub const TOPIC_POINTS: &str = "/lidar/points";
/// Topic of the planner's chosen and candidate paths (`foxglove.SceneUpdate`).
pub const TOPIC_PLAN: &str = "/planner/path";
/// Topic of the world's surface mesh (`foxglove.SceneUpdate`, once, at time 0).
pub const TOPIC_WORLD: &str = "/world/mesh";
/// Topic of the planner's occupied voxels (`foxglove.PointCloud` of voxel centres, world frame).
pub const TOPIC_MAP: &str = "/planner/map";
/// Topic of the planner's graph (`foxglove.SceneUpdate`, one LINE_LIST).
pub const TOPIC_GRAPH: &str = "/planner/graph";
/// Name of the MCAP metadata record holding [`FoxgloveRecorder::set_metadata`] entries.
pub const METADATA_NAME: &str = "tunnelbench";
/// The frame every message is expressed in.
pub const WORLD_FRAME: &str = "world";

/// What a [`FoxgloveRecorder`] keeps. Decimation factors of 0 are treated as 1 (keep all).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct McapOptions {
    /// Keep every n-th `pose` call (the first one included); 10 gives 10 Hz at 100 Hz physics.
    pub pose_every_n: u32,
    /// Keep every n-th scan (the first one included).
    pub scan_every_n: u32,
    /// Keep every k-th point of a kept scan (the first one included).
    pub point_stride: u32,
    /// Send the world's surface mesh (`/world/mesh`); large worlds make large logs.
    pub include_world: bool,
    /// Log the planner's map and graph after every n-th plan (0 = never).
    pub debug_every_n_plans: u32,
}

impl Default for McapOptions {
    fn default() -> Self {
        McapOptions {
            pose_every_n: 10,
            scan_every_n: 1,
            point_stride: 4,
            include_world: true,
            debug_every_n_plans: 5,
        }
    }
}

/// The recorder's typed channels, all on its own [`Context`] (so parallel episodes never mix).
struct Channels {
    pose: Channel<PoseInFrame>,
    points: Channel<PointCloud>,
    plan: Channel<SceneUpdate>,
    world: Channel<SceneUpdate>,
    /// Map and graph, created at the first debug view (so a log without views has no such topic).
    debug: Option<(Channel<PointCloud>, Channel<SceneUpdate>)>,
}

/// A [`Recorder`] that sends an episode to an MCAP file, a live Foxglove connection, or both.
///
/// The MCAP file is written to `<path>.mcap.part` (`path.with_extension("mcap.part")`) and
/// renamed to `path` by [`Recorder::finish`], so `path` only ever holds a complete file. A
/// recorder dropped without `finish` leaves the `.part` file behind (readable, but never at
/// `path`). Write errors fail the next call.
pub struct FoxgloveRecorder {
    ctx: Arc<Context>,
    channels: Channels,
    options: McapOptions,
    file: Option<FileSink>,
    #[cfg(feature = "live")]
    live: Option<live::LiveSink>,
    /// The world mesh message, kept to send to live clients that subscribe after time 0.
    #[cfg(feature = "live")]
    world_message: Option<SceneUpdate>,
    pose_calls: u64,
    scan_calls: u64,
    plan_calls: u64,
    metadata: BTreeMap<String, String>,
    /// `None` while open; `Some(Ok)` after a successful finish, `Some(Err)` after a failed one.
    finished: Option<Result<(), String>>,
}

impl std::fmt::Debug for FoxgloveRecorder {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("FoxgloveRecorder")
            .field("file", &self.file.as_ref().map(FileSink::path))
            .field("options", &self.options)
            .field("finished", &self.finished)
            .finish_non_exhaustive()
    }
}

impl FoxgloveRecorder {
    /// A recorder with no sink yet: add [`FoxgloveRecorder::record_to`] and/or `serve_live`.
    pub fn new(options: McapOptions) -> Self {
        let ctx = Context::new();
        let channels = Channels {
            pose: ctx.channel_builder(TOPIC_POSE).build(),
            points: ctx.channel_builder(TOPIC_POINTS).build(),
            plan: ctx.channel_builder(TOPIC_PLAN).build(),
            world: ctx.channel_builder(TOPIC_WORLD).build(),
            debug: None,
        };
        FoxgloveRecorder {
            ctx,
            channels,
            options,
            file: None,
            #[cfg(feature = "live")]
            live: None,
            #[cfg(feature = "live")]
            world_message: None,
            pose_calls: 0,
            scan_calls: 0,
            plan_calls: 0,
            metadata: BTreeMap::new(),
            finished: None,
        }
    }

    /// A recorder writing an MCAP log to `path` (as `path.with_extension("mcap.part")` until
    /// `finish`).
    pub fn create(path: &Path, options: McapOptions) -> Result<Self, RecordError> {
        let mut recorder = FoxgloveRecorder::new(options);
        recorder.record_to(path)?;
        Ok(recorder)
    }

    /// Also writes an MCAP log to `path`. One file per recorder.
    pub fn record_to(&mut self, path: &Path) -> Result<(), RecordError> {
        if let Some(file) = &self.file {
            return Err(write_error(
                path,
                format!("this recorder already writes {}", file.path().display()),
            ));
        }
        self.file = Some(FileSink::create(&self.ctx, path)?);
        Ok(())
    }

    /// Also serves the episode over Foxglove's WebSocket protocol while it runs, paced to
    /// `options.speed`; returns the address to open in Foxglove ("Open connection").
    #[cfg(feature = "live")]
    pub fn serve_live(&mut self, options: &LiveOptions) -> Result<String, RecordError> {
        let sink = live::LiveSink::start(&self.ctx, options)?;
        let url = sink.url().to_string();
        self.live = Some(sink);
        Ok(url)
    }

    /// The MCAP log's final path, if the recorder writes one.
    pub fn path(&self) -> Option<&Path> {
        self.file.as_ref().map(FileSink::path)
    }

    /// The options the recorder was created with.
    pub fn options(&self) -> &McapOptions {
        &self.options
    }

    /// Sets an entry of the `tunnelbench` metadata record written by `finish` (replacing an
    /// earlier value of `key`). Entries set after `finish` are ignored.
    pub fn set_metadata(&mut self, key: impl Into<String>, value: impl Into<String>) {
        self.metadata.insert(key.into(), value.into());
    }

    fn error(&self, message: impl std::fmt::Display) -> RecordError {
        let path = self.path().map_or_else(
            || Path::new("the live connection").to_path_buf(),
            Path::to_path_buf,
        );
        write_error(&path, message)
    }

    /// Fails once the log is finished, or when a write has failed (even for calls decimated
    /// away, so a lost write surfaces at the next call).
    fn ensure_open(&self) -> Result<(), RecordError> {
        if self.finished.is_some() {
            return Err(self.error("the log is already finished"));
        }
        self.file.as_ref().map_or(Ok(()), FileSink::check)
    }

    /// Sends the world mesh to live clients that subscribed to it since the last call.
    #[cfg(feature = "live")]
    fn serve_late_subscribers(&self) {
        if let (Some(live), Some(mesh)) = (&self.live, &self.world_message) {
            for sink in live.take_pending() {
                let meta = PartialMetadata { log_time: Some(0) };
                self.channels
                    .world
                    .log_with_meta_to_sink(mesh, meta, Some(sink));
            }
        }
    }

    /// Paces a live episode at mission time `time_ns` (no-op without a live sink).
    fn pace(&mut self, time_ns: u64) {
        #[cfg(feature = "live")]
        {
            self.serve_late_subscribers();
            if let Some(live) = &mut self.live {
                live.pace(time_ns);
            }
        }
        #[cfg(not(feature = "live"))]
        let _ = time_ns;
    }
}

/// Logs `message` on `channel` at mission time `time_ns`.
fn log_at<T: foxglove::Encode>(channel: &Channel<T>, time_ns: u64, message: &T) {
    channel.log_with_meta(
        message,
        PartialMetadata {
            log_time: Some(time_ns),
        },
    );
}

/// Whether call number `calls` (0-based) is kept when keeping every `every_n`-th.
fn keeps(calls: u64, every_n: u32) -> bool {
    calls.is_multiple_of(u64::from(every_n.max(1)))
}

impl Recorder for FoxgloveRecorder {
    fn world(&mut self, mesh: &SurfaceMesh) -> Result<(), RecordError> {
        self.ensure_open()?;
        if !self.options.include_world {
            return Ok(());
        }
        let message = messages::mesh_scene(mesh);
        log_at(&self.channels.world, 0, &message);
        #[cfg(feature = "live")]
        if self.live.is_some() {
            self.world_message = Some(message);
        }
        Ok(())
    }

    fn pose(&mut self, time_s: f64, pose: &Pose) -> Result<(), RecordError> {
        self.ensure_open()?;
        let keep = keeps(self.pose_calls, self.options.pose_every_n);
        self.pose_calls += 1;
        if !keep {
            return Ok(());
        }
        let time_ns = nanos(time_s);
        log_at(
            &self.channels.pose,
            time_ns,
            &messages::pose_in_frame(time_ns, pose),
        );
        self.pace(time_ns);
        Ok(())
    }

    fn scan(&mut self, scan: &Scan) -> Result<(), RecordError> {
        self.ensure_open()?;
        let keep = keeps(self.scan_calls, self.options.scan_every_n);
        self.scan_calls += 1;
        if !keep {
            return Ok(());
        }
        let stride = usize::try_from(self.options.point_stride.max(1)).unwrap_or(usize::MAX);
        let time_ns = nanos(scan.stamp_s);
        let cloud = messages::cloud(
            time_ns,
            messages::fg_pose(&scan.pose),
            scan.points_body.iter().step_by(stride),
        );
        log_at(&self.channels.points, time_ns, &cloud);
        Ok(())
    }

    fn plan(&mut self, time_s: f64, plan: &Plan) -> Result<(), RecordError> {
        self.plan_calls += 1;
        self.ensure_open()?;
        let time_ns = nanos(time_s);
        log_at(
            &self.channels.plan,
            time_ns,
            &messages::plan_scene(time_ns, plan),
        );
        Ok(())
    }

    fn wants_debug(&self) -> bool {
        let n = u64::from(self.options.debug_every_n_plans);
        n > 0 && self.finished.is_none() && self.plan_calls.saturating_sub(1).is_multiple_of(n)
    }

    fn debug_view(&mut self, time_s: f64, view: &DebugView) -> Result<(), RecordError> {
        self.ensure_open()?;
        let ctx = &self.ctx;
        let (map, graph) = self.channels.debug.get_or_insert_with(|| {
            (
                ctx.channel_builder(TOPIC_MAP).build(),
                ctx.channel_builder(TOPIC_GRAPH).build(),
            )
        });
        let time_ns = nanos(time_s);
        log_at(map, time_ns, &messages::map_cloud(time_ns, view));
        log_at(graph, time_ns, &messages::graph_scene(time_ns, view));
        Ok(())
    }

    fn finish(&mut self) -> Result<(), RecordError> {
        if let Some(done) = &self.finished {
            return match done {
                Ok(()) => Ok(()),
                Err(e) => Err(self.error(format!("an earlier finish failed: {e}"))),
            };
        }
        #[cfg(feature = "live")]
        if let Some(live) = &mut self.live {
            live.stop();
        }
        let result = match &mut self.file {
            Some(file) => file.finish(std::mem::take(&mut self.metadata)),
            None => Ok(()),
        };
        self.finished = Some(result.as_ref().map(|_| ()).map_err(ToString::to_string));
        result
    }
}
