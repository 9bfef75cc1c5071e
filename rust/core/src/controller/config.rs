//! The controller's settings: the part of the env's settings that runs on the robot.

use serde::{Deserialize, Serialize};

/// Length of the joint action: one per joint.
pub const ACT_DIM: usize = 12;

/// Length of the longest action vector: the posture head's four posture corrections and
/// twelve joint residuals.
pub const MAX_ACT_DIM: usize = 16;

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

/// The controller's settings, each the env setting of the same name (`TaskConfig::controller`).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct ControllerConfig {
    /// One action per `control_dt` seconds.
    pub control_dt: f64,
    /// Joint PD gains, N·m/rad and N·m·s/rad.
    pub kp: f64,
    pub kd: f64,
    /// Actions are residuals on the IK controller's targets (else absolute around standing).
    pub residual: bool,
    pub action_scale: f64,
    pub action_head: ActionHead,
    /// Posture correction per unit of posture-head action (roll, pitch, yaw, height).
    pub posture_scale: [f64; 4],
    pub action_filter: f64,
    pub posture_integral: f64,
    pub command_filter: FilterMode,
    /// Rate and acceleration limits of the command filter (roll, pitch, yaw, height).
    pub command_rates: [f64; 4],
    pub command_accels: [f64; 4],
    /// The feasible set: stability margin and ground clearance, m.
    pub stability_margin: f64,
    pub ground_clearance: f64,
}

impl ControllerConfig {
    /// Length of the action vector: 12, or 16 with the posture head.
    pub fn action_dim(&self) -> usize {
        match self.action_head {
            ActionHead::Joint => ACT_DIM,
            ActionHead::Posture => MAX_ACT_DIM,
        }
    }
}
