//! Reading a scenario: parse the YAML into `raw` types, check every value, build the model.
//! Each problem becomes a `ScenarioError` naming the file, line, column and dotted field.

use std::collections::HashMap;
use std::path::Path;

use serde_saphyr::{Location, MessageFormatter, Spanned};

use crate::geometry::TunnelSdf;
use crate::limits::{self, human_bytes};
use crate::mesh_file::{self, MeshTransform};
use crate::raw::{
    RawMesh, RawObstruction, RawScenario, RawSection, RawSegment, RawTunnels, SNum, SVec3,
};
use crate::{
    CrossSection, MeshWorld, Node, Obstruction, Roughness, Scenario, ScenarioError, Segment,
    SourcePos, StartPose, TunnelGraph, WorldSpec,
};

/// Allowed range of `tunnels.mesh_resolution_m` [m].
pub const MESH_RESOLUTION_RANGE_M: (f64, f64) = (0.02, 0.5);
/// Default of `tunnels.mesh_resolution_m` [m].
pub const DEFAULT_MESH_RESOLUTION_M: f64 = 0.1;
/// Shortest allowed horizontal length of a segment [m].
pub const MIN_HORIZONTAL_LENGTH_M: f64 = 0.5;
/// Steepest allowed segment slope [deg].
pub const MAX_SLOPE_DEG: f64 = 45.0;

/// Read, parse and check the scenario file at `path`, loading any mesh it names.
pub fn load(path: &Path) -> Result<Scenario, ScenarioError> {
    let io = |error| ScenarioError::Io {
        file: path.to_path_buf(),
        error,
    };
    let bytes = limits::read_at_most(path, limits::MAX_SCENARIO_FILE_BYTES)
        .map_err(io)?
        .map_err(|size| too_big(path, size))?;
    parse_bytes(&bytes, path)
}

fn too_big(path: &Path, size: u64) -> ScenarioError {
    let limit = limits::MAX_SCENARIO_FILE_BYTES;
    ScenarioError::invalid(
        path,
        SourcePos { line: 1, column: 1 },
        "(file)",
        format!("the file is {size} bytes; scenario files are limited to {limit} bytes"),
    )
}

/// Parse and check scenario YAML from its bytes: text that is not UTF-8 is refused at the line
/// and column of its first bad byte.
pub fn parse_bytes(bytes: &[u8], path: &Path) -> Result<Scenario, ScenarioError> {
    if bytes.len() as u64 > limits::MAX_SCENARIO_FILE_BYTES {
        return Err(too_big(path, bytes.len() as u64));
    }
    let utf16_32 = [
        (&[0xFF, 0xFE, 0, 0][..], "UTF-32"),
        (&[0, 0, 0xFE, 0xFF][..], "UTF-32"),
        (&[0xFF, 0xFE][..], "UTF-16"),
        (&[0xFE, 0xFF][..], "UTF-16"),
    ];
    if let Some((_, name)) = utf16_32.iter().find(|(bom, _)| bytes.starts_with(bom)) {
        return Err(ScenarioError::Syntax {
            file: path.to_path_buf(),
            line: 1,
            column: 1,
            message: format!("the file is {name} text (byte-order mark); save it as UTF-8"),
        });
    }
    match std::str::from_utf8(bytes) {
        Ok(text) => parse_str(text, path),
        Err(e) => {
            let good = &bytes[..e.valid_up_to()];
            let line = limits::yaml_lines(good);
            let line_start = good
                .iter()
                .rposition(|&b| b == b'\n' || b == b'\r')
                .map_or(0, |i| i + 1);
            let column = String::from_utf8_lossy(&good[line_start..]).chars().count() as u64 + 1;
            Err(ScenarioError::Syntax {
                file: path.to_path_buf(),
                line,
                column,
                message: format!(
                    "the file is not UTF-8 text (byte 0x{:02x} at offset {}); save it as UTF-8",
                    bytes[e.valid_up_to()],
                    e.valid_up_to()
                ),
            })
        }
    }
}

