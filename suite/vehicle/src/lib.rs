//! The simulated vehicle: the [`Quadrotor`] (a yaw-rate double integrator with acceleration,
//! speed and yaw-rate limits) and the [`PathTracker`] MPC that flies it along a path.

pub mod mpc;
mod qp;
pub mod quadrotor;
mod reference;

pub use mpc::{MpcConfig, MpcError, PathTracker, YawReference};
pub use quadrotor::{Command, LimitsError, Quadrotor, QuadrotorLimits, VehicleError, VehicleState};
