//! What one planning round of the expert did and where its time went: the round's kind
//! ([`PlanKind`]) and its figures ([`IterationTiming`], the `stats` of every plan).

use std::collections::BTreeMap;

use serde::{Deserialize, Serialize};

use crate::FrontierSearchStats;

/// Where one planning round spent its time (wall clock, diagnostics only; no decision uses it).
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
pub struct IterationTiming {
    /// Map snapshots (dense copies + summed-area tables) [s].
    pub snapshot_s: f64,
    /// Graph building, collision checks included [s].
    pub graph_build_s: f64,
    /// Sampling loops of this round's graph builds.
    pub sampling_loops: usize,
    /// Box checks on samples in those builds.
    pub sample_checks: usize,
    /// Swept-box checks on edges in those builds.
    pub edge_checks: usize,
    /// Volumetric gain of local vertices [s].
    pub gain_s: f64,
    /// Dijkstra and path scoring [s].
    pub scoring_s: f64,
    /// Global graph upkeep: frontier re-evaluation, insertion, repositioning search [s].
    pub global_s: f64,
    /// Map-frontier search (extraction, clustering, lattice search) [s]; 0 when not run.
    pub map_frontier_s: f64,
    /// The whole round [s].
    pub total_s: f64,
    /// Vertices of the local graph that was scored.
    pub graph_vertices: usize,
    /// Edges of that graph.
    pub graph_edges: usize,
    /// Graph builds this round (relaxed boxes and backward replans add builds).
    pub graph_builds: usize,
    /// Allocated map blocks.
    pub map_blocks: usize,
    /// Vertices of the global graph.
    pub global_vertices: usize,
    /// Frontiers left in the global graph.
    pub global_frontiers: usize,
    /// Most unknown voxels any local vertex's rays saw.
    pub max_vertex_unknown: u32,
    /// Most unknown voxels any vertex of the chosen local path saw.
    pub best_path_unknown: u32,
    /// The map-frontier search of this round, if one ran.
    pub map_frontier: Option<FrontierSearchStats>,
    /// Unknown voxels of the sensor's blind collar set free this round ([`blind`]).
    pub collar_cleared_voxels: usize,
    /// Length of this round's recovery move [m] ([`recovery`]); 0 when there was none.
    pub recovery_m: f64,
    /// Which planning box the recovery move freed (0 = extended, then the relaxed sizes).
    pub recovery_box_level: usize,
}

impl IterationTiming {
    /// The figures by name, for `Plan::stats` (times in seconds, `_s` suffix).
    pub fn stats(&self) -> BTreeMap<String, f64> {
        [
            ("snapshot_s", self.snapshot_s),
            ("graph_build_s", self.graph_build_s),
            ("sampling_loops", self.sampling_loops as f64),
            ("sample_checks", self.sample_checks as f64),
            ("edge_checks", self.edge_checks as f64),
            ("gain_s", self.gain_s),
            ("scoring_s", self.scoring_s),
            ("global_s", self.global_s),
            ("total_s", self.total_s),
            ("graph_vertices", self.graph_vertices as f64),
            ("graph_edges", self.graph_edges as f64),
            ("graph_builds", self.graph_builds as f64),
            ("map_blocks", self.map_blocks as f64),
            ("global_vertices", self.global_vertices as f64),
            ("global_frontiers", self.global_frontiers as f64),
            ("max_vertex_unknown", f64::from(self.max_vertex_unknown)),
            ("best_path_unknown", f64::from(self.best_path_unknown)),
        ]
        .into_iter()
        .chain(
            (self.collar_cleared_voxels > 0)
                .then_some(("collar_cleared_voxels", self.collar_cleared_voxels as f64)),
        )
        .chain(
            (self.recovery_m > 0.0)
                .then_some([
                    ("recovery_m", self.recovery_m),
                    ("recovery_box_level", self.recovery_box_level as f64),
                ])
                .into_iter()
                .flatten(),
        )
        .chain(self.map_frontier.iter().flat_map(|f| {
            std::iter::once(("map_frontier_s", self.map_frontier_s)).chain(f.stats())
        }))
        .map(|(k, v)| (k.to_string(), v))
        .collect()
    }
}

/// What kind of path the last round returned.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum PlanKind {
    /// Best local path, forward.
    LocalForward,
    /// Best local path, backward (no forward alternative after replanning).
    LocalBackward,
    /// Repositioning through the global graph.
    Global,
    /// Flying to view a map frontier (free voxels bordering unknown space; [`frontier`]).
    MapFrontier,
    /// A short move out of the occupied margin: no box fitted where the robot stopped
    /// ([`recovery`]).
    Recovery,
    /// Exploration complete.
    Done,
    /// No path at all (an error was returned).
    Failed,
}
