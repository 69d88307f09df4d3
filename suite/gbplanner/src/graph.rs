//! Undirected weighted graphs of positions (the local RRG and the global graph), a uniform-grid
//! index for nearest / radius queries, Dijkstra shortest paths and leaf extraction.

use std::cmp::Ordering;
use std::collections::{BinaryHeap, HashMap};

use glam::{IVec3, Vec3};

/// Vertices (positions) with undirected weighted edges.
#[derive(Debug, Clone, Default)]
pub struct Graph {
    positions: Vec<Vec3>,
    adjacency: Vec<Vec<(u32, f32)>>,
    edges: usize,
}

impl Graph {
    /// An empty graph.
    pub fn new() -> Self {
        Graph::default()
    }

    /// Adds a vertex and returns its index.
    pub fn add_vertex(&mut self, position: Vec3) -> u32 {
        self.positions.push(position);
        self.adjacency.push(Vec::new());
        (self.positions.len() - 1) as u32
    }

    /// Adds an undirected edge of length `length_m` (ignored if it is a self loop or exists).
    pub fn add_edge(&mut self, a: u32, b: u32, length_m: f32) {
        if a == b || self.adjacency[a as usize].iter().any(|(n, _)| *n == b) {
            return;
        }
        self.adjacency[a as usize].push((b, length_m));
        self.adjacency[b as usize].push((a, length_m));
        self.edges += 1;
    }

    /// Adds an edge whose length is the distance between the two vertices.
    pub fn connect(&mut self, a: u32, b: u32) {
        let d = self.position(a).distance(self.position(b));
        self.add_edge(a, b, d);
    }

    /// Number of vertices.
    pub fn len(&self) -> usize {
        self.positions.len()
    }

    /// True without vertices.
    pub fn is_empty(&self) -> bool {
        self.positions.is_empty()
    }

    /// Number of edges.
    pub fn edge_count(&self) -> usize {
        self.edges
    }

    /// Position of vertex `v` [m].
    pub fn position(&self, v: u32) -> Vec3 {
        self.positions[v as usize]
    }

    /// All positions, by vertex index.
    pub fn positions(&self) -> &[Vec3] {
        &self.positions
    }

    /// Neighbours of `v` with edge lengths [m].
    pub fn neighbours(&self, v: u32) -> &[(u32, f32)] {
        &self.adjacency[v as usize]
    }

    /// Dijkstra from `source`. Ties are broken by vertex index, so results are deterministic.
    pub fn shortest_paths(&self, source: u32) -> ShortestPaths {
        let n = self.len();
        let mut dist = vec![f64::INFINITY; n];
        let mut parent = vec![None; n];
        let mut heap = BinaryHeap::new();
        dist[source as usize] = 0.0;
        heap.push(HeapItem {
            dist: 0.0,
            vertex: source,
        });
        while let Some(HeapItem { dist: d, vertex }) = heap.pop() {
            if d > dist[vertex as usize] {
                continue;
            }
            for &(next, len) in self.neighbours(vertex) {
                let nd = d + f64::from(len);
                if nd < dist[next as usize] {
                    dist[next as usize] = nd;
                    parent[next as usize] = Some(vertex);
                    heap.push(HeapItem {
                        dist: nd,
                        vertex: next,
                    });
                }
            }
        }
        ShortestPaths {
            source,
            dist,
            parent,
        }
    }
}

#[derive(Debug, PartialEq)]
struct HeapItem {
    dist: f64,
    vertex: u32,
}

impl Eq for HeapItem {}

impl Ord for HeapItem {
    fn cmp(&self, other: &Self) -> Ordering {
        // Min-heap on distance, then on index.
        other
            .dist
            .total_cmp(&self.dist)
            .then(other.vertex.cmp(&self.vertex))
    }
}

impl PartialOrd for HeapItem {
    fn partial_cmp(&self, other: &Self) -> Option<Ordering> {
        Some(self.cmp(other))
    }
}

/// Result of Dijkstra: distances and the shortest-path tree.
#[derive(Debug, Clone)]
pub struct ShortestPaths {
    /// The source vertex.
    pub source: u32,
    /// Shortest distance from the source [m]; infinite if unreachable.
    pub dist: Vec<f64>,
    /// Parent in the shortest-path tree (`None` for the source and unreachable vertices).
    pub parent: Vec<Option<u32>>,
}

