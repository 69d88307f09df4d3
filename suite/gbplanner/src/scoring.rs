//! Path evaluation as gbplanner1's `evaluateGraph`: per leaf of the shortest-path tree, the sum
//! of vertex gains discounted by distance, times a penalty on deviation from the exploring
//! direction measured by dynamic time warping (DTW).
//!
//! score(path) = sum_v gain(v) * exp(-lambda * dist(v)) * exp(-lambda2 * DTW(path, ray) / L^2)
//!
//! The sum runs over every vertex of the path, root included (the public loop pops and
//! indexes the same vector, which reads past its end; we score the intended sum). The DTW
//! reference is a ray from the path's start along the exploring direction, one point per
//! `step` for `floor(L / step)` points. The public `computeDistanceBetweenTrajectoryAndDirection`
//! writes `p0 + u * n` where `p0 + u * i` is meant, so its reference is a single repeated point;
//! we implement the intended ray and keep its point count and the path resampling as published
//! (points every `step` along each segment from its start, the final vertex not appended).

use glam::{DVec3, Vec3};

use crate::graph::{Graph, ShortestPaths};

/// Weights of the path score.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ScoreParams {
    /// lambda in exp(-lambda * dist) [1/m].
    pub length_penalty_per_m: f64,
    /// lambda2 in exp(-lambda2 * DTW / L^2).
    pub direction_penalty: f64,
    /// Resampling step for the DTW [m].
    pub dtw_step_m: f64,
}

/// One evaluated leaf path.
#[derive(Debug, Clone, PartialEq)]
pub struct ScoredPath {
    /// Vertices from the root to the leaf.
    pub vertices: Vec<u32>,
    /// The full score (what the planner maximises).
    pub score: f64,
    /// The distance-discounted gain sum, before the direction factor.
    pub gain_sum: f64,
    /// Shortest-path length from the root to the leaf [m].
    pub length_m: f64,
    /// Direction of the path (gbplanner's `estimateDirectionFromPath`) [rad].
    pub direction_rad: f64,
    /// Some vertex of the path is a frontier.
    pub has_frontier: bool,
}

/// Wraps an angle to (-pi, pi].
pub fn wrap(a: f64) -> f64 {
    planning::wrap_angle(a)
}

/// Polyline length [m].
pub fn path_length(points: &[DVec3]) -> f64 {
    points.windows(2).map(|w| w[0].distance(w[1])).sum()
}

/// Resamples a polyline every `step` metres along each segment, from each segment's start
/// (as gbplanner's `interpolatePath`; near-duplicate vertices, < 1 cm, give one point).
pub fn interpolate(points: &[DVec3], step: f64) -> Vec<DVec3> {
    if points.len() < 2 {
        return points.to_vec();
    }
    let mut out = Vec::new();
    for w in points.windows(2) {
        let v = w[1] - w[0];
        let len = v.length();
        if len < 0.01 {
            out.push(w[0]);
            continue;
        }
        let n = (len / step) as usize;
        let u = v / len * step;
        out.extend((0..=n).map(|j| w[0] + u * j as f64));
    }
    out
}

/// Dynamic time warping distance (sum of Euclidean distances along the best warp);
/// infinite when either side is empty.
pub fn dtw(a: &[DVec3], b: &[DVec3]) -> f64 {
    if a.is_empty() || b.is_empty() {
        return f64::INFINITY;
    }
    let m = b.len();
    let mut prev = vec![f64::INFINITY; m + 1];
    let mut cur = vec![f64::INFINITY; m + 1];
    prev[0] = 0.0;
    for pa in a {
        cur[0] = f64::INFINITY;
        for j in 1..=m {
            let d = pa.distance(b[j - 1]);
            cur[j] = d + prev[j - 1].min(prev[j]).min(cur[j - 1]);
        }
        std::mem::swap(&mut prev, &mut cur);
    }
    prev[m]
}

/// DTW between a path and a ray from its start along `heading_rad`, divided by the squared
/// path length. `f64::MAX` for an empty or zero-length path (as published).
pub fn direction_distance(points: &[DVec3], heading_rad: f64, step: f64) -> f64 {
    let Some(p0) = points.first().copied() else {
        return f64::MAX;
    };
    let resampled = interpolate(points, step);
    let len = path_length(&resampled);
    if len == 0.0 {
        return f64::MAX;
    }
    let u = DVec3::new(heading_rad.cos(), heading_rad.sin(), 0.0) * step;
    let n = (len / step) as usize;
    let reference: Vec<DVec3> = (0..n).map(|i| p0 + u * i as f64).collect();
    dtw(&resampled, &reference) / (len * len)
}

