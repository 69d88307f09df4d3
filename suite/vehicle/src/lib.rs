//! The simulated vehicle: the [`Quadrotor`] (translational dynamics with tilt, vertical-thrust,
//! speed and yaw-rate limits and a first-order attitude lag) and the [`PathTracker`] MPC.

pub mod mpc;
mod qp;
pub mod quadrotor;
mod reference;

pub use mpc::{MpcConfig, MpcError, PathTracker, YawReference};
pub use quadrotor::{Command, LimitsError, Quadrotor, QuadrotorLimits, VehicleError, VehicleState};
