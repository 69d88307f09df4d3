//! Helpers shared by the integration tests (and the `corrupt_models` example).
pub mod corrupt;
