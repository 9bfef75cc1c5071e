//! Thin pyo3 bindings of the a1posture core: array conversion and error mapping only.

use pyo3::exceptions::{PyException, PyTypeError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::{PyBool, PyInt};
use std::panic::{catch_unwind, AssertUnwindSafe};

// Every episode reset builds a fresh rapier world on a pool thread; glibc keeps the freed
// memory in per-thread arenas and the resident size creeps up, mimalloc returns it.
#[global_allocator]
static GLOBAL: mimalloc::MiMalloc = mimalloc::MiMalloc;

mod controller;
mod env;
mod kinematics;
mod render;
mod sim;
mod spec;

pyo3::create_exception!(
    _native,
    A1PostureError,
    PyException,
    "An internal failure of the simulator (a bug, or physics that left the finite numbers); \
     the object that raised it should be reset or rebuilt."
);

/// Maps the core's error onto Python: an unknown setting is a `TypeError`, physics that
/// produced non-finite numbers an [`A1PostureError`], every other variant a bad value, so
/// `ValueError`.
pub(crate) fn to_py(err: a1posture_core::Error) -> PyErr {
    match err {
        a1posture_core::Error::UnknownSetting { .. } => PyTypeError::new_err(err.to_string()),
        a1posture_core::Error::Physics(_) => A1PostureError::new_err(err.to_string()),
        _ => PyValueError::new_err(err.to_string()),
    }
}

/// Runs `f`, turning a Rust panic into an [`A1PostureError`] with the panic's message
/// instead of pyo3's `PanicException`, which derives from `BaseException` and escapes
/// `except Exception`.
pub(crate) fn guarded<T>(f: impl FnOnce() -> PyResult<T>) -> PyResult<T> {
    catch_unwind(AssertUnwindSafe(f)).unwrap_or_else(|payload| {
        let msg = payload
            .downcast_ref::<&str>()
            .map(|s| s.to_string())
            .or_else(|| payload.downcast_ref::<String>().cloned())
            .unwrap_or_else(|| "unknown panic".into());
        Err(A1PostureError::new_err(format!("internal error: {msg}")))
    })
}

/// An integer, printed short: exact up to six digits, else in e-notation.
fn short_int(v: i128) -> String {
    if v.unsigned_abs() < 1_000_000 {
        v.to_string()
    } else {
        format!("{:.5e}", v as f64)
    }
}

/// A Python integer (or anything with `__index__`, not a bool) in `lo..=hi`: `TypeError` for
/// a non-integer, `ValueError` saying the range and the value for one outside it.
pub(crate) fn int_arg(name: &str, value: &Bound<'_, PyAny>, lo: i128, hi: i128) -> PyResult<i128> {
    let expected = format!("an integer in [{}, {}]", short_int(lo), short_int(hi));
    let index = if value.is_instance_of::<PyBool>() {
        None
    } else if value.is_instance_of::<PyInt>() {
        Some(value.clone())
    } else {
        value.call_method0("__index__").ok()
    };
    let Some(index) = index else {
        return Err(PyTypeError::new_err(format!(
            "{name}: expected {expected}, got {}",
            value.get_type().name()?
        )));
    };
    match index.extract::<i128>() {
        Ok(v) if (lo..=hi).contains(&v) => Ok(v),
        Ok(v) => Err(PyValueError::new_err(format!(
            "{name}: expected {expected}, got {}",
            short_int(v)
        ))),
        Err(_) => {
            let bits: u64 = index.call_method0("bit_length")?.extract()?;
            Err(PyValueError::new_err(format!(
                "{name}: expected {expected}, got an integer of {bits} bits"
            )))
        }
    }
}

/// An index into `len` items.
pub(crate) fn index_arg(name: &str, value: &Bound<'_, PyAny>, len: usize) -> PyResult<usize> {
    Ok(int_arg(name, value, 0, len as i128 - 1)? as usize)
}

/// An optional seed: None or an integer in [0, 2^64 - 1].
pub(crate) fn seed_arg(value: Option<&Bound<'_, PyAny>>) -> PyResult<Option<u64>> {
    value
        .filter(|v| !v.is_none())
        .map(|v| int_arg("seed", v, 0, u64::MAX as i128).map(|s| s as u64))
        .transpose()
}

/// An optional thread count: None (all cores) or an integer in 1..=1024.
pub(crate) fn threads_arg(value: Option<&Bound<'_, PyAny>>) -> PyResult<Option<usize>> {
    value
        .filter(|v| !v.is_none())
        .map(|v| int_arg("num_threads", v, 1, 1024).map(|n| n as usize))
        .transpose()
}

/// Panics with `message` inside [`guarded`]: lets the tests check that a panic arrives as
/// an [`A1PostureError`].
#[pyfunction]
fn _panic(message: &str) -> PyResult<()> {
    guarded(|| panic!("{message}"))
}

/// Native core of a1posture (Rust, rapier3d). Use the `a1posture` package, not this module.
#[pymodule]
fn _native(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add("A1PostureError", m.py().get_type::<A1PostureError>())?;
    m.add_function(wrap_pyfunction!(_panic, m)?)?;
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
    m.add("EPISODE_INFO", spec::episode_info_table(m.py())?)?;
    m.add("PRESETS", spec::presets_table(m.py())?)?;
    m.add("REWARD", spec::reward_table(m.py())?)?;
    m.add("JOINT_NAMES", a1posture_core::model::JOINT_NAMES.to_vec())?;
    m.add("MODEL_URDF", a1posture_core::model::A1_URDF)?;
    m.add("STANDING_POSE", a1posture_core::sim::standing_pose().to_vec())?;
    m.add(
        "IMPULSE_JOINTS",
        spec::changed_settings(m.py(), &a1posture_core::sim::SimConfig::impulse_joints())?,
    )?;
    let a1 = a1posture_core::model::Model::a1();
    m.add(
        "JOINT_LOWER",
        a1.joints.iter().map(|j| j.lower).collect::<Vec<_>>(),
    )?;
    m.add(
        "JOINT_UPPER",
        a1.joints.iter().map(|j| j.upper).collect::<Vec<_>>(),
    )?;
    m.add(
        "JOINT_VELOCITY_LIMITS",
        a1.joints.iter().map(|j| j.velocity).collect::<Vec<_>>(),
    )?;
    m.add("OVERSPEED_BAND", a1posture_core::actuator::OVERSPEED_BAND)?;
    m.add_class::<sim::Simulator>()?;
    m.add_class::<env::NativeVecEnv>()?;
    m.add_class::<env::EnvState>()?;
    m.add_class::<controller::NativeController>()?;
    m.add("SENSORS", spec::sensors_table(m.py())?)?;
    m.add("PRIVILEGED", spec::privileged_table(m.py())?)?;
    kinematics::register(m)?;
    Ok(())
}
