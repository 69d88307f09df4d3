//! Map frontiers (our addition to gbplanner1): clusters of free voxels bordering unknown space
//! that the sensor has not passed near, and a robot-box path through mapped free space to view one.
//!
//! gbplanner1 only knows frontiers as local-graph vertices whose gain rays (20 m, +-5 deg) see
//! enough unknown voxels. The LiDAR maps 50 m of a straight drift, so the far leg beyond a
//! corner or the head of a ramp can lie outside every local box and every gain ray: the
//! planner then reports `done` with half the world unseen (square circuit seeds 3 and 5: done
//! at 0.52 coverage; mine seeds 2, 4, 5: done below the upper level). The map itself still
//! shows those places as free voxels with unknown face neighbours. This module
//!
//! 1. takes [`voxmap::VoxelMap::frontier_voxels`], drops the ones within
//!    `retire_radius_m` of any position the sensor has been (the level +-15 deg fan cannot
//!    see right above or below itself, so pockets there are unobservable from nearby, and
//!    anything the robot went near has had its chance);
//! 2. clusters the rest by 26-connectivity and keeps clusters of `min_cluster_voxels` or more;
//! 3. searches breadth-first over a lattice (`lattice_m`) anchored at the robot, a node being
//!    usable when the robot box is free there (face moves between two free boxes sweep only
//!    their union, so a face step needs no further check); a cluster is reachable when some
//!    node lies within `view_radius_m` of one of its voxels;
//! 4. picks the cluster maximising `voxels * exp(-penalty * lattice distance)` and returns the
//!    node path to its nearest viewing node, shortened greedily where the swept box is free.
//!
//! Retirement by the sensor's trail guarantees progress: the robot ends a frontier path within
//! `view_radius_m < retire_radius_m` of the cluster, which retires the voxels near it.

use std::collections::{HashMap, HashSet, VecDeque};

use glam::{IVec3, Vec3};
use serde::{Deserialize, Serialize};
use voxmap::{FACE_NEIGHBOURS, VoxelMap};

use crate::graph::PointIndex;

/// Parameters of the map-frontier search.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct FrontierConfig {
    /// Use map frontiers at all (false gives gbplanner1's behaviour: `done` as soon as the
    /// local graph and the global frontier vertices have no gain left).
    pub enabled: bool,
    /// Frontier voxels within this distance of any sensor position are retired [m]
    /// (3.0, gbplanner1's `kUpdateRadius` for planning positions).
    pub retire_radius_m: f32,
    /// Smallest cluster of live frontier voxels worth flying to (25 voxels = 1 m² of
    /// frontier surface at 0.2 m).
    pub min_cluster_voxels: usize,
    /// A lattice node views a cluster when one of its voxels is this close [m] (1.5; must be
    /// below `retire_radius_m`, so arriving retires what was viewed).
    pub view_radius_m: f32,
    /// Spacing of the search lattice [m] (0.4 = two voxels).
    pub lattice_m: f32,
    /// Most lattice nodes one search expands (bounds time and memory; 400k nodes cover
    /// about 25,600 m³ of free space at 0.4 m).
    pub max_nodes: usize,
    /// Clusters are ranked by `voxels * exp(-this * lattice distance)` [1/m] (0.02, as
    /// `global_distance_penalty_per_m`).
    pub distance_penalty_per_m: f64,
    /// Sensor positions closer than this to the last recorded one are not recorded [m].
    pub trail_step_m: f32,
}

impl Default for FrontierConfig {
    fn default() -> Self {
        FrontierConfig {
            enabled: true,
            retire_radius_m: 3.0,
            min_cluster_voxels: 25,
            view_radius_m: 1.5,
            lattice_m: 0.4,
            max_nodes: 400_000,
            distance_penalty_per_m: 0.02,
            trail_step_m: 0.5,
        }
    }
}

/// Where the sensor has been: positions at least `trail_step_m` apart.
#[derive(Debug, Clone)]
pub struct SensorTrail {
    index: PointIndex,
    last: Option<Vec3>,
    step_m: f32,
}

impl SensorTrail {
    /// An empty trail recording a position every `step_m` metres.
    pub fn new(step_m: f32, cell_m: f32) -> Self {
        SensorTrail {
            index: PointIndex::new(cell_m),
            last: None,
            step_m,
        }
    }

    /// Records the sensor at `p` unless it is within the step of the last recorded position.
    pub fn record(&mut self, p: Vec3) {
        if !p.is_finite() {
            return;
        }
        if self.last.is_none_or(|l| l.distance(p) >= self.step_m) {
            self.index.insert(p);
            self.last = Some(p);
        }
    }

