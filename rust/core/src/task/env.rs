//! One posture-tracking environment ([`Env`]): the simulated [`World`], the [`Controller`]
//! that drives it from the world's sensor record, and the reward and info record of each
//! step computed from the world's truth.

use crate::controller::{Command, Controller, SensorRecord, OBS_DIM};
use crate::error::{check_finite, Error, Result};
use crate::kinematics::{roll_pitch_yaw, Kinematics, Leg, Posture};
use crate::model::Model;
use crate::randomize::EpisodeParams;
use crate::sim::{Robot, RobotState};
use crate::spec::Settings;
use nalgebra::{Rotation3, UnitQuaternion, Vector3};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

pub use crate::controller::{absolute_action, absolute_targets, trunk_half_extents, wrap_angle};

use super::commands::{next_command, RandomCommands, Source};
use super::config::{CommandMode, TaskConfig};
use super::info::StepInfo;
use super::reward::{RewardInputs, REWARD};
use super::world::{episode_kinematics, World, PRIV_DIM};

/// The result of one control step.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StepResult {
    /// Weighted sum of the reward terms.
    pub reward: f64,
    /// The robot fell, or the simulation ran away (see [`Env::step`]).
    pub terminated: bool,
    /// The schedule ran out, or `max_episode_steps` were taken.
    pub truncated: bool,
}

/// Measured (roll, pitch, yaw, height) of a robot state: the simulator's truth.
pub fn measured_posture(state: &RobotState) -> [f64; 4] {
    let (r, p, y) = roll_pitch_yaw(&crate::controller::attitude(&state.base_quat).to_rotation_matrix());
    [r, p, y, state.base_pos[2]]
}

/// The kinematics the task projects commands with (see [`crate::controller::task_kinematics`]).
pub fn task_kinematics(model: &Model, config: &TaskConfig) -> Kinematics {
    episode_kinematics(model, config)
}

/// Stream of an episode's seed that its randomisation is drawn from (commands use stream 0).
const RANDOMIZE_STREAM: u64 = 1;
/// Stream of the sensor noise.
const NOISE_STREAM: u64 = 2;
/// Stream of the pushes.
const PUSH_STREAM: u64 = 3;

/// One posture-tracking environment: world + controller + reward.
///
/// Each step the controller turns the action into joint targets, the world steps the physics
/// with them and reads its sensors, the reward is computed from the world's truth, and the
/// controller reads the sensors and the next command and builds the next observation.
///
/// Cloning and serialising copy the whole state, world and task: the copy steps on bit for
/// bit as the original does ([`crate::snapshot`]). A field's type must be `Clone`, `Serialize`
/// and `Deserialize`; an array longer than 32 needs `#[serde(with = "serde_arrays")]`.
#[derive(Clone, Serialize, Deserialize)]
pub struct Env {
    model: Model,
    /// The kinematics of this episode's robot (the random commands are feasible for its masses).
    kin: Kinematics,
    /// The kinematics of the nominal robot.
    nominal_kin: Kinematics,
    config: TaskConfig,
    weights: [f64; REWARD.len()],
    world: World,
    pub(super) controller: Controller,
    rng: ChaCha8Rng,
    pub(super) source: Source,
    t: usize,
    /// The observation of the noise-free sensors.
    #[serde(with = "serde_arrays")]
    clean_obs: [f32; OBS_DIM],
    pub(super) lower: [f64; 12],
    pub(super) upper: [f64; 12],
}

impl Env {
    /// Builds an env, reset with seed 0.
    pub fn new(model: &Model, config: TaskConfig) -> Result<Self> {
        config.validate()?;
        let kin = task_kinematics(model, &config);
        let weights = std::array::from_fn(|k| match config.get(REWARD[k].weight) {
            Some(crate::spec::Value::Float(w)) => w,
            other => panic!(
                "reward weight {} is not a float setting: {other:?}",
                REWARD[k].weight
            ),
        });
        let robot = Robot::standing(model, &config.sim)?;
        let nominal = kin.nominal_posture().to_array();
        let zero = ChaCha8Rng::seed_from_u64(0);
        let world = World::new(
            robot,
            EpisodeParams::default(),
            zero.clone(),
            zero.clone(),
            &config,
        );
        let mut env = Env {
            model: model.clone(),
            controller: Controller::new(model, config.controller()),
            world,
            nominal_kin: kin.clone(),
            kin,
            config,
            weights,
            rng: zero,
            source: Source::Live(nominal),
            t: 0,
            clean_obs: [0.0; OBS_DIM],
            lower: std::array::from_fn(|i| model.joints[i].lower),
            upper: std::array::from_fn(|i| model.joints[i].upper),
        };
        env.reset(Some(0), None)?;
        Ok(env)
    }

    /// The settings.
    pub fn config(&self) -> &TaskConfig {
        &self.config
    }

    /// The nominal robot model.
    pub fn model(&self) -> &Model {
        &self.model
    }

    /// The kinematics the controller projects commands with and solves the IK of.
    pub fn kinematics(&self) -> &Kinematics {
        self.controller.kinematics()
    }

    /// The simulated robot.
    pub fn robot(&self) -> &Robot {
        &self.world.robot
    }

    /// The simulated world.
    pub fn world(&self) -> &World {
        &self.world
    }

