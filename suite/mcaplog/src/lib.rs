//! `McapRecorder`: writes an episode to an MCAP file of JSON messages with Foxglove schemas.
//! Topics `/robot/pose`, `/lidar/points`, `/planner/path` and `/world/mesh` open in Foxglove.

use std::collections::BTreeMap;
use std::fs::{self, File};
use std::io::BufWriter;
use std::path::{Path, PathBuf};

use scenario::SurfaceMesh;
use serde::{Deserialize, Serialize};
use serde_json::{Value, json};

use planning::{DebugView, Plan, Pose, Scan, Waypoint};
use sim::{RecordError, Recorder};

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
/// Name of the metadata record holding [`McapRecorder::set_metadata`] entries.
pub const METADATA_NAME: &str = "tunnelbench";
/// The frame every message is expressed in.
pub const WORLD_FRAME: &str = "world";

/// What an [`McapRecorder`] keeps. Decimation factors of 0 are treated as 1 (keep all).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct McapOptions {
    /// Keep every n-th `pose` call (the first one included); 10 gives 10 Hz at 100 Hz physics.
    pub pose_every_n: u32,
    /// Keep every n-th scan (the first one included).
    pub scan_every_n: u32,
    /// Keep every k-th point of a kept scan (the first one included).
    pub point_stride: u32,
    /// Write the world's surface mesh (`/world/mesh`); large worlds make large logs.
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

/// Channel ids of the topics, registered when the file is created.
#[derive(Debug, Clone, Copy)]
struct Channels {
    pose: u16,
    points: u16,
    plan: u16,
    world: Option<u16>,
    /// Map and graph channels, added at the first debug view.
    debug: Option<(u16, u16)>,
}

/// A [`Recorder`] writing an MCAP file Foxglove can open.
///
/// The log is written to `<path>.mcap.part` (`path.with_extension("mcap.part")`) and renamed to
/// `path` by [`Recorder::finish`], so `path` only ever holds a complete file. A recorder dropped
/// without `finish` leaves the `.part` file behind (readable, but never at `path`).
pub struct McapRecorder {
    writer: Option<mcap::Writer<BufWriter<File>>>,
    path: PathBuf,
    part_path: PathBuf,
    options: McapOptions,
    channels: Channels,
    /// Next sequence number per channel id.
    sequences: BTreeMap<u16, u32>,
    pose_calls: u64,
    scan_calls: u64,
    plan_calls: u64,
    metadata: BTreeMap<String, String>,
    finished: bool,
}

impl std::fmt::Debug for McapRecorder {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("McapRecorder")
            .field("path", &self.path)
            .field("options", &self.options)
            .field("finished", &self.finished)
            .finish_non_exhaustive()
    }
}

impl McapRecorder {
    /// Creates the log (as `path.with_extension("mcap.part")` until `finish`) and registers
    /// its schemas and channels.
    pub fn create(path: &Path, options: McapOptions) -> Result<Self, RecordError> {
        let part_path = path.with_extension("mcap.part");
        let error = |message: String| RecordError::Write {
            path: path.display().to_string(),
            message,
        };
        let file = File::create(&part_path)
            .map_err(|e| error(format!("cannot create {}: {e}", part_path.display())))?;
        let mut writer = mcap::WriteOptions::new()
            .library(concat!("tunnelbench-sim ", env!("CARGO_PKG_VERSION")))
            // Episodes run in parallel: do not spawn compression threads per log.
            .compression_threads(0)
            .create(BufWriter::new(file))
            .map_err(|e| error(e.to_string()))?;

        let mut add = |topic: &str, name: &str, schema: Value| -> Result<u16, RecordError> {
            let data = serde_json::to_vec(&schema).map_err(|e| error(e.to_string()))?;
            let schema_id = writer
                .add_schema(name, "jsonschema", &data)
                .map_err(|e| error(e.to_string()))?;
            writer
                .add_channel(schema_id, topic, "json", &BTreeMap::new())
                .map_err(|e| error(e.to_string()))
        };
        let channels = Channels {
            pose: add(TOPIC_POSE, "foxglove.PoseInFrame", pose_in_frame_schema())?,
            points: add(TOPIC_POINTS, "foxglove.PointCloud", point_cloud_schema())?,
            plan: add(TOPIC_PLAN, "foxglove.SceneUpdate", scene_update_schema())?,
            world: if options.include_world {
                Some(add(
                    TOPIC_WORLD,
                    "foxglove.SceneUpdate",
                    scene_update_schema(),
                )?)
            } else {
                None
            },
            debug: None,
        };
        Ok(McapRecorder {
            writer: Some(writer),
            path: path.to_path_buf(),
            part_path,
            options,
            channels,
            sequences: BTreeMap::new(),
            pose_calls: 0,
            scan_calls: 0,
            plan_calls: 0,
            metadata: BTreeMap::new(),
            finished: false,
        })
    }

