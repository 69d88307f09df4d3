//! Tunnel geometry: the signed distance of a tunnel graph (negative in free space, positive in
//! rock) and its watertight surface mesh, built by chunked surface nets and simplified.
//!
//! The free space is the union of swept cross-sections (one per segment, flat caps at dead
//! ends), plus a *joint* at every node where two or more segments meet: the node's section
//! revolved about the vertical axis, so bends and junctions have no gaps. Obstructions are
//! subtracted; wall roughness adds seeded fractal noise to the distance.

use std::collections::HashMap;

use fast_surface_nets::ndshape::{ConstShape, ConstShape3u32};
use fast_surface_nets::{SurfaceNetsBuffer, surface_nets};
use glam::{DVec2, DVec3};
use noise::{Fbm, MultiFractal, NoiseFn, Perlin};
use rayon::prelude::*;

use crate::{
    CrossSection, Obstruction, Scenario, ScenarioError, SurfaceMesh, TunnelGraph, WorldSpec,
};

/// Interior cells of one meshing chunk per axis.
const CHUNK_CELLS: u32 = 16;
/// Samples per padded chunk axis (one sample of overlap on each side).
type ChunkShape = ConstShape3u32<18, 18, 18>;

impl CrossSection {
    /// Signed distance of the 2D section at lateral offset `u` and vertical offset `v` from its
    /// centre [m]; negative inside.
    pub fn distance_2d(&self, u: f64, v: f64) -> f64 {
        match *self {
            CrossSection::Circle { radius_m } => (u * u + v * v).sqrt() - radius_m,
            CrossSection::Rectangle { width_m, height_m } => {
                box_2d(u, v, width_m / 2.0, height_m / 2.0)
            }
            CrossSection::Horseshoe { width_m, height_m } => {
                let r = width_m / 2.0;
                let arch_v = height_m / 2.0 - r;
                // Walls from the floor up to the arch's springline, then a semicircular arch.
                let walls_half_h = (arch_v + height_m / 2.0) / 2.0;
                let walls_mid = (arch_v - height_m / 2.0) / 2.0;
                let walls = box_2d(u, v - walls_mid, r, walls_half_h);
                let arch = (u * u + (v - arch_v) * (v - arch_v)).sqrt() - r;
                // The arch's full circle keeps the union's interior distances exact at the
                // springline; cutting at the floor keeps a low section's floor flat.
                walls.min(arch).max(-(v + height_m / 2.0))
            }
        }
    }

    /// Half extents `(lateral, vertical)` of the section's bounding box [m].
    pub fn half_extents(&self) -> (f64, f64) {
        match *self {
            CrossSection::Circle { radius_m } => (radius_m, radius_m),
            CrossSection::Rectangle { width_m, height_m }
            | CrossSection::Horseshoe { width_m, height_m } => (width_m / 2.0, height_m / 2.0),
        }
    }

    /// Linear blend between two sections of the same kind (`t` in 0..=1); `self` if kinds differ.
    pub fn lerp(&self, other: &CrossSection, t: f64) -> CrossSection {
        let l = |a: f64, b: f64| a + (b - a) * t;
        match (*self, *other) {
            (CrossSection::Circle { radius_m: a }, CrossSection::Circle { radius_m: b }) => {
                CrossSection::Circle { radius_m: l(a, b) }
            }
            (
                CrossSection::Rectangle {
                    width_m: wa,
                    height_m: ha,
                },
                CrossSection::Rectangle {
                    width_m: wb,
                    height_m: hb,
                },
            ) => CrossSection::Rectangle {
                width_m: l(wa, wb),
                height_m: l(ha, hb),
            },
            (
                CrossSection::Horseshoe {
                    width_m: wa,
                    height_m: ha,
                },
                CrossSection::Horseshoe {
                    width_m: wb,
                    height_m: hb,
                },
            ) => CrossSection::Horseshoe {
                width_m: l(wa, wb),
                height_m: l(ha, hb),
            },
            _ => *self,
        }
    }
}

