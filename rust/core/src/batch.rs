//! N independent worlds stepped in parallel over flat, preallocated buffers.
//!
//! Each world is stepped by exactly one thread per step (see [`Workers`]) and worlds share
//! nothing, so the result is bit-identical whatever the number of threads.

use crate::error::{check_finite, Error, Result};
use crate::model::Model;
use crate::sim::{Robot, RobotState, SimConfig};
use crate::task::{Env, StepInfo, StepResult, TaskConfig, OBS_DIM};
use nalgebra::UnitQuaternion;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Mutex;
use std::time::{Duration, Instant};

/// The threads that step a batch: the calling thread plus `threads - 1` rayon helpers.
///
/// The items of a call (envs, robots) go one at a time to whichever thread asks next, the
/// caller included, so nothing is handed off and waited for: with one thread, or one item,
/// the caller does all of it, and with two it works beside one helper instead of sleeping
/// while two pool threads run. (Handing a step to a pool and waiting for it costs ~90 µs a
/// call here, as much as the step of one robot.) Items are independent worlds, so which
/// thread runs which item never changes a result.
pub struct Workers {
    threads: usize,
    helpers: Option<rayon::ThreadPool>,
}

impl Workers {
    /// `threads` in all, the caller included (`None`: the available cores).
    pub fn new(threads: Option<usize>) -> Result<Self> {
        let n = match threads {
            Some(0) => {
                return Err(Error::OutOfRange {
                    name: "num_threads".into(),
                    expected: "an integer >= 1, or None for all cores".into(),
                    got: "0".into(),
                })
            }
            Some(n) => n,
            None => std::thread::available_parallelism().map_or(1, |n| n.get()),
        };
        let helpers = if n == 1 {
            None
        } else {
            let pool = rayon::ThreadPoolBuilder::new()
                .num_threads(n - 1)
                .thread_name(|i| format!("a1posture-{i}"))
                .build()
                .map_err(|e| Error::OutOfRange {
                    name: "num_threads".into(),
                    expected: "a thread count the OS can start".into(),
                    got: format!("{n} ({e})"),
                })?;
            Some(pool)
        };
        Ok(Self { threads: n, helpers })
    }

    /// Threads in all, the caller included.
    pub fn threads(&self) -> usize {
        self.threads
    }

    /// Runs `work` on every item of `items`, shared between the caller and the helpers.
    /// After the first error no new item starts; that error is returned.
    pub fn for_each<I, F>(&self, items: I, work: F) -> Result<()>
    where
        I: Iterator + Send,
        F: Fn(I::Item) -> Result<()> + Sync,
    {
        let mut items = items;
        let pool = match &self.helpers {
            Some(pool) if items.size_hint().1 != Some(1) => pool,
            _ => return items.try_for_each(work),
        };
        let queue = Mutex::new(items);
        let failed = AtomicBool::new(false);
        let first_error = Mutex::new(None);
        let run = || {
            while !failed.load(Ordering::Relaxed) {
                let next = queue.lock().expect("work queue").next();
                let Some(item) = next else { break };
                if let Err(e) = work(item) {
                    failed.store(true, Ordering::Relaxed);
                    first_error.lock().expect("error slot").get_or_insert(e);
                }
            }
        };
        pool.in_place_scope(|scope| {
            for _ in 0..pool.current_num_threads() {
                scope.spawn(|_| run());
            }
            run();
        });
        first_error.into_inner().expect("error slot").map_or(Ok(()), Err)
    }

    /// `make(i)` for i in 0..n, in order, built on the workers.
    fn build<T: Send>(&self, n: usize, make: impl Fn(usize) -> Result<T> + Sync) -> Result<Vec<T>> {
        let mut slots: Vec<Option<T>> = (0..n).map(|_| None).collect();
        self.for_each(slots.iter_mut().enumerate(), |(i, slot)| {
            *slot = Some(make(i)?);
            Ok(())
        })?;
        Ok(slots.into_iter().map(|s| s.expect("built")).collect())
    }
}

fn check_num_envs(n: usize) -> Result<()> {
    if n == 0 || n > 65536 {
        return Err(Error::OutOfRange {
            name: "num_envs".into(),
            expected: "an integer in 1..=65536".into(),
            got: n.to_string(),
        });
    }
    Ok(())
}

fn check_rows(name: &str, values: &[f64], rows: usize, cols: usize) -> Result<()> {
    if values.len() != rows * cols {
        return Err(Error::Shape {
            name: name.into(),
            expected: format!("({rows}, {cols})"),
            got: format!("{} values", values.len()),
        });
    }
    check_finite(name, values)
}

