//! Map parameters (`MapConfig`) with their defaults from GBPlanner's public mine settings,
//! and the error a bad configuration gives (`MapError`).

use serde::{Deserialize, Serialize};

/// Parameters of the occupancy map. Defaults follow gbplanner1's Voxblox settings (see
/// `paper-notes.md`, "GBPlanner expert").
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct MapConfig {
    /// Edge length of one voxel [m]. gbplanner1 / Voxblox: 0.2. Must be in (0.01, 2].
    pub voxel_m: f32,
    /// Integration range [m]. A return within it clears the voxels up to it and marks its
    /// voxel occupied; a return beyond it (or a ray without a return, given as a far point)
    /// only clears the voxels up to `max_ray_m` along its direction. gbplanner1: 50.
    pub max_ray_m: f32,
    /// Dilation of every hit [voxels]: the voxels within this Chebyshev distance of a hit
    /// voxel (the 3 x 3 x 3 cube for 1) are occupied too. Default 1, the notes' reading of
    /// gbplanner1: a TSDF with truncation 0.4 m (two voxels) whose voxels count as occupied
    /// when their centre is within one voxel of a surface, on either side of it. 0 marks the
    /// hit voxel only. At most 3.
    pub occupied_margin_voxels: u32,
    /// How a scan's rays are integrated (see [`Integration`]). Default `exact`; gbplanner1's
    /// Voxblox runs `fast`.
    #[serde(skip_serializing_if = "Integration::is_exact")]
    pub integration: Integration,
    /// `fast` integration only: a point is not integrated when an earlier point of the same
    /// half scan, of the same kind (a return within `max_ray_m`, or one beyond it), lies in
    /// the same cell of a lattice this many times finer than the voxels (cells taken within
    /// each voxel, so the two share their voxel). Voxblox's `start_voxel_subsampling_factor`,
    /// default 2 (gbplanner1 keeps it). In [1, 16].
    #[serde(skip_serializing_if = "is_default_subsampling")]
    pub fast_start_subsampling: f32,
    /// `fast` integration only: a ray, walked from its return back to the sensor, stops once
    /// more than this many consecutive voxels of it were visited by earlier rays of the same
    /// half scan. Voxblox's `max_consecutive_ray_collisions`, default 2 (gbplanner1 keeps it).
    #[serde(skip_serializing_if = "is_default_collisions")]
    pub fast_max_consecutive_collisions: u32,
}

/// How [`crate::VoxelMap::integrate`] walks a scan's rays.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Integration {
    /// Every voxel of every ray, from the sensor to the return: the map does not depend on the
    /// order of rays or scans. The default, and what the suite's baselines were measured with.
    #[default]
    Exact,
    /// Voxblox's fast integrator, the method gbplanner1's mine configuration runs (`method:
    /// "fast"` in its `voxblox_sim_config.yaml`): each half of a scan (points in their order)
    /// skips a point whose cell of a finer lattice an earlier point of its kind started in
    /// (`fast_start_subsampling`), and walks each ray from its return back towards the sensor,
    /// stopping once more than `fast_max_consecutive_collisions` consecutive voxels were
    /// already visited by the half's earlier rays. Free space near the sensor is carved by the
    /// first rays through it only, so the map depends on the order of points (deterministically)
    /// and keeps some voxels unknown that `exact` frees. Voxblox's sets are approximate hashes
    /// shared by its threads; these are exact and per half, so the map does not depend on the
    /// thread count.
    Fast,
}

impl Integration {
    fn is_exact(&self) -> bool {
        *self == Integration::Exact
    }
}

const DEFAULT_START_SUBSAMPLING: f32 = 2.0;
const DEFAULT_MAX_CONSECUTIVE_COLLISIONS: u32 = 2;

fn is_default_subsampling(f: &f32) -> bool {
    *f == DEFAULT_START_SUBSAMPLING
}

fn is_default_collisions(n: &u32) -> bool {
    *n == DEFAULT_MAX_CONSECUTIVE_COLLISIONS
}

impl Default for MapConfig {
    fn default() -> Self {
        MapConfig {
            voxel_m: 0.2,
            max_ray_m: 50.0,
            occupied_margin_voxels: 1,
            integration: Integration::Exact,
            fast_start_subsampling: DEFAULT_START_SUBSAMPLING,
            fast_max_consecutive_collisions: DEFAULT_MAX_CONSECUTIVE_COLLISIONS,
        }
    }
}

/// Largest accepted `occupied_margin_voxels`.
const MAX_MARGIN_VOXELS: u32 = 3;

impl MapConfig {
    /// Checks every field; NaN is rejected along with out-of-range values.
    pub fn validate(&self) -> Result<(), MapError> {
        if !(self.voxel_m > 0.01 && self.voxel_m <= 2.0) {
            return Err(MapError::InvalidConfig {
                field: "voxel_m",
                value: f64::from(self.voxel_m),
                reason: "must be in (0.01, 2] m",
            });
        }
        if !(self.max_ray_m > 0.0 && self.max_ray_m.is_finite()) {
            return Err(MapError::InvalidConfig {
                field: "max_ray_m",
                value: f64::from(self.max_ray_m),
                reason: "must be positive and finite",
            });
        }
        if self.occupied_margin_voxels > MAX_MARGIN_VOXELS {
            return Err(MapError::InvalidConfig {
                field: "occupied_margin_voxels",
                value: f64::from(self.occupied_margin_voxels),
                reason: "must be at most 3",
            });
        }
        if !(self.fast_start_subsampling >= 1.0 && self.fast_start_subsampling <= 16.0) {
            return Err(MapError::InvalidConfig {
                field: "fast_start_subsampling",
                value: f64::from(self.fast_start_subsampling),
                reason: "must be in [1, 16]",
            });
        }
        Ok(())
    }
}

