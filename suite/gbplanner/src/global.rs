//! The global graph: every position the robot planned from, the paths it was sent along, and
//! the frontier leaves of local graphs, for repositioning when the local area is exhausted.
//!
//! Edges join consecutive vertices of flown or local-graph paths (checked free when they were
//! made) and any pair within the neighbour radius whose swept box is free in the snapshot of
//! the moment a vertex is added. Frontiers are re-evaluated every planning round and dropped
//! when their rays no longer see enough unknown space.

use glam::Vec3;

use crate::collision::FreeSpace;
use crate::graph::{Graph, PointIndex};

/// What the planner knows about one global vertex.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GlobalVertex {
    /// Still a frontier (enough unknown voxels at the last evaluation).
    pub frontier: bool,
    /// Gain at the last evaluation (0 for plain vertices).
    pub gain: f64,
}

/// A repositioning plan through the global graph.
#[derive(Debug, Clone, PartialEq)]
pub struct GlobalPath {
    /// Vertices from the start to the chosen frontier.
    pub vertices: Vec<u32>,
    /// Positions of those vertices [m].
    pub points: Vec<Vec3>,
    /// Graph distance [m].
    pub length_m: f64,
    /// The frontier's gain.
    pub gain: f64,
}

/// Global graph with frontier flags and the planning-position history.
#[derive(Debug, Clone)]
pub struct GlobalGraph {
    graph: Graph,
    index: PointIndex,
    info: Vec<GlobalVertex>,
    history: PointIndex,
    ever_had_frontier: bool,
}

impl GlobalGraph {
    /// An empty graph; `cell_m` sizes the spatial index (the neighbour radius is a good value).
    pub fn new(cell_m: f32) -> Self {
        GlobalGraph {
            graph: Graph::new(),
            index: PointIndex::new(cell_m),
            info: Vec::new(),
            history: PointIndex::new(cell_m),
            ever_had_frontier: false,
        }
    }

    /// The underlying graph.
    pub fn graph(&self) -> &Graph {
        &self.graph
    }

    /// Number of vertices.
    pub fn len(&self) -> usize {
        self.graph.len()
    }

    /// True without vertices.
    pub fn is_empty(&self) -> bool {
        self.graph.is_empty()
    }

    /// Flags of vertex `v`.
    pub fn vertex(&self, v: u32) -> GlobalVertex {
        self.info[v as usize]
    }

    /// Adds a vertex.
    pub fn add(&mut self, position: Vec3, frontier: bool, gain: f64) -> u32 {
        let v = self.graph.add_vertex(position);
        self.index.insert(position);
        self.info.push(GlobalVertex { frontier, gain });
        self.ever_had_frontier |= frontier;
        v
    }

    /// Records a position the robot planned from.
    pub fn visit(&mut self, position: Vec3) {
        self.history.insert(position);
    }

    /// True if the robot planned from within `radius_m` of `p`.
    pub fn visited_near(&self, p: Vec3, radius_m: f32) -> bool {
        !self.history.within(p, radius_m).is_empty()
    }

    /// True if some vertex lies within `radius_m` of `p`.
    pub fn vertex_near(&self, p: Vec3, radius_m: f32) -> bool {
        !self.index.within(p, radius_m).is_empty()
    }

    /// Joins two vertices (an edge known to be free).
    pub fn connect(&mut self, a: u32, b: u32) {
        self.graph.connect(a, b);
    }

    /// Adds edges from `v` to every vertex within `radius_m` whose swept box is free in
    /// `space` (vertices outside the snapshot simply fail the check).
    pub fn link_neighbours(&mut self, v: u32, radius_m: f32, space: &impl FreeSpace, half: Vec3) {
        let p = self.graph.position(v);
        for n in self.index.within(p, radius_m) {
            if n != v && space.segment_free(p, self.graph.position(n), half) {
                self.graph.connect(v, n);
            }
        }
    }