    /// The final log path (complete once `finish` returned).
    pub fn path(&self) -> &Path {
        &self.path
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
        RecordError::Write {
            path: self.path.display().to_string(),
            message: message.to_string(),
        }
    }

    /// Fails once the log is finished (or its finish failed), even for calls decimated away.
    fn ensure_open(&self) -> Result<(), RecordError> {
        match self.writer {
            Some(_) => Ok(()),
            None => Err(self.error("the log is already finished")),
        }
    }

    /// Serializes `message` and writes it on `channel` at mission time `time_ns`.
    fn write<T: Serialize>(
        &mut self,
        channel: u16,
        time_ns: u64,
        message: &T,
    ) -> Result<(), RecordError> {
        let data = serde_json::to_vec(message).map_err(|e| self.error(e))?;
        let sequence = self.sequences.entry(channel).or_insert(0);
        let header = mcap::records::MessageHeader {
            channel_id: channel,
            sequence: *sequence,
            log_time: time_ns,
            publish_time: time_ns,
        };
        *sequence = sequence.wrapping_add(1);
        let result = match self.writer.as_mut() {
            Some(writer) => writer
                .write_to_known_channel(&header, &data)
                .map_err(|e| e.to_string()),
            None => Err("the log is already finished".to_string()),
        };
        result.map_err(|e| self.error(e))
    }
}

impl Recorder for McapRecorder {
    fn world(&mut self, mesh: &SurfaceMesh) -> Result<(), RecordError> {
        self.ensure_open()?;
        let Some(channel) = self.channels.world else {
            return Ok(());
        };
        let triangles = TriangleListPrimitive {
            pose: identity_pose(),
            points: mesh
                .vertices
                .iter()
                .map(|&[x, y, z]| Point3 { x, y, z })
                .collect(),
            color: MESH_COLOR,
            colors: Vec::new(),
            indices: mesh.triangles.iter().flatten().copied().collect(),
        };
        let mut entity = SceneEntity::new(Time::default(), "world_mesh");
        entity.metadata = vec![
            KeyValuePair::new("vertices", mesh.vertices.len()),
            KeyValuePair::new("triangles", mesh.triangles.len()),
        ];
        entity.triangles = vec![triangles];
        self.write(channel, 0, &SceneUpdate::new(entity))
    }

    fn pose(&mut self, time_s: f64, pose: &Pose) -> Result<(), RecordError> {
        self.ensure_open()?;
        let keep = self
            .pose_calls
            .is_multiple_of(u64::from(self.options.pose_every_n.max(1)));
        self.pose_calls += 1;
        if !keep {
            return Ok(());
        }
        let time_ns = nanos(time_s);
        let message = PoseInFrame {
            timestamp: Time::from_nanos(time_ns),
            frame_id: WORLD_FRAME,
            pose: FgPose::from(pose),
        };
        self.write(self.channels.pose, time_ns, &message)
    }

    fn scan(&mut self, scan: &Scan) -> Result<(), RecordError> {
        self.ensure_open()?;
        let keep = self
            .scan_calls
            .is_multiple_of(u64::from(self.options.scan_every_n.max(1)));
        self.scan_calls += 1;
        if !keep {
            return Ok(());
        }
        let stride = usize::try_from(self.options.point_stride.max(1)).unwrap_or(usize::MAX);
        let time_ns = nanos(scan.stamp_s);
        let message = PointCloud::xyz(
            time_ns,
            FgPose::from(&scan.pose),
            scan.points_body.iter().step_by(stride),
        );
        self.write(self.channels.points, time_ns, &message)
    }

    fn plan(&mut self, time_s: f64, plan: &Plan) -> Result<(), RecordError> {
        self.plan_calls += 1;
        let time_ns = nanos(time_s);
        let mut entity = SceneEntity::new(Time::from_nanos(time_ns), "plan");
        entity.metadata = vec![
            KeyValuePair::new("done", plan.done),
            KeyValuePair::new("length_m", plan.length_m()),
            KeyValuePair::new("candidates", plan.candidates.len()),
        ];
        // Candidates first so the chosen path draws on top.
        entity.lines = plan
            .candidates
            .iter()
            .map(|c| (&c.waypoints, CANDIDATE_THICKNESS_M, CANDIDATE_COLOR))
            .chain(std::iter::once((&plan.path, PATH_THICKNESS_M, PATH_COLOR)))
            .filter(|(waypoints, _, _)| waypoints.len() >= 2)
            .map(|(waypoints, thickness, color)| LinePrimitive::strip(waypoints, thickness, color))
            .collect();
        self.write(self.channels.plan, time_ns, &SceneUpdate::new(entity))
    }