fn box_2d(u: f64, v: f64, half_u: f64, half_v: f64) -> f64 {
    let d = DVec2::new(u.abs() - half_u, v.abs() - half_v);
    d.max(DVec2::ZERO).length() + d.x.max(d.y).min(0.0)
}

/// One chunk's surface-nets output: the global cell of each vertex, the vertex positions [m]
/// and the chunk-local triangle indices.
type ChunkMesh = (Vec<[u32; 3]>, Vec<[f32; 3]>, Vec<u32>);

/// One piece of free space.
#[derive(Debug, Clone)]
enum Piece {
    /// A section swept along a straight segment.
    Sweep {
        a: DVec3,
        b: DVec3,
        /// Unit horizontal direction a → b.
        dir_xy: DVec2,
        /// Horizontal length [m].
        len_xy: f64,
        section_a: CrossSection,
        section_b: CrossSection,
    },
    /// A section revolved about the vertical through a node.
    Joint {
        center: DVec3,
        section: CrossSection,
    },
}

impl Piece {
    fn distance(&self, p: DVec3) -> f64 {
        match self {
            Piece::Sweep {
                a,
                b,
                dir_xy,
                len_xy,
                section_a,
                section_b,
            } => {
                let d = p - *a;
                let along = d.truncate().dot(*dir_xy);
                let t = (along / len_xy).clamp(0.0, 1.0);
                let c = *a + (*b - *a) * t;
                let rel = p - c;
                let u = rel.x * -dir_xy.y + rel.y * dir_xy.x;
                let section = section_a.lerp(section_b, t);
                let s2d = section.distance_2d(u, rel.z);
                // Distance past the nearer end cap (negative between the caps).
                let cap = (-along).max(along - len_xy);
                let w = DVec2::new(s2d, cap);
                w.x.max(w.y).min(0.0) + w.max(DVec2::ZERO).length()
            }
            Piece::Joint { center, section } => {
                let rel = p - *center;
                section.distance_2d(rel.truncate().length(), rel.z)
            }
        }
    }

    /// Axis-aligned bounds of the piece's free space.
    fn bounds(&self) -> (DVec3, DVec3) {
        match self {
            Piece::Sweep {
                a,
                b,
                section_a,
                section_b,
                ..
            } => {
                let (ua, va) = section_a.half_extents();
                let (ub, vb) = section_b.half_extents();
                let r = DVec3::new(ua.max(ub), ua.max(ub), va.max(vb));
                (a.min(*b) - r, a.max(*b) + r)
            }
            Piece::Joint { center, section } => {
                let (u, v) = section.half_extents();
                let r = DVec3::new(u, u, v);
                (*center - r, *center + r)
            }
        }
    }
}

fn obstruction_distance(o: &Obstruction, p: DVec3) -> f64 {
    match *o {
        Obstruction::Rubble {
            base_center_m,
            radius_m,
            height_m,
        } => {
            let q = (p - DVec3::from(base_center_m)) / DVec3::new(radius_m, radius_m, height_m);
            (q.length() - 1.0) * radius_m.min(height_m)
        }
        Obstruction::Block {
            center_m,
            size_m,
            yaw_rad,
        } => {
            let rel = p - DVec3::from(center_m);
            let (s, c) = yaw_rad.sin_cos();
            let local = DVec3::new(c * rel.x + s * rel.y, -s * rel.x + c * rel.y, rel.z);
            let d = local.abs() - DVec3::from(size_m) / 2.0;
            d.max(DVec3::ZERO).length() + d.max_element().min(0.0)
        }
    }
}

/// Memory meshing holds per triangle before simplifying [bytes]: indices, the vertices they
/// share, the weld table and the per-chunk buffers (measured order of magnitude).
pub const MESHING_BYTES_PER_TRIANGLE: f64 = 64.0;

/// The cost of meshing a tunnel world, estimated before meshing it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MeshingCost {
    /// Meshing chunks in the world's bounding box (each one is visited).
    pub chunks: f64,
    /// Triangles before simplification (an upper estimate).
    pub triangles: f64,
    /// Memory those triangles need while meshing [bytes].
    pub bytes: f64,
}

