//! Round trips through the MCAP file: what the recorder writes is what Foxglove will read,
//! decoded here with the same protobuf schemas.

use super::*;
use foxglove::messages::{line_primitive, packed_element_field};
use glam::{DVec3, Vec3};
use planning::{CandidatePath, Waypoint};
use prost::Message;

fn waypoint(x: f64, y: f64) -> Waypoint {
    Waypoint {
        position_m: DVec3::new(x, y, 1.5),
        yaw_rad: 0.0,
    }
}

/// Every message of the log, by topic, in log order.
fn messages_by_topic(bytes: &[u8]) -> BTreeMap<String, Vec<mcap::Message<'_>>> {
    let mut by_topic: BTreeMap<String, Vec<mcap::Message>> = BTreeMap::new();
    for message in mcap::MessageStream::new(bytes).unwrap() {
        let message = message.unwrap();
        by_topic
            .entry(message.channel.topic.clone())
            .or_default()
            .push(message);
    }
    by_topic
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
    let mut rec = FoxgloveRecorder::create(&path, options).unwrap();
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
            rays: None,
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
    let by_topic = messages_by_topic(&bytes);
    for messages in by_topic.values() {
        let channel = &messages[0].channel;
        assert_eq!(channel.message_encoding, "protobuf");
        let schema = channel.schema.as_ref().unwrap();
        assert_eq!(schema.encoding, "protobuf");
        let expected = match channel.topic.as_str() {
            TOPIC_POSE => "foxglove.PoseInFrame",
            TOPIC_POINTS => "foxglove.PointCloud",
            _ => "foxglove.SceneUpdate",
        };
        assert_eq!(schema.name, expected);
    }
    let topics: Vec<&str> = by_topic.keys().map(String::as_str).collect();
    assert_eq!(topics, [TOPIC_POINTS, TOPIC_PLAN, TOPIC_POSE, TOPIC_WORLD]);
    let counts: Vec<usize> = by_topic.values().map(Vec::len).collect();
    // Poses 0 and 2 of 3 (every 2nd), both scans, one plan, one mesh.
    assert_eq!(counts, [2, 1, 2, 1]);

    let poses = &by_topic[TOPIC_POSE];
    assert_eq!(poses[1].log_time, 20_000_000);
    let pose = PoseInFrame::decode(&poses[1].data[..]).unwrap();
    assert_eq!(pose.frame_id, "world");
    let stamp = pose.timestamp.unwrap();
    assert_eq!((stamp.sec(), stamp.nsec()), (0, 20_000_000));
    let fg = pose.pose.unwrap();
    assert_eq!(fg.position.unwrap().x, 2.0);
    let q = fg.orientation.unwrap();
    assert!((2.0 * q.z.atan2(q.w) - 0.5).abs() < 1e-12);

    let scans = &by_topic[TOPIC_POINTS];
    assert_eq!(scans[1].log_time, 100_000_000);
    let cloud = PointCloud::decode(&scans[1].data[..]).unwrap();
    assert_eq!(cloud.frame_id, "world");
    assert_eq!(cloud.point_stride, 12);
    let position = cloud.pose.unwrap().position.unwrap();
    assert_eq!((position.x, position.y, position.z), (1.0, 2.0, 1.5));
    let fields: Vec<(&str, u32, i32)> = cloud
        .fields
        .iter()
        .map(|f| (f.name.as_str(), f.offset, f.r#type))
        .collect();
    let f32_type = packed_element_field::NumericType::Float32 as i32;
    assert_eq!(
        fields,
        [("x", 0, f32_type), ("y", 4, f32_type), ("z", 8, f32_type)]
    );
    let decoded: Vec<Vec3> = cloud
        .data
        .chunks_exact(12)
        .map(|c| {
            let f = |i: usize| f32::from_le_bytes(c[i..i + 4].try_into().unwrap());
            Vec3::new(f(0), f(4), f(8))
        })
        .collect();
    let expected: Vec<Vec3> = points.iter().copied().step_by(3).collect();
    assert_eq!(decoded.len(), 4);
    assert_eq!(decoded, expected);

    let plan_update = SceneUpdate::decode(&by_topic[TOPIC_PLAN][0].data[..]).unwrap();
    let entity = &plan_update.entities[0];
    assert_eq!(entity.frame_id, "world");
    let lines = &entity.lines;
    assert_eq!(lines.len(), 3);
    let strip = line_primitive::Type::LineStrip as i32;
    assert!(lines.iter().all(|l| l.r#type == strip));
    let chosen = &lines[2];
    assert_eq!(chosen.points.len(), 3);
    assert!(chosen.thickness > lines[0].thickness);

    let world = &by_topic[TOPIC_WORLD][0];
    assert_eq!(world.log_time, 0);
    let world = SceneUpdate::decode(&world.data[..]).unwrap();
    let triangles = &world.entities[0].triangles;
    assert_eq!(triangles.len(), 1);
    assert_eq!(triangles[0].points.len(), 4);
    assert_eq!(triangles[0].indices, [0, 1, 2, 0, 2, 3]);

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
    let mut rec = FoxgloveRecorder::create(&path, options).unwrap();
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
    assert!(!rec.wants_debug(), "a finished log wants nothing");
    let bytes = std::fs::read(&path).unwrap();
    let by_topic = messages_by_topic(&bytes);
    for m in &by_topic[TOPIC_GRAPH] {
        let update = SceneUpdate::decode(&m.data[..]).unwrap();
        let line = &update.entities[0].lines[0];
        assert_eq!(line.r#type, line_primitive::Type::LineList as i32);
        assert_eq!(line.points.len(), 2);
    }
    let map = PointCloud::decode(&by_topic[TOPIC_MAP][0].data[..]).unwrap();
    assert_eq!(map.data.len(), 2 * 12);
    assert_eq!(by_topic[TOPIC_MAP].len(), 3);
    assert_eq!(by_topic[TOPIC_GRAPH].len(), 3);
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
    let mut rec = FoxgloveRecorder::create(&path, options).unwrap();
    rec.world(&SurfaceMesh::default()).unwrap();
    rec.pose(0.0, &Pose::default()).unwrap();
    rec.finish().unwrap();
    let bytes = std::fs::read(&path).unwrap();
    let topics: Vec<String> = messages_by_topic(&bytes).into_keys().collect();
    assert_eq!(topics, [TOPIC_POSE]);
}

#[test]
fn create_error_names_the_path() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("missing").join("run.mcap");
    let err = FoxgloveRecorder::create(&path, McapOptions::default()).unwrap_err();
    assert!(err.to_string().contains("run.mcap"), "{err}");
    let mut rec =
        FoxgloveRecorder::create(&dir.path().join("a.mcap"), McapOptions::default()).unwrap();
    let err = rec.record_to(&dir.path().join("b.mcap")).unwrap_err();
    assert!(err.to_string().contains("a.mcap"), "{err}");
}

#[test]
fn a_recorder_without_sinks_records_nothing_and_finishes() {
    let mut rec = FoxgloveRecorder::new(McapOptions::default());
    rec.world(&SurfaceMesh::default()).unwrap();
    rec.pose(0.0, &Pose::default()).unwrap();
    rec.plan(0.0, &Plan::default()).unwrap();
    assert_eq!(rec.path(), None);
    rec.finish().unwrap();
    assert!(rec.pose(0.1, &Pose::default()).is_err());
}

/// A Foxglove client (the WebSocket protocol, `foxglove.sdk.v1`) that subscribes to the world
/// mesh after it was logged, and gets it anyway.
#[cfg(feature = "live")]
#[test]
fn a_late_live_subscriber_gets_the_world_mesh() {
    use std::sync::mpsc;
    use std::time::{Duration, Instant};
    use tungstenite::client::IntoClientRequest;

    let mut rec = FoxgloveRecorder::new(McapOptions {
        pose_every_n: 1,
        ..McapOptions::default()
    });
    let options = LiveOptions {
        port: 0,
        speed: 0.0,
        ..LiveOptions::default()
    };
    let url = rec.serve_live(&options).unwrap();
    assert!(url.starts_with("ws://127.0.0.1:"), "{url}");
    let mesh = SurfaceMesh {
        vertices: vec![[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [1.0, 1.0, 0.0]],
        triangles: vec![[0, 1, 2]],
    };
    // Logged before anyone listens: a live client would miss it without the recorder's help.
    rec.world(&mesh).unwrap();

    let (tx, rx) = mpsc::channel();
    let client = std::thread::spawn(move || {
        let mut request = url.into_client_request().unwrap();
        request
            .headers_mut()
            .insert("sec-websocket-protocol", "foxglove.sdk.v1".parse().unwrap());
        let (mut socket, _) = tungstenite::connect(request).unwrap();
        let mut world_channel = None;
        loop {
            match socket.read().unwrap() {
                tungstenite::Message::Text(text) => {
                    let v: serde_json::Value = serde_json::from_str(&text).unwrap();
                    if v["op"] == "advertise" {
                        for c in v["channels"].as_array().unwrap() {
                            if c["topic"] == TOPIC_WORLD {
                                let id = c["id"].as_u64().unwrap();
                                world_channel = Some(id);
                                let subscribe = serde_json::json!({
                                    "op": "subscribe",
                                    "subscriptions": [{ "id": 7, "channelId": id }],
                                });
                                socket
                                    .send(tungstenite::Message::text(subscribe.to_string()))
                                    .unwrap();
                            }
                        }
                    }
                }
                tungstenite::Message::Binary(data) if data.first() == Some(&1) => {
                    let subscription = u32::from_le_bytes(data[1..5].try_into().unwrap());
                    let log_time = u64::from_le_bytes(data[5..13].try_into().unwrap());
                    assert!(world_channel.is_some());
                    tx.send((subscription, log_time, data[13..].to_vec()))
                        .unwrap();
                    return;
                }
                _ => {}
            }
        }
    });
    let deadline = Instant::now() + Duration::from_secs(20);
    let mut k = 0u32;
    let (subscription, log_time, payload) = loop {
        if let Ok(got) = rx.try_recv() {
            break got;
        }
        assert!(Instant::now() < deadline, "no mesh reached the client");
        rec.pose(0.01 * f64::from(k), &Pose::default()).unwrap();
        k += 1;
        std::thread::sleep(Duration::from_millis(10));
    };
    client.join().unwrap();
    assert_eq!((subscription, log_time), (7, 0));
    let update = SceneUpdate::decode(&payload[..]).unwrap();
    assert_eq!(update.entities[0].triangles[0].indices, [0, 1, 2]);
    rec.finish().unwrap();
}

#[cfg(feature = "live")]
#[test]
fn a_bad_live_speed_is_refused() {
    let mut rec = FoxgloveRecorder::new(McapOptions::default());
    let err = rec
        .serve_live(&LiveOptions {
            port: 0,
            speed: -1.0,
            ..LiveOptions::default()
        })
        .unwrap_err();
    assert!(err.to_string().contains("speed"), "{err}");
}
