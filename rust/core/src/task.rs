//! The posture-tracking task: commands, observation, named reward terms, episode end.
//!
//! One [`Env`] owns one [`Robot`]. Every control step it tracks one posture command (from a
//! fixed schedule, the random generator, or a live command set at any step), projected onto
//! the feasible set; turns the action into joint targets (absolute around the standing pose,
//! or a residual on top of the analytic IK); steps the physics; and writes the observation
//! ([`OBSERVATION`]), the reward ([`REWARD`]) and the info record ([`INFO`]).

use crate::error::{check_finite, Error, Result};
use crate::kinematics::{roll_pitch_yaw, Kinematics, Leg, Posture, PostureAxis};
use crate::model::Model;
use crate::randomize::{unit_noise, EpisodeParams, RandomizeConfig};
use crate::render::RenderConfig;
use crate::sim::{standing_pose, Actuators, Robot, RobotState, SimConfig};
use crate::spec::{
    float, float_above, int, obs_dim, range, Group, InfoField, Kind, ObsSegment, Range, Read, RewardTerm,
    Settings,
};
use nalgebra::{Quaternion, Rotation3, UnitQuaternion, Vector3};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};
use std::collections::VecDeque;

/// Length of the joint action: one per joint.
pub const ACT_DIM: usize = 12;

/// Length of the longest action vector: the posture head's four posture corrections and
/// twelve joint residuals.
pub const MAX_ACT_DIM: usize = 16;

/// Where an episode's commands come from when `reset` is given no schedule.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
pub enum CommandMode {
    /// Drawn per episode by [`RandomCommands`].
    #[default]
    Random,
    /// The nominal posture until [`Env::set_command`] sets another.
    Live,
}

crate::choice_setting!(CommandMode {
    CommandMode::Random => "random",
    CommandMode::Live => "live",
});

/// What happens between the command given (or drawn) and the command tracked.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
pub enum FilterMode {
    /// The projected command is tracked as it is, jumps included.
    None,
    /// Each axis follows the projected command within its rate and acceleration limits.
    #[default]
    Limit,
}

crate::choice_setting!(FilterMode {
    FilterMode::None => "none",
    FilterMode::Limit => "limit",
});

/// What the action vector holds.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
pub enum ActionHead {
    /// Twelve joint actions.
    #[default]
    Joint,
    /// Four posture corrections (roll, pitch, yaw, height) added to the command before the IK,
    /// then twelve joint residuals; residual mode only.
    Posture,
}

crate::choice_setting!(ActionHead {
    ActionHead::Joint => "joint",
    ActionHead::Posture => "posture",
});

/// Where the random command generator starts an episode.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
pub enum StartMode {
    /// At the nominal posture.
    #[default]
    Nominal,
    /// At a posture drawn from the feasible set, as the generator draws its targets.
    Random,
}

crate::choice_setting!(StartMode {
    StartMode::Nominal => "nominal",
    StartMode::Random => "random",
});

crate::settings! {
    /// Weights and kernel widths of the reward terms ([`REWARD`]).
    pub struct RewardConfig [Group::Reward] {
        nested {}
        /// Weight of the orientation term.
        w_orientation: f64 = 1.0, float(-10_000.0, 10_000.0), "";
        /// Weight of the height term.
        w_height: f64 = 1.0, float(-10_000.0, 10_000.0), "";
        /// Weight of the action-rate term.
        w_action_rate: f64 = 0.01, float(-10_000.0, 10_000.0), "";
        /// Weight of the torque term.
        w_torque: f64 = 1e-4, float(-10_000.0, 10_000.0), "";
        /// Weight of the joint-limit term.
        w_joint_limit: f64 = 0.1, float(-10_000.0, 10_000.0), "";
        /// Weight of the foot-slip term.
        w_foot_slip: f64 = 0.0, float(-10_000.0, 10_000.0), "1/m";
        /// Weight of the wide yaw term.
        w_yaw: f64 = 0.0, float(-10_000.0, 10_000.0), "";
        /// Weight of the fall term.
        w_fall: f64 = 0.0, float(-10_000.0, 10_000.0), "";
        /// Weight of the linear orientation term.
        w_orientation_abs: f64 = 0.0, float(-10_000.0, 10_000.0), "1/rad";
        /// Weight of the linear height term.
        w_height_abs: f64 = 0.0, float(-10_000.0, 10_000.0), "1/m";
        /// Width σ of the orientation kernel.
        orientation_sigma: f64 = 0.1, float(1e-3, 10.0), "rad";
        /// Width σ of the height kernel.
        height_sigma: f64 = 0.02, float(1e-4, 1.0), "m";
        /// Width σ of the wide yaw kernel.
        yaw_sigma: f64 = 0.3, float(1e-3, 10.0), "rad";
        /// Distance to a joint limit below which the joint-limit term starts.
        joint_limit_margin: f64 = 0.1, float(1e-3, 1.0), "rad";
    }
}

