//! Mesh-file import: OBJ, STL and PLY read into a welded, transformed [`SurfaceMesh`].
//! Also checks that the surface is usable: not empty, not all degenerate, closed (manifold).

use std::collections::HashMap;
use std::io::Cursor;
use std::path::Path;

use glam::{DMat3, DVec3};

use crate::{ScenarioError, SurfaceMesh};

/// Placement of a mesh in the world: `p_world = R * (scale * p_file) + translation`,
/// with `R = Rz(yaw) * Ry(pitch) * Rx(roll)`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MeshTransform {
    /// Uniform scale (> 0).
    pub scale: f64,
    /// Roll, pitch, yaw [rad] about x, y, z.
    pub rotation_rad: [f64; 3],
    /// Translation [m], applied last.
    pub translation_m: [f64; 3],
}

impl Default for MeshTransform {
    fn default() -> Self {
        MeshTransform {
            scale: 1.0,
            rotation_rad: [0.0; 3],
            translation_m: [0.0; 3],
        }
    }
}

impl MeshTransform {
    /// The rotation matrix `Rz * Ry * Rx`.
    pub fn rotation(&self) -> DMat3 {
        let [roll, pitch, yaw] = self.rotation_rad;
        DMat3::from_rotation_z(yaw) * DMat3::from_rotation_y(pitch) * DMat3::from_rotation_x(roll)
    }

    /// Apply the transform to one point.
    #[cfg(test)]
    pub fn apply(&self, p: [f64; 3]) -> [f64; 3] {
        let q = self.rotation() * (DVec3::from_array(p) * self.scale)
            + DVec3::from_array(self.translation_m);
        q.to_array()
    }
}

/// Vertices and triangles as read from a file, before transform and welding.
struct RawMesh {
    positions: Vec<[f64; 3]>,
    triangles: Vec<[usize; 3]>,
}

/// Read `mesh` (named by the scenario file `scenario`), transform, weld and check it; with
/// the blake3 (hex) of the bytes read.
pub fn load_mesh(
    scenario: &Path,
    mesh: &Path,
    transform: &MeshTransform,
) -> Result<(SurfaceMesh, String), ScenarioError> {
    let err = |message: String| ScenarioError::Mesh {
        scenario: scenario.to_path_buf(),
        mesh: mesh.to_path_buf(),
        message,
    };
    let ext = mesh
        .extension()
        .and_then(|e| e.to_str())
        .map(str::to_ascii_lowercase)
        .unwrap_or_default();
    if !matches!(ext.as_str(), "obj" | "stl" | "ply") {
        let shown = if ext.is_empty() {
            "no extension".to_string()
        } else {
            format!("unknown extension `.{ext}`")
        };
        return Err(err(format!("{shown}; allowed are .obj, .stl and .ply")));
    }
    let limit = crate::limits::MAX_MESH_FILE_BYTES;
    let bytes = match crate::limits::read_at_most(mesh, limit) {
        Ok(Ok(b)) => b,
        Ok(Err(size)) => {
            return Err(err(format!(
                "the file is {size} bytes; mesh files are limited to {limit} bytes ({})",
                crate::limits::human_bytes(limit as f64)
            )));
        }
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => {
            return Err(err(
                "file not found (paths are relative to the scenario file's folder)".to_string(),
            ));
        }
        Err(e) => return Err(err(format!("cannot read the file: {e}"))),
    };
    let hash = blake3::hash(&bytes).to_hex().to_string();
    Ok((
        parse_mesh_bytes(&ext, &bytes, transform).map_err(err)?,
        hash,
    ))
}

/// Parse, transform, weld and check a mesh from its bytes; `ext` is `obj`, `stl` or `ply`
/// (lower case). Errors are plain messages, which [`load_mesh`] prefixes with the files.
pub fn parse_mesh_bytes(
    ext: &str,
    bytes: &[u8],
    transform: &MeshTransform,
) -> Result<SurfaceMesh, String> {
    let raw = match ext {
        "obj" => read_obj(bytes),
        "stl" => read_stl(bytes),
        "ply" => read_ply(bytes),
        other => Err(format!("unknown extension {other}")),
    }
    .map_err(|m| format!("cannot parse the {} file: {m}", ext.to_uppercase()))?;
    let limit = crate::limits::MAX_MESH_TRIANGLES;
    if raw.triangles.len() > limit {
        return Err(format!(
            "the mesh has {} triangles; the limit is {limit}",
            raw.triangles.len()
        ));
    }
    finish(raw, transform)
}

