//! The task's settings: [`TaskConfig`] (every env keyword argument, the physics, reward,
//! render and randomisation settings nested in it) and the enums its choices name.

use crate::error::{Error, Result};
use crate::randomize::RandomizeConfig;
use crate::render::RenderConfig;
use crate::sim::SimConfig;
use crate::spec::{float, float_above, int, range, Group, Kind, Range, Settings};
use serde::{Deserialize, Serialize};

use super::reward::RewardConfig;
pub use crate::controller::{ActionHead, ControllerConfig, FilterMode, ACT_DIM, MAX_ACT_DIM};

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
        self.controller().action_dim()
    }

    /// The settings of the robot side.
    pub fn controller(&self) -> ControllerConfig {
        ControllerConfig {
            control_dt: self.sim.control_dt,
            kp: self.sim.kp,
            kd: self.sim.kd,
            residual: self.residual,
            action_scale: self.action_scale,
            action_head: self.action_head,
            posture_scale: self.posture_scale(),
            action_filter: self.action_filter,
            posture_integral: self.posture_integral,
            command_filter: self.command_filter,
            command_rates: self.command_rates(),
            command_accels: self.command_accels(),
            stability_margin: self.stability_margin,
            ground_clearance: self.ground_clearance,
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
