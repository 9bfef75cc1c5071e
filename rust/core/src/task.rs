//! The posture-tracking task: command schedules, observation, named reward terms, episode end.
//!
//! One [`Env`] owns one [`Robot`]. Every control step it reads the posture command of the
//! episode's schedule (projected onto the feasible set), turns the action into joint targets
//! (absolute around the standing pose, or a residual on top of the analytic IK), steps the
//! physics and writes the observation and the info record.

use crate::error::{check_finite, Error, Result};
use crate::kinematics::{roll_pitch_yaw, Kinematics, Leg, Posture, PostureAxis};
use crate::model::Model;
use crate::sim::{standing_pose, Robot, RobotState, SimConfig};
use nalgebra::{Quaternion, Rotation3, UnitQuaternion, Vector3};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// Length of the observation vector.
pub const OBS_DIM: usize = 48;
/// Length of the action vector.
pub const ACT_DIM: usize = 12;
/// Names of the reward terms, in the order of [`StepInfo::reward_terms`].
pub const REWARD_TERMS: [&str; 5] = ["orientation", "height", "action_rate", "torque", "joint_limit"];

/// Settings of the task; every field is an env kwarg of the same name.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TaskConfig {
    /// Physics settings.
    pub sim: SimConfig,
    /// Episode length, s; an episode with a given schedule lasts as long as the schedule.
    pub episode_seconds: f64,
    /// Add the action to the IK controller's targets instead of to the standing pose.
    pub residual: bool,
    /// Radians of joint target per unit of action.
    pub action_scale: f64,
    /// Weight of the orientation-tracking term, `exp(-|e_rpy|² / σ_o²)`.
    pub w_orientation: f64,
    /// Weight of the height-tracking term, `exp(-e_h² / σ_h²)`.
    pub w_height: f64,
    /// Weight of the action-rate term, `-|a_t - a_{t-1}|²`.
    pub w_action_rate: f64,
    /// Weight of the torque term, `-|τ|²` in (N·m)².
    pub w_torque: f64,
    /// Weight of the joint-limit term, `-Σ max(0, 1 - d / margin)` over the 12 joints.
    pub w_joint_limit: f64,
    /// σ_o of the orientation term, rad.
    pub orientation_sigma: f64,
    /// σ_h of the height term, m.
    pub height_sigma: f64,
    /// Distance to a joint limit below which the joint-limit term starts, rad.
    pub joint_limit_margin: f64,
    /// The episode terminates when the trunk tilts more than this from upright, rad.
    pub max_tilt: f64,
    /// Uniform noise added to the starting joint angles, ± rad.
    pub reset_noise_scale: f64,
}

impl Default for TaskConfig {
    fn default() -> Self {
        Self {
            sim: SimConfig::default(),
            episode_seconds: 10.0,
            residual: false,
            action_scale: 1.0,
            w_orientation: 1.0,
            w_height: 1.0,
            w_action_rate: 0.01,
            w_torque: 1e-4,
            w_joint_limit: 0.1,
            orientation_sigma: 0.1,
            height_sigma: 0.02,
            joint_limit_margin: 0.1,
            max_tilt: 0.8,
            reset_noise_scale: 0.0,
        }
    }
}

impl TaskConfig {
    /// Checks every setting.
    pub fn validate(&self) -> Result<()> {
        self.sim.validate()?;
        self.sim.substeps()?;
        let checks: [(&str, f64, bool); 12] = [
            (
                "episode_seconds",
                self.episode_seconds,
                self.episode_seconds >= self.sim.control_dt,
            ),
            ("action_scale", self.action_scale, self.action_scale >= 0.0),
            ("w_orientation", self.w_orientation, true),
            ("w_height", self.w_height, true),
            ("w_action_rate", self.w_action_rate, true),
            ("w_torque", self.w_torque, true),
            ("w_joint_limit", self.w_joint_limit, true),
            (
                "orientation_sigma",
                self.orientation_sigma,
                self.orientation_sigma > 0.0,
            ),
            ("height_sigma", self.height_sigma, self.height_sigma > 0.0),
            (
                "joint_limit_margin",
                self.joint_limit_margin,
                self.joint_limit_margin > 0.0,
            ),
            ("max_tilt", self.max_tilt, self.max_tilt > 0.0),
            (
                "reset_noise_scale",
                self.reset_noise_scale,
                self.reset_noise_scale >= 0.0,
            ),
        ];
        for (name, v, ok) in checks {
            if !(v.is_finite() && ok) {
                return Err(Error::OutOfRange {
                    name: name.into(),
                    expected: match name {
                        "episode_seconds" => {
                            format!("a finite number >= control_dt ({})", self.sim.control_dt)
                        }
                        n if n.starts_with("w_") => "a finite number".into(),
                        "action_scale" | "reset_noise_scale" => "a finite number >= 0".into(),
                        _ => "a finite number > 0".into(),
                    },
                    got: v.to_string(),
                });
            }
        }
        Ok(())
    }

