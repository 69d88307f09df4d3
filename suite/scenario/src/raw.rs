//! The scenario YAML exactly as written: serde structs that mirror the file, with spans.
//! Nothing here is checked beyond syntax and types; `validate` turns these into the model.

use serde::Deserialize;
use serde_saphyr::Spanned;

/// A number with the place it was written.
pub type SNum = Spanned<f64>;
/// A 3-vector whose components each keep their place.
pub type SVec3 = [SNum; 3];

/// The whole scenario file.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RawScenario {
    /// Short name; defaults to the file stem.
    #[serde(default)]
    pub name: Option<Spanned<String>>,
    /// Free text.
    #[serde(default)]
    pub description: Option<String>,
    /// Episode seed.
    pub seed: u64,
    /// Mission budget [s].
    pub mission_budget_s: SNum,
    /// Start pose.
    pub start: Spanned<RawStart>,
    /// A tunnel graph world.
    #[serde(default)]
    pub tunnels: Option<Spanned<RawTunnels>>,
    /// A mesh-file world.
    #[serde(default)]
    pub mesh: Option<Spanned<RawMesh>>,
}

/// `start:`
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RawStart {
    /// Body origin [m].
    pub position_m: SVec3,
    /// Heading [deg], 0 = +x, counter-clockwise.
    pub yaw_deg: SNum,
}

/// `tunnels:`
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RawTunnels {
    /// SDF sampling step [m].
    #[serde(default)]
    pub mesh_resolution_m: Option<SNum>,
    /// Wall roughness.
    #[serde(default)]
    pub roughness: Option<RawRoughness>,
    /// Section of segments that give none.
    #[serde(default)]
    pub default_section: Option<Spanned<RawSection>>,
    /// Graph nodes.
    pub nodes: Spanned<Vec<Spanned<RawNode>>>,
    /// Graph edges.
    pub segments: Spanned<Vec<Spanned<RawSegment>>>,
    /// Rubble and blocks.
    #[serde(default)]
    pub obstructions: Vec<Spanned<RawObstruction>>,
}

/// `tunnels.roughness:`
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RawRoughness {
    /// Peak wall displacement [m].
    pub amplitude_m: SNum,
    /// Feature size [m].
    pub wavelength_m: SNum,
    /// Noise seed.
    pub seed: u32,
}

/// `tunnels.nodes[i]`
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RawNode {
    /// Name used by segments.
    pub id: Spanned<String>,
    /// Section centre [m].
    pub position_m: SVec3,
}

/// `tunnels.segments[i]`
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RawSegment {
    /// Start node id.
    pub from: Spanned<String>,
    /// End node id.
    pub to: Spanned<String>,
    /// Section at `from` (default: `tunnels.default_section`).
    #[serde(default)]
    pub section: Option<Spanned<RawSection>>,
    /// Section at `to` (default: `section`).
    #[serde(default)]
    pub section_end: Option<Spanned<RawSection>>,
}

/// A cross-section, externally tagged: `{ circle: { radius_m: 2 } }`.
#[derive(Debug, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum RawSection {
    /// A tube.
    Circle(RawCircle),
    /// A box drift.
    Rectangle(RawWidthHeight),
    /// Vertical walls plus a semicircular arch.
    Horseshoe(RawWidthHeight),
}

impl RawSection {
    /// The YAML key of this kind.
    pub fn kind(&self) -> &'static str {
        match self {
            RawSection::Circle(_) => "circle",
            RawSection::Rectangle(_) => "rectangle",
            RawSection::Horseshoe(_) => "horseshoe",
        }
    }
}

/// `circle:`
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RawCircle {
    /// Radius [m].
    pub radius_m: SNum,
}

/// `rectangle:` / `horseshoe:`
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RawWidthHeight {
    /// Full width [m].
    pub width_m: SNum,
    /// Full height [m].
    pub height_m: SNum,
}

/// `tunnels.obstructions[i]`, externally tagged.
#[derive(Debug, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum RawObstruction {
    /// Half-ellipsoid pile.
    Rubble(RawRubble),
    /// Yawed box.
    Block(RawBlock),
}

/// `rubble:`
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RawRubble {
    /// Footprint centre [m].
    pub base_center_m: SVec3,
    /// Horizontal radius [m].
    pub radius_m: SNum,
    /// Height [m].
    pub height_m: SNum,
}

/// `block:`
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RawBlock {
    /// Box centre [m].
    pub center_m: SVec3,
    /// Full size [m].
    pub size_m: SVec3,
    /// Yaw about z [deg].
    #[serde(default)]
    pub yaw_deg: Option<SNum>,
}

/// `mesh:`
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RawMesh {
    /// Mesh path relative to the scenario's folder.
    pub file: Spanned<String>,
    /// Uniform scale.
    #[serde(default)]
    pub scale: Option<SNum>,
    /// Translation [m], applied last.
    #[serde(default)]
    pub translation_m: Option<SVec3>,
    /// Roll, pitch, yaw [deg] about x, y, z; applied after scale.
    #[serde(default)]
    pub rotation_deg: Option<SVec3>,
}
