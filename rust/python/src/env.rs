//! `NativeEnv` and `NativeVecEnv`: the posture task, one env or a batch stepped in parallel.

use crate::render::FrameMaker;
use crate::{guarded, index_arg, int_arg, seed_arg, threads_arg, to_py};
use a1posture_core::batch::EnvBatch;
use a1posture_core::model::Model;
use a1posture_core::sim::{JointModel, SimConfig};
use a1posture_core::task::{StepInfo, TaskConfig, OBS_DIM, REWARD_TERMS};
use numpy::{PyArray1, PyArrayMethods, PyReadonlyArray1, PyReadonlyArrayDyn, PyUntypedArrayMethods};
use pyo3::exceptions::{PyTypeError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::PyDict;

/// Builds a [`TaskConfig`] from a dict of env kwargs; an unknown key is a `TypeError`.
fn task_config(kwargs: Option<&Bound<'_, PyDict>>) -> PyResult<TaskConfig> {
    let mut c = TaskConfig::default();
    let Some(kwargs) = kwargs else { return Ok(c) };
    for (key, value) in kwargs.iter() {
        let key: String = key.extract()?;
        let f = || -> PyResult<f64> {
            value.extract::<f64>().map_err(|_| {
                PyTypeError::new_err(format!("{key}: expected a number, got {}", value.get_type()))
            })
        };
        let u = || -> PyResult<usize> {
            value
                .extract::<usize>()
                .map_err(|_| PyTypeError::new_err(format!("{key}: expected an integer >= 1, got {value}")))
        };
        let b = || -> PyResult<bool> {
            value.extract::<bool>().map_err(|_| {
                PyTypeError::new_err(format!("{key}: expected a bool, got {}", value.get_type()))
            })
        };
        let s: &mut SimConfig = &mut c.sim;
        match key.as_str() {
            "physics_dt" => s.physics_dt = f()?,
            "control_dt" => s.control_dt = f()?,
            "kp" => s.kp = f()?,
            "kd" => s.kd = f()?,
            "friction" => s.friction = f()?,
            "gravity" => s.gravity = f()?,
            "solver_iterations" => s.solver_iterations = u()?,
            "pgs_iterations" => s.pgs_iterations = u()?,
            "contact_frequency" => s.contact_frequency = f()?,
            "contact_damping_ratio" => s.contact_damping_ratio = f()?,
            "coulomb_friction" => s.coulomb_friction = b()?,
            "joint_model" => {
                let name: String = value.extract().map_err(|_| {
                    PyTypeError::new_err(format!("{key}: expected a str, got {}", value.get_type()))
                })?;
                s.joint_model = JointModel::parse(&name).map_err(to_py)?;
            }
            "contact_recycling" => s.contact_recycling = b()?,
            "explicit_pd_spring" => s.explicit_pd_spring = b()?,
            "episode_seconds" => c.episode_seconds = f()?,
            "residual" => c.residual = b()?,
            "action_scale" => c.action_scale = f()?,
            "w_orientation" => c.w_orientation = f()?,
            "w_height" => c.w_height = f()?,
            "w_action_rate" => c.w_action_rate = f()?,
            "w_torque" => c.w_torque = f()?,
            "w_joint_limit" => c.w_joint_limit = f()?,
            "orientation_sigma" => c.orientation_sigma = f()?,
            "height_sigma" => c.height_sigma = f()?,
            "joint_limit_margin" => c.joint_limit_margin = f()?,
            "max_tilt" => c.max_tilt = f()?,
            "reset_noise_scale" => c.reset_noise_scale = f()?,
            other => {
                return Err(PyTypeError::new_err(format!(
                    "unexpected keyword argument {other:?}"
                )))
            }
        }
    }
    c.validate().map_err(to_py)?;
    Ok(c)
}

/// The settings as a dict, the inverse of [`task_config`].
fn config_dict<'py>(py: Python<'py>, c: &TaskConfig) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    let s = &c.sim;
    d.set_item("physics_dt", s.physics_dt)?;
    d.set_item("control_dt", s.control_dt)?;
    d.set_item("kp", s.kp)?;
    d.set_item("kd", s.kd)?;
    d.set_item("friction", s.friction)?;
    d.set_item("gravity", s.gravity)?;
    d.set_item("solver_iterations", s.solver_iterations)?;
    d.set_item("pgs_iterations", s.pgs_iterations)?;
    d.set_item("contact_frequency", s.contact_frequency)?;
    d.set_item("contact_damping_ratio", s.contact_damping_ratio)?;
    d.set_item("coulomb_friction", s.coulomb_friction)?;
    d.set_item("joint_model", s.joint_model.name())?;
    d.set_item("contact_recycling", s.contact_recycling)?;
    d.set_item("explicit_pd_spring", s.explicit_pd_spring)?;
    d.set_item("episode_seconds", c.episode_seconds)?;
    d.set_item("residual", c.residual)?;
    d.set_item("action_scale", c.action_scale)?;
    d.set_item("w_orientation", c.w_orientation)?;
    d.set_item("w_height", c.w_height)?;
    d.set_item("w_action_rate", c.w_action_rate)?;
    d.set_item("w_torque", c.w_torque)?;
    d.set_item("w_joint_limit", c.w_joint_limit)?;
    d.set_item("orientation_sigma", c.orientation_sigma)?;
    d.set_item("height_sigma", c.height_sigma)?;
    d.set_item("joint_limit_margin", c.joint_limit_margin)?;
    d.set_item("max_tilt", c.max_tilt)?;
    d.set_item("reset_noise_scale", c.reset_noise_scale)?;
    Ok(d)
}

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

