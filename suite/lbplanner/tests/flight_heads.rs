//! A flight session (the reconstruction head cut from the graph) gives the shipped model's
//! scores and offsets bit for bit, as the whole graph does, and no reconstruction.
#![allow(clippy::unwrap_used, missing_docs)]

use std::path::Path;

use lbplanner::policy::INPUT_LEN;
use lbplanner::{Backend, Heads, OnnxPolicy};

#[test]
fn the_flight_heads_equal_the_whole_graphs_bit_for_bit() {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../models/lbplanner.onnx");
    let bytes = std::fs::read(&path).unwrap();
    let mut flight = OnnxPolicy::from_bytes(&bytes, &path, Backend::Tract).unwrap();
    let mut whole = OnnxPolicy::from_bytes_with(&bytes, &path, Backend::Tract, Heads::All).unwrap();
    assert!(
        flight.is_pruned(),
        "the trainer's file re-encodes losslessly: the head is cut"
    );
    assert!(!whole.is_pruned());
    let mut state = 0x9e37_79b9_7f4a_7c15u64;
    for k in 0..16 {
        // Range images as the projection makes them: values in (0, 1], many at 1 (no return).
        let input: Vec<f32> = (0..INPUT_LEN)
            .map(|_| {
                state ^= state << 13;
                state ^= state >> 7;
                state ^= state << 17;
                let u = (state >> 40) as f32 / (1u64 << 24) as f32;
                if u < 0.2 { 1.0 } else { u }
            })
            .collect();
        let (a, b) = (flight.infer(&input).unwrap(), whole.infer(&input).unwrap());
        let bits = |v: &[f32]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
        assert_eq!(bits(&a.scores), bits(&b.scores), "input {k}");
        assert_eq!(
            bits(a.offsets.as_flattened()),
            bits(b.offsets.as_flattened()),
            "input {k}"
        );
        assert!(a.reconstruction.is_none());
        assert_eq!(b.reconstruction.map(|r| r.len()), Some(INPUT_LEN));
    }
}