    fn wants_debug(&self) -> bool {
        let n = u64::from(self.options.debug_every_n_plans);
        n > 0 && self.writer.is_some() && self.plan_calls.saturating_sub(1).is_multiple_of(n)
    }

    fn debug_view(&mut self, time_s: f64, view: &DebugView) -> Result<(), RecordError> {
        self.ensure_open()?;
        let (map, graph) = match self.channels.debug {
            Some(c) => c,
            None => {
                let mut add = |topic: &str, name: &str, schema: Value| -> Result<u16, String> {
                    let data = serde_json::to_vec(&schema).map_err(|e| e.to_string())?;
                    let writer = self.writer.as_mut().ok_or("the log is already finished")?;
                    let id = writer
                        .add_schema(name, "jsonschema", &data)
                        .map_err(|e| e.to_string())?;
                    writer
                        .add_channel(id, topic, "json", &BTreeMap::new())
                        .map_err(|e| e.to_string())
                };
                let map = add(TOPIC_MAP, "foxglove.PointCloud", point_cloud_schema());
                let graph = add(TOPIC_GRAPH, "foxglove.SceneUpdate", scene_update_schema());
                let c = (
                    map.map_err(|e| self.error(e))?,
                    graph.map_err(|e| self.error(e))?,
                );
                self.channels.debug = Some(c);
                c
            }
        };
        let time_ns = nanos(time_s);
        let cloud = PointCloud::xyz(time_ns, identity_pose(), view.occupied_voxels.iter());
        self.write(map, time_ns, &cloud)?;
        let mut entity = SceneEntity::new(Time::from_nanos(time_ns), "graph");
        entity.metadata = vec![
            KeyValuePair::new("edges", view.graph_edges.len()),
            KeyValuePair::new("occupied_voxels", view.occupied_voxels.len()),
            KeyValuePair::new("voxel_m", view.voxel_m),
        ];
        let point = |p: glam::Vec3| Point3 {
            x: f64::from(p.x),
            y: f64::from(p.y),
            z: f64::from(p.z),
        };
        entity.lines = vec![LinePrimitive {
            line_type: LINE_LIST,
            pose: identity_pose(),
            thickness: CANDIDATE_THICKNESS_M,
            scale_invariant: false,
            points: view
                .graph_edges
                .iter()
                .flat_map(|e| [point(e[0]), point(e[1])])
                .collect(),
            color: GRAPH_COLOR,
            colors: Vec::new(),
            indices: Vec::new(),
        }];
        self.write(graph, time_ns, &SceneUpdate::new(entity))
    }

    fn finish(&mut self) -> Result<(), RecordError> {
        let Some(mut writer) = self.writer.take() else {
            return if self.finished {
                Ok(())
            } else {
                Err(self.error("an earlier finish failed"))
            };
        };
        let metadata = mcap::records::Metadata {
            name: METADATA_NAME.to_string(),
            metadata: std::mem::take(&mut self.metadata),
        };
        writer
            .write_metadata(&metadata)
            .map_err(|e| self.error(e))?;
        writer.finish().map_err(|e| self.error(e))?;
        let file = writer
            .into_inner()
            .into_inner()
            .map_err(|e| self.error(e.into_error()))?;
        file.sync_all().map_err(|e| self.error(e))?;
        drop(file);
        fs::rename(&self.part_path, &self.path)
            .map_err(|e| self.error(format!("cannot rename {}: {e}", self.part_path.display())))?;
        self.finished = true;
        Ok(())
    }
}

const PATH_COLOR: Color = Color {
    r: 0.1,
    g: 0.9,
    b: 0.2,
    a: 1.0,
};
const CANDIDATE_COLOR: Color = Color {
    r: 0.6,
    g: 0.6,
    b: 0.7,
    a: 0.5,
};
const MESH_COLOR: Color = Color {
    r: 0.7,
    g: 0.7,
    b: 0.75,
    a: 0.6,
};
const PATH_THICKNESS_M: f64 = 0.08;
const CANDIDATE_THICKNESS_M: f64 = 0.02;
/// `foxglove.PackedElementField.NumericType.FLOAT32`.
const FLOAT32: u8 = 7;
/// `foxglove.LinePrimitive.Type.LINE_STRIP`.
const LINE_STRIP: u8 = 0;
/// `foxglove.LinePrimitive.Type.LINE_LIST`.
const LINE_LIST: u8 = 2;
/// Colour of the planner's graph edges.
const GRAPH_COLOR: Color = Color {
    r: 0.3,
    g: 0.5,
    b: 1.0,
    a: 0.6,
};