crate::settings! {
    /// Settings of the task; every field is an env keyword argument of the same name.
    pub struct TaskConfig [Group::Task] {
        nested {
            /// Physics settings.
            sim: SimConfig,
            /// Reward weights.
            reward: RewardConfig,
            /// Frame size and camera (used by the bindings, not by the task).
            render: RenderConfig,
            /// Per-episode randomisation, latency, observation noise and pushes.
            randomize: RandomizeConfig,
        }
        /// Control steps after which an episode without a fixed schedule truncates (0: never).
        max_episode_steps: usize = 500, int(0, 100_000_000), "steps";
        /// Add the action to the IK controller's targets instead of to the standing pose.
        residual: bool = false, Kind::Bool, "";
        /// Residual: joint target per unit of action, rad. Absolute: the fraction of each joint's range, from the standing pose to either limit, that an action of ±1 reaches.
        action_scale: f64 = 1.0, float(0.0, 10.0), "", note "1.0; 0.1 with residual=True";
        /// What the action holds: twelve joint actions, or four posture corrections then twelve joint residuals (residual mode only).
        action_head: ActionHead = ActionHead::Joint, Kind::Choice(ActionHead::NAMES), "";
        /// Roll correction of a posture-head action of 1.
        posture_scale_roll: f64 = 0.1, float(0.0, 1.0), "rad";
        /// Pitch correction of a posture-head action of 1.
        posture_scale_pitch: f64 = 0.1, float(0.0, 1.0), "rad";
        /// Yaw correction of a posture-head action of 1.
        posture_scale_yaw: f64 = 0.3, float(0.0, 1.0), "rad";
        /// Height correction of a posture-head action of 1.
        posture_scale_height: f64 = 0.03, float(0.0, 0.2), "m";
        /// Action filter: each step applies α·(previous applied action) + (1 - α)·action (0: no filter).
        action_filter: f64 = 0.0, float(0.0, 0.99), "";
        /// Posture head as an integrator: each step adds this × action to the applied posture correction, held within ±1 (0: the correction is the filtered action).
        posture_integral: f64 = 0.0, float(0.0, 1.0), "";
        /// Where commands come from without a fixed schedule: the random generator or live.
        commands: CommandMode = CommandMode::Random, Kind::Choice(CommandMode::NAMES), "";
        /// Where the random generator starts an episode: the nominal posture or a feasible posture drawn at random.
        command_start: StartMode = StartMode::Nominal, Kind::Choice(StartMode::NAMES), "";
        /// How long the random generator holds each target, drawn per target.
        command_hold: Range = Range { lo: 1.0, hi: 3.0 }, range(0.02, 1000.0), "s";
        /// Terminate when the trunk tilts more than this from upright.
        max_tilt: f64 = 0.8, float_above(0.0, std::f64::consts::PI), "rad";
        /// Terminate when the trunk origin is lower than this above the ground.
        min_base_height: f64 = 0.05, float(-1.0, 0.3), "m";
        /// Terminate when the trunk moves faster than this (a runaway simulation).
        max_base_speed: f64 = 20.0, float_above(0.0, 1000.0), "m/s";
        /// Uniform noise added to the starting joint angles, ±.
        reset_noise_scale: f64 = 0.0, float(0.0, 0.5), "rad";
        /// Feasible commands keep the robot's centre of mass this far inside the feet's support polygon.
        stability_margin: f64 = crate::kinematics::DEFAULT_STABILITY_MARGIN, float(0.0, 0.2), "m";
        /// Feasible commands keep the trunk box and the knees this high above the ground.
        ground_clearance: f64 = 0.03, float(0.0, 0.2), "m";
        /// Command filter: per-axis rate and acceleration limits, or none (raw steps).
        command_filter: FilterMode = FilterMode::Limit, Kind::Choice(FilterMode::NAMES), "";
        /// Largest roll rate of the filtered command.
        command_rate_roll: f64 = 2.0, float_above(0.0, 100.0), "rad/s";
        /// Largest pitch rate of the filtered command.
        command_rate_pitch: f64 = 0.75, float_above(0.0, 100.0), "rad/s";
        /// Largest yaw rate of the filtered command.
        command_rate_yaw: f64 = 0.25, float_above(0.0, 100.0), "rad/s";
        /// Largest height rate of the filtered command.
        command_rate_height: f64 = 0.1, float_above(0.0, 100.0), "m/s";
        /// Largest roll acceleration of the filtered command.
        command_accel_roll: f64 = 10.0, float_above(0.0, 10000.0), "rad/s²";
        /// Largest pitch acceleration of the filtered command.
        command_accel_pitch: f64 = 3.0, float_above(0.0, 10000.0), "rad/s²";
        /// Largest yaw acceleration of the filtered command.
        command_accel_yaw: f64 = 2.0, float_above(0.0, 10000.0), "rad/s²";
        /// Largest height acceleration of the filtered command.
        command_accel_height: f64 = 0.3, float_above(0.0, 10000.0), "m/s²";
    }
}

/// Every env setting: physics, reward, render and task, in declaration order.
pub fn all_settings() -> Vec<&'static crate::spec::Setting> {
    TaskConfig::settings()
}

impl TaskConfig {
    /// Builds a config from `(name, value)` pairs over the defaults, then fills in the
    /// defaults that depend on other settings (`action_scale`: 0.1 with `residual`).
    ///
    /// A `randomize` preset is applied first, so that settings given beside it override it.
    pub fn from_pairs(pairs: &[(String, crate::spec::Value)]) -> Result<Self> {
        let mut c = TaskConfig::default();
        if let Some((_, v)) = pairs.iter().rev().find(|(n, _)| n == "randomize") {
            c.set("randomize", v)?;
            let preset: Vec<(String, crate::spec::Value)> = c
                .randomize
                .randomize
                .settings()
                .iter()
                .map(|(n, v)| (n.to_string(), v.value()))
                .collect();
            crate::spec::apply(&mut c, &preset)?;
        }
        crate::spec::apply(&mut c, pairs)?;
        if c.residual && !pairs.iter().any(|(n, _)| n == "action_scale") {
            c.action_scale = 0.1;
        }
        c.validate()?;
        Ok(c)
    }

    /// Checks every setting against its declared range and the ones that depend on each other.
    pub fn validate(&self) -> Result<()> {
        for s in TaskConfig::settings() {
            let v = self.get(s.name).expect("declared");
            let mut probe = *self;
            probe.set(s.name, &v)?;
        }
        crate::sim::check_joint_friction(self.sim.joint_model, self.randomize.joint_friction.hi)?;
        if self.posture_integral > 0.0 && self.action_head != ActionHead::Posture {
            return Err(Error::OutOfRange {
                name: "posture_integral".into(),
                expected: "0 unless action_head='posture' (it integrates the posture head's actions)".into(),
                got: format!(
                    "{} with action_head='joint'",
                    crate::spec::short(self.posture_integral)
                ),
            });
        }
        if self.action_head == ActionHead::Posture && !self.residual {
            return Err(Error::OutOfRange {
                name: "action_head".into(),
                expected: "'joint' with residual=False ('posture' corrects the IK controller's command)"
                    .into(),
                got: "'posture' with residual=False".into(),
            });
        }
        self.sim.validate()
    }

    /// Length of the action vector: 12, or 16 with the posture head.
    pub fn action_dim(&self) -> usize {
        match self.action_head {
            ActionHead::Joint => ACT_DIM,
            ActionHead::Posture => MAX_ACT_DIM,
        }
    }

    /// Posture correction per unit of posture-head action, (roll, pitch, yaw, height).
    pub fn posture_scale(&self) -> [f64; 4] {
        [
            self.posture_scale_roll,
            self.posture_scale_pitch,
            self.posture_scale_yaw,
            self.posture_scale_height,
        ]
    }

