//! The LBPlanner as a [`planning::Planner`]: the last three scans → range images → the ONNX policy →
//! the octant choice → a 2 m path. No map, no collision check, no memory beyond the last
//! chosen direction (as in the paper).

use std::path::Path;
use std::time::Instant;

use planning::{Observation, Plan, PlanError, Planner, wrap_angle};
use serde::{Deserialize, Serialize};

use crate::choice::{choose, path_2m};
use crate::policy::{Backend, COLS, INPUT_LEN, ModelError, OnnxPolicy, ROWS};
use crate::range_image::{ConfigError, RangeImageConfig, WINDOW_LEN, Window};

/// Policy parameters. The paper gives no threshold; ours is documented at the field.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct LbConfig {
    /// Below this best forward score the policy turns to the best backward octant. 0.25 is the
    /// midpoint between a non-viable octant's label (0) and the lowest viable label (0.5).
    pub threshold: f32,
    /// Length of each planned path [m] (the paper's 2 m).
    pub path_length_m: f64,
    /// Range-image geometry (must give the network's 16 × 90 × 3 input).
    pub range_image: RangeImageConfig,
}

impl Default for LbConfig {
    fn default() -> Self {
        LbConfig {
            threshold: 0.25,
            path_length_m: 2.0,
            range_image: RangeImageConfig::default(),
        }
    }
}

/// Why an `LbPlanner` could not be built.
#[derive(Debug, thiserror::Error)]
pub enum LbError {
    /// A field out of range.
    #[error("lb planner configuration: `{field}` {reason}")]
    Config {
        /// The offending field (`range_image.<field>` for the projection's own).
        field: String,
        /// What the field must satisfy.
        reason: String,
    },
    /// The model file.
    #[error(transparent)]
    Model(#[from] ModelError),
}

impl LbConfig {
    /// Checks every field.
    pub fn validate(&self) -> Result<(), LbError> {
        let bad = |field: &str, reason: String| {
            Err(LbError::Config {
                field: field.to_string(),
                reason,
            })
        };
        if !(self.threshold.is_finite() && (0.0..=1.0).contains(&self.threshold)) {
            return bad(
                "threshold",
                format!("must be in [0, 1], found {}", self.threshold),
            );
        }
        if !(self.path_length_m > 0.0 && self.path_length_m.is_finite()) {
            return bad(
                "path_length_m",
                format!("must be finite and > 0, found {}", self.path_length_m),
            );
        }
        self.range_image.validate().map_err(LbError::from)?;
        let ri = &self.range_image;
        for (field, found, needed) in [
            ("range_image.rows", ri.rows, ROWS),
            ("range_image.cols", ri.cols, COLS),
            ("range_image.window", ri.window, WINDOW_LEN),
        ] {
            if found != needed {
                return bad(
                    field,
                    format!(
                        "must be {needed} for the network ({ROWS} rows x {COLS} columns x \
                         {WINDOW_LEN} scans), found {found}"
                    ),
                );
            }
        }
        Ok(())
    }
}

impl From<ConfigError> for LbError {
    fn from(e: ConfigError) -> Self {
        LbError::Config {
            field: format!("range_image.{}", e.field),
            reason: e.reason,
        }
    }
}

/// The learned policy flying on its own.
#[derive(Debug)]
pub struct LbPlanner {
    config: LbConfig,
    policy: OnnxPolicy,
    window: Window,
    /// Last chosen direction as a world azimuth [rad]; `None` before the first plan (then the
    /// robot's heading counts as the last direction).
    last_direction_world_rad: Option<f64>,
    input: Vec<f32>,
}

impl LbPlanner {
    /// Loads `model` on `backend` and checks `config`.
    pub fn new(config: LbConfig, model: &Path, backend: Backend) -> Result<Self, LbError> {
        let policy = OnnxPolicy::load(model, backend)?;
        Self::with_policy(config, policy)
    }

    /// Wraps an already loaded policy.
    pub fn with_policy(config: LbConfig, policy: OnnxPolicy) -> Result<Self, LbError> {
        config.validate()?;
        let window = Window::new(config.range_image.clone())?;
        Ok(LbPlanner {
            config,
            policy,
            window,
            last_direction_world_rad: None,
            input: vec![0.0; INPUT_LEN],
        })
    }

    /// The loaded policy.
    pub fn policy(&self) -> &OnnxPolicy {
        &self.policy
    }
}

impl Planner for LbPlanner {
    fn plan(&mut self, obs: &Observation<'_>) -> Result<Plan, PlanError> {
        let t0 = Instant::now();
        // The harness hands over the last scans, newest first (its `scans_in_observation`, 3 by
        // default): the window is those, not a second copy kept through `observe`.
        self.window.fill(obs.scans);
        self.window.stack_into(&obs.pose, &mut self.input);
        let t1 = Instant::now();
        let out = self
            .policy
            .infer(&self.input)
            .map_err(|e| PlanError::Internal(e.to_string()))?;
        let t2 = Instant::now();
        let last_body = self
            .last_direction_world_rad
            .map_or(0.0, |w| wrap_angle(w - obs.pose.yaw_rad));
        let choice = choose(&out.scores, &out.offsets, last_body, self.config.threshold)?;
        let path = path_2m(&obs.pose, &choice, self.config.path_length_m)?;
        self.last_direction_world_rad = Some(wrap_angle(obs.pose.yaw_rad + choice.azimuth_rad));
        let t3 = Instant::now();
        let mut plan = Plan::path(path);
        plan.octant_scores = Some(out.scores);
        let secs = |a: Instant, b: Instant| (b - a).as_secs_f64();
        plan.stats.insert("projection_s".into(), secs(t0, t1));
        plan.stats.insert("inference_s".into(), secs(t1, t2));
        plan.stats.insert("choice_s".into(), secs(t2, t3));
        plan.stats
            .insert("octant".into(), choice.octant.index() as f64);
        plan.stats
            .insert("forward".into(), if choice.forward { 1.0 } else { 0.0 });
        Ok(plan)
    }

    fn reset(&mut self) {
        self.window.clear();
        self.last_direction_world_rad = None;
    }

    fn name(&self) -> &str {
        "lb"
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn bad_configs_name_their_field() {
        assert!(LbConfig::default().validate().is_ok());
        let field_of = |config: LbConfig| match config.validate() {
            Err(LbError::Config { field, .. }) => field,
            other => panic!("expected a config error, got {other:?}"),
        };
        assert_eq!(
            field_of(LbConfig {
                threshold: 1.5,
                ..LbConfig::default()
            }),
            "threshold"
        );
        assert_eq!(
            field_of(LbConfig {
                path_length_m: 0.0,
                ..LbConfig::default()
            }),
            "path_length_m"
        );
        let mut wide = LbConfig::default();
        wide.range_image.cols = 180;
        assert_eq!(field_of(wide), "range_image.cols");
        let mut nan = LbConfig::default();
        nan.range_image.max_range_m = f64::NAN;
        assert_eq!(field_of(nan), "range_image.max_range_m");
    }
}
