//! Our episode's data as the Foxglove SDK's typed messages (`foxglove::messages`): poses, LiDAR
//! clouds, planned paths, the planner's graph and the world mesh. No I/O here.

use foxglove::messages::{
    Color, KeyValuePair, LinePrimitive, PackedElementField, Point3, PointCloud, Pose as FgPose,
    PoseInFrame, Quaternion, SceneEntity, SceneUpdate, Timestamp, TriangleListPrimitive, Vector3,
    line_primitive, packed_element_field,
};
use glam::Vec3;
use scenario::SurfaceMesh;

use planning::{DebugView, Plan, Pose, Waypoint};

use crate::WORLD_FRAME;

const fn rgba(r: f64, g: f64, b: f64, a: f64) -> Color {
    Color { r, g, b, a }
}
/// Colour of the chosen path.
const PATH_COLOR: Color = rgba(0.1, 0.9, 0.2, 1.0);
/// Colour of the candidate paths.
const CANDIDATE_COLOR: Color = rgba(0.6, 0.6, 0.7, 0.5);
/// Colour of the world mesh.
const MESH_COLOR: Color = rgba(0.7, 0.7, 0.75, 0.6);
/// Colour of the planner's graph edges.
const GRAPH_COLOR: Color = rgba(0.3, 0.5, 1.0, 0.6);
/// Line width of the chosen path [m].
pub(crate) const PATH_THICKNESS_M: f64 = 0.08;
/// Line width of candidate paths and graph edges [m].
pub(crate) const CANDIDATE_THICKNESS_M: f64 = 0.02;
/// Bytes per point of our clouds: x, y, z as little-endian f32.
pub(crate) const POINT_STRIDE_BYTES: u32 = 12;

/// Mission time [s] to nanoseconds (negative or non-finite times give 0).
pub(crate) fn nanos(time_s: f64) -> u64 {
    if time_s.is_finite() && time_s > 0.0 {
        // `as` saturates: beyond u64::MAX ns (584 years) is clamped.
        (time_s * 1e9).round() as u64
    } else {
        0
    }
}

/// A Foxglove timestamp `ns` nanoseconds after the mission start.
pub(crate) fn timestamp(ns: u64) -> Timestamp {
    let sec = u32::try_from(ns / 1_000_000_000).unwrap_or(u32::MAX);
    // Always < 1e9.
    Timestamp::new(sec, (ns % 1_000_000_000) as u32)
}

/// A planar pose (position and yaw about +z) as a Foxglove pose.
pub(crate) fn fg_pose(pose: &Pose) -> FgPose {
    let (s, c) = (0.5 * pose.yaw_rad).sin_cos();
    FgPose {
        position: Some(Vector3 {
            x: pose.position_m.x,
            y: pose.position_m.y,
            z: pose.position_m.z,
        }),
        orientation: Some(Quaternion {
            x: 0.0,
            y: 0.0,
            z: s,
            w: c,
        }),
    }
}

fn identity() -> Option<FgPose> {
    Some(fg_pose(&Pose::default()))
}

fn key_value(key: &str, value: impl std::fmt::Display) -> KeyValuePair {
    KeyValuePair {
        key: key.to_string(),
        value: value.to_string(),
    }
}

fn point(p: Vec3) -> Point3 {
    Point3 {
        x: f64::from(p.x),
        y: f64::from(p.y),
        z: f64::from(p.z),
    }
}

fn entity(time_ns: u64, id: &str) -> SceneEntity {
    SceneEntity {
        timestamp: Some(timestamp(time_ns)),
        frame_id: WORLD_FRAME.to_string(),
        id: id.to_string(),
        ..SceneEntity::default()
    }
}

fn update(entity: SceneEntity) -> SceneUpdate {
    SceneUpdate {
        deletions: Vec::new(),
        entities: vec![entity],
    }
}

/// The robot's pose in the world frame.
pub(crate) fn pose_in_frame(time_ns: u64, pose: &Pose) -> PoseInFrame {
    PoseInFrame {
        timestamp: Some(timestamp(time_ns)),
        frame_id: WORLD_FRAME.to_string(),
        pose: Some(fg_pose(pose)),
    }
}