/// Direction of a path, weighted towards its start (gbplanner's `estimateDirectionFromPath`:
/// the first segment's heading, then 10 % steps towards the heading of each later vertex seen
/// from the start).
pub fn estimate_direction(points: &[DVec3]) -> f64 {
    if points.len() < 2 {
        return 0.0;
    }
    let p0 = points[0];
    let heading = |p: DVec3| (p.y - p0.y).atan2(p.x - p0.x);
    let mut yaw = heading(points[1]);
    for p in &points[2..] {
        yaw = wrap(yaw + 0.1 * wrap(heading(*p) - yaw));
    }
    yaw
}

/// True if `direction` is at least `threshold_rad` away from `exploring` (a "backward" path).
pub fn is_backward(direction_rad: f64, exploring_rad: f64, threshold_rad: f64) -> bool {
    !(wrap(direction_rad - exploring_rad).abs() < threshold_rad)
}

/// Score of one path (root first) given shortest distances and vertex gains.
pub fn score_path(
    graph: &Graph,
    sp: &ShortestPaths,
    gains: &[f64],
    path: &[u32],
    exploring_rad: f64,
    p: &ScoreParams,
) -> (f64, f64) {
    let gain_sum: f64 = path
        .iter()
        .map(|&v| gains[v as usize] * (-p.length_penalty_per_m * sp.dist[v as usize]).exp())
        .sum();
    let points: Vec<DVec3> = path.iter().map(|&v| graph.position(v).as_dvec3()).collect();
    let dd = direction_distance(&points, exploring_rad, p.dtw_step_m);
    (gain_sum * (-p.direction_penalty * dd).exp(), gain_sum)
}

/// Scores every leaf path of the shortest-path tree (paths of at least two vertices).
pub fn evaluate_leaves(
    graph: &Graph,
    sp: &ShortestPaths,
    gains: &[f64],
    frontier: &[bool],
    exploring_rad: f64,
    p: &ScoreParams,
) -> Vec<ScoredPath> {
    sp.leaves()
        .into_iter()
        .filter_map(|leaf| {
            let path = sp.path_to(leaf)?;
            if path.len() < 2 {
                return None;
            }
            let (score, gain_sum) = score_path(graph, sp, gains, &path, exploring_rad, p);
            let points: Vec<DVec3> = path.iter().map(|&v| graph.position(v).as_dvec3()).collect();
            Some(ScoredPath {
                has_frontier: path.iter().any(|&v| frontier[v as usize]),
                direction_rad: estimate_direction(&points),
                length_m: sp.dist[leaf as usize],
                vertices: path,
                score,
                gain_sum,
            })
        })
        .collect()
}

/// Index of the best path: the highest score above zero, the first on ties.
pub fn best(paths: &[ScoredPath]) -> Option<usize> {
    let mut best: Option<(usize, f64)> = None;
    for (i, p) in paths.iter().enumerate() {
        if p.score > best.map_or(0.0, |b| b.1) {
            best = Some((i, p.score));
        }
    }
    best.map(|b| b.0)
}

