//! The policy network: a strided convolutional encoder over the 3-scan range-image stack and
//! three heads (octant scores, octant offsets, reconstruction of the input), as `burn` modules.
//!
//! Shapes (batch `b`): input `[b, 3, 16, 90]`; `scores` `[b, 8]` in (0, 1); `offsets`
//! `[b, 8, 2]` (azimuth within ±π/8, elevation within ±π/4, radians); `reconstruction`
//! `[b, 3, 16, 90]` in (0, 1). The paper gives no layer sizes (paper-notes: "choose, document");
//! ours are chosen to land near its 160k weights and few hundred thousand float operations:
//!
//! | layer | output | weights |
//! |---|---|---|
//! | conv 3×3 stride 2, 3 → 4 channels, circular in azimuth | 4 × 8 × 45 | 112 |
//! | conv 3×3 stride 2, 4 → 8 channels, circular in azimuth | 8 × 4 × 23 | 296 |
//! | dense 736 → 128 (features) | 128 | 94,336 |
//! | dense 128 → 8, sigmoid (scores) | 8 | 1,032 |
//! | dense 128 → 8, tanh · π/8 (azimuth offsets) | 8 | 1,032 |
//! | dense 128 → 8, tanh · π/4 (elevation offsets) | 8 | 1,032 |
//! | dense 128 → 3 × 8 × 23, nearest ×2 rows ×4 columns, crop 90, sigmoid (reconstruction) | 3 × 16 × 90 | 71,208 |
//!
//! Azimuth is circular (column 89 neighbours column 0), so the convolutions pad the azimuth axis
//! with the opposite edge's columns and the elevation axis with zeros.

use std::f32::consts::PI;

use burn::module::Module;
use burn::nn::conv::{Conv2d, Conv2dConfig};
use burn::nn::{Linear, LinearConfig, PaddingConfig2d};
use burn::tensor::activation::{relu, sigmoid, tanh};
use burn::tensor::{Device, Tensor};
use lbplanner::OCTANTS;
use lbplanner::WINDOW_LEN;
use lbplanner::policy::{COLS, ROWS};
use serde::{Deserialize, Serialize};

use crate::LearnError;

/// Bound of the azimuth offset output (radians): half an octant.
pub const AZIMUTH_OFFSET_BOUND_RAD: f32 = PI / 8.0;
/// Bound of the elevation offset output (radians).
pub const ELEVATION_OFFSET_BOUND_RAD: f32 = PI / 4.0;

/// Layer sizes of the policy network. Defaults are ours (the paper gives none); see the module
/// docs for the resulting shapes and weight counts.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct NetConfig {
    /// Output channels of the first convolution (3×3, stride 2).
    pub conv1_channels: usize,
    /// Output channels of the second convolution (3×3, stride 2).
    pub conv2_channels: usize,
    /// Width of the shared feature vector the three heads read.
    pub features: usize,
    /// Channels of the reconstruction's coarse grid before nearest upsampling (must be the
    /// window length: one channel per scan).
    pub decoder_channels: usize,
}

impl Default for NetConfig {
    fn default() -> Self {
        Self {
            conv1_channels: 4,
            conv2_channels: 8,
            features: 128,
            decoder_channels: WINDOW_LEN,
        }
    }
}

/// Rows and columns after the first and second strided convolution.
const CONV1_HW: [usize; 2] = [conv_out(ROWS), conv_out(COLS)];
const CONV2_HW: [usize; 2] = [conv_out(CONV1_HW[0]), conv_out(CONV1_HW[1])];
/// Upsampling factors of the reconstruction head (coarse grid = `CONV1_HW`).
const UP_ROWS: usize = ROWS / CONV1_HW[0];
const UP_COLS: usize = 4;

/// Output length of a 3-wide, stride-2 convolution with one cell of padding on each side.
const fn conv_out(n: usize) -> usize {
    (n + 2 - 3) / 2 + 1
}