/// Mission time [s] to nanoseconds (negative or non-finite times give 0).
fn nanos(time_s: f64) -> u64 {
    if time_s.is_finite() && time_s > 0.0 {
        // `as` saturates: beyond u64::MAX ns (584 years) is clamped.
        (time_s * 1e9).round() as u64
    } else {
        0
    }
}

/// Standard base64 (RFC 4648, padded), as Foxglove's JSON encoding of `bytes` fields.
fn base64_encode(bytes: &[u8]) -> String {
    const ALPHABET: &[u8; 64] = b"ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789+/";
    let mut out = String::with_capacity(bytes.len().div_ceil(3) * 4);
    for chunk in bytes.chunks(3) {
        let b = |i: usize| u32::from(chunk.get(i).copied().unwrap_or(0));
        let n = (b(0) << 16) | (b(1) << 8) | b(2);
        for k in 0..4 {
            if k <= chunk.len() {
                let sextet = (n >> (18 - 6 * k)) & 63;
                out.push(char::from(ALPHABET[sextet as usize]));
            } else {
                out.push('=');
            }
        }
    }
    out
}

// ---- Foxglove messages (JSON encoding of the foxglove schemas) ----

#[derive(Debug, Clone, Copy, Default, Serialize)]
struct Time {
    sec: u32,
    nsec: u32,
}

impl Time {
    fn from_nanos(ns: u64) -> Self {
        Time {
            sec: u32::try_from(ns / 1_000_000_000).unwrap_or(u32::MAX),
            // Always < 1e9.
            nsec: (ns % 1_000_000_000) as u32,
        }
    }
}

#[derive(Debug, Clone, Copy, Serialize)]
struct Point3<T> {
    x: T,
    y: T,
    z: T,
}

#[derive(Debug, Clone, Copy, Serialize)]
struct Quaternion {
    x: f64,
    y: f64,
    z: f64,
    w: f64,
}

#[derive(Debug, Clone, Copy, Serialize)]
struct FgPose {
    position: Point3<f64>,
    orientation: Quaternion,
}

impl From<&Pose> for FgPose {
    fn from(pose: &Pose) -> Self {
        let (s, c) = (0.5 * pose.yaw_rad).sin_cos();
        FgPose {
            position: Point3 {
                x: pose.position_m.x,
                y: pose.position_m.y,
                z: pose.position_m.z,
            },
            orientation: Quaternion {
                x: 0.0,
                y: 0.0,
                z: s,
                w: c,
            },
        }
    }
}

fn identity_pose() -> FgPose {
    FgPose::from(&Pose::default())
}

#[derive(Debug, Clone, Copy, Serialize)]
struct Color {
    r: f64,
    g: f64,
    b: f64,
    a: f64,
}

#[derive(Debug, Serialize)]
struct PoseInFrame {
    timestamp: Time,
    frame_id: &'static str,
    pose: FgPose,
}

#[derive(Debug, Serialize)]
struct PackedElementField {
    name: &'static str,
    offset: u32,
    #[serde(rename = "type")]
    numeric_type: u8,
}

impl PackedElementField {
    fn float32(name: &'static str, offset: u32) -> Self {
        PackedElementField {
            name,
            offset,
            numeric_type: FLOAT32,
        }
    }
}

#[derive(Debug, Serialize)]
struct PointCloud {
    timestamp: Time,
    frame_id: &'static str,
    pose: FgPose,
    point_stride: u32,
    fields: [PackedElementField; 3],
    data: String,
}

impl PointCloud {
    /// A cloud of packed little-endian f32 x, y, z points in `pose`'s frame.
    fn xyz<'a>(time_ns: u64, pose: FgPose, points: impl Iterator<Item = &'a glam::Vec3>) -> Self {
        let mut bytes = Vec::new();
        for p in points {
            for v in [p.x, p.y, p.z] {
                bytes.extend_from_slice(&v.to_le_bytes());
            }
        }
        PointCloud {
            timestamp: Time::from_nanos(time_ns),
            frame_id: WORLD_FRAME,
            pose,
            point_stride: 12,
            fields: [
                PackedElementField::float32("x", 0),
                PackedElementField::float32("y", 4),
                PackedElementField::float32("z", 8),
            ],
            data: base64_encode(&bytes),
        }
    }
}

#[derive(Debug, Serialize)]
struct KeyValuePair {
    key: &'static str,
    value: String,
}

impl KeyValuePair {
    fn new(key: &'static str, value: impl std::fmt::Display) -> Self {
        KeyValuePair {
            key,
            value: value.to_string(),
        }
    }
}

#[derive(Debug, Serialize)]
struct LinePrimitive {
    #[serde(rename = "type")]
    line_type: u8,
    pose: FgPose,
    thickness: f64,
    scale_invariant: bool,
    points: Vec<Point3<f64>>,
    color: Color,
    colors: Vec<Color>,
    indices: Vec<u32>,
}

