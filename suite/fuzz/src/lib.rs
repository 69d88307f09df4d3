//! Structure-aware fuzzing of the suite's input files: scenario YAML and OBJ/STL/PLY meshes.
//! Inputs come from (seed, index) alone, so any failing input is re-made and replayed exactly.
//!
//! [`yaml`] and [`mesh`] make the inputs by mutating valid documents; [`target`] feeds one to
//! the suite's own readers and judges the outcome; the `tunnelbench-fuzz` binary runs them in a
//! supervised child process that a panic, a hang or an allocation over the bound cannot hide.

pub mod mesh;
pub mod target;
pub mod yaml;

use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

/// The random stream of input `index` of a campaign with `seed`.
pub fn input_rng(seed: u64, index: u64) -> ChaCha8Rng {
    // SplitMix64 of the pair: neighbouring indices get unrelated streams.
    let mut z = seed
        .wrapping_mul(0x9E37_79B9_7F4A_7C15)
        .wrapping_add(index)
        .wrapping_add(0x632B_E59B_D9B4_E019);
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    ChaCha8Rng::seed_from_u64(z ^ (z >> 31))
}

/// One generated input: its bytes, the file extension it is read as, and the mutations made.
#[derive(Debug, Clone)]
pub struct Input {
    /// The file's bytes.
    pub bytes: Vec<u8>,
    /// `yaml`, `obj`, `stl` or `ply`.
    pub ext: &'static str,
    /// Names of the mutations applied, first one first (the input's class in the tallies).
    pub mutations: Vec<&'static str>,
}

/// Which reader a campaign fuzzes.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum Target {
    /// Scenario YAML through `scenario::parse_bytes` (parse and validation, limits included).
    Scenario,
    /// Mesh files through `scenario::parse_mesh_bytes` (read, weld, closedness).
    Mesh,
}

impl Target {
    /// The name used in file names and reports.
    pub fn name(self) -> &'static str {
        match self {
            Target::Scenario => "scenario",
            Target::Mesh => "mesh",
        }
    }
}