impl ShortestPaths {
    /// Vertices from the source to `target` (inclusive), or `None` if unreachable.
    pub fn path_to(&self, target: u32) -> Option<Vec<u32>> {
        if !self.dist.get(target as usize)?.is_finite() {
            return None;
        }
        let mut path = vec![target];
        let mut v = target;
        while let Some(p) = self.parent[v as usize] {
            path.push(p);
            v = p;
        }
        path.reverse();
        Some(path)
    }

    /// Leaf vertices of the shortest-path tree: reachable, not the source, and nobody's
    /// parent (gbplanner's `findLeafVertices`). Ascending index order.
    pub fn leaves(&self) -> Vec<u32> {
        let mut is_parent = vec![false; self.dist.len()];
        for p in self.parent.iter().flatten() {
            is_parent[*p as usize] = true;
        }
        (0..self.dist.len() as u32)
            .filter(|&v| v != self.source && self.dist[v as usize].is_finite())
            .filter(|&v| !is_parent[v as usize])
            .collect()
    }
}

/// A uniform grid over points for nearest and radius queries. Cells are visited in a fixed
/// order, so answers are deterministic.
#[derive(Debug, Clone)]
pub struct PointIndex {
    cell_m: f32,
    cells: HashMap<IVec3, Vec<u32>>,
    points: Vec<Vec3>,
    lo: IVec3,
    hi: IVec3,
}

impl PointIndex {
    /// An empty index with cubic cells of `cell_m` metres.
    pub fn new(cell_m: f32) -> Self {
        PointIndex {
            cell_m: cell_m.max(1e-3),
            cells: HashMap::new(),
            points: Vec::new(),
            lo: IVec3::MAX,
            hi: IVec3::MIN,
        }
    }

    fn cell(&self, p: Vec3) -> IVec3 {
        (p / self.cell_m).floor().as_ivec3()
    }

    /// Inserts point `p` with id = insertion order; returns the id.
    pub fn insert(&mut self, p: Vec3) -> u32 {
        let id = self.points.len() as u32;
        let c = self.cell(p);
        self.lo = self.lo.min(c);
        self.hi = self.hi.max(c);
        self.cells.entry(c).or_default().push(id);
        self.points.push(p);
        id
    }

    /// Number of points.
    pub fn len(&self) -> usize {
        self.points.len()
    }

    /// True without points.
    pub fn is_empty(&self) -> bool {
        self.points.is_empty()
    }

    /// The nearest point to `q` (smallest index on ties), or `None` when empty.
    pub fn nearest(&self, q: Vec3) -> Option<u32> {
        if self.points.is_empty() {
            return None;
        }
        let c = self.cell(q);
        let mut best: Option<(f32, u32)> = None;
        let max_ring = (self.hi - c)
            .abs()
            .max((self.lo - c).abs())
            .max_element()
            .max(0);
        for ring in 0..=max_ring {
            // Any point in ring r is at least (r - 1) * cell away.
            if let Some((d2, _)) = best {
                let reach = (ring - 1).max(0) as f32 * self.cell_m;
                if reach * reach > d2 {
                    break;
                }
            }
            self.for_ring(c, ring, |id| {
                let d2 = self.points[id as usize].distance_squared(q);
                if best.is_none_or(|(bd, bi)| d2 < bd || (d2 == bd && id < bi)) {
                    best = Some((d2, id));
                }
            });
        }
        best.map(|(_, id)| id)
    }

    /// Points within `radius_m` of `q` (inclusive), in ascending id order.
    pub fn within(&self, q: Vec3, radius_m: f32) -> Vec<u32> {
        let lo = self.cell(q - Vec3::splat(radius_m));
        let hi = self.cell(q + Vec3::splat(radius_m));
        let r2 = radius_m * radius_m;
        let mut out = Vec::new();
        for z in lo.z..=hi.z {
            for y in lo.y..=hi.y {
                for x in lo.x..=hi.x {
                    if let Some(ids) = self.cells.get(&IVec3::new(x, y, z)) {
                        out.extend(
                            ids.iter()
                                .copied()
                                .filter(|&id| self.points[id as usize].distance_squared(q) <= r2),
                        );
                    }
                }
            }
        }
        out.sort_unstable();
        out
    }

