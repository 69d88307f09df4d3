//! One test per class of bad scenario input: the error variant, the exact line and column,
//! and the dotted field it names.

#![allow(clippy::unwrap_used)] // tests may unwrap, helpers included

use std::path::Path;

use scenario::{ScenarioError, parse_str};

/// Lines 1-3 of every test document; the world starts on line 4.
const HEAD: &str = "seed: 1\nmission_budget_s: 600\nstart: { position_m: [1, 0, 0], yaw_deg: 0 }\n";

fn parse(body: &str) -> Result<scenario::Scenario, ScenarioError> {
    parse_str(&format!("{HEAD}{body}"), Path::new("test.yaml"))
}

/// Assert an `Invalid` error at `line:column` naming `field`; returns its message.
#[track_caller]
fn invalid(body: &str, line: u64, column: u64, field: &str) -> String {
    match parse(body) {
        Err(ScenarioError::Invalid {
            file,
            line: l,
            column: c,
            field: f,
            message,
        }) => {
            assert_eq!(file, Path::new("test.yaml"));
            assert_eq!((l, c, f.as_str()), (line, column, field), "{message}");
            message
        }
        other => panic!("expected Invalid at {line}:{column} `{field}`, got {other:?}"),
    }
}

/// Assert a `Syntax` error at `line:column`; returns its message.
#[track_caller]
fn syntax(text: &str, line: u64, column: u64) -> String {
    match parse_str(text, Path::new("test.yaml")) {
        Err(ScenarioError::Syntax {
            line: l,
            column: c,
            message,
            ..
        }) => {
            assert_eq!((l, c), (line, column), "{message}");
            message
        }
        other => panic!("expected Syntax at {line}:{column}, got {other:?}"),
    }
}

/// Two nodes 10 m apart, one circular segment; `seg` is the segment list (from line 9).
fn two_nodes(seg: &str) -> String {
    format!(
        "tunnels:\n  nodes:\n    - {{ id: a, position_m: [0, 0, 0] }}\n    - {{ id: b, position_m: [10, 0, 0] }}\n  segments:\n{seg}"
    )
}

const GOOD_SEG: &str = "    - { from: a, to: b, section: { circle: { radius_m: 2.0 } } }\n";

#[test]
fn good_minimal_document_loads() {
    let s = parse(&two_nodes(GOOD_SEG)).unwrap();
    assert_eq!(s.name, "test");
    assert_eq!(s.start_pos.line, 3);
    assert_eq!(s.start_pos.column, 8);
    let scenario::WorldSpec::Tunnels(t) = &s.world else {
        panic!("tunnels expected")
    };
    assert_eq!(t.mesh_resolution_m, 0.1);
    assert_eq!(t.segments[0].section_end, t.segments[0].section);
}

#[test]
fn degrees_become_radians() {
    let text = "seed: 3\nmission_budget_s: 60\nstart: { position_m: [1, 0, 0], yaw_deg: 90 }\n";
    let s = parse_str(
        &format!("{text}{}", two_nodes(GOOD_SEG)),
        Path::new("x.yaml"),
    )
    .unwrap();
    assert!((s.start.yaw_rad - std::f64::consts::FRAC_PI_2).abs() < 1e-12);
}

#[test]
fn unknown_key_is_a_syntax_error_naming_the_key() {
    let seg = "    - { from: a, to: b, section: { circle: { radius_m: 2.0 } }, colour: red }\n";
    let m = syntax(&format!("{HEAD}{}", two_nodes(seg)), 9, 65);
    assert!(m.contains("colour"), "{m}");
}

#[test]
fn unknown_top_level_key() {
    let m = syntax(&format!("{HEAD}budget: 3\n"), 4, 1);
    assert!(m.contains("budget"), "{m}");
}

#[test]
fn unknown_section_kind() {
    let seg = "    - { from: a, to: b, section: { square: { side_m: 2.0 } } }\n";
    let m = syntax(&format!("{HEAD}{}", two_nodes(seg)), 9, 36);
    assert!(m.contains("square") && m.contains("circle"), "{m}");
}

#[test]
fn wrong_type_is_a_syntax_error() {
    let m = syntax("seed: one\nmission_budget_s: 600\n", 1, 7);
    assert!(m.contains("u64"), "{m}");
    let seg = "    - { from: a, to: b, section: { circle: { radius_m: wide } } }\n";
    syntax(&format!("{HEAD}{}", two_nodes(seg)), 9, 56);
}