    /// Current frontier vertices, ascending.
    pub fn frontiers(&self) -> Vec<u32> {
        (0..self.len() as u32)
            .filter(|v| self.info[*v as usize].frontier)
            .collect()
    }

    /// Updates a vertex's frontier flag and gain.
    pub fn set_frontier(&mut self, v: u32, frontier: bool, gain: f64) {
        self.info[v as usize] = GlobalVertex { frontier, gain };
        self.ever_had_frontier |= frontier;
    }

    /// True once any frontier was ever recorded (a planner with none cannot call itself done).
    pub fn ever_had_frontier(&self) -> bool {
        self.ever_had_frontier
    }

    /// The reachable frontier maximising `gain * exp(-penalty * distance)` from `start`,
    /// skipping frontiers closer than `min_len_m` (the robot is already there).
    pub fn best_frontier_path(
        &self,
        start: u32,
        penalty_per_m: f64,
        min_len_m: f64,
    ) -> Option<GlobalPath> {
        let sp = self.graph.shortest_paths(start);
        let mut best: Option<(u32, f64)> = None;
        for f in self.frontiers() {
            let d = sp.dist[f as usize];
            if !d.is_finite() || d < min_len_m {
                continue;
            }
            let s = self.info[f as usize].gain * (-penalty_per_m * d).exp();
            if best.is_none_or(|(_, bs)| s > bs) {
                best = Some((f, s));
            }
        }
        let (f, _) = best?;
        let vertices = sp.path_to(f)?;
        Some(GlobalPath {
            points: vertices.iter().map(|v| self.graph.position(*v)).collect(),
            length_m: sp.dist[f as usize],
            gain: self.info[f as usize].gain,
            vertices,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::collision::{Cell, CollisionGrid};

    #[test]
    fn repositioning_picks_the_discounted_best_frontier() {
        let mut g = GlobalGraph::new(3.0);
        let a = g.add(Vec3::ZERO, false, 0.0);
        let b = g.add(Vec3::new(5.0, 0.0, 0.0), false, 0.0);
        let near = g.add(Vec3::new(10.0, 0.0, 0.0), true, 1000.0);
        let far = g.add(Vec3::new(-60.0, 0.0, 0.0), true, 1500.0);
        g.connect(a, b);
        g.connect(b, near);
        g.connect(a, far);
        // 1000 e^-0.2 = 819 beats 1500 e^-1.2 = 452.
        let p = g.best_frontier_path(a, 0.02, 0.3).unwrap();
        assert_eq!(p.vertices, vec![a, b, near]);
        assert!((p.length_m - 10.0).abs() < 1e-6);
        g.set_frontier(near, false, 0.0);
        let p = g.best_frontier_path(a, 0.02, 0.3).unwrap();
        assert_eq!(p.vertices, vec![a, far]);
        g.set_frontier(far, false, 0.0);
        assert!(g.best_frontier_path(a, 0.02, 0.3).is_none());
        assert!(g.ever_had_frontier());
    }

    #[test]
    fn neighbour_links_need_free_space() {
        let wall = CollisionGrid::covering(Vec3::splat(-5.0), Vec3::splat(5.0), 0.2, &[], |v| {
            if v.x == 0 { Cell::Occupied } else { Cell::Free }
        });
        let mut g = GlobalGraph::new(3.0);
        let a = g.add(Vec3::new(-1.0, 0.0, 0.0), false, 0.0);
        let b = g.add(Vec3::new(1.0, 0.0, 0.0), false, 0.0);
        let c = g.add(Vec3::new(-1.0, 2.0, 0.0), false, 0.0);
        g.link_neighbours(a, 3.0, &wall, Vec3::splat(0.2));
        assert_eq!(g.graph().neighbours(a).len(), 1);
        assert_eq!(g.graph().neighbours(a)[0].0, c);
        assert!(g.graph().neighbours(b).is_empty());
    }
}
