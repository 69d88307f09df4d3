//! Parameters of the GBPlanner expert, defaulting to the public gbplanner1 mine settings
//! (`gbplanner/config/m100/gbplanner_config.yaml` and the defaults in `params.cpp`).

use serde::{Deserialize, Serialize};

/// RNG streams reserved per planning round: graph build `k` of round `i` samples from stream
/// `64 i + k`, so a round may make at most 63 builds ([`GbConfig::builds_per_round_max`]).
pub const BUILDS_PER_ROUND: u64 = 64;

/// Every tunable of the expert. Defaults are the gbplanner1 m100 (mine) values; where we chose
/// an interpretation, the field's doc says so.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct GbConfig {
    /// Half extents of the local sampling box around the robot, x y z [m]
    /// (`BoundedSpaceParams/Local` min/max: +-15, +-15, +-1).
    pub local_half_extents_m: [f32; 3],
    /// Steepest incline the local box follows [deg] (our addition; 0 gives gbplanner1's
    /// plain box). gbplanner1 samples z uniformly in `robot z + [-1, 1]` m
    /// (`RandomSampler::generate` with `sample_mode: kLocal`); its mine config is made for
    /// level drifts (its global bound even caps z at 0..4 m). Up a ramp that slab leaves the
    /// ramp's axis after 1 m / tan(slope) of planar travel (5.7 m at 10 deg); farther up only
    /// the slab's top still fits between ramp floor and ceiling, so the graph's far vertices
    /// hang low over the ramp floor, the level 0 / -5 deg gain rays hit that floor within a
    /// few metres, the ramp never carries gain, no frontier is recorded at its foot and the
    /// planner reports done below it (mine world: 0.85 coverage, upper level never visited).
    /// We shear the slab into a wedge: at planar distance d from the robot a sample's z lies
    /// within `+-(local_half_extents_m.z + d tan(local_slope_deg))` of the robot's z. At the
    /// robot the box is gbplanner1's; in a level drift floor and ceiling cut the extra height
    /// off (samples must be free), so there it adds at most the headroom the +-1 m slab left
    /// unused; where the tunnel climbs or falls it lets the graph follow. 12 deg covers the mine world's 10 deg incline with a margin for the robot
    /// flying off the ramp's axis; steeper ramps need a larger value.
    pub local_slope_deg: f32,
    /// Extension of the local box within which gain voxels count, x y z [m]
    /// (`Local/min_extension`, `max_extension`: 20, 20, 3). It extends the sampling region
    /// ([`GbConfig::sampling_half_extents_m`]: the local box with its z grown by the
    /// `local_slope_deg` wedge), so vertices up a ramp count the voxels around them.
    pub gain_bound_extension_m: [f32; 3],
    /// Most vertices in the local graph, root included (`num_vertices_max`: 500).
    pub max_vertices: usize,
    /// Most edges in the local graph (`num_edges_max`: 3000).
    pub max_edges: usize,
    /// Most sampling loops per graph (`num_loops_max`: 20000).
    pub max_sampling_loops: usize,
    /// After this many loops with no vertex added the build gives up (`num_loops_cutoff`: 2000).
    pub sampling_loops_cutoff: usize,
    /// Random draws per loop to find a collision-free sample (gbplanner1's `while_thres`: 1000).
    pub sample_attempts_per_loop: usize,
    /// Shortest edge to the nearest vertex [m]; closer samples are dropped (`edge_length_min`: 0.2).
    pub edge_length_min_m: f32,
    /// Longest edge [m]; farther samples are pulled in to this length (`edge_length_max`: 5.0).
    pub edge_length_max_m: f32,
    /// Radius for the extra RRG links to neighbours [m] (`nearest_range`: 3.0).
    pub neighbour_radius_m: f32,
    /// Extra links must be longer than this [m] (`nearest_range_min`: 0.35).
    pub neighbour_range_min_m: f32,
    /// Extra links must be shorter than this [m] (`nearest_range_max`: 5.0).
    pub neighbour_range_max_m: f32,
    /// Robot body size x y z [m] (`RobotParams/size`: 1.1, 1.1, 0.4).
    pub robot_size_m: [f32; 3],
    /// Safety extension added to the body size, x y z [m] (`size_extension`: 0.4 each;
    /// kExtendedBound gives a 1.5 x 1.5 x 0.8 m planning box).
    pub robot_extension_m: [f32; 3],
    /// Full planning box sizes tried in order when no vertex can be added with the extended
    /// box [m] (kRelaxedBound 1.35 x 1.35 x 0.7, then kMinBound 1.2 x 1.2 x 0.6).
    pub relaxed_box_sizes_m: Vec<[f32; 3]>,
    /// Gain rays per revolution in azimuth (360 deg / 5 deg = 72).
    pub gain_azimuth_rays: usize,
    /// Gain ray elevations [deg]. gbplanner1 loops `dv = -fov/2; dv < fov/2; dv += res` with
    /// fov 10 deg and res 5 deg, which gives exactly {-5, 0} (not +5).
    pub gain_elevations_deg: Vec<f32>,
    /// Gain ray range [m] (`SensorParams/VLP16/max_range`: 20).
    pub gain_range_m: f32,
    /// Gain per unknown voxel a ray crosses (`unknown_voxel_gain`: 50).
    pub unknown_voxel_gain: f64,
    /// Gain per free voxel a ray crosses (`free_voxel_gain`: 2).
    pub free_voxel_gain: f64,
    /// Gain per occupied voxel that stops a ray (`occupied_voxel_gain`: 0).
    pub occupied_voxel_gain: f64,
    /// A vertex is a frontier when (unknown voxels x voxel size) / (rays x gain range) reaches
    /// this fraction (`frontier_percentage_threshold`: 0.1; 1440 unknown voxels at defaults).
    pub frontier_unknown_fraction: f64,
    /// Weaker unknown fraction (same measure as `frontier_unknown_fraction`) that still counts
    /// as exploration gain (our choice, 0.005 = 72 unknown voxels at defaults): a local path
    /// whose vertices see this much keeps being flown instead of repositioning or finishing,
    /// and leaves that see this much become global frontiers. In long straight tunnels the
    /// LiDAR (100 m) maps far beyond the 20 m gain rays, so the far ends of the local graph
    /// rarely reach the 10 % frontier fraction although the unknown space lies just beyond.
    pub gain_unknown_fraction: f64,
    /// Path length penalty lambda in `gain * exp(-lambda * distance)` [1/m] (0.02).
    pub path_length_penalty_per_m: f64,
    /// Direction penalty in `exp(-lambda2 * DTW / length^2)` (`path_direction_penalty`: 0.01).
    pub path_direction_penalty: f64,
    /// Resampling step of paths for the DTW comparison [m] (0.2 in rrg.cpp).
    pub dtw_step_m: f32,
    /// Weight of the old exploring direction in its moving average (kAlpha 0.3:
    /// `new = old + (1 - 0.3) * wrap(heading - old)`).
    pub exploring_direction_alpha: f64,
    /// Planar motion needed between exploring-direction updates [m] (kMinDist 0.75).
    pub exploring_direction_step_m: f64,
    /// A best path whose direction is more than this off the exploring direction is
    /// "backward" [deg] (kDiffAngleForwardThres = (pi + pi/3) / 2 = 120 deg).
    pub backward_threshold_deg: f64,
    /// Graph rebuilds (fresh samples) tried when the best path is backward before accepting it
    /// (1; with the box levels bounded by [`BUILDS_PER_ROUND`]).
    pub backward_replans: usize,
    /// The chosen path is cut once its length passes this [m] (`traverse_length_max`: 7).
    pub traverse_length_max_m: f64,
    /// Best paths this short or shorter are not flown [m] (kLenMinMin 0.3).
    pub path_length_min_m: f64,
    /// Global repositioning triggers when this counter of rounds without a local frontier
    /// reaches it (+1 per round without, -1 per round with; the public code uses 4).
    pub global_trigger_rounds: u32,
    /// A new frontier is not added to the global graph within this distance of an existing
    /// global vertex [m] (kRangeCheck 1.0).
    pub frontier_vertex_range_m: f32,
    /// ... nor within this distance of a position the robot planned from [m] (kUpdateRadius 3).
    pub frontier_history_radius_m: f32,
    /// Global frontiers are ranked by `gain * exp(-this * graph distance)` [1/m] (our choice).
    pub global_distance_penalty_per_m: f64,
    /// Radius of the sensor's blind collar [m] (our addition, replacing gbplanner1's blind
    /// initial motion; 0 disables it). When no planning box can leave the root, the unknown
    /// voxels within this planar distance and `blind_collar_band_m` of the sensor are set
    /// free where the fan's edge channel reached past the collar ([`crate::blind`]). 1.7 m:
    /// a 0.4 m box half height leaves the +-15 deg fan's blind zone at 0.4 / tan 15 deg =
    /// 1.49 m, plus one voxel.
    pub blind_collar_radius_m: f32,
    /// Half height of the blind collar around the sensor [m] (0.6: the extended planning
    /// box's 0.4 m half height plus one voxel).
    pub blind_collar_band_m: f32,
    /// Stuck root (our addition; 0 disables): when the robot box fits at none of the box
    /// sizes where the robot is, the round is a straight move, yaw held, to the nearest point
    /// within this distance (one-voxel lattice) where a box is free, and planning resumes
    /// there next round ([`crate::recovery`]) [m] (0.8). Measured: the vehicle stops with its
    /// box in the one-voxel occupied margin of a wall seen late (grazing rays), then no graph
    /// has a root; `combo-turn-decline-side-drift` and `straight` seed 3 reported `done` at
    /// coverage 0.73 and 0.86, and mine seed 7 took a global path from such a root, turned in
    /// place and hit the wall with a corner of its yawed body box (coverage 0.84).
    pub root_recovery_m: f32,
    /// Map frontiers (our addition): before reporting `done`, or when no local path exists,
    /// fly to the best reachable cluster of free voxels bordering unknown space that the
    /// sensor has not passed near (see [`crate::frontier`] for why gbplanner1's gain-only
    /// frontiers lose the far leg of a corner and the head of a ramp).
    pub frontiers: crate::frontier::FrontierConfig,
    /// Occupancy map (Voxblox stand-in): 0.2 m voxels, 50 m rays.
    pub map: voxmap::MapConfig,
}

