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
}

impl Default for MapConfig {
    fn default() -> Self {
        MapConfig {
            voxel_m: 0.2,
            max_ray_m: 50.0,
            occupied_margin_voxels: 1,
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