    /// Control steps in a default episode.
    pub fn episode_steps(&self) -> usize {
        (self.episode_seconds / self.sim.control_dt).round().max(1.0) as usize
    }
}

/// Everything a step reports besides observation and reward.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct StepInfo {
    /// Unweighted reward terms in [`REWARD_TERMS`] order; reward = Σ weight · term.
    pub reward_terms: [f64; 5],
    /// Measured (roll, pitch, yaw, height), rad and m.
    pub posture: [f64; 4],
    /// The command tracked this step, after projection onto the feasible set.
    pub command: [f64; 4],
    /// The schedule's command for this step was infeasible and was clamped.
    pub command_clamped: bool,
    /// Joint targets sent to the PD controllers, rad.
    pub joint_targets: [f64; 12],
    /// PD torques, N·m.
    pub joint_torque: [f64; 12],
    /// Foot contacts (FR, FL, RR, RL).
    pub foot_contact: [bool; 4],
    /// Horizontal distance each foot moved this step while touching the ground, m.
    pub foot_slip: [f64; 4],
    /// The trunk touched the ground.
    pub trunk_contact: bool,
}

/// The result of one control step.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StepResult {
    /// Weighted sum of the reward terms.
    pub reward: f64,
    /// The robot fell (trunk on the ground or tilted past `max_tilt`).
    pub terminated: bool,
    /// The schedule ran out.
    pub truncated: bool,
}

/// Wraps an angle to (-π, π].
pub fn wrap_angle(a: f64) -> f64 {
    let w = (a + std::f64::consts::PI).rem_euclid(2.0 * std::f64::consts::PI) - std::f64::consts::PI;
    if w <= -std::f64::consts::PI {
        w + 2.0 * std::f64::consts::PI
    } else {
        w
    }
}

fn base_rotation(state: &RobotState) -> UnitQuaternion<f64> {
    let [w, x, y, z] = state.base_quat;
    UnitQuaternion::from_quaternion(Quaternion::new(w, x, y, z))
}

/// Measured (roll, pitch, yaw, height) of a robot state.
pub fn measured_posture(state: &RobotState) -> [f64; 4] {
    let (r, p, y) = roll_pitch_yaw(&base_rotation(state).to_rotation_matrix());
    [r, p, y, state.base_pos[2]]
}

/// Draws a posture command schedule: holds of 1–3 s joined by steps, sweeps and fast drags.
///
/// The episode opens with a hold at the nominal posture. Half of the targets move one axis
/// (one slider of the report's demo), the other half move all four at once; every target is
/// feasible. Sweeps follow a cosine ramp over 0.5–2 s; fast drags over 0.15–0.4 s.
pub fn random_schedule(kin: &Kinematics, rng: &mut ChaCha8Rng, steps: usize, dt: f64) -> Vec<[f64; 4]> {
    let seconds = |s: f64| ((s / dt).round() as usize).max(1);
    let mut out: Vec<[f64; 4]> = Vec::with_capacity(steps + seconds(5.0));
    let mut current = kin.nominal_posture();
    let hold = seconds(rng.random_range(0.5..1.5));
    out.extend(std::iter::repeat_n(current.to_array(), hold));
    while out.len() < steps {
        let target = sample_target(kin, rng);
        let kind: f64 = rng.random();
        let ramp = if kind < 0.35 {
            0
        } else if kind < 0.85 {
            seconds(rng.random_range(0.5..2.0))
        } else {
            seconds(rng.random_range(0.15..0.4))
        };
        let (a, b) = (current.to_array(), target.to_array());
        for k in 1..=ramp {
            let s = 0.5 - 0.5 * (std::f64::consts::PI * k as f64 / ramp as f64).cos();
            out.push(std::array::from_fn(|i| a[i] + s * (b[i] - a[i])));
        }
        out.extend(std::iter::repeat_n(b, seconds(rng.random_range(1.0..3.0))));
        current = target;
    }
    out.truncate(steps);
    out
}

