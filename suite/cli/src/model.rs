//! `tunnelbench model`: write a randomly initialised policy network (`init`) and describe an
//! ONNX policy file (`info`: tensors, weights, operations per inference).

use std::path::{Path, PathBuf};

use anyhow::Context;
use clap::Subcommand;

use crate::BadInput;

/// `tunnelbench model ...`
#[derive(Debug, Subcommand)]
pub enum ModelCommand {
    /// Write a randomly initialised network as ONNX (for tests and architecture experiments;
    /// never a shipped model).
    Init {
        /// Seed of the weight initialisation (same seed, same file).
        #[arg(long, default_value_t = 0)]
        seed: u64,
        /// Network layer sizes as YAML (any subset of `learn::NetConfig`'s fields).
        #[arg(long)]
        config: Option<PathBuf>,
        /// Output file.
        #[arg(short, long)]
        out: PathBuf,
    },
    /// Print a policy file's inputs, outputs, weight count and float operations per inference,
    /// and check it against the policy contract.
    Info {
        /// The ONNX file.
        file: PathBuf,
        /// Print JSON instead of text.
        #[arg(long)]
        json: bool,
    },
}

/// Runs one `model` subcommand.
pub fn model(cmd: &ModelCommand) -> anyhow::Result<()> {
    match cmd {
        ModelCommand::Init { seed, config, out } => init(*seed, config.as_deref(), out),
        ModelCommand::Info { file, json } => info(file, *json),
    }
}

fn init(seed: u64, config: Option<&Path>, out: &Path) -> anyhow::Result<()> {
    let cfg: learn::NetConfig = match config {
        None => learn::NetConfig::default(),
        Some(file) => {
            let text = std::fs::read_to_string(file)
                .map_err(|e| BadInput::at(format!("{}: cannot read", file.display()), e))?;
            serde_saphyr::from_str(&text)
                .map_err(|e| BadInput::at(file.display().to_string(), e))?
        }
    };
    let (_, bytes) = learn::init_onnx(&cfg, seed).map_err(|e| match e {
        e @ learn::LearnError::Config { .. } => anyhow::Error::new(BadInput::at(
            config.map_or_else(
                || "the default network".to_string(),
                |f| f.display().to_string(),
            ),
            e,
        )),
        other => anyhow::Error::new(other),
    })?;
    crate::run::write_atomic(out, &bytes)?;
    println!(
        "wrote {} ({} bytes, seed {seed})",
        out.display(),
        bytes.len()
    );
    Ok(())
}

fn shape(dims: &[Option<i64>]) -> String {
    let parts: Vec<String> = dims
        .iter()
        .map(|d| d.map_or("?".to_string(), |n| n.to_string()))
        .collect();
    format!("[{}]", parts.join(", "))
}

fn info(file: &Path, json: bool) -> anyhow::Result<()> {
    let bad = |e: lbplanner::ModelError| anyhow::Error::new(BadInput::of(e));
    let info = lbplanner::model_info(file).map_err(bad)?;
    // The contract check runs the file through the same engine `run --planner lb` uses.
    let contract = lbplanner::OnnxPolicy::load(file, lbplanner::Backend::Tract)
        .map(|_| "ok".to_string())
        .unwrap_or_else(|e| format!("FAILED: {e}"));
    if json {
        let mut v = serde_json::to_value(&info)?;
        v["contract"] = serde_json::Value::String(contract.clone());
        println!("{}", serde_json::to_string_pretty(&v)?);
    } else {
        println!("file      {}", file.display());
        println!("producer  {} (opset {})", info.producer, info.opset);
        for t in &info.inputs {
            println!(
                "input     {}  {} {}",
                t.name,
                t.element_type,
                shape(&t.shape)
            );
        }
        for t in &info.outputs {
            println!(
                "output    {}  {} {}",
                t.name,
                t.element_type,
                shape(&t.shape)
            );
        }
        println!("weights   {}", info.weights);
        println!(
            "per inference  {} multiply-accumulates = {} float operations",
            info.multiply_accumulates, info.float_operations
        );
        let ops: Vec<String> = info
            .operators
            .iter()
            .map(|(op, n)| format!("{op} x{n}"))
            .collect();
        println!("operators {}", ops.join(", "));
        println!("contract  {contract}");
    }
    if contract != "ok" {
        return Err(BadInput::msg(format!(
            "{} does not satisfy the policy contract",
            file.display()
        )))
        .context("model info");
    }
    Ok(())
}
