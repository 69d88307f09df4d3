//! Local rapidly-exploring random graph, built as gbplanner1's `buildGraph` / `expandGraph`:
//! free samples in the local box, an edge to the nearest vertex, extra edges to neighbours.
//!
//! Per loop: draw up to `sample_attempts_per_loop` uniform samples until one has a free robot
//! box; find the nearest vertex; drop the sample if it is within `edge_length_min_m`, pull it
//! in to `edge_length_max_m` if farther; keep it if the swept box along the edge is free; then
//! link it to every other vertex within `neighbour_radius_m` whose distance lies in
//! (`neighbour_range_min_m`, `neighbour_range_max_m`) and whose swept edge is free. Stops at
//! the vertex, edge or loop limit, or at the loop cutoff if nothing was ever added.
//! (gbplanner's neighbour query also returns the nearest vertex and may add it twice; we skip
//! it, so the edge limit counts distinct edges.)
//!
//! Samples are drawn x, y uniform in the local box, then z uniform in the wedge admitted at
//! that planar distance d from the root: `root.z +- (half.z + d tan(local_slope_deg))`
//! (gbplanner1's uniform box is the case `local_slope_deg = 0`; see the config field).

use std::cell::Cell;

use glam::Vec3;
use rand::RngExt;
use rand_chacha::ChaCha8Rng;

use crate::collision::FreeSpace;
use crate::config::GbConfig;
use crate::graph::{Graph, PointIndex};

/// What one graph build did.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct BuildStats {
    /// Sampling loops run.
    pub loops: usize,
    /// Box checks on samples.
    pub sample_checks: usize,
    /// Swept-box checks on edges.
    pub edge_checks: usize,
}

/// Wraps a `FreeSpace`, counting checks. (Not timing them: two clock reads per check cost
/// more than a sample's box check, and an empty map's build makes millions of them.)
struct Counted<'a, F: FreeSpace> {
    inner: &'a F,
    boxes: Cell<usize>,
    segments: Cell<usize>,
}

impl<F: FreeSpace> Counted<'_, F> {
    fn box_free(&self, c: Vec3, h: Vec3) -> bool {
        self.boxes.set(self.boxes.get() + 1);
        self.inner.box_free(c, h)
    }

    fn segment_free(&self, a: Vec3, b: Vec3, h: Vec3) -> bool {
        self.segments.set(self.segments.get() + 1);
        self.inner.segment_free(a, b, h)
    }
}

