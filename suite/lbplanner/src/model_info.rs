//! What an ONNX policy file holds: its inputs and outputs, its weight count and its cost per
//! inference, read with tract (the engine `ort`'s default backend wraps).
//!
//! Counting conventions (exact, not estimated): **weights** = elements of the float
//! initializers with more than one element (the trained parameters; integer shape constants and
//! single-element float constants such as the offset bounds are not weights);
//! **multiply-accumulates** = tract's FMA cost of the convolution and matrix-product nodes of
//! the typed graph at the contract's batch of 1; **float operations** = 2 × MACs, the
//! convention of the paper's "311k float operations" (activations and bias adds excluded;
//! tract's cost of its activation approximations is reported apart as `elementwise_fma`).

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use tract_onnx::pb::tensor_proto::DataType;
use tract_onnx::prelude::*;
use tract_onnx::tract_core::ops::Cost;

use crate::policy::ModelError;

/// One input or output tensor.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct TensorInfo {
    /// Tensor name.
    pub name: String,
    /// Element type, as ONNX names it.
    pub element_type: String,
    /// Dimensions (`None` = symbolic).
    pub shape: Vec<Option<i64>>,
}

/// The facts `tunnelbench model info` prints.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct ModelInfo {
    /// The model file.
    pub path: PathBuf,
    /// Graph inputs (initializers excluded).
    pub inputs: Vec<TensorInfo>,
    /// Graph outputs.
    pub outputs: Vec<TensorInfo>,
    /// Float weights.
    pub weights: u64,
    /// Multiply-accumulates per inference.
    pub multiply_accumulates: u64,
    /// Float operations per inference (2 × MACs).
    pub float_operations: u64,
    /// tract's FMA cost of everything else (activation approximations and the like), apart.
    pub elementwise_fma: u64,
    /// ONNX operator types and how many nodes use each.
    pub operators: BTreeMap<String, usize>,
    /// ONNX opset of the default domain.
    pub opset: i64,
    /// Producer recorded in the file.
    pub producer: String,
}

/// The declared name, element type and shape of one graph input or output.
pub(crate) fn tensor_info(v: &tract_onnx::pb::ValueInfoProto) -> TensorInfo {
    use tract_onnx::pb::tensor_shape_proto::dimension::Value;
    use tract_onnx::pb::type_proto::Value as TypeValue;
    let (element_type, shape) = match v.r#type.as_ref().and_then(|t| t.value.as_ref()) {
        Some(TypeValue::TensorType(t)) => {
            let ty = DataType::try_from(t.elem_type)
                .map(|d| d.as_str_name().to_string())
                .unwrap_or_else(|_| format!("type {}", t.elem_type));
            let shape = t
                .shape
                .as_ref()
                .map(|s| {
                    s.dim
                        .iter()
                        .map(|d| match d.value {
                            Some(Value::DimValue(n)) => Some(n),
                            _ => None,
                        })
                        .collect()
                })
                .unwrap_or_default();
            (ty, shape)
        }
        _ => ("not a tensor".to_string(), Vec::new()),
    };
    TensorInfo {
        name: v.name.clone(),
        element_type,
        shape,
    }
}

/// Reads `path` and counts its weights and operations.
pub fn model_info(path: &Path) -> Result<ModelInfo, ModelError> {
    let load = |e: &dyn std::fmt::Display| ModelError::Load {
        path: path.to_path_buf(),
        message: e.to_string(),
    };
    if !path.is_file() {
        return Err(ModelError::Io {
            path: path.to_path_buf(),
            source: std::io::Error::new(std::io::ErrorKind::NotFound, "no such file"),
        });
    }
    crate::policy::pin_tract_kernels();
    let onnx = tract_onnx::onnx();
    let proto = onnx.proto_model_for_path(path).map_err(|e| load(&e))?;
    let graph = proto
        .graph
        .as_ref()
        .ok_or_else(|| load(&"the file has no graph"))?;
    let float_types = [
        DataType::Float as i32,
        DataType::Double as i32,
        DataType::Float16 as i32,
        DataType::Bfloat16 as i32,
    ];
    let initializer_names: std::collections::HashSet<&str> =
        graph.initializer.iter().map(|t| t.name.as_str()).collect();
    let weights = graph
        .initializer
        .iter()
        .filter(|t| float_types.contains(&t.data_type))
        .map(|t| t.dims.iter().map(|&d| d.max(0) as u64).product::<u64>())
        .filter(|&n| n > 1)
        .sum();
    let mut operators = BTreeMap::new();
    for node in &graph.node {
        *operators.entry(node.op_type.clone()).or_insert(0) += 1;
    }
    let opset = proto
        .opset_import
        .iter()
        .find(|o| o.domain.is_empty() || o.domain == "ai.onnx")
        .map_or(0, |o| o.version);

    let typed = onnx
        .model_for_proto_model(&proto)
        .and_then(|m| m.into_typed())
        .and_then(|m| m.into_decluttered())
        .map_err(|e| load(&e))?;
    let (mut macs, mut other): (u64, u64) = (0, 0);
    for node in typed.nodes() {
        let facts = typed.node_input_facts(node.id).map_err(|e| load(&e))?;
        let costs = node.op.cost(&facts).map_err(|e| load(&e))?;
        let name = node.op.name();
        let is_product = ["Conv", "EinSum", "MatMul", "Gemm"]
            .iter()
            .any(|p| name.contains(p));
        for (cost, count) in costs {
            if let Cost::FMA(dt) = cost
                && dt.is_float()
            {
                let n = count.to_i64().map_err(|e| load(&e))?.max(0) as u64;
                if is_product {
                    macs += n;
                } else {
                    other += n;
                }
            }
        }
    }
    Ok(ModelInfo {
        path: path.to_path_buf(),
        inputs: graph
            .input
            .iter()
            .filter(|v| !initializer_names.contains(v.name.as_str()))
            .map(tensor_info)
            .collect(),
        outputs: graph.output.iter().map(tensor_info).collect(),
        weights,
        multiply_accumulates: macs,
        float_operations: 2 * macs,
        elementwise_fma: other,
        operators,
        opset,
        producer: format!("{} {}", proto.producer_name, proto.producer_version)
            .trim()
            .to_string(),
    })
}