impl Default for GbConfig {
    fn default() -> Self {
        GbConfig {
            local_half_extents_m: [15.0, 15.0, 1.0],
            local_slope_deg: 12.0,
            gain_bound_extension_m: [20.0, 20.0, 3.0],
            max_vertices: 500,
            max_edges: 3000,
            max_sampling_loops: 20000,
            sampling_loops_cutoff: 2000,
            sample_attempts_per_loop: 1000,
            edge_length_min_m: 0.2,
            edge_length_max_m: 5.0,
            neighbour_radius_m: 3.0,
            neighbour_range_min_m: 0.35,
            neighbour_range_max_m: 5.0,
            robot_size_m: [1.1, 1.1, 0.4],
            robot_extension_m: [0.4, 0.4, 0.4],
            relaxed_box_sizes_m: vec![[1.35, 1.35, 0.7], [1.2, 1.2, 0.6]],
            gain_azimuth_rays: 72,
            gain_elevations_deg: vec![-5.0, 0.0],
            gain_range_m: 20.0,
            unknown_voxel_gain: 50.0,
            free_voxel_gain: 2.0,
            occupied_voxel_gain: 0.0,
            frontier_unknown_fraction: 0.1,
            gain_unknown_fraction: 0.005,
            path_length_penalty_per_m: 0.02,
            path_direction_penalty: 0.01,
            dtw_step_m: 0.2,
            exploring_direction_alpha: 0.3,
            exploring_direction_step_m: 0.75,
            backward_threshold_deg: 120.0,
            backward_replans: 1,
            traverse_length_max_m: 7.0,
            path_length_min_m: 0.3,
            global_trigger_rounds: 4,
            frontier_vertex_range_m: 1.0,
            frontier_history_radius_m: 3.0,
            global_distance_penalty_per_m: 0.02,
            blind_collar_radius_m: 1.7,
            blind_collar_band_m: 0.6,
            root_recovery_m: 0.8,
            frontiers: crate::frontier::FrontierConfig::default(),
            map: voxmap::MapConfig::default(),
        }
    }
}