fn check_mask(name: &str, mask: Option<&[bool]>, n: usize) -> Result<()> {
    match mask {
        Some(m) if m.len() != n => Err(Error::Shape {
            name: name.into(),
            expected: format!("({n},)"),
            got: format!("({},)", m.len()),
        }),
        _ => Ok(()),
    }
}

/// A batch of bare simulated robots: the report's scripting interface, batched.
pub struct SimBatch {
    model: Model,
    config: SimConfig,
    robots: Vec<Robot>,
    states: Vec<RobotState>,
    workers: Workers,
    last_step: Duration,
}

impl SimBatch {
    /// `num_envs` robots standing at 0.32 m in the W1 start pose.
    pub fn new(model: &Model, config: SimConfig, num_envs: usize, threads: Option<usize>) -> Result<Self> {
        check_num_envs(num_envs)?;
        config.validate()?;
        let robots = (0..num_envs)
            .map(|_| Robot::standing(model, &config))
            .collect::<Result<Vec<_>>>()?;
        let states = robots.iter().map(Robot::state).collect();
        Ok(Self {
            model: model.clone(),
            config,
            robots,
            states,
            workers: Workers::new(threads)?,
            last_step: Duration::ZERO,
        })
    }

    /// Number of robots.
    pub fn len(&self) -> usize {
        self.robots.len()
    }

    /// Always false: a batch holds at least one robot.
    pub fn is_empty(&self) -> bool {
        self.robots.is_empty()
    }

    /// The physics settings.
    pub fn config(&self) -> &SimConfig {
        &self.config
    }

    /// Worker threads, the caller included.
    pub fn num_threads(&self) -> usize {
        self.workers.threads()
    }

    /// Rebuilds every robot at rest: trunk at (0, 0, height), joints at `joint_pos` (N×12).
    pub fn reset(&mut self, base_height: &[f64], joint_pos: &[f64]) -> Result<()> {
        let n = self.len();
        check_rows("base_height", base_height, n, 1)?;
        check_rows("joint_pos", joint_pos, n, 12)?;
        let (model, config) = (&self.model, &self.config);
        let robots = self.workers.build(n, |i| {
            let mut q = [0.0; 12];
            q.copy_from_slice(&joint_pos[12 * i..12 * i + 12]);
            Robot::new(
                model,
                config,
                [0.0, 0.0, base_height[i]],
                UnitQuaternion::identity(),
                &q,
            )
        })?;
        self.robots = robots;
        for (r, s) in self.robots.iter().zip(&mut self.states) {
            r.write_state(s);
        }
        Ok(())
    }

    /// Sets joint targets (N×12, row-major) and advances every robot one control step.
    pub fn step(&mut self, targets: &[f64]) -> Result<()> {
        check_rows("joint_targets", targets, self.len(), 12)?;
        let (robots, states) = (&mut self.robots, &mut self.states);
        let t0 = Instant::now();
        let items = robots
            .iter_mut()
            .zip(states.iter_mut())
            .zip(targets.chunks_exact(12));
        let result = self.workers.for_each(items, |((robot, state), t)| {
            let mut targets = [0.0; 12];
            targets.copy_from_slice(t);
            robot.step(&targets)?;
            // A diverged world is an error, never NaN handed on: the last finite state stays.
            let mut next = RobotState::default();
            robot.write_state(&mut next);
            if let Some((field, value)) = next.first_non_finite() {
                return Err(Error::Physics(format!(
                    "the simulation diverged ({field} is {value}); reset the robots"
                )));
            }
            *state = next;
            Ok(())
        });
        self.last_step = t0.elapsed();
        result
    }

    /// Wall time of the last `step` inside the core: the robots' physics and state
    /// read-out, without argument checks or anything the caller does around it.
    pub fn last_step_time(&self) -> Duration {
        self.last_step
    }

    /// States after the last step or reset.
    pub fn states(&self) -> &[RobotState] {
        &self.states
    }

    /// The robots.
    pub fn robots(&self) -> &[Robot] {
        &self.robots
    }
}

/// A batch of posture-tracking envs with flat output buffers and same-step autoreset.
pub struct EnvBatch {
    envs: Vec<Env>,
    workers: Workers,
    /// Observations, N×[`OBS_DIM`].
    pub obs: Vec<f32>,
    /// Rewards, N.
    pub rewards: Vec<f64>,
    /// Terminated flags, N.
    pub terminated: Vec<bool>,
    /// Truncated flags, N.
    pub truncated: Vec<bool>,
    /// Per-env info of the last step.
    pub infos: Vec<StepInfo>,
    last_step: Duration,
}

