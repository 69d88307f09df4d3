//! Errors of reading, checking and building a scenario.
//! Every variant names the file; YAML problems also name the line, column and field.

use std::path::PathBuf;

/// Everything that can be wrong with a scenario file or the world it describes.
#[derive(Debug, thiserror::Error)]
pub enum ScenarioError {
    /// The file could not be read at all.
    #[error("{}: cannot read the file: {error}", file.display())]
    Io {
        /// The scenario or mesh file.
        file: PathBuf,
        /// What the OS said (in the message, not as a chained source, so it is said once).
        error: std::io::Error,
    },
    /// The YAML does not parse or does not match the schema (unknown key, wrong type, ...).
    #[error("{}:{line}:{column}: {message}", file.display())]
    Syntax {
        /// The scenario file.
        file: PathBuf,
        /// 1-based line (0 if the parser gave none).
        line: u64,
        /// 1-based column (0 if the parser gave none).
        column: u64,
        /// The parser's message.
        message: String,
    },
    /// A value parses but is not allowed (negative size, missing node, degenerate geometry...).
    #[error("{}:{line}:{column}: field `{field}`: {message}", file.display())]
    Invalid {
        /// The scenario file.
        file: PathBuf,
        /// 1-based line of the offending value.
        line: u64,
        /// 1-based column of the offending value.
        column: u64,
        /// Dotted path of the field, e.g. `segments[2].section.circle.radius_m`.
        field: String,
        /// What is wrong and what is allowed.
        message: String,
    },
    /// A mesh file named by the scenario is missing, empty, unreadable or not a closed surface.
    #[error("{}: mesh file {}: {message}", scenario.display(), mesh.display())]
    Mesh {
        /// The scenario file that names the mesh.
        scenario: PathBuf,
        /// The mesh file.
        mesh: PathBuf,
        /// What is wrong with it.
        message: String,
    },
}

impl ScenarioError {
    /// An [`ScenarioError::Invalid`] at a source position.
    pub fn invalid(
        file: impl Into<PathBuf>,
        pos: crate::SourcePos,
        field: impl Into<String>,
        message: impl Into<String>,
    ) -> Self {
        // A problem of the whole document (no world at all, say) points at its start.
        let (line, column) = if pos.line == 0 {
            (1, 1)
        } else {
            (pos.line, pos.column)
        };
        ScenarioError::Invalid {
            file: file.into(),
            line,
            column,
            field: field.into(),
            message: message.into(),
        }
    }
}
