//! ort-on-tract against tract's own API (flight heads), interleaved blocks in one process:
//! 40 blocks of 500 calls each, the median of the per-block ratios. Used for 9f7b091 as a
//! throwaway example (suite/lbplanner/examples/infer_ratio.rs), built once with the policy.rs
//! of ec076f9 and once with 9f7b091's: `cargo build --release -p lbplanner --example infer_ratio`.
#![allow(clippy::unwrap_used, missing_docs)]
use lbplanner::policy::{INPUT_LEN, INPUT_SHAPE};
use lbplanner::{Backend, OnnxPolicy};
use std::hint::black_box;
use std::path::Path;
use std::time::Instant;
use tract_onnx::prelude::*;

fn main() {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../models/lbplanner.onnx");
    let bytes = std::fs::read(&path).unwrap();
    let mut policy = OnnxPolicy::from_bytes(&bytes, &path, Backend::Tract).unwrap();
    let mut heads = tract_onnx::onnx().model_for_read(&mut bytes.as_slice()).unwrap();
    heads.select_outputs_by_name(["scores", "offsets"]).unwrap();
    let heads = heads.into_optimized().unwrap().into_runnable().unwrap();
    let input: Vec<f32> = (0..INPUT_LEN).map(|i| (i % 97) as f32 / 97.0).collect();
    let tensor: Tensor = tract_ndarray::Array4::from_shape_vec(INPUT_SHAPE, input.clone()).unwrap().into();
    let n = 500;
    let (mut a, mut b) = (Vec::new(), Vec::new());
    for _ in 0..40 {
        let t = Instant::now();
        for _ in 0..n { black_box(policy.infer(black_box(&input)).unwrap()); }
        a.push(t.elapsed().as_secs_f64() / n as f64);
        let t = Instant::now();
        for _ in 0..n { black_box(heads.run(tvec!(tensor.clone().into())).unwrap()); }
        b.push(t.elapsed().as_secs_f64() / n as f64);
    }
    let mut r: Vec<f64> = a.iter().zip(&b).map(|(x, y)| x / y).collect();
    r.sort_by(f64::total_cmp); a.sort_by(f64::total_cmp); b.sort_by(f64::total_cmp);
    println!("ort {:.1} us direct {:.1} us ratio median {:.3} (q1 {:.3} q3 {:.3})", a[20] * 1e6, b[20] * 1e6, r[20], r[10], r[30]);
}
