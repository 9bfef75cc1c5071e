//! `NativeVecEnv`: the posture task, a batch of envs stepped in parallel; the native half of
//! both `A1PostureVectorEnv` and (as a batch of one) `A1PostureEnv`.

use crate::render::FrameMaker;
use crate::spec::{config_dict, episode_dict, info_dict, task_config};
use crate::{guarded, index_arg, int_arg, seed_arg, threads_arg, to_py};
use a1posture_core::batch::EnvBatch;
use a1posture_core::model::Model;
use a1posture_core::render::RenderConfig;
use a1posture_core::snapshot::EnvSnapshot;
use a1posture_core::task::OBS_DIM;
use numpy::{PyArray1, PyArrayMethods, PyReadonlyArray1, PyReadonlyArrayDyn, PyUntypedArrayMethods};
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use pyo3::types::{PyBytes, PyDict, PyType};

fn schedule_rows(schedule: Option<PyReadonlyArrayDyn<'_, f64>>) -> PyResult<Option<Vec<[f64; 4]>>> {
    let Some(s) = schedule else { return Ok(None) };
    let shape = s.shape().to_vec();
    if shape.len() != 2 || shape[1] != 4 || shape[0] == 0 {
        return Err(PyValueError::new_err(format!(
            "command_schedule: expected shape (T, 4) with T >= 1 of (roll, pitch, yaw, height), got {shape:?}"
        )));
    }
    let a = s.as_array();
    Ok(Some(
        a.rows().into_iter().map(|r| [r[0], r[1], r[2], r[3]]).collect(),
    ))
}

/// The camera of a frame: the env's render settings, overridden where given.
fn camera(
    render: &RenderConfig,
    width: Option<&Bound<'_, PyAny>>,
    height: Option<&Bound<'_, PyAny>>,
    view: Option<&str>,
    distance: Option<f64>,
) -> PyResult<RenderConfig> {
    // Any Python integer, so a negative or huge size meets the setting's range check
    // rather than a bare OverflowError.
    let int = |name, v: Option<&Bound<'_, PyAny>>| {
        v.map(|v| int_arg(name, v, i64::MIN as i128, i64::MAX as i128).map(|i| i as i64))
            .transpose()
    };
    let (width, height) = (int("render_width", width)?, int("render_height", height)?);
    use a1posture_core::spec::{Settings, Value};
    let mut c = *render;
    let mut set = |name: &str, v: Option<Value>| -> PyResult<()> {
        if let Some(v) = v {
            c.set(name, &v).map_err(to_py)?;
        }
        Ok(())
    };
    set("render_width", width.map(Value::Int))?;
    set("render_height", height.map(Value::Int))?;
    set("camera_view", view.map(|v| Value::Str(v.into())))?;
    set("camera_distance", distance.map(Value::Float))?;
    Ok(c)
}

fn action_rows(name: &str, a: &PyReadonlyArrayDyn<'_, f64>, rows: usize, dim: usize) -> PyResult<Vec<f64>> {
    let shape = a.shape().to_vec();
    if shape != [rows, dim] {
        return Err(PyValueError::new_err(format!(
            "{name}: expected shape ({rows}, {dim}), got {shape:?}"
        )));
    }
    Ok(a.as_array().iter().copied().collect())
}

/// A snapshot of one env's whole state, world and task (`get_state`/`set_state`).
///
/// Copies in memory; pickles as bytes (`to_bytes`, read back by `EnvState(data)` in the same
/// version of a1posture).
#[pyclass(module = "a1posture._native")]
pub struct EnvState {
    snapshot: EnvSnapshot,
}

#[pymethods]
impl EnvState {
    /// Reads the bytes of `to_bytes` back.
    #[new]
    fn new(py: Python<'_>, data: &[u8]) -> PyResult<Self> {
        guarded(|| {
            let snapshot = py.detach(|| EnvSnapshot::from_bytes(data)).map_err(to_py)?;
            Ok(Self { snapshot })
        })
    }

