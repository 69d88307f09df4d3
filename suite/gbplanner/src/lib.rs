//! The GBPlanner-style exploration expert: a local random graph (RRG) with volumetric gain and
//! direction-penalised path scoring, plus a global graph for repositioning to old frontiers.
//!
//! Faithful to the public gbplanner1 behaviour (`ntnu-arl/gbplanner_ros`, branch
//! `gbplanner1`, mine settings) rather than clever. One [`Planner::plan`] call is one
//! planning round:
//!
//! 1. snapshot the map around the local box (`voxmap::DenseGrid`, O(1) box checks; unknown
//!    and occupied both block). If the robot's own box is not free, its unknown voxels are set
//!    free in the map first (gbplanner's `augmentFreeBox`: a level LiDAR cannot see right above
//!    and below itself). If no box size is free even so, the round is a short straight move,
//!    yaw held, out of the occupied margin ([`recovery`], our addition);
//! 2. build the RRG from the robot position ([`rrg`]); if no vertex can be added, retry with
//!    the relaxed robot boxes. The sampling box is gbplanner1's local box around the robot,
//!    its z half extent grown with planar distance by `local_slope_deg` (our addition, so
//!    the graph can follow a ramp; see [`GbConfig::local_slope_deg`]);
//!    If no box gives a flyable path, the sensor's blind collar is cleared where the fan's
//!    edge rays show room ([`blind`], our replacement for gbplanner1's blind initial motion)
//!    and the boxes are tried again;
//! 3. compute every vertex's volumetric gain with the ray model ([`gain`]), in parallel;
//! 4. Dijkstra from the root and score every leaf path ([`scoring`]); pick the best. If it is
//!    "backward" (>= 120 deg off the exploring direction) rebuild with fresh samples
//!    (`backward_replans` times) and accept a backward path only when no rebuild offers a
//!    forward best;
//! 5. add new frontier leaves to the global graph, re-evaluate old frontiers, and count rounds
//!    without a local frontier; when the count reaches `global_trigger_rounds`, fly the global
//!    graph to the best remaining frontier ([`global`]). When none is left (or no local path
//!    exists), fly to the best reachable map frontier: a cluster of free voxels bordering
//!    unknown space that the sensor has not passed near ([`frontier`], our addition: gain
//!    rays alone lose the far leg of a corner and the head of a ramp). `done` holds only
//!    when no such frontier is reachable either;
//! 6. otherwise fly the best path, cut once it passes 7 m, headings along the path.
//!
//! `Plan::candidates` holds every scored leaf path: waypoints from the robot, `gain` = the path
//! score (discounted gain sum times the direction factor), `length_m` = its length.
//! The exploring direction starts at the robot's first heading (gbplanner starts at 0 rad,
//! which equals it when missions start facing +x) and follows planar motion of the scan poses
//! (moving average, alpha 0.3, every 0.75 m).

pub mod blind;
pub mod collision;
pub mod config;
pub mod frontier;
pub mod gain;
pub mod global;
pub mod graph;
pub mod recovery;
mod round;
pub mod rrg;
pub mod scoring;
pub mod synthetic;
pub mod timing;

use std::time::Instant;

use glam::{DVec3, IVec3, Vec3};
use planning::DebugView;
use planning::{Observation, Plan, PlanError, Planner, Scan, Waypoint, wrap_angle};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use voxmap::{VoxelMap, VoxelState};

pub use collision::{CollisionGrid, FreeSpace};
pub use config::{GbConfig, GbConfigError};
pub use frontier::{FrontierConfig, FrontierSearchStats, FrontierTarget, SensorTrail};
pub use gain::{GainModel, VolumetricGain};
pub use global::GlobalGraph;
pub use graph::{Graph, ShortestPaths};
pub use scoring::{ScoreParams, ScoredPath};
pub use timing::{IterationTiming, PlanKind};

/// Fewest vertices whose gains are computed on rayon's threads; fewer are computed on the
/// planner's own. A parallel call from outside the pool waits for a pool thread to take it up,
/// and in an episode the pool also runs the coverage and the map integration beside the
/// planner: the global graph's two to five frontiers (gb on the mine, seeds 1-4) took a median
/// 0.1 ms of `global_s` alone but 1.0 ms (p95 4.2 ms) with a second episode beside it, for
/// about 50 us of gain each.
#[cfg(feature = "parallel")]
const PARALLEL_MIN_VERTICES: usize = 8;