/// The signed distance field of a tunnel world [m]: negative in free space, positive in rock.
///
/// Exact for smooth straight tunnels; on slopes and with roughness it is a bounded
/// approximation whose zero set is the wall, which is all meshing and inside tests need.
pub struct TunnelSdf {
    pieces: Vec<Piece>,
    obstructions: Vec<Obstruction>,
    roughness: Option<(Fbm<Perlin>, f64, f64)>,
    lo: DVec3,
    hi: DVec3,
}

impl std::fmt::Debug for TunnelSdf {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("TunnelSdf")
            .field("pieces", &self.pieces.len())
            .field("obstructions", &self.obstructions.len())
            .field("rough", &self.roughness.is_some())
            .finish()
    }
}

impl TunnelSdf {
    /// Builds the field of a (validated) tunnel graph.
    pub fn new(graph: &TunnelGraph) -> Self {
        let mut pieces = Vec::new();
        // The largest section meeting at each node, for its joint.
        let mut joint: Vec<(usize, Option<CrossSection>)> = vec![(0, None); graph.nodes.len()];
        let area = |s: &CrossSection| {
            let (u, v) = s.half_extents();
            u * v
        };
        for seg in &graph.segments {
            let a = DVec3::from(graph.nodes[seg.from].position_m);
            let b = DVec3::from(graph.nodes[seg.to].position_m);
            let d = (b - a).truncate();
            let len_xy = d.length();
            pieces.push(Piece::Sweep {
                a,
                b,
                dir_xy: d / len_xy,
                len_xy,
                section_a: seg.section,
                section_b: seg.section_end,
            });
            for (node, section) in [(seg.from, seg.section), (seg.to, seg.section_end)] {
                let entry = &mut joint[node];
                entry.0 += 1;
                if entry.1.is_none_or(|s| area(&section) > area(&s)) {
                    entry.1 = Some(section);
                }
            }
        }
        for (node, (degree, section)) in joint.iter().enumerate() {
            if let (true, Some(section)) = (*degree >= 2, section) {
                pieces.push(Piece::Joint {
                    center: DVec3::from(graph.nodes[node].position_m),
                    section: *section,
                });
            }
        }
        let margin = graph.roughness.map_or(0.0, |r| r.amplitude_m) + 0.5;
        let (mut lo, mut hi) = (DVec3::splat(f64::INFINITY), DVec3::splat(f64::NEG_INFINITY));
        for p in &pieces {
            let (a, b) = p.bounds();
            lo = lo.min(a);
            hi = hi.max(b);
        }
        let roughness = graph.roughness.map(|r| {
            let fbm = Fbm::<Perlin>::new(r.seed)
                .set_octaves(2)
                .set_persistence(0.5);
            (fbm, r.amplitude_m, 1.0 / r.wavelength_m)
        });
        TunnelSdf {
            pieces,
            obstructions: graph.obstructions.clone(),
            roughness,
            lo: lo - DVec3::splat(margin),
            hi: hi + DVec3::splat(margin),
        }
    }

    /// What meshing this field at `cell_m` will cost, estimated from the pieces alone: the
    /// chunks the bounding box holds and the triangles surface nets makes before simplifying
    /// (two per cell of wall, the wall's area bounded by each piece's box-shaped section).
    pub fn meshing_cost(&self, cell_m: f64) -> MeshingCost {
        let chunk_m = cell_m * f64::from(CHUNK_CELLS);
        let extent = self.hi - self.lo;
        let chunks = (extent / chunk_m).ceil();
        let wall_area_m2: f64 = self
            .pieces
            .iter()
            .map(|p| match p {
                Piece::Sweep {
                    a,
                    b,
                    section_a,
                    section_b,
                    ..
                } => {
                    let perimeter = |s: &CrossSection| {
                        let (u, v) = s.half_extents();
                        4.0 * (u + v)
                    };
                    (*b - *a).length() * perimeter(section_a).max(perimeter(section_b))
                }
                Piece::Joint { section, .. } => {
                    let (u, v) = section.half_extents();
                    let r = u.max(v);
                    4.0 * std::f64::consts::PI * r * r
                }
            })
            .sum();
        let triangles = 2.0 * wall_area_m2 / (cell_m * cell_m);
        MeshingCost {
            chunks: chunks.x * chunks.y * chunks.z,
            triangles,
            bytes: triangles * MESHING_BYTES_PER_TRIANGLE,
        }
    }