    /// The state as bytes.
    fn to_bytes<'py>(&self, py: Python<'py>) -> Bound<'py, PyBytes> {
        let bytes = py.detach(|| self.snapshot.to_bytes());
        PyBytes::new(py, &bytes)
    }

    /// Settings of the env the state was taken from, as env kwargs.
    fn config<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        config_dict(py, self.snapshot.config())
    }

    /// Control steps taken in the episode when the state was taken.
    #[getter]
    fn elapsed_steps(&self) -> usize {
        self.snapshot.env().elapsed_steps()
    }

    fn __reduce__<'py>(slf: &Bound<'py, Self>) -> PyResult<(Bound<'py, PyType>, (Bound<'py, PyBytes>,))> {
        let py = slf.py();
        Ok((py.get_type::<Self>(), (slf.borrow().to_bytes(py),)))
    }

    fn __copy__(&self) -> Self {
        Self {
            snapshot: self.snapshot.clone(),
        }
    }

    fn __deepcopy__(&self, _memo: &Bound<'_, PyAny>) -> Self {
        self.__copy__()
    }
}

fn link_pose_rows<'py>(py: Python<'py>, batch: &EnvBatch, env: usize) -> PyResult<Bound<'py, PyAny>> {
    let robot = batch
        .envs()
        .get(env)
        .ok_or_else(|| PyValueError::new_err(format!("env: expected 0..{}, got {env}", batch.len())))?
        .robot();
    let poses = robot.link_poses();
    let flat: Vec<f64> = poses
        .iter()
        .flat_map(|p| {
            let t = p.translation.vector;
            let q = p.rotation.quaternion();
            [t.x, t.y, t.z, q.w, q.i, q.j, q.k]
        })
        .collect();
    Ok(PyArray1::from_vec(py, flat).reshape([poses.len(), 7])?.into_any())
}

/// A batch of posture-tracking envs stepped in parallel (the native half of the vector envs,
/// and with one env of `A1PostureEnv`).
#[pyclass(module = "a1posture._native")]
pub struct NativeVecEnv {
    batch: EnvBatch,
    final_obs: Vec<f32>,
    frames: FrameMaker,
}

#[pymethods]
impl NativeVecEnv {
    #[new]
    #[pyo3(signature = (model_urdf, num_envs, num_threads=None, seed=None, **kwargs))]
    fn new(
        py: Python<'_>,
        model_urdf: &str,
        num_envs: &Bound<'_, PyAny>,
        num_threads: Option<&Bound<'_, PyAny>>,
        seed: Option<&Bound<'_, PyAny>>,
        kwargs: Option<&Bound<'_, PyDict>>,
    ) -> PyResult<Self> {
        guarded(|| {
            let num_envs = int_arg("num_envs", num_envs, 1, 65536)? as usize;
            let num_threads = threads_arg(num_threads)?;
            let seed = seed_arg(seed)?.unwrap_or(0);
            let config = task_config("A1PostureVectorEnv", kwargs)?;
            let model = Model::from_urdf_str(model_urdf).map_err(to_py)?;
            let batch = py
                .detach(|| EnvBatch::new(&model, config, num_envs, num_threads, seed))
                .map_err(to_py)?;
            Ok(Self {
                final_obs: vec![0.0; num_envs * OBS_DIM],
                batch,
                frames: FrameMaker::default(),
            })
        })
    }

    /// Number of envs.
    #[getter]
    fn num_envs(&self) -> usize {
        self.batch.len()
    }

    /// Wall time (s) of the last `step` inside the core (physics, task, observations),
    /// without the binding's conversions: for profiling what a step costs outside Rust.
    #[getter]
    fn last_step_seconds(&self) -> f64 {
        self.batch.last_step_time().as_secs_f64()
    }