    /// True if the sensor was within `radius_m` of `p`.
    pub fn near(&self, p: Vec3, radius_m: f32) -> bool {
        self.index.any_within(p, radius_m)
    }

    /// Recorded positions.
    pub fn len(&self) -> usize {
        self.index.len()
    }

    /// True before the first record.
    pub fn is_empty(&self) -> bool {
        self.index.is_empty()
    }
}

/// A path to view one frontier cluster.
#[derive(Debug, Clone, PartialEq)]
pub struct FrontierTarget {
    /// Waypoints from the robot to the viewing node [m].
    pub path: Vec<Vec3>,
    /// Live voxels in the chosen cluster.
    pub cluster_voxels: usize,
    /// Mean position of the cluster's voxels [m].
    pub cluster_center: Vec3,
    /// Lattice distance to the viewing node [m].
    pub lattice_distance_m: f64,
}

/// What one search found (diagnostics).
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
pub struct FrontierSearchStats {
    /// Frontier voxels in the map.
    pub frontier_voxels: usize,
    /// Those not retired by the sensor trail.
    pub live_voxels: usize,
    /// Clusters of at least `min_cluster_voxels` live voxels.
    pub clusters: usize,
    /// Of those, clusters some reachable node views.
    pub reachable_clusters: usize,
    /// Lattice nodes expanded.
    pub nodes: usize,
}

