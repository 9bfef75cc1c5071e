//! `Simulator`: N bare robots with PD joint control, the report's scripting interface.

use crate::{guarded, index_arg, to_py};
use a1posture_core::batch::SimBatch;
use a1posture_core::model::Model;
use a1posture_core::sim::SimConfig;
use a1posture_core::spec::{apply, Settings};
use numpy::{PyArray1, PyArray2, PyArrayMethods, PyReadonlyArrayDyn, PyUntypedArrayMethods};
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use pyo3::types::PyDict;

/// Reads a float64 array of `rows × cols` values (1-D `(cols,)` is broadcast to every row).
pub(crate) fn rows_f64(
    name: &str,
    a: &PyReadonlyArrayDyn<'_, f64>,
    rows: usize,
    cols: usize,
) -> PyResult<Vec<f64>> {
    let shape = a.shape().to_vec();
    let values: Vec<f64> = a.as_array().iter().copied().collect();
    let ok_full = shape == [rows, cols] || (cols == 1 && shape == [rows]);
    let ok_single = shape == [cols] || (cols == 1 && shape.is_empty());
    if ok_full {
        Ok(values)
    } else if ok_single {
        Ok(values.iter().copied().cycle().take(rows * cols).collect())
    } else {
        Err(PyValueError::new_err(format!(
            "{name}: expected shape ({rows}, {cols}) or ({cols},), got {shape:?}"
        )))
    }
}

/// N simulated A1 robots on flat ground, each in its own rapier3d world.
#[pyclass(module = "a1posture._native")]
pub struct Simulator {
    batch: SimBatch,
}

#[pymethods]
impl Simulator {
    #[new]
    #[pyo3(signature = (*, model_urdf, num_envs=1, num_threads=None, **physics))]
    fn new(
        model_urdf: &str,
        num_envs: usize,
        num_threads: Option<usize>,
        physics: Option<&Bound<'_, PyDict>>,
    ) -> PyResult<Self> {
        let pairs = crate::spec::pairs("Simulator", physics, &SimConfig::settings())?;
        let mut config = SimConfig::default();
        apply(&mut config, &pairs).map_err(to_py)?;
        config.validate().map_err(to_py)?;
        let model = Model::from_urdf_str(model_urdf).map_err(to_py)?;
        Ok(Self {
            batch: SimBatch::new(&model, config, num_envs, num_threads).map_err(to_py)?,
        })
    }

    /// The physics settings in force, as keyword arguments.
    fn config<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        crate::spec::config_dict(py, self.batch.config())
    }

    /// Number of robots.
    #[getter]
    fn num_envs(&self) -> usize {
        self.batch.len()
    }

    /// Worker threads.
    #[getter]
    fn num_threads(&self) -> usize {
        self.batch.num_threads()
    }

    /// Wall time (s) of the last `step` inside the core (physics and state read-out),
    /// without the binding's conversions: for profiling what a step costs outside Rust.
    #[getter]
    fn last_step_seconds(&self) -> f64 {
        self.batch.last_step_time().as_secs_f64()
    }

    /// Rebuilds every robot at rest with the trunk at `base_height` and joints at `joint_pos`.
    fn reset(
        &mut self,
        py: Python<'_>,
        base_height: PyReadonlyArrayDyn<'_, f64>,
        joint_pos: PyReadonlyArrayDyn<'_, f64>,
    ) -> PyResult<()> {
        guarded(|| {
            let n = self.batch.len();
            let h = rows_f64("base_height", &base_height, n, 1)?;
            let q = rows_f64("joint_pos", &joint_pos, n, 12)?;
            py.detach(|| self.batch.reset(&h, &q)).map_err(to_py)
        })
    }

    /// Sets the joint targets (N, 12) and advances one control step.
    fn step(&mut self, py: Python<'_>, joint_targets: PyReadonlyArrayDyn<'_, f64>) -> PyResult<()> {
        guarded(|| {
            let t = rows_f64("joint_targets", &joint_targets, self.batch.len(), 12)?;
            py.detach(|| self.batch.step(&t)).map_err(to_py)
        })
    }

    /// The measured state as a dict of arrays with leading dimension N.
    fn state<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        guarded(|| {
            let states = self.batch.states();
            let n = states.len();
            let d = PyDict::new(py);
            macro_rules! field {
                ($name:literal, $f:ident, $k:expr) => {{
                    let flat: Vec<f64> = states.iter().flat_map(|s| s.$f.iter().copied()).collect();
                    d.set_item($name, PyArray1::from_vec(py, flat).reshape([n, $k])?)?;
                }};
            }
            field!("base_pos", base_pos, 3);
            field!("base_quat", base_quat, 4);
            field!("base_linvel", base_linvel, 3);
            field!("base_angvel", base_angvel, 3);
            field!("joint_pos", joint_pos, 12);
            field!("joint_vel", joint_vel, 12);
            field!("joint_torque", joint_torque, 12);
            let contact: Vec<bool> = states.iter().flat_map(|s| s.foot_contact).collect();
            d.set_item("foot_contact", PyArray1::from_vec(py, contact).reshape([n, 4])?)?;
            Ok(d)
        })
    }

    /// World poses of the 13 links of robot `env` as (13, 7) rows of (x, y, z, qw, qx, qy, qz).
    fn link_poses<'py>(
        &self,
        py: Python<'py>,
        env: &Bound<'py, PyAny>,
    ) -> PyResult<Bound<'py, PyArray2<f64>>> {
        guarded(|| {
            let robot = &self.batch.robots()[index_arg("env", env, self.batch.len())?];
            let rows: Vec<Vec<f64>> = robot
                .link_poses()
                .iter()
                .map(|p| {
                    let t = p.translation.vector;
                    let q = p.rotation.quaternion();
                    vec![t.x, t.y, t.z, q.w, q.i, q.j, q.k]
                })
                .collect();
            Ok(PyArray2::from_vec2(py, &rows)?)
        })
    }
}
