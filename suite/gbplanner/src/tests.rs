//! Planner-level tests on hand-made voxel maps and analytic tube worlds.
//! The mini missions fly each plan by teleporting along it and scanning every metre.

use super::*;
use crate::synthetic::TubeWorld;
use std::sync::Arc;
use voxmap::MapConfig;

fn obs<'a>(pose: planning::Pose, scans: &'a [Arc<Scan>]) -> Observation<'a> {
    Observation {
        time_s: 0.0,
        pose,
        velocity_m_s: DVec3::ZERO,
        scans,
    }
}

/// Flies a plan: scans every metre along it, returns the final pose.
fn fly(p: &mut GbPlanner, world: &TubeWorld, plan: &Plan, az: usize) -> planning::Pose {
    // A path of one waypoint leaves the robot where it is (its first waypoint).
    let mut last = plan
        .path
        .first()
        .map(|w| planning::Pose::new(w.position_m, w.yaw_rad))
        .unwrap_or_default();
    for w in plan.path.windows(2) {
        let (a, b) = (w[0].position_m, w[1].position_m);
        let n = (a.distance(b).ceil() as usize).max(1);
        for i in 1..=n {
            let pose = planning::Pose::new(a.lerp(b, i as f64 / n as f64), w[1].yaw_rad);
            p.observe(&world.sweep(pose, az, 0.0));
            last = pose;
        }
    }
    last
}