    /// Rate limits of the command filter, (roll, pitch, yaw, height).
    pub fn command_rates(&self) -> [f64; 4] {
        [
            self.command_rate_roll,
            self.command_rate_pitch,
            self.command_rate_yaw,
            self.command_rate_height,
        ]
    }

    /// Acceleration limits of the command filter, (roll, pitch, yaw, height).
    pub fn command_accels(&self) -> [f64; 4] {
        [
            self.command_accel_roll,
            self.command_accel_pitch,
            self.command_accel_yaw,
            self.command_accel_height,
        ]
    }
}

/// Everything a step reports besides observation and reward (see [`INFO`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StepInfo {
    /// Unweighted reward terms in [`REWARD`] order; reward = Σ weight · term.
    pub reward_terms: [f64; REWARD.len()],
    /// Measured (roll, pitch, yaw, height), rad and m.
    pub posture: [f64; 4],
    /// The command tracked this step: the goal after the command filter, projected.
    pub command: [f64; 4],
    /// The command as given or drawn, before projection.
    pub command_raw: [f64; 4],
    /// The command as given or drawn, projected onto the feasible set (the filter's goal).
    pub command_goal: [f64; 4],
    /// The command was infeasible and was clamped.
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
    /// The robot was pushed at the start of this step.
    pub pushed: bool,
    /// The push's velocity kick, m/s (zero without a push).
    pub push_velocity: [f64; 3],
    /// The observation after this step without noise or encoder bias.
    pub observation_clean: [f64; OBS_DIM],
}

impl Default for StepInfo {
    fn default() -> Self {
        StepInfo {
            reward_terms: [0.0; REWARD.len()],
            posture: [0.0; 4],
            command: [0.0; 4],
            command_raw: [0.0; 4],
            command_goal: [0.0; 4],
            command_clamped: false,
            joint_targets: [0.0; 12],
            joint_torque: [0.0; 12],
            foot_contact: [false; 4],
            foot_slip: [0.0; 4],
            trunk_contact: false,
            pushed: false,
            push_velocity: [0.0; 3],
            observation_clean: [0.0; OBS_DIM],
        }
    }
}

/// The info record, one key each: the bindings build the info dicts from this list.
pub const INFO: &[InfoField<StepInfo>] = &[
    InfoField {
        name: "posture",
        size: 4,
        unit: "rad, m",
        doc: "measured (roll, pitch, yaw, height)",
        read: Read::Float(|i| &i.posture),
    },
    InfoField {
        name: "command",
        size: 4,
        unit: "rad, m",
        doc: "the command tracked this step: the goal after the command filter, projected",
        read: Read::Float(|i| &i.command),
    },
    InfoField {
        name: "command_goal",
        size: 4,
        unit: "rad, m",
        doc: "the command as given or drawn, projected onto the feasible set (the filter's goal)",
        read: Read::Float(|i| &i.command_goal),
    },
    InfoField {
        name: "command_raw",
        size: 4,
        unit: "rad, m",
        doc: "the command as given or drawn, before projection",
        read: Read::Float(|i| &i.command_raw),
    },
    InfoField {
        name: "command_clamped",
        size: 1,
        unit: "",
        doc: "the command was infeasible and was projected",
        read: Read::Bool(|i| std::slice::from_ref(&i.command_clamped)),
    },
    InfoField {
        name: "joint_targets",
        size: 12,
        unit: "rad",
        doc: "joint targets sent to the PD controllers",
        read: Read::Float(|i| &i.joint_targets),
    },
    InfoField {
        name: "joint_torque",
        size: 12,
        unit: "N·m",
        doc: "PD torques, clipped to the effort limits",
        read: Read::Float(|i| &i.joint_torque),
    },
    InfoField {
        name: "foot_contact",
        size: 4,
        unit: "",
        doc: "each foot (FR, FL, RR, RL) touches the ground",
        read: Read::Bool(|i| &i.foot_contact),
    },
    InfoField {
        name: "foot_slip",
        size: 4,
        unit: "m",
        doc: "horizontal travel of each foot this step while in contact",
        read: Read::Float(|i| &i.foot_slip),
    },
    InfoField {
        name: "trunk_contact",
        size: 1,
        unit: "",
        doc: "the trunk touched the ground",
        read: Read::Bool(|i| std::slice::from_ref(&i.trunk_contact)),
    },
    InfoField {
        name: "pushed",
        size: 1,
        unit: "",
        doc: "the robot was pushed at the start of this step",
        read: Read::Bool(|i| std::slice::from_ref(&i.pushed)),
    },
    InfoField {
        name: "push_velocity",
        size: 3,
        unit: "m/s",
        doc: "the push's velocity kick (zero without a push)",
        read: Read::Float(|i| &i.push_velocity),
    },
    InfoField {
        name: "observation_clean",
        size: OBS_DIM,
        unit: "",
        doc: "the observation without noise or encoder bias (for a privileged critic)",
        read: Read::Float(|i| &i.observation_clean),
    },
];

/// What the reward terms are computed from.
#[derive(Debug, Clone, Copy)]
pub struct RewardInputs {
    /// Tracking error (roll, pitch, yaw wrapped; height), rad and m.
    pub error: [f64; 4],
    /// This step's applied action (clipped to [-1, 1], filtered), zero-padded.
    pub action: [f64; MAX_ACT_DIM],
    /// The previous step's applied action.
    pub prev_action: [f64; MAX_ACT_DIM],
    /// Joint angles after the step, rad.
    pub joint_pos: [f64; 12],
    /// PD torques of the step, N·m.
    pub joint_torque: [f64; 12],
    /// Joint limits, rad.
    pub lower: [f64; 12],
    pub upper: [f64; 12],
    /// Horizontal foot travel in contact this step, m.
    pub foot_slip: [f64; 4],
    /// The step terminated the episode.
    pub terminated: bool,
    /// Kernel widths.
    pub config: RewardConfig,
}

