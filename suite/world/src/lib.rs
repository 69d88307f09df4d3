//! The ground truth of tunnelbench and how it is sensed: the world mesh ([`World`], parry3d
//! inside tests and robot-box collision, BVH ray casting, sweeps by [`RasterCaster`]), the
//! [`Lidar`], and [`Coverage`].
//!
//! Only the harness sees this crate; planners get [`planning::Scan`]s and nothing else.

pub mod bvh;
pub mod coverage;
pub mod lidar;
pub mod raster;
pub mod world;

pub use coverage::Coverage;
pub use lidar::{Lidar, LidarConfig, LidarConfigError, Ranges};
pub use raster::RasterCaster;
pub use world::{RayCaster, RobotBox, World, WorldError};
