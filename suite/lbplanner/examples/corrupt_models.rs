//! Writes one corrupt copy of the shipped policy per class of model damage into a folder, for
//! `scripts/bad_inputs.py` to feed to `tunnelbench` (the same edits as tests/corrupt_models.rs).
//!
//! `cargo run --example corrupt_models -p lbplanner -- DIR`

use std::path::{Path, PathBuf};

#[path = "../tests/common/corrupt.rs"]
mod corrupt;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let dir = PathBuf::from(std::env::args().nth(1).ok_or("usage: corrupt_models DIR")?);
    std::fs::create_dir_all(&dir)?;
    let models = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../models");
    let bytes = corrupt::shipped();
    let write = |name: &str, b: &[u8]| std::fs::write(dir.join(name), b);

    write("junk.onnx", b"not a protobuf at all")?;
    write("truncated.onnx", &bytes[..bytes.len() / 2])?;
    let mut flipped = bytes.clone();
    flipped[40] ^= 0x80; // inside the graph's structure
    write("flipped-structure.onnx", &flipped)?;
    write("renamed-input.onnx", &corrupt::renamed_input(&bytes))?;
    write("wrong-shape.onnx", &corrupt::wrong_shape(&bytes))?;
    write("nan-weights.onnx", &corrupt::nan_weight(&bytes).0)?;

    // A weight byte flipped in a copy that keeps the shipped card beside it.
    let mut weights = bytes.clone();
    let at = weights.len() - 1000;
    weights[at] ^= 0x01;
    write("lbplanner.onnx", &weights)?;
    std::fs::copy(models.join("lbplanner.md"), dir.join("lbplanner.md"))?;
    println!("wrote the corrupt models to {}", dir.display());
    Ok(())
}
