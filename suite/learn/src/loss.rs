//! The training loss of paper-notes: alpha · MSE(scores) + beta · MSE(offsets) +
//! gamma · MSE(reconstruction), each MSE the mean over all its elements and the batch.

use burn::nn::loss::{MseLoss, Reduction};
use burn::tensor::Tensor;
use serde::{Deserialize, Serialize};

use crate::net::PolicyOutput;

/// Weights of the three loss terms. The paper gives none; ours weigh the two heads the policy
/// acts on equally and the reconstruction (an auxiliary task that shapes the features) at a
/// tenth.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct LossWeights {
    /// Weight of the octant-score MSE.
    pub alpha: f32,
    /// Weight of the octant-offset MSE.
    pub beta: f32,
    /// Weight of the reconstruction MSE.
    pub gamma: f32,
}

impl Default for LossWeights {
    fn default() -> Self {
        Self {
            alpha: 1.0,
            beta: 1.0,
            gamma: 0.1,
        }
    }
}

/// Regression targets of a batch (shapes as [`PolicyOutput`]).
#[derive(Debug, Clone)]
pub struct Targets {
    /// Octant scores `[b, 8]`.
    pub scores: Tensor<2>,
    /// Octant offsets `[b, 8, 2]` [rad].
    pub offsets: Tensor<3>,
    /// The input images themselves `[b, 3, 16, 90]`.
    pub images: Tensor<4>,
}

/// The loss and its three unweighted terms (each a one-element tensor).
#[derive(Debug, Clone)]
pub struct LossParts {
    /// alpha · scores + beta · offsets + gamma · reconstruction.
    pub total: Tensor<1>,
    /// MSE of the scores.
    pub scores: Tensor<1>,
    /// MSE of the offsets.
    pub offsets: Tensor<1>,
    /// MSE of the reconstruction.
    pub reconstruction: Tensor<1>,
}

/// The weighted loss of `out` against `target`.
pub fn loss(out: &PolicyOutput, target: &Targets, w: &LossWeights) -> LossParts {
    let mse = MseLoss::new();
    let scores = mse.forward(out.scores.clone(), target.scores.clone(), Reduction::Mean);
    let offsets = mse.forward(out.offsets.clone(), target.offsets.clone(), Reduction::Mean);
    let reconstruction = mse.forward(
        out.reconstruction.clone(),
        target.images.clone(),
        Reduction::Mean,
    );
    let total = scores.clone().mul_scalar(w.alpha)
        + offsets.clone().mul_scalar(w.beta)
        + reconstruction.clone().mul_scalar(w.gamma);
    LossParts {
        total,
        scores,
        offsets,
        reconstruction,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use burn::tensor::TensorData;

    fn t<const D: usize>(values: Vec<f32>, shape: [usize; D]) -> Tensor<D> {
        Tensor::from_data(TensorData::new(values, shape), &crate::device())
    }

    fn scalar(x: Tensor<1>) -> f32 {
        x.into_data().try_to_vec::<f32>().unwrap()[0]
    }

    #[test]
    fn loss_equals_a_hand_computed_value() {
        // Prediction and target differ in one score (by 0.5), two offsets (by 0.2 and 0.1)
        // and one reconstruction cell (by 1.0); everything else is equal.
        let mut s_pred = vec![0.5; 8];
        s_pred[3] = 1.0;
        let mut o_pred = vec![0.0; 16];
        o_pred[0] = 0.2;
        o_pred[9] = -0.1;
        let mut r_pred = vec![1.0; 3 * 16 * 90];
        r_pred[100] = 0.0;
        let out = PolicyOutput {
            scores: t(s_pred, [1, 8]),
            offsets: t(o_pred, [1, 8, 2]),
            reconstruction: t(r_pred, [1, 3, 16, 90]),
        };
        let target = Targets {
            scores: t(vec![0.5; 8], [1, 8]),
            offsets: t(vec![0.0; 16], [1, 8, 2]),
            images: t(vec![1.0; 3 * 16 * 90], [1, 3, 16, 90]),
        };
        let w = LossWeights {
            alpha: 2.0,
            beta: 3.0,
            gamma: 0.5,
        };
        let parts = loss(&out, &target, &w);
        // By hand: scores 0.25 / 8 = 0.03125; offsets (0.04 + 0.01) / 16 = 0.003125;
        // reconstruction 1 / 4320 = 0.000231481...; total 2 * 0.03125 + 3 * 0.003125
        // + 0.5 / 4320 = 0.0625 + 0.009375 + 0.000115741 = 0.071990741.
        assert!((scalar(parts.scores) - 0.031_25).abs() < 1e-7);
        assert!((scalar(parts.offsets) - 0.003_125).abs() < 1e-7);
        assert!((scalar(parts.reconstruction) - 1.0 / 4320.0).abs() < 1e-8);
        assert!((scalar(parts.total) - 0.071_990_74).abs() < 1e-6);
    }
}
