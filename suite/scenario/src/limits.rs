//! Limits that protect the machine: how big a scenario, its mesh and the world it describes
//! may be. Validation refuses a tunnel world over a limit with the estimate and the limit
//! before anything is built; mesh files are bounded by size and declared counts before parsing.

/// Largest scenario file read [bytes] (the shipped ones are under 10 kB).
pub const MAX_SCENARIO_FILE_BYTES: u64 = 4 << 20;
/// Largest mesh file read [bytes].
pub const MAX_MESH_FILE_BYTES: u64 = 128 << 20;
/// Most triangles a mesh file may hold (checked against the header's declared counts before
/// parsing, where the format declares them: PLY, binary STL).
pub const MAX_MESH_TRIANGLES: usize = 4_000_000;
/// Most triangles meshing a tunnel graph may make before simplifying (the mine makes about
/// 2 million at its 0.1 m resolution).
pub const MAX_MESHING_TRIANGLES: f64 = 40e6;
/// Most meshing chunks (16 cells a side) a tunnel world's bounding box may hold.
pub const MAX_MESHING_CHUNKS: f64 = 4e6;
/// Voxel of the ground-truth evaluation grid the episode keeps over the world's bounds [m].
pub const EVALUATION_VOXEL_M: f64 = 0.2;
/// Most voxels of that grid over the world's bounding box (three bits each: 750 MB).
pub const MAX_EVALUATION_VOXELS: f64 = 2e9;
/// Longest mission budget [s] (one day of flight).
pub const MAX_MISSION_BUDGET_S: f64 = 86_400.0;

/// Voxels of the evaluation grid over a box of `extent_m`.
pub fn evaluation_voxels(extent_m: [f64; 3]) -> f64 {
    extent_m
        .iter()
        .map(|e| (e / EVALUATION_VOXEL_M).ceil() + 2.0)
        .product()
}

/// A byte count for messages: "1.2 GB".
pub fn human_bytes(b: f64) -> String {
    const UNITS: [&str; 5] = ["B", "kB", "MB", "GB", "TB"];
    let mut v = b;
    let mut u = 0;
    while v >= 1000.0 && u + 1 < UNITS.len() {
        v /= 1000.0;
        u += 1;
    }
    format!("{v:.1} {}", UNITS[u])
}

/// The bytes of `path`, reading at most `limit` + 1 of them (a FIFO or a device has no size to
/// check first); `Err(size)` when there are more than `limit`.
pub fn read_at_most(path: &std::path::Path, limit: u64) -> std::io::Result<Result<Vec<u8>, u64>> {
    use std::io::Read;
    let mut bytes = Vec::new();
    std::fs::File::open(path)?
        .take(limit + 1)
        .read_to_end(&mut bytes)?;
    if bytes.len() as u64 > limit {
        let size = std::fs::metadata(path).map_or(limit + 1, |m| m.len().max(limit + 1));
        return Ok(Err(size));
    }
    Ok(Ok(bytes))
}

/// The line `bytes` end on, counted as YAML counts them: LF, CR LF and a lone CR each end one.
pub fn yaml_lines(bytes: &[u8]) -> u64 {
    let mut n = 1;
    for (i, &b) in bytes.iter().enumerate() {
        if b == b'\n' || (b == b'\r' && bytes.get(i + 1) != Some(&b'\n')) {
            n += 1;
        }
    }
    n
}
