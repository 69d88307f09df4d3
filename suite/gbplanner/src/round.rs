//! One planning round of the expert, in the numbered steps of the crate docs: the root and its
//! snapshot, the local graph, the frontier bookkeeping, and the choice of what to fly.

use std::time::Instant;

use glam::Vec3;
use planning::{CandidatePath, Observation, Plan, PlanError, Waypoint};

use crate::{GbPlanner, IterationTiming, LocalRound, PlanKind, blind, scoring};

/// The planning boxes of a round as half extents, in the order they are tried.
struct Boxes {
    levels: Vec<[f32; 3]>,
    halves: Vec<Vec3>,
    first: Vec3,
    min: Vec3,
    max: Vec3,
}

impl Boxes {
    fn new(levels: Vec<[f32; 3]>) -> Self {
        let halves: Vec<Vec3> = levels.iter().map(|b| GbPlanner::half(*b)).collect();
        let first = halves[0];
        Boxes {
            min: halves.iter().copied().fold(first, Vec3::min),
            max: halves.iter().copied().fold(first, Vec3::max),
            first,
            levels,
            halves,
        }
    }
}

/// What a round decided, before it is packed into a [`Plan`].
enum Outcome {
    /// Fly these waypoints.
    Fly(Vec<Waypoint>, PlanKind),
    /// Exploration complete.
    Done,
    /// Nothing to fly.
    Failed(PlanError),
}

impl GbPlanner {
    /// One [`planning::Planner::plan`] call.
    pub(crate) fn plan_round(&mut self, obs: &Observation<'_>) -> Result<Plan, PlanError> {
        let t_start = Instant::now();
        let mut t = IterationTiming::default();
        self.iteration += 1;
        let root = obs.pose.position_m.as_vec3();
        let yaw_rad = obs.pose.yaw_rad;
        let exploring = *self.exploring_rad.get_or_insert(yaw_rad);
        let boxes = Boxes::new(self.config.box_levels_m());

        // 1. Snapshot (after clearing the robot's own box, as gbplanner's reset()); a stuck
        // root moves out of the wall margin instead of planning.
        let t0 = Instant::now();
        self.clear_robot_box(root, boxes.first);
        if let Some(plan) = self.stuck_root(root, yaw_rad, &boxes.halves, t, t_start) {
            return Ok(plan);
        }
        let mut space = self.snapshot(root, boxes.max);
        t.snapshot_s += t0.elapsed().as_secs_f64();
        let root_global = self.join_root(root, &space, boxes.min, &mut t);

        // 2-4. The local graph.
        let (round, backward) = self.local_graph(obs, root, &mut space, &boxes, exploring, &mut t);

        // 5. Frontier bookkeeping, then the global trigger.
        self.bookkeeping(round.as_ref(), root_global, &mut t);
        let candidates = Self::candidates(round.as_ref(), yaw_rad);
        let local_path = self.local_path(round.as_ref());
        let local_gain = local_path.is_some() && self.best_has_gain(round.as_ref());
        let outcome = match self.reposition(
            root,
            root_global,
            &boxes.levels,
            local_path.is_some(),
            local_gain,
            yaw_rad,
            &mut t,
        ) {
            Some(outcome) => outcome,
            None => {
                // 6. Fly the local best; its vertices join the global graph.
                let pts = local_path.unwrap_or_default();
                self.last_end = Some(self.chain_into_global(root_global, &pts[1..]));
                let kind = if backward {
                    PlanKind::LocalBackward
                } else {
                    PlanKind::LocalForward
                };
                Outcome::Fly(Self::waypoints(&pts, yaw_rad), kind)
            }
        };
        let (kind, path, done) = match outcome {
            Outcome::Fly(path, kind) => (kind, path, false),
            Outcome::Done => (PlanKind::Done, Vec::new(), true),
            Outcome::Failed(e) => {
                self.finish(t, t_start, PlanKind::Failed);
                return Err(e);
            }
        };
        self.finish(t, t_start, kind);
        Ok(Plan {
            path,
            done,
            candidates,
            stats: self.timing.stats(),
            ..Plan::default()
        })
    }

    /// The dense copy of the map that the local graph and the root's links are checked in:
    /// the sampling region plus the largest box and two voxels.
    fn snapshot(&self, root: Vec3, max_half: Vec3) -> voxmap::DenseGrid {
        let margin = max_half + Vec3::splat(2.0 * self.config.map.voxel_m);
        let local = Vec3::from_array(self.config.sampling_half_extents_m());
        self.map.dense(root - local - margin, root + local + margin)
    }