#[test]
fn wrong_vector_length() {
    let text = "seed: 1\nmission_budget_s: 600\nstart: { position_m: [0, 0], yaw_deg: 0 }\n";
    let m = syntax(text, 3, 10);
    assert!(m.contains("length"), "{m}");
}

#[test]
fn bad_yaml_is_a_syntax_error() {
    syntax("seed: 1\nmission_budget_s: [\n", 2, 19);
    syntax("seed: 1\nseed: 2\n", 2, 1);
}

#[test]
fn negative_size() {
    let seg =
        "    - from: a\n      to: b\n      section:\n        circle:\n          radius_m: -2.0\n";
    let m = invalid(
        &two_nodes(seg),
        13,
        21,
        "tunnels.segments[0].section.circle.radius_m",
    );
    assert!(m.contains("greater than 0"), "{m}");
}

#[test]
fn zero_size() {
    let body = format!(
        "tunnels:\n  default_section: {{ rectangle: {{ width_m: 0, height_m: 3 }} }}\n{}",
        &two_nodes("    - { from: a, to: b }\n")["tunnels:\n".len()..]
    );
    let m = invalid(&body, 5, 44, "tunnels.default_section.rectangle.width_m");
    assert!(m.contains("greater than 0") && m.contains("zero"), "{m}");
}

#[test]
fn zero_budget() {
    let text = format!(
        "seed: 1\nmission_budget_s: 0\nstart: {{ position_m: [1, 0, 0], yaw_deg: 0 }}\n{}",
        two_nodes(GOOD_SEG)
    );
    match parse_str(&text, Path::new("test.yaml")) {
        Err(ScenarioError::Invalid {
            line,
            column,
            field,
            ..
        }) => assert_eq!((line, column, field.as_str()), (2, 19, "mission_budget_s")),
        other => panic!("{other:?}"),
    }
}

#[test]
fn non_finite_number() {
    let body = "tunnels:\n  nodes:\n    - { id: a, position_m: [0, .nan, 0] }\n    - { id: b, position_m: [10, 0, 0] }\n  segments:\n"
        .to_string()
        + GOOD_SEG;
    let m = invalid(&body, 6, 32, "tunnels.nodes[0].position_m[1]");
    assert!(m.contains("finite"), "{m}");
}

#[test]
fn horseshoe_too_low() {
    let seg = "    - { from: a, to: b, section: { horseshoe: { width_m: 5, height_m: 2 } } }\n";
    let m = invalid(
        &two_nodes(seg),
        9,
        71,
        "tunnels.segments[0].section.horseshoe.height_m",
    );
    assert!(m.contains("half"), "{m}");
}

#[test]
fn resolution_out_of_range() {
    let body = format!(
        "tunnels:\n  mesh_resolution_m: 0.01\n{}",
        &two_nodes(GOOD_SEG)[9..]
    );
    let m = invalid(&body, 5, 22, "tunnels.mesh_resolution_m");
    assert!(m.contains("0.02") && m.contains("0.5"), "{m}");
}

#[test]
fn missing_node() {
    let seg = "    - { from: a, to: bb, section: { circle: { radius_m: 2.0 } } }\n";
    let m = invalid(&two_nodes(seg), 9, 22, "tunnels.segments[0].to");
    assert!(
        m.contains("`bb`") && m.contains("did you mean `b`") && m.contains("a, b"),
        "{m}"
    );
}

#[test]
fn duplicate_node_id() {
    let body = "tunnels:\n  nodes:\n    - { id: a, position_m: [0, 0, 0] }\n    - { id: a, position_m: [10, 0, 0] }\n  segments:\n"
        .to_string()
        + GOOD_SEG;
    let m = invalid(&body, 7, 13, "tunnels.nodes[1].id");
    assert!(m.contains("duplicate") && m.contains("line 6"), "{m}");
}

#[test]
fn segment_from_equals_to() {
    let seg = "    - { from: a, to: a, section: { circle: { radius_m: 2.0 } } }\n";
    let m = invalid(&two_nodes(seg), 9, 22, "tunnels.segments[0].to");
    assert!(m.contains("two different nodes"), "{m}");
}