/// Parse and check scenario YAML `text`; `path` names it in errors and anchors mesh paths.
pub fn parse_str(text: &str, path: &Path) -> Result<Scenario, ScenarioError> {
    let raw: RawScenario = serde_saphyr::from_str(text).map_err(|e| syntax_error(path, &e))?;
    Checker { file: path }.scenario(raw)
}

/// A serde-saphyr error as [`ScenarioError::Syntax`]: its location plus the bare message.
fn syntax_error(path: &Path, e: &serde_saphyr::Error) -> ScenarioError {
    let (line, column) = e
        .location()
        .map(|l| (l.line(), l.column()))
        .unwrap_or((0, 0));
    let message =
        printable(&serde_saphyr::UserMessageFormatter.format_message(e.without_snippet()));
    ScenarioError::Syntax {
        file: path.to_path_buf(),
        line,
        column,
        message,
    }
}

/// `s` with control and text-direction characters escaped (`\u{202e}`), so a message quoting
/// the file cannot garble the terminal; everything else as it is.
fn printable(s: &str) -> String {
    s.chars()
        .map(|c| {
            let bidi = matches!(c, '\u{200b}'..='\u{200f}' | '\u{202a}'..='\u{202e}' | '\u{2066}'..='\u{2069}' | '\u{feff}');
            if c.is_control() || bidi {
                c.escape_unicode().to_string()
            } else {
                c.to_string()
            }
        })
        .collect()
}

fn pos(loc: &Location) -> SourcePos {
    SourcePos {
        line: loc.line(),
        column: loc.column(),
    }
}

/// Levenshtein distance, for "did you mean" hints.
fn edit_distance(a: &str, b: &str) -> usize {
    let b: Vec<char> = b.chars().collect();
    let mut row: Vec<usize> = (0..=b.len()).collect();
    for (i, ca) in a.chars().enumerate() {
        let mut prev = row[0];
        row[0] = i + 1;
        for (j, cb) in b.iter().enumerate() {
            let cur = row[j + 1];
            row[j + 1] = (prev + usize::from(ca != *cb)).min(row[j] + 1).min(cur + 1);
            prev = cur;
        }
    }
    row[b.len()]
}

struct Checker<'a> {
    file: &'a Path,
}

type Res<T> = Result<T, ScenarioError>;