fn sample_target(kin: &Kinematics, rng: &mut ChaCha8Rng) -> Posture {
    let nominal = kin.nominal_posture();
    let (lo, hi) = (kin.limits.lower.to_array(), kin.limits.upper.to_array());
    if rng.random_bool(0.5) {
        let axis = rng.random_range(0..4);
        let range = kin
            .feasible_range(PostureAxis::from_index(axis).expect("axis < 4"), &nominal)
            .unwrap_or((lo[axis], hi[axis]));
        let mut p = nominal.to_array();
        p[axis] = rng.random_range(range.0..=range.1);
        Posture::from_array(p)
    } else {
        let p: [f64; 4] = std::array::from_fn(|i| rng.random_range(lo[i]..=hi[i]));
        kin.project(&Posture::from_array(p)).0
    }
}

/// One posture-tracking environment.
pub struct Env {
    model: Model,
    kin: Kinematics,
    config: TaskConfig,
    robot: Robot,
    rng: ChaCha8Rng,
    schedule: Vec<[f64; 4]>,
    projected: Vec<[f64; 4]>,
    clamped: Vec<bool>,
    ik_targets: Vec<[f64; 12]>,
    t: usize,
    prev_action: [f64; 12],
    state: RobotState,
    feet: [Vector3<f64>; 4],
    lower: [f64; 12],
    upper: [f64; 12],
}

impl Env {
    /// Builds an env; call [`Env::reset`] before stepping.
    pub fn new(model: &Model, config: TaskConfig) -> Result<Self> {
        config.validate()?;
        let kin = Kinematics::new(model.leg_geometry());
        let stand = standing_pose();
        let robot = Robot::new(
            model,
            &config.sim,
            [0.0, 0.0, 0.32],
            UnitQuaternion::identity(),
            &stand,
        )?;
        let lower = std::array::from_fn(|i| model.joints[i].lower);
        let upper = std::array::from_fn(|i| model.joints[i].upper);
        let mut env = Env {
            model: model.clone(),
            kin,
            config,
            robot,
            rng: ChaCha8Rng::seed_from_u64(0),
            schedule: Vec::new(),
            projected: Vec::new(),
            clamped: Vec::new(),
            ik_targets: Vec::new(),
            t: 0,
            prev_action: [0.0; 12],
            state: RobotState::default(),
            feet: [Vector3::zeros(); 4],
            lower,
            upper,
        };
        env.reset(Some(0), None)?;
        Ok(env)
    }

    /// The settings.
    pub fn config(&self) -> &TaskConfig {
        &self.config
    }

    /// The kinematics the task and its IK controller use.
    pub fn kinematics(&self) -> &Kinematics {
        &self.kin
    }

    /// The simulated robot.
    pub fn robot(&self) -> &Robot {
        &self.robot
    }

    /// Control steps taken in this episode.
    pub fn elapsed_steps(&self) -> usize {
        self.t
    }

    /// Steps in this episode's schedule.
    pub fn episode_steps(&self) -> usize {
        self.schedule.len()
    }

    /// The schedule of this episode as given or drawn, before projection.
    pub fn schedule(&self) -> &[[f64; 4]] {
        &self.schedule
    }

    /// Starts an episode. `seed` reseeds the env's generator (else it continues); `schedule`
    /// fixes the commands, one (roll, pitch, yaw, height) row per control step.
    pub fn reset(&mut self, seed: Option<u64>, schedule: Option<Vec<[f64; 4]>>) -> Result<()> {
        if let Some(rows) = &schedule {
            if rows.is_empty() {
                return Err(Error::Shape {
                    name: "command_schedule".into(),
                    expected: "(T, 4) with T >= 1".into(),
                    got: "(0, 4)".into(),
                });
            }
            for (i, row) in rows.iter().enumerate() {
                check_finite("command_schedule", row).map_err(|_| Error::NonFinite {
                    name: format!("command_schedule row {i}"),
                    index: row.iter().position(|v| !v.is_finite()).unwrap_or(0),
                    value: row.iter().copied().find(|v| !v.is_finite()).unwrap_or(f64::NAN),
                })?;
            }
        }
        if let Some(s) = seed {
            self.rng = ChaCha8Rng::seed_from_u64(s);
        }
        self.schedule = match schedule {
            Some(rows) => rows,
            None => random_schedule(
                &self.kin,
                &mut self.rng,
                self.config.episode_steps(),
                self.config.sim.control_dt,
            ),
        };
        self.projected.clear();
        self.clamped.clear();
        self.ik_targets.clear();
        for row in &self.schedule {
            let (p, changed) = self.kin.project(&Posture::from_array(*row));
            self.projected.push(p.to_array());
            self.clamped.push(changed);
            self.ik_targets.push(self.kin.posture_ik(&p).0);
        }

        let start = Posture::from_array(self.projected[0]);
        let mut q = self.ik_targets[0];
        for (i, qi) in q.iter_mut().enumerate() {
            let noise = if self.config.reset_noise_scale > 0.0 {
                self.rng
                    .random_range(-self.config.reset_noise_scale..=self.config.reset_noise_scale)
            } else {
                0.0
            };
            *qi = (*qi + noise).clamp(self.lower[i], self.upper[i]);
        }
        let rot = UnitQuaternion::from_rotation_matrix(&Rotation3::from(crate::kinematics::rotation(
            start.roll,
            start.pitch,
            start.yaw,
        )));
        // A fresh world each episode keeps episodes bit-identical whatever came before.
        self.robot = Robot::new(&self.model, &self.config.sim, [0.0, 0.0, start.height], rot, &q)?;
        self.t = 0;
        self.prev_action = [0.0; 12];
        self.robot.write_state(&mut self.state);
        self.feet = self.robot.foot_positions();
        Ok(())
    }

