//! The posture-tracking task: the env = world + controller + reward.
//!
//! One [`Env`] owns one [`World`] (the rapier robot, its randomisation, pushes and sensors)
//! and one [`Controller`](crate::controller::Controller) (the robot side). Every control step
//! the controller turns the action into joint targets (absolute around the standing pose, or
//! a residual on top of the analytic IK); the world steps the physics and reads its sensors;
//! the env computes the reward ([`REWARD`]) and the info record ([`INFO`]) from the world's
//! truth; the controller reads the sensor record and the next command (from a fixed
//! schedule, the random generator, or a live command), projects and filters the command, and
//! builds the observation ([`OBSERVATION`]). The simulator's truth goes to the privileged
//! observation ([`PRIVILEGED`]).
//!
//! - [`config`]: the settings ([`TaskConfig`]) and the enums of its choices.
//! - [`commands`]: where commands come from (the random generator, schedules, live).
//! - [`world`]: the simulated world and the privileged observation.
//! - [`reward`]: the reward's settings, inputs and named terms.
//! - [`info`]: the info record.
//! - [`env`]: the env that puts them together.
//! - the robot side is [`crate::controller`].

pub mod commands;
pub mod config;
pub mod env;
pub mod info;
pub mod reward;
pub mod world;

pub use crate::controller::{CommandFilter, OBSERVATION, OBS_DIM};
pub use commands::{random_schedule, RandomCommands};
pub use config::{ActionHead, CommandMode, FilterMode, StartMode, TaskConfig, ACT_DIM, MAX_ACT_DIM};
pub use env::{
    absolute_action, absolute_targets, measured_posture, task_kinematics, trunk_half_extents, wrap_angle,
    Env, StepResult,
};
pub use info::{StepInfo, INFO};
pub use reward::{RewardConfig, RewardInputs, REWARD};
pub use world::{World, PRIVILEGED, PRIV_DIM};

use crate::spec::{Setting, Settings};

/// Every env setting: physics, reward, render, randomisation and task, in declaration order.
pub fn all_settings() -> Vec<&'static Setting> {
    TaskConfig::settings()
}
