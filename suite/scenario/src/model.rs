//! The checked scenario: what a YAML file means once every field has been validated.
//! Units are SI (metres, seconds, radians); degrees exist only in the YAML.

use std::path::PathBuf;

/// A position in a source file (1-based line and column), kept so that checks made after
/// parsing (geometry, start pose) can still point at the YAML that caused them.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct SourcePos {
    /// 1-based line; 0 when unknown.
    pub line: u64,
    /// 1-based column; 0 when unknown.
    pub column: u64,
}

/// A validated scenario: one world, a start pose, a mission budget and a seed.
#[derive(Debug, Clone)]
pub struct Scenario {
    /// Short name (defaults to the file stem).
    pub name: String,
    /// Free text for humans.
    pub description: String,
    /// The file this scenario was read from.
    pub path: PathBuf,
    /// Seed for every random choice of an episode in this world.
    pub seed: u64,
    /// Mission time budget [s] (flight plus charged compute).
    pub mission_budget_s: f64,
    /// Where the robot starts.
    pub start: StartPose,
    /// Where `start` is written in the file.
    pub start_pos: SourcePos,
    /// The world's geometry.
    pub world: WorldSpec,
}

/// Start pose of the robot: position of the body origin and heading.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StartPose {
    /// Body origin in the world frame [m] (z up).
    pub position_m: [f64; 3],
    /// Heading about world z [rad], 0 = +x, counter-clockwise positive.
    pub yaw_rad: f64,
}

/// The two ways to describe a world.
#[derive(Debug, Clone)]
pub enum WorldSpec {
    /// A graph of tunnel segments, meshed by [`crate::geometry`].
    Tunnels(TunnelGraph),
    /// A surface mesh read from a file (already loaded, scaled and transformed).
    Mesh(MeshWorld),
}

/// A tunnel network: nodes joined by segments with a cross-section.
#[derive(Debug, Clone)]
pub struct TunnelGraph {
    /// Graph nodes; segment ends refer to them by index.
    pub nodes: Vec<Node>,
    /// Tunnel segments between two nodes.
    pub segments: Vec<Segment>,
    /// Solid things inside the tunnels (rubble piles, partial blockages).
    pub obstructions: Vec<Obstruction>,
    /// Wall roughness; `None` for smooth walls.
    pub roughness: Option<Roughness>,
    /// Sampling step of the signed-distance field when meshing [m] (typ. 0.1).
    pub mesh_resolution_m: f64,
}

/// A node of the tunnel graph.
#[derive(Debug, Clone, PartialEq)]
pub struct Node {
    /// Name used by segments in the YAML.
    pub id: String,
    /// Centre of the cross-section at this node [m]; z sets the slope of its segments.
    pub position_m: [f64; 3],
}

/// A straight tunnel segment between two nodes.
#[derive(Debug, Clone, PartialEq)]
pub struct Segment {
    /// Index of the start node in [`TunnelGraph::nodes`].
    pub from: usize,
    /// Index of the end node.
    pub to: usize,
    /// Cross-section at `from`.
    pub section: CrossSection,
    /// Cross-section at `to` (same kind as `section`; equal to it unless the tunnel narrows
    /// or widens along the segment).
    pub section_end: CrossSection,
}

/// A tunnel cross-section, measured in the vertical plane across the segment (walls stay
/// vertical on slopes, as in a mine drift). The node position is the section's centre.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum CrossSection {
    /// A tube.
    Circle {
        /// Radius [m].
        radius_m: f64,
    },
    /// A box-shaped drift.
    Rectangle {
        /// Full width [m].
        width_m: f64,
        /// Full height [m].
        height_m: f64,
    },
    /// Vertical walls with a semicircular arch of diameter `width_m` on top.
    Horseshoe {
        /// Full width [m].
        width_m: f64,
        /// Full height, floor to crown [m]; at least `width_m / 2`.
        height_m: f64,
    },
}

/// A solid obstruction carved back out of the tunnels' free space.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Obstruction {
    /// A rubble pile: the upper half of an ellipsoid standing on `base_center_m`.
    Rubble {
        /// Centre of the pile's footprint [m] (usually on the floor).
        base_center_m: [f64; 3],
        /// Horizontal radius [m].
        radius_m: f64,
        /// Height above `base_center_m` [m].
        height_m: f64,
    },
    /// A box (a fallen slab, a partial wall, a vehicle), yawed about z.
    Block {
        /// Box centre [m].
        center_m: [f64; 3],
        /// Full size along its own x, y, z [m].
        size_m: [f64; 3],
        /// Yaw about world z [rad].
        yaw_rad: f64,
    },
}

/// Wall roughness: seeded fractal noise added to the signed distance.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Roughness {
    /// Peak displacement of the wall [m] (typ. 0.1 to 0.4).
    pub amplitude_m: f64,
    /// Dominant feature size [m] (typ. 1 to 4).
    pub wavelength_m: f64,
    /// Noise seed (independent of the episode seed so the world stays fixed).
    pub seed: u32,
}

/// A world read from a mesh file.
#[derive(Debug, Clone)]
pub struct MeshWorld {
    /// The file the mesh came from (resolved against the scenario's folder).
    pub file: PathBuf,
    /// blake3 of the mesh file's bytes as read (hex), recorded with every result.
    pub file_hash: String,
    /// The mesh in world coordinates (scale and transform applied).
    pub mesh: SurfaceMesh,
}

/// An indexed triangle mesh in world coordinates [m].
#[derive(Debug, Clone, Default, PartialEq)]
pub struct SurfaceMesh {
    /// Vertex positions [m].
    pub vertices: Vec<[f32; 3]>,
    /// Triangles as indices into `vertices`, counter-clockwise seen from free space.
    pub triangles: Vec<[u32; 3]>,
}

impl SurfaceMesh {
    /// Axis-aligned bounds `(min, max)` of the vertices; `None` for an empty mesh.
    pub fn bounds(&self) -> Option<([f32; 3], [f32; 3])> {
        let first = *self.vertices.first()?;
        Some(self.vertices.iter().fold((first, first), |(lo, hi), v| {
            (
                [lo[0].min(v[0]), lo[1].min(v[1]), lo[2].min(v[2])],
                [hi[0].max(v[0]), hi[1].max(v[1]), hi[2].max(v[2])],
            )
        }))
    }
}