impl LinePrimitive {
    fn strip(waypoints: &[Waypoint], thickness: f64, color: Color) -> Self {
        LinePrimitive {
            line_type: LINE_STRIP,
            pose: identity_pose(),
            thickness,
            scale_invariant: false,
            points: waypoints
                .iter()
                .map(|w| Point3 {
                    x: w.position_m.x,
                    y: w.position_m.y,
                    z: w.position_m.z,
                })
                .collect(),
            color,
            colors: Vec::new(),
            indices: Vec::new(),
        }
    }
}

#[derive(Debug, Serialize)]
struct TriangleListPrimitive {
    pose: FgPose,
    points: Vec<Point3<f32>>,
    color: Color,
    colors: Vec<Color>,
    indices: Vec<u32>,
}

/// A `foxglove.SceneEntity`; the primitive lists we never fill are written empty.
#[derive(Debug, Serialize)]
struct SceneEntity {
    timestamp: Time,
    frame_id: &'static str,
    id: &'static str,
    /// Zero: shown until replaced by an entity with the same id.
    lifetime: Time,
    frame_locked: bool,
    metadata: Vec<KeyValuePair>,
    arrows: Vec<Value>,
    cubes: Vec<Value>,
    spheres: Vec<Value>,
    cylinders: Vec<Value>,
    lines: Vec<LinePrimitive>,
    triangles: Vec<TriangleListPrimitive>,
    texts: Vec<Value>,
    models: Vec<Value>,
}

impl SceneEntity {
    fn new(timestamp: Time, id: &'static str) -> Self {
        SceneEntity {
            timestamp,
            frame_id: WORLD_FRAME,
            id,
            lifetime: Time::default(),
            frame_locked: false,
            metadata: Vec::new(),
            arrows: Vec::new(),
            cubes: Vec::new(),
            spheres: Vec::new(),
            cylinders: Vec::new(),
            lines: Vec::new(),
            triangles: Vec::new(),
            texts: Vec::new(),
            models: Vec::new(),
        }
    }
}

#[derive(Debug, Serialize)]
struct SceneUpdate {
    deletions: Vec<Value>,
    entities: [SceneEntity; 1],
}

impl SceneUpdate {
    fn new(entity: SceneEntity) -> Self {
        SceneUpdate {
            deletions: Vec::new(),
            entities: [entity],
        }
    }
}

// ---- JSON schemas (Foxglove identifies them by name; these document the fields we emit) ----

fn object(title: &str, properties: Value) -> Value {
    json!({ "title": title, "type": "object", "properties": properties })
}

fn number() -> Value {
    json!({ "type": "number" })
}

fn time_schema(title: &str) -> Value {
    object(
        title,
        json!({
            "sec": { "type": "integer", "minimum": 0 },
            "nsec": { "type": "integer", "minimum": 0, "maximum": 999_999_999 },
        }),
    )
}

fn xyz_schema(title: &str) -> Value {
    object(
        title,
        json!({ "x": number(), "y": number(), "z": number() }),
    )
}

fn array_of(items: Value) -> Value {
    json!({ "type": "array", "items": items })
}

fn color_schema() -> Value {
    object(
        "foxglove.Color",
        json!({ "r": number(), "g": number(), "b": number(), "a": number() }),
    )
}

fn pose_schema() -> Value {
    object(
        "foxglove.Pose",
        json!({
            "position": xyz_schema("foxglove.Vector3"),
            "orientation": object(
                "foxglove.Quaternion",
                json!({ "x": number(), "y": number(), "z": number(), "w": number() }),
            ),
        }),
    )
}

fn document(title: &str, description: &str, properties: Value) -> Value {
    json!({
        "$schema": "http://json-schema.org/draft-07/schema#",
        "title": title,
        "description": description,
        "type": "object",
        "properties": properties,
    })
}

fn pose_in_frame_schema() -> Value {
    document(
        "foxglove.PoseInFrame",
        "A timestamped pose in a named coordinate frame",
        json!({
            "timestamp": time_schema("time"),
            "frame_id": { "type": "string" },
            "pose": pose_schema(),
        }),
    )
}

fn point_cloud_schema() -> Value {
    document(
        "foxglove.PointCloud",
        "A collection of N-dimensional points, which may contain additional fields",
        json!({
            "timestamp": time_schema("time"),
            "frame_id": { "type": "string" },
            "pose": pose_schema(),
            "point_stride": { "type": "integer", "minimum": 0 },
            "fields": array_of(object(
                "foxglove.PackedElementField",
                json!({
                    "name": { "type": "string" },
                    "offset": { "type": "integer", "minimum": 0 },
                    "type": { "title": "foxglove.NumericType", "type": "integer", "enum": [0, 1, 2, 3, 4, 5, 6, 7, 8] },
                }),
            )),
            "data": { "type": "string", "contentEncoding": "base64" },
        }),
    )
}

