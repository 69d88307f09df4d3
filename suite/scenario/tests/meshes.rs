//! Mesh worlds: a closed box written as OBJ, STL and PLY loads with its transform applied;
//! missing, empty, degenerate, open and unknown-format meshes are `Mesh` errors.

#![allow(clippy::unwrap_used)] // tests may unwrap, helpers included

use std::path::{Path, PathBuf};

use scenario::{ScenarioError, WorldSpec, load};

/// Corners of the box [0,2] x [0,1] x [0,1].
const CORNERS: [[f32; 3]; 8] = [
    [0.0, 0.0, 0.0],
    [2.0, 0.0, 0.0],
    [2.0, 1.0, 0.0],
    [0.0, 1.0, 0.0],
    [0.0, 0.0, 1.0],
    [2.0, 0.0, 1.0],
    [2.0, 1.0, 1.0],
    [0.0, 1.0, 1.0],
];
/// The six faces as quads (0-based).
const QUADS: [[usize; 4]; 6] = [
    [0, 3, 2, 1],
    [4, 5, 6, 7],
    [0, 1, 5, 4],
    [1, 2, 6, 5],
    [2, 3, 7, 6],
    [3, 0, 4, 7],
];

fn triangles() -> Vec<[usize; 3]> {
    QUADS
        .iter()
        .flat_map(|q| [[q[0], q[1], q[2]], [q[0], q[2], q[3]]])
        .collect()
}

fn obj_text(quads: &[[usize; 4]]) -> String {
    let mut s = String::from("# box\no box\n");
    for c in CORNERS {
        s += &format!("v {} {} {}\n", c[0], c[1], c[2]);
    }
    for q in quads {
        s += &format!("f {} {} {} {}\n", q[0] + 1, q[1] + 1, q[2] + 1, q[3] + 1);
    }
    s
}

fn stl_bytes(tris: &[[usize; 3]]) -> Vec<u8> {
    let tris: Vec<stl_io::Triangle> = tris
        .iter()
        .map(|t| stl_io::Triangle {
            normal: stl_io::Normal::new([0.0, 0.0, 0.0]),
            vertices: t.map(|i| stl_io::Vertex::new(CORNERS[i])),
        })
        .collect();
    let mut out = Vec::new();
    stl_io::write_stl(&mut out, tris.iter()).unwrap();
    out
}

fn ply_ascii() -> String {
    let tris = triangles();
    let mut s = format!(
        "ply\nformat ascii 1.0\ncomment box\nelement vertex 8\nproperty float x\nproperty float y\n\
         property float z\nelement face {}\nproperty list uchar int vertex_indices\nend_header\n",
        tris.len()
    );
    for c in CORNERS {
        s += &format!("{} {} {}\n", c[0], c[1], c[2]);
    }
    for t in tris {
        s += &format!("3 {} {} {}\n", t[0], t[1], t[2]);
    }
    s
}

fn ply_binary() -> Vec<u8> {
    let mut b = b"ply\nformat binary_little_endian 1.0\nelement vertex 8\nproperty double x\n\
property double y\nproperty double z\nelement face 6\nproperty list uchar uint vertex_index\n\
end_header\n"
        .to_vec();
    for c in CORNERS {
        for x in c {
            b.extend_from_slice(&f64::from(x).to_le_bytes());
        }
    }
    for q in QUADS {
        b.push(4);
        for i in q {
            b.extend_from_slice(&(i as u32).to_le_bytes());
        }
    }
    b
}

/// Write `mesh_name` with `bytes` and a scenario naming it (with scale 2, yaw 90, shift x+10).
fn scenario_with_mesh(dir: &Path, mesh_name: &str, bytes: &[u8]) -> PathBuf {
    std::fs::create_dir_all(dir.join("meshes")).unwrap();
    std::fs::write(dir.join("meshes").join(mesh_name), bytes).unwrap();
    let yaml = format!(
        "seed: 1\nmission_budget_s: 100\nstart: {{ position_m: [9, 2, 1], yaw_deg: 0 }}\n\
         mesh:\n  file: meshes/{mesh_name}\n  scale: 2\n  translation_m: [10, 0, 0]\n  \
         rotation_deg: [0, 0, 90]\n"
    );
    let path = dir.join("box.yaml");
    std::fs::write(&path, yaml).unwrap();
    path
}

fn assert_box_transformed(path: &Path) {
    let s = load(path).unwrap_or_else(|e| panic!("{e}"));
    let WorldSpec::Mesh(m) = &s.world else {
        panic!("mesh world expected")
    };
    assert_eq!(m.mesh.vertices.len(), 8, "welded");
    assert_eq!(m.mesh.triangles.len(), 12);
    let (lo, hi) = m.mesh.bounds().unwrap();
    let want_lo = [8.0, 0.0, 0.0];
    let want_hi = [10.0, 4.0, 2.0];
    for k in 0..3 {
        assert!((lo[k] - want_lo[k]).abs() < 1e-5, "{lo:?}");
        assert!((hi[k] - want_hi[k]).abs() < 1e-5, "{hi:?}");
    }
    assert!(m.file.is_file(), "{}", m.file.display());
    // The mesh's own bytes are hashed for the result's provenance.
    let bytes = std::fs::read(&m.file).unwrap();
    assert_eq!(m.file_hash, blake3::hash(&bytes).to_hex().to_string());
}