    /// True if some point lies within `radius_m` of `q` (inclusive); no allocation.
    pub fn any_within(&self, q: Vec3, radius_m: f32) -> bool {
        let lo = self.cell(q - Vec3::splat(radius_m));
        let hi = self.cell(q + Vec3::splat(radius_m));
        let r2 = radius_m * radius_m;
        for z in lo.z..=hi.z {
            for y in lo.y..=hi.y {
                for x in lo.x..=hi.x {
                    if let Some(ids) = self.cells.get(&IVec3::new(x, y, z))
                        && ids
                            .iter()
                            .any(|&id| self.points[id as usize].distance_squared(q) <= r2)
                    {
                        return true;
                    }
                }
            }
        }
        false
    }

    fn for_ring(&self, c: IVec3, ring: i32, mut f: impl FnMut(u32)) {
        for z in -ring..=ring {
            for y in -ring..=ring {
                for x in -ring..=ring {
                    if x.abs().max(y.abs()).max(z.abs()) != ring {
                        continue;
                    }
                    if let Some(ids) = self.cells.get(&(c + IVec3::new(x, y, z))) {
                        ids.iter().for_each(|&id| f(id));
                    }
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn dijkstra_prefers_the_shorter_detour() {
        // 0 -- 1 -- 3 costs 1 + 1; 0 -- 2 -- 3 costs 0.5 + 2; 0 -- 3 costs 5.
        let mut g = Graph::new();
        for _ in 0..4 {
            g.add_vertex(Vec3::ZERO);
        }
        g.add_edge(0, 1, 1.0);
        g.add_edge(1, 3, 1.0);
        g.add_edge(0, 2, 0.5);
        g.add_edge(2, 3, 2.0);
        g.add_edge(0, 3, 5.0);
        let sp = g.shortest_paths(0);
        assert_eq!(sp.dist, vec![0.0, 1.0, 0.5, 2.0]);
        assert_eq!(sp.path_to(3).unwrap(), vec![0, 1, 3]);
        assert_eq!(sp.leaves(), vec![2, 3]);
        assert_eq!(g.edge_count(), 5);
        g.add_edge(3, 0, 1.0);
        assert_eq!(g.edge_count(), 5, "duplicate edges are ignored");
    }

    #[test]
    fn unreachable_vertices_are_neither_paths_nor_leaves() {
        let mut g = Graph::new();
        g.add_vertex(Vec3::ZERO);
        g.add_vertex(Vec3::X);
        g.add_vertex(Vec3::Y);
        g.connect(0, 1);
        let sp = g.shortest_paths(0);
        assert!(sp.path_to(2).is_none());
        assert_eq!(sp.leaves(), vec![1]);
    }

    #[test]
    fn index_matches_brute_force() {
        let mut idx = PointIndex::new(3.0);
        let pts: Vec<Vec3> = (0..200)
            .map(|i| {
                let f = i as f32;
                Vec3::new(
                    (f * 7.31).sin() * 14.0,
                    (f * 3.17).cos() * 14.0,
                    (f * 1.3).sin(),
                )
            })
            .collect();
        for p in &pts {
            idx.insert(*p);
        }
        for k in 0..50 {
            let f = k as f32;
            let q = Vec3::new((f * 1.7).cos() * 20.0, (f * 2.9).sin() * 20.0, 0.3);
            let brute = (0..pts.len() as u32)
                .min_by(|a, b| {
                    pts[*a as usize]
                        .distance_squared(q)
                        .total_cmp(&pts[*b as usize].distance_squared(q))
                })
                .unwrap();
            assert_eq!(idx.nearest(q), Some(brute));
            let within: Vec<u32> = (0..pts.len() as u32)
                .filter(|i| pts[*i as usize].distance(q) <= 3.0)
                .collect();
            assert_eq!(idx.within(q, 3.0), within);
        }
    }
}