fn scene_update_schema() -> Value {
    let points = array_of(xyz_schema("foxglove.Point3"));
    let colors = array_of(color_schema());
    let indices = array_of(json!({ "type": "integer", "minimum": 0 }));
    let line = object(
        "foxglove.LinePrimitive",
        json!({
            "type": { "title": "foxglove.LineType", "type": "integer", "enum": [0, 1, 2] },
            "pose": pose_schema(),
            "thickness": number(),
            "scale_invariant": { "type": "boolean" },
            "points": points,
            "color": color_schema(),
            "colors": colors,
            "indices": indices,
        }),
    );
    let triangles = object(
        "foxglove.TriangleListPrimitive",
        json!({
            "pose": pose_schema(),
            "points": points,
            "color": color_schema(),
            "colors": colors,
            "indices": indices,
        }),
    );
    let unused = json!({ "type": "array" });
    let entity = object(
        "foxglove.SceneEntity",
        json!({
            "timestamp": time_schema("time"),
            "frame_id": { "type": "string" },
            "id": { "type": "string" },
            "lifetime": time_schema("duration"),
            "frame_locked": { "type": "boolean" },
            "metadata": array_of(object(
                "foxglove.KeyValuePair",
                json!({ "key": { "type": "string" }, "value": { "type": "string" } }),
            )),
            "arrows": unused,
            "cubes": unused,
            "spheres": unused,
            "cylinders": unused,
            "lines": array_of(line),
            "triangles": array_of(triangles),
            "texts": unused,
            "models": unused,
        }),
    );
    document(
        "foxglove.SceneUpdate",
        "An update to the entities displayed in a 3D scene",
        json!({
            "deletions": array_of(object(
                "foxglove.SceneEntityDeletion",
                json!({
                    "timestamp": time_schema("time"),
                    "type": { "type": "integer", "enum": [0, 1] },
                    "id": { "type": "string" },
                }),
            )),
            "entities": array_of(entity),
        }),
    )
}

#[cfg(test)]
mod tests {
    use super::*;
    use glam::{DVec3, Vec3};
    use planning::CandidatePath;

    fn base64_decode(text: &str) -> Vec<u8> {
        let value = |c: u8| match c {
            b'A'..=b'Z' => u32::from(c - b'A'),
            b'a'..=b'z' => u32::from(c - b'a') + 26,
            b'0'..=b'9' => u32::from(c - b'0') + 52,
            b'+' => 62,
            b'/' => 63,
            _ => panic!("not base64: {c}"),
        };
        assert_eq!(text.len() % 4, 0);
        let mut out = Vec::new();
        for quad in text.as_bytes().chunks(4) {
            let pad = quad.iter().filter(|&&c| c == b'=').count();
            let n = quad[..4 - pad]
                .iter()
                .enumerate()
                .fold(0u32, |n, (i, &c)| n | (value(c) << (18 - 6 * i)));
            out.extend_from_slice(&n.to_be_bytes()[1..4 - pad]);
        }
        out
    }

    #[test]
    fn base64_matches_rfc4648_vectors() {
        for (plain, encoded) in [
            ("", ""),
            ("f", "Zg=="),
            ("fo", "Zm8="),
            ("foo", "Zm9v"),
            ("foob", "Zm9vYg=="),
            ("fooba", "Zm9vYmE="),
            ("foobar", "Zm9vYmFy"),
        ] {
            assert_eq!(base64_encode(plain.as_bytes()), encoded);
            assert_eq!(base64_decode(encoded), plain.as_bytes());
        }
        let bytes: Vec<u8> = (0..=255).collect();
        assert_eq!(base64_decode(&base64_encode(&bytes)), bytes);
    }

    fn waypoint(x: f64, y: f64) -> Waypoint {
        Waypoint {
            position_m: DVec3::new(x, y, 1.5),
            yaw_rad: 0.0,
        }
    }

    #[test]
    fn records_a_run_foxglove_can_read() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("run.mcap");
        let options = McapOptions {
            pose_every_n: 2,
            scan_every_n: 1,
            point_stride: 3,
            include_world: true,
            debug_every_n_plans: 5,
        };
        let mut rec = McapRecorder::create(&path, options).unwrap();
        assert!(path.with_extension("mcap.part").exists());