/// The reward terms, each reported unweighted as `info["reward_<name>"]`.
pub const REWARD: &[RewardTerm<RewardInputs>] = &[
    RewardTerm {
        name: "orientation",
        weight: "w_orientation",
        doc: "exp(-|e_rpy|² / orientation_sigma²), e_rpy the wrapped roll, pitch, yaw errors",
        compute: |r| {
            let e = &r.error;
            let s = r.config.orientation_sigma;
            (-(e[0] * e[0] + e[1] * e[1] + e[2] * e[2]) / (s * s)).exp()
        },
    },
    RewardTerm {
        name: "height",
        weight: "w_height",
        doc: "exp(-e_h² / height_sigma²), e_h the height error",
        compute: |r| (-(r.error[3] * r.error[3]) / (r.config.height_sigma * r.config.height_sigma)).exp(),
    },
    RewardTerm {
        name: "action_rate",
        weight: "w_action_rate",
        doc: "-|a_t - a_(t-1)|², the applied actions (clipped to [-1, 1], after the action filter)",
        compute: |r| {
            -(0..MAX_ACT_DIM)
                .map(|i| (r.action[i] - r.prev_action[i]).powi(2))
                .sum::<f64>()
        },
    },
    RewardTerm {
        name: "torque",
        weight: "w_torque",
        doc: "-|τ|², PD torques in (N·m)²",
        compute: |r| -r.joint_torque.iter().map(|t| t * t).sum::<f64>(),
    },
    RewardTerm {
        name: "joint_limit",
        weight: "w_joint_limit",
        doc: "-Σ max(0, 1 - d / joint_limit_margin), d each joint's distance to its nearer limit",
        compute: |r| {
            -(0..12)
                .map(|i| {
                    let q = r.joint_pos[i];
                    let d = (q - r.lower[i]).min(r.upper[i] - q);
                    (1.0 - d / r.config.joint_limit_margin).max(0.0)
                })
                .sum::<f64>()
        },
    },
    RewardTerm {
        name: "foot_slip",
        weight: "w_foot_slip",
        doc: "-Σ horizontal travel of the feet in contact this step, m",
        compute: |r| -r.foot_slip.iter().sum::<f64>(),
    },
    RewardTerm {
        name: "yaw",
        weight: "w_yaw",
        doc: "exp(-e_yaw² / yaw_sigma²), a wide kernel on the wrapped yaw error",
        compute: |r| (-(r.error[2] * r.error[2]) / (r.config.yaw_sigma * r.config.yaw_sigma)).exp(),
    },
    RewardTerm {
        name: "orientation_abs",
        weight: "w_orientation_abs",
        doc: "-(|e_roll| + |e_pitch| + |e_yaw|), rad: a gradient however small the error",
        compute: |r| -(r.error[0].abs() + r.error[1].abs() + r.error[2].abs()),
    },
    RewardTerm {
        name: "height_abs",
        weight: "w_height_abs",
        doc: "-|e_h|, m",
        compute: |r| -r.error[3].abs(),
    },
    RewardTerm {
        name: "fall",
        weight: "w_fall",
        doc: "-1 on the step that terminates the episode, else 0",
        compute: |r| -f64::from(u8::from(r.terminated)),
    },
];

/// The observation, segment by segment; [`Env::write_observation`] writes them in order.
pub const OBSERVATION: &[ObsSegment<Env>] = &[
    ObsSegment {
        name: "command",
        size: 4,
        unit: "rad, m",
        doc: "command (roll, pitch, yaw, height) after projection",
        noise: "",
        write: |e, out| out.copy_from_slice(&e.current.projected.map(|v| v as f32)),
    },
    ObsSegment {
        name: "gravity_body",
        size: 3,
        unit: "unit vector",
        doc: "gravity direction in the trunk frame",
        noise: "noise_gravity",
        write: |e, out| {
            let g = base_rotation(&e.state).inverse() * Vector3::new(0.0, 0.0, -1.0);
            put(out, g.as_slice());
        },
    },
    ObsSegment {
        name: "yaw_error",
        size: 1,
        unit: "rad",
        doc: "yaw error (measured yaw - commanded), wrapped",
        noise: "noise_yaw_error",
        write: |e, out| {
            let (_, _, yaw) = roll_pitch_yaw(&base_rotation(&e.state).to_rotation_matrix());
            out[0] = wrap_angle(yaw - e.current.projected[2]) as f32;
        },
    },
    ObsSegment {
        name: "angular_velocity_body",
        size: 3,
        unit: "rad/s",
        doc: "trunk angular velocity, trunk frame",
        noise: "noise_angular_velocity",
        write: |e, out| {
            let w = base_rotation(&e.state).inverse() * Vector3::from(e.state.base_angvel);
            put(out, w.as_slice());
        },
    },
    ObsSegment {
        name: "height",
        size: 1,
        unit: "m",
        doc: "trunk height above the ground",
        noise: "noise_height",
        write: |e, out| out[0] = e.state.base_pos[2] as f32,
    },
    ObsSegment {
        name: "joint_pos_rel",
        size: 12,
        unit: "rad",
        doc: "joint angles minus the standing pose",
        noise: "noise_joint_pos",
        write: |e, out| {
            let stand = standing_pose();
            for i in 0..12 {
                out[i] = (e.state.joint_pos[i] - stand[i]) as f32;
            }
        },
    },
    ObsSegment {
        name: "joint_vel",
        size: 12,
        unit: "rad/s",
        doc: "joint velocities",
        noise: "noise_joint_vel",
        write: |e, out| put(out, &e.state.joint_vel),
    },
    ObsSegment {
        name: "prev_action",
        size: 12,
        unit: "",
        doc: "previous applied joint action (clipped to [-1, 1], after the action filter)",
        noise: "",
        write: |e, out| put(out, e.joint_part(&e.prev_action)),
    },
    ObsSegment {
        name: "command_rate",
        size: 4,
        unit: "rad/s, m/s",
        doc: "rate of the tracked command (the command filter's; zero without the filter)",
        noise: "",
        write: |e, out| match e.config.command_filter {
            FilterMode::Limit => put(out, &e.filter.v),
            FilterMode::None => out.fill(0.0),
        },
    },
    ObsSegment {
        name: "prev_posture_action",
        size: 4,
        unit: "",
        doc: "previous applied posture correction of the posture head (zero without it)",
        noise: "",
        write: |e, out| match e.config.action_head {
            ActionHead::Posture => put(out, &e.prev_action[..4]),
            ActionHead::Joint => out.fill(0.0),
        },
    },
];

/// Length of the observation vector.
pub const OBS_DIM: usize = obs_dim(OBSERVATION);

/// Offset of the observation segment `name`.
fn obs_offset(name: &str) -> usize {
    let mut o = 0;
    for seg in OBSERVATION {
        if seg.name == name {
            return o;
        }
        o += seg.size;
    }
    panic!("no observation segment {name}")
}