/// Builds the local graph rooted (vertex 0) at `root`, sampling in `root +- half_extents`
/// with a robot box of `box_half_m` half extents.
pub fn build_rrg<F: FreeSpace>(
    space: &F,
    root: Vec3,
    box_half_m: Vec3,
    c: &GbConfig,
    rng: &mut ChaCha8Rng,
) -> (Graph, BuildStats) {
    let space = Counted {
        inner: space,
        boxes: Cell::new(0),
        segments: Cell::new(0),
    };
    let half = Vec3::from_array(c.local_half_extents_m);
    let rise = c.slope_rise_per_m();
    let (lo, hi) = (root - half, root + half);
    let mut graph = Graph::new();
    let mut index = PointIndex::new(c.neighbour_radius_m.max(c.edge_length_max_m / 2.0));
    graph.add_vertex(root);
    index.insert(root);
    let mut loops = 0;
    while loops < c.max_sampling_loops
        && graph.len() < c.max_vertices
        && graph.edge_count() < c.max_edges
    {
        loops += 1;
        if loops >= c.sampling_loops_cutoff && graph.len() <= 1 {
            break;
        }
        let mut sample = None;
        for _ in 0..c.sample_attempts_per_loop {
            let x = rng.random_range(lo.x..=hi.x);
            let y = rng.random_range(lo.y..=hi.y);
            if !space.inner.column_may_be_free(x, y, box_half_m) {
                // No z makes this sample free: take the z draw's one u32 (what an inclusive
                // f32 `random_range` takes) and skip its wedge arithmetic and box check, so
                // the stream and every decision stay those of the full check.
                let _: u32 = rng.random();
                space.boxes.set(space.boxes.get() + 1);
                continue;
            }
            let hz = half.z + rise * (x - root.x).hypot(y - root.y);
            let s = Vec3::new(x, y, rng.random_range(root.z - hz..=root.z + hz));
            if space.box_free(s, box_half_m) {
                sample = Some(s);
                break;
            }
        }
        let Some(s) = sample else { continue };
        let Some(near) = index.nearest(s) else {
            continue;
        };
        let from = graph.position(near);
        let d = s - from;
        let len = d.length();
        let (new, len) = if len > c.edge_length_max_m {
            (from + d * (c.edge_length_max_m / len), c.edge_length_max_m)
        } else if len <= c.edge_length_min_m {
            continue;
        } else {
            (s, len)
        };
        if !space.segment_free(from, new, box_half_m) {
            continue;
        }
        let v = graph.add_vertex(new);
        index.insert(new);
        graph.add_edge(near, v, len);
        for n in index.within(new, c.neighbour_radius_m) {
            if n == v || n == near {
                continue;
            }
            let p = graph.position(n);
            let dn = p.distance(new);
            if dn > c.neighbour_range_min_m
                && dn < c.neighbour_range_max_m
                && space.segment_free(new, p, box_half_m)
            {
                graph.add_edge(v, n, dn);
            }
        }
    }
    let stats = BuildStats {
        loops,
        sample_checks: space.boxes.get(),
        edge_checks: space.segments.get(),
    };
    (graph, stats)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::collision::{Cell as Vox, CollisionGrid};
    use rand::SeedableRng;

    /// A corridor along x: free for |y| < 2 and |z| < 1.5, everything else occupied.
    fn corridor() -> CollisionGrid {
        CollisionGrid::covering(
            Vec3::new(-17.0, -17.0, -2.0),
            Vec3::new(17.0, 17.0, 2.0),
            0.2,
            &[],
            |v| {
                let c = (v.as_vec3() + 0.5) * 0.2;
                if c.y.abs() < 2.0 && c.z.abs() < 1.5 {
                    Vox::Free
                } else {
                    Vox::Occupied
                }
            },
        )
    }

    #[test]
    fn graph_stays_in_free_space_and_respects_limits() {
        let grid = corridor();
        let c = GbConfig::default();
        let h = Vec3::from_array(c.planning_box_m()) / 2.0;
        let mut rng = ChaCha8Rng::seed_from_u64(7);
        let (g, stats) = build_rrg(&grid, Vec3::ZERO, h, &c, &mut rng);
        assert!(g.len() > 50, "only {} vertices", g.len());
        assert!(g.len() <= c.max_vertices && g.edge_count() <= c.max_edges + 50);
        for (i, p) in g.positions().iter().enumerate() {
            assert!(grid.box_free(*p, h), "vertex {i} at {p} collides");
            for (n, len) in g.neighbours(i as u32) {
                let q = g.position(*n);
                assert!(*len <= c.edge_length_max_m + 1e-4);
                assert!(grid.segment_free(*p, q, h));
            }
        }
        // Everything is reachable from the root.
        let sp = g.shortest_paths(0);
        assert!(sp.dist.iter().all(|d| d.is_finite()));
        assert!(stats.edge_checks >= g.len() - 1);
    }

    #[test]
    fn same_seed_same_graph() {
        let grid = corridor();
        let c = GbConfig::default();
        let h = Vec3::from_array(c.planning_box_m()) / 2.0;
        let run = |seed| {
            let mut rng = ChaCha8Rng::seed_from_u64(seed);
            build_rrg(&grid, Vec3::ZERO, h, &c, &mut rng).0
        };
        assert_eq!(run(3).positions(), run(3).positions());
        assert_ne!(run(3).positions(), run(4).positions());
    }

    /// A `FreeSpace` without the column shortcut: every sample gets its full box check.
    struct NoColumn<'a>(&'a voxmap::DenseGrid);

    impl FreeSpace for NoColumn<'_> {
        fn box_free(&self, c: Vec3, h: Vec3) -> bool {
            self.0.box_free(c, h)
        }
        fn segment_free(&self, a: Vec3, b: Vec3, h: Vec3) -> bool {
            self.0.segment_free(a, b, h)
        }
    }

    #[test]
    fn the_column_shortcut_leaves_the_graph_and_the_stream_unchanged() {
        // A tube mapped from 16 sweeps along its first 8 m: most of the local box is unknown.
        let world = crate::synthetic::TubeWorld {
            segments: vec![(Vec3::ZERO, Vec3::new(40.0, 0.0, 0.0))],
            radius_m: 2.5,
        };
        let mut map = voxmap::VoxelMap::new(voxmap::MapConfig::default()).unwrap();
        for pose in world.poses_along(0, 0.5).into_iter().take(16) {
            let at = pose.position_m.as_vec3();
            let scan = world.sweep(pose, 1800, 0.0);
            let points: Vec<Vec3> = scan.points_body.iter().map(|p| *p + at).collect();
            map.integrate(at, &points);
        }
        let origin = Vec3::new(4.0, 0.0, 0.0);
        let dense = map.dense(
            origin - Vec3::new(16.0, 16.0, 6.0),
            origin + Vec3::new(16.0, 16.0, 6.0),
        );
        let c = GbConfig {
            max_sampling_loops: 300,
            ..GbConfig::default()
        };
        let h = Vec3::new(0.5, 0.5, 0.25);
        for seed in 0..4 {
            let mut a = ChaCha8Rng::seed_from_u64(seed);
            let mut b = ChaCha8Rng::seed_from_u64(seed);
            let (ga, sa) = build_rrg(&dense, origin, h, &c, &mut a);
            let (gb, sb) = build_rrg(&NoColumn(&dense), origin, h, &c, &mut b);
            assert!(ga.len() > 5, "seed {seed}: {} vertices", ga.len());
            assert_eq!(ga.positions(), gb.positions(), "seed {seed}");
            assert_eq!(ga.edge_count(), gb.edge_count());
            assert_eq!(sa, sb);
            // Both streams stand at the same place afterwards.
            assert_eq!(a.random::<u64>(), b.random::<u64>());
        }
    }

    #[test]
    fn an_inclusive_f32_range_takes_one_u32() {
        for (lo, hi) in [(-15.0f32, 15.0), (0.0, 1e-3), (2.0, 2.0), (-1e6, 3.0)] {
            let mut a = ChaCha8Rng::seed_from_u64(9);
            let mut b = a.clone();
            let _ = a.random_range(lo..=hi);
            let _: u32 = b.random();
            assert_eq!(a.random::<u64>(), b.random::<u64>(), "{lo}..={hi}");
        }
    }

    #[test]
    fn a_boxed_in_root_gives_a_lone_root() {
        let grid = CollisionGrid::covering(Vec3::splat(-17.0), Vec3::splat(17.0), 0.2, &[], |_| {
            Vox::Unknown
        });
        let c = GbConfig {
            sampling_loops_cutoff: 50,
            sample_attempts_per_loop: 10,
            ..GbConfig::default()
        };
        let mut rng = ChaCha8Rng::seed_from_u64(1);
        let (g, stats) = build_rrg(&grid, Vec3::ZERO, Vec3::splat(0.5), &c, &mut rng);
        assert_eq!(g.len(), 1);
        assert_eq!(stats.loops, 50);
    }
}