/// A configuration the planner refuses, naming the field.
#[derive(Debug, thiserror::Error)]
pub enum GbConfigError {
    /// One field is out of range.
    #[error("gbplanner configuration: `{field}` {reason}")]
    Invalid {
        /// The offending field.
        field: &'static str,
        /// What is wrong with it.
        reason: String,
    },
    /// The map configuration is unusable.
    #[error("gbplanner configuration: `map`: {0}")]
    Map(#[from] voxmap::MapError),
}

fn invalid(field: &'static str, reason: impl Into<String>) -> GbConfigError {
    GbConfigError::Invalid {
        field,
        reason: reason.into(),
    }
}

fn all_positive(v: &[f32]) -> bool {
    v.iter().all(|x| *x > 0.0 && x.is_finite())
}

impl GbConfig {
    /// The extended planning box, full size x y z [m] (size + extension).
    pub fn planning_box_m(&self) -> [f32; 3] {
        std::array::from_fn(|i| self.robot_size_m[i] + self.robot_extension_m[i])
    }

    /// The most graph builds one round can make: every box size before and after the blind
    /// collar is cleared, then the backward rebuilds.
    pub fn builds_per_round_max(&self) -> usize {
        2 * (1 + self.relaxed_box_sizes_m.len()) + self.backward_replans
    }