fn read_obj(bytes: &[u8]) -> Result<RawMesh, String> {
    // Other tobj features (`merging`, `reordering`) add fields; keep the struct update.
    #[allow(clippy::needless_update)]
    let options = tobj::LoadOptions {
        triangulate: true,
        single_index: false,
        ignore_points: true,
        ignore_lines: true,
        ..Default::default()
    };
    let mut reader = Cursor::new(bytes);
    let (models, _materials) = tobj::load_obj_buf(&mut reader, &options, |_| {
        Err(tobj::LoadError::OpenFileFailed)
    })
    .map_err(|e| e.to_string())?;
    let mut out = RawMesh {
        positions: Vec::new(),
        triangles: Vec::new(),
    };
    for model in models {
        let base = out.positions.len();
        let m = model.mesh;
        out.positions.extend(
            m.positions
                .chunks_exact(3)
                .map(|c| [f64::from(c[0]), f64::from(c[1]), f64::from(c[2])]),
        );
        let count = out.positions.len();
        for (t, tri) in m.indices.chunks_exact(3).enumerate() {
            let mut idx = [0usize; 3];
            for (k, &i) in tri.iter().enumerate() {
                let i = base + i as usize;
                if i >= count {
                    return Err(format!(
                        "face {t} of object `{}` refers to a missing vertex",
                        model.name
                    ));
                }
                idx[k] = i;
            }
            out.triangles.push(idx);
        }
    }
    Ok(out)
}

fn read_stl(bytes: &[u8]) -> Result<RawMesh, String> {
    if !bytes.starts_with(b"solid") && bytes.len() >= 84 {
        let declared = u32::from_le_bytes([bytes[80], bytes[81], bytes[82], bytes[83]]) as usize;
        let limit = crate::limits::MAX_MESH_TRIANGLES;
        if declared > limit {
            return Err(format!(
                "the binary STL header declares {declared} facets; meshes are limited to {limit} triangles"
            ));
        }
    }
    let mut reader = Cursor::new(bytes);
    let indexed = stl_io::read_stl(&mut reader).map_err(|e| e.to_string())?;
    let positions: Vec<[f64; 3]> = indexed
        .vertices
        .iter()
        .map(|v| [f64::from(v[0]), f64::from(v[1]), f64::from(v[2])])
        .collect();
    let n = positions.len();
    let mut triangles = Vec::with_capacity(indexed.faces.len());
    for (t, f) in indexed.faces.iter().enumerate() {
        if f.vertices.iter().any(|&i| i >= n) {
            return Err(format!("facet {t} refers to a missing vertex"));
        }
        triangles.push(f.vertices);
    }
    Ok(RawMesh {
        positions,
        triangles,
    })
}

fn ply_scalar(p: &ply_rs::ply::Property) -> Option<f64> {
    use ply_rs::ply::Property as P;
    Some(match p {
        P::Char(v) => f64::from(*v),
        P::UChar(v) => f64::from(*v),
        P::Short(v) => f64::from(*v),
        P::UShort(v) => f64::from(*v),
        P::Int(v) => f64::from(*v),
        P::UInt(v) => f64::from(*v),
        P::Float(v) => f64::from(*v),
        P::Double(v) => *v,
        _ => return None,
    })
}

fn ply_index_list(p: &ply_rs::ply::Property) -> Option<Vec<i64>> {
    use ply_rs::ply::Property as P;
    Some(match p {
        P::ListChar(v) => v.iter().map(|&i| i64::from(i)).collect(),
        P::ListUChar(v) => v.iter().map(|&i| i64::from(i)).collect(),
        P::ListShort(v) => v.iter().map(|&i| i64::from(i)).collect(),
        P::ListUShort(v) => v.iter().map(|&i| i64::from(i)).collect(),
        P::ListInt(v) => v.iter().map(|&i| i64::from(i)).collect(),
        P::ListUInt(v) => v.iter().map(|&i| i64::from(i)).collect(),
        _ => return None,
    })
}

/// Bytes of one PLY scalar type; `None` for a name PLY does not have.
fn ply_type_bytes(t: &str) -> Option<u128> {
    Some(match t {
        "char" | "uchar" | "int8" | "uint8" => 1,
        "short" | "ushort" | "int16" | "uint16" => 2,
        "int" | "uint" | "float" | "int32" | "uint32" | "float32" => 4,
        "double" | "float64" => 8,
        _ => return None,
    })
}