    /// The controller (the robot side).
    pub fn controller(&self) -> &Controller {
        &self.controller
    }

    /// The sensor record the controller read last (noise and encoder bias included).
    pub fn sensors(&self) -> &SensorRecord {
        self.world.sensors()
    }

    /// Control steps taken in this episode.
    pub fn elapsed_steps(&self) -> usize {
        self.t
    }

    /// Steps after which this episode truncates: the schedule's length, else
    /// `max_episode_steps` (`None` when that is 0).
    pub fn episode_steps(&self) -> Option<usize> {
        match &self.source {
            Source::Schedule(rows) => Some(rows.len()),
            _ => (self.config.max_episode_steps > 0).then_some(self.config.max_episode_steps),
        }
    }

    /// Checks a command schedule: at least one row, every value finite.
    pub fn check_schedule(rows: &[[f64; 4]]) -> Result<()> {
        if rows.is_empty() {
            return Err(Error::Shape {
                name: "command_schedule".into(),
                expected: "(T, 4) with T >= 1".into(),
                got: "(0, 4)".into(),
            });
        }
        for (i, row) in rows.iter().enumerate() {
            check_finite(&format!("command_schedule row {i}"), row)?;
        }
        Ok(())
    }

    /// Starts an episode. `seed` reseeds the env's generator (else it continues); `schedule`
    /// fixes the commands, one (roll, pitch, yaw, height) row per control step. On error
    /// nothing changed.
    pub fn reset(&mut self, seed: Option<u64>, schedule: Option<Vec<[f64; 4]>>) -> Result<()> {
        if let Some(rows) = &schedule {
            Self::check_schedule(rows)?;
        }
        let mut rng = match seed {
            Some(s) => ChaCha8Rng::seed_from_u64(s),
            None => self.rng.clone(),
        };
        // The commands draw from their own stream, so how many an episode uses never shifts
        // what the env draws next; the randomisation, the noise and the pushes draw from
        // further streams of the same seed.
        let episode_seed: u64 = rng.random();
        let command_rng = ChaCha8Rng::seed_from_u64(episode_seed);
        let stream = |k: u64| {
            let mut r = ChaCha8Rng::seed_from_u64(episode_seed);
            r.set_stream(k);
            r
        };
        let mut randomize_rng = stream(RANDOMIZE_STREAM);
        let sim = &self.config.sim;
        let params = EpisodeParams::draw(
            &self.config.randomize,
            sim.friction,
            sim.solver_substep(),
            &mut randomize_rng,
        );
        let (model, sim, actuators) = World::episode_robot(&self.model, &self.config, &params);
        // The commands drawn are feasible for this episode's masses (a payload moves the
        // centre of mass).
        let kin = match &model {
            Some(m) => task_kinematics(m, &self.config),
            None => self.nominal_kin.clone(),
        };
        let mut source = match schedule {
            Some(rows) => Source::Schedule(rows),
            None => match self.config.commands {
                CommandMode::Random => {
                    let (dt, c) = (self.config.sim.control_dt, &self.config);
                    let g =
                        RandomCommands::with_options(&kin, command_rng, dt, c.command_start, c.command_hold);
                    Source::Random(Box::new(g))
                }
                CommandMode::Live => Source::Live(kin.nominal_posture().to_array()),
            },
        };
        let raw = next_command(&mut source, &kin, 0);
        // The robot starts in the IK pose of the first command.
        let first = Command::new(&kin, raw);
        let start = Posture::from_array(first.projected);
        let mut q = first.ik;
        let noise = self.config.reset_noise_scale;
        for (i, qi) in q.iter_mut().enumerate() {
            let n = if noise > 0.0 {
                rng.random_range(-noise..=noise)
            } else {
                0.0
            };
            *qi = (*qi + n).clamp(self.lower[i], self.upper[i]);
        }
        let rot = UnitQuaternion::from_rotation_matrix(&Rotation3::from(crate::kinematics::rotation(
            start.roll,
            start.pitch,
            start.yaw,
        )));
        // A fresh world each episode keeps episodes bit-identical whatever came before.
        let model = model.as_ref().unwrap_or(&self.model);
        let mut robot = Robot::with_actuators(model, &sim, [0.0, 0.0, start.height], rot, &q, &actuators)?;
        if params.foot_friction_scale != [1.0; 4] {
            robot.set_foot_friction(params.foot_friction_scale.map(|s| sim.friction * s))?;
        }
        let world = World::new(
            robot,
            params,
            stream(NOISE_STREAM),
            stream(PUSH_STREAM),
            &self.config,
        );
        let mut controller = self.controller.clone();
        controller.reset(world.sensors(), raw)?;
        self.world = world;
        self.controller = controller;
        self.kin = kin;
        self.rng = rng;
        self.source = source;
        self.t = 0;
        self.write_clean();
        Ok(())
    }

    /// This episode's randomised values.
    pub fn episode_params(&self) -> &EpisodeParams {
        &self.world.params
    }

    /// Tracks `command` (roll, pitch, yaw, height) from the next step on, until changed or
    /// the episode ends; returns it projected onto the feasible set and whether it was
    /// clamped.
    ///
    /// With the command filter on, the tracked command moves towards it from the next step
    /// on, within the filter's limits.
    pub fn set_command(&mut self, command: [f64; 4]) -> Result<([f64; 4], bool)> {
        let out = self.controller.set_command(command)?;
        self.source = Source::Live(command);
        Ok(out)
    }