        let mesh = SurfaceMesh {
            vertices: vec![
                [0.0, 0.0, 0.0],
                [1.0, 0.0, 0.0],
                [1.0, 1.0, 0.0],
                [0.0, 1.0, 0.0],
            ],
            triangles: vec![[0, 1, 2], [0, 2, 3]],
        };
        rec.world(&mesh).unwrap();
        for i in 0..3 {
            let pose = Pose::new(DVec3::new(f64::from(i), 0.0, 1.5), 0.5);
            rec.pose(0.01 * f64::from(i), &pose).unwrap();
        }
        let points: Vec<Vec3> = (0..10)
            .map(|i| Vec3::new(i as f32, -0.5 * i as f32, 0.25))
            .collect();
        for k in 0..2 {
            let scan = Scan {
                stamp_s: 0.1 * f64::from(k),
                pose: Pose::new(DVec3::new(1.0, 2.0, 1.5), 0.3),
                points_body: points.clone(),
                max_range_m: 100.0,
            };
            rec.scan(&scan).unwrap();
        }
        let plan = Plan {
            path: vec![waypoint(0.0, 0.0), waypoint(1.0, 0.0), waypoint(2.0, 0.5)],
            candidates: vec![
                CandidatePath {
                    waypoints: vec![waypoint(0.0, 0.0), waypoint(1.0, 1.0)],
                    gain: 1.0,
                    length_m: 1.4,
                },
                CandidatePath {
                    waypoints: vec![waypoint(0.0, 0.0), waypoint(1.0, -1.0)],
                    gain: 0.5,
                    length_m: 1.4,
                },
            ],
            ..Plan::default()
        };
        rec.plan(0.2, &plan).unwrap();
        rec.set_metadata("planner", "gbplanner");
        rec.set_metadata("seed", "7");
        assert!(!path.exists(), "the log appears only when finished");
        rec.finish().unwrap();
        rec.finish().unwrap(); // idempotent
        assert!(path.exists());
        assert!(!path.with_extension("mcap.part").exists());
        assert!(rec.pose(1.0, &Pose::default()).is_err());
        assert!(rec.plan(1.0, &plan).is_err());

        let bytes = std::fs::read(&path).unwrap();
        let mut by_topic: BTreeMap<String, Vec<mcap::Message>> = BTreeMap::new();
        for message in mcap::MessageStream::new(&bytes).unwrap() {
            let message = message.unwrap();
            let channel = &message.channel;
            assert_eq!(channel.message_encoding, "json");
            let schema = channel.schema.as_ref().unwrap();
            assert_eq!(schema.encoding, "jsonschema");
            let expected = match channel.topic.as_str() {
                TOPIC_POSE => "foxglove.PoseInFrame",
                TOPIC_POINTS => "foxglove.PointCloud",
                _ => "foxglove.SceneUpdate",
            };
            assert_eq!(schema.name, expected);
            let schema: Value = serde_json::from_slice(&schema.data).unwrap();
            assert_eq!(schema["title"], expected);
            by_topic
                .entry(channel.topic.clone())
                .or_default()
                .push(message);
        }
        let topics: Vec<&str> = by_topic.keys().map(String::as_str).collect();
        assert_eq!(topics, [TOPIC_POINTS, TOPIC_PLAN, TOPIC_POSE, TOPIC_WORLD]);
        let counts: Vec<usize> = by_topic.values().map(Vec::len).collect();
        // Poses 0 and 2 of 3 (every 2nd), both scans, one plan, one mesh.
        assert_eq!(counts, [2, 1, 2, 1]);

        let json = |m: &mcap::Message| -> Value { serde_json::from_slice(&m.data).unwrap() };

        let poses = &by_topic[TOPIC_POSE];
        assert_eq!(poses[1].log_time, 20_000_000);
        let pose = json(&poses[1]);
        assert_eq!(pose["frame_id"], "world");
        assert_eq!(pose["timestamp"], json!({ "sec": 0, "nsec": 20_000_000 }));
        assert_eq!(pose["pose"]["position"]["x"], 2.0);
        let q = &pose["pose"]["orientation"];
        let z = q["z"].as_f64().unwrap();
        let w = q["w"].as_f64().unwrap();
        assert!((2.0 * z.atan2(w) - 0.5).abs() < 1e-12);

        let scans = &by_topic[TOPIC_POINTS];
        assert_eq!(scans[1].log_time, 100_000_000);
        let cloud = json(&scans[1]);
        assert_eq!(cloud["frame_id"], "world");
        assert_eq!(cloud["point_stride"], 12);
        assert_eq!(
            cloud["pose"]["position"],
            json!({ "x": 1.0, "y": 2.0, "z": 1.5 })
        );
        assert_eq!(
            cloud["fields"],
            json!([
                { "name": "x", "offset": 0, "type": 7 },
                { "name": "y", "offset": 4, "type": 7 },
                { "name": "z", "offset": 8, "type": 7 },
            ])
        );
        let data = base64_decode(cloud["data"].as_str().unwrap());
        let decoded: Vec<Vec3> = data
            .chunks_exact(12)
            .map(|c| {
                let f = |i: usize| f32::from_le_bytes(c[i..i + 4].try_into().unwrap());
                Vec3::new(f(0), f(4), f(8))
            })
            .collect();
        let expected: Vec<Vec3> = points.iter().copied().step_by(3).collect();
        assert_eq!(decoded.len(), 4);
        assert_eq!(decoded, expected);