    /// Bounds of everything that may be free space (rough walls included) [m].
    pub fn bounds(&self) -> (DVec3, DVec3) {
        (self.lo, self.hi)
    }

    /// Signed distance at `p` [m].
    pub fn distance(&self, p: DVec3) -> f64 {
        self.distance_among(p, &self.pieces.iter().collect::<Vec<_>>())
    }

    fn distance_among(&self, p: DVec3, pieces: &[&Piece]) -> f64 {
        let mut d = pieces
            .iter()
            .map(|piece| piece.distance(p))
            .fold(f64::INFINITY, f64::min);
        for o in &self.obstructions {
            d = d.max(-obstruction_distance(o, p));
        }
        if let Some((fbm, amplitude_m, inv_wavelength)) = &self.roughness {
            // Only near the wall: far values keep their sign, which is all that matters.
            if d.abs() < 2.0 * amplitude_m + 0.5 {
                d += amplitude_m * fbm.get((p * *inv_wavelength).to_array());
            }
        }
        d
    }

    /// Pieces whose free space (grown by `margin_m`) touches the box `[lo, hi]`.
    fn pieces_near(&self, lo: DVec3, hi: DVec3, margin_m: f64) -> Vec<&Piece> {
        self.pieces
            .iter()
            .filter(|p| {
                let (a, b) = p.bounds();
                (a - margin_m).cmple(hi).all() && (b + margin_m).cmpge(lo).all()
            })
            .collect()
    }