#[test]
fn bad_configurations_are_rejected_at_construction() {
    let cases: Vec<(GbConfig, &str)> = vec![
        (
            GbConfig {
                local_half_extents_m: [15.0, -1.0, 1.0],
                ..GbConfig::default()
            },
            "local_half_extents_m",
        ),
        (
            GbConfig {
                local_slope_deg: -5.0,
                ..GbConfig::default()
            },
            "local_slope_deg",
        ),
        (
            GbConfig {
                gain_azimuth_rays: 0,
                ..GbConfig::default()
            },
            "gain_azimuth_rays",
        ),
        (
            GbConfig {
                robot_size_m: [1.1, 1.1, 2.0],
                ..GbConfig::default()
            },
            "robot_size_m",
        ),
        (
            GbConfig {
                gain_elevations_deg: vec![],
                ..GbConfig::default()
            },
            "gain_elevations_deg",
        ),
        (
            GbConfig {
                edge_length_max_m: 0.1,
                ..GbConfig::default()
            },
            "edge_length_max_m",
        ),
        (
            GbConfig {
                path_length_penalty_per_m: f64::NAN,
                ..GbConfig::default()
            },
            "path_length_penalty_per_m",
        ),
        (
            GbConfig {
                map: MapConfig {
                    voxel_m: 0.0,
                    ..MapConfig::default()
                },
                ..GbConfig::default()
            },
            "voxel_m",
        ),
        (
            GbConfig {
                frontiers: FrontierConfig {
                    view_radius_m: 3.5,
                    ..FrontierConfig::default()
                },
                ..GbConfig::default()
            },
            "frontiers.view_radius_m",
        ),
        (
            GbConfig {
                frontiers: FrontierConfig {
                    lattice_m: 0.8,
                    ..FrontierConfig::default()
                },
                ..GbConfig::default()
            },
            "frontiers.lattice_m",
        ),
        (
            GbConfig {
                frontiers: FrontierConfig {
                    trail_step_m: 1.6,
                    ..FrontierConfig::default()
                },
                ..GbConfig::default()
            },
            "frontiers.trail_step_m",
        ),
        (
            GbConfig {
                backward_replans: 58,
                ..GbConfig::default()
            },
            "backward_replans",
        ),
        (
            GbConfig {
                root_recovery_m: 2.0,
                ..GbConfig::default()
            },
            "root_recovery_m",
        ),
        (
            GbConfig {
                frontiers: FrontierConfig {
                    max_nodes: 0,
                    ..FrontierConfig::default()
                },
                ..GbConfig::default()
            },
            "frontiers.min_cluster_voxels",
        ),
        (
            GbConfig {
                blind_collar_radius_m: -1.0,
                ..GbConfig::default()
            },
            "blind_collar_radius_m",
        ),
    ];
    for (config, field) in cases {
        let err = GbPlanner::new(config, 0).unwrap_err().to_string();
        assert!(err.contains(field), "{err} should name {field}");
    }
    assert!(GbPlanner::new(GbConfig::default(), 0).is_ok());
    let yaml_like: GbConfig = serde_json::from_str(r#"{"gain_range_m": 10.0}"#).unwrap();
    assert_eq!(yaml_like.gain_range_m, 10.0);
    assert!(serde_json::from_str::<GbConfig>(r#"{"gain_rang_m": 10.0}"#).is_err());
}

/// A map where voxels (0..10, 0, 0) are free and (10, 0, 0) is occupied.
fn corridor_map() -> VoxelMap {
    let mut m = VoxelMap::new(MapConfig::default()).unwrap();
    for x in 0..10 {
        m.set_state_at(IVec3::new(x, 0, 0), VoxelState::Free);
    }
    m.set_state_at(IVec3::new(10, 0, 0), VoxelState::Occupied);
    m
}

#[test]
fn a_gain_ray_counts_the_voxels_it_crosses() {
    use crate::gain::RayCounter;
    let m = corridor_map();
    let d = m.dense(Vec3::splat(-5.0), Vec3::splat(5.0));
    let o = Vec3::splat(0.1);
    for counter in [&d as &dyn RayCounter, &m as &dyn RayCounter] {
        let t = counter.count_ray(o, Vec3::X, 20.0, None);
        assert_eq!((t.free, t.unknown, t.hit_occupied), (10, 0, true));
        // Bounded at x < 1.0: voxels 0..=4 only.
        let t = counter.count_ray(
            o,
            Vec3::X,
            20.0,
            Some((Vec3::splat(-1.0), Vec3::splat(0.99))),
        );
        assert_eq!((t.free, t.unknown, t.hit_occupied), (5, 0, false));
    }
    // A four-ray model: the +x ray sees 10 free voxels and the wall; the others 1 free
    // (their own start voxel) and unknown up to the 1 m range (voxels 1..=5 of 0.2 m).
    let c = GbConfig {
        gain_azimuth_rays: 4,
        gain_elevations_deg: vec![0.0],
        gain_range_m: 1.0,
        ..GbConfig::default()
    };
    let g = GainModel::new(&c).evaluate(&m, o, None);
    let plus_x = m.ray_counts(o, Vec3::X, 1.0, Some((o - Vec3::ONE, o + Vec3::ONE)));
    let minus_y = m.ray_counts(o, -Vec3::Y, 1.0, Some((o - Vec3::ONE, o + Vec3::ONE)));
    assert_eq!(
        plus_x.free, 6,
        "range 1 m from 0.1 ends in voxel 5 ([1.0, 1.2)): voxels 0..=5"
    );
    assert_eq!(
        g.free,
        plus_x.free + 3 * minus_y.free,
        "three sideways rays and the +x ray"
    );
    assert_eq!(g.unknown, 3 * minus_y.unknown);
    assert!(minus_y.unknown >= 4);
    assert!((g.gain - (f64::from(g.unknown) * 50.0 + f64::from(g.free) * 2.0)).abs() < 1e-9);
}

/// Gains come in the positions' order, here and on rayon's threads alike: a few positions
/// (computed here) and many (in parallel, with the feature), each equal to its own evaluation.
#[test]
fn gains_come_in_the_order_of_their_vertices() {
    let m = corridor_map();
    let model = GainModel::new(&GbConfig::default());
    let eval = |p: &Vec3| model.evaluate(&m, *p, None);
    for n in [3, 40] {
        let positions: Vec<Vec3> = (0..n)
            .map(|i| Vec3::new(0.1 + 0.05 * i as f32, 0.1, 0.1 - 0.02 * i as f32))
            .collect();
        let gains = gains_in_order(&positions, eval);
        let one_by_one: Vec<VolumetricGain> = positions.iter().map(eval).collect();
        assert_eq!(gains, one_by_one, "{n} positions");
        // The corridor is seen differently along it: the order is tested, not one value.
        assert!(gains.windows(2).any(|w| w[0] != w[1]), "{n} positions");
    }
}

#[test]
fn edges_through_occupied_or_unknown_voxels_are_rejected() {
    let mut m = VoxelMap::new(MapConfig::default()).unwrap();
    // A free slab 6 x 3 x 1 m ...
    for z in 0..5 {
        for y in 0..15 {
            for x in 0..30 {
                m.set_state_at(IVec3::new(x, y, z), VoxelState::Free);
            }
        }
    }
    let h = Vec3::splat(0.15);
    let a = Vec3::new(0.5, 1.5, 0.5);
    let b = Vec3::new(5.5, 1.5, 0.5);
    let d = m.dense(Vec3::splat(-1.0), Vec3::new(7.0, 4.0, 2.0));
    assert!(FreeSpace::segment_free(&d, a, b, h));
    // ... with one occupied voxel on the line blocks it ...
    m.set_state_at(IVec3::new(15, 7, 2), VoxelState::Occupied);
    let d = m.dense(Vec3::splat(-1.0), Vec3::new(7.0, 4.0, 2.0));
    assert!(!FreeSpace::segment_free(&d, a, b, h));
    // ... and so does one unknown voxel.
    m.set_state_at(IVec3::new(15, 7, 2), VoxelState::Unknown);
    let d = m.dense(Vec3::splat(-1.0), Vec3::new(7.0, 4.0, 2.0));
    assert!(!FreeSpace::segment_free(&d, a, b, h));
    // A parallel line clear of it passes.
    let off = Vec3::new(0.0, 1.0, 0.0);
    assert!(FreeSpace::segment_free(&d, a + off, b + off, h));
}

fn straight_tube() -> TubeWorld {
    TubeWorld {
        segments: vec![(Vec3::ZERO, Vec3::new(80.0, 0.0, 0.0))],
        radius_m: 2.5,
    }
}

fn start(p: &mut GbPlanner, world: &TubeWorld, pose: planning::Pose) -> Vec<Arc<Scan>> {
    let scan = Arc::new(world.sweep(pose, 600, 0.0));
    p.observe(&scan);
    vec![scan]
}

#[test]
fn first_plan_heads_into_the_unknown_along_the_tube() {
    let world = straight_tube();
    let pose = planning::Pose::new(DVec3::new(4.0, 0.0, 0.0), 0.0);
    let mut p = GbPlanner::new(GbConfig::default(), 11).unwrap();
    let scans = start(&mut p, &world, pose);
    let plan = p.plan(&obs(pose, &scans)).unwrap();
    assert!(!plan.done);
    assert!(plan.path.len() >= 2);
    assert_eq!(plan.path[0].position_m, pose.position_m);
    let end = plan.path.last().unwrap().position_m;
    assert!(end.x > pose.position_m.x + 3.0, "went to {end:?}");
    assert!(plan.length_m() <= 7.0 + 5.0 + 1e-3);
    for w in &plan.path {
        let r = (w.position_m.y.powi(2) + w.position_m.z.powi(2)).sqrt();
        assert!(r < 2.5 - 0.4, "waypoint {w:?} too close to the wall");
    }
    assert!(!plan.candidates.is_empty());
    assert!(
        plan.candidates
            .iter()
            .all(|c| c.gain >= 0.0 && c.length_m > 0.0)
    );
    let t = p.last_timing();
    assert!(t.graph_vertices > 10 && t.graph_edges >= t.graph_vertices - 1);
    assert!(t.total_s >= t.gain_s && t.map_blocks > 0);
    assert_eq!(p.last_kind(), Some(PlanKind::LocalForward));
}

#[test]
fn the_same_seed_gives_the_same_plan() {
    let world = straight_tube();
    let pose = planning::Pose::new(DVec3::new(4.0, 0.0, 0.0), 0.0);
    let run = |seed| {
        let mut p = GbPlanner::new(GbConfig::default(), seed).unwrap();
        let scans = start(&mut p, &world, pose);
        let plan = p.plan(&obs(pose, &scans)).unwrap();
        (plan.path, plan.candidates) // stats hold wall-clock timings
    };
    let a = run(5);
    assert_eq!(a, run(5));
    assert_ne!(a.1, run(6).1);
}

#[test]
fn exploring_direction_follows_planar_motion() {
    let mut p = GbPlanner::new(GbConfig::default(), 0).unwrap();
    p.update_direction(DVec3::ZERO, 0.0);
    p.update_direction(DVec3::new(0.0, 0.5, 3.0), 0.0); // < 0.75 m planar: no update
    assert_eq!(p.exploring_direction_rad(), Some(0.0));
    p.update_direction(DVec3::new(0.0, 1.0, 0.0), 0.0);
    let expect = 0.7 * std::f64::consts::FRAC_PI_2;
    assert!((p.exploring_direction_rad().unwrap() - expect).abs() < 1e-12);
}

#[test]
fn a_closed_tunnel_is_explored_and_reported_done() {
    // A 14 m dead-end tunnel: the planner must run out of frontiers and say so.
    let world = TubeWorld {
        segments: vec![(Vec3::ZERO, Vec3::new(14.0, 0.0, 0.0))],
        radius_m: 2.0,
    };
    let mut pose = planning::Pose::new(DVec3::new(2.0, 0.0, 0.0), 0.0);
    let mut p = GbPlanner::new(GbConfig::default(), 3).unwrap();
    let mut scans = start(&mut p, &world, pose);
    let mut done = false;
    for _ in 0..40 {
        let plan = p.plan(&obs(pose, &scans)).unwrap();
        if plan.done {
            done = true;
            break;
        }
        pose = fly(&mut p, &world, &plan, 600);
        assert!(
            world.sdf(pose.position_m.as_vec3()) < -0.5,
            "left the tunnel at {pose:?}"
        );
        scans = vec![Arc::new(world.sweep(pose, 600, 0.0))];
    }
    assert!(
        done,
        "never reported done; last timing {:?}",
        p.last_timing()
    );
    assert!(p.global_graph().frontiers().is_empty());
}

#[test]
fn hidden_branches_are_both_explored_and_the_mission_finishes() {
    // A main tunnel that bends left twice at its end (a U back over the start), and a side
    // branch at x = 15 that bends right: neither hidden part can be seen from the other, so
    // after finishing one the planner must come back for the other (locally or through the
    // global graph), then report done.
    let world = TubeWorld {
        segments: vec![
            (Vec3::ZERO, Vec3::new(30.0, 0.0, 0.0)),
            (Vec3::new(30.0, 0.0, 0.0), Vec3::new(30.0, 15.0, 0.0)),
            (Vec3::new(30.0, 15.0, 0.0), Vec3::new(10.0, 15.0, 0.0)),
            (Vec3::new(15.0, 0.0, 0.0), Vec3::new(15.0, -15.0, 0.0)),
            (Vec3::new(15.0, -15.0, 0.0), Vec3::new(35.0, -15.0, 0.0)),
        ],
        radius_m: 2.5,
    };
    let mut pose = planning::Pose::new(DVec3::new(2.0, 0.0, 0.0), 0.0);
    let mut p = GbPlanner::new(GbConfig::default(), 9).unwrap();
    let mut scans = start(&mut p, &world, pose);
    let (mut up, mut down, mut globals, mut done) = (false, false, 0, false);
    for _ in 0..150 {
        let plan = p.plan(&obs(pose, &scans)).unwrap();
        if plan.done {
            done = true;
            break;
        }
        globals += usize::from(p.last_kind() == Some(PlanKind::Global));
        pose = fly(&mut p, &world, &plan, 600);
        assert!(
            world.sdf(pose.position_m.as_vec3()) < -0.5,
            "left the tunnel at {pose:?}"
        );
        up |= pose.position_m.y > 10.0;
        down |= pose.position_m.y < -10.0 && pose.position_m.x > 20.0;
        scans = vec![Arc::new(world.sweep(pose, 600, 0.0))];
    }
    assert!(
        up && down,
        "went up the bend: {up}, round the branch: {down}"
    );
    assert!(
        done,
        "not done; {globals} global plans, {:?}",
        p.last_timing()
    );
    // With this seed the side branch is done first and the U is reached by repositioning.
    assert!(globals >= 1, "no global repositioning");
}

#[test]
fn a_long_straight_tunnel_is_not_done_before_its_far_end() {
    // 80 m of straight tube seen end to end by the 100 m LiDAR: the 20 m gain rays of the
    // local graph rarely reach the 10 % frontier fraction, but the far end still has gain.
    // The planner must keep flying (or reposition) until it gets there, not report done.
    let world = TubeWorld {
        segments: vec![(Vec3::ZERO, Vec3::new(80.0, 0.0, 0.0))],
        radius_m: 2.0,
    };
    let mut pose = planning::Pose::new(DVec3::new(4.0, 0.0, 0.0), 0.0);
    let mut p = GbPlanner::new(GbConfig::default(), 4).unwrap();
    let mut scans = start(&mut p, &world, pose);
    let mut max_x = pose.position_m.x;
    for _ in 0..80 {
        let plan = p.plan(&obs(pose, &scans)).unwrap();
        if plan.done {
            break;
        }
        pose = fly(&mut p, &world, &plan, 600);
        max_x = max_x.max(pose.position_m.x);
        scans = vec![Arc::new(world.sweep(pose, 600, 0.0))];
    }
    assert!(
        max_x > 65.0,
        "reached x = {max_x:.1} only; last {:?}",
        p.last_timing()
    );
}

#[test]
fn gain_fraction_must_not_exceed_the_frontier_fraction() {
    let c = GbConfig {
        gain_unknown_fraction: 0.2,
        ..GbConfig::default()
    };
    let err = GbPlanner::new(c, 0).unwrap_err().to_string();
    assert!(err.contains("gain_unknown_fraction"), "{err}");
}

/// A level drift along +x with a ramp branching off at x = 20, 60 deg to its left, rising
/// 5 m over 28 m (10 deg), and at the ramp's head an upper drift turning 90 deg further left:
/// the ramp is only seen from near its foot and the upper drift only from the ramp's head,
/// as in the mine world (junction j4, incline, u1).
fn ramp_world() -> (TubeWorld, Vec3, Vec3) {
    let foot = Vec3::new(20.0, 0.0, 0.0);
    let a = 60f32.to_radians();
    let head = foot + Vec3::new(28.0 * a.cos(), 28.0 * a.sin(), 5.0);
    let b = 150f32.to_radians();
    let drift = Vec3::new(b.cos(), b.sin(), 0.0);
    let world = TubeWorld {
        segments: vec![
            (Vec3::ZERO, Vec3::new(32.0, 0.0, 0.0)),
            (foot, head),
            (head, head + drift * 20.0),
        ],
        radius_m: 2.2,
    };
    (world, head, drift)
}

/// Flies the ramp world's mission from the level drift's dead end; returns how far along
/// the upper drift (from the ramp's head) the robot got, and whether the planner reported
/// done.
fn ramp_mission(config: GbConfig, seed: u64) -> (f64, bool) {
    let (world, head, drift) = ramp_world();
    let mut pose = planning::Pose::new(DVec3::new(3.0, 0.0, 0.0), 0.0);
    let mut p = GbPlanner::new(config, seed).unwrap();
    let mut scans = start(&mut p, &world, pose);
    let mut along: f64 = 0.0;
    for _ in 0..80 {
        let plan = p.plan(&obs(pose, &scans)).unwrap();
        if plan.done {
            return (along, true);
        }
        pose = fly(&mut p, &world, &plan, 600);
        assert!(
            world.sdf(pose.position_m.as_vec3()) < -0.5,
            "left the tunnel at {pose:?}"
        );
        let q = pose.position_m.as_vec3();
        if q.z > 3.5 {
            along = along.max(f64::from((q - head).dot(drift)));
        }
        scans = vec![Arc::new(world.sweep(pose, 600, 0.0))];
    }
    (along, false)
}

#[test]
fn a_ramp_is_climbed_to_the_hidden_drift_at_its_head() {
    // With gbplanner1's level +-1 m box the graph cannot follow the ramp far enough for its
    // +-5 deg gain rays to see past the ramp floor: the planner reports done below.
    // (Map frontiers off: they would send it up the ramp anyway; this checks the wedge.)
    let level = GbConfig {
        local_slope_deg: 0.0,
        frontiers: FrontierConfig {
            enabled: false,
            ..FrontierConfig::default()
        },
        ..GbConfig::default()
    };
    // (This reproduces the mine world's 0.85 coverage before `local_slope_deg`.)
    let (along, done) = ramp_mission(level, 5);
    assert!(
        along < 1.0 && done,
        "level box: {along:.1} m into the upper drift, done = {done}"
    );
    // The default wedge follows the ramp; the drift at its head is found and flown into
    // (from 5 m in, the LiDAR sees its dead end), then the mission finishes.
    let (along, done) = ramp_mission(GbConfig::default(), 5);
    assert!(along > 5.0, "only {along:.1} m into the upper drift");
    assert!(done, "the mission did not finish");
}

#[test]
fn samples_stay_inside_the_slope_wedge() {
    let (world, _, _) = ramp_world();
    let c = GbConfig::default();
    let mut p = GbPlanner::new(c.clone(), 2).unwrap();
    // On the ramp, 2 m above its foot.
    let a = 60f64.to_radians();
    let pose = planning::Pose::new(DVec3::new(20.0 + 11.2 * a.cos(), 11.2 * a.sin(), 2.0), a);
    let scans = start(&mut p, &world, pose);
    let _ = p.plan(&obs(pose, &scans)).unwrap();
    let g = p.last_graph.as_ref().unwrap();
    let root = pose.position_m.as_vec3();
    let rise = c.slope_rise_per_m();
    let mut above_level_box = 0;
    for q in g.positions() {
        let d = (q - root).truncate().length();
        let dz = (q.z - root.z).abs();
        assert!(
            dz <= c.local_half_extents_m[2] + rise * d + 1e-4,
            "{q} outside the wedge"
        );
        above_level_box += usize::from(q.z - root.z > c.local_half_extents_m[2]);
    }
    // Up the ramp the graph leaves the level +-1 m slab.
    assert!(above_level_box > 0, "no vertex above the level box");
}

/// Three legs of the square circuit as tubes: 40 m along +x (start in its middle), 40 m
/// along +y, 40 m back along -x. From the first corner the LiDAR maps the whole second leg
/// (50 m map rays), so the third leg lies beyond every local box and every 20 m gain ray.
fn corner_world() -> TubeWorld {
    TubeWorld {
        segments: vec![
            (Vec3::ZERO, Vec3::new(40.0, 0.0, 0.0)),
            (Vec3::new(40.0, 0.0, 0.0), Vec3::new(40.0, 40.0, 0.0)),
            (Vec3::new(40.0, 40.0, 0.0), Vec3::new(0.0, 40.0, 0.0)),
        ],
        radius_m: 2.0,
    }
}

/// Flies a mission in `world` from `pose` until done, an error or `rounds` plans; returns the
/// farthest `reach(position)` and how it ended (`Some(true)` done, `Some(false)` error).
fn mission(
    world: &TubeWorld,
    config: GbConfig,
    seed: u64,
    mut pose: planning::Pose,
    rounds: usize,
    reach: impl Fn(Vec3) -> f32,
) -> (f32, Option<bool>) {
    let mut p = GbPlanner::new(config, seed).unwrap();
    let mut scans = start(&mut p, world, pose);
    let mut best = reach(pose.position_m.as_vec3());
    for _ in 0..rounds {
        let plan = match p.plan(&obs(pose, &scans)) {
            Ok(plan) => plan,
            Err(_) => return (best, Some(false)),
        };
        if plan.done {
            return (best, Some(true));
        }
        pose = fly(&mut p, world, &plan, 600);
        assert!(
            world.sdf(pose.position_m.as_vec3()) < -0.5,
            "left the tunnel at {pose:?}"
        );
        best = best.max(reach(pose.position_m.as_vec3()));
        scans = vec![Arc::new(world.sweep(pose, 600, 0.0))];
    }
    (best, None)
}

#[test]
fn the_far_leg_of_a_corner_beyond_the_gain_rays_is_explored() {
    // gbplanner1's frontiers alone report done without entering the third leg (the square
    // circuit's "done at 0.52 coverage" on seeds 3 and 5); map frontiers send the robot round
    // the second corner and along the leg. Seeds 2 and 5 reproduce the failure here.
    for seed in [2, 5] {
        let (gain_only, fixed) = corner_missions(seed);
        assert!(
            gain_only.0 < 1.0 && gain_only.1 == Some(true),
            "seed {seed}: gain-only went {:.1} m into the third leg ({:?})",
            gain_only.0,
            gain_only.1
        );
        assert!(
            fixed.0 > 30.0,
            "seed {seed}: only {:.1} m into the third leg",
            fixed.0
        );
        assert_eq!(fixed.1, Some(true), "seed {seed}: did not finish");
    }
}

#[test]
fn the_far_leg_of_a_corner_is_explored_with_seed_3() {
    // With seed 3 the vehicle stops 27 m up the second leg with its box in the occupied
    // margin of the wall: no local graph has a root there, and without `root_recovery_m` the
    // frontier search has no start either, so `done` fires 0 m into the third leg.
    let (_, fixed) = corner_missions(3);
    assert!(fixed.0 > 30.0, "only {:.1} m into the third leg", fixed.0);
    assert_eq!(fixed.1, Some(true), "did not finish");
    let no_recovery = GbConfig {
        root_recovery_m: 0.0,
        ..GbConfig::default()
    };
    let pose = planning::Pose::new(DVec3::new(20.0, 0.0, 0.0), 0.0);
    let into_third = |q: Vec3| if q.y > 35.0 { 40.0 - q.x } else { 0.0 };
    let (reach, end) = mission(&corner_world(), no_recovery, 3, pose, 80, into_third);
    assert!(
        reach < 1.0 && end == Some(true),
        "without recovery: {reach:.1} m into the third leg, {end:?}"
    );
}

/// The corner world's mission from the middle of the first leg, gain-only frontiers and
/// default: (farthest distance into the third leg [m], how it ended) for each.
#[allow(clippy::type_complexity)]
fn corner_missions(seed: u64) -> ((f32, Option<bool>), (f32, Option<bool>)) {
    let world = corner_world();
    let pose = planning::Pose::new(DVec3::new(20.0, 0.0, 0.0), 0.0);
    let into_third = |q: Vec3| if q.y > 35.0 { 40.0 - q.x } else { 0.0 };
    let gain_only = GbConfig {
        frontiers: FrontierConfig {
            enabled: false,
            ..FrontierConfig::default()
        },
        ..GbConfig::default()
    };
    (
        mission(&world, gain_only, seed, pose, 60, into_third),
        mission(&world, GbConfig::default(), seed, pose, 80, into_third),
    )
}

#[test]
fn a_start_where_no_box_can_leave_the_root_plans_through_the_blind_collar() {
    // 0.1 m above a tube's axis with seed 1 every edge out of the cleared robot box sweeps the
    // unknown slivers above and below the +-15 deg fan: without the collar the first plan fails
    // (the square circuit's seed 1, three training worlds); with it the plan leaves the start.
    let world = TubeWorld {
        segments: vec![(Vec3::ZERO, Vec3::new(40.0, 0.0, 0.0))],
        radius_m: 2.0,
    };
    let pose = planning::Pose::new(DVec3::new(10.0, 0.0, 0.1), 0.0);
    let first = |collar_m: f32| {
        let mut p = GbPlanner::new(
            GbConfig {
                blind_collar_radius_m: collar_m,
                ..GbConfig::default()
            },
            1,
        )
        .unwrap();
        let scans = start(&mut p, &world, pose);
        let plan = p.plan(&obs(pose, &scans));
        (plan, p.last_timing().collar_cleared_voxels)
    };
    let (plan, cleared) = first(0.0);
    assert!(plan.is_err(), "the failure no longer reproduces: {plan:?}");
    assert_eq!(cleared, 0);
    let (plan, cleared) = first(1.7);
    let plan = plan.expect("a first plan through the collar");
    assert!(cleared > 0);
    assert!(plan.length_m() > 0.3, "{plan:?}");
    for w in &plan.path {
        assert!(
            world.sdf(w.position_m.as_vec3()) < -0.6,
            "waypoint {w:?} near the wall"
        );
    }
}
