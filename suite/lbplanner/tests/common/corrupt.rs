//! The damaged copies of a policy file that the corrupt-model tests and the `corrupt_models`
//! example make: one edit of the ONNX protobuf per class of damage.

use prost::Message;
use tract_onnx::pb;

/// The shipped policy's bytes.
pub fn shipped() -> Vec<u8> {
    let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../models/lbplanner.onnx");
    std::fs::read(&path).unwrap_or_else(|e| panic!("{}: {e}", path.display()))
}

fn edited(bytes: &[u8], edit: impl FnOnce(&mut pb::ModelProto)) -> Vec<u8> {
    let mut m = pb::ModelProto::decode(bytes).unwrap_or_else(|e| panic!("not ONNX: {e}"));
    edit(&mut m);
    m.encode_to_vec()
}

/// The input tensor renamed from `range_images` to `images` (graph and declaration).
pub fn renamed_input(bytes: &[u8]) -> Vec<u8> {
    edited(bytes, |m| {
        if let Some(g) = m.graph.as_mut() {
            for n in &mut g.node {
                for i in &mut n.input {
                    if i == "range_images" {
                        *i = "images".into();
                    }
                }
            }
            for i in &mut g.input {
                if i.name == "range_images" {
                    i.name = "images".into();
                }
            }
        }
    })
}

/// The input declared 91 columns wide instead of 90.
pub fn wrong_shape(bytes: &[u8]) -> Vec<u8> {
    edited(bytes, |m| {
        if let Some(g) = m.graph.as_mut()
            && let Some(input) = g.input.iter_mut().find(|i| i.name == "range_images")
            && let Some(pb::type_proto::Value::TensorType(t)) =
                input.r#type.as_mut().and_then(|t| t.value.as_mut())
            && let Some(shape) = t.shape.as_mut()
        {
            shape.dim[3].value = Some(pb::tensor_shape_proto::dimension::Value::DimValue(91));
        }
    })
}

/// The first value of the last float initializer made NaN; with that tensor's name.
pub fn nan_weight(bytes: &[u8]) -> (Vec<u8>, String) {
    let mut name = String::new();
    let b = edited(bytes, |m| {
        if let Some(t) = m.graph.as_mut().and_then(|g| {
            g.initializer
                .iter_mut()
                .rev()
                .find(|t| t.data_type == pb::tensor_proto::DataType::Float as i32)
        }) {
            name = t.name.clone();
            if t.raw_data.len() >= 4 {
                t.raw_data[..4].copy_from_slice(&f32::NAN.to_le_bytes());
            } else if let Some(v) = t.float_data.first_mut() {
                *v = f32::NAN;
            }
        }
    });
    (b, name)
}