/// The gains of `positions`, in order: on rayon's threads when there are enough of them
/// (with the `parallel` feature), else here. The values are the same either way.
fn gains_in_order<F>(positions: &[Vec3], eval: F) -> Vec<VolumetricGain>
where
    F: Fn(&Vec3) -> VolumetricGain + Sync + Send,
{
    #[cfg(feature = "parallel")]
    if positions.len() >= PARALLEL_MIN_VERTICES {
        use rayon::prelude::*;
        return positions.par_iter().map(eval).collect();
    }
    positions.iter().map(eval).collect()
}

/// One evaluated local graph.
struct LocalRound {
    graph: Graph,
    gains: Vec<VolumetricGain>,
    paths: Vec<ScoredPath>,
    best: Option<usize>,
}

/// The GBPlanner-style expert.
#[derive(Debug, Clone)]
pub struct GbPlanner {
    config: GbConfig,
    seed: u64,
    map: VoxelMap,
    model: GainModel,
    global: GlobalGraph,
    trail: SensorTrail,
    iteration: u64,
    exploring_rad: Option<f64>,
    direction_anchor: Option<DVec3>,
    no_frontier_rounds: u32,
    last_end: Option<u32>,
    timing: IterationTiming,
    last_kind: Option<PlanKind>,
    last_graph: Option<Graph>,
}

impl GbPlanner {
    /// A planner with a checked configuration; `seed` drives all sampling.
    pub fn new(config: GbConfig, seed: u64) -> Result<Self, GbConfigError> {
        config.validate()?;
        let map = VoxelMap::new(config.map.clone())?;
        Ok(GbPlanner {
            model: GainModel::new(&config),
            global: GlobalGraph::new(config.neighbour_radius_m),
            trail: Self::new_trail(&config),
            map,
            config,
            seed,
            iteration: 0,
            exploring_rad: None,
            direction_anchor: None,
            no_frontier_rounds: 0,
            last_end: None,
            timing: IterationTiming::default(),
            last_kind: None,
            last_graph: None,
        })
    }

    fn new_trail(c: &GbConfig) -> SensorTrail {
        SensorTrail::new(
            c.frontiers.trail_step_m,
            c.frontiers.retire_radius_m.max(0.5),
        )
    }

    /// Where the sensor has been (retires nearby map frontiers).
    pub fn sensor_trail(&self) -> &SensorTrail {
        &self.trail
    }

    /// The configuration.
    pub fn config(&self) -> &GbConfig {
        &self.config
    }

    /// The occupancy map built from the scans.
    pub fn map(&self) -> &VoxelMap {
        &self.map
    }

    /// The global graph.
    pub fn global_graph(&self) -> &GlobalGraph {
        &self.global
    }

    /// The exploring direction [rad], once known.
    pub fn exploring_direction_rad(&self) -> Option<f64> {
        self.exploring_rad
    }

    /// Timing of the last planning round.
    pub fn last_timing(&self) -> IterationTiming {
        self.timing
    }

    /// What the last round returned.
    pub fn last_kind(&self) -> Option<PlanKind> {
        self.last_kind
    }

    /// Adds one scan to the map (also what [`Planner::observe`] does), on two threads where
    /// there are (the same map either way: [`VoxelMap::integrate_parallel`]).
    pub fn integrate(&mut self, scan: &Scan) {
        let origin = scan.pose.position_m.as_vec3();
        let points: Vec<Vec3> = scan
            .points_body
            .iter()
            .map(|p| scan.pose.world_from_body(p.as_dvec3()).as_vec3())
            .collect();
        self.map.integrate_parallel(origin, &points);
        self.trail.record(origin);
        self.update_direction(scan.pose.position_m, scan.pose.yaw_rad);
    }

    /// The exploring direction's moving average over planar motion.
    fn update_direction(&mut self, p: DVec3, yaw_rad: f64) {
        let dir = *self.exploring_rad.get_or_insert(yaw_rad);
        let Some(anchor) = self.direction_anchor else {
            self.direction_anchor = Some(p);
            return;
        };
        let d = (p - anchor).truncate();
        if d.length() >= self.config.exploring_direction_step_m {
            let heading = d.y.atan2(d.x);
            let a = self.config.exploring_direction_alpha;
            self.exploring_rad = Some(wrap_angle(dir + (1.0 - a) * wrap_angle(heading - dir)));
            self.direction_anchor = Some(p);
        }
    }

