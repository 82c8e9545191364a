//! Batched MuJoCo-compatible rigid-body dynamics.
pub mod model;
pub use model::{GeomType, Integrator, JointType, Model, Opt};