/// Why a map could not be built.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum MapError {
    /// A configuration field is out of range.
    #[error("map configuration: {field} = {value}: {reason}")]
    InvalidConfig {
        /// Name of the field, as in the YAML/JSON.
        field: &'static str,
        /// The rejected value.
        value: f64,
        /// What the field must satisfy.
        reason: &'static str,
    },
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn defaults_are_valid_and_match_the_notes() {
        let cfg = MapConfig::default();
        cfg.validate().unwrap();
        assert_eq!(cfg.voxel_m, 0.2);
        assert_eq!(cfg.max_ray_m, 50.0);
        assert_eq!(cfg.occupied_margin_voxels, 1);
    }

    #[test]
    fn bad_values_are_rejected_with_their_field() {
        for (cfg, field) in [
            (
                MapConfig {
                    voxel_m: 0.0,
                    ..MapConfig::default()
                },
                "voxel_m",
            ),
            (
                MapConfig {
                    voxel_m: 0.01,
                    ..MapConfig::default()
                },
                "voxel_m",
            ),
            (
                MapConfig {
                    voxel_m: 2.5,
                    ..MapConfig::default()
                },
                "voxel_m",
            ),
            (
                MapConfig {
                    voxel_m: f32::NAN,
                    ..MapConfig::default()
                },
                "voxel_m",
            ),
            (
                MapConfig {
                    max_ray_m: 0.0,
                    ..MapConfig::default()
                },
                "max_ray_m",
            ),
            (
                MapConfig {
                    max_ray_m: f32::NAN,
                    ..MapConfig::default()
                },
                "max_ray_m",
            ),
            (
                MapConfig {
                    max_ray_m: f32::INFINITY,
                    ..MapConfig::default()
                },
                "max_ray_m",
            ),
            (
                MapConfig {
                    occupied_margin_voxels: 4,
                    ..MapConfig::default()
                },
                "occupied_margin_voxels",
            ),
            (
                MapConfig {
                    fast_start_subsampling: 0.5,
                    ..MapConfig::default()
                },
                "fast_start_subsampling",
            ),
            (
                MapConfig {
                    fast_start_subsampling: f32::NAN,
                    ..MapConfig::default()
                },
                "fast_start_subsampling",
            ),
            (
                MapConfig {
                    fast_start_subsampling: 17.0,
                    ..MapConfig::default()
                },
                "fast_start_subsampling",
            ),
        ] {
            match cfg.validate() {
                Err(MapError::InvalidConfig { field: f, .. }) => assert_eq!(f, field),
                Ok(()) => panic!("{cfg:?} accepted"),
            }
        }
        assert!(
            MapConfig {
                voxel_m: 2.0,
                ..MapConfig::default()
            }
            .validate()
            .is_ok()
        );
    }

    /// The integration method reads as gbplanner1's Voxblox names it; the defaults are not
    /// written out (so the configuration recorded with a default run is what it was before
    /// the method existed).
    #[test]
    fn the_integration_method_reads_by_name_and_defaults_stay_unwritten() {
        let cfg: MapConfig = serde_json::from_str(r#"{"integration": "fast"}"#).unwrap();
        assert_eq!(cfg.integration, Integration::Fast);
        assert_eq!(cfg.fast_start_subsampling, 2.0);
        assert_eq!(cfg.fast_max_consecutive_collisions, 2);
        assert!(serde_json::from_str::<MapConfig>(r#"{"integration": "merged"}"#).is_err());
        assert_eq!(
            serde_json::to_string(&MapConfig::default()).unwrap(),
            r#"{"voxel_m":0.2,"max_ray_m":50.0,"occupied_margin_voxels":1}"#
        );
        let written = serde_json::to_string(&cfg).unwrap();
        assert!(written.contains(r#""integration":"fast""#), "{written}");
        assert_eq!(serde_json::from_str::<MapConfig>(&written).unwrap(), cfg);
    }

    #[test]
    fn serde_fills_defaults_and_rejects_unknown_fields() {
        let cfg: MapConfig = serde_json::from_str(r#"{"voxel_m": 0.1}"#).unwrap();
        assert_eq!(cfg.voxel_m, 0.1);
        assert_eq!(cfg.max_ray_m, 50.0);
        assert!(serde_json::from_str::<MapConfig>(r#"{"voxel": 0.1}"#).is_err());
        let err = MapConfig {
            voxel_m: 3.0,
            ..MapConfig::default()
        }
        .validate()
        .unwrap_err();
        assert_eq!(
            err.to_string(),
            "map configuration: voxel_m = 3: must be in (0.01, 2] m"
        );
    }
}
