//! The robot-side controller in Python: sensor record and command in, joint targets out.

use crate::spec::task_config;
use crate::{guarded, to_py};
use a1posture_core::controller::{Controller, SensorRecord, OBS_DIM};
use a1posture_core::model::Model;
use numpy::{PyArray1, PyReadonlyArray1};
use pyo3::prelude::*;
use pyo3::types::PyDict;

/// Fixed-size copy of a float64 array whose length the Python side has checked.
fn fixed<const N: usize>(name: &str, a: &PyReadonlyArray1<'_, f64>) -> PyResult<[f64; N]> {
    let s = a.as_slice()?;
    s.try_into().map_err(|_| {
        pyo3::exceptions::PyValueError::new_err(format!("{name}: expected shape ({N},), got ({},)", s.len()))
    })
}

/// A sensor record from arrays (the Python wrapper checks the keys, shapes and dtypes).
#[allow(clippy::too_many_arguments)]
fn record(
    imu_quat: PyReadonlyArray1<'_, f64>,
    gyro: PyReadonlyArray1<'_, f64>,
    q: PyReadonlyArray1<'_, f64>,
    dq: PyReadonlyArray1<'_, f64>,
    accel: Option<PyReadonlyArray1<'_, f64>>,
    foot_contact: Option<PyReadonlyArray1<'_, bool>>,
) -> PyResult<SensorRecord> {
    Ok(SensorRecord {
        imu_quat: fixed("imu_quat", &imu_quat)?,
        gyro: fixed("gyro", &gyro)?,
        accel: accel.map(|a| fixed("accel", &a)).transpose()?,
        q: fixed("q", &q)?,
        dq: fixed("dq", &dq)?,
        foot_contact: foot_contact
            .map(|c| {
                let s = c.as_slice()?;
                <[bool; 4]>::try_from(s).map_err(|_| {
                    pyo3::exceptions::PyValueError::new_err(format!(
                        "foot_contact: expected shape (4,), got ({},)",
                        s.len()
                    ))
                })
            })
            .transpose()?,
    })
}

/// The native controller; `a1posture.Controller` wraps it with the policy.
#[pyclass(module = "a1posture._native")]
pub struct NativeController {
    inner: Controller,
}

#[pymethods]
impl NativeController {
    #[new]
    #[pyo3(signature = (model_urdf, **kwargs))]
    fn new(model_urdf: &str, kwargs: Option<&Bound<'_, PyDict>>) -> PyResult<Self> {
        guarded(|| {
            let config = task_config("Controller", kwargs)?;
            let model = Model::from_urdf_str(model_urdf).map_err(to_py)?;
            Ok(Self {
                inner: Controller::new(&model, config.controller()),
            })
        })
    }

    /// Starts an episode at `command` with the sensors read.
    #[pyo3(signature = (command, imu_quat, gyro, q, dq, accel=None, foot_contact=None))]
    #[allow(clippy::too_many_arguments)]
    fn reset(
        &mut self,
        command: PyReadonlyArray1<'_, f64>,
        imu_quat: PyReadonlyArray1<'_, f64>,
        gyro: PyReadonlyArray1<'_, f64>,
        q: PyReadonlyArray1<'_, f64>,
        dq: PyReadonlyArray1<'_, f64>,
        accel: Option<PyReadonlyArray1<'_, f64>>,
        foot_contact: Option<PyReadonlyArray1<'_, bool>>,
    ) -> PyResult<()> {
        let s = record(imu_quat, gyro, q, dq, accel, foot_contact)?;
        let c = fixed::<4>("command", &command)?;
        guarded(|| self.inner.reset(&s, c).map_err(to_py))
    }

    /// One step's input: the command asked for and the sensors read; builds the observation.
    #[pyo3(signature = (command, imu_quat, gyro, q, dq, accel=None, foot_contact=None))]
    #[allow(clippy::too_many_arguments)]
    fn observe(
        &mut self,
        command: PyReadonlyArray1<'_, f64>,
        imu_quat: PyReadonlyArray1<'_, f64>,
        gyro: PyReadonlyArray1<'_, f64>,
        q: PyReadonlyArray1<'_, f64>,
        dq: PyReadonlyArray1<'_, f64>,
        accel: Option<PyReadonlyArray1<'_, f64>>,
        foot_contact: Option<PyReadonlyArray1<'_, bool>>,
    ) -> PyResult<()> {
        let s = record(imu_quat, gyro, q, dq, accel, foot_contact)?;
        let c = fixed::<4>("command", &command)?;
        guarded(|| self.inner.observe(&s, c).map_err(to_py))
    }

    /// The observation of the last sensors, (OBS_DIM,) float32.
    fn observation<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f32>> {
        let mut out = vec![0.0f32; OBS_DIM];
        self.inner.write_observation(&mut out);
        PyArray1::from_vec(py, out)
    }

    /// Joint targets (12,) rad of the policy's action.
    fn act<'py>(
        &mut self,
        py: Python<'py>,
        action: PyReadonlyArray1<'_, f64>,
    ) -> PyResult<Bound<'py, PyArray1<f64>>> {
        let a = action.as_slice()?.to_vec();
        let (targets, _) = guarded(|| self.inner.act(&a).map_err(to_py))?;
        Ok(PyArray1::from_slice(py, &targets))
    }

    /// Length of the action vector.
    fn action_dim(&self) -> usize {
        self.inner.config().action_dim()
    }

    /// The command tracked, projected, (4,).
    fn command<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        PyArray1::from_slice(py, &self.inner.command().projected)
    }

    /// PD gains per joint, (12,) each.
    fn kp<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        PyArray1::from_slice(py, &self.inner.kp())
    }

    fn kd<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        PyArray1::from_slice(py, &self.inner.kd())
    }

    /// Seconds per control step.
    fn control_dt(&self) -> f64 {
        self.inner.config().control_dt
    }

    /// The estimated trunk height of the last sensors, m.
    fn height(&self) -> f64 {
        self.inner.height()
    }
}
