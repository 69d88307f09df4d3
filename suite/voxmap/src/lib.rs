//! The expert's occupancy voxel map: hashed blocks of 16³ voxels (as Voxblox), filled by
//! Amanatides–Woo ray integration of LiDAR scans, with box, sweep and gain-ray queries.
//!
//! Voxel `v` covers `[v * voxel_m, (v + 1) * voxel_m)` on every axis (world frame, metres,
//! z up). Every voxel is [`VoxelState::Unknown`] until a ray passes through it
//! ([`VoxelState::Free`]) or a return lands in or near it ([`VoxelState::Occupied`]).
//! Occupied is sticky: this is a map of a noise-free simulation, so a later free ray never
//! clears a surface. The final state of a voxel therefore does not depend on the order in
//! which rays or scans were integrated.
//!
//! [`VoxelMap`] is the sparse, growing map; [`DenseGrid`] is a dense snapshot of a region of
//! it with a summed-area table, for the planner's hot loops (O(1) box checks).

#![warn(missing_docs)]

mod config;
mod dense;
mod hash;
mod map;

pub use config::{Integration, MapConfig, MapError};
pub use dense::{DenseGrid, RayGrid};
pub use hash::{FastHasher, FastHasherBuilder};
pub use map::{
    BLOCK_VOXELS, FACE_NEIGHBOURS, PARALLEL_MIN_POINTS, RayBounds, RayCounts, VoxelMap, VoxelState,
};
/// The lattice walk, from the crate ground truth shares it with.
pub use voxel::{Dda, dda};