    /// The root's vertex in the global graph, joined to where the last plan ended and linked
    /// to its free neighbours.
    fn join_root(
        &mut self,
        root: Vec3,
        space: &voxmap::DenseGrid,
        min_half: Vec3,
        t: &mut IterationTiming,
    ) -> u32 {
        let t0 = Instant::now();
        let root_global = self.global.add(root, false, 0.0);
        if let Some(prev) = self.last_end {
            self.global.connect(prev, root_global);
        }
        self.global
            .link_neighbours(root_global, self.config.neighbour_radius_m, space, min_half);
        self.global.visit(root);
        t.global_s += t0.elapsed().as_secs_f64();
        root_global
    }

    /// Steps 2-4: the local graph, relaxing the box while nothing can be added; when nothing
    /// flyable leaves the root with any box, the fan's blind collar is cleared ([`blind`]) and
    /// the boxes are tried again; a backward best is rebuilt `backward_replans` times. Returns
    /// the round and whether its best is still backward.
    fn local_graph(
        &mut self,
        obs: &Observation<'_>,
        root: Vec3,
        space: &mut voxmap::DenseGrid,
        boxes: &Boxes,
        exploring: f64,
        t: &mut IterationTiming,
    ) -> (Option<LocalRound>, bool) {
        let mut build = 0u64;
        let mut round = None;
        let mut half = boxes.first;
        for size in &boxes.levels {
            half = Self::half(*size);
            let r = self.local_round(space, root, half, build, exploring, t);
            build += 1;
            if r.graph.len() > 1 {
                round = Some(r);
                break;
            }
        }
        let min_length_m = self.config.path_length_min_m;
        let flyable = |r: &Option<LocalRound>| {
            r.as_ref()
                .is_some_and(|r| r.best.is_some_and(|b| r.paths[b].length_m > min_length_m))
        };
        let (collar_radius_m, collar_band_m) = (
            self.config.blind_collar_radius_m,
            self.config.blind_collar_band_m,
        );
        if !flyable(&round)
            && collar_radius_m > 0.0
            && let Some(scan) = obs.scans.last()
        {
            let t0 = Instant::now();
            let cleared = blind::clear_collar(&mut self.map, scan, collar_radius_m, collar_band_m);
            t.collar_cleared_voxels = cleared.cleared_voxels;
            *space = self.snapshot(root, boxes.max);
            t.snapshot_s += t0.elapsed().as_secs_f64();
            if cleared.cleared_voxels > 0 {
                for size in &boxes.levels {
                    let h = Self::half(*size);
                    let r = Some(self.local_round(space, root, h, build, exploring, t));
                    build += 1;
                    if flyable(&r) {
                        half = h;
                        round = r;
                        break;
                    }
                }
            }
        }
        let mut backward = false;
        if let Some(r) = round.as_mut() {
            let mut best_backward = r
                .best
                .is_some_and(|b| self.is_backward(&r.paths[b], exploring));
            let mut replans = 0;
            while best_backward && replans < self.config.backward_replans {
                replans += 1;
                let again = self.local_round(space, root, half, build, exploring, t);
                build += 1;
                let again_backward = again
                    .best
                    .is_some_and(|b| self.is_backward(&again.paths[b], exploring));
                if again.best.is_some() && !again_backward {
                    *r = again;
                    best_backward = false;
                }
            }
            backward = best_backward;
        }
        (round, backward)
    }

    /// Step 5: the low-frontier counter, new frontier leaves into the global graph, old
    /// frontiers re-evaluated, the round's figures.
    fn bookkeeping(
        &mut self,
        round: Option<&LocalRound>,
        root_global: u32,
        t: &mut IterationTiming,
    ) {
        let t0 = Instant::now();
        let before = self.global.len();
        let local_frontier = round.is_some_and(|r| r.paths.iter().any(|p| p.has_frontier));
        if local_frontier {
            self.no_frontier_rounds = self.no_frontier_rounds.saturating_sub(1);
        } else {
            self.no_frontier_rounds += 1;
        }
        if let Some(r) = round {
            if r.best.is_some() {
                self.add_frontiers(r, root_global);
            }
            t.graph_vertices = r.graph.len();
            t.max_vertex_unknown = r.gains.iter().map(|g| g.unknown).max().unwrap_or(0);
            t.best_path_unknown = r.best.map_or(0, |b| {
                r.paths[b]
                    .vertices
                    .iter()
                    .map(|v| r.gains[*v as usize].unknown)
                    .max()
                    .unwrap_or(0)
            });
            t.graph_edges = r.graph.edge_count();
        }
        self.recheck_frontiers(before);
        t.global_s += t0.elapsed().as_secs_f64();
        self.last_graph = round.map(|r| r.graph.clone());
    }