    /// The longest recovery move allowed: the extended box's largest side [m].
    fn recovery_reach_max_m(&self) -> f32 {
        self.planning_box_m().into_iter().fold(0.0, f32::max)
    }

    /// Planning boxes in the order they are tried: extended, then the relaxed levels.
    pub fn box_levels_m(&self) -> Vec<[f32; 3]> {
        std::iter::once(self.planning_box_m())
            .chain(self.relaxed_box_sizes_m.iter().copied())
            .collect()
    }

    /// Half extents of the region the local graph samples in, x y z [m]: the local box, its
    /// z grown by the wedge of `local_slope_deg` out to the box's planar corners.
    pub fn sampling_half_extents_m(&self) -> [f32; 3] {
        let [hx, hy, hz] = self.local_half_extents_m;
        [hx, hy, hz + self.slope_rise_per_m() * hx.hypot(hy)]
    }

    /// tan(`local_slope_deg`): how much the allowed z offset grows per metre of planar
    /// distance from the robot.
    pub fn slope_rise_per_m(&self) -> f32 {
        self.local_slope_deg.to_radians().tan()
    }

    /// Total number of gain rays.
    pub fn gain_rays(&self) -> usize {
        self.gain_azimuth_rays * self.gain_elevations_deg.len()
    }

    /// Checks every field; the planner calls this at construction.
    pub fn validate(&self) -> Result<(), GbConfigError> {
        if !all_positive(&self.local_half_extents_m) {
            return Err(invalid("local_half_extents_m", "must be > 0 on every axis"));
        }
        if !(self.local_slope_deg >= 0.0 && self.local_slope_deg <= 45.0) {
            return Err(invalid("local_slope_deg", "must be in [0, 45] degrees"));
        }
        if !self
            .gain_bound_extension_m
            .iter()
            .all(|x| *x >= 0.0 && x.is_finite())
        {
            return Err(invalid(
                "gain_bound_extension_m",
                "must be >= 0 on every axis",
            ));
        }
        if self.max_vertices < 2 {
            return Err(invalid("max_vertices", "must be at least 2 (root + one)"));
        }
        if self.max_edges < 1 {
            return Err(invalid("max_edges", "must be at least 1"));
        }
        if self.max_sampling_loops == 0 || self.sample_attempts_per_loop == 0 {
            return Err(invalid(
                "max_sampling_loops",
                "and sample_attempts_per_loop must be at least 1",
            ));
        }
        if !(self.edge_length_min_m >= 0.0 && self.edge_length_max_m > self.edge_length_min_m) {
            return Err(invalid(
                "edge_length_max_m",
                "must exceed edge_length_min_m, which must be >= 0",
            ));
        }
        if !(self.neighbour_radius_m > 0.0) {
            return Err(invalid("neighbour_radius_m", "must be > 0"));
        }
        if !(self.neighbour_range_min_m >= 0.0
            && self.neighbour_range_max_m > self.neighbour_range_min_m)
        {
            return Err(invalid(
                "neighbour_range_max_m",
                "must exceed neighbour_range_min_m, which must be >= 0",
            ));
        }
        if !all_positive(&self.robot_size_m) {
            return Err(invalid("robot_size_m", "must be > 0 on every axis"));
        }
        if !self
            .robot_extension_m
            .iter()
            .all(|x| *x >= 0.0 && x.is_finite())
        {
            return Err(invalid("robot_extension_m", "must be >= 0 on every axis"));
        }
        if self.builds_per_round_max() >= BUILDS_PER_ROUND as usize {
            return Err(invalid(
                "backward_replans",
                format!(
                    "and relaxed_box_sizes_m allow {} graph builds per round (each box size \
                     twice, then the backward rebuilds); at most {} fit the per-round RNG streams",
                    self.builds_per_round_max(),
                    BUILDS_PER_ROUND - 1
                ),
            ));
        }
        for b in self.box_levels_m() {
            if !all_positive(&b) {
                return Err(invalid("relaxed_box_sizes_m", "every box must be > 0"));
            }
            if (0..3).any(|i| b[i] > 2.0 * self.local_half_extents_m[i]) {
                return Err(invalid(
                    "robot_size_m",
                    format!(
                        "planning box {b:?} does not fit in the local box of half extents {:?}",
                        self.local_half_extents_m
                    ),
                ));
            }
        }
        if self.gain_azimuth_rays == 0 {
            return Err(invalid("gain_azimuth_rays", "must be at least 1"));
        }
        if self.gain_elevations_deg.is_empty()
            || !self
                .gain_elevations_deg
                .iter()
                .all(|e| *e > -90.0 && *e < 90.0)
        {
            return Err(invalid(
                "gain_elevations_deg",
                "needs at least one elevation, each in (-90, 90)",
            ));
        }
        if !(self.gain_range_m > 0.0 && self.gain_range_m.is_finite()) {
            return Err(invalid("gain_range_m", "must be > 0"));
        }
        for (field, v) in [
            ("unknown_voxel_gain", self.unknown_voxel_gain),
            ("free_voxel_gain", self.free_voxel_gain),
            ("occupied_voxel_gain", self.occupied_voxel_gain),
            ("path_length_penalty_per_m", self.path_length_penalty_per_m),
            ("path_direction_penalty", self.path_direction_penalty),
            (
                "global_distance_penalty_per_m",
                self.global_distance_penalty_per_m,
            ),
            ("path_length_min_m", self.path_length_min_m),
        ] {
            if !(v >= 0.0 && v.is_finite()) {
                return Err(invalid(field, "must be finite and >= 0"));
            }
        }
        if !(self.frontier_unknown_fraction > 0.0 && self.frontier_unknown_fraction <= 1.0) {
            return Err(invalid("frontier_unknown_fraction", "must be in (0, 1]"));
        }
        if !(self.gain_unknown_fraction > 0.0
            && self.gain_unknown_fraction <= self.frontier_unknown_fraction)
        {
            return Err(invalid(
                "gain_unknown_fraction",
                "must be in (0, frontier_unknown_fraction]",
            ));
        }
        if !(self.dtw_step_m > 0.0) {
            return Err(invalid("dtw_step_m", "must be > 0"));
        }
        if !(self.exploring_direction_alpha >= 0.0 && self.exploring_direction_alpha < 1.0) {
            return Err(invalid("exploring_direction_alpha", "must be in [0, 1)"));
        }
        if !(self.exploring_direction_step_m > 0.0) {
            return Err(invalid("exploring_direction_step_m", "must be > 0"));
        }
        if !(self.backward_threshold_deg > 0.0 && self.backward_threshold_deg <= 180.0) {
            return Err(invalid("backward_threshold_deg", "must be in (0, 180]"));
        }
        if !(self.traverse_length_max_m > self.path_length_min_m) {
            return Err(invalid(
                "traverse_length_max_m",
                "must exceed path_length_min_m",
            ));
        }
        if self.global_trigger_rounds == 0 {
            return Err(invalid("global_trigger_rounds", "must be at least 1"));
        }
        if !(self.frontier_vertex_range_m >= 0.0 && self.frontier_history_radius_m >= 0.0) {
            return Err(invalid(
                "frontier_vertex_range_m",
                "and frontier_history_radius_m must be >= 0",
            ));
        }
        if !(self.blind_collar_radius_m >= 0.0
            && self.blind_collar_radius_m <= self.local_half_extents_m[0]
            && self.blind_collar_band_m >= 0.0
            && self.blind_collar_band_m <= self.sampling_half_extents_m()[2])
        {
            return Err(invalid(
                "blind_collar_radius_m",
                "and blind_collar_band_m must be >= 0 and fit in the local box",
            ));
        }
        let f = &self.frontiers;
        if f.enabled {
            if !(f.retire_radius_m > 0.0 && f.retire_radius_m.is_finite()) {
                return Err(invalid("frontiers.retire_radius_m", "must be > 0"));
            }
            if !(f.view_radius_m > 0.0 && f.view_radius_m < f.retire_radius_m) {
                return Err(invalid(
                    "frontiers.view_radius_m",
                    "must be > 0 and below frontiers.retire_radius_m (arrival must retire the view)",
                ));
            }
            if !(f.lattice_m >= self.map.voxel_m && f.lattice_m.is_finite()) {
                return Err(invalid(
                    "frontiers.lattice_m",
                    "must be at least one map voxel and finite",
                ));
            }
            let thinnest = self
                .box_levels_m()
                .iter()
                .flatten()
                .copied()
                .fold(f32::INFINITY, f32::min);
            if f.lattice_m > thinnest {
                return Err(invalid(
                    "frontiers.lattice_m",
                    format!(
                        "must not exceed the thinnest planning box side ({thinnest} m), so that a \
                         lattice step sweeps only the union of its two boxes"
                    ),
                ));
            }
            if f.min_cluster_voxels == 0 || f.max_nodes == 0 {
                return Err(invalid(
                    "frontiers.min_cluster_voxels",
                    "and frontiers.max_nodes must be at least 1",
                ));
            }
            if !(f.distance_penalty_per_m >= 0.0 && f.distance_penalty_per_m.is_finite()) {
                return Err(invalid(
                    "frontiers.distance_penalty_per_m",
                    "must be finite and >= 0",
                ));
            }
            if !(f.trail_step_m > 0.0 && f.trail_step_m.is_finite()) {
                return Err(invalid("frontiers.trail_step_m", "must be > 0"));
            }
            if !(f.view_radius_m + f.trail_step_m < f.retire_radius_m) {
                return Err(invalid(
                    "frontiers.trail_step_m",
                    "plus frontiers.view_radius_m must stay below frontiers.retire_radius_m",
                ));
            }
        }
        if !(self.root_recovery_m >= 0.0 && self.root_recovery_m <= self.recovery_reach_max_m()) {
            return Err(invalid(
                "root_recovery_m",
                format!(
                    "must be >= 0 and at most {} m (the robot box's largest side: a recovery \
                     move is a step out of the wall margin, not a flight)",
                    self.recovery_reach_max_m()
                ),
            ));
        }
        self.map.validate()?;
        Ok(())
    }
}