    /// The settings in force, as env kwargs.
    fn config<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        config_dict(py, self.batch.envs()[0].config())
    }

    /// Resets the envs selected by `mask` (all by default); env i is seeded with seed + i.
    /// Returns the observations of every env, (N, OBS_DIM) float32.
    #[pyo3(signature = (seed=None, mask=None))]
    fn reset<'py>(
        &mut self,
        py: Python<'py>,
        seed: Option<Bound<'py, PyAny>>,
        mask: Option<PyReadonlyArray1<'_, bool>>,
    ) -> PyResult<Bound<'py, PyAny>> {
        guarded(|| {
            let seed = seed_arg(seed.as_ref())?;
            let mask: Option<Vec<bool>> = mask.map(|m| m.as_array().to_vec());
            let batch = &mut self.batch;
            py.detach(|| batch.reset(seed, mask.as_deref())).map_err(to_py)?;
            self.obs(py)
        })
    }

    /// Observations after the last step or reset, (N, OBS_DIM) float32.
    fn obs<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        guarded(|| {
            Ok(PyArray1::from_slice(py, &self.batch.obs)
                .reshape([self.batch.len(), OBS_DIM])?
                .into_any())
        })
    }

    /// Length of each env's action vector: 12, or 16 with the posture head.
    #[getter]
    fn action_dim(&self) -> usize {
        self.batch.action_dim()
    }

    /// Steps every env with actions (N, action_dim) float64. With `autoreset`, envs that ended are reset
    /// in the same call and their last observations are returned as `final_obs`. `squeeze`
    /// (a batch of one env only): the info holds that env's values, scalars as Python scalars.
    /// Returns (obs, rewards, terminated, truncated, info, final_obs or None).
    #[allow(clippy::type_complexity)]
    #[pyo3(signature = (actions, autoreset, active=None, squeeze=false))]
    fn step<'py>(
        &mut self,
        py: Python<'py>,
        actions: PyReadonlyArrayDyn<'_, f64>,
        autoreset: bool,
        active: Option<PyReadonlyArray1<'_, bool>>,
        squeeze: bool,
    ) -> PyResult<(
        Bound<'py, PyAny>,
        Bound<'py, PyArray1<f64>>,
        Bound<'py, PyArray1<bool>>,
        Bound<'py, PyArray1<bool>>,
        Bound<'py, PyDict>,
        Option<Bound<'py, PyAny>>,
    )> {
        guarded(|| {
            let n = self.batch.len();
            if squeeze && n != 1 {
                return Err(PyValueError::new_err(format!(
                    "squeeze: expected a batch of one env, got {n} envs"
                )));
            }
            let a = action_rows("actions", &actions, n, self.batch.action_dim())?;
            let batch = &mut self.batch;
            let final_obs = &mut self.final_obs;
            let active: Option<Vec<bool>> = active.map(|m| m.as_array().to_vec());
            py.detach(|| {
                batch.step(
                    &a,
                    autoreset,
                    if autoreset { Some(final_obs) } else { None },
                    active.as_deref(),
                )
            })
            .map_err(to_py)?;
            let info = info_dict(py, &self.batch.infos, squeeze)?;
            let final_obs = if autoreset {
                Some(
                    PyArray1::from_slice(py, &self.final_obs)
                        .reshape([n, OBS_DIM])?
                        .into_any(),
                )
            } else {
                None
            };
            Ok((
                self.obs(py)?,
                PyArray1::from_slice(py, &self.batch.rewards),
                PyArray1::from_slice(py, &self.batch.terminated),
                PyArray1::from_slice(py, &self.batch.truncated),
                info,
                final_obs,
            ))
        })
    }

    /// The IK controller's joint targets for every env's current command, (N, 12).
    fn ik_targets<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        guarded(|| {
            let flat: Vec<f64> = self.batch.envs().iter().flat_map(|e| e.ik_targets()).collect();
            Ok(PyArray1::from_vec(py, flat)
                .reshape([self.batch.len(), 12])?
                .into_any())
        })
    }

    /// Tracks `commands` (N, 4) from the next step on in the envs where `mask` is true (all by
    /// default); returns the commands after projection (N, 4) and the clamped flags (N,).
    #[pyo3(signature = (commands, mask=None))]
    fn set_command<'py>(
        &mut self,
        py: Python<'py>,
        commands: PyReadonlyArrayDyn<'_, f64>,
        mask: Option<PyReadonlyArray1<'_, bool>>,
    ) -> PyResult<(Bound<'py, PyAny>, Bound<'py, PyArray1<bool>>)> {
        guarded(|| {
            let n = self.batch.len();
            let shape = commands.shape().to_vec();
            if shape != [n, 4] {
                return Err(PyValueError::new_err(format!(
                    "commands: expected shape ({n}, 4) of (roll, pitch, yaw, height), got {shape:?}"
                )));
            }
            let flat: Vec<f64> = commands.as_array().iter().copied().collect();
            let mask: Option<Vec<bool>> = mask.map(|m| m.as_array().to_vec());
            let (projected, clamped) = self.batch.set_commands(&flat, mask.as_deref()).map_err(to_py)?;
            Ok((
                PyArray1::from_vec(py, projected).reshape([n, 4])?.into_any(),
                PyArray1::from_vec(py, clamped),
            ))
        })
    }

    /// The commands the next step tracks, after projection, (N, 4).
    fn command<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        guarded(|| {
            let flat: Vec<f64> = self.batch.envs().iter().flat_map(|e| e.command()).collect();
            Ok(PyArray1::from_vec(py, flat)
                .reshape([self.batch.len(), 4])?
                .into_any())
        })
    }

    /// Each env's episode values as a dict of arrays with leading dimension N; with `index`,
    /// that env's alone (scalars as Python floats).
    #[pyo3(signature = (index=None))]
    fn episode_parameters<'py>(
        &self,
        py: Python<'py>,
        index: Option<&Bound<'py, PyAny>>,
    ) -> PyResult<Bound<'py, PyDict>> {
        guarded(|| {
            let envs = self.batch.envs();
            if let Some(index) = index {
                let env = &envs[index_arg("index", index, envs.len())?];
                return episode_dict(py, &[*env.episode_params()], true);
            }
            let params: Vec<_> = envs.iter().map(|e| *e.episode_params()).collect();
            episode_dict(py, &params, false)
        })
    }

    /// Each env's observation without noise or encoder bias, (N, OBS_DIM).
    fn observation_clean<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        guarded(|| {
            let mut flat = vec![0.0f32; OBS_DIM * self.batch.len()];
            for (e, out) in self.batch.envs().iter().zip(flat.chunks_mut(OBS_DIM)) {
                e.write_clean_observation(out);
            }
            Ok(PyArray1::from_vec(py, flat)
                .reshape([self.batch.len(), OBS_DIM])?
                .into_any())
        })
    }

    /// Each env's privileged observation after the last step or reset, (N, PRIV_DIM).
    fn privileged<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        use a1posture_core::task::PRIV_DIM;
        guarded(|| {
            let mut flat = vec![0.0f32; PRIV_DIM * self.batch.len()];
            for (e, out) in self.batch.envs().iter().zip(flat.chunks_mut(PRIV_DIM)) {
                e.write_privileged(out);
            }
            Ok(PyArray1::from_vec(py, flat)
                .reshape([self.batch.len(), PRIV_DIM])?
                .into_any())
        })
    }

    /// The sensor record of env `index` after the last step or reset, as the controller read
    /// it (noise and encoder bias included): a dict of arrays keyed as `a1posture.spec.SENSORS`.
    fn sensors<'py>(&self, py: Python<'py>, index: &Bound<'py, PyAny>) -> PyResult<Bound<'py, PyDict>> {
        let s = self.batch.envs()[index_arg("index", index, self.batch.len())?].sensors();
        let d = PyDict::new(py);
        d.set_item("imu_quat", PyArray1::from_slice(py, &s.imu_quat))?;
        d.set_item("gyro", PyArray1::from_slice(py, &s.gyro))?;
        if let Some(a) = &s.accel {
            d.set_item("accel", PyArray1::from_slice(py, a))?;
        }
        d.set_item("q", PyArray1::from_slice(py, &s.q))?;
        d.set_item("dq", PyArray1::from_slice(py, &s.dq))?;
        if let Some(c) = &s.foot_contact {
            d.set_item("foot_contact", PyArray1::from_slice(py, c))?;
        }
        Ok(d)
    }

    /// Steps after which each env's episode truncates (None: never).
    fn episode_steps(&self) -> Vec<Option<usize>> {
        self.batch.envs().iter().map(|e| e.episode_steps()).collect()
    }

    /// Control steps taken in each env's episode.
    fn elapsed_steps(&self) -> Vec<usize> {
        self.batch.envs().iter().map(|e| e.elapsed_steps()).collect()
    }

    /// A snapshot of env `index`'s whole state, world and task.
    fn get_state(&self, index: &Bound<'_, PyAny>) -> PyResult<EnvState> {
        let env = &self.batch.envs()[index_arg("index", index, self.batch.len())?];
        Ok(EnvState {
            snapshot: env.snapshot(),
        })
    }

    /// Restores a snapshot of `get_state` (of this batch or a single env with the same
    /// settings) into env `index`; one of an env with other settings is refused (ValueError).
    fn set_state(&mut self, index: &Bound<'_, PyAny>, state: PyRef<'_, EnvState>) -> PyResult<()> {
        guarded(|| {
            let index = index_arg("index", index, self.batch.len())?;
            let env = self.batch.env_mut(index);
            env.restore(&state.snapshot).map_err(to_py)?;
            self.batch.refresh_observation(index);
            Ok(())
        })
    }

    /// Sets the command schedule of env `index` and resets it; returns its first observation.
    #[pyo3(signature = (index, command_schedule, seed=None))]
    fn reset_one<'py>(
        &mut self,
        py: Python<'py>,
        index: &Bound<'py, PyAny>,
        command_schedule: Option<PyReadonlyArrayDyn<'_, f64>>,
        seed: Option<Bound<'py, PyAny>>,
    ) -> PyResult<Bound<'py, PyArray1<f32>>> {
        guarded(|| {
            let index = index_arg("index", index, self.batch.len())?;
            let seed = seed_arg(seed.as_ref())?;
            let schedule = schedule_rows(command_schedule)?;
            let env = self.batch.env_mut(index);
            py.detach(|| env.reset(seed, schedule)).map_err(to_py)?;
            let mut out = vec![0.0f32; OBS_DIM];
            env.write_observation(&mut out);
            self.batch.obs[index * OBS_DIM..(index + 1) * OBS_DIM].copy_from_slice(&out);
            Ok(PyArray1::from_vec(py, out))
        })
    }

    /// World poses of the 13 links of env `index` as (13, 7) rows.
    fn link_poses<'py>(&self, py: Python<'py>, index: &Bound<'py, PyAny>) -> PyResult<Bound<'py, PyAny>> {
        guarded(|| {
            let index = index_arg("index", index, self.batch.len())?;
            link_pose_rows(py, &self.batch, index)
        })
    }

    /// An RGB frame (height, width, 3) uint8 of env `index`; settings not given come from the
    /// env's render settings.
    #[pyo3(signature = (index, width=None, height=None, view=None, distance=None))]
    fn render<'py>(
        &mut self,
        py: Python<'py>,
        index: &Bound<'py, PyAny>,
        width: Option<Bound<'py, PyAny>>,
        height: Option<Bound<'py, PyAny>>,
        view: Option<&str>,
        distance: Option<f64>,
    ) -> PyResult<Bound<'py, PyAny>> {
        guarded(|| {
            let camera = camera(
                &self.batch.envs()[0].config().render,
                width.as_ref(),
                height.as_ref(),
                view,
                distance,
            )?;
            let index = index_arg("index", index, self.batch.len())?;
            let robot = self.batch.envs()[index].robot();
            self.frames.frame(py, robot, &camera)
        })
    }
}