    /// The sampling RNG of graph build `build` of this round: stream
    /// `iteration * BUILDS_PER_ROUND + build`, one stream per build and no two builds of the
    /// mission sharing one, because the config check bounds the builds of a round
    /// ([`config::BUILDS_PER_ROUND`]).
    fn rng(&self, build: u64) -> ChaCha8Rng {
        debug_assert!(build < config::BUILDS_PER_ROUND);
        let mut rng = ChaCha8Rng::seed_from_u64(self.seed);
        rng.set_stream(
            self.iteration
                .wrapping_mul(config::BUILDS_PER_ROUND)
                .wrapping_add(build),
        );
        rng
    }

    fn half(size: [f32; 3]) -> Vec3 {
        Vec3::from_array(size) * 0.5
    }

    /// gbplanner's `augmentFreeBox`: unknown voxels inside the robot box become free.
    fn clear_robot_box(&mut self, root: Vec3, half: Vec3) {
        if self.map.box_free(root, half) {
            return;
        }
        let lo = self.map.voxel_of(root - half);
        let hi = self.map.voxel_of(root + half);
        for z in lo.z..=hi.z {
            for y in lo.y..=hi.y {
                for x in lo.x..=hi.x {
                    let v = IVec3::new(x, y, z);
                    if self.map.state_at(v) == VoxelState::Unknown {
                        self.map.set_state_at(v, VoxelState::Free);
                    }
                }
            }
        }
    }

    /// Builds and evaluates one local graph with robot box `half`.
    fn local_round(
        &self,
        space: &voxmap::DenseGrid,
        root: Vec3,
        half: Vec3,
        build: u64,
        exploring: f64,
        t: &mut IterationTiming,
    ) -> LocalRound {
        let c = &self.config;
        let t0 = Instant::now();
        let mut rng = self.rng(build);
        let (graph, stats) = rrg::build_rrg(space, root, half, c, &mut rng);
        t.graph_build_s += t0.elapsed().as_secs_f64();
        t.sampling_loops += stats.loops;
        t.sample_checks += stats.sample_checks;
        t.edge_checks += stats.edge_checks;
        t.graph_builds += 1;
        if graph.len() <= 1 {
            return LocalRound {
                graph,
                gains: Vec::new(),
                paths: Vec::new(),
                best: None,
            };
        }

        // Gain: a second snapshot covering every vertex's rays inside the gain bound.
        let t0 = Instant::now();
        let (bmin, bmax) = self.gain_bound(root);
        let range = c.gain_range_m;
        let reach_z = c
            .gain_elevations_deg
            .iter()
            .map(|e| e.to_radians().sin().abs())
            .fold(0.0f32, f32::max)
            * range;
        let (mut lo, mut hi) = (Vec3::splat(f32::INFINITY), Vec3::splat(f32::NEG_INFINITY));
        for p in graph.positions() {
            lo = lo.min(*p);
            hi = hi.max(*p);
        }
        let reach = Vec3::new(range, range, reach_z) + Vec3::splat(c.map.voxel_m);
        // Rays only: no summed-area table (half the snapshot time of a round, measured).
        let gain_grid = self
            .map
            .ray_grid((lo - reach).max(bmin), (hi + reach).min(bmax));
        t.snapshot_s += t0.elapsed().as_secs_f64();
        let t0 = Instant::now();
        let model = &self.model;
        let eval = |p: &Vec3| model.evaluate(&gain_grid, *p, Some((bmin, bmax)));
        let gains = gains_in_order(graph.positions(), eval);
        t.gain_s += t0.elapsed().as_secs_f64();

        let t0 = Instant::now();
        let sp = graph.shortest_paths(0);
        let weights: Vec<f64> = gains.iter().map(|g| g.gain).collect();
        let frontier: Vec<bool> = gains.iter().map(|g| g.is_frontier).collect();
        let params = ScoreParams {
            length_penalty_per_m: c.path_length_penalty_per_m,
            direction_penalty: c.path_direction_penalty,
            dtw_step_m: f64::from(c.dtw_step_m),
        };
        let paths = scoring::evaluate_leaves(&graph, &sp, &weights, &frontier, exploring, &params);
        let best = scoring::best(&paths);
        t.scoring_s += t0.elapsed().as_secs_f64();
        LocalRound {
            graph,
            gains,
            paths,
            best,
        }
    }

