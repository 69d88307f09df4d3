//! Mesh inputs: small closed meshes written as OBJ, ASCII and binary STL, ASCII and binary PLY,
//! then truncated, given wrong counts, out-of-range indices, NaN vertices, huge declared sizes,
//! another format's bytes, or noise.

use rand::RngExt;
use rand_chacha::ChaCha8Rng;

use crate::Input;

type Mesh = (Vec<[f32; 3]>, Vec<[u32; 3]>);

/// A closed box with outward faces.
fn cube() -> Mesh {
    let v = (0..8)
        .map(|i| {
            [
                f32::from(u8::from(i & 1 != 0)) * 4.0,
                f32::from(u8::from(i & 2 != 0)) * 3.0,
                f32::from(u8::from(i & 4 != 0)) * 2.0,
            ]
        })
        .collect();
    let t = vec![
        [0, 2, 1],
        [1, 2, 3],
        [4, 5, 6],
        [5, 7, 6],
        [0, 1, 4],
        [1, 5, 4],
        [2, 6, 3],
        [3, 6, 7],
        [0, 4, 2],
        [2, 4, 6],
        [1, 3, 5],
        [3, 7, 5],
    ];
    (v, t)
}

/// A closed prism of `n` sides along x (a short tunnel piece with end caps).
fn prism(n: u32) -> Mesh {
    let mut v = Vec::new();
    for end in 0..2 {
        for k in 0..n {
            let a = std::f32::consts::TAU * k as f32 / n as f32;
            v.push([10.0 * end as f32, 2.0 * a.cos(), 2.0 * a.sin()]);
        }
    }
    v.push([0.0, 0.0, 0.0]);
    v.push([10.0, 0.0, 0.0]);
    let (c0, c1) = (2 * n, 2 * n + 1);
    let mut t = Vec::new();
    for k in 0..n {
        let k1 = (k + 1) % n;
        t.push([k, n + k, k1]);
        t.push([k1, n + k, n + k1]);
        t.push([c0, k, k1]);
        t.push([c1, n + k1, n + k]);
    }
    (v, t)
}

fn obj(m: &Mesh) -> Vec<u8> {
    let mut s = String::from("# fuzz seed\no seed\n");
    for p in &m.0 {
        s.push_str(&format!("v {} {} {}\n", p[0], p[1], p[2]));
    }
    for t in &m.1 {
        s.push_str(&format!("f {} {} {}\n", t[0] + 1, t[1] + 1, t[2] + 1));
    }
    s.into_bytes()
}

fn stl_ascii(m: &Mesh) -> Vec<u8> {
    let mut s = String::from("solid seed\n");
    for t in &m.1 {
        s.push_str("facet normal 0 0 0\n outer loop\n");
        for &i in t {
            let p = m.0[i as usize];
            s.push_str(&format!("  vertex {} {} {}\n", p[0], p[1], p[2]));
        }
        s.push_str(" endloop\nendfacet\n");
    }
    s.push_str("endsolid seed\n");
    s.into_bytes()
}

fn stl_binary(m: &Mesh) -> Vec<u8> {
    let mut b = vec![0u8; 80];
    b.extend((m.1.len() as u32).to_le_bytes());
    for t in &m.1 {
        b.extend([0u8; 12]);
        for &i in t {
            for c in m.0[i as usize] {
                b.extend(c.to_le_bytes());
            }
        }
        b.extend([0u8; 2]);
    }
    b
}

fn ply(m: &Mesh, binary: bool) -> Vec<u8> {
    let format = if binary {
        "binary_little_endian"
    } else {
        "ascii"
    };
    let mut b = format!(
        "ply\nformat {format} 1.0\nelement vertex {}\nproperty float x\nproperty float y\nproperty float z\nelement face {}\nproperty list uchar int vertex_indices\nend_header\n",
        m.0.len(),
        m.1.len()
    )
    .into_bytes();
    if binary {
        for p in &m.0 {
            for c in p {
                b.extend(c.to_le_bytes());
            }
        }
        for t in &m.1 {
            b.push(3);
            for &i in t {
                b.extend((i as i32).to_le_bytes());
            }
        }
    } else {
        for p in &m.0 {
            b.extend(format!("{} {} {}\n", p[0], p[1], p[2]).into_bytes());
        }
        for t in &m.1 {
            b.extend(format!("3 {} {} {}\n", t[0], t[1], t[2]).into_bytes());
        }
    }
    b
}

/// Where the binary payload starts (after the header), for binary-aware mutations.
fn payload_start(ext: &str, bytes: &[u8]) -> usize {
    match ext {
        "stl" if !bytes.starts_with(b"solid") => 84.min(bytes.len()),
        "ply" => bytes
            .windows(11)
            .position(|w| w == b"end_header\n")
            .map_or(0, |p| p + 11),
        _ => 0,
    }
}

/// Largest input made [bytes]: the readers' memory is judged against the input's size.
pub const MAX_INPUT_BYTES: usize = 8 << 20;

/// Make one mesh input.
pub fn input(rng: &mut ChaCha8Rng) -> Input {
    let mesh = if rng.random_range(0..2) == 0 {
        cube()
    } else {
        prism(rng.random_range(3..24))
    };
    let (ext, mut bytes): (&'static str, Vec<u8>) = match rng.random_range(0..5) {
        0 => ("obj", obj(&mesh)),
        1 => ("stl", stl_ascii(&mesh)),
        2 => ("stl", stl_binary(&mesh)),
        3 => ("ply", ply(&mesh, false)),
        _ => ("ply", ply(&mesh, true)),
    };
    let mut mutations = Vec::new();
    for _ in 0..rng.random_range(1..=3) {
        mutations.push(mutate(ext, &mut bytes, rng));
    }
    Input {
        bytes,
        ext,
        mutations,
    }
}