fn put(out: &mut [f32], values: &[f64]) {
    for (o, v) in out.iter_mut().zip(values) {
        *o = *v as f32;
    }
}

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

/// The random command generator: holds of 1–3 s joined by steps, sweeps and fast drags.
///
/// An episode opens with a 0.5–1.5 s hold at the nominal posture. Half of the targets move
/// one axis (one slider of the report's demo), the other half move all four at once; every
/// target is feasible. Sweeps follow a cosine ramp over 0.5–2 s, fast drags over 0.15–0.4 s.
/// Commands are produced a segment at a time, so an episode of any length costs the same
/// memory.
#[derive(Clone, Serialize, Deserialize)]
pub struct RandomCommands {
    rng: ChaCha8Rng,
    dt: f64,
    /// Hold of each target, s.
    hold: Range,
    current: [f64; 4],
    queue: VecDeque<[f64; 4]>,
}

impl RandomCommands {
    /// A generator for control step `dt`, starting at the nominal posture, holding each
    /// target 1–3 s.
    pub fn new(kin: &Kinematics, rng: ChaCha8Rng, dt: f64) -> Self {
        Self::with_options(kin, rng, dt, StartMode::Nominal, Range { lo: 1.0, hi: 3.0 })
    }

    /// A generator for control step `dt` that starts as `start` says and holds each target
    /// for a duration drawn from `hold` seconds.
    pub fn with_options(
        kin: &Kinematics,
        mut rng: ChaCha8Rng,
        dt: f64,
        start: StartMode,
        hold: Range,
    ) -> Self {
        let current = match start {
            StartMode::Nominal => kin.nominal_posture().to_array(),
            StartMode::Random => sample_target(kin, &mut rng).to_array(),
        };
        let mut g = Self {
            rng,
            dt,
            hold,
            current,
            queue: VecDeque::new(),
        };
        let hold = g.draw_steps(0.5..1.5);
        g.queue.extend(std::iter::repeat_n(g.current, hold));
        g
    }

    /// Draws a duration in `range` seconds, in control steps (at least one).
    fn draw_steps(&mut self, range: std::ops::Range<f64>) -> usize {
        let seconds = self.rng.random_range(range);
        ((seconds / self.dt).round() as usize).max(1)
    }

    /// The next control step's command.
    pub fn next(&mut self, kin: &Kinematics) -> [f64; 4] {
        if self.queue.is_empty() {
            self.push_segment(kin);
        }
        self.queue.pop_front().expect("a segment has at least one step")
    }

    fn push_segment(&mut self, kin: &Kinematics) {
        let target = sample_target(kin, &mut self.rng).to_array();
        let kind: f64 = self.rng.random();
        let ramp = if kind < 0.35 {
            0
        } else if kind < 0.85 {
            self.draw_steps(0.5..2.0)
        } else {
            self.draw_steps(0.15..0.4)
        };
        let a = self.current;
        for k in 1..=ramp {
            let s = 0.5 - 0.5 * (std::f64::consts::PI * k as f64 / ramp as f64).cos();
            self.queue
                .push_back(std::array::from_fn(|i| a[i] + s * (target[i] - a[i])));
        }
        let hold = if self.hold.is_fixed() {
            ((self.hold.lo / self.dt).round() as usize).max(1)
        } else {
            self.draw_steps(self.hold.lo..self.hold.hi)
        };
        self.queue.extend(std::iter::repeat_n(target, hold));
        self.current = target;
    }
}

/// The first `steps` commands of a [`RandomCommands`] generator.
pub fn random_schedule(kin: &Kinematics, rng: ChaCha8Rng, steps: usize, dt: f64) -> Vec<[f64; 4]> {
    let mut g = RandomCommands::new(kin, rng, dt);
    (0..steps).map(|_| g.next(kin)).collect()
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

/// Where this episode's commands come from.
#[derive(Clone, Serialize, Deserialize)]
enum Source {
    /// One row per control step; the episode truncates after the last.
    Schedule(Vec<[f64; 4]>),
    Random(Box<RandomCommands>),
    /// Held until changed.
    Live([f64; 4]),
}

/// The command of the current step, projected, with its IK solution.
#[derive(Debug, Clone, Copy, Serialize, Deserialize)]
struct Command {
    raw: [f64; 4],
    projected: [f64; 4],
    clamped: bool,
    ik: [f64; 12],
}

impl Command {
    fn new(kin: &Kinematics, raw: [f64; 4]) -> Self {
        let (p, clamped) = kin.project(&Posture::from_array(raw));
        Self {
            raw,
            projected: p.to_array(),
            clamped,
            ik: kin.posture_ik(&p).0,
        }
    }
}

/// The command filter's state: per axis (roll, pitch, yaw, height) a position and a rate.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct CommandFilter {
    /// The filtered command.
    pub x: [f64; 4],
    /// Its rate, per second.
    pub v: [f64; 4],
}

impl CommandFilter {
    /// At rest at `x`.
    pub fn at(x: [f64; 4]) -> Self {
        CommandFilter { x, v: [0.0; 4] }
    }

    /// One control step of `dt` towards `goal`: per axis the fastest approach whose rate
    /// stays within `rate` and whose acceleration within `accel`, braking in time to stop at
    /// the goal (a time-optimal second-order limiter). Returns the new filtered command.
    pub fn advance(&mut self, goal: &[f64; 4], rate: &[f64; 4], accel: &[f64; 4], dt: f64) -> [f64; 4] {
        for k in 0..4 {
            let (x, v) = (self.x[k], self.v[k]);
            let e = goal[k] - x;
            let dv_max = accel[k] * dt;
            if e == 0.0 && v == 0.0 {
                continue;
            }
            // Arrive when the last stretch and the stop after it are both within the limits.
            let last = e / dt;
            if last.abs() <= dv_max && (last - v).abs() <= dv_max {
                self.x[k] = goal[k];
                self.v[k] = 0.0;
                continue;
            }
            let speed = rate[k].min((2.0 * accel[k] * e.abs()).sqrt()).min(e.abs() / dt);
            let v_des = speed.copysign(e);
            let v_new = v + (v_des - v).clamp(-dv_max, dv_max);
            self.v[k] = v_new;
            self.x[k] = x + v_new * dt;
        }
        self.x
    }
}

/// Stream of an episode's seed that its randomisation is drawn from (commands use stream 0).
const RANDOMIZE_STREAM: u64 = 1;
/// Stream of the observation noise.
const NOISE_STREAM: u64 = 2;
/// Stream of the pushes.
const PUSH_STREAM: u64 = 3;