impl EnvBatch {
    /// `num_envs` envs; env i is seeded with `seed + i`.
    pub fn new(
        model: &Model,
        config: TaskConfig,
        num_envs: usize,
        threads: Option<usize>,
        seed: u64,
    ) -> Result<Self> {
        check_num_envs(num_envs)?;
        config.validate()?;
        let workers = Workers::new(threads)?;
        let envs = workers.build(num_envs, |i| {
            let mut env = Env::new(model, config)?;
            env.reset(Some(seed.wrapping_add(i as u64)), None)?;
            Ok(env)
        })?;
        let mut batch = Self {
            obs: vec![0.0; num_envs * OBS_DIM],
            rewards: vec![0.0; num_envs],
            terminated: vec![false; num_envs],
            truncated: vec![false; num_envs],
            infos: vec![StepInfo::default(); num_envs],
            envs,
            workers,
            last_step: Duration::ZERO,
        };
        batch.write_observations();
        Ok(batch)
    }

    fn write_observations(&mut self) {
        for (env, out) in self.envs.iter().zip(self.obs.chunks_exact_mut(OBS_DIM)) {
            env.write_observation(out);
        }
    }

    /// Number of envs.
    pub fn len(&self) -> usize {
        self.envs.len()
    }

    /// Length of each env's action vector (one config for all).
    pub fn action_dim(&self) -> usize {
        self.envs[0].action_dim()
    }

    /// Always false: a batch holds at least one env.
    pub fn is_empty(&self) -> bool {
        self.envs.is_empty()
    }

    /// The envs.
    pub fn envs(&self) -> &[Env] {
        &self.envs
    }

    /// Mutable access to env `i`.
    pub fn env_mut(&mut self, i: usize) -> &mut Env {
        &mut self.envs[i]
    }

    /// Rewrites env `i`'s observation (after its command changed).
    pub fn refresh_observation(&mut self, i: usize) {
        self.envs[i].write_observation(&mut self.obs[i * OBS_DIM..(i + 1) * OBS_DIM]);
    }

    /// Sets the live command (N×4 rows) of the envs where `mask` is true (all when `None`)
    /// and rewrites their observations; returns every env's command after projection (N×4)
    /// and whether it was clamped. On error nothing changed.
    pub fn set_commands(&mut self, commands: &[f64], mask: Option<&[bool]>) -> Result<(Vec<f64>, Vec<bool>)> {
        let n = self.len();
        check_rows("commands", commands, n, 4)?;
        check_mask("mask", mask, n)?;
        let mut projected = Vec::with_capacity(n * 4);
        let mut clamped = vec![false; n];
        for i in 0..n {
            if mask.is_none_or(|m| m[i]) {
                let row: [f64; 4] = commands[i * 4..i * 4 + 4].try_into().expect("4 values");
                let (p, c) = self.envs[i].set_command(row)?;
                clamped[i] = c;
                self.refresh_observation(i);
                projected.extend(p);
            } else {
                projected.extend(self.envs[i].command());
            }
        }
        Ok((projected, clamped))
    }

    /// Resets the envs where `mask` is true (all when `None`); env i gets `seed + i` if seeded.
    pub fn reset(&mut self, seed: Option<u64>, mask: Option<&[bool]>) -> Result<()> {
        check_mask("reset_mask", mask, self.len())?;
        let items = self
            .envs
            .iter_mut()
            .zip(self.obs.chunks_exact_mut(OBS_DIM))
            .enumerate()
            .filter(|(i, _)| mask.is_none_or(|m| m[*i]));
        self.workers.for_each(items, |(i, (env, out))| {
            env.reset(seed.map(|s| s.wrapping_add(i as u64)), None)?;
            env.write_observation(out);
            Ok(())
        })
    }

