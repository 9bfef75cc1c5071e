//! The posture-tracking task: commands, observation, named reward terms, episode end.
//!
//! One [`Env`] owns one [`Robot`](crate::sim::Robot). Every control step it tracks one posture
//! command (from a fixed schedule, the random generator, or a live command set at any step),
//! projected onto the feasible set; turns the action into joint targets (absolute around the
//! standing pose, or a residual on top of the analytic IK); steps the physics; and writes the
//! observation ([`OBSERVATION`]), the reward ([`REWARD`]) and the info record ([`INFO`]).
//!
//! - [`config`]: the settings ([`TaskConfig`]) and the enums of its choices.
//! - [`commands`]: the random command generator, the projected command, the command filter.
//! - [`observation`]: the observation's segments.
//! - [`reward`]: the reward's settings, inputs and named terms.
//! - [`info`]: the info record.
//! - [`env`]: the env that puts them together.

pub mod commands;
pub mod config;
pub mod env;
pub mod info;
pub mod observation;
pub mod reward;

pub use commands::{random_schedule, CommandFilter, RandomCommands};
pub use config::{ActionHead, CommandMode, FilterMode, StartMode, TaskConfig, ACT_DIM, MAX_ACT_DIM};
pub use env::{
    absolute_action, absolute_targets, measured_posture, task_kinematics, trunk_half_extents, wrap_angle, Env,
    StepResult,
};
pub use info::{StepInfo, INFO};
pub use observation::{OBSERVATION, OBS_DIM};
pub use reward::{RewardConfig, RewardInputs, REWARD};

use crate::spec::{Setting, Settings};

/// Every env setting: physics, reward, render, randomisation and task, in declaration order.
pub fn all_settings() -> Vec<&'static Setting> {
    TaskConfig::settings()
}
