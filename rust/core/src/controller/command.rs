//! The command the controller tracks: projected onto the feasible set with its IK solution,
//! and the command filter that limits its rate and acceleration.

use crate::kinematics::{Kinematics, Posture};
use serde::{Deserialize, Serialize};

/// A command (roll, pitch, yaw, height), projected, with its IK solution.
#[derive(Debug, Clone, Copy, Serialize, Deserialize)]
pub struct Command {
    /// As given.
    pub raw: [f64; 4],
    /// Projected onto the feasible set.
    pub projected: [f64; 4],
    /// `raw` was infeasible and was projected.
    pub clamped: bool,
    /// The posture IK's joint angles for `projected`.
    pub ik: [f64; 12],
}

impl Command {
    /// `raw` projected with `kin`, and its IK solution.
    pub fn new(kin: &Kinematics, raw: [f64; 4]) -> Self {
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
