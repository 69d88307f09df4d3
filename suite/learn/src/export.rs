//! From a burn [`PolicyNet`] to the ONNX bytes `lbplanner` loads: burn-onnx traces one forward
//! pass (batch 1), then the graph's tensors get the contract's names and the file its metadata.
//!
//! burn-onnx names graph values `tensor_<id>`; the policy contract
//! ([`lbplanner::policy`]) wants `range_images` in and `scores`, `offsets`, `reconstruction`
//! out, so the traced graph is renamed with the ONNX protobuf types of `tract_onnx::pb`.

use burn::tensor::{Device, Tensor};
use burn_onnx::export::OnnxExporter;
use lbplanner::policy::{INPUT_NAME, INPUT_SHAPE, OUTPUT_NAMES};
use prost::Message;
use tract_onnx::pb;

use crate::LearnError;
use crate::net::{NetConfig, PolicyNet};

/// Facts written into the file's `metadata_props` (the model card lives beside it).
#[derive(Debug, Clone, Default, PartialEq)]
pub struct ExportMetadata {
    /// Key-value pairs, in order.
    pub entries: Vec<(String, String)>,
}

impl ExportMetadata {
    /// Adds one entry.
    pub fn with(mut self, key: &str, value: impl ToString) -> Self {
        self.entries.push((key.to_string(), value.to_string()));
        self
    }
}

/// Exports `net` as ONNX bytes with the contract's tensor names and `meta` attached.
pub fn export_onnx(
    net: &PolicyNet,
    device: &Device,
    meta: &ExportMetadata,
) -> Result<Vec<u8>, LearnError> {
    let sample = Tensor::<4>::zeros(INPUT_SHAPE, device);
    let traced = OnnxExporter::new()
        .export(net, sample, |m: &PolicyNet, x: Tensor<4>| {
            let out = m.forward(x);
            (out.scores, out.offsets, out.reconstruction)
        })
        .map_err(|e| LearnError::Export(e.to_string()))?;
    let mut model = pb::ModelProto::decode(traced.as_bytes())
        .map_err(|e| LearnError::Graph(format!("does not decode: {e}")))?;
    name_tensors(&mut model)?;
    model.producer_name = "tunnelbench-learn".into();
    model.producer_version = env!("CARGO_PKG_VERSION").into();
    model.metadata_props = meta
        .entries
        .iter()
        .map(|(key, value)| pb::StringStringEntryProto {
            key: key.clone(),
            value: value.clone(),
        })
        .collect();
    Ok(model.encode_to_vec())
}

/// Serialises seeded initialisations (see [`init_onnx`]).
static INIT_LOCK: std::sync::Mutex<()> = std::sync::Mutex::new(());

/// A randomly initialised network for `seed` and its ONNX bytes (for tests and architecture
/// experiments; never a shipped model).
pub fn init_onnx(config: &NetConfig, seed: u64) -> Result<(PolicyNet, Vec<u8>), LearnError> {
    let device = crate::device();
    let net = seeded_net(config, seed)?;
    let config_json = serde_json::to_string(config)?;
    let meta = ExportMetadata::default()
        .with("tunnelbench.kind", "random-init")
        .with("tunnelbench.seed", seed)
        .with("tunnelbench.net_config", config_json);
    let bytes = export_onnx(&net, &device, &meta)?;
    Ok((net, bytes))
}

/// A network with its weights drawn from burn's generator seeded with `seed` (the same seed
/// gives the same weights).
pub(crate) fn seeded_net(config: &NetConfig, seed: u64) -> Result<PolicyNet, LearnError> {
    let device = crate::device();
    // burn's generator is process-wide: hold the lock from seeding to the last draw so that
    // concurrent initialisations (parallel tests, say) cannot interleave their draws.
    let _guard = INIT_LOCK
        .lock()
        .unwrap_or_else(|poisoned| poisoned.into_inner());
    device.seed(seed);
    let net = config.init(&device)?;
    // burn draws parameters lazily, on first use: use them all while the lock is held.
    drop(net.forward(Tensor::<4>::zeros(INPUT_SHAPE, &device)));
    Ok(net)
}

/// Renames the graph's single runtime input and its three outputs to the contract's names.
fn name_tensors(model: &mut pb::ModelProto) -> Result<(), LearnError> {
    let graph = model
        .graph
        .as_mut()
        .ok_or_else(|| LearnError::Graph("no graph".into()))?;
    let initializers: std::collections::HashSet<String> =
        graph.initializer.iter().map(|t| t.name.clone()).collect();
    let runtime_inputs: Vec<String> = graph
        .input
        .iter()
        .map(|v| v.name.clone())
        .filter(|n| !initializers.contains(n))
        .collect();
    let [input] = runtime_inputs.as_slice() else {
        return Err(LearnError::Graph(format!(
            "expected one runtime input, found {runtime_inputs:?}"
        )));
    };
    if graph.output.len() != OUTPUT_NAMES.len() {
        return Err(LearnError::Graph(format!(
            "expected {} outputs, found {}",
            OUTPUT_NAMES.len(),
            graph.output.len()
        )));
    }
    let mut renames = vec![(input.clone(), INPUT_NAME.to_string())];
    for (out, name) in graph.output.iter().zip(OUTPUT_NAMES) {
        renames.push((out.name.clone(), name.to_string()));
    }
    let rename = |s: &mut String| {
        if let Some((_, to)) = renames.iter().find(|(from, _)| from == s) {
            *s = to.clone();
        }
    };
    for v in graph
        .input
        .iter_mut()
        .chain(graph.output.iter_mut())
        .chain(graph.value_info.iter_mut())
    {
        rename(&mut v.name);
    }
    for node in &mut graph.node {
        node.input.iter_mut().for_each(rename);
        node.output.iter_mut().for_each(rename);
    }
    // Intermediate values are named after burn's global tensor ids, which differ from one
    // trace to the next: number them in node order instead, so equal networks give equal bytes.
    let keep: std::collections::HashSet<String> = initializers
        .iter()
        .cloned()
        .chain(std::iter::once(INPUT_NAME.to_string()))
        .chain(OUTPUT_NAMES.iter().map(|n| n.to_string()))
        .collect();
    let mut numbered = std::collections::HashMap::new();
    for node in &mut graph.node {
        for name in node.input.iter_mut().chain(node.output.iter_mut()) {
            if name.is_empty() || keep.contains(name.as_str()) {
                continue;
            }
            let next = numbered.len();
            *name = numbered
                .entry(name.clone())
                .or_insert_with(|| format!("value_{next}"))
                .clone();
        }
    }
    for v in &mut graph.value_info {
        if let Some(n) = numbered.get(&v.name) {
            v.name = n.clone();
        }
    }
    graph.name = "lbplanner_policy".into();
    // The exporter's initializer order follows a hash map; sort it so equal networks give
    // equal bytes.
    graph.initializer.sort_by(|a, b| a.name.cmp(&b.name));
    Ok(())
}