    /// The command (after projection) for the current step.
    fn command_index(&self) -> usize {
        self.t.min(self.projected.len() - 1)
    }

    /// The analytic IK controller's joint targets for the current command.
    pub fn ik_targets(&self) -> [f64; 12] {
        self.ik_targets[self.command_index()]
    }

    /// Applies one action and advances a control step.
    pub fn step(&mut self, action: &[f64; 12], info: &mut StepInfo) -> Result<StepResult> {
        check_finite("action", action)?;
        let k = self.command_index();
        let base = if self.config.residual {
            self.ik_targets[k]
        } else {
            standing_pose()
        };
        let mut targets = [0.0; 12];
        for i in 0..12 {
            let a = action[i].clamp(-1.0, 1.0);
            targets[i] = (base[i] + self.config.action_scale * a).clamp(self.lower[i], self.upper[i]);
        }
        self.robot.step(&targets)?;
        self.robot.write_state(&mut self.state);
        self.t += 1;

        let posture = measured_posture(&self.state);
        let command = self.projected[k];
        let e = [
            wrap_angle(posture[0] - command[0]),
            wrap_angle(posture[1] - command[1]),
            wrap_angle(posture[2] - command[2]),
            posture[3] - command[3],
        ];
        let c = &self.config;
        let orientation =
            (-(e[0] * e[0] + e[1] * e[1] + e[2] * e[2]) / (c.orientation_sigma * c.orientation_sigma)).exp();
        let height = (-(e[3] * e[3]) / (c.height_sigma * c.height_sigma)).exp();
        let mut action_rate = 0.0;
        let mut torque = 0.0;
        let mut joint_limit = 0.0;
        for i in 0..12 {
            let a = action[i].clamp(-1.0, 1.0);
            action_rate -= (a - self.prev_action[i]).powi(2);
            torque -= self.state.joint_torque[i].powi(2);
            let d = (self.state.joint_pos[i] - self.lower[i]).min(self.upper[i] - self.state.joint_pos[i]);
            joint_limit -= (1.0 - d / c.joint_limit_margin).max(0.0);
        }
        let terms = [orientation, height, action_rate, torque, joint_limit];
        let weights = [
            c.w_orientation,
            c.w_height,
            c.w_action_rate,
            c.w_torque,
            c.w_joint_limit,
        ];
        let reward = terms.iter().zip(weights).map(|(t, w)| t * w).sum();

        let feet = self.robot.foot_positions();
        for (leg, (now, before)) in feet.iter().zip(&self.feet).enumerate() {
            let moved = (now - before).xy().norm();
            info.foot_slip[leg] = if self.state.foot_contact[leg] { moved } else { 0.0 };
        }
        self.feet = feet;
        let trunk_contact = self.robot.trunk_touches_ground();
        let up = base_rotation(&self.state) * Vector3::z();
        let tilt = up.z.clamp(-1.0, 1.0).acos();

        for i in 0..12 {
            self.prev_action[i] = action[i].clamp(-1.0, 1.0);
        }
        info.reward_terms = terms;
        info.posture = posture;
        info.command = command;
        info.command_clamped = self.clamped[k];
        info.joint_targets = targets;
        info.joint_torque = self.state.joint_torque;
        info.foot_contact = self.state.foot_contact;
        info.trunk_contact = trunk_contact;
        Ok(StepResult {
            reward,
            terminated: trunk_contact
                || tilt > c.max_tilt
                || !self.state.base_pos.iter().all(|v| v.is_finite()),
            truncated: self.t >= self.schedule.len(),
        })
    }