impl Checker<'_> {
    fn err(&self, loc: &Location, field: &str, message: impl Into<String>) -> ScenarioError {
        ScenarioError::invalid(self.file, pos(loc), field, printable(&message.into()))
    }

    fn finite(&self, v: &SNum, field: &str) -> Res<f64> {
        if v.value.is_finite() {
            Ok(v.value)
        } else {
            Err(self.err(
                &v.referenced,
                field,
                format!("must be a finite number, got {}", v.value),
            ))
        }
    }

    fn positive(&self, v: &SNum, field: &str, unit: &str) -> Res<f64> {
        let x = self.finite(v, field)?;
        if x > 0.0 {
            Ok(x)
        } else {
            let what = if x == 0.0 { "zero" } else { "negative" };
            Err(self.err(
                &v.referenced,
                field,
                format!("must be greater than 0{unit}, got {x} ({what})"),
            ))
        }
    }

    fn non_negative(&self, v: &SNum, field: &str, unit: &str) -> Res<f64> {
        let x = self.finite(v, field)?;
        if x >= 0.0 {
            Ok(x)
        } else {
            Err(self.err(
                &v.referenced,
                field,
                format!("must be 0{unit} or more, got {x} (negative)"),
            ))
        }
    }

    fn vec3(&self, v: &SVec3, field: &str) -> Res<[f64; 3]> {
        let mut out = [0.0; 3];
        for (k, c) in v.iter().enumerate() {
            out[k] = self.finite(c, &format!("{field}[{k}]"))?;
        }
        Ok(out)
    }

    fn positive_vec3(&self, v: &SVec3, field: &str) -> Res<[f64; 3]> {
        let mut out = [0.0; 3];
        for (k, c) in v.iter().enumerate() {
            out[k] = self.positive(c, &format!("{field}[{k}]"), " m")?;
        }
        Ok(out)
    }

    fn scenario(&self, raw: RawScenario) -> Res<Scenario> {
        let name = match &raw.name {
            Some(n) if n.value.trim().is_empty() => {
                return Err(self.err(
                    &n.referenced,
                    "name",
                    "must not be empty (leave it out to use the file name)",
                ));
            }
            Some(n) => n.value.clone(),
            None => self
                .file
                .file_stem()
                .map(|s| s.to_string_lossy().into_owned())
                .unwrap_or_else(|| "scenario".to_string()),
        };
        let mission_budget_s = self.positive(&raw.mission_budget_s, "mission_budget_s", " s")?;
        if mission_budget_s > limits::MAX_MISSION_BUDGET_S {
            return Err(self.err(
                &raw.mission_budget_s.referenced,
                "mission_budget_s",
                format!(
                    "must be at most {} s (one day), got {mission_budget_s} s",
                    limits::MAX_MISSION_BUDGET_S
                ),
            ));
        }
        let start = StartPose {
            position_m: self.vec3(&raw.start.value.position_m, "start.position_m")?,
            yaw_rad: self
                .finite(&raw.start.value.yaw_deg, "start.yaw_deg")?
                .to_radians(),
        };
        let world = match (&raw.tunnels, &raw.mesh) {
            (Some(_), Some(m)) => {
                return Err(self.err(
                    &m.referenced,
                    "mesh",
                    "give exactly one of `tunnels` (a tunnel graph) or `mesh` (a mesh file), \
                     not both",
                ));
            }
            (None, None) => {
                return Err(self.err(
                    &Location::UNKNOWN,
                    "tunnels",
                    "no world: give exactly one of `tunnels` (a tunnel graph) or `mesh` \
                     (a mesh file)",
                ));
            }
            (Some(t), None) => {
                let graph = self.tunnels(&t.value)?;
                self.tunnels_fit(&graph, t)?;
                WorldSpec::Tunnels(graph)
            }
            (None, Some(m)) => {
                let world = self.mesh(&m.value)?;
                if let Some((lo, hi)) = world.mesh.bounds() {
                    let extent = [0, 1, 2].map(|k| f64::from(hi[k]) - f64::from(lo[k]));
                    self.grid_fits(extent, &m.referenced, "mesh")?;
                }
                WorldSpec::Mesh(world)
            }
        };
        Ok(Scenario {
            name,
            description: raw.description.unwrap_or_default(),
            path: self.file.to_path_buf(),
            seed: raw.seed,
            mission_budget_s,
            start,
            start_pos: pos(&raw.start.referenced),
            world,
        })
    }

    /// Refuse a tunnel world whose meshing or evaluation grid would exceed the machine limits.
    fn tunnels_fit(&self, graph: &TunnelGraph, t: &Spanned<RawTunnels>) -> Res<()> {
        let sdf = TunnelSdf::new(graph);
        let cell_m = graph.mesh_resolution_m;
        let cost = sdf.meshing_cost(cell_m);
        let (loc, field) = match &t.value.mesh_resolution_m {
            Some(r) => (&r.referenced, "tunnels.mesh_resolution_m"),
            None => (&t.referenced, "tunnels"),
        };
        if cost.triangles > limits::MAX_MESHING_TRIANGLES
            || cost.chunks > limits::MAX_MESHING_CHUNKS
        {
            return Err(self.err(
                loc,
                field,
                format!(
                    "meshing this world at {cell_m} m would make about {:.2e} triangles \
                     ({}) over {:.2e} chunks; the limits are {:.0e} triangles and {:.0e} chunks: \
                     use a coarser tunnels.mesh_resolution_m or a smaller world",
                    cost.triangles,
                    human_bytes(cost.bytes),
                    cost.chunks,
                    limits::MAX_MESHING_TRIANGLES,
                    limits::MAX_MESHING_CHUNKS
                ),
            ));
        }
        let (lo, hi) = sdf.bounds();
        self.grid_fits((hi - lo).to_array(), &t.referenced, "tunnels")
    }

    /// Refuse a world whose bounding box needs more evaluation voxels than the limit.
    fn grid_fits(&self, extent_m: [f64; 3], loc: &Location, field: &str) -> Res<()> {
        let voxels = limits::evaluation_voxels(extent_m);
        if voxels > limits::MAX_EVALUATION_VOXELS {
            return Err(self.err(
                loc,
                field,
                format!(
                    "the world's bounding box ({:.0} x {:.0} x {:.0} m) needs about {voxels:.2e} \
                     evaluation voxels of {} m ({}); the limit is {:.0e} voxels",
                    extent_m[0],
                    extent_m[1],
                    extent_m[2],
                    limits::EVALUATION_VOXEL_M,
                    human_bytes(voxels * 3.0 / 8.0),
                    limits::MAX_EVALUATION_VOXELS
                ),
            ));
        }
        Ok(())
    }

    fn section(&self, s: &Spanned<RawSection>, field: &str) -> Res<CrossSection> {
        Ok(match &s.value {
            RawSection::Circle(c) => CrossSection::Circle {
                radius_m: self.positive(&c.radius_m, &format!("{field}.circle.radius_m"), " m")?,
            },
            RawSection::Rectangle(r) => CrossSection::Rectangle {
                width_m: self.positive(&r.width_m, &format!("{field}.rectangle.width_m"), " m")?,
                height_m: self.positive(
                    &r.height_m,
                    &format!("{field}.rectangle.height_m"),
                    " m",
                )?,
            },
            RawSection::Horseshoe(h) => {
                let width_m =
                    self.positive(&h.width_m, &format!("{field}.horseshoe.width_m"), " m")?;
                let f = format!("{field}.horseshoe.height_m");
                let height_m = self.positive(&h.height_m, &f, " m")?;
                if height_m < width_m / 2.0 {
                    return Err(self.err(
                        &h.height_m.referenced,
                        &f,
                        format!(
                            "a horseshoe must be at least half as high as it is wide \
                             (the arch has radius width/2): height {height_m} m < {} m",
                            width_m / 2.0
                        ),
                    ));
                }
                CrossSection::Horseshoe { width_m, height_m }
            }
        })
    }

    fn tunnels(&self, t: &RawTunnels) -> Res<TunnelGraph> {
        let mesh_resolution_m = match &t.mesh_resolution_m {
            None => DEFAULT_MESH_RESOLUTION_M,
            Some(r) => {
                let f = "tunnels.mesh_resolution_m";
                let x = self.finite(r, f)?;
                let (lo, hi) = MESH_RESOLUTION_RANGE_M;
                if !(lo..=hi).contains(&x) {
                    return Err(self.err(
                        &r.referenced,
                        f,
                        format!("must be between {lo} and {hi} m, got {x}"),
                    ));
                }
                x
            }
        };
        let roughness = match &t.roughness {
            None => None,
            Some(r) => Some(Roughness {
                amplitude_m: self.non_negative(
                    &r.amplitude_m,
                    "tunnels.roughness.amplitude_m",
                    " m",
                )?,
                wavelength_m: self.positive(
                    &r.wavelength_m,
                    "tunnels.roughness.wavelength_m",
                    " m",
                )?,
                seed: r.seed,
            }),
        };
        let default_section = match &t.default_section {
            None => None,
            Some(s) => Some((self.section(s, "tunnels.default_section")?, s.value.kind())),
        };

        // Nodes: finite positions, unique non-empty ids.
        let mut nodes = Vec::with_capacity(t.nodes.value.len());
        let mut index: HashMap<&str, usize> = HashMap::new();
        for (i, n) in t.nodes.value.iter().enumerate() {
            let id = &n.value.id;
            let f = format!("tunnels.nodes[{i}].id");
            if id.value.trim().is_empty() {
                return Err(self.err(&id.referenced, &f, "a node id must not be empty"));
            }
            if let Some(&first) = index.get(id.value.as_str()) {
                return Err(self.err(
                    &id.referenced,
                    &f,
                    format!(
                        "duplicate node id `{}`: tunnels.nodes[{first}] (line {}) has it already; \
                         node ids must be unique",
                        id.value,
                        t.nodes.value[first].value.id.referenced.line()
                    ),
                ));
            }
            index.insert(id.value.as_str(), i);
            nodes.push(Node {
                id: id.value.clone(),
                position_m: self.vec3(
                    &n.value.position_m,
                    &format!("tunnels.nodes[{i}].position_m"),
                )?,
            });
        }

        if t.segments.value.is_empty() {
            return Err(self.err(
                &t.segments.referenced,
                "tunnels.segments",
                "a tunnel graph needs at least one segment",
            ));
        }
        let mut used = vec![false; nodes.len()];
        let mut pairs: HashMap<(usize, usize), usize> = HashMap::new();
        let mut segments = Vec::with_capacity(t.segments.value.len());
        for (i, s) in t.segments.value.iter().enumerate() {
            let seg = self.segment(i, s, &index, &nodes, default_section, &mut pairs)?;
            used[seg.from] = true;
            used[seg.to] = true;
            segments.push(seg);
        }
        if let Some(i) = used.iter().position(|u| !u) {
            let n = &t.nodes.value[i];
            return Err(self.err(
                &n.referenced,
                &format!("tunnels.nodes[{i}]"),
                format!(
                    "node `{}` is not used by any segment; join it with a segment or remove it",
                    n.value.id.value
                ),
            ));
        }

        let mut obstructions = Vec::with_capacity(t.obstructions.len());
        for (i, o) in t.obstructions.iter().enumerate() {
            let f = format!("tunnels.obstructions[{i}]");
            obstructions.push(match &o.value {
                RawObstruction::Rubble(r) => Obstruction::Rubble {
                    base_center_m: self
                        .vec3(&r.base_center_m, &format!("{f}.rubble.base_center_m"))?,
                    radius_m: self.positive(&r.radius_m, &format!("{f}.rubble.radius_m"), " m")?,
                    height_m: self.positive(&r.height_m, &format!("{f}.rubble.height_m"), " m")?,
                },
                RawObstruction::Block(b) => Obstruction::Block {
                    center_m: self.vec3(&b.center_m, &format!("{f}.block.center_m"))?,
                    size_m: self.positive_vec3(&b.size_m, &format!("{f}.block.size_m"))?,
                    yaw_rad: match &b.yaw_deg {
                        None => 0.0,
                        Some(y) => self.finite(y, &format!("{f}.block.yaw_deg"))?.to_radians(),
                    },
                },
            });
        }

        Ok(TunnelGraph {
            nodes,
            segments,
            obstructions,
            roughness,
            mesh_resolution_m,
        })
    }

    fn node_ref(
        &self,
        name: &Spanned<String>,
        field: &str,
        index: &HashMap<&str, usize>,
        nodes: &[Node],
    ) -> Res<usize> {
        if let Some(&i) = index.get(name.value.as_str()) {
            return Ok(i);
        }
        let closest = nodes
            .iter()
            .map(|n| (edit_distance(&name.value, &n.id), n.id.as_str()))
            .min();
        let mut message = format!("no node has id `{}`", name.value);
        match closest {
            None => message.push_str("; `tunnels.nodes` is empty"),
            Some((d, id)) => {
                if d <= 2.max(name.value.chars().count() / 3) {
                    message.push_str(&format!("; did you mean `{id}`?"));
                }
                const SHOWN: usize = 20;
                let ids: Vec<&str> = nodes.iter().take(SHOWN).map(|n| n.id.as_str()).collect();
                let more = if nodes.len() > SHOWN { ", ..." } else { "" };
                message.push_str(&format!(" (node ids: {}{more})", ids.join(", ")));
            }
        }
        Err(self.err(&name.referenced, field, message))
    }

    fn segment(
        &self,
        i: usize,
        s: &Spanned<RawSegment>,
        index: &HashMap<&str, usize>,
        nodes: &[Node],
        default_section: Option<(CrossSection, &'static str)>,
        pairs: &mut HashMap<(usize, usize), usize>,
    ) -> Res<Segment> {
        let f = format!("tunnels.segments[{i}]");
        let raw = &s.value;
        let from = self.node_ref(&raw.from, &format!("{f}.from"), index, nodes)?;
        let to = self.node_ref(&raw.to, &format!("{f}.to"), index, nodes)?;
        if from == to {
            return Err(self.err(
                &raw.to.referenced,
                &format!("{f}.to"),
                format!(
                    "a segment must join two different nodes; `from` and `to` are both `{}`",
                    raw.to.value
                ),
            ));
        }
        let (section, kind) = match &raw.section {
            Some(sec) => (
                self.section(sec, &format!("{f}.section"))?,
                sec.value.kind(),
            ),
            None => default_section.ok_or_else(|| {
                self.err(
                    &s.referenced,
                    &format!("{f}.section"),
                    "this segment has no `section` and `tunnels.default_section` is not set; \
                     give one of them",
                )
            })?,
        };
        let section_end = match &raw.section_end {
            None => section,
            Some(end) => {
                let fe = format!("{f}.section_end");
                if end.value.kind() != kind {
                    return Err(self.err(
                        &end.referenced,
                        &fe,
                        format!(
                            "must be the same kind as the segment's section (`{kind}`), \
                             got `{}`",
                            end.value.kind()
                        ),
                    ));
                }
                self.section(end, &fe)?
            }
        };

        // Geometry.
        let (a, b) = (nodes[from].position_m, nodes[to].position_m);
        let d = [b[0] - a[0], b[1] - a[1], b[2] - a[2]];
        let horizontal = d[0].hypot(d[1]);
        let length = horizontal.hypot(d[2]);
        let between = format!("`{}` - `{}`", nodes[from].id, nodes[to].id);
        if length < 1e-6 {
            return Err(self.err(
                &s.referenced,
                &f,
                format!("zero-length segment {between}: both nodes are at the same position"),
            ));
        }
        if horizontal < MIN_HORIZONTAL_LENGTH_M {
            return Err(self.err(
                &s.referenced,
                &f,
                format!(
                    "segment {between} is {horizontal:.3} m long horizontally; at least \
                     {MIN_HORIZONTAL_LENGTH_M} m is needed (vertical shafts are not supported)"
                ),
            ));
        }
        let slope_deg = d[2].abs().atan2(horizontal).to_degrees();
        if slope_deg > MAX_SLOPE_DEG + 1e-9 {
            return Err(self.err(
                &s.referenced,
                &f,
                format!(
                    "segment {between} slopes {slope_deg:.1} deg; at most {MAX_SLOPE_DEG} deg \
                     is allowed"
                ),
            ));
        }
        let key = (from.min(to), from.max(to));
        if let Some(first) = pairs.insert(key, i) {
            return Err(self.err(
                &s.referenced,
                &f,
                format!(
                    "duplicate segment: tunnels.segments[{first}] already joins {between}; \
                     at most one segment per pair of nodes"
                ),
            ));
        }
        Ok(Segment {
            from,
            to,
            section,
            section_end,
        })
    }

    fn mesh(&self, m: &RawMesh) -> Res<MeshWorld> {
        if m.file.value.trim().is_empty() {
            return Err(self.err(
                &m.file.referenced,
                "mesh.file",
                "must name a .obj, .stl or .ply file",
            ));
        }
        let scale = match &m.scale {
            None => 1.0,
            Some(s) => self.positive(s, "mesh.scale", "")?,
        };
        let translation_m = match &m.translation_m {
            None => [0.0; 3],
            Some(t) => self.vec3(t, "mesh.translation_m")?,
        };
        let rotation_rad = match &m.rotation_deg {
            None => [0.0; 3],
            Some(r) => self.vec3(r, "mesh.rotation_deg")?.map(f64::to_radians),
        };
        let folder = self.file.parent().unwrap_or_else(|| Path::new(""));
        let file = folder.join(&m.file.value);
        let transform = MeshTransform {
            scale,
            rotation_rad,
            translation_m,
        };
        let (mesh, file_hash) = mesh_file::load_mesh(self.file, &file, &transform)?;
        Ok(MeshWorld {
            file,
            file_hash,
            mesh,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn edit_distance_works() {
        assert_eq!(edit_distance("junction", "junctoin"), 2);
        assert_eq!(edit_distance("", "abc"), 3);
        assert_eq!(edit_distance("a", "a"), 0);
    }
}