    /// Steps every env with `actions` (N × action dim). With `autoreset`, an env that ended is reset in
    /// the same call: its final observation goes to `final_obs` (when given) and `obs` holds
    /// the first observation of its next episode. Envs whose `active` entry is false are left
    /// untouched (reward 0, not done), which is how next-step autoreset skips a reset env.
    pub fn step(
        &mut self,
        actions: &[f64],
        autoreset: bool,
        final_obs: Option<&mut [f32]>,
        active: Option<&[bool]>,
    ) -> Result<()> {
        let n = self.len();
        let act_dim = self.action_dim();
        check_rows("actions", actions, n, act_dim)?;
        if let Some(m) = active {
            if m.len() != n {
                return Err(Error::Shape {
                    name: "active".into(),
                    expected: format!("({n},)"),
                    got: format!("({},)", m.len()),
                });
            }
        }
        if let Some(f) = final_obs.as_deref() {
            if f.len() != n * OBS_DIM {
                return Err(Error::Shape {
                    name: "final_obs".into(),
                    expected: format!("({n}, {OBS_DIM})"),
                    got: format!("{} values", f.len()),
                });
            }
        }
        let mut scratch = Vec::new();
        let final_obs: &mut [f32] = match final_obs {
            Some(f) => f,
            None => {
                scratch.resize(if autoreset { n * OBS_DIM } else { 0 }, 0.0);
                &mut scratch
            }
        };
        let final_chunks: Vec<&mut [f32]> = if final_obs.is_empty() {
            (0..n).map(|_| &mut [][..]).collect()
        } else {
            final_obs.chunks_exact_mut(OBS_DIM).collect()
        };
        let Self {
            envs,
            workers,
            obs,
            rewards,
            terminated,
            truncated,
            infos,
            last_step,
        } = self;
        let t0 = Instant::now();
        let items = envs
            .iter_mut()
            .zip(obs.chunks_exact_mut(OBS_DIM))
            .zip(actions.chunks_exact(act_dim))
            .zip(rewards.iter_mut())
            .zip(terminated.iter_mut())
            .zip(truncated.iter_mut())
            .zip(infos.iter_mut())
            .zip(final_chunks)
            .enumerate();
        let result = workers.for_each(
            items,
            |(i, (((((((env, out), a), r), term), trunc), info), fin))| {
                if active.is_some_and(|m| !m[i]) {
                    *r = 0.0;
                    *term = false;
                    *trunc = false;
                    return Ok(());
                }
                let StepResult {
                    reward,
                    terminated,
                    truncated,
                } = env.step(a, info)?;
                *r = reward;
                *term = terminated;
                *trunc = truncated;
                env.write_observation(out);
                if autoreset && (terminated || truncated) {
                    if !fin.is_empty() {
                        fin.copy_from_slice(out);
                    }
                    env.reset(None, None)?;
                    env.write_observation(out);
                }
                Ok::<(), Error>(())
            },
        );
        *last_step = t0.elapsed();
        result
    }

    /// Wall time of the last `step` inside the core: the envs' physics, task and
    /// observations, without argument checks or anything the caller does around it.
    pub fn last_step_time(&self) -> Duration {
        self.last_step
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn rollout(threads: usize) -> Vec<u32> {
        let mut batch = EnvBatch::new(
            &Model::a1(),
            TaskConfig {
                residual: true,
                max_episode_steps: 25,
                ..TaskConfig::default()
            },
            4,
            Some(threads),
            11,
        )
        .unwrap();
        let mut trace = Vec::new();
        for k in 0..40 {
            let actions: Vec<f64> = (0..48).map(|i| ((i * 7 + k) % 13) as f64 / 13.0 - 0.5).collect();
            batch.step(&actions, true, None, None).unwrap();
            trace.extend(batch.obs.iter().map(|v| v.to_bits()));
        }
        trace
    }

    #[test]
    fn batched_rollouts_are_bit_identical_with_one_and_two_threads() {
        assert_eq!(rollout(1), rollout(2));
    }

    #[test]
    fn workers_run_every_item_once_and_return_the_first_error() {
        use std::sync::atomic::AtomicUsize;
        for threads in [1, 2, 3] {
            let workers = Workers::new(Some(threads)).unwrap();
            assert_eq!(workers.threads(), threads);
            let mut seen = vec![0u32; 1000];
            workers
                .for_each(seen.iter_mut(), |s| {
                    *s += 1;
                    Ok(())
                })
                .unwrap();
            assert!(seen.iter().all(|&s| s == 1), "{threads} threads");
            assert_eq!(workers.build(5, |i| Ok(i * i)).unwrap(), vec![0, 1, 4, 9, 16]);

            let done = AtomicUsize::new(0);
            let r = workers.for_each(0..1000, |i| {
                done.fetch_add(1, Ordering::Relaxed);
                if i == 10 {
                    Err(Error::NonFinite {
                        name: "item".into(),
                        index: i,
                        value: f64::NAN,
                    })
                } else {
                    Ok(())
                }
            });
            assert!(matches!(r, Err(Error::NonFinite { index: 10, .. })));
            assert!(done.load(Ordering::Relaxed) < 1000, "no new item after the error");
        }
    }

    #[test]
    fn sim_batch_checks_shapes() {
        let mut sim = SimBatch::new(&Model::a1(), SimConfig::default(), 3, Some(1)).unwrap();
        assert!(matches!(sim.step(&[0.0; 12]), Err(Error::Shape { .. })));
        assert!(SimBatch::new(&Model::a1(), SimConfig::default(), 0, None).is_err());
        assert!(Workers::new(Some(0)).is_err());
    }
}