/// How many leading points of a path to fly: vertices are taken until the length walked
/// exceeds `max_len_m` (the vertex that crosses it is kept, as gbplanner's `getBestPath`).
pub fn cut_len(points: &[Vec3], max_len_m: f64) -> usize {
    let mut walked = 0.0;
    for i in 1..points.len() {
        walked += f64::from(points[i - 1].distance(points[i]));
        if walked > max_len_m {
            return i + 1;
        }
    }
    points.len()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn pts(v: &[[f64; 3]]) -> Vec<DVec3> {
        v.iter().map(|p| DVec3::from_array(*p)).collect()
    }

    #[test]
    fn dtw_known_values() {
        let a = pts(&[[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [2.0, 0.0, 0.0]]);
        assert_eq!(dtw(&a, &a), 0.0);
        // Shifted by one along y: every match costs 1.
        let b = pts(&[[0.0, 1.0, 0.0], [1.0, 1.0, 0.0], [2.0, 1.0, 0.0]]);
        assert!((dtw(&a, &b) - 3.0).abs() < 1e-12);
        // A single point against three: sum of distances to it.
        let c = pts(&[[1.0, 0.0, 0.0]]);
        assert!((dtw(&a, &c) - 2.0).abs() < 1e-12);
        assert!(dtw(&a, &[]).is_infinite());
    }

    #[test]
    fn interpolation_matches_the_published_resampling() {
        let p = pts(&[[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [1.0, 0.5, 0.0]]);
        let r = interpolate(&p, 0.2);
        // First segment: 0, 0.2, ..., 1.0 (6 points, incl. its end); second: from (1,0)
        // every 0.2 up to 0.4 (3 points); the last vertex is not appended.
        assert_eq!(r.len(), 6 + 3);
        assert!((r[8] - DVec3::new(1.0, 0.4, 0.0)).length() < 1e-9);
    }

    #[test]
    fn direction_penalty_uses_a_ray_not_a_point() {
        let fwd = pts(&[[0.0, 0.0, 0.0], [2.0, 0.0, 0.0], [4.0, 0.0, 0.0]]);
        let side = pts(&[[0.0, 0.0, 0.0], [0.0, 2.0, 0.0], [0.0, 4.0, 0.0]]);
        let d_fwd = direction_distance(&fwd, 0.0, 0.2);
        let d_side = direction_distance(&side, 0.0, 0.2);
        // Along the heading the only residual is the reference's one-step-short end.
        assert!(d_fwd < 0.05, "{d_fwd}");
        assert!(d_side > 10.0 * d_fwd, "{d_side} vs {d_fwd}");
        // With the published single-point reference a path straight along the heading
        // would cost about as much as one across it; ours does not.
        let back = pts(&[[0.0, 0.0, 0.0], [-2.0, 0.0, 0.0], [-4.0, 0.0, 0.0]]);
        assert!(direction_distance(&back, 0.0, 0.2) > d_side);
    }

    #[test]
    fn direction_estimate_and_backward_test() {
        let east = pts(&[[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [2.0, 0.0, 0.0]]);
        assert!(estimate_direction(&east).abs() < 1e-12);
        // First segment north, then the rest drifts east: 10 % towards each later vertex.
        let bend = pts(&[[0.0, 0.0, 0.0], [0.0, 1.0, 0.0], [1.0, 1.0, 0.0]]);
        let expect = std::f64::consts::FRAC_PI_2
            + 0.1 * (std::f64::consts::FRAC_PI_4 - std::f64::consts::FRAC_PI_2);
        assert!((estimate_direction(&bend) - expect).abs() < 1e-12);
        let t = 120f64.to_radians();
        assert!(!is_backward(0.0, 2.0, t));
        assert!(is_backward(0.0, 2.2, t));
        // Across the +-pi seam 3.0 and -3.0 are only 0.28 rad apart.
        assert!(!is_backward(3.0, -3.0, t));
    }

    #[test]
    fn cut_keeps_the_vertex_that_crosses_the_limit() {
        let p: Vec<Vec3> = (0..6)
            .map(|i| Vec3::new(2.0 * i as f32, 0.0, 0.0))
            .collect();
        assert_eq!(cut_len(&p, 7.0), 5); // 0, 2, 4, 6, 8: 8 m > 7 m
        assert_eq!(cut_len(&p, 100.0), 6);
    }

    /// A hand-made graph: root 0 at the origin facing +x; branch A goes +x (vertices 1, 2),
    /// branch B goes +y (vertex 3). B's leaf has more gain, but it is sideways.
    fn fork() -> (Graph, Vec<f64>) {
        let mut g = Graph::new();
        g.add_vertex(Vec3::ZERO);
        g.add_vertex(Vec3::new(2.0, 0.0, 0.0));
        g.add_vertex(Vec3::new(4.0, 0.0, 0.0));
        g.add_vertex(Vec3::new(0.0, 4.0, 0.0));
        g.connect(0, 1);
        g.connect(1, 2);
        g.connect(0, 3);
        (g, vec![10.0, 100.0, 100.0, 230.0])
    }

    #[test]
    fn scoring_matches_a_hand_computation() {
        let (g, gains) = fork();
        let sp = g.shortest_paths(0);
        let p = ScoreParams {
            length_penalty_per_m: 0.02,
            direction_penalty: 0.0,
            dtw_step_m: 0.2,
        };
        let paths = evaluate_leaves(&g, &sp, &gains, &[false; 4], 0.0, &p);
        assert_eq!(paths.len(), 2);
        let a = 10.0 + 100.0 * (-0.04f64).exp() + 100.0 * (-0.08f64).exp();
        let b = 10.0 + 230.0 * (-0.08f64).exp();
        assert_eq!(paths[0].vertices, vec![0, 1, 2]);
        assert!((paths[0].score - a).abs() < 1e-9);
        assert!((paths[1].score - b).abs() < 1e-9);
        // Without a direction penalty B wins (221.2 > 198.4) ...
        assert_eq!(best(&paths), Some(1));

        // ... with a strong one, the forward branch wins. Hand computation of B's factor:
        let side: Vec<DVec3> = [[0.0, 0.0, 0.0], [0.0, 4.0, 0.0]]
            .iter()
            .map(|v| DVec3::from_array(*v))
            .collect();
        let dd_b = direction_distance(&side, 0.0, 0.2);
        let p2 = ScoreParams {
            direction_penalty: 1.0,
            ..p
        };
        let paths = evaluate_leaves(&g, &sp, &gains, &[false; 4], 0.0, &p2);
        assert!((paths[1].score - b * (-dd_b).exp()).abs() < 1e-9);
        assert_eq!(best(&paths), Some(0));
    }
}