const ODD_NUMBERS: &[&str] = &[
    "nan",
    "NaN",
    "inf",
    "-inf",
    "1e39",
    "-1e39",
    "3.4e38",
    "1e-46",
    "0",
    "-0",
    "99999999999",
    "4294967295",
    "4294967296",
    "-1",
    "-2147483649",
    "1e",
    "",
    "0x10",
    "1.5",
];

fn number_spans(bytes: &[u8], from: usize) -> Vec<(usize, usize)> {
    let mut out = Vec::new();
    let mut i = from;
    while i < bytes.len() {
        let c = bytes[i];
        let prev_ok = i == 0 || bytes[i - 1].is_ascii_whitespace();
        if prev_ok && (c.is_ascii_digit() || c == b'-') {
            let s = i;
            while i < bytes.len() && !bytes[i].is_ascii_whitespace() {
                i += 1;
            }
            out.push((s, i));
        } else {
            i += 1;
        }
    }
    out
}

fn mutate(ext: &str, bytes: &mut Vec<u8>, rng: &mut ChaCha8Rng) -> &'static str {
    let text =
        ext == "obj" || bytes.starts_with(b"solid") || bytes.starts_with(b"ply\nformat ascii");
    let start = payload_start(ext, bytes);
    match rng.random_range(0..8) {
        0 => {
            let cut = rng.random_range(0..=bytes.len());
            bytes.truncate(cut);
            "truncated"
        }
        1 => {
            for _ in 0..rng.random_range(1..=16) {
                if bytes.is_empty() {
                    break;
                }
                let i = rng.random_range(0..bytes.len());
                bytes[i] ^= 1 << rng.random_range(0..8);
            }
            "flipped bits"
        }
        2 => {
            // A declared count made wrong: STL's facet count, PLY's element sizes.
            let huge = [0u32, 1, 7, 1000, 1 << 24, u32::MAX][rng.random_range(0..6)];
            if ext == "stl" && !bytes.starts_with(b"solid") && bytes.len() >= 84 {
                bytes[80..84].copy_from_slice(&huge.to_le_bytes());
            } else if ext == "ply" {
                let which: &[u8] = if rng.random_range(0..2) == 0 {
                    b"element vertex "
                } else {
                    b"element face "
                };
                let header = &bytes[..start];
                if let Some(p) = header.windows(which.len()).position(|w| w == which) {
                    let s = p + which.len();
                    let e = header[s..]
                        .iter()
                        .position(|&b| b == b'\n')
                        .map_or(header.len(), |e| s + e);
                    bytes.splice(s..e, huge.to_string().into_bytes());
                }
            } else {
                return number_text(bytes, rng);
            }
            "wrong declared count"
        }
        3 if text => number_text(bytes, rng),
        3 | 4 => {
            // Binary payload: a float made NaN or infinite, or an index out of range.
            if bytes.len() < start + 4 {
                return "too short for payload";
            }
            let i = rng.random_range(start..bytes.len() - 3);
            let v: [u8; 4] = match rng.random_range(0..4) {
                0 => f32::NAN.to_le_bytes(),
                1 => f32::INFINITY.to_le_bytes(),
                2 => i32::MAX.to_le_bytes(),
                _ => (-1i32).to_le_bytes(),
            };
            bytes[i..i + 4].copy_from_slice(&v);
            "payload value NaN, infinite or out of range"
        }
        5 => {
            // Lines dropped or repeated (counts no longer match the data).
            let lines: Vec<usize> = std::iter::once(0)
                .chain(
                    bytes
                        .iter()
                        .enumerate()
                        .filter(|(_, b)| **b == b'\n')
                        .map(|(i, _)| i + 1),
                )
                .filter(|&i| i < bytes.len())
                .collect();
            if lines.is_empty() {
                return "empty";
            }
            let k = rng.random_range(0..lines.len());
            let end = lines.get(k + 1).copied().unwrap_or(bytes.len());
            if rng.random_range(0..2) == 0 {
                bytes.drain(lines[k]..end);
            } else {
                let line = bytes[lines[k]..end].to_vec();
                let fit = (MAX_INPUT_BYTES.saturating_sub(bytes.len())) / line.len().max(1);
                let times = rng.random_range(1..100).min(fit);
                bytes.splice(end..end, line.repeat(times));
            }
            "lines dropped or repeated"
        }
        6 => {
            // Another format's bytes under this extension.
            let m = cube();
            *bytes = match rng.random_range(0..4) {
                0 => obj(&m),
                1 => stl_binary(&m),
                2 => ply(&m, true),
                _ => b"\0\0\0\0garbage".to_vec(),
            };
            "another format's bytes"
        }
        _ => {
            // Faces pointing past the vertices, or at none.
            if text {
                return number_text(bytes, rng);
            }
            let v = [u32::MAX, 1 << 31, 100_000][rng.random_range(0..3)];
            if bytes.len() >= start + 4 {
                let i = rng.random_range(start..bytes.len() - 3);
                bytes[i..i + 4].copy_from_slice(&v.to_le_bytes());
            }
            "index out of range"
        }
    }
}

/// A number of a text format replaced: NaN, infinity, overflow, a negative or huge index.
fn number_text(bytes: &mut Vec<u8>, rng: &mut ChaCha8Rng) -> &'static str {
    let spans = number_spans(bytes, 0);
    if spans.is_empty() {
        return "no number";
    }
    let (s, e) = spans[rng.random_range(0..spans.len())];
    let t = ODD_NUMBERS[rng.random_range(0..ODD_NUMBERS.len())];
    bytes.splice(s..e, t.bytes());
    "number NaN, infinite, huge or negative"
}