    /// Meshes the zero set with cells of `cell_m` metres: chunked surface nets (parallel over
    /// chunks), welded across chunk seams, then simplified within `max_error_m`.
    pub fn mesh(&self, cell_m: f64, max_error_m: f64) -> SurfaceMesh {
        let chunk_m = cell_m * f64::from(CHUNK_CELLS);
        let origin = self.lo;
        let n_chunks = ((self.hi - self.lo) / chunk_m).ceil().as_uvec3();
        let margin = self.roughness.as_ref().map_or(0.0, |r| r.1) + 2.0 * cell_m;
        let chunks: Vec<[u32; 3]> = (0..n_chunks.z)
            .flat_map(|z| {
                (0..n_chunks.y).flat_map(move |y| (0..n_chunks.x).map(move |x| [x, y, z]))
            })
            .collect();
        // Per chunk: (global cell index of each vertex, vertex position, triangles local).
        let parts: Vec<ChunkMesh> = chunks
            .par_iter()
            .filter_map(|&c| {
                let base = [c[0] * CHUNK_CELLS, c[1] * CHUNK_CELLS, c[2] * CHUNK_CELLS];
                let lo = origin
                    + DVec3::new(f64::from(base[0]), f64::from(base[1]), f64::from(base[2]))
                        * cell_m;
                let hi = lo + DVec3::splat(chunk_m + cell_m);
                let near = self.pieces_near(lo - cell_m, hi, margin);
                if near.is_empty() {
                    return None;
                }
                let mut samples = [1.0f32; ChunkShape::USIZE];
                let (mut any_in, mut any_out) = (false, false);
                for i in 0..ChunkShape::SIZE {
                    let [x, y, z] = ChunkShape::delinearize(i);
                    // Global sample index: padded chunk starts one sample before `base`.
                    let g = [
                        f64::from(base[0] + x) - 1.0,
                        f64::from(base[1] + y) - 1.0,
                        f64::from(base[2] + z) - 1.0,
                    ];
                    let p = origin + DVec3::from(g) * cell_m;
                    let d = self.distance_among(p, &near) as f32;
                    samples[i as usize] = d;
                    any_in |= d < 0.0;
                    any_out |= d >= 0.0;
                }
                if !(any_in && any_out) {
                    return None;
                }
                let mut buffer = SurfaceNetsBuffer::default();
                surface_nets(
                    &samples,
                    &ChunkShape {},
                    [0; 3],
                    [CHUNK_CELLS + 1; 3],
                    &mut buffer,
                );
                let cells = buffer
                    .surface_points
                    .iter()
                    .map(|s| [s[0] + base[0], s[1] + base[1], s[2] + base[2]])
                    .collect();
                let positions = buffer
                    .positions
                    .iter()
                    .map(|q| {
                        let g = DVec3::new(
                            f64::from(q[0]) + f64::from(base[0]) - 1.0,
                            f64::from(q[1]) + f64::from(base[1]) - 1.0,
                            f64::from(q[2]) + f64::from(base[2]) - 1.0,
                        );
                        (origin + g * cell_m).as_vec3().to_array()
                    })
                    .collect();
                Some((cells, positions, buffer.indices))
            })
            .collect();

        // Weld: a surface-nets vertex is identified by its global cell, shared across seams.
        let mut index_of: HashMap<[u32; 3], u32> = HashMap::new();
        let mut vertices: Vec<[f32; 3]> = Vec::new();
        let mut indices: Vec<u32> = Vec::new();
        for (cells, positions, local) in &parts {
            let map: Vec<u32> = cells
                .iter()
                .zip(positions)
                .map(|(cell, pos)| {
                    *index_of.entry(*cell).or_insert_with(|| {
                        vertices.push(*pos);
                        (vertices.len() - 1) as u32
                    })
                })
                .collect();
            indices.extend(local.iter().map(|&i| map[i as usize]));
        }
        let simplified = if max_error_m > 0.0 && !indices.is_empty() {
            meshopt::simplify_decoder(
                &indices,
                &vertices,
                0,
                max_error_m as f32,
                meshopt::SimplifyOptions::ErrorAbsolute,
                None,
            )
        } else {
            indices
        };
        compact(&vertices, &simplified, self)
    }
}

/// Drops unused vertices and orients every triangle counter-clockwise seen from free space.
fn compact(vertices: &[[f32; 3]], indices: &[u32], sdf: &TunnelSdf) -> SurfaceMesh {
    let mut remap = vec![u32::MAX; vertices.len()];
    let mut out = SurfaceMesh::default();
    for tri in indices.chunks_exact(3) {
        if tri[0] == tri[1] || tri[1] == tri[2] || tri[0] == tri[2] {
            continue;
        }
        let mut t = [0u32; 3];
        for (k, &i) in tri.iter().enumerate() {
            if remap[i as usize] == u32::MAX {
                remap[i as usize] = out.vertices.len() as u32;
                out.vertices.push(vertices[i as usize]);
            }
            t[k] = remap[i as usize];
        }
        out.triangles.push(t);
    }
    // Orientation: surface nets winds all faces alike; decide the convention once from the
    // field's gradient at the largest triangle, and flip every triangle if needed.
    let largest = out
        .triangles
        .iter()
        .map(|t| (t, triangle_normal(&out.vertices, t)))
        .max_by(|a, b| a.1.length().total_cmp(&b.1.length()));
    if let Some((t, n)) = largest {
        let c = t
            .iter()
            .map(|&i| glam::Vec3::from(out.vertices[i as usize]).as_dvec3())
            .sum::<DVec3>()
            / 3.0;
        let n = n.normalize_or_zero();
        let h = 0.05;
        // Normal pointing to free space means the field decreases along it.
        if sdf.distance(c + n * h) > sdf.distance(c - n * h) {
            for t in &mut out.triangles {
                t.swap(1, 2);
            }
        }
    }
    out
}

