//! The reward: its settings ([`RewardConfig`]), what the terms are computed from
//! ([`RewardInputs`]) and the named terms ([`REWARD`]).

use crate::spec::{float, Group, RewardTerm};

use super::config::MAX_ACT_DIM;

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