/// A segment from `a` (origin) to `b` at `b_pos`.
fn seg_to(b_pos: &str) -> String {
    format!(
        "tunnels:\n  nodes:\n    - {{ id: a, position_m: [0, 0, 0] }}\n    - {{ id: b, position_m: {b_pos} }}\n  segments:\n{GOOD_SEG}"
    )
}

#[test]
fn degenerate_zero_length_segment() {
    let m = invalid(&seg_to("[0, 0, 0]"), 9, 7, "tunnels.segments[0]");
    assert!(m.contains("zero-length"), "{m}");
}

#[test]
fn degenerate_short_horizontal_segment() {
    let m = invalid(&seg_to("[0.3, 0, 0.1]"), 9, 7, "tunnels.segments[0]");
    assert!(m.contains("horizontally") && m.contains("0.5 m"), "{m}");
}

#[test]
fn degenerate_too_steep_segment() {
    let m = invalid(&seg_to("[10, 0, 11]"), 9, 7, "tunnels.segments[0]");
    assert!(m.contains("slopes") && m.contains("45"), "{m}");
    // Exactly 45 degrees is allowed.
    parse(&seg_to("[10, 0, 10]")).unwrap();
}

#[test]
fn degenerate_duplicate_segment() {
    let seg = format!(
        "{GOOD_SEG}    - {{ from: b, to: a, section: {{ circle: {{ radius_m: 1.5 }} }} }}\n"
    );
    let m = invalid(&two_nodes(&seg), 10, 7, "tunnels.segments[1]");
    assert!(m.contains("duplicate") && m.contains("segments[0]"), "{m}");
}

#[test]
fn section_end_of_another_kind() {
    let seg = "    - { from: a, to: b, section: { circle: { radius_m: 2 } }, section_end: { rectangle: { width_m: 2, height_m: 2 } } }\n";
    let m = invalid(&two_nodes(seg), 9, 76, "tunnels.segments[0].section_end");
    assert!(m.contains("circle") && m.contains("rectangle"), "{m}");
}

#[test]
fn segment_without_section() {
    let m = invalid(
        &two_nodes("    - { from: a, to: b }\n"),
        9,
        7,
        "tunnels.segments[0].section",
    );
    assert!(m.contains("default_section"), "{m}");
}

#[test]
fn unused_node() {
    let body = "tunnels:\n  nodes:\n    - { id: a, position_m: [0, 0, 0] }\n    - { id: b, position_m: [10, 0, 0] }\n    - { id: c, position_m: [20, 0, 0] }\n  segments:\n"
        .to_string()
        + GOOD_SEG;
    let m = invalid(&body, 8, 7, "tunnels.nodes[2]");
    assert!(m.contains("`c`") && m.contains("not used"), "{m}");
}

#[test]
fn no_segments() {
    let m = invalid(&two_nodes("    []\n"), 9, 5, "tunnels.segments");
    assert!(m.contains("at least one segment"), "{m}");
}

#[test]
fn obstruction_sizes() {
    let body = two_nodes(GOOD_SEG)
        + "  obstructions:\n    - block: { center_m: [5, 0, 0], size_m: [1, 0, 1], yaw_deg: 10 }\n";
    invalid(&body, 11, 49, "tunnels.obstructions[0].block.size_m[1]");
    let body = two_nodes(GOOD_SEG)
        + "  obstructions:\n    - rubble: { base_center_m: [5, 0, -2], radius_m: 1.5, height_m: -1 }\n";
    invalid(&body, 11, 69, "tunnels.obstructions[0].rubble.height_m");
}

#[test]
fn roughness_amplitude_may_be_zero_but_not_negative() {
    let body = format!(
        "tunnels:\n  roughness: {{ amplitude_m: 0, wavelength_m: 2, seed: 7 }}\n{}",
        &two_nodes(GOOD_SEG)[9..]
    );
    parse(&body).unwrap();
    let body = body.replace("amplitude_m: 0", "amplitude_m: -0.1");
    invalid(&body, 5, 29, "tunnels.roughness.amplitude_m");
}

#[test]
fn both_tunnels_and_mesh() {
    let body = two_nodes(GOOD_SEG) + "mesh:\n  file: cave.obj\n";
    let m = invalid(&body, 11, 3, "mesh");
    assert!(m.contains("exactly one"), "{m}");
}