    /// The command the next step tracks, after projection.
    pub fn command(&self) -> [f64; 4] {
        self.controller.command().projected
    }

    /// The analytic IK controller's joint targets for the command of the next step.
    pub fn ik_targets(&self) -> [f64; 12] {
        self.controller.command().ik
    }

    /// Length of the action vector (see [`TaskConfig::action_dim`]).
    pub fn action_dim(&self) -> usize {
        self.config.action_dim()
    }

    /// Applies one action (length [`Env::action_dim`]) and advances a control step.
    ///
    /// The action is clipped to [-1, 1] and passed through the action filter. Terminated when
    /// the trunk touches the ground, tilts more than `max_tilt`, its origin drops below
    /// `min_base_height`, it moves faster than `max_base_speed`, the state is not finite, or
    /// beyond the physical bounds ([`crate::sim::Robot::within_physical_bounds`]).
    pub fn step(&mut self, action: &[f64], info: &mut StepInfo) -> Result<StepResult> {
        let prev_action = *self.controller.prev_action();
        let command = self.controller.command().projected;
        let (targets, a) = self.controller.act(action)?;
        let w = self.world.step(&self.config, self.t, &targets)?;
        self.t += 1;

        let state = &self.world.state;
        let posture = measured_posture(state);
        let error = [
            wrap_angle(posture[0] - command[0]),
            wrap_angle(posture[1] - command[1]),
            wrap_angle(posture[2] - command[2]),
            posture[3] - command[3],
        ];
        let up = crate::controller::attitude(&state.base_quat) * Vector3::z();
        let tilt = up.z.clamp(-1.0, 1.0).acos();
        let speed = Vector3::from(state.base_linvel).norm();
        let finite = state
            .base_pos
            .iter()
            .chain(&state.base_quat)
            .chain(&state.base_linvel)
            .all(|v| v.is_finite())
            && state.joint_pos.iter().all(|v| v.is_finite());
        let c = &self.config;
        let terminated = w.trunk_contact
            || !finite
            || tilt > c.max_tilt
            || state.base_pos[2] < c.min_base_height
            || speed > c.max_base_speed
            || !self.world.robot.within_physical_bounds();

        let inputs = RewardInputs {
            error,
            action: a,
            prev_action,
            joint_pos: state.joint_pos,
            joint_torque: state.joint_torque,
            lower: self.lower,
            upper: self.upper,
            foot_slip: w.foot_slip,
            terminated,
            config: self.config.reward,
        };
        let terms: [f64; REWARD.len()] = std::array::from_fn(|k| (REWARD[k].compute)(&inputs));
        let reward = terms.iter().zip(&self.weights).map(|(t, w)| t * w).sum();

        let goal = *self.controller.goal();
        let truncated = self.episode_steps().is_some_and(|n| self.t >= n);
        let (joint_torque, foot_contact) = (state.joint_torque, state.foot_contact);
        // The command of the next step (a schedule holds its last row once it runs out).
        let raw = next_command(&mut self.source, &self.kin, self.t);
        self.controller.observe(self.world.sensors(), raw)?;
        self.write_clean();
        let mut privileged = [0.0f32; PRIV_DIM];
        self.world.write_privileged(&mut privileged);
        *info = StepInfo {
            reward_terms: terms,
            posture,
            command,
            command_raw: goal.raw,
            command_goal: goal.projected,
            command_clamped: goal.clamped,
            joint_targets: targets,
            joint_torque,
            foot_contact,
            foot_slip: w.foot_slip,
            trunk_contact: w.trunk_contact,
            pushed: w.pushed,
            push_velocity: w.push_velocity,
            observation_clean: self.clean_obs.map(f64::from),
            privileged: privileged.map(f64::from),
        };
        Ok(StepResult {
            reward,
            terminated,
            truncated,
        })
    }

    /// The controller's observation of the noise-free sensors.
    fn write_clean(&mut self) {
        let mut clean = [0.0f32; OBS_DIM];
        let sensors = *self.world.clean_sensors();
        self.controller.write_observation_of(&sensors, &mut clean);
        self.clean_obs = clean;
    }

    /// Writes the observation ([`OBSERVATION`](crate::controller::OBSERVATION)) into `out`:
    /// the controller's, from the sensors as read (noise and encoder bias included).
    pub fn write_observation(&self, out: &mut [f32]) {
        self.controller.write_observation(out);
    }

    /// Writes the observation of the noise-free sensors into `out`.
    pub fn write_clean_observation(&self, out: &mut [f32]) {
        out.copy_from_slice(&self.clean_obs);
    }

    /// Writes the privileged observation ([`PRIVILEGED`](super::PRIVILEGED)) into `out`.
    pub fn write_privileged(&self, out: &mut [f32]) {
        self.world.write_privileged(out);
    }

    /// Measured state of the robot after the last step or reset.
    pub fn state(&self) -> &RobotState {
        &self.world.state
    }

    /// Positions of the foot centres in the world, for slip metrics and tests.
    pub fn feet(&self) -> [Vector3<f64>; 4] {
        self.world.robot.foot_positions()
    }