/// One posture-tracking environment.
///
/// Cloning and serialising copy the whole state, world and task: the copy steps on bit for
/// bit as the original does ([`crate::snapshot`]). A field's type must be `Clone`, `Serialize`
/// and `Deserialize`; an array longer than 32 needs `#[serde(with = "serde_arrays")]`.
#[derive(Clone, Serialize, Deserialize)]
pub struct Env {
    model: Model,
    /// The kinematics of this episode's robot (the stability check uses its masses).
    kin: Kinematics,
    /// The kinematics of the nominal robot.
    nominal_kin: Kinematics,
    config: TaskConfig,
    weights: [f64; REWARD.len()],
    robot: Robot,
    rng: ChaCha8Rng,
    source: Source,
    /// The command given or drawn, projected (`raw` as given); its `ik` is unused.
    goal: Command,
    /// The command tracked by the next step (the goal after the filter).
    current: Command,
    filter: CommandFilter,
    /// This episode's randomised values.
    params: EpisodeParams,
    /// Noise (and encoder bias) added to the observation of the current step.
    #[serde(with = "serde_arrays")]
    obs_noise: [f32; OBS_DIM],
    /// This episode's encoder bias in observation slots (zero outside the joint angles).
    #[serde(with = "serde_arrays")]
    obs_bias: [f64; OBS_DIM],
    /// Noise scale of each observation slot.
    #[serde(with = "serde_arrays")]
    noise_scale: [f64; OBS_DIM],
    noise_rng: ChaCha8Rng,
    push_rng: ChaCha8Rng,
    /// Control step at which the next push comes.
    next_push: Option<usize>,
    t: usize,
    /// The action applied last step (clipped, after the action filter), zero-padded to
    /// [`MAX_ACT_DIM`]; at reset, the action that holds the starting pose.
    prev_action: [f64; MAX_ACT_DIM],
    state: RobotState,
    feet: [Vector3<f64>; 4],
    lower: [f64; 12],
    upper: [f64; 12],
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
        let stand = standing_pose();
        let robot = Robot::new(
            model,
            &config.sim,
            [0.0, 0.0, 0.32],
            UnitQuaternion::identity(),
            &stand,
        )?;
        let nominal = kin.nominal_posture().to_array();
        let mut noise_scale = [0.0; OBS_DIM];
        let mut o = 0;
        for seg in OBSERVATION {
            if !seg.noise.is_empty() {
                let scale = match config.get(seg.noise) {
                    Some(crate::spec::Value::Float(x)) => x,
                    other => panic!("noise setting {} is not a float setting: {other:?}", seg.noise),
                };
                noise_scale[o..o + seg.size].fill(scale);
            }
            o += seg.size;
        }
        let mut env = Env {
            model: model.clone(),
            goal: Command::new(&kin, nominal),
            current: Command::new(&kin, nominal),
            filter: CommandFilter::at(nominal),
            params: EpisodeParams::default(),
            obs_noise: [0.0; OBS_DIM],
            obs_bias: [0.0; OBS_DIM],
            noise_scale,
            noise_rng: ChaCha8Rng::seed_from_u64(0),
            push_rng: ChaCha8Rng::seed_from_u64(0),
            next_push: None,
            nominal_kin: kin.clone(),
            kin,
            config,
            weights,
            robot,
            rng: ChaCha8Rng::seed_from_u64(0),
            source: Source::Live(nominal),
            t: 0,
            prev_action: [0.0; MAX_ACT_DIM],
            state: RobotState::default(),
            feet: [Vector3::zeros(); 4],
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
        let (model, sim, actuators) = self.episode_robot(&params);
        // The stability check follows this episode's masses (a payload moves the centre of mass).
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
        let current = Command::new(&kin, next_command(&mut source, &kin, 0));
        let start = Posture::from_array(current.projected);
        let mut q = current.ik;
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
        self.robot = robot;
        self.kin = kin;
        self.rng = rng;
        self.source = source;
        self.goal = current;
        self.filter = CommandFilter::at(current.projected);
        self.current = current;
        let joints = obs_offset("joint_pos_rel");
        self.obs_bias = [0.0; OBS_DIM];
        self.obs_bias[joints..joints + 12].copy_from_slice(&params.encoder_bias);
        self.params = params;
        self.noise_rng = stream(NOISE_STREAM);
        self.push_rng = stream(PUSH_STREAM);
        self.next_push = None;
        self.schedule_push(0);
        self.t = 0;
        self.prev_action = [0.0; MAX_ACT_DIM];
        if !self.config.residual {
            // The action filter starts from the action that holds the starting pose.
            let hold = absolute_action(&current.ik, &self.lower, &self.upper, self.config.action_scale);
            self.prev_action[..ACT_DIM].copy_from_slice(&hold);
        }
        self.robot.write_state(&mut self.state);
        self.feet = self.robot.foot_positions();
        self.draw_observation_noise();
        Ok(())
    }

    /// The model (`None`: the nominal one), physics settings and actuators of an episode
    /// with `params`.
    fn episode_robot(&self, params: &EpisodeParams) -> (Option<Model>, SimConfig, Actuators) {
        let nominal_masses = params.payload_mass == 0.0
            && params.link_mass_scale.iter().all(|&s| s == 1.0)
            && params.torque_limit_scale.iter().all(|&s| s == 1.0);
        let model = (!nominal_masses).then(|| params.apply_to_model(&self.model));
        let mut sim = self.config.sim;
        sim.friction = params.friction;
        let mut actuators = Actuators::nominal(&sim);
        for i in 0..12 {
            actuators.kp[i] = sim.kp * params.gain_scale[i];
            actuators.kd[i] = sim.kd * params.gain_scale[i] + params.joint_damping[i];
        }
        actuators.friction = params.joint_friction;
        actuators.delay_substeps = params.latency_substeps;
        (model, sim, actuators)
    }

    /// Sets the step of the next push, `interval` after `from`, if pushes are on (a nominal
    /// episode of the mixture has none).
    fn schedule_push(&mut self, from: usize) {
        let r = &self.config.randomize;
        if r.push_velocity.hi > 0.0 && !self.params.nominal_episode[0] {
            let seconds = r.push_interval.at(self.push_rng.random());
            let steps = ((seconds / self.config.sim.control_dt).round() as usize).max(1);
            self.next_push = Some(from + steps);
        }
    }

