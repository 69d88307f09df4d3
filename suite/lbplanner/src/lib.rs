//! The learned exploration policy (LBPlanner): range images from a window of scans, octant
//! labels (with augmentation) from an expert's candidate paths, the ONNX policy run through
//! `ort`, the choice, and the planner that flies them.
//!
//! # Conventions (one place for all of them)
//!
//! **Frame.** Everything a policy sees is in the *current* gravity-aligned body frame
//! ([`planning::Pose`]): x forward, y left, z up. Older scans are re-expressed in it
//! (`scan.pose.world_from_body`, then `current.body_from_world`).
//!
//! **Azimuth** `a` is counter-clockwise (left positive) from body +x, in `[-pi, pi)`; the
//! **elevation** `e` is up-positive from the horizontal plane.
//!
//! **Columns (edge convention).** With `cols` columns of width `w = 360 / cols` deg (90 x
//! 4 deg by default), column `c` covers azimuth `[c * w - 180, (c + 1) * w - 180)` deg. So column
//! 0 starts directly behind the robot, columns grow counter-clockwise, and straight ahead
//! (azimuth 0) is the *left edge* of column 45: columns 45..90 see the left half, 0..45 the right
//! half, and the image is mirror-symmetric about the heading (column `c` <-> `89 - c`). Azimuth
//! +180 deg is the same direction as -180 deg and falls in column 0. See
//! [`range_image::column_of_azimuth`].
//!
//! **Rows.** Row `r` is the laser at elevation `elevation_min_deg + r * spacing` (row 0 = the
//! lowest laser, -15 deg; 2 deg apart by default). A point goes to the nearest laser row; points
//! more than half a row outside `[elevation_min_deg, elevation_max_deg]` are dropped.
//!
//! **Rolling.** [`RangeImage::roll_columns`]`(k)` moves column `c` to column `c + k` (mod
//! `cols`): it is the image of the scene rotated by `+k * w` deg (counter-clockwise) about the
//! body's vertical axis. Augmentation rolls the images by `k` and rotates the candidate paths by
//! the same `+k * w` about the robot's vertical axis, so images and labels stay consistent.
//!
//! **Octants.** Axis `k` (0..8) points at azimuth `k * 45` deg (axis 0 straight ahead, axis 2
//! left, axis 4 behind, axis 6 right). A direction belongs to the octant whose axis is nearest
//! (within `+-pi/8`). Offsets are `[azimuth - axis_k (wrapped), elevation]` in radians.
//!
//! **Units.** Angles in code are radians (`_rad`); degrees appear only in configuration
//! (`_deg`). Range-image values are dimensionless: nearest range / `max_range_m`, 1.0 = no
//! return.

pub mod choice;
mod fast_atan;
pub mod labels;
pub mod model_info;
pub mod planner;
pub mod policy;
pub mod range_image;
mod ray_table;

pub use choice::{Choice, ChoiceError, choose, is_forward, path_2m};
pub use labels::{
    Augmented, CandidateRecord, LabelConfig, LabelError, OCTANTS, Octant, OctantLabels, augment,
    augment_records, candidate_direction, candidate_records, label, label_records,
    rotate_candidates,
};
pub use model_info::{ModelInfo, TensorInfo, model_info};
pub use planner::{LbConfig, LbError, LbPlanner};
pub use policy::{
    Backend, Heads, ModelError, OnnxPolicy, PINNED_TRACT_ISA, PolicyOutputs, pin_tract_kernels,
};
pub use range_image::{
    ConfigError, Projector, RangeImage, RangeImageConfig, WINDOW_LEN, Window, column_of_azimuth,
    project, row_of_elevation,
};