    /// The region whose voxels count for gain: sampling region (local box, z grown by the
    /// slope wedge) + extension around `root`.
    fn gain_bound(&self, root: Vec3) -> (Vec3, Vec3) {
        let e = Vec3::from_array(self.config.sampling_half_extents_m())
            + Vec3::from_array(self.config.gain_bound_extension_m);
        (root - e, root + e)
    }

    fn is_backward(&self, path: &ScoredPath, exploring: f64) -> bool {
        scoring::is_backward(
            path.direction_rad,
            exploring,
            self.config.backward_threshold_deg.to_radians(),
        )
    }

    /// Frontier leaves of the local graph into the global graph (gbplanner's `addFrontiers`,
    /// with a distance rule standing in for its shortest-path clustering).
    fn add_frontiers(&mut self, round: &LocalRound, root_global: u32) {
        let c = &self.config;
        let mut leaves: Vec<&ScoredPath> = round
            .paths
            .iter()
            .filter(|p| {
                p.vertices
                    .last()
                    .is_some_and(|v| self.model.has_gain(&round.gains[*v as usize]))
            })
            .collect();
        leaves.sort_by(|a, b| {
            let ga = round.gains[a.vertices[a.vertices.len() - 1] as usize].gain;
            let gb = round.gains[b.vertices[b.vertices.len() - 1] as usize].gain;
            gb.total_cmp(&ga)
        });
        let mut mapped: Vec<Option<u32>> = vec![None; round.graph.len()];
        mapped[0] = Some(root_global);
        let cluster = 2.0 * c.neighbour_radius_m;
        for path in leaves {
            let leaf = path.vertices[path.vertices.len() - 1];
            let p = round.graph.position(leaf);
            let near_frontier = self
                .global
                .frontiers()
                .iter()
                .any(|f| self.global.graph().position(*f).distance(p) < cluster);
            if near_frontier
                || self.global.vertex_near(p, c.frontier_vertex_range_m)
                || self.global.visited_near(p, c.frontier_history_radius_m)
            {
                continue;
            }
            let mut prev = root_global;
            for &v in &path.vertices[1..] {
                let g = match mapped[v as usize] {
                    Some(g) => g,
                    None => {
                        let vg = round.gains[v as usize];
                        let is_leaf = v == leaf;
                        let g = self.global.add(
                            round.graph.position(v),
                            is_leaf,
                            if is_leaf { vg.gain } else { 0.0 },
                        );
                        mapped[v as usize] = Some(g);
                        g
                    }
                };
                self.global.connect(prev, g);
                prev = g;
            }
        }
    }

    /// Re-evaluates old global frontiers on the sparse map; drops the exhausted ones.
    fn recheck_frontiers(&mut self, skip_from: usize) {
        let frontiers: Vec<u32> = self
            .global
            .frontiers()
            .into_iter()
            .filter(|v| (*v as usize) < skip_from)
            .collect();
        let model = &self.model;
        let map = &self.map;
        let positions: Vec<Vec3> = frontiers
            .iter()
            .map(|v| self.global.graph().position(*v))
            .collect();
        let eval = |p: &Vec3| model.evaluate(map, *p, None);
        let gains = gains_in_order(&positions, eval);
        for (v, g) in frontiers.into_iter().zip(gains) {
            self.global.set_frontier(v, model.has_gain(&g), g.gain);
        }
    }

    /// Waypoints along `points` from the robot: the first keeps the robot's heading, each
    /// later one faces along the segment that reaches it (`yaw_tangent_correction`).
    fn waypoints(points: &[Vec3], yaw_now: f64) -> Vec<Waypoint> {
        points
            .iter()
            .enumerate()
            .map(|(i, p)| {
                let yaw = if i == 0 {
                    yaw_now
                } else {
                    let d = *p - points[i - 1];
                    f64::from(d.y).atan2(f64::from(d.x))
                };
                Waypoint {
                    position_m: p.as_dvec3(),
                    yaw_rad: yaw,
                }
            })
            .collect()
    }

