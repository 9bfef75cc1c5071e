//! The robot side: everything that runs on the robot's computer, and nothing else.
//!
//! A [`Controller`] reads a [`SensorRecord`] and a posture command each control step and
//! returns joint position targets and PD gains. In between: the command projected onto the
//! feasible set and rate-limited ([`command`]), the trunk height estimated from the legs and
//! the IMU ([`height`]), the observation built from the sensors ([`observation`]), and the
//! policy's action turned into joint targets ([`action`]). No physics, no randomisation, no
//! reward: this module imports nothing of rapier3d, `crate::sim`, `crate::randomize` or
//! `crate::task` (a test reads its `use` lines), so the same code drives the rapier world,
//! another engine, or the robot.

pub mod action;
pub mod command;
pub mod config;
pub mod height;
pub mod observation;
pub mod sensors;

pub use action::{absolute_action, absolute_targets, applied_action};
pub use command::{Command, CommandFilter};
pub use config::{ActionHead, ControllerConfig, FilterMode, ACT_DIM, MAX_ACT_DIM};
pub use height::estimate_height;
pub use observation::{obs_offset, OBSERVATION, OBS_DIM};
pub use sensors::{SensorRecord, SensorSpec, SENSORS};

use crate::error::{check_finite, check_len, Result};
use crate::kinematics::{roll_pitch_yaw, Kinematics, STANDING_POSE};
use crate::model::Model;
use nalgebra::{Quaternion, UnitQuaternion, Vector3};
use serde::{Deserialize, Serialize};