#[test]
fn neither_tunnels_nor_mesh() {
    let m = invalid("", 1, 1, "tunnels");
    assert!(m.contains("exactly one"), "{m}");
}

#[test]
fn missing_required_field() {
    let m = syntax("seed: 1\nmission_budget_s: 600\n", 1, 1);
    assert!(m.contains("start"), "{m}");
}

#[test]
fn unreadable_scenario_file_is_io() {
    let e = scenario::load(Path::new("/nonexistent/dir/x.yaml")).unwrap_err();
    assert!(matches!(e, ScenarioError::Io { .. }), "{e:?}");
}

#[test]
fn display_names_file_line_column_and_field() {
    let seg = "    - { from: a, to: b, section: { circle: { radius_m: 0 } } }\n";
    let e = parse(&two_nodes(seg)).unwrap_err().to_string();
    assert!(
        e.starts_with("test.yaml:9:56: field `tunnels.segments[0].section.circle.radius_m`"),
        "{e}"
    );
}

proptest::proptest! {
    /// Bad input never panics: any edit of a good document parses or gives an error.
    #[test]
    fn edited_documents_never_panic(cut in 0usize..400, len in 0usize..12, insert in "[-a-z0-9:\\[\\]{}, .\n]{0,6}") {
        let text = format!("{HEAD}{}", two_nodes(GOOD_SEG));
        let chars: Vec<char> = text.chars().collect();
        let cut = cut.min(chars.len());
        let end = (cut + len).min(chars.len());
        let edited: String = chars[..cut].iter().chain(insert.chars().collect::<Vec<_>>().iter()).chain(chars[end..].iter()).collect();
        let _ = parse_str(&edited, Path::new("fuzz.yaml"));
    }
}

// --- Limits that protect the machine (issue 13 part 3) ---

#[test]
fn a_10_km_tunnel_at_2_cm_is_refused_with_the_estimate_and_the_limit() {
    let body = "tunnels:\n  mesh_resolution_m: 0.02\n  nodes:\n    - { id: a, position_m: [0, 0, 0] }\n    - { id: b, position_m: [10000, 0, 0] }\n  segments:\n    - { from: a, to: b, section: { circle: { radius_m: 2.0 } } }\n";
    let m = invalid(body, 5, 22, "tunnels.mesh_resolution_m");
    assert!(m.contains("triangles") && m.contains("limits are"), "{m}");
}

#[test]
fn a_world_too_wide_for_the_evaluation_grid_is_refused() {
    // Few triangles (a coarse, thin tunnel) but a 5 km x 5 km bounding box.
    let body = "tunnels:\n  mesh_resolution_m: 0.5\n  nodes:\n    - { id: a, position_m: [0, 0, 0] }\n    - { id: b, position_m: [5000, 5000, 0] }\n  segments:\n    - { from: a, to: b, section: { circle: { radius_m: 1.0 } } }\n";
    let m = invalid(body, 5, 3, "tunnels");
    assert!(m.contains("evaluation voxels"), "{m}");
}

#[test]
fn a_mission_budget_over_a_day_is_refused() {
    let text = format!(
        "seed: 1\nmission_budget_s: 1e9\nstart: {{ position_m: [1, 0, 0], yaw_deg: 0 }}\n{}",
        two_nodes(GOOD_SEG)
    );
    match parse_str(&text, Path::new("test.yaml")) {
        Err(ScenarioError::Invalid {
            line,
            field,
            message,
            ..
        }) => {
            assert_eq!((line, field.as_str()), (2, "mission_budget_s"), "{message}");
        }
        other => panic!("expected Invalid, got {other:?}"),
    }
}

#[test]
fn text_that_is_not_utf8_is_refused_at_its_first_bad_byte() {
    let mut bytes = format!("{HEAD}{}", two_nodes(GOOD_SEG)).into_bytes();
    bytes.splice(HEAD.len() + 3..HEAD.len() + 3, [0xff, 0xfe]);
    match scenario::parse_bytes(&bytes, Path::new("test.yaml")) {
        Err(ScenarioError::Syntax {
            line,
            column,
            message,
            ..
        }) => {
            assert_eq!((line, column), (4, 4), "{message}");
            assert!(message.contains("UTF-8"), "{message}");
        }
        other => panic!("expected Syntax, got {other:?}"),
    }
}