impl FrontierSearchStats {
    /// The counts by name, for the iteration's `Plan::stats`.
    pub fn stats(&self) -> [(&'static str, f64); 5] {
        let n = |c: usize| c as f64;
        [
            ("map_frontier_voxels", n(self.frontier_voxels)),
            ("map_frontier_live_voxels", n(self.live_voxels)),
            ("map_frontier_clusters", n(self.clusters)),
            ("map_frontier_reachable", n(self.reachable_clusters)),
            ("map_frontier_nodes", n(self.nodes)),
        ]
    }
}

/// Live frontier clusters of at least `min` voxels, each a sorted voxel list, in order of
/// their smallest voxel.
pub fn live_clusters(
    map: &VoxelMap,
    trail: &SensorTrail,
    c: &FrontierConfig,
    stats: &mut FrontierSearchStats,
) -> Vec<Vec<IVec3>> {
    let all = map.frontier_voxels();
    stats.frontier_voxels = all.len();
    let live: Vec<IVec3> = all
        .into_iter()
        .filter(|v| !trail.near(map.center_of(*v), c.retire_radius_m))
        .collect();
    stats.live_voxels = live.len();
    let mut unseen: HashSet<IVec3> = live.iter().copied().collect();
    let mut clusters = Vec::new();
    for seed in &live {
        if !unseen.remove(seed) {
            continue;
        }
        let mut cluster = vec![*seed];
        let mut queue = VecDeque::from([*seed]);
        while let Some(v) = queue.pop_front() {
            for dz in -1..=1 {
                for dy in -1..=1 {
                    for dx in -1..=1 {
                        let n = v + IVec3::new(dx, dy, dz);
                        if unseen.remove(&n) {
                            cluster.push(n);
                            queue.push_back(n);
                        }
                    }
                }
            }
        }
        if cluster.len() >= c.min_cluster_voxels {
            cluster.sort_unstable_by_key(|v| v.to_array());
            clusters.push(cluster);
        }
    }
    stats.clusters = clusters.len();
    clusters
}

/// The best of `clusters` ([`live_clusters`]) the robot box (`half`, [m]) can reach from
/// `start` through free mapped space, with the path to view it; `None` when none is reachable.
/// A start whose box is not free has no search (see [`crate::recovery`] for that pose).
/// The start node itself never counts as viewing (what it views the trail has retired).
pub fn best_target(
    map: &VoxelMap,
    clusters: &[Vec<IVec3>],
    start: Vec3,
    half: Vec3,
    c: &FrontierConfig,
    stats: &mut FrontierSearchStats,
) -> Option<FrontierTarget> {
    stats.nodes = 0;
    stats.reachable_clusters = 0;
    if clusters.is_empty() {
        return None;
    }
    // Cluster voxels by coarse cell for the "views" query.
    let cell = c.view_radius_m.max(map.voxel_m());
    let cell_of = |p: Vec3| (p / cell).floor().as_ivec3();
    let mut cells: HashMap<IVec3, Vec<(u32, Vec3)>> = HashMap::new();
    for (k, cluster) in clusters.iter().enumerate() {
        for v in cluster {
            let p = map.center_of(*v);
            cells.entry(cell_of(p)).or_default().push((k as u32, p));
        }
    }
    let r2 = c.view_radius_m * c.view_radius_m;
    // First (nearest) viewing node per cluster: (node, lattice steps).
    let mut viewer: Vec<Option<(IVec3, u32)>> = vec![None; clusters.len()];
    let mut open = clusters.len();
    let node_pos = |n: IVec3| start + n.as_vec3() * c.lattice_m;
    let mut parent: HashMap<IVec3, IVec3> = HashMap::new();
    let mut steps: HashMap<IVec3, u32> = HashMap::new();
    let mut usable: HashMap<IVec3, bool> = HashMap::new();
    let free = |n: IVec3, usable: &mut HashMap<IVec3, bool>| {
        *usable
            .entry(n)
            .or_insert_with(|| map.box_free(node_pos(n), half))
    };
    if !free(IVec3::ZERO, &mut usable) {
        return None;
    }
    let root = IVec3::ZERO;
    let mut queue = VecDeque::from([root]);
    steps.insert(root, 0);
    while let Some(n) = queue.pop_front() {
        stats.nodes += 1;
        let s = steps[&n];
        let p = node_pos(n);
        let pc = cell_of(p);
        for dz in -1..=1 {
            for dy in -1..=1 {
                for dx in -1..=1 {
                    let Some(list) = cells.get(&(pc + IVec3::new(dx, dy, dz))) else {
                        continue;
                    };
                    for (k, q) in list {
                        let slot = &mut viewer[*k as usize];
                        if s > 0 && slot.is_none() && q.distance_squared(p) <= r2 {
                            *slot = Some((n, s));
                            open -= 1;
                        }
                    }
                }
            }
        }
        if open == 0 || stats.nodes >= c.max_nodes {
            break;
        }
        for f in FACE_NEIGHBOURS {
            let m = n + f;
            if steps.contains_key(&m) || !free(m, &mut usable) {
                continue;
            }
            steps.insert(m, s + 1);
            parent.insert(m, n);
            queue.push_back(m);
        }
    }
    stats.reachable_clusters = viewer.iter().flatten().count();
    let (k, (node, s)) = viewer
        .iter()
        .enumerate()
        .filter_map(|(k, v)| v.map(|v| (k, v)))
        .max_by(|(ka, (_, sa)), (kb, (_, sb))| {
            let score = |k: usize, s: u32| {
                clusters[k].len() as f64
                    * (-c.distance_penalty_per_m * f64::from(s) * f64::from(c.lattice_m)).exp()
            };
            // Ties go to the lower cluster index (max_by keeps the last maximum).
            score(*ka, *sa).total_cmp(&score(*kb, *sb)).then(kb.cmp(ka))
        })?;
    let mut nodes = vec![node];
    let mut n = node;
    while let Some(p) = parent.get(&n) {
        nodes.push(*p);
        n = *p;
    }
    nodes.reverse();
    let points: Vec<Vec3> = nodes.iter().map(|n| node_pos(*n)).collect();
    let path = shortcut(&points, |a, b| map.segment_free(a, b, half));
    let cluster = &clusters[k];
    let center = cluster
        .iter()
        .map(|v| map.center_of(*v))
        .fold(Vec3::ZERO, |a, b| a + b)
        / cluster.len() as f32;
    Some(FrontierTarget {
        path,
        cluster_voxels: cluster.len(),
        cluster_center: center,
        lattice_distance_m: f64::from(s) * f64::from(c.lattice_m),
    })
}

/// Greedy shortcutting: from each kept point, jump to the farthest later point `free` joins
/// to it. The first and last points are kept; a single point stays as it is.
pub fn shortcut(points: &[Vec3], free: impl Fn(Vec3, Vec3) -> bool) -> Vec<Vec3> {
    let Some(&first) = points.first() else {
        return Vec::new();
    };
    let mut out = vec![first];
    let mut i = 0;
    while i + 1 < points.len() {
        let mut j = points.len() - 1;
        while j > i + 1 && !free(points[i], points[j]) {
            j -= 1;
        }
        out.push(points[j]);
        i = j;
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use voxmap::{MapConfig, VoxelState};

    /// An L-shaped corridor (x 0..20 at y 0..2, then y 0..20 at x 18..20), z 0..2, every
    /// voxel free except those whose centres lie in `unknown`.
    fn l_map(unknown: impl Fn(Vec3) -> bool) -> VoxelMap {
        let mut m = VoxelMap::new(MapConfig::default()).unwrap();
        for x in -1..=101 {
            for y in -1..=101 {
                for z in -1..=10 {
                    let v = IVec3::new(x, y, z);
                    let p = m.center_of(v);
                    let inside = (p.z > 0.0 && p.z < 2.0)
                        && ((p.x > 0.0 && p.x < 20.0 && p.y > 0.0 && p.y < 2.0)
                            || (p.x > 18.0 && p.x < 20.0 && p.y > 0.0 && p.y < 20.0));
                    let state = if !inside {
                        VoxelState::Occupied
                    } else if unknown(p) {
                        VoxelState::Unknown
                    } else {
                        VoxelState::Free
                    };
                    m.set_state_at(v, state);
                }
            }
        }
        m
    }

    /// The search from (2, 1, 1) with the smallest planning box.
    fn target(
        map: &VoxelMap,
        trail: &SensorTrail,
        c: &FrontierConfig,
        stats: &mut FrontierSearchStats,
    ) -> Option<FrontierTarget> {
        let clusters = live_clusters(map, trail, c, stats);
        best_target(
            map,
            &clusters,
            Vec3::new(2.0, 1.0, 1.0),
            Vec3::new(0.6, 0.6, 0.3),
            c,
            stats,
        )
    }

    #[test]
    fn the_unseen_far_leg_of_a_corner_is_a_reachable_target() {
        let map = l_map(|p| p.y > 10.0);
        let mut trail = SensorTrail::new(0.5, 3.0);
        for x in 1..6 {
            trail.record(Vec3::new(x as f32, 1.0, 1.0));
        }
        let c = FrontierConfig::default();
        let mut stats = FrontierSearchStats::default();
        let half = Vec3::new(0.6, 0.6, 0.3);
        let t = target(&map, &trail, &c, &mut stats).expect("a target");
        assert_eq!(stats.clusters, 1, "{stats:?}");
        // The frontier is the face y = 10 of the far leg.
        assert!((t.cluster_center.y - 9.9).abs() < 0.2, "{t:?}");
        let end = *t.path.last().unwrap();
        assert!(
            end.distance(Vec3::new(19.0, 9.9, 1.0)) < c.view_radius_m + 1.0,
            "{t:?}"
        );
        // Every leg of the path is free for the robot box.
        for w in t.path.windows(2) {
            assert!(map.segment_free(w[0], w[1], half), "{:?}", w);
        }
        // Shortcutting keeps the corner: a handful of waypoints, not hundreds of nodes.
        assert!(t.path.len() <= 6, "{:?}", t.path);
    }

    #[test]
    fn frontiers_near_the_trail_are_retired_and_small_ones_ignored() {
        // Unknown pocket right above the sensor's positions: retired by the trail.
        let map = l_map(|p| p.x < 4.0 && p.z > 1.6);
        let mut trail = SensorTrail::new(0.5, 3.0);
        trail.record(Vec3::new(2.0, 1.0, 1.0));
        let c = FrontierConfig::default();
        let mut stats = FrontierSearchStats::default();
        assert!(target(&map, &trail, &c, &mut stats).is_none());
        assert!(
            stats.frontier_voxels > 0 && stats.live_voxels == 0,
            "{stats:?}"
        );
        // A tiny pocket far from the trail is live, but not worth a flight.
        let tiny = l_map(|p| p.distance(Vec3::new(15.1, 1.1, 1.1)) < 0.15);
        let mut stats = FrontierSearchStats::default();
        assert!(target(&tiny, &trail, &c, &mut stats).is_none());
        assert!(stats.live_voxels > 0 && stats.clusters == 0, "{stats:?}");
    }

    #[test]
    fn a_frontier_behind_a_wall_is_unreachable() {
        // Two disjoint rooms: the unknown part lies in the second, closed off from the robot.
        let mut map = l_map(|p| p.y > 10.0);
        for x in 85..=101 {
            for y in 0..=10 {
                for z in 0..=10 {
                    map.set_state_at(IVec3::new(x, y, z), VoxelState::Occupied);
                }
            }
        }
        let trail = SensorTrail::new(0.5, 3.0);
        let c = FrontierConfig::default();
        let mut stats = FrontierSearchStats::default();
        assert!(target(&map, &trail, &c, &mut stats).is_none());
        assert_eq!(stats.reachable_clusters, 0);
        assert!(stats.clusters >= 1, "{stats:?}");
    }

    #[test]
    fn shortcut_keeps_ends_and_skips_free_stretches() {
        let pts: Vec<Vec3> = (0..10).map(|i| Vec3::new(i as f32, 0.0, 0.0)).collect();
        assert_eq!(shortcut(&pts, |_, _| true), vec![pts[0], pts[9]]);
        assert_eq!(shortcut(&pts, |_, _| false), pts);
        assert_eq!(shortcut(&pts[..1], |_, _| true), vec![pts[0]]);
        assert!(shortcut(&[], |_, _| true).is_empty());
    }
}
