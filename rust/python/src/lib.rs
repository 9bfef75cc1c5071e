//! Thin pyo3 bindings of the a1posture core: array conversion and error mapping only.

use pyo3::exceptions::{PyTypeError, PyValueError};
use pyo3::prelude::*;

// Every episode reset builds a fresh rapier world on a pool thread; glibc keeps the freed
// memory in per-thread arenas and the resident size creeps up, mimalloc returns it.
#[global_allocator]
static GLOBAL: mimalloc::MiMalloc = mimalloc::MiMalloc;

mod env;
mod kinematics;
mod render;
mod sim;
mod spec;

/// Maps the core's error onto Python: an unknown setting is a `TypeError`, every other
/// variant a bad value, so `ValueError`.
pub(crate) fn to_py(err: a1posture_core::Error) -> PyErr {
    match err {
        a1posture_core::Error::UnknownSetting { .. } => PyTypeError::new_err(err.to_string()),
        _ => PyValueError::new_err(err.to_string()),
    }
}

/// Native core of a1posture (Rust, rapier3d). Use the `a1posture` package, not this module.
#[pymodule]
fn _native(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add("OBS_DIM", a1posture_core::task::OBS_DIM)?;
    m.add("ACT_DIM", a1posture_core::task::ACT_DIM)?;
    m.add(
        "REWARD_TERMS",
        a1posture_core::task::REWARD
            .iter()
            .map(|t| t.name)
            .collect::<Vec<_>>(),
    )?;
    m.add("SETTINGS", spec::settings_table(m.py())?)?;
    m.add("OBSERVATION", spec::observation_table(m.py())?)?;
    m.add("INFO", spec::info_table(m.py())?)?;
    m.add("REWARD", spec::reward_table(m.py())?)?;
    m.add("JOINT_NAMES", a1posture_core::model::JOINT_NAMES.to_vec())?;
    m.add("MODEL_URDF", a1posture_core::model::A1_URDF)?;
    m.add("STANDING_POSE", a1posture_core::sim::standing_pose().to_vec())?;
    m.add_class::<sim::Simulator>()?;
    m.add_class::<env::NativeEnv>()?;
    m.add_class::<env::NativeVecEnv>()?;
    kinematics::register(m)?;
    Ok(())
}
