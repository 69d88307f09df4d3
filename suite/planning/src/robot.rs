//! The robot's collision box, the one definition the simulator's collision test and the
//! planners' clearance checks share.

use serde::{Deserialize, Serialize};

/// The robot's collision box, centred on the body origin and yawed with it.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RobotBox {
    /// Full size along body x, y, z [m]; the paper's training robot is 1.4 x 1.4 x 0.5.
    pub size_m: [f64; 3],
}

impl Default for RobotBox {
    fn default() -> Self {
        RobotBox {
            size_m: [1.4, 1.4, 0.5],
        }
    }
}
