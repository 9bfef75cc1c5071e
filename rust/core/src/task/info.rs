//! The info record of a step: [`StepInfo`] and its declared keys ([`INFO`]).

use crate::spec::{InfoField, Read};

use super::reward::REWARD;
use super::world::PRIV_DIM;
use crate::controller::OBS_DIM;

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
    /// The privileged observation ([`PRIVILEGED`](super::PRIVILEGED)): the simulator's truth.
    pub privileged: [f64; PRIV_DIM],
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
            privileged: [0.0; PRIV_DIM],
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
        doc: "the observation of the noise-free sensors (the critic group's first part)",
        read: Read::Float(|i| &i.observation_clean),
    },
    InfoField {
        name: "privileged",
        size: PRIV_DIM,
        unit: "",
        doc: "the privileged observation: the simulator's truth the robot cannot measure (for critics)",
        read: Read::Float(|i| &i.privileged),
    },
];