    /// Every scored leaf path of the round, for `Plan::candidates`.
    fn candidates(round: Option<&LocalRound>, yaw_rad: f64) -> Vec<CandidatePath> {
        round
            .map(|r| {
                r.paths
                    .iter()
                    .map(|p| {
                        let pts: Vec<Vec3> =
                            p.vertices.iter().map(|v| r.graph.position(*v)).collect();
                        CandidatePath {
                            waypoints: Self::waypoints(&pts, yaw_rad),
                            gain: p.score,
                            length_m: p.length_m,
                        }
                    })
                    .collect()
            })
            .unwrap_or_default()
    }

    /// The local path to fly, if any: the best path cut at `traverse_length_max_m`, when
    /// longer than `path_length_min_m`.
    fn local_path(&self, round: Option<&LocalRound>) -> Option<Vec<Vec3>> {
        let r = round?;
        let b = r.best?;
        let pts: Vec<Vec3> = r.paths[b]
            .vertices
            .iter()
            .map(|v| r.graph.position(*v))
            .collect();
        let n = scoring::cut_len(&pts, self.config.traverse_length_max_m);
        let pts = pts[..n].to_vec();
        let len: f64 = pts.windows(2).map(|w| f64::from(w[0].distance(w[1]))).sum();
        (len > self.config.path_length_min_m).then_some(pts)
    }

    /// Exploration gain left on the best local path (unknown space its vertices see).
    fn best_has_gain(&self, round: Option<&LocalRound>) -> bool {
        round.is_some_and(|r| {
            r.best.is_some_and(|b| {
                r.paths[b]
                    .vertices
                    .iter()
                    .any(|v| self.model.has_gain(&r.gains[*v as usize]))
            })
        })
    }

    /// The global trigger and what follows it: the global graph's best frontier, else a map
    /// frontier, else `done` or a failure. `None`: fly the local path.
    #[allow(clippy::too_many_arguments)]
    fn reposition(
        &mut self,
        root: Vec3,
        root_global: u32,
        levels: &[[f32; 3]],
        has_local: bool,
        local_gain: bool,
        yaw_rad: f64,
        t: &mut IterationTiming,
    ) -> Option<Outcome> {
        let trigger = self.config.global_trigger_rounds;
        if self.no_frontier_rounds >= trigger && local_gain {
            // gbplanner1 resets its low-gain counter when it triggers; while the best local
            // path still has gain we keep exploring locally instead of repositioning.
            self.no_frontier_rounds = 0;
        }
        if self.no_frontier_rounds < trigger && has_local {
            return None;
        }
        let t0 = Instant::now();
        let global = self.global.best_frontier_path(
            root_global,
            self.config.global_distance_penalty_per_m,
            self.config.path_length_min_m,
        );
        t.global_s += t0.elapsed().as_secs_f64();
        if let Some(g) = global {
            self.no_frontier_rounds = 0;
            self.last_end = g.vertices.last().copied();
            let path = Self::waypoints(&g.points, yaw_rad);
            return Some(Outcome::Fly(path, PlanKind::Global));
        }
        self.no_frontier_rounds = 0;
        let finished = self.global.ever_had_frontier() && !local_gain;
        if (finished || !has_local)
            && let Some(target) = self.map_frontier_target(root, levels, t)
        {
            self.last_end = Some(self.chain_into_global(root_global, &target.path[1..]));
            let path = Self::waypoints(&target.path, yaw_rad);
            return Some(Outcome::Fly(path, PlanKind::MapFrontier));
        }
        if finished {
            self.last_end = Some(root_global);
            return Some(Outcome::Done);
        }
        if !has_local {
            self.last_end = Some(root_global);
            let what = if self.config.frontiers.enabled {
                "no global frontier and no reachable map frontier"
            } else {
                "no frontier was ever found"
            };
            return Some(Outcome::Failed(PlanError::NoPath(format!(
                "no local path from {:.2?} and {what}",
                root.to_array()
            ))));
        }
        None
    }
}