    /// The best reachable map frontier ([`frontier`]), trying the planning boxes in order;
    /// `None` when disabled or when none is reachable with any box.
    fn map_frontier_target(
        &self,
        root: Vec3,
        levels: &[[f32; 3]],
        t: &mut IterationTiming,
    ) -> Option<FrontierTarget> {
        let fc = &self.config.frontiers;
        if !fc.enabled {
            return None;
        }
        let t0 = Instant::now();
        let mut found = None;
        let mut stats = FrontierSearchStats::default();
        let clusters = frontier::live_clusters(&self.map, &self.trail, fc, &mut stats);
        for size in levels {
            if clusters.is_empty() {
                break;
            }
            let target = frontier::best_target(
                &self.map,
                &clusters,
                root,
                Self::half(*size),
                fc,
                &mut stats,
            );
            let length_m: f32 = target.as_ref().map_or(0.0, |target| {
                target.path.windows(2).map(|w| w[0].distance(w[1])).sum()
            });
            if target.is_some() && f64::from(length_m) > self.config.path_length_min_m {
                found = target;
                break;
            }
        }
        t.map_frontier = Some(stats);
        t.map_frontier_s = t0.elapsed().as_secs_f64();
        found
    }

    /// Adds `points` to the global graph as a chain from vertex `from` (a path about to be
    /// flown, checked free when planned); returns the chain's last vertex.
    fn chain_into_global(&mut self, from: u32, points: &[Vec3]) -> u32 {
        let mut prev = from;
        for p in points {
            let g = self.global.add(*p, false, 0.0);
            self.global.connect(prev, g);
            prev = g;
        }
        prev
    }

    /// The stuck root ([`recovery`]): with no box size free where the robot is, the round is
    /// a straight move, yaw held, out of the occupied margin. The move is not box-free at its
    /// start, so it joins no global edge: the next root links to the graph by its own checks.
    fn stuck_root(
        &mut self,
        root: Vec3,
        yaw_rad: f64,
        halves: &[Vec3],
        mut t: IterationTiming,
        t_start: Instant,
    ) -> Option<Plan> {
        let reach_m = self.config.root_recovery_m;
        if reach_m <= 0.0 || halves.iter().any(|h| self.map.box_free(root, *h)) {
            return None;
        }
        let (target, level) =
            recovery::recovery_target(&self.map, root, halves, reach_m, self.map.voxel_m())?;
        t.recovery_m = f64::from(target.distance(root));
        t.recovery_box_level = level;
        self.last_end = None;
        let path = [root, target]
            .iter()
            .map(|p| Waypoint {
                position_m: p.as_dvec3(),
                yaw_rad,
            })
            .collect();
        self.finish(t, t_start, PlanKind::Recovery);
        Some(Plan {
            path,
            stats: self.timing.stats(),
            ..Plan::default()
        })
    }

    fn finish(&mut self, t: IterationTiming, t_start: Instant, kind: PlanKind) {
        let mut t = t;
        t.total_s = t_start.elapsed().as_secs_f64();
        t.map_blocks = self.map.block_count();
        t.global_vertices = self.global.len();
        t.global_frontiers = self.global.frontiers().len();
        self.timing = t;
        self.last_kind = Some(kind);
    }
}

impl Planner for GbPlanner {
    fn plan(&mut self, obs: &Observation<'_>) -> Result<Plan, PlanError> {
        self.plan_round(obs)
    }

    fn observe(&mut self, scan: &Scan) {
        self.integrate(scan);
    }

    fn reset(&mut self) {
        self.map.clear();
        self.global = GlobalGraph::new(self.config.neighbour_radius_m);
        self.trail = Self::new_trail(&self.config);
        self.iteration = 0;
        self.exploring_rad = None;
        self.direction_anchor = None;
        self.no_frontier_rounds = 0;
        self.last_end = None;
        self.timing = IterationTiming::default();
        self.last_kind = None;
        self.last_graph = None;
    }

    fn debug_view(&self) -> Option<DebugView> {
        let v = self.map.voxel_m();
        let graph_edges = self
            .last_graph
            .iter()
            .flat_map(|g| {
                (0..g.len() as u32).flat_map(move |a| {
                    g.neighbours(a)
                        .iter()
                        .filter(move |(b, _)| *b > a)
                        .map(move |(b, _)| [g.position(a), g.position(*b)])
                })
            })
            .collect();
        Some(DebugView {
            voxel_m: v,
            occupied_voxels: self
                .map
                .occupied_voxels()
                .into_iter()
                .map(|c| (c.as_vec3() + 0.5) * v)
                .collect(),
            graph_edges,
        })
    }

    fn name(&self) -> &str {
        "gb"
    }
}

#[cfg(test)]
mod tests;