    /// Leg order used by foot arrays.
    pub fn legs() -> [Leg; 4] {
        Leg::ALL
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::controller::obs_offset;
    use crate::spec::Value;
    use crate::spec::{Group, Range};
    use crate::task::commands::sample_target;
    use crate::task::{random_schedule, FilterMode, StartMode, OBSERVATION};

    /// A default task env with `residual: true` (a zero action is the IK controller).
    fn residual_env() -> Env {
        Env::new(
            &Model::a1(),
            TaskConfig::from_pairs(&[("residual".into(), Value::Bool(true))]).unwrap(),
        )
        .unwrap()
    }

    #[test]
    fn observation_segments_add_up_to_obs_dim_and_fill_every_slot() {
        assert_eq!(OBSERVATION.iter().map(|f| f.size).sum::<usize>(), OBS_DIM);
        let env = residual_env();
        let mut obs = vec![f32::NAN; OBS_DIM];
        env.write_observation(&mut obs);
        assert!(obs.iter().all(|v| v.is_finite()), "{obs:?}");
    }

    #[test]
    fn every_reward_weight_is_a_declared_reward_setting() {
        for t in REWARD.iter() {
            let s = TaskConfig::setting(t.weight).unwrap_or_else(|| panic!("{}", t.weight));
            assert_eq!(s.group, Group::Reward, "{}", t.weight);
        }
    }

    #[test]
    fn residual_mode_defaults_action_scale_to_a_tenth_unless_given() {
        assert_eq!(residual_env().config().action_scale, 0.1);
        let c = TaskConfig::from_pairs(&[
            ("residual".into(), Value::Bool(true)),
            ("action_scale".into(), Value::Float(0.3)),
        ])
        .unwrap();
        assert_eq!(c.action_scale, 0.3);
        assert_eq!(TaskConfig::from_pairs(&[]).unwrap().action_scale, 1.0);
    }

    #[test]
    fn cross_setting_ranges_are_checked() {
        let bad = |pairs: &[(&str, f64)]| {
            let pairs: Vec<_> = pairs
                .iter()
                .map(|(n, v)| (n.to_string(), Value::Float(*v)))
                .collect();
            TaskConfig::from_pairs(&pairs).unwrap_err().to_string()
        };
        assert!(bad(&[("physics_dt", 0.015), ("control_dt", 0.02)]).contains("control_dt"));
        assert!(bad(&[("physics_dt", 1e-6)]).contains("physics_dt"));
        assert!(bad(&[("kp", -1.0)]).contains("kp"));
        assert!(bad(&[("control_dt", 0.0)]).contains("control_dt"));
    }

    #[test]
    fn wrap_angle_stays_in_range() {
        for k in -20..20 {
            let a = k as f64 * 0.7;
            let w = wrap_angle(a);
            assert!(w > -std::f64::consts::PI - 1e-12 && w <= std::f64::consts::PI + 1e-12);
            let turns = (a - w) / (2.0 * std::f64::consts::PI);
            assert!((turns - turns.round()).abs() < 1e-9);
        }
    }

    #[test]
    fn random_schedules_are_feasible_and_deterministic() {
        let kin = Kinematics::a1();
        let a = random_schedule(&kin, ChaCha8Rng::seed_from_u64(3), 2000, 0.02);
        let b = random_schedule(&kin, ChaCha8Rng::seed_from_u64(3), 2000, 0.02);
        assert_eq!(a, b);
        assert_eq!(a.len(), 2000);
        assert_eq!(a[0], kin.nominal_posture().to_array());
        assert!(a.iter().any(|r| *r != a[0]), "the schedule moves");
        for (i, row) in a.iter().enumerate() {
            let (p, clamped) = kin.project(&Posture::from_array(*row));
            let moved = p
                .to_array()
                .iter()
                .zip(row)
                .map(|(x, y)| (x - y).abs())
                .fold(0.0, f64::max);
            assert!(
                !clamped || moved < 1e-9,
                "row {i} {row:?} is infeasible (moved {moved})"
            );
        }
    }

    #[test]
    fn a_long_random_episode_needs_no_precomputed_schedule() {
        let c = TaskConfig::from_pairs(&[("max_episode_steps".into(), Value::Int(100_000_000))]).unwrap();
        let mut env = Env::new(&Model::a1(), c).unwrap();
        env.reset(Some(1), None).unwrap();
        assert_eq!(env.episode_steps(), Some(100_000_000));
        match &env.source {
            Source::Random(g) => assert!(g.queue.len() < 1000, "{}", g.queue.len()),
            _ => panic!("random source expected"),
        }
    }

    #[test]
    fn reward_is_the_weighted_sum_of_its_terms() {
        let c = TaskConfig::from_pairs(&[
            ("residual".into(), Value::Bool(true)),
            ("w_foot_slip".into(), Value::Float(10.0)),
            ("w_yaw".into(), Value::Float(1.0)),
        ])
        .unwrap();
        let mut env = Env::new(&Model::a1(), c).unwrap();
        let mut info = StepInfo::default();
        for k in 0..40 {
            let r = env.step(&[0.3 * ((k % 3) as f64 - 1.0); 12], &mut info).unwrap();
            let sum: f64 = info
                .reward_terms
                .iter()
                .zip(REWARD.iter())
                .map(|(t, term)| match c.get(term.weight) {
                    Some(Value::Float(w)) => t * w,
                    _ => unreachable!(),
                })
                .sum();
            assert!((r.reward - sum).abs() < 1e-12);
            let slip: f64 = info.foot_slip.iter().sum();
            assert_eq!(info.reward_terms[5], -slip);
        }
    }

    #[test]
    fn same_seed_gives_bit_identical_episodes() {
        let run = |seed| {
            let mut env = residual_env();
            env.reset(Some(seed), None).unwrap();
            let mut info = StepInfo::default();
            let mut obs = vec![0.0f32; OBS_DIM];
            let mut trace = Vec::new();
            for _ in 0..100 {
                env.step(&[0.0; 12], &mut info).unwrap();
                env.write_observation(&mut obs);
                trace.extend(obs.iter().map(|v| v.to_bits()));
            }
            trace
        };
        assert_eq!(run(7), run(7));
        assert_ne!(run(7), run(8));
    }

    #[test]
    fn ik_controller_holds_the_nominal_posture() {
        let kin = Kinematics::a1();
        let hold = vec![kin.nominal_posture().to_array(); 150];
        let mut env = residual_env();
        env.reset(Some(0), Some(hold)).unwrap();
        let mut info = StepInfo::default();
        let mut last = None;
        for _ in 0..150 {
            last = Some(env.step(&[0.0; 12], &mut info).unwrap());
            assert!(!last.unwrap().terminated);
        }
        assert!(last.unwrap().truncated);
        assert!(
            info.posture[0].abs() < 0.05 && info.posture[1].abs() < 0.05,
            "{:?}",
            info.posture
        );
        assert!(
            (info.posture[3] - kin.nominal_posture().height).abs() < 0.03,
            "{:?}",
            info.posture
        );
    }

    #[test]
    fn live_commands_are_followed_from_the_next_step_and_projected() {
        let c = TaskConfig::from_pairs(&[
            ("residual".into(), Value::Bool(true)),
            ("commands".into(), Value::Str("live".into())),
            ("command_filter".into(), Value::Str("none".into())),
        ])
        .unwrap();
        let mut env = Env::new(&Model::a1(), c).unwrap();
        let nominal = env.kinematics().nominal_posture().to_array();
        assert_eq!(env.command(), nominal);
        let mut info = StepInfo::default();
        for _ in 0..10 {
            env.step(&[0.0; 12], &mut info).unwrap();
            assert_eq!(info.command, nominal);
        }
        let (p, clamped) = env.set_command([0.0, 0.15, 0.0, 0.25]).unwrap();
        assert!(!clamped);
        for _ in 0..60 {
            env.step(&[0.0; 12], &mut info).unwrap();
            assert_eq!(info.command, p);
        }
        assert!((info.posture[1] - 0.15).abs() < 0.03, "{:?}", info.posture);
        let (p, clamped) = env.set_command([2.0, 0.0, 0.0, 0.5]).unwrap();
        assert!(clamped && p[0] < 1.0 && p[3] < 0.5, "{p:?}");
        assert!(env.ik_targets().iter().all(|q| q.is_finite()));
        assert!(env.set_command([f64::NAN, 0.0, 0.0, 0.25]).is_err());
        assert_eq!(env.command(), p, "a rejected command changes nothing");
    }

    #[test]
    fn the_command_filter_limits_rate_and_acceleration_and_arrives() {
        let mut env = residual_env();
        let c = *env.config();
        assert_eq!(c.command_filter, FilterMode::Limit, "on by default");
        let kin = env.kinematics().clone();
        let nominal = kin.nominal_posture().to_array();
        let goal = [0.2, -0.15, 0.3, 0.24];
        let mut rows = vec![nominal; 5];
        rows.extend(vec![goal; 400]);
        env.reset(Some(0), Some(rows)).unwrap();
        let (rate, accel, dt) = (c.command_rates(), c.command_accels(), c.sim.control_dt);
        let mut info = StepInfo::default();
        let mut tracked = vec![nominal];
        for _ in 0..405 {
            env.step(&[0.0; 12], &mut info).unwrap();
            tracked.push(info.command);
        }
        assert_eq!(info.command_goal, goal);
        assert!(
            info.command.iter().zip(&goal).all(|(a, b)| (a - b).abs() < 1e-12),
            "arrives"
        );
        for w in tracked.windows(3) {
            for k in 0..4 {
                let v1 = (w[1][k] - w[0][k]) / dt;
                let v2 = (w[2][k] - w[1][k]) / dt;
                assert!(v2.abs() <= rate[k] * (1.0 + 1e-9), "axis {k}: rate {v2}");
                assert!(
                    (v2 - v1).abs() <= accel[k] * dt * (1.0 + 1e-6) + 1e-12,
                    "axis {k}: accel"
                );
            }
        }
        // The live command is followed the same way.
        let (p, _) = env.set_command(nominal).unwrap();
        assert_eq!(p, nominal);
        env.step(&[0.0; 12], &mut info).unwrap();
        env.step(&[0.0; 12], &mut info).unwrap();
        assert!(
            (info.command[2] - goal[2]).abs() < 0.02,
            "no jump back: {:?}",
            info.command
        );
        assert_eq!(info.command_goal, nominal);
    }

    #[test]
    fn projected_commands_keep_the_trunk_and_knees_off_the_ground() {
        let c = TaskConfig::default();
        let kin = task_kinematics(&Model::a1(), &c);
        let reach_only = Kinematics::a1();
        // A posture the legs reach whose front-left knee sits on the ground (the robot then
        // topples onto its right feet).
        let knee_down = Posture::new(-0.13, 0.40, 0.317, 0.215);
        assert!(reach_only.is_feasible(&knee_down));
        assert!(kin.ground_clearance(&knee_down).unwrap() < 0.0);
        assert!(!kin.is_feasible(&knee_down));
        let (p, clamped) = kin.project(&knee_down);
        assert!(clamped);
        assert!(
            kin.ground_clearance(&p).unwrap() >= c.ground_clearance - 1e-6,
            "{p:?}"
        );
        let mut rng = ChaCha8Rng::seed_from_u64(9);
        for _ in 0..300 {
            let p = sample_target(&kin, &mut rng);
            assert!(
                kin.ground_clearance(&p).unwrap() >= c.ground_clearance - 1e-6,
                "{p:?}"
            );
            assert!(
                kin.stability_margin(&p).unwrap() >= c.stability_margin - 1e-6,
                "{p:?}"
            );
        }
        assert!(kin.ground_clearance(&kin.nominal_posture()).unwrap() > 0.1);
    }

    #[test]
    fn a_failed_reset_changes_nothing() {
        let mut env = residual_env();
        let mut info = StepInfo::default();
        for _ in 0..5 {
            env.step(&[0.0; 12], &mut info).unwrap();
        }
        let before = (env.elapsed_steps(), *env.state(), env.command());
        assert!(env.reset(None, Some(vec![])).is_err());
        assert!(env.reset(None, Some(vec![[0.0, f64::NAN, 0.0, 0.28]])).is_err());
        assert_eq!((env.elapsed_steps(), *env.state(), env.command()), before);
    }

    #[test]
    fn bad_schedules_and_actions_are_errors() {
        let mut env = Env::new(&Model::a1(), TaskConfig::default()).unwrap();
        env.reset(None, Some(vec![[5.0, 0.0, 0.0, 0.28]; 3])).unwrap();
        let mut info = StepInfo::default();
        env.step(&[0.0; 12], &mut info).unwrap();
        assert!(info.command_clamped);
        assert!(info.command[0] < 1.0);
        assert_eq!(info.command_raw, [5.0, 0.0, 0.0, 0.28]);
        let mut a = [0.0; 12];
        a[3] = f64::NAN;
        assert!(env.step(&a, &mut info).is_err());
    }

    #[test]
    fn a_runaway_fall_terminates() {
        let c = TaskConfig::from_pairs(&[("gravity".into(), Value::Float(100.0))]).unwrap();
        let mut env = Env::new(&Model::a1(), c).unwrap();
        let mut info = StepInfo::default();
        let ended = (0..200).any(|_| env.step(&[1.0; 12], &mut info).unwrap().terminated);
        assert!(ended);
        assert_eq!(
            info.reward_terms[REWARD.len() - 1],
            -1.0,
            "the fall term marks the last step"
        );
    }

    fn env_with(pairs: &[(&str, Value)]) -> Env {
        let pairs: Vec<(String, Value)> = pairs.iter().map(|(n, v)| (n.to_string(), v.clone())).collect();
        Env::new(&Model::a1(), TaskConfig::from_pairs(&pairs).unwrap()).unwrap()
    }

    #[test]
    fn absolute_actions_map_onto_the_joint_limits_around_standing() {
        let m = Model::a1();
        let lower: [f64; 12] = std::array::from_fn(|i| m.joints[i].lower);
        let upper: [f64; 12] = std::array::from_fn(|i| m.joints[i].upper);
        assert_eq!(
            absolute_targets(&[0.0; 12], &lower, &upper, 1.0),
            crate::sim::standing_pose()
        );
        let top = absolute_targets(&[1.0; 12], &lower, &upper, 1.0);
        let bottom = absolute_targets(&[-1.0; 12], &lower, &upper, 1.0);
        for i in 0..12 {
            assert!(
                (top[i] - upper[i]).abs() < 1e-12 && (bottom[i] - lower[i]).abs() < 1e-12,
                "joint {i}"
            );
        }
        // The inverse: any target inside the limits is reached, at any scale that reaches it.
        let mut rng = ChaCha8Rng::seed_from_u64(3);
        for _ in 0..200 {
            let q: [f64; 12] = std::array::from_fn(|i| rng.random_range(lower[i]..=upper[i]));
            let a = absolute_action(&q, &lower, &upper, 1.0);
            let back = absolute_targets(&a, &lower, &upper, 1.0);
            for i in 0..12 {
                assert!(
                    (back[i] - q[i]).abs() < 1e-12,
                    "joint {i}: {} vs {}",
                    back[i],
                    q[i]
                );
            }
        }
    }

    #[test]
    fn the_absolute_ik_action_gives_the_residual_zero_action_targets() {
        let mut res = residual_env();
        let mut abs = Env::new(&Model::a1(), TaskConfig::default()).unwrap();
        res.reset(Some(11), None).unwrap();
        abs.reset(Some(11), None).unwrap();
        let (mut ri, mut ai) = (StepInfo::default(), StepInfo::default());
        for _ in 0..200 {
            let a = absolute_action(&abs.ik_targets(), &abs.lower, &abs.upper, 1.0);
            res.step(&[0.0; 12], &mut ri).unwrap();
            abs.step(&a, &mut ai).unwrap();
            for i in 0..12 {
                assert!((ri.joint_targets[i] - ai.joint_targets[i]).abs() < 1e-12);
            }
        }
    }

    #[test]
    fn the_action_filter_blends_the_previous_applied_action() {
        let mut env = env_with(&[
            ("residual", Value::Bool(true)),
            ("action_filter", Value::Float(0.75)),
        ]);
        let mut info = StepInfo::default();
        let mut applied = 0.0;
        for k in 0..6 {
            let ik = env.ik_targets();
            env.step(&[1.0; 12], &mut info).unwrap();
            applied = 0.75 * applied + 0.25;
            let expected = ik[0] + 0.1 * applied;
            assert!((info.joint_targets[0] - expected).abs() < 1e-12, "step {k}");
            let mut obs = vec![0.0f32; OBS_DIM];
            env.write_observation(&mut obs);
            let prev = obs_offset("prev_action");
            assert!((obs[prev] as f64 - applied).abs() < 1e-6);
        }
        assert!(
            info.reward_terms[2] < 0.0,
            "the action-rate term sees the filtered change"
        );
    }

    #[test]
    fn a_zero_posture_head_action_is_the_ik_controller_and_a_correction_moves_the_ik_command() {
        let mut joint = residual_env();
        let mut head = env_with(&[
            ("residual", Value::Bool(true)),
            ("action_head", Value::Str("posture".into())),
        ]);
        assert_eq!(head.action_dim(), 16);
        let (mut ji, mut hi) = (StepInfo::default(), StepInfo::default());
        for _ in 0..50 {
            joint.step(&[0.0; 12], &mut ji).unwrap();
            head.step(&[0.0; 16], &mut hi).unwrap();
            assert_eq!(ji.joint_targets, hi.joint_targets);
        }
        let mut a = [0.0; 16];
        a[3] = -1.0; // 3 cm lower
        let c = head.command();
        let lower = Command::new(head.kinematics(), [c[0], c[1], c[2], c[3] - 0.03]);
        head.step(&a, &mut hi).unwrap();
        assert_eq!(hi.joint_targets, lower.ik.map(|q| q.clamp(-10.0, 10.0)));
        assert!(
            head.step(&[0.0; 12], &mut hi).is_err(),
            "the posture head takes 16 actions"
        );
        let mut obs = vec![0.0f32; OBS_DIM];
        head.write_observation(&mut obs);
        assert_eq!(
            obs[obs_offset("prev_posture_action")..][..4],
            [0.0, 0.0, 0.0, -1.0]
        );
        let bad = TaskConfig::from_pairs(&[("action_head".into(), Value::Str("posture".into()))]);
        assert!(bad.unwrap_err().to_string().contains("residual"));
    }

    #[test]
    fn the_integral_posture_head_adds_its_actions_to_a_correction_held_within_one() {
        let mut joint = residual_env();
        let mut head = env_with(&[
            ("residual", Value::Bool(true)),
            ("action_head", Value::Str("posture".into())),
            ("posture_integral", Value::Float(0.25)),
            ("action_filter", Value::Float(0.5)),
        ]);
        let (mut ji, mut hi) = (StepInfo::default(), StepInfo::default());
        for _ in 0..20 {
            joint.step(&[0.0; 12], &mut ji).unwrap();
            head.step(&[0.0; 16], &mut hi).unwrap();
            assert_eq!(
                ji.joint_targets, hi.joint_targets,
                "a zero action is the IK controller"
            );
        }
        let correction = |e: &Env| {
            let mut obs = vec![0.0f32; OBS_DIM];
            e.write_observation(&mut obs);
            let o = obs_offset("prev_posture_action");
            [obs[o], obs[o + 1], obs[o + 2], obs[o + 3]]
        };
        let mut a = [0.0; 16];
        a[0] = 1.0;
        a[3] = -0.5;
        for _ in 0..2 {
            head.step(&a, &mut hi).unwrap();
        }
        assert_eq!(correction(&head), [0.5, 0.0, 0.0, -0.25]);
        // A zero action holds the correction (the joint part still goes through the filter).
        let c = head.command();
        head.step(&[0.0; 16], &mut hi).unwrap();
        assert_eq!(correction(&head), [0.5, 0.0, 0.0, -0.25]);
        let held = Command::new(
            head.kinematics(),
            [c[0] + 0.5 * 0.1, c[1], c[2], c[3] - 0.25 * 0.03],
        );
        assert_eq!(hi.joint_targets, held.ik.map(|q| q.clamp(-10.0, 10.0)));
        for _ in 0..10 {
            head.step(&a, &mut hi).unwrap();
        }
        assert_eq!(correction(&head), [1.0, 0.0, 0.0, -1.0], "held within ±1");
        let bad = TaskConfig::from_pairs(&[
            ("residual".into(), Value::Bool(true)),
            ("posture_integral".into(), Value::Float(0.1)),
        ]);
        assert!(bad.unwrap_err().to_string().contains("posture_integral"));
    }

    #[test]
    fn the_command_rate_observation_is_the_filter_rate() {
        let mut env = env_with(&[
            ("residual", Value::Bool(true)),
            ("commands", Value::Str("live".into())),
        ]);
        let c = env.command();
        env.set_command([0.3, c[1], c[2], c[3]]).unwrap();
        let mut info = StepInfo::default();
        let mut obs = vec![0.0f32; OBS_DIM];
        let rate = obs_offset("command_rate");
        for _ in 0..10 {
            env.step(&[0.0; 12], &mut info).unwrap();
            env.write_observation(&mut obs);
            assert_eq!(obs[rate] as f64, env.controller.filter().v[0] as f32 as f64);
        }
        assert!(obs[rate] > 0.0);
        let mut raw = env_with(&[
            ("command_filter", Value::Str("none".into())),
            ("commands", Value::Str("live".into())),
        ]);
        raw.set_command([0.3, c[1], c[2], c[3]]).unwrap();
        raw.step(&[0.0; 12], &mut info).unwrap();
        raw.write_observation(&mut obs);
        assert_eq!(obs[rate..rate + 4], [0.0f32; 4]);
    }

    #[test]
    fn random_starts_and_hold_durations_follow_their_settings() {
        let kin = Kinematics::a1();
        let nominal = kin.nominal_posture().to_array();
        let mut away = 0;
        for seed in 0..20 {
            let rng = ChaCha8Rng::seed_from_u64(seed);
            let mut g = RandomCommands::with_options(&kin, rng, 0.02, StartMode::Random, Range::fixed(2.0));
            let first = g.next(&kin);
            let (p, clamped) = kin.project(&Posture::from_array(first));
            assert!(!clamped, "{first:?} is feasible");
            assert_eq!(p.to_array(), first);
            away += usize::from(first != nominal);
            // After the opening hold every target is held exactly 2 s (100 steps).
            let cmds: Vec<[f64; 4]> = (0..3000).map(|_| g.next(&kin)).collect();
            let mut runs = vec![1usize];
            for w in cmds.windows(2) {
                if w[0] == w[1] {
                    *runs.last_mut().unwrap() += 1;
                } else {
                    runs.push(1);
                }
            }
            let holds: Vec<usize> = runs[1..runs.len() - 1]
                .iter()
                .copied()
                .filter(|&r| r > 1)
                .collect();
            assert!(holds.iter().all(|&r| r == 100 || r == 101), "{holds:?}");
        }
        assert!(away >= 18, "{away} of 20 random starts left the nominal posture");
        // The default generator is the one the settings' defaults give.
        let a = random_schedule(&kin, ChaCha8Rng::seed_from_u64(5), 400, 0.02);
        let mut g = RandomCommands::with_options(
            &kin,
            ChaCha8Rng::seed_from_u64(5),
            0.02,
            StartMode::Nominal,
            TaskConfig::default().command_hold,
        );
        let b: Vec<[f64; 4]> = (0..400).map(|_| g.next(&kin)).collect();
        assert_eq!(a, b);
    }

    /// A controller of its own, fed the env's sensor record and commands, gives the env's
    /// observation and joint targets: both action heads, the action filter, the integrator,
    /// randomisation and sensor noise on.
    #[test]
    fn a_standalone_controller_fed_the_sensor_record_gives_the_envs_observation_and_targets() {
        let cases: &[&[(&str, Value)]] = &[
            &[
                ("residual", Value::Bool(true)),
                ("action_filter", Value::Float(0.5)),
            ],
            &[
                ("residual", Value::Bool(true)),
                ("action_head", Value::Str("posture".into())),
                ("posture_integral", Value::Float(0.1)),
                ("action_filter", Value::Float(0.5)),
                ("randomize", Value::Str("robust".into())),
            ],
            &[("action_filter", Value::Float(0.3))],
        ];
        for pairs in cases {
            let mut env = env_with(pairs);
            let kin = env.kinematics().clone();
            let mut rng = ChaCha8Rng::seed_from_u64(4);
            let rows: Vec<[f64; 4]> = random_schedule(&kin, rng.clone(), 300, 0.02);
            env.reset(Some(3), Some(rows.clone())).unwrap();
            let mut ctrl = Controller::new(env.model(), env.config().controller());
            ctrl.reset(env.sensors(), rows[0]).unwrap();
            let (mut a, mut b) = (vec![0.0f32; OBS_DIM], vec![0.0f32; OBS_DIM]);
            let mut info = StepInfo::default();
            for t in 0..299 {
                env.write_observation(&mut a);
                ctrl.write_observation(&mut b);
                assert_eq!(a, b, "{pairs:?} step {t}: observation");
                let action: Vec<f64> = (0..env.action_dim())
                    .map(|_| rng.random_range(-1.0..1.0))
                    .collect();
                let (targets, _) = ctrl.act(&action).unwrap();
                env.step(&action, &mut info).unwrap();
                assert_eq!(targets, info.joint_targets, "{pairs:?} step {t}: targets");
                ctrl.observe(env.sensors(), rows[(t + 1).min(rows.len() - 1)])
                    .unwrap();
            }
        }
    }

    #[test]
    fn the_height_estimate_tracks_the_true_height() {
        let mut env = residual_env();
        let mut info = StepInfo::default();
        let mut sq = 0.0;
        for _ in 0..300 {
            env.step(&[0.0; 12], &mut info).unwrap();
            let e = env.controller().height() - env.state().base_pos[2];
            sq += e * e;
        }
        let rms = (sq / 300.0).sqrt();
        assert!(rms < 0.005, "RMS height error {rms}");
    }
}
