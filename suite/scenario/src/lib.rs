//! Scenario worlds for tunnelbench: the YAML schema, its validation into a checked
//! [`Scenario`], the tunnel geometry (signed distance + mesh) and mesh-file import.
//!
//! Reading a file: [`load`] parses the YAML (`raw`), checks it (`validate`) and loads any
//! mesh file (`mesh_file`). Building the surface of a tunnel world: [`geometry`].

mod error;
pub mod geometry;
pub mod limits;
mod mesh_file;
mod model;
mod raw;
mod validate;

pub use error::ScenarioError;
pub use mesh_file::{MeshTransform, parse_mesh_bytes};
pub use model::*;
pub use validate::{load, parse_bytes, parse_str};