/// Refuse a PLY header whose declared element counts cannot fit in the bytes after it (or whose
/// elements have no properties), before the parser allocates one record per declared element:
/// a 4-billion `face` count in a 300-byte file must not become 4 billion records.
fn check_ply_counts(bytes: &[u8]) -> Result<(), String> {
    let Some(end) = bytes.windows(10).position(|w| w == b"end_header") else {
        return Ok(()); // the parser says what is wrong
    };
    let header = String::from_utf8_lossy(&bytes[..end]);
    let data_start = bytes[end..]
        .iter()
        .position(|&b| b == b'\n')
        .map_or(bytes.len(), |p| end + p + 1);
    let payload = (bytes.len() - data_start) as u128;
    let binary = header.lines().any(|l| l.starts_with("format binary"));
    // (name, declared count, least bytes of one element)
    let mut elements: Vec<(String, u128, u128, usize)> = Vec::new();
    for line in header.lines() {
        let w: Vec<&str> = line.split_whitespace().collect();
        match w.as_slice() {
            ["element", name, count] => {
                let n: u128 = count
                    .parse()
                    .map_err(|_| format!("element `{name}` has count `{count}`, not a number"))?;
                elements.push(((*name).to_string(), n, 0, 0));
            }
            ["property", "list", count_type, _, _] => {
                if let Some(e) = elements.last_mut() {
                    let size = ply_type_bytes(count_type).unwrap_or(1);
                    e.2 += if binary { size } else { 2 };
                    e.3 += 1;
                }
            }
            ["property", t, _] => {
                if let Some(e) = elements.last_mut() {
                    e.2 += if binary {
                        ply_type_bytes(t).unwrap_or(1)
                    } else {
                        2
                    };
                    e.3 += 1;
                }
            }
            _ => {}
        }
    }
    let mut least: u128 = 0;
    let most = crate::limits::MAX_MESH_TRIANGLES as u128;
    for (name, n, size, props) in &elements {
        if *n > 0 && *props == 0 {
            return Err(format!(
                "element `{name}` declares {n} entries but no properties"
            ));
        }
        if *n > most {
            return Err(format!(
                "element `{name}` declares {n} entries; meshes are limited to {most} triangles"
            ));
        }
        least = least.saturating_add(n.saturating_mul(*size));
    }
    if !binary {
        // The last ASCII value needs no separator after it.
        least = least.saturating_sub(1);
    }
    if least > payload {
        let counts: Vec<String> = elements
            .iter()
            .map(|(name, n, _, _)| format!("{n} `{name}`"))
            .collect();
        return Err(format!(
            "the header declares {} elements, at least {least} bytes of data, but only {payload} \
             bytes follow it",
            counts.join(" and ")
        ));
    }
    Ok(())
}

fn read_ply(bytes: &[u8]) -> Result<RawMesh, String> {
    use ply_rs::ply::DefaultElement;
    check_ply_counts(bytes)?;
    // ply-rs is old; make sure a malformed file can never take the process down.
    let parsed = std::panic::catch_unwind(|| {
        let mut reader = Cursor::new(bytes);
        ply_rs::parser::Parser::<DefaultElement>::new().read_ply(&mut reader)
    })
    .map_err(|_| "the PLY parser failed on this file".to_string())?
    .map_err(|e| e.to_string())?;

    let vertices = parsed
        .payload
        .get("vertex")
        .ok_or_else(|| "no `vertex` element".to_string())?;
    let mut positions = Vec::with_capacity(vertices.len());
    for (i, v) in vertices.iter().enumerate() {
        let mut p = [0.0; 3];
        for (k, name) in ["x", "y", "z"].iter().enumerate() {
            p[k] = v
                .get(*name)
                .and_then(ply_scalar)
                .ok_or_else(|| format!("vertex {i} has no numeric `{name}` property"))?;
        }
        positions.push(p);
    }
    let n = positions.len();
    let mut triangles = Vec::new();
    if let Some(faces) = parsed.payload.get("face") {
        for (f, face) in faces.iter().enumerate() {
            let list = face
                .get("vertex_indices")
                .or_else(|| face.get("vertex_index"))
                .and_then(ply_index_list)
                .ok_or_else(|| {
                    format!("face {f} has no integer list `vertex_indices` or `vertex_index`")
                })?;
            let mut idx = Vec::with_capacity(list.len());
            for i in list {
                match usize::try_from(i) {
                    Ok(u) if u < n => idx.push(u),
                    _ => {
                        return Err(format!(
                            "face {f} refers to vertex {i} but the file has {n} vertices"
                        ));
                    }
                }
            }
            // Fan triangulation of polygons; faces with fewer than 3 corners are skipped.
            for k in 1..idx.len().saturating_sub(1) {
                triangles.push([idx[0], idx[k], idx[k + 1]]);
            }
        }
    }
    Ok(RawMesh {
        positions,
        triangles,
    })
}