    /// Draws the observation noise of the current step (plus the encoder bias on the joint
    /// angles), so that every read of this step's observation sees the same values. A
    /// nominal episode of the mixture has no noise (and no bias).
    fn draw_observation_noise(&mut self) {
        let dist = self.config.randomize.noise_distribution;
        let exact = self.params.nominal_episode[0];
        for (k, n) in self.obs_noise.iter_mut().enumerate() {
            let scale = if exact { 0.0 } else { self.noise_scale[k] };
            let noise = if scale > 0.0 {
                scale * unit_noise(dist, &mut self.noise_rng)
            } else {
                0.0
            };
            *n = (noise + self.obs_bias[k]) as f32;
        }
    }

    /// This episode's randomised values.
    pub fn episode_params(&self) -> &EpisodeParams {
        &self.params
    }

    /// Tracks `command` (roll, pitch, yaw, height) from the next step on, until changed or
    /// the episode ends; returns it projected onto the feasible set and whether it was
    /// clamped.
    ///
    /// With the command filter on, the tracked command moves towards it from the next step
    /// on, within the filter's limits.
    pub fn set_command(&mut self, command: [f64; 4]) -> Result<([f64; 4], bool)> {
        check_finite("command", &command)?;
        self.source = Source::Live(command);
        self.goal = Command::new(&self.kin, command);
        if self.config.command_filter == FilterMode::None {
            self.current = self.goal;
        }
        Ok((self.goal.projected, self.goal.clamped))
    }

    /// The command the next step tracks, after projection.
    pub fn command(&self) -> [f64; 4] {
        self.current.projected
    }

    /// The analytic IK controller's joint targets for the command of the next step.
    pub fn ik_targets(&self) -> [f64; 12] {
        self.current.ik
    }

    /// Length of the action vector (see [`TaskConfig::action_dim`]).
    pub fn action_dim(&self) -> usize {
        self.config.action_dim()
    }

    /// The joint part of a zero-padded action: all of it, or what follows the posture head's
    /// four corrections.
    fn joint_part<'a>(&self, action: &'a [f64; MAX_ACT_DIM]) -> &'a [f64] {
        match self.config.action_head {
            ActionHead::Joint => &action[..ACT_DIM],
            ActionHead::Posture => &action[4..],
        }
    }

    /// Joint targets of an applied (clipped, filtered) action.
    fn joint_targets(&self, a: &[f64; MAX_ACT_DIM]) -> [f64; 12] {
        let c = &self.config;
        let joints = self.joint_part(a);
        let q: [f64; 12] = if !c.residual {
            absolute_targets(joints, &self.lower, &self.upper, c.action_scale)
        } else {
            let base = match c.action_head {
                ActionHead::Joint => self.current.ik,
                ActionHead::Posture => {
                    let scale = c.posture_scale();
                    let corrected: [f64; 4] =
                        std::array::from_fn(|k| self.current.projected[k] + scale[k] * a[k]);
                    if corrected == self.current.projected {
                        self.current.ik
                    } else {
                        Command::new(&self.kin, corrected).ik
                    }
                }
            };
            std::array::from_fn(|i| base[i] + c.action_scale * joints[i])
        };
        std::array::from_fn(|i| q[i].clamp(self.lower[i], self.upper[i]))
    }

    /// Applies one action (length [`Env::action_dim`]) and advances a control step.
    ///
    /// The action is clipped to [-1, 1] and passed through the action filter. Terminated when
    /// the trunk touches the ground, tilts more than `max_tilt`, its origin drops below
    /// `min_base_height`, it moves faster than `max_base_speed`, the state is not finite, or
    /// beyond the physical bounds ([`crate::sim::Robot::within_physical_bounds`]).
    pub fn step(&mut self, action: &[f64], info: &mut StepInfo) -> Result<StepResult> {
        crate::error::check_len("action", action, self.action_dim())?;
        check_finite("action", action)?;
        let alpha = self.config.action_filter;
        // With `posture_integral`, the posture head's four actions are rates of its correction.
        let integral = match self.config.action_head {
            ActionHead::Posture if self.config.posture_integral > 0.0 => 4,
            _ => 0,
        };
        let rate = self.config.posture_integral;
        let mut a = [0.0; MAX_ACT_DIM];
        for (k, v) in action.iter().enumerate() {
            let v = v.clamp(-1.0, 1.0);
            a[k] = if k < integral {
                (self.prev_action[k] + rate * v).clamp(-1.0, 1.0)
            } else if alpha > 0.0 {
                alpha * self.prev_action[k] + (1.0 - alpha) * v
            } else {
                v
            };
        }
        let targets = self.joint_targets(&a);
        let mut push_velocity = [0.0; 3];
        let pushed = self.next_push == Some(self.t);
        if pushed {
            let r = &self.config.randomize;
            let speed = r.push_velocity.at(self.push_rng.random());
            let heading = std::f64::consts::TAU * self.push_rng.random::<f64>();
            push_velocity = [speed * heading.cos(), speed * heading.sin(), 0.0];
            self.robot.push(push_velocity);
            self.schedule_push(self.t);
        }
        // The PD loop acts on the measured angle q + bias: the same as targets shifted by -bias.
        let bias = &self.params.encoder_bias;
        let applied: [f64; 12] = std::array::from_fn(|i| targets[i] - bias[i]);
        self.robot.step(&applied)?;
        self.robot.write_state(&mut self.state);
        self.t += 1;

        let posture = measured_posture(&self.state);
        let command = self.current.projected;
        let error = [
            wrap_angle(posture[0] - command[0]),
            wrap_angle(posture[1] - command[1]),
            wrap_angle(posture[2] - command[2]),
            posture[3] - command[3],
        ];
        let feet = self.robot.foot_positions();
        let mut foot_slip = [0.0; 4];
        for (leg, (now, before)) in feet.iter().zip(&self.feet).enumerate() {
            if self.state.foot_contact[leg] {
                foot_slip[leg] = (now - before).xy().norm();
            }
        }
        self.feet = feet;
        let trunk_contact = self.robot.trunk_touches_ground();
        let up = base_rotation(&self.state) * Vector3::z();
        let tilt = up.z.clamp(-1.0, 1.0).acos();
        let speed = Vector3::from(self.state.base_linvel).norm();
        let finite = self
            .state
            .base_pos
            .iter()
            .chain(&self.state.base_quat)
            .chain(&self.state.base_linvel)
            .all(|v| v.is_finite())
            && self.state.joint_pos.iter().all(|v| v.is_finite());
        let c = &self.config;
        let terminated = trunk_contact
            || !finite
            || tilt > c.max_tilt
            || self.state.base_pos[2] < c.min_base_height
            || speed > c.max_base_speed
            || !self.robot.within_physical_bounds();

        let inputs = RewardInputs {
            error,
            action: a,
            prev_action: self.prev_action,
            joint_pos: self.state.joint_pos,
            joint_torque: self.state.joint_torque,
            lower: self.lower,
            upper: self.upper,
            foot_slip,
            terminated,
            config: self.config.reward,
        };
        let terms: [f64; REWARD.len()] = std::array::from_fn(|k| (REWARD[k].compute)(&inputs));
        let reward = terms.iter().zip(&self.weights).map(|(t, w)| t * w).sum();

        self.prev_action = a;
        let (goal_raw, goal, goal_clamped) = (self.goal.raw, self.goal.projected, self.goal.clamped);
        let truncated = self.episode_steps().is_some_and(|n| self.t >= n);
        // The command of the next step (a schedule holds its last row once it runs out).
        let raw = next_command(&mut self.source, &self.kin, self.t);
        if raw != self.goal.raw {
            self.goal = Command::new(&self.kin, raw);
        }
        match self.config.command_filter {
            FilterMode::None => self.current = self.goal,
            FilterMode::Limit => {
                let (rate, accel) = (self.config.command_rates(), self.config.command_accels());
                let dt = self.config.sim.control_dt;
                let x = self.filter.advance(&self.goal.projected, &rate, &accel, dt);
                if x != self.current.projected {
                    // A point between two feasible postures need not be feasible: project it.
                    self.current = Command::new(&self.kin, x);
                }
            }
        }
        self.draw_observation_noise();
        *info = StepInfo {
            reward_terms: terms,
            posture,
            command,
            command_raw: goal_raw,
            command_goal: goal,
            command_clamped: goal_clamped,
            joint_targets: targets,
            joint_torque: self.state.joint_torque,
            foot_contact: self.state.foot_contact,
            foot_slip,
            trunk_contact,
            pushed,
            push_velocity,
            observation_clean: [0.0; OBS_DIM],
        };
        let mut clean = [0.0f32; OBS_DIM];
        self.write_clean_observation(&mut clean);
        info.observation_clean = clean.map(f64::from);
        Ok(StepResult {
            reward,
            terminated,
            truncated,
        })
    }

    /// Writes the observation ([`OBSERVATION`]) into `out`: the values with this step's
    /// observation noise and the encoder bias added.
    pub fn write_observation(&self, out: &mut [f32]) {
        self.write_clean_observation(out);
        for (o, n) in out.iter_mut().zip(&self.obs_noise) {
            *o += *n;
        }
    }

    /// Writes the observation without noise or encoder bias into `out`.
    pub fn write_clean_observation(&self, out: &mut [f32]) {
        assert_eq!(out.len(), OBS_DIM, "observation buffer");
        let mut o = 0;
        for seg in OBSERVATION {
            (seg.write)(self, &mut out[o..o + seg.size]);
            o += seg.size;
        }
    }

    /// Measured state of the robot after the last step or reset.
    pub fn state(&self) -> &RobotState {
        &self.state
    }

    /// Positions of the foot centres in the world, for slip metrics and tests.
    pub fn feet(&self) -> [Vector3<f64>; 4] {
        self.feet
    }

    /// Leg order used by foot arrays.
    pub fn legs() -> [Leg; 4] {
        Leg::ALL
    }
}