fn triangle_normal(vertices: &[[f32; 3]], t: &[u32; 3]) -> DVec3 {
    let p = |i: u32| glam::Vec3::from(vertices[i as usize]).as_dvec3();
    (p(t[1]) - p(t[0])).cross(p(t[2]) - p(t[0]))
}

/// Largest deviation the simplified mesh may have from the sampled surface [m].
pub const DEFAULT_MAX_MESH_ERROR_M: f64 = 0.05;

/// The world's surface mesh: meshed from the tunnel graph, or the loaded mesh file.
pub fn surface_mesh(scenario: &Scenario) -> Result<SurfaceMesh, ScenarioError> {
    let mesh = match &scenario.world {
        WorldSpec::Tunnels(graph) => {
            TunnelSdf::new(graph).mesh(graph.mesh_resolution_m, DEFAULT_MAX_MESH_ERROR_M)
        }
        WorldSpec::Mesh(m) => m.mesh.clone(),
    };
    if mesh.triangles.is_empty() {
        return Err(ScenarioError::invalid(
            &scenario.path,
            crate::SourcePos::default(),
            "tunnels",
            "the world has no surface (no tunnel volume was found)",
        ));
    }
    Ok(mesh)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::{Node, Roughness, Segment};
    use proptest::prelude::*;

    fn straight(section: CrossSection) -> TunnelGraph {
        TunnelGraph {
            nodes: vec![
                Node {
                    id: "a".into(),
                    position_m: [0.0, 0.0, 0.0],
                },
                Node {
                    id: "b".into(),
                    position_m: [10.0, 0.0, 0.0],
                },
            ],
            segments: vec![Segment {
                from: 0,
                to: 1,
                section,
                section_end: section,
            }],
            obstructions: vec![],
            roughness: None,
            mesh_resolution_m: 0.1,
        }
    }

    #[test]
    fn sections_have_the_right_extent() {
        let c = CrossSection::Circle { radius_m: 2.0 };
        assert!((c.distance_2d(2.0, 0.0)).abs() < 1e-12);
        let r = CrossSection::Rectangle {
            width_m: 4.0,
            height_m: 3.0,
        };
        assert!((r.distance_2d(2.0, 0.0)).abs() < 1e-12);
        assert!((r.distance_2d(0.0, 1.5)).abs() < 1e-12);
        assert!((r.distance_2d(0.0, 0.0) + 1.5).abs() < 1e-12);
        let h = CrossSection::Horseshoe {
            width_m: 4.0,
            height_m: 4.0,
        };
        assert!(h.distance_2d(0.0, 2.0).abs() < 1e-12, "crown");
        assert!(h.distance_2d(0.0, -2.0).abs() < 1e-12, "floor");
        assert!(h.distance_2d(2.0, -1.0).abs() < 1e-12, "wall");
        assert!(h.distance_2d(1.9, 1.9) > 0.0, "arch corner is rock");
        // Lower than wide: the floor stays flat at -h/2 (the arch circle dips below it).
        let low = CrossSection::Horseshoe {
            width_m: 4.8,
            height_m: 4.2,
        };
        assert!(
            low.distance_2d(0.0, -2.1).abs() < 1e-12,
            "floor of a low horseshoe"
        );
        assert!(
            low.distance_2d(0.0, -2.3) > 0.0,
            "no trough below the floor"
        );
        assert!(
            low.distance_2d(0.0, 2.1).abs() < 1e-12,
            "crown of a low horseshoe"
        );
    }

    #[test]
    fn straight_tube_field() {
        let sdf = TunnelSdf::new(&straight(CrossSection::Circle { radius_m: 2.0 }));
        assert!((sdf.distance(DVec3::new(5.0, 0.0, 0.0)) + 2.0).abs() < 1e-9);
        assert!((sdf.distance(DVec3::new(5.0, 3.0, 0.0)) - 1.0).abs() < 1e-9);
        assert!(
            (sdf.distance(DVec3::new(11.0, 0.0, 0.0)) - 1.0).abs() < 1e-9,
            "flat end cap"
        );
    }

    #[test]
    fn bend_has_no_gap() {
        let section = CrossSection::Rectangle {
            width_m: 4.0,
            height_m: 3.0,
        };
        let mut g = straight(section);
        g.nodes.push(Node {
            id: "c".into(),
            position_m: [10.0, 10.0, 0.0],
        });
        g.segments.push(Segment {
            from: 1,
            to: 2,
            section,
            section_end: section,
        });
        let sdf = TunnelSdf::new(&g);
        // Outer corner of the bend, just beyond both flat caps but within the joint.
        assert!(sdf.distance(DVec3::new(11.2, -1.2, 0.0)) < 0.0);
    }

    #[test]
    fn obstruction_is_solid() {
        let mut g = straight(CrossSection::Circle { radius_m: 2.0 });
        g.obstructions.push(Obstruction::Block {
            center_m: [5.0, 0.0, 0.0],
            size_m: [1.0, 1.0, 1.0],
            yaw_rad: 0.3,
        });
        let sdf = TunnelSdf::new(&g);
        assert!(sdf.distance(DVec3::new(5.0, 0.0, 0.0)) > 0.0);
        assert!(sdf.distance(DVec3::new(3.0, 0.0, 0.0)) < 0.0);
    }

    #[test]
    fn mesh_is_closed_and_oriented() {
        let mut g = straight(CrossSection::Circle { radius_m: 2.0 });
        g.roughness = Some(Roughness {
            amplitude_m: 0.2,
            wavelength_m: 2.0,
            seed: 3,
        });
        let sdf = TunnelSdf::new(&g);
        let mesh = sdf.mesh(0.1, DEFAULT_MAX_MESH_ERROR_M);
        assert!(mesh.triangles.len() > 100);
        // Closed and consistently oriented: every directed edge is matched by as many uses in
        // the opposite direction (surface nets may join two sheets at a rare non-manifold
        // edge, which keeps the surface closed).
        let mut edges: HashMap<(u32, u32), i32> = HashMap::new();
        for t in &mesh.triangles {
            for k in 0..3 {
                *edges.entry((t[k], t[(k + 1) % 3])).or_default() += 1;
            }
        }
        let non_manifold = edges.values().filter(|&&n| n > 1).count();
        assert!(
            non_manifold * 1000 <= edges.len(),
            "{non_manifold} non-manifold edges of {}",
            edges.len()
        );
        for (&(a, b), &n) in &edges {
            assert_eq!(edges.get(&(b, a)), Some(&n), "open edge {a}-{b}");
        }
        // Vertices lie on the zero set within a cell.
        for v in &mesh.vertices {
            let d = sdf.distance(glam::Vec3::from(*v).as_dvec3());
            assert!(d.abs() < 0.1, "vertex off the surface by {d}");
        }
        // Normals point into free space.
        let mut agree = 0;
        for t in &mesh.triangles {
            let n = triangle_normal(&mesh.vertices, t).normalize_or_zero();
            let c = t
                .iter()
                .map(|&i| glam::Vec3::from(mesh.vertices[i as usize]).as_dvec3())
                .sum::<DVec3>()
                / 3.0;
            if sdf.distance(c + n * 0.05) < sdf.distance(c - n * 0.05) {
                agree += 1;
            }
        }
        assert!(
            agree * 100 >= mesh.triangles.len() * 95,
            "{agree} of {}",
            mesh.triangles.len()
        );
    }

    proptest! {
        #[test]
        fn centreline_distance_is_nearest_wall_or_cap(t in 0.0..1.0f64, r in 1.5..4.0f64) {
            let sdf = TunnelSdf::new(&straight(CrossSection::Circle { radius_m: r }));
            let p = DVec3::new(10.0 * t, 0.0, 0.0);
            let expected = (-r).max(-(10.0 * t).min(10.0 * (1.0 - t)));
            prop_assert!((sdf.distance(p) - expected).abs() < 1e-9);
        }
    }
}