/// Welding key: the f32 bit pattern, with -0.0 folded into 0.0.
fn weld_key(p: [f32; 3]) -> [u32; 3] {
    p.map(|c| {
        if c == 0.0 {
            0.0f32.to_bits()
        } else {
            c.to_bits()
        }
    })
}

fn fmt_point(p: [f32; 3]) -> String {
    format!("({}, {}, {})", p[0], p[1], p[2])
}

/// Transform, weld, drop degenerate triangles and check the surface is closed.
fn finish(raw: RawMesh, transform: &MeshTransform) -> Result<SurfaceMesh, String> {
    if raw.triangles.is_empty() {
        return Err("the mesh is empty: it has no triangles".to_string());
    }
    let rot = transform.rotation();
    let t = DVec3::from_array(transform.translation_m);
    let mut vertices: Vec<[f32; 3]> = Vec::new();
    let mut lookup: HashMap<[u32; 3], u32> = HashMap::new();
    let mut remap: Vec<u32> = Vec::with_capacity(raw.positions.len());
    for (i, p) in raw.positions.iter().enumerate() {
        let q = rot * (DVec3::from_array(*p) * transform.scale) + t;
        let q = [q.x as f32, q.y as f32, q.z as f32];
        if q.iter().any(|c| !c.is_finite()) {
            return Err(format!(
                "vertex {i} is not finite after the transform ({}, {}, {})",
                p[0], p[1], p[2]
            ));
        }
        let next = u32::try_from(vertices.len())
            .map_err(|_| "the mesh has more than 2^32 vertices".to_string())?;
        let index = *lookup.entry(weld_key(q)).or_insert(next);
        if index == next {
            vertices.push(q);
        }
        remap.push(index);
    }
    let total = raw.triangles.len();
    let mut triangles = Vec::with_capacity(total);
    for tri in &raw.triangles {
        let [a, b, c] = tri.map(|i| remap[i]);
        if a == b || b == c || a == c {
            continue;
        }
        let [pa, pb, pc] = [a, b, c].map(|i| {
            let v = vertices[i as usize];
            DVec3::new(f64::from(v[0]), f64::from(v[1]), f64::from(v[2]))
        });
        if (pb - pa).cross(pc - pa).length_squared() == 0.0 {
            continue;
        }
        triangles.push([a, b, c]);
    }
    if triangles.is_empty() {
        return Err(format!(
            "all {total} triangles are degenerate (repeated corners or zero area)"
        ));
    }
    // Closed surface: every undirected edge is shared by exactly two triangles.
    let mut edges: HashMap<(u32, u32), u32> = HashMap::new();
    for tri in &triangles {
        for k in 0..3 {
            let (a, b) = (tri[k], tri[(k + 1) % 3]);
            *edges.entry((a.min(b), a.max(b))).or_insert(0) += 1;
        }
    }
    let bad: Vec<(&(u32, u32), &u32)> = edges.iter().filter(|(_, n)| **n != 2).collect();
    if let Some((edge, count)) = bad.iter().min_by_key(|(e, _)| **e) {
        return Err(format!(
            "not a closed surface: {} of {} edges are not shared by exactly two triangles \
             (after welding identical vertices), e.g. the edge {} - {} is used by {} triangle(s)",
            bad.len(),
            edges.len(),
            fmt_point(vertices[edge.0 as usize]),
            fmt_point(vertices[edge.1 as usize]),
            count
        ));
    }
    Ok(SurfaceMesh {
        vertices,
        triangles,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Found by the fuzzer: declared counts that cannot fit the file are refused before the
    /// parser makes one record per declared element.
    #[test]
    fn ply_counts_that_cannot_fit_the_file_are_refused() {
        let no_props = "ply\nformat binary_little_endian 1.0\nelement vertex 3\nproperty float x\nproperty float y\nproperty float z\nelement face 4294967295\nend_header\n";
        let e =
            parse_mesh_bytes("ply", no_props.as_bytes(), &MeshTransform::default()).unwrap_err();
        assert!(e.contains("no properties"), "{e}");
        let short = "ply\nformat ascii 1.0\nelement vertex 3000000\nproperty float x\nproperty float y\nproperty float z\nend_header\n0 0 0\n";
        let e = parse_mesh_bytes("ply", short.as_bytes(), &MeshTransform::default()).unwrap_err();
        assert!(e.contains("only 6 bytes follow"), "{e}");
        let huge = short.replace("3000000", "1000000000");
        let e = parse_mesh_bytes("ply", huge.as_bytes(), &MeshTransform::default()).unwrap_err();
        assert!(e.contains("limited to 4000000 triangles"), "{e}");
        // A valid ASCII file whose last value has no newline after it still loads its counts.
        let one = "ply\nformat ascii 1.0\nelement vertex 1\nproperty float x\nproperty float y\nproperty float z\nend_header\n0 0 0";
        assert!(check_ply_counts(one.as_bytes()).is_ok());
    }

    /// A unit cube [0,1]^3 as 8 corners and 12 triangles, outward counter-clockwise.
    pub(crate) fn cube() -> (Vec<[f64; 3]>, Vec<[usize; 3]>) {
        let v = vec![
            [0.0, 0.0, 0.0],
            [1.0, 0.0, 0.0],
            [1.0, 1.0, 0.0],
            [0.0, 1.0, 0.0],
            [0.0, 0.0, 1.0],
            [1.0, 0.0, 1.0],
            [1.0, 1.0, 1.0],
            [0.0, 1.0, 1.0],
        ];
        let t = vec![
            [0, 2, 1],
            [0, 3, 2],
            [4, 5, 6],
            [4, 6, 7],
            [0, 1, 5],
            [0, 5, 4],
            [1, 2, 6],
            [1, 6, 5],
            [2, 3, 7],
            [2, 7, 6],
            [3, 0, 4],
            [3, 4, 7],
        ];
        (v, t)
    }

    #[test]
    fn cube_is_closed() {
        let (positions, triangles) = cube();
        let m = finish(
            RawMesh {
                positions,
                triangles,
            },
            &MeshTransform::default(),
        )
        .unwrap();
        assert_eq!(m.vertices.len(), 8);
        assert_eq!(m.triangles.len(), 12);
    }

    #[test]
    fn open_box_is_rejected_with_count_and_edge() {
        let (positions, mut triangles) = cube();
        triangles.truncate(10);
        let e = finish(
            RawMesh {
                positions,
                triangles,
            },
            &MeshTransform::default(),
        )
        .unwrap_err();
        assert!(e.contains("4 of 17 edges"), "{e}");
        assert!(e.contains("e.g. the edge ("), "{e}");
    }

    #[test]
    fn transform_order_is_scale_rotate_translate() {
        let t = MeshTransform {
            scale: 2.0,
            rotation_rad: [0.0, 0.0, std::f64::consts::FRAC_PI_2],
            translation_m: [10.0, 0.0, 0.0],
        };
        let p = t.apply([1.0, 0.0, 0.0]);
        assert!(
            (p[0] - 10.0).abs() < 1e-12 && (p[1] - 2.0).abs() < 1e-12,
            "{p:?}"
        );
        // Roll first, then yaw: x-axis roll keeps (1,0,0); a point on y goes to z.
        let t = MeshTransform {
            scale: 1.0,
            rotation_rad: [
                std::f64::consts::FRAC_PI_2,
                0.0,
                std::f64::consts::FRAC_PI_2,
            ],
            translation_m: [0.0; 3],
        };
        let p = t.apply([0.0, 1.0, 0.0]);
        assert!(p[0].abs() < 1e-12 && p[1].abs() < 1e-12 && (p[2] - 1.0).abs() < 1e-12);
    }

    #[test]
    fn ply_polygons_are_fanned() {
        let ply = "ply\nformat ascii 1.0\nelement vertex 8\nproperty float x\nproperty float y\n\
                   property float z\nelement face 6\nproperty list uchar int vertex_index\n\
                   end_header\n0 0 0\n1 0 0\n1 1 0\n0 1 0\n0 0 1\n1 0 1\n1 1 1\n0 1 1\n\
                   4 0 3 2 1\n4 4 5 6 7\n4 0 1 5 4\n4 1 2 6 5\n4 2 3 7 6\n4 3 0 4 7\n";
        let m = parse_mesh_bytes("ply", ply.as_bytes(), &MeshTransform::default()).unwrap();
        assert_eq!(m.triangles.len(), 12);
    }

    #[test]
    fn garbage_does_not_panic() {
        for ext in ["obj", "stl", "ply"] {
            for bytes in [
                &b""[..],
                b"ply\nformat",
                b"\x00\x01\x02solid",
                &[0xffu8; 300][..],
            ] {
                let _ = parse_mesh_bytes(ext, bytes, &MeshTransform::default());
            }
        }
    }
}