        let plan_update = json(&by_topic[TOPIC_PLAN][0]);
        let entity = &plan_update["entities"][0];
        assert_eq!(entity["frame_id"], "world");
        let lines = entity["lines"].as_array().unwrap();
        assert_eq!(lines.len(), 3);
        assert!(lines.iter().all(|l| l["type"] == 0));
        let chosen = &lines[2];
        assert_eq!(chosen["points"].as_array().unwrap().len(), 3);
        assert!(chosen["thickness"].as_f64() > lines[0]["thickness"].as_f64());

        let world = &by_topic[TOPIC_WORLD][0];
        assert_eq!(world.log_time, 0);
        let world = json(world);
        let triangles = world["entities"][0]["triangles"].as_array().unwrap();
        assert_eq!(triangles.len(), 1);
        assert_eq!(triangles[0]["points"].as_array().unwrap().len(), 4);
        assert_eq!(triangles[0]["indices"], json!([0, 1, 2, 0, 2, 3]));

        let summary = mcap::Summary::read(&bytes).unwrap().unwrap();
        let index = summary
            .metadata_indexes
            .iter()
            .find(|i| i.name == METADATA_NAME)
            .unwrap();
        let metadata = mcap::read::metadata(&bytes, index).unwrap();
        assert_eq!(metadata.metadata["planner"], "gbplanner");
        assert_eq!(metadata.metadata["seed"], "7");
    }

    #[test]
    fn planner_debug_views_are_logged_every_n_plans() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("debug.mcap");
        let options = McapOptions {
            debug_every_n_plans: 2,
            ..McapOptions::default()
        };
        let mut rec = McapRecorder::create(&path, options).unwrap();
        let view = DebugView {
            voxel_m: 0.2,
            occupied_voxels: vec![Vec3::new(1.0, 2.0, 3.0), Vec3::new(1.2, 2.0, 3.0)],
            graph_edges: vec![[Vec3::ZERO, Vec3::X]],
        };
        let mut logged = 0;
        for k in 0..5 {
            rec.plan(f64::from(k), &Plan::default()).unwrap();
            if rec.wants_debug() {
                rec.debug_view(f64::from(k), &view).unwrap();
                logged += 1;
            }
        }
        assert_eq!(logged, 3, "plans 1, 3, 5");
        rec.finish().unwrap();
        let bytes = std::fs::read(&path).unwrap();
        let mut counts = BTreeMap::<String, usize>::new();
        for m in mcap::MessageStream::new(&bytes).unwrap() {
            let m = m.unwrap();
            if m.channel.topic == TOPIC_GRAPH {
                let v: Value = serde_json::from_slice(&m.data).unwrap();
                assert_eq!(v["entities"][0]["lines"][0]["type"], 2);
                assert_eq!(
                    v["entities"][0]["lines"][0]["points"]
                        .as_array()
                        .unwrap()
                        .len(),
                    2
                );
            }
            *counts.entry(m.channel.topic.clone()).or_default() += 1;
        }
        assert_eq!(counts[TOPIC_MAP], 3);
        assert_eq!(counts[TOPIC_GRAPH], 3);
    }

    #[test]
    fn world_can_be_left_out_and_options_default() {
        let options: McapOptions = serde_json::from_str(r#"{ "include_world": false }"#).unwrap();
        assert_eq!(
            options,
            McapOptions {
                include_world: false,
                ..McapOptions::default()
            }
        );
        assert_eq!(McapOptions::default().pose_every_n, 10);
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("quiet.mcap");
        let mut rec = McapRecorder::create(&path, options).unwrap();
        rec.world(&SurfaceMesh::default()).unwrap();
        rec.finish().unwrap();
        let bytes = std::fs::read(&path).unwrap();
        let summary = mcap::Summary::read(&bytes).unwrap().unwrap();
        let mut topics: Vec<&str> = summary
            .channels
            .values()
            .map(|c| c.topic.as_str())
            .collect();
        topics.sort_unstable();
        assert_eq!(topics, [TOPIC_POINTS, TOPIC_PLAN, TOPIC_POSE]);
        assert_eq!(summary.stats.unwrap().message_count, 0);
    }

    #[test]
    fn create_error_names_the_path() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("missing").join("run.mcap");
        let err = McapRecorder::create(&path, McapOptions::default()).unwrap_err();
        assert!(err.to_string().contains("run.mcap"), "{err}");
    }
}