impl NetConfig {
    /// Checks the sizes and builds a network with weights drawn from the device's generator
    /// (seed it with `device.seed(n)` first for a reproducible network).
    pub fn init(&self, device: &Device) -> Result<PolicyNet, LearnError> {
        for (name, value) in [
            ("conv1_channels", self.conv1_channels),
            ("conv2_channels", self.conv2_channels),
            ("features", self.features),
        ] {
            if value == 0 {
                return Err(LearnError::Config {
                    field: name,
                    reason: "must be at least 1".into(),
                });
            }
        }
        if self.decoder_channels != WINDOW_LEN {
            return Err(LearnError::Config {
                field: "decoder_channels",
                reason: format!(
                    "must equal the window length {WINDOW_LEN}, found {}",
                    self.decoder_channels
                ),
            });
        }
        let conv = |c_in, c_out| {
            Conv2dConfig::new([c_in, c_out], [3, 3])
                .with_stride([2, 2])
                .with_padding(PaddingConfig2d::Explicit(1, 0, 1, 0))
                .init(device)
        };
        let flat = self.conv2_channels * CONV2_HW[0] * CONV2_HW[1];
        Ok(PolicyNet {
            conv1: conv(WINDOW_LEN, self.conv1_channels),
            conv2: conv(self.conv1_channels, self.conv2_channels),
            features: LinearConfig::new(flat, self.features).init(device),
            scores: LinearConfig::new(self.features, OCTANTS).init(device),
            azimuth: LinearConfig::new(self.features, OCTANTS).init(device),
            elevation: LinearConfig::new(self.features, OCTANTS).init(device),
            decoder: LinearConfig::new(self.features, coarse_len(self.decoder_channels))
                .init(device),
            decoder_channels: self.decoder_channels,
        })
    }
}

/// Length of the reconstruction's coarse grid: channels × rows × ceil(columns / 4).
fn coarse_len(channels: usize) -> usize {
    channels * CONV1_HW[0] * COLS.div_ceil(UP_COLS)
}

/// The three outputs of one forward pass.
#[derive(Debug, Clone)]
pub struct PolicyOutput {
    /// Octant scores `[b, 8]` in (0, 1).
    pub scores: Tensor<2>,
    /// Octant offsets `[b, 8, 2]`: [azimuth, elevation] in radians.
    pub offsets: Tensor<3>,
    /// Reconstructed input `[b, 3, 16, 90]`.
    pub reconstruction: Tensor<4>,
}

/// The policy network (see the module docs for its layers).
#[derive(Module, Debug)]
pub struct PolicyNet {
    conv1: Conv2d,
    conv2: Conv2d,
    features: Linear,
    scores: Linear,
    azimuth: Linear,
    elevation: Linear,
    decoder: Linear,
    decoder_channels: usize,
}

/// Pads the azimuth (last) axis circularly by one column on each side.
fn pad_azimuth(x: Tensor<4>) -> Tensor<4> {
    let [_, _, _, cols] = x.dims();
    let left = x.clone().narrow(3, cols - 1, 1);
    let right = x.clone().narrow(3, 0, 1);
    Tensor::cat(vec![left, x, right], 3)
}

impl PolicyNet {
    /// Runs the network on a batch of range-image stacks `[b, 3, 16, 90]`.
    pub fn forward(&self, images: Tensor<4>) -> PolicyOutput {
        let [batch, _, _, _] = images.dims();
        let x = relu(self.conv1.forward(pad_azimuth(images)));
        let x = relu(self.conv2.forward(pad_azimuth(x)));
        let [_, c, h, w] = x.dims();
        let features = relu(self.features.forward(x.reshape([batch, c * h * w])));

        let scores = sigmoid(self.scores.forward(features.clone()));
        let azimuth =
            tanh(self.azimuth.forward(features.clone())).mul_scalar(AZIMUTH_OFFSET_BOUND_RAD);
        let elevation =
            tanh(self.elevation.forward(features.clone())).mul_scalar(ELEVATION_OFFSET_BOUND_RAD);
        let offsets = Tensor::cat(
            vec![
                azimuth.unsqueeze_dim::<3>(2),
                elevation.unsqueeze_dim::<3>(2),
            ],
            2,
        );

        let coarse_rows = CONV1_HW[0];
        let coarse_cols = COLS.div_ceil(UP_COLS);
        let coarse = self.decoder.forward(features).reshape([
            batch,
            self.decoder_channels,
            coarse_rows,
            1,
            coarse_cols,
            1,
        ]);
        // Nearest-neighbour upsampling by repetition (Concat + Reshape: exportable ops only).
        let coarse = Tensor::cat(vec![coarse; UP_ROWS], 3);
        let coarse = Tensor::cat(vec![coarse; UP_COLS], 5);
        let full = coarse.reshape([
            batch,
            self.decoder_channels,
            coarse_rows * UP_ROWS,
            coarse_cols * UP_COLS,
        ]);
        let reconstruction = sigmoid(full.narrow(3, 0, COLS));
        PolicyOutput {
            scores,
            offsets,
            reconstruction,
        }
    }
}