    /// Writes the observation (see [`observation_layout`]) into `out`.
    pub fn write_observation(&self, out: &mut [f32]) {
        assert_eq!(out.len(), OBS_DIM, "observation buffer");
        let command = self.projected[self.command_index()];
        let rot = base_rotation(&self.state);
        let gravity = rot.inverse() * Vector3::new(0.0, 0.0, -1.0);
        let w = Vector3::from(self.state.base_angvel);
        let w_body = rot.inverse() * w;
        let (_, _, yaw) = roll_pitch_yaw(&rot.to_rotation_matrix());
        let stand = standing_pose();
        let mut o = 0;
        let mut put = |v: f64| {
            out[o] = v as f32;
            o += 1;
        };
        command.iter().for_each(|&v| put(v));
        gravity.iter().for_each(|&v| put(v));
        put(wrap_angle(yaw - command[2]));
        w_body.iter().for_each(|&v| put(v));
        put(self.state.base_pos[2]);
        for i in 0..12 {
            put(self.state.joint_pos[i] - stand[i]);
        }
        self.state.joint_vel.iter().for_each(|&v| put(v));
        self.prev_action.iter().for_each(|&v| put(v));
    }

    /// Measured state of the robot after the last step or reset.
    pub fn state(&self) -> &RobotState {
        &self.state
    }

    /// Posture of the foot centres in the world, for slip metrics and tests.
    pub fn feet(&self) -> [Vector3<f64>; 4] {
        self.feet
    }

    /// Leg order used by foot arrays.
    pub fn legs() -> [Leg; 4] {
        Leg::ALL
    }
}

/// Names and lengths of the observation's fields, in order.
pub fn observation_layout() -> [(&'static str, usize); 8] {
    [
        ("command", 4),
        ("gravity_body", 3),
        ("yaw_error", 1),
        ("angular_velocity_body", 3),
        ("height", 1),
        ("joint_pos_rel", 12),
        ("joint_vel", 12),
        ("prev_action", 12),
    ]
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A default task env with `residual: true` (a zero action is the IK controller).
    fn residual_env() -> Env {
        Env::new(
            &Model::a1(),
            TaskConfig {
                residual: true,
                ..TaskConfig::default()
            },
        )
        .unwrap()
    }

    #[test]
    fn observation_layout_adds_up_to_obs_dim() {
        assert_eq!(observation_layout().iter().map(|f| f.1).sum::<usize>(), OBS_DIM);
    }

    #[test]
    fn wrap_angle_stays_in_range() {
        for k in -20..20 {
            let a = k as f64 * 0.7;
            let w = wrap_angle(a);
            assert!(w > -std::f64::consts::PI - 1e-12 && w <= std::f64::consts::PI + 1e-12);
            assert!(
                ((a - w) / (2.0 * std::f64::consts::PI)).fract().abs() < 1e-9
                    || ((a - w) / (2.0 * std::f64::consts::PI)).fract().abs() > 1.0 - 1e-9
            );
        }
    }

    #[test]
    fn random_schedules_are_feasible_and_deterministic() {
        let kin = Kinematics::a1();
        let a = random_schedule(&kin, &mut ChaCha8Rng::seed_from_u64(3), 500, 0.02);
        let b = random_schedule(&kin, &mut ChaCha8Rng::seed_from_u64(3), 500, 0.02);
        assert_eq!(a, b);
        assert_eq!(a.len(), 500);
        assert_eq!(a[0], kin.nominal_posture().to_array());
        assert!(a.iter().any(|r| *r != a[0]), "the schedule moves");
    }

    #[test]
    fn reward_is_the_weighted_sum_of_its_terms() {
        let mut env = residual_env();
        let mut info = StepInfo::default();
        let c = *env.config();
        for _ in 0..20 {
            let r = env.step(&[0.1; 12], &mut info).unwrap();
            let w = [
                c.w_orientation,
                c.w_height,
                c.w_action_rate,
                c.w_torque,
                c.w_joint_limit,
            ];
            let sum: f64 = info.reward_terms.iter().zip(w).map(|(t, w)| t * w).sum();
            assert!((r.reward - sum).abs() < 1e-12);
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
    fn bad_schedules_and_actions_are_errors() {
        let mut env = Env::new(&Model::a1(), TaskConfig::default()).unwrap();
        assert!(env.reset(None, Some(vec![])).is_err());
        assert!(env.reset(None, Some(vec![[0.0, f64::NAN, 0.0, 0.28]])).is_err());
        env.reset(None, Some(vec![[5.0, 0.0, 0.0, 0.28]; 3])).unwrap();
        let mut info = StepInfo::default();
        env.step(&[0.0; 12], &mut info).unwrap();
        assert!(info.command_clamped);
        assert!(info.command[0] < 1.0);
        let mut a = [0.0; 12];
        a[3] = f64::NAN;
        assert!(env.step(&a, &mut info).is_err());
    }
}
