//! a1posture core: the Unitree A1 model, posture kinematics, rapier3d physics, the posture
//! task and batched stepping. Pure Rust; the Python bindings live in `rust/python`.

pub mod error;
pub mod kinematics;
pub mod model;
pub mod sim;
pub mod task;
pub mod batch;
pub mod render;

pub use error::{Error, Result};