/// Joint targets of an absolute joint action: per joint and per side, [-1, 1] × `scale`
/// onto the range from the standing pose to the joint limit (zero action = standing).
pub fn absolute_targets(action: &[f64], lower: &[f64; 12], upper: &[f64; 12], scale: f64) -> [f64; 12] {
    let stand = standing_pose();
    std::array::from_fn(|i| {
        let side = if action[i] >= 0.0 {
            upper[i] - stand[i]
        } else {
            stand[i] - lower[i]
        };
        stand[i] + scale * action[i] * side
    })
}

/// The absolute joint action whose targets are `q` (the inverse of [`absolute_targets`]),
/// clipped to [-1, 1].
pub fn absolute_action(q: &[f64; 12], lower: &[f64; 12], upper: &[f64; 12], scale: f64) -> [f64; 12] {
    let stand = standing_pose();
    std::array::from_fn(|i| {
        let d = q[i] - stand[i];
        let side = if d >= 0.0 {
            upper[i] - stand[i]
        } else {
            stand[i] - lower[i]
        };
        if scale * side > 0.0 {
            (d / (scale * side)).clamp(-1.0, 1.0)
        } else {
            0.0
        }
    })
}

/// The kinematics the task projects commands with: reach, static stability with
/// `stability_margin` and `ground_clearance` for the trunk's collision box and the knees.
pub fn task_kinematics(model: &Model, config: &TaskConfig) -> Kinematics {
    Kinematics::new(model.leg_geometry())
        .with_stability(model.mass_model(), config.stability_margin)
        .with_ground_clearance(config.ground_clearance, trunk_half_extents(model))
}

/// Half extents of the trunk's collision box about the trunk origin (its offset included), m.
pub fn trunk_half_extents(model: &Model) -> Vector3<f64> {
    model.links[0]
        .collisions
        .iter()
        .find_map(|c| match c.geometry {
            crate::model::Geometry::Box { size } => Some(size / 2.0 + c.xyz.abs()),
            _ => None,
        })
        .unwrap_or_else(Vector3::zeros)
}

/// The command of control step `t` from `source`.
fn next_command(source: &mut Source, kin: &Kinematics, t: usize) -> [f64; 4] {
    match source {
        Source::Schedule(rows) => rows[t.min(rows.len() - 1)],
        Source::Random(g) => g.next(kin),
        Source::Live(c) => *c,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::spec::Value;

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
        assert!(bad(&[("physics_dt", 0.03), ("control_dt", 0.02)]).contains("control_dt"));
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
        assert_eq!(absolute_targets(&[0.0; 12], &lower, &upper, 1.0), standing_pose());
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
            assert_eq!(obs[rate] as f64, env.filter.v[0] as f32 as f64);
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
}
