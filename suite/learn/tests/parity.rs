//! The exported ONNX file, run through `ort` on the tract backend, gives burn's outputs; its
//! counts match the burn module's.
#![allow(clippy::unwrap_used, missing_docs)]

use std::path::Path;

use burn::module::Module;
use burn::tensor::{Tensor, TensorData};
use lbplanner::policy::{Backend, Heads, INPUT_LEN, INPUT_SHAPE, OnnxPolicy};
use learn::{NetConfig, init_onnx};
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;

#[test]
fn onnx_through_ort_matches_burn_within_1e_4() {
    let (net, bytes) = init_onnx(&NetConfig::default(), 7).unwrap();
    let mut policy =
        OnnxPolicy::from_bytes_with(&bytes, Path::new("init-7.onnx"), Backend::Tract, Heads::All)
            .expect("the exported file satisfies the policy contract");
    let mut rng = ChaCha8Rng::seed_from_u64(11);
    let device = learn::device();
    let mut worst = [0.0f32; 3];
    for _ in 0..8 {
        let input: Vec<f32> = (0..INPUT_LEN).map(|_| rng.random::<f32>()).collect();
        let x = Tensor::<4>::from_data(TensorData::new(input.clone(), INPUT_SHAPE), &device);
        let burn_out = net.forward(x);
        let ort_out = policy.infer(&input).unwrap();
        let pairs = [
            (
                burn_out.scores.into_data().try_to_vec::<f32>().unwrap(),
                ort_out.scores.to_vec(),
            ),
            (
                burn_out.offsets.into_data().try_to_vec::<f32>().unwrap(),
                ort_out.offsets.iter().flatten().copied().collect(),
            ),
            (
                burn_out
                    .reconstruction
                    .into_data()
                    .try_to_vec::<f32>()
                    .unwrap(),
                ort_out.reconstruction.clone().unwrap(),
            ),
        ];
        for (k, (a, b)) in pairs.iter().enumerate() {
            assert_eq!(a.len(), b.len());
            for (x, y) in a.iter().zip(b) {
                worst[k] = worst[k].max((x - y).abs());
            }
        }
    }
    for (name, w) in ["scores", "offsets", "reconstruction"].iter().zip(worst) {
        assert!(w <= 1e-4, "{name}: max |burn - ort| = {w}");
    }
}

#[test]
fn same_seed_same_file_other_seed_other_weights() {
    let a = init_onnx(&NetConfig::default(), 3).unwrap().1;
    let b = init_onnx(&NetConfig::default(), 3).unwrap().1;
    let c = init_onnx(&NetConfig::default(), 4).unwrap().1;
    assert!(a == b, "same seed, different files");
    assert!(a != c, "different seeds, same file");
}

#[test]
fn weight_and_operation_counts_agree_with_the_module() {
    let (net, bytes) = init_onnx(&NetConfig::default(), 1).unwrap();
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("net.onnx");
    std::fs::write(&path, bytes).unwrap();
    let info = lbplanner::model_info(&path).unwrap();
    assert_eq!(info.weights, net.num_params() as u64);
    assert!(
        (120_000..=200_000).contains(&info.weights),
        "{}",
        info.weights
    );
    // The layer table of `learn::net`: conv 1440 * 27 + conv 736 * 36 + dense 736 * 128 + three
    // heads 3 * 128 * 8 + decoder 128 * 552 multiply-accumulates.
    let macs = 1440 * 27 + 736 * 36 + 736 * 128 + 3 * 128 * 8 + 128 * 552;
    assert_eq!(info.multiply_accumulates, macs, "{info:#?}");
    assert_eq!(info.inputs.len(), 1);
    assert_eq!(info.inputs[0].name, "range_images");
    let names: Vec<&str> = info.outputs.iter().map(|o| o.name.as_str()).collect();
    assert_eq!(names, ["scores", "offsets", "reconstruction"]);
}

/// Re-encodes `bytes` after `edit` changed the graph.
fn edited(bytes: &[u8], edit: impl FnOnce(&mut tract_onnx::pb::GraphProto)) -> Vec<u8> {
    use prost::Message;
    let mut model = tract_onnx::pb::ModelProto::decode(bytes).unwrap();
    edit(model.graph.as_mut().unwrap());
    model.encode_to_vec()
}

#[test]
fn a_wrong_model_is_refused_naming_file_tensor_expected_and_found() {
    let (_, bytes) = init_onnx(&NetConfig::default(), 2).unwrap();
    let load = |b: &[u8]| {
        OnnxPolicy::from_bytes(b, Path::new("wrong.onnx"), Backend::Tract)
            .unwrap_err()
            .to_string()
    };
    // An output renamed.
    let renamed = edited(&bytes, |g| {
        for name in g
            .output
            .iter_mut()
            .map(|o| &mut o.name)
            .chain(g.node.iter_mut().flat_map(|n| n.output.iter_mut()))
        {
            if name == "scores" {
                *name = "logits".into();
            }
        }
    });
    let e = load(&renamed);
    assert!(
        e.contains("wrong.onnx") && e.contains("`scores`") && e.contains("logits"),
        "{e}"
    );
    // The input declared with another shape.
    let reshaped = edited(&bytes, |g| {
        use tract_onnx::pb::tensor_shape_proto::dimension::Value;
        use tract_onnx::pb::type_proto::Value as T;
        let input = g
            .input
            .iter_mut()
            .find(|i| i.name == "range_images")
            .unwrap();
        if let Some(T::TensorType(t)) = input.r#type.as_mut().and_then(|t| t.value.as_mut()) {
            t.shape.as_mut().unwrap().dim[3].value = Some(Value::DimValue(64));
        }
    });
    let e = load(&reshaped);
    assert!(
        e.contains("wrong.onnx") && e.contains("range_images"),
        "{e}"
    );
    // Not ONNX at all.
    let e = load(b"\x08\x01garbage");
    assert!(
        e.contains("wrong.onnx") && e.contains("not a usable ONNX model"),
        "{e}"
    );
}