/// The standing pose, 12 joints, rad: the zero of the absolute action and of `joint_pos_rel`.
pub fn standing_pose() -> [f64; 12] {
    std::array::from_fn(|i| STANDING_POSE[i % 3])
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

/// The rotation of a (w, x, y, z) quaternion.
pub fn attitude(quat: &[f64; 4]) -> UnitQuaternion<f64> {
    let [w, x, y, z] = *quat;
    UnitQuaternion::from_quaternion(Quaternion::new(w, x, y, z))
}

/// The kinematics commands are projected with: reach, static stability with
/// `stability_margin` for `model`'s masses, and `ground_clearance` for the trunk's collision
/// box and the knees.
pub fn task_kinematics(model: &Model, stability_margin: f64, ground_clearance: f64) -> Kinematics {
    Kinematics::new(model.leg_geometry())
        .with_stability(model.mass_model(), stability_margin)
        .with_ground_clearance(ground_clearance, trunk_half_extents(model))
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

/// The posture controller of one robot: command in, sensors in, joint targets out.
///
/// Each control step: [`Controller::observe`] (the sensors read after the last period, the
/// command asked for) moves the tracked command and builds the observation; the policy maps
/// the observation to an action; [`Controller::act`] turns it into joint targets for the PD
/// controllers ([`Controller::kp`], [`Controller::kd`]).
#[derive(Clone, Serialize, Deserialize)]
pub struct Controller {
    config: ControllerConfig,
    /// The kinematics commands are projected and solved with (the nominal robot's masses).
    kin: Kinematics,
    lower: [f64; 12],
    upper: [f64; 12],
    /// The command asked for, projected (its `ik` unused).
    goal: Command,
    /// The command tracked (the goal after the command filter).
    current: Command,
    filter: CommandFilter,
    /// The action applied last (clipped, filtered), zero-padded to [`MAX_ACT_DIM`].
    prev_action: [f64; MAX_ACT_DIM],
    /// The last sensor record and the height estimated from it.
    sensors: SensorRecord,
    height: f64,
}

impl Controller {
    /// A controller for `model` with `config`, at the nominal posture.
    pub fn new(model: &Model, config: ControllerConfig) -> Self {
        let kin = task_kinematics(model, config.stability_margin, config.ground_clearance);
        let nominal = kin.nominal_posture().to_array();
        let command = Command::new(&kin, nominal);
        Controller {
            config,
            lower: std::array::from_fn(|i| model.joints[i].lower),
            upper: std::array::from_fn(|i| model.joints[i].upper),
            goal: command,
            current: command,
            filter: CommandFilter::at(command.projected),
            prev_action: [0.0; MAX_ACT_DIM],
            sensors: SensorRecord::default(),
            height: nominal[3],
            kin,
        }
    }

    /// The settings.
    pub fn config(&self) -> &ControllerConfig {
        &self.config
    }

    /// The kinematics of the projection and the IK.
    pub fn kinematics(&self) -> &Kinematics {
        &self.kin
    }

    /// Joint limits the targets are clipped to, rad.
    pub fn joint_limits(&self) -> (&[f64; 12], &[f64; 12]) {
        (&self.lower, &self.upper)
    }

    /// PD gains, per joint: proportional (N·m/rad) and derivative (N·m·s/rad).
    pub fn kp(&self) -> [f64; 12] {
        [self.config.kp; 12]
    }

    /// See [`Controller::kp`].
    pub fn kd(&self) -> [f64; 12] {
        [self.config.kd; 12]
    }

    /// Starts an episode at `command`: tracked as it is (projected), the filter at rest on it,
    /// the action filter at its start (zero; absolute mode: the action holding the command's
    /// IK pose); then reads `sensors`. On error nothing changed.
    pub fn reset(&mut self, sensors: &SensorRecord, command: [f64; 4]) -> Result<()> {
        check_sensors(sensors)?;
        check_finite("command", &command)?;
        let current = Command::new(&self.kin, command);
        self.goal = current;
        self.current = current;
        self.filter = CommandFilter::at(current.projected);
        self.prev_action = [0.0; MAX_ACT_DIM];
        if !self.config.residual {
            let hold = absolute_action(&current.ik, &self.lower, &self.upper, self.config.action_scale);
            self.prev_action[..ACT_DIM].copy_from_slice(&hold);
        }
        self.read(sensors);
        Ok(())
    }

    /// Sets the command asked for; returns it projected and whether it was clamped. Without
    /// the command filter it is tracked at once, else the filter moves towards it from the
    /// next [`Controller::observe`] on.
    pub fn set_command(&mut self, command: [f64; 4]) -> Result<([f64; 4], bool)> {
        check_finite("command", &command)?;
        self.goal = Command::new(&self.kin, command);
        if self.config.command_filter == FilterMode::None {
            self.current = self.goal;
        }
        Ok((self.goal.projected, self.goal.clamped))
    }

    /// One control step's input: the command asked for (projected; the command filter moves
    /// the tracked command one step towards it) and the sensors read.
    pub fn observe(&mut self, sensors: &SensorRecord, command: [f64; 4]) -> Result<()> {
        check_sensors(sensors)?;
        check_finite("command", &command)?;
        if command != self.goal.raw {
            self.goal = Command::new(&self.kin, command);
        }
        match self.config.command_filter {
            FilterMode::None => self.current = self.goal,
            FilterMode::Limit => {
                let c = &self.config;
                let x = self.filter.advance(
                    &self.goal.projected,
                    &c.command_rates,
                    &c.command_accels,
                    c.control_dt,
                );
                if x != self.current.projected {
                    // A point between two feasible postures need not be feasible: project it.
                    self.current = Command::new(&self.kin, x);
                }
            }
        }
        self.read(sensors);
        Ok(())
    }

    fn read(&mut self, sensors: &SensorRecord) {
        self.sensors = *sensors;
        self.height = estimate_height(
            &self.kin,
            &attitude(&sensors.imu_quat),
            &sensors.q,
            sensors.foot_contact,
        );
    }

    /// Writes the observation ([`OBSERVATION`]) of the last sensors and command into `out`.
    pub fn write_observation(&self, out: &mut [f32]) {
        assert_eq!(out.len(), OBS_DIM, "observation buffer");
        let mut o = 0;
        for seg in OBSERVATION {
            (seg.write)(self, &mut out[o..o + seg.size]);
            o += seg.size;
        }
    }

    /// Writes the observation this step would give with `sensors` read instead (the same
    /// command and action state): the env's noise-free observation.
    pub fn write_observation_of(&mut self, sensors: &SensorRecord, out: &mut [f32]) {
        let kept = (self.sensors, self.height);
        self.read(sensors);
        self.write_observation(out);
        (self.sensors, self.height) = kept;
    }

    /// Turns the policy's action (length [`ControllerConfig::action_dim`]) into joint targets
    /// (rad, within the joint limits) and returns them with the applied action (clipped,
    /// filtered, zero-padded), which the next observation reports.
    pub fn act(&mut self, action: &[f64]) -> Result<([f64; 12], [f64; MAX_ACT_DIM])> {
        check_len("action", action, self.config.action_dim())?;
        check_finite("action", action)?;
        let a = applied_action(&self.config, &self.prev_action, action);
        let targets = self.joint_targets(&a);
        self.prev_action = a;
        Ok((targets, a))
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
                    let scale = c.posture_scale;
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

    /// The joint part of a zero-padded action: all of it, or what follows the posture head's
    /// four corrections.
    fn joint_part<'a>(&self, action: &'a [f64; MAX_ACT_DIM]) -> &'a [f64] {
        match self.config.action_head {
            ActionHead::Joint => &action[..ACT_DIM],
            ActionHead::Posture => &action[4..],
        }
    }

    /// The command tracked, projected.
    pub fn command(&self) -> &Command {
        &self.current
    }

    /// The command asked for, projected.
    pub fn goal(&self) -> &Command {
        &self.goal
    }

    /// The command filter's state.
    pub fn filter(&self) -> &CommandFilter {
        &self.filter
    }

    /// The action applied last (clipped, filtered), zero-padded.
    pub fn prev_action(&self) -> &[f64; MAX_ACT_DIM] {
        &self.prev_action
    }

    /// The last sensor record read.
    pub fn sensors(&self) -> &SensorRecord {
        &self.sensors
    }

    /// The trunk height estimated from the last sensors, m.
    pub fn height(&self) -> f64 {
        self.height
    }

    /// The measured yaw of the last sensors, rad.
    fn yaw(&self) -> f64 {
        roll_pitch_yaw(&attitude(&self.sensors.imu_quat).to_rotation_matrix()).2
    }
}

/// Checks that every reading is finite (a NaN would otherwise reach the joint targets).
fn check_sensors(s: &SensorRecord) -> Result<()> {
    check_finite("imu_quat", &s.imu_quat)?;
    check_finite("gyro", &s.gyro)?;
    if let Some(a) = &s.accel {
        check_finite("accel", a)?;
    }
    check_finite("q", &s.q)?;
    check_finite("dq", &s.dq)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The robot side imports nothing of the simulated world: no rapier3d, no `crate::sim`,
    /// `crate::randomize`, `crate::task`, `crate::batch`, `crate::articulated`.
    #[test]
    fn the_controller_imports_nothing_of_the_world() {
        let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("src/controller");
        let forbidden = [
            "rapier",
            "crate::sim",
            "crate::randomize",
            "crate::task",
            "crate::batch",
            "crate::articulated",
            "crate::render",
            "crate::snapshot",
            "super::super",
        ];
        let mut files = 0;
        for entry in std::fs::read_dir(&dir).unwrap() {
            let path = entry.unwrap().path();
            let text = std::fs::read_to_string(&path).unwrap();
            files += 1;
            // This test's own list of names ends the scan.
            let code_lines = text.lines().take_while(|l| !l.starts_with("#[cfg(test)]"));
            for (n, line) in code_lines.enumerate() {
                let code = line.split("//").next().unwrap_or("");
                for f in forbidden {
                    assert!(
                        !code.contains(f),
                        "{}:{}: the controller uses {f}: {line}",
                        path.display(),
                        n + 1
                    );
                }
            }
        }
        assert!(files >= 6, "{files} files read in {}", dir.display());
    }

    #[test]
    fn the_height_estimate_is_the_trunk_height_of_the_ik_pose() {
        let model = Model::a1();
        let kin = task_kinematics(&model, 0.05, 0.03);
        for p in [
            [0.0, 0.0, 0.0, 0.28],
            [0.2, -0.1, 0.3, 0.24],
            [-0.1, 0.2, -0.2, 0.3],
        ] {
            let posture = crate::kinematics::Posture::from_array(p);
            let (q, _) = kin.posture_ik(&posture);
            let rot = UnitQuaternion::from_rotation_matrix(&posture.rotation());
            let h = estimate_height(&kin, &rot, &q, None);
            assert!((h - p[3]).abs() < 1e-9, "{p:?}: {h}");
            let one = estimate_height(&kin, &rot, &q, Some([true, false, false, false]));
            assert!((one - p[3]).abs() < 1e-9, "{p:?}: {one}");
        }
    }
}