/// Writes the info of the envs in `infos` into a dict of arrays with leading dimension N.
fn info_dict<'py>(py: Python<'py>, infos: &[StepInfo], squeeze: bool) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    let n = infos.len();
    macro_rules! put {
        ($name:expr, $vals:expr, $k:expr) => {{
            let arr = PyArray1::from_vec(py, $vals);
            if squeeze {
                if $k == 1 {
                    d.set_item($name, arr.get_item(0)?)?;
                } else {
                    d.set_item($name, arr)?;
                }
            } else if $k == 1 {
                d.set_item($name, arr)?;
            } else {
                d.set_item($name, arr.reshape([n, $k])?)?;
            }
        }};
    }
    for (t, name) in REWARD_TERMS.iter().enumerate() {
        put!(
            format!("reward_{name}"),
            infos.iter().map(|i| i.reward_terms[t]).collect::<Vec<_>>(),
            1
        );
    }
    put!(
        "posture",
        infos.iter().flat_map(|i| i.posture).collect::<Vec<_>>(),
        4
    );
    put!(
        "command",
        infos.iter().flat_map(|i| i.command).collect::<Vec<_>>(),
        4
    );
    put!(
        "command_clamped",
        infos.iter().map(|i| i.command_clamped).collect::<Vec<_>>(),
        1
    );
    put!(
        "joint_targets",
        infos.iter().flat_map(|i| i.joint_targets).collect::<Vec<_>>(),
        12
    );
    put!(
        "joint_torque",
        infos.iter().flat_map(|i| i.joint_torque).collect::<Vec<_>>(),
        12
    );
    put!(
        "foot_contact",
        infos.iter().flat_map(|i| i.foot_contact).collect::<Vec<_>>(),
        4
    );
    put!(
        "foot_slip",
        infos.iter().flat_map(|i| i.foot_slip).collect::<Vec<_>>(),
        4
    );
    put!(
        "trunk_contact",
        infos.iter().map(|i| i.trunk_contact).collect::<Vec<_>>(),
        1
    );
    Ok(d)
}

fn action_rows(name: &str, a: &PyReadonlyArrayDyn<'_, f64>, rows: usize) -> PyResult<Vec<f64>> {
    let shape = a.shape().to_vec();
    if shape != [rows, 12] {
        return Err(PyValueError::new_err(format!(
            "{name}: expected shape ({rows}, 12), got {shape:?}"
        )));
    }
    Ok(a.as_array().iter().copied().collect())
}

/// One posture-tracking env (the native half of `A1PostureEnv`).
#[pyclass(module = "a1posture._native")]
pub struct NativeEnv {
    batch: EnvBatch,
    frames: FrameMaker,
}

#[pymethods]
impl NativeEnv {
    #[new]
    #[pyo3(signature = (model_urdf, **kwargs))]
    fn new(model_urdf: &str, kwargs: Option<&Bound<'_, PyDict>>) -> PyResult<Self> {
        guarded(|| {
            let config = task_config(kwargs)?;
            let model = Model::from_urdf_str(model_urdf).map_err(to_py)?;
            Ok(Self {
                batch: EnvBatch::new(&model, config, 1, Some(1), 0).map_err(to_py)?,
                frames: FrameMaker::default(),
            })
        })
    }