#[test]
fn closed_box_loads_as_obj_with_transform() {
    let dir = tempfile::tempdir().unwrap();
    assert_box_transformed(&scenario_with_mesh(
        dir.path(),
        "box.obj",
        obj_text(&QUADS).as_bytes(),
    ));
}

#[test]
fn closed_box_loads_as_stl_with_transform() {
    let dir = tempfile::tempdir().unwrap();
    assert_box_transformed(&scenario_with_mesh(
        dir.path(),
        "box.stl",
        &stl_bytes(&triangles()),
    ));
}

#[test]
fn closed_box_loads_as_ascii_ply_with_transform() {
    let dir = tempfile::tempdir().unwrap();
    assert_box_transformed(&scenario_with_mesh(
        dir.path(),
        "box.ply",
        ply_ascii().as_bytes(),
    ));
}

#[test]
fn closed_box_loads_as_binary_ply_with_transform() {
    let dir = tempfile::tempdir().unwrap();
    assert_box_transformed(&scenario_with_mesh(dir.path(), "box.PLY", &ply_binary()));
}

#[track_caller]
fn mesh_error(path: &Path) -> String {
    match load(path) {
        Err(ScenarioError::Mesh {
            scenario, message, ..
        }) => {
            assert_eq!(scenario, path);
            message
        }
        other => panic!("expected a Mesh error, got {other:?}"),
    }
}

#[test]
fn missing_mesh() {
    let dir = tempfile::tempdir().unwrap();
    let path = scenario_with_mesh(dir.path(), "box.obj", b"");
    std::fs::remove_file(dir.path().join("meshes/box.obj")).unwrap();
    let m = mesh_error(&path);
    assert!(m.contains("not found"), "{m}");
}

#[test]
fn empty_mesh() {
    let dir = tempfile::tempdir().unwrap();
    let m = mesh_error(&scenario_with_mesh(
        dir.path(),
        "box.obj",
        b"# nothing\nv 0 0 0\n",
    ));
    assert!(m.contains("empty"), "{m}");
    let m = mesh_error(&scenario_with_mesh(dir.path(), "box.stl", &stl_bytes(&[])));
    assert!(m.contains("empty"), "{m}");
}

#[test]
fn degenerate_only_mesh() {
    let dir = tempfile::tempdir().unwrap();
    let obj = "v 0 0 0\nv 1 0 0\nv 2 0 0\nv 0 0 0\nf 1 2 3\nf 1 4 2\n";
    let m = mesh_error(&scenario_with_mesh(dir.path(), "flat.obj", obj.as_bytes()));
    assert!(m.contains("all 2 triangles are degenerate"), "{m}");
}

#[test]
fn non_manifold_mesh() {
    let dir = tempfile::tempdir().unwrap();
    // The box without its top: the four top edges are used by one triangle each.
    let m = mesh_error(&scenario_with_mesh(
        dir.path(),
        "open.obj",
        obj_text(&[QUADS[0], QUADS[2], QUADS[3], QUADS[4], QUADS[5]]).as_bytes(),
    ));
    assert!(m.contains("not a closed surface"), "{m}");
    assert!(m.contains("4 of 17 edges"), "{m}");
    assert!(m.contains("e.g. the edge ("), "{m}");
}

#[test]
fn unparsable_mesh() {
    let dir = tempfile::tempdir().unwrap();
    let m = mesh_error(&scenario_with_mesh(
        dir.path(),
        "bad.ply",
        b"ply\nformat nonsense\n",
    ));
    assert!(m.contains("cannot parse the PLY file"), "{m}");
}

#[test]
fn unknown_extension() {
    let dir = tempfile::tempdir().unwrap();
    let m = mesh_error(&scenario_with_mesh(dir.path(), "box.fbx", b"x"));
    assert!(m.contains(".fbx") && m.contains(".obj"), "{m}");
}

#[test]
fn mesh_scale_must_be_positive() {
    let dir = tempfile::tempdir().unwrap();
    let path = scenario_with_mesh(dir.path(), "box.obj", obj_text(&QUADS).as_bytes());
    let text = std::fs::read_to_string(&path)
        .unwrap()
        .replace("scale: 2", "scale: -2");
    std::fs::write(&path, text).unwrap();
    match load(&path) {
        Err(ScenarioError::Invalid {
            line,
            column,
            field,
            ..
        }) => assert_eq!((line, column, field.as_str()), (6, 10, "mesh.scale")),
        other => panic!("{other:?}"),
    }
}
