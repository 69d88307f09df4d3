//! One input through the suite's own reader, and the verdict: accepted, refused with a located
//! error, or a failure (an error that points nowhere or outside the file, or a result that is
//! silently wrong). Panics, hangs and allocations are the supervisor's to catch.

use std::path::Path;

use scenario::{MeshTransform, ScenarioError};

use crate::{Input, Target};

/// The name inputs are read under; every error must name it.
pub const INPUT_NAME: &str = "fuzz-input.yaml";

/// What became of one input.
#[derive(Debug, Clone, PartialEq)]
pub enum Verdict {
    /// Read as a valid scenario or mesh (and its contents checked sane).
    Accepted,
    /// Refused with this error line.
    Refused(String),
    /// A wrong outcome: why.
    Failure(String),
}

/// Feed `input` to `target`'s reader.
pub fn judge(target: Target, input: &Input) -> Verdict {
    match target {
        Target::Scenario => scenario_verdict(&input.bytes),
        Target::Mesh => mesh_verdict(input.ext, &input.bytes),
    }
}

fn scenario_verdict(bytes: &[u8]) -> Verdict {
    let lines = scenario::limits::yaml_lines(bytes);
    match scenario::parse_bytes(bytes, Path::new(INPUT_NAME)) {
        Ok(s) => {
            let finite = s.start.position_m.iter().all(|c| c.is_finite())
                && s.start.yaw_rad.is_finite()
                && s.mission_budget_s.is_finite()
                && s.mission_budget_s > 0.0;
            if finite {
                Verdict::Accepted
            } else {
                Verdict::Failure(format!("accepted with non-finite values: {s:?}"))
            }
        }
        Err(e) => {
            let text = e.to_string();
            let line = match &e {
                ScenarioError::Syntax { line, .. } | ScenarioError::Invalid { line, .. } => {
                    Some(*line)
                }
                ScenarioError::Io { .. } | ScenarioError::Mesh { .. } => None,
            };
            if !text.starts_with(INPUT_NAME) {
                Verdict::Failure(format!("the error does not name the file: {text}"))
            } else if matches!(e, ScenarioError::Syntax { line: 0, .. }) {
                Verdict::Failure(format!("a syntax error without a line: {text}"))
            } else if line.is_some_and(|l| l > lines) {
                Verdict::Failure(format!(
                    "the error points past the file's {lines} lines: {text}"
                ))
            } else {
                Verdict::Refused(first_line(&text))
            }
        }
    }
}

fn mesh_verdict(ext: &str, bytes: &[u8]) -> Verdict {
    match scenario::parse_mesh_bytes(ext, bytes, &MeshTransform::default()) {
        Ok(m) => {
            let n = m.vertices.len();
            if m.vertices.iter().flatten().any(|c| !c.is_finite()) {
                Verdict::Failure("accepted a mesh with non-finite vertices".into())
            } else if m.triangles.iter().flatten().any(|&i| i as usize >= n) {
                Verdict::Failure("accepted a mesh whose triangles index past its vertices".into())
            } else if m.triangles.is_empty() {
                Verdict::Failure("accepted a mesh without triangles".into())
            } else {
                Verdict::Accepted
            }
        }
        Err(m) if m.trim().is_empty() => Verdict::Failure("an empty error message".into()),
        Err(m) => Verdict::Refused(first_line(&m)),
    }
}

fn first_line(s: &str) -> String {
    let l = s.lines().next().unwrap_or("");
    let mut out: String = l.chars().take(200).collect();
    if out.len() < l.len() {
        out.push('…');
    }
    out
}
