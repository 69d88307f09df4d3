//! The policy's training side: the `burn` network, its loss, and its export to the ONNX file
//! that `lbplanner` runs through `ort`.
//!
//! The backend is burn's pure-Rust CPU backend `flex` ([`device`]); nothing here needs an
//! accelerator or a download. Expert data ([`dataset`]) and training ([`train`]) build on these pieces; DAgger
//! rounds are driven by the command line, which joins them to the episode harness.

pub mod dataset;
pub mod export;
pub mod loss;
pub mod net;
pub mod train;

pub use dataset::{Dataset, DatasetError, EpisodeInfo, Header, Sample, WorldFile};
pub use export::{ExportMetadata, export_onnx, init_onnx};
pub use loss::{LossParts, LossWeights, Targets, loss};
pub use net::{NetConfig, PolicyNet, PolicyOutput};
pub use train::{EpochRecord, Losses, Prepared, StepReport, TrainConfig, Trainer};

/// Why a learning step failed.
#[derive(Debug, thiserror::Error)]
pub enum LearnError {
    /// A configuration field is out of range.
    #[error("network configuration: `{field}` {reason}")]
    Config {
        /// The offending field.
        field: &'static str,
        /// What the field must satisfy.
        reason: String,
    },
    /// The configuration could not be written into the model's metadata.
    #[error("network configuration cannot be serialized: {0}")]
    Serialize(#[from] serde_json::Error),
    /// burn's ONNX exporter refused the graph.
    #[error("ONNX export failed: {0}")]
    Export(String),
    /// The exported file does not decode or lacks the contract's tensors.
    #[error("exported ONNX graph: {0}")]
    Graph(String),
    /// A training loss became NaN or infinite.
    #[error("training diverged: non-finite loss at epoch {epoch}, step {step}")]
    Diverged {
        /// Epoch, from 1.
        epoch: usize,
        /// Step in the epoch, from 1.
        step: usize,
    },
    /// A checkpoint could not be written or read.
    #[error("checkpoint {0}")]
    Checkpoint(String),
}

/// The CPU device every function here runs on (burn's pure-Rust `flex` backend).
pub fn device() -> burn::tensor::Device {
    burn::tensor::Device::flex()
}
