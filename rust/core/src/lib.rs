//! a1posture core: the Unitree A1 model, posture kinematics, rapier3d physics, the robot-side
//! controller, the posture task and batched stepping. Pure Rust; the Python bindings live in `rust/python`.

// Loops over the 12 joints index several parallel arrays at once; indices read clearer.
#![allow(clippy::needless_range_loop)]

pub mod actuator;
pub mod articulated;
pub mod batch;
pub mod controller;
pub mod error;
pub mod kinematics;
pub mod model;
pub mod randomize;
pub mod render;
pub mod sim;
pub mod snapshot;
pub mod spec;
pub mod task;

pub use error::{Error, Result};