    /// The settings in force, as env kwargs.
    fn config<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        config_dict(py, self.batch.envs()[0].config())
    }

    /// Starts an episode and returns its first observation (float32, (OBS_DIM,)).
    #[pyo3(signature = (seed=None, command_schedule=None))]
    fn reset<'py>(
        &mut self,
        py: Python<'py>,
        seed: Option<Bound<'py, PyAny>>,
        command_schedule: Option<PyReadonlyArrayDyn<'_, f64>>,
    ) -> PyResult<Bound<'py, PyArray1<f32>>> {
        guarded(|| {
            let seed = seed_arg(seed.as_ref())?;
            let schedule = schedule_rows(command_schedule)?;
            let env = self.batch.env_mut(0);
            py.detach(|| env.reset(seed, schedule)).map_err(to_py)?;
            let mut obs = vec![0.0f32; OBS_DIM];
            self.batch.envs()[0].write_observation(&mut obs);
            Ok(PyArray1::from_vec(py, obs))
        })
    }

    /// Applies a (12,) float64 action; returns (obs, reward, terminated, truncated, info).
    #[allow(clippy::type_complexity)]
    fn step<'py>(
        &mut self,
        py: Python<'py>,
        action: PyReadonlyArray1<'_, f64>,
    ) -> PyResult<(Bound<'py, PyArray1<f32>>, f64, bool, bool, Bound<'py, PyDict>)> {
        guarded(|| {
            let a: Vec<f64> = action.as_array().iter().copied().collect();
            if a.len() != 12 {
                return Err(PyValueError::new_err(format!(
                    "action: expected shape (12,), got ({},)",
                    a.len()
                )));
            }
            let batch = &mut self.batch;
            py.detach(|| batch.step(&a, false, None, None)).map_err(to_py)?;
            let info = info_dict(py, &self.batch.infos, true)?;
            Ok((
                PyArray1::from_slice(py, &self.batch.obs),
                self.batch.rewards[0],
                self.batch.terminated[0],
                self.batch.truncated[0],
                info,
            ))
        })
    }

    /// The IK controller's joint targets for the current command, (12,).
    fn ik_targets<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        PyArray1::from_slice(py, &self.batch.envs()[0].ik_targets())
    }

    /// The command schedule of this episode, (T, 4), as given or drawn (before projection).
    fn command_schedule<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        guarded(|| {
            let s = self.batch.envs()[0].schedule();
            let flat: Vec<f64> = s.iter().flatten().copied().collect();
            Ok(PyArray1::from_vec(py, flat).reshape([s.len(), 4])?.into_any())
        })
    }

    /// Control steps taken in this episode.
    #[getter]
    fn elapsed_steps(&self) -> usize {
        self.batch.envs()[0].elapsed_steps()
    }

    /// Steps in this episode's schedule.
    #[getter]
    fn episode_steps(&self) -> usize {
        self.batch.envs()[0].episode_steps()
    }

    /// World poses of the 13 links as (13, 7) rows of (x, y, z, qw, qx, qy, qz).
    fn link_poses<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        guarded(|| link_pose_rows(py, &self.batch, 0))
    }

    /// An RGB frame (height, width, 3) uint8 from the software renderer.
    #[pyo3(signature = (width=None, height=None, view="follow", distance=1.2))]
    fn render<'py>(
        &mut self,
        py: Python<'py>,
        width: Option<Bound<'py, PyAny>>,
        height: Option<Bound<'py, PyAny>>,
        view: &str,
        distance: f32,
    ) -> PyResult<Bound<'py, PyAny>> {
        guarded(|| {
            self.frames.frame(
                py,
                self.batch.envs()[0].robot(),
                width.as_ref(),
                height.as_ref(),
                view,
                distance,
            )
        })
    }
}

fn link_pose_rows<'py>(py: Python<'py>, batch: &EnvBatch, env: usize) -> PyResult<Bound<'py, PyAny>> {
    let robot = batch.envs()[env].robot();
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

/// A batch of posture-tracking envs stepped in parallel (the native half of the vector envs).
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
            let config = task_config(kwargs)?;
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

    /// Steps every env with actions (N, 12) float64. With `autoreset`, envs that ended are reset
    /// in the same call and their last observations are returned as `final_obs`.
    /// Returns (obs, rewards, terminated, truncated, info, final_obs or None).
    #[allow(clippy::type_complexity)]
    #[pyo3(signature = (actions, autoreset, active=None))]
    fn step<'py>(
        &mut self,
        py: Python<'py>,
        actions: PyReadonlyArrayDyn<'_, f64>,
        autoreset: bool,
        active: Option<PyReadonlyArray1<'_, bool>>,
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
            let a = action_rows("actions", &actions, n)?;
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
            let info = info_dict(py, &self.batch.infos, false)?;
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
            env.reset(seed, schedule).map_err(to_py)?;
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

    /// An RGB frame (height, width, 3) uint8 of env `index`.
    #[pyo3(signature = (index, width=None, height=None, view="follow", distance=1.2))]
    fn render<'py>(
        &mut self,
        py: Python<'py>,
        index: Bound<'py, PyAny>,
        width: Option<Bound<'py, PyAny>>,
        height: Option<Bound<'py, PyAny>>,
        view: &str,
        distance: f32,
    ) -> PyResult<Bound<'py, PyAny>> {
        guarded(|| {
            let index = index_arg("index", &index, self.batch.len())?;
            let robot = self.batch.envs()[index].robot();
            self.frames
                .frame(py, robot, width.as_ref(), height.as_ref(), view, distance)
        })
    }
}
