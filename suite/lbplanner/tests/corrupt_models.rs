//! Corrupt model files: truncated, bytes flipped, a valid graph with the wrong tensor names or
//! shapes, a model whose outputs are NaN. Each is refused at load with the file, the tensor
//! and what was expected, or (NaN) by the choice with an error; none panics or flies silently.
#![allow(clippy::unwrap_used, missing_docs)]

use std::path::PathBuf;

use lbplanner::{Backend, ModelError, OnnxPolicy, choose, policy::INPUT_LEN};

mod common;
use common::corrupt::{nan_weight, renamed_input, shipped, wrong_shape};

fn load(bytes: &[u8]) -> Result<OnnxPolicy, ModelError> {
    OnnxPolicy::from_bytes(bytes, &PathBuf::from("bad.onnx"), Backend::Tract)
}

#[test]
fn truncated_files_are_refused_naming_the_file() {
    let bytes = shipped();
    for frac in [0.0, 0.01, 0.3, 0.5, 0.9, 0.999] {
        let cut = (bytes.len() as f64 * frac) as usize;
        let e = load(&bytes[..cut])
            .err()
            .unwrap_or_else(|| panic!("{cut} bytes loaded"));
        let text = e.to_string();
        assert!(text.starts_with("bad.onnx: "), "{text}");
    }
}

#[test]
fn flipped_bytes_are_refused_or_load_a_model_that_runs_without_panicking() {
    let bytes = shipped();
    let mut state = 0x2545_F491_4F6C_DD1Du64;
    let (mut refused, mut loaded) = (0, 0);
    for _ in 0..60 {
        state ^= state << 13;
        state ^= state >> 7;
        state ^= state << 17;
        let mut b = bytes.clone();
        // Flips in the first 4 kB hit the graph's structure; later ones mostly weights.
        let span = if state.is_multiple_of(2) {
            4096.min(b.len())
        } else {
            b.len()
        };
        let i = (state >> 8) as usize % span;
        b[i] ^= 1 << (state % 8);
        match std::panic::catch_unwind(|| load(&b)) {
            Err(_) => panic!("loading with byte {i} flipped panicked"),
            Ok(Err(e)) => {
                assert!(e.to_string().starts_with("bad.onnx: "), "{e}");
                refused += 1;
            }
            Ok(Ok(mut p)) => {
                let out = p.infer(&vec![0.5; INPUT_LEN]);
                // A weight flipped to NaN or infinity is caught by the choice, not flown.
                if let Ok(o) = out
                    && o.scores
                        .iter()
                        .chain(o.offsets.iter().flatten())
                        .any(|v| !v.is_finite())
                {
                    assert!(choose(&o.scores, &o.offsets, 0.0, 0.25).is_err());
                }
                loaded += 1;
            }
        }
    }
    assert!(
        refused > 0 && loaded > 0,
        "refused {refused}, loaded {loaded}"
    );
}

#[test]
fn a_renamed_input_is_refused_naming_the_tensor_and_the_contract() {
    let e = load(&renamed_input(&shipped())).err().unwrap().to_string();
    assert!(e.contains("range_images") && e.contains("images"), "{e}");
}

#[test]
fn a_wrong_input_shape_is_refused_with_expected_and_found() {
    match load(&wrong_shape(&shipped())) {
        Err(ModelError::Contract {
            kind,
            tensor,
            expected,
            found,
            ..
        }) => {
            assert_eq!((kind, tensor.as_str()), ("input", "range_images"));
            assert!(
                expected.contains("90") && found.contains("91"),
                "{expected} / {found}"
            );
        }
        other => panic!("expected a contract error, got {:?}", other.err()),
    }
}

/// NaN weights: tract's sigmoid turns them into finite scores (4.8e-7 everywhere, measured),
/// so the outputs cannot show them; the load refuses them, naming the tensor.
#[test]
fn nan_weights_are_refused_at_load_naming_the_tensor() {
    let (b, named) = nan_weight(&shipped());
    match load(&b) {
        Err(e @ ModelError::Contract { .. }) => {
            let text = e.to_string();
            assert!(
                text.contains(&format!("`{named}`")) && text.contains("finite"),
                "{text}"
            );
        }
        other => panic!("expected a contract error, got {:?}", other.err()),
    }
}

/// Outputs that are NaN (however the network made them) never become a path.
#[test]
fn nan_outputs_are_stopped_by_the_choice() {
    let mut scores = [0.5f32; 8];
    scores[3] = f32::NAN;
    let e = choose(&scores, &[[0.0; 2]; 8], 0.0, 0.25).unwrap_err();
    assert!(e.to_string().contains("non-finite network output"), "{e}");
    let mut offsets = [[0.0f32; 2]; 8];
    offsets[6][1] = f32::INFINITY;
    assert!(choose(&[0.5; 8], &offsets, 0.0, 0.25).is_err());
}