/// A cloud of packed little-endian f32 x, y, z points expressed in `pose`'s frame.
pub(crate) fn cloud<'a>(
    time_ns: u64,
    pose: FgPose,
    points: impl Iterator<Item = &'a Vec3>,
) -> PointCloud {
    let mut bytes = Vec::new();
    for p in points {
        for v in [p.x, p.y, p.z] {
            bytes.extend_from_slice(&v.to_le_bytes());
        }
    }
    let field = |name: &str, offset: u32| PackedElementField {
        name: name.to_string(),
        offset,
        r#type: packed_element_field::NumericType::Float32 as i32,
    };
    PointCloud {
        timestamp: Some(timestamp(time_ns)),
        frame_id: WORLD_FRAME.to_string(),
        pose: Some(pose),
        point_stride: POINT_STRIDE_BYTES,
        fields: vec![field("x", 0), field("y", 4), field("z", 8)],
        data: bytes.into(),
    }
}

fn strip(waypoints: &[Waypoint], thickness: f64, color: Color) -> LinePrimitive {
    LinePrimitive {
        r#type: line_primitive::Type::LineStrip as i32,
        pose: identity(),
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
        color: Some(color),
        colors: Vec::new(),
        indices: Vec::new(),
    }
}

/// The plan as line strips: the candidates thin and grey, then the chosen path on top.
pub(crate) fn plan_scene(time_ns: u64, plan: &Plan) -> SceneUpdate {
    let mut e = entity(time_ns, "plan");
    e.metadata = vec![
        key_value("done", plan.done),
        key_value("length_m", plan.length_m()),
        key_value("candidates", plan.candidates.len()),
    ];
    e.lines = plan
        .candidates
        .iter()
        .map(|c| (&c.waypoints, CANDIDATE_THICKNESS_M, CANDIDATE_COLOR))
        .chain(std::iter::once((&plan.path, PATH_THICKNESS_M, PATH_COLOR)))
        .filter(|(waypoints, _, _)| waypoints.len() >= 2)
        .map(|(waypoints, thickness, color)| strip(waypoints, thickness, color))
        .collect();
    update(e)
}

/// The world's surface as one triangle list, at time 0.
pub(crate) fn mesh_scene(mesh: &SurfaceMesh) -> SceneUpdate {
    let mut e = entity(0, "world_mesh");
    e.metadata = vec![
        key_value("vertices", mesh.vertices.len()),
        key_value("triangles", mesh.triangles.len()),
    ];
    e.triangles = vec![TriangleListPrimitive {
        pose: identity(),
        points: mesh
            .vertices
            .iter()
            .map(|&[x, y, z]| point(Vec3::new(x, y, z)))
            .collect(),
        color: Some(MESH_COLOR),
        colors: Vec::new(),
        indices: mesh.triangles.iter().flatten().copied().collect(),
    }];
    update(e)
}

/// The planner's occupied voxel centres as a world-frame cloud.
pub(crate) fn map_cloud(time_ns: u64, view: &DebugView) -> PointCloud {
    cloud(
        time_ns,
        fg_pose(&Pose::default()),
        view.occupied_voxels.iter(),
    )
}

/// The planner's graph as one line list.
pub(crate) fn graph_scene(time_ns: u64, view: &DebugView) -> SceneUpdate {
    let mut e = entity(time_ns, "graph");
    e.metadata = vec![
        key_value("edges", view.graph_edges.len()),
        key_value("occupied_voxels", view.occupied_voxels.len()),
        key_value("voxel_m", view.voxel_m),
    ];
    e.lines = vec![LinePrimitive {
        r#type: line_primitive::Type::LineList as i32,
        pose: identity(),
        thickness: CANDIDATE_THICKNESS_M,
        scale_invariant: false,
        points: view
            .graph_edges
            .iter()
            .flat_map(|e| [point(e[0]), point(e[1])])
            .collect(),
        color: Some(GRAPH_COLOR),
        colors: Vec::new(),
        indices: Vec::new(),
    }];
    update(e)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn times_split_into_seconds_and_nanoseconds() {
        assert_eq!(nanos(-1.0), 0);
        assert_eq!(nanos(f64::NAN), 0);
        assert_eq!(nanos(1.25), 1_250_000_000);
        let t = timestamp(3_000_000_007);
        assert_eq!((t.sec(), t.nsec()), (3, 7));
    }

    #[test]
    fn yaw_becomes_a_rotation_about_z() {
        let p = fg_pose(&Pose::new(glam::DVec3::new(1.0, 2.0, 3.0), 0.5));
        let q = p.orientation.unwrap_or_default();
        assert_eq!((q.x, q.y), (0.0, 0.0));
        assert!((2.0 * q.z.atan2(q.w) - 0.5).abs() < 1e-12);
        assert_eq!(p.position.map(|v| v.y), Some(2.0));
    }
}
