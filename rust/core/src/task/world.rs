//! The simulated world: the rapier robot of this episode (its randomised masses, gains,
//! friction and latency), the pushes, and the sensors, noise and encoder bias included.
//! Its output to the controller is a [`SensorRecord`]; what the robot cannot measure (the
//! true height, velocity, contacts and episode values) goes to the privileged observation
//! ([`PRIVILEGED`]).

use crate::controller::{attitude, SensorRecord};
use crate::error::Result;
use crate::kinematics::Kinematics;
use crate::model::Model;
use crate::randomize::{unit_noise, EpisodeParams};
use crate::sim::{Actuators, Robot, RobotState, SimConfig};
use crate::spec::{obs_dim, ObsSegment};
use nalgebra::{UnitQuaternion, Vector3};
use rand::Rng;
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

use super::config::TaskConfig;

/// What one world step did besides moving the robot.
#[derive(Debug, Clone, Copy, Default)]
pub struct WorldStep {
    /// A push came at the start of the step, with this velocity kick, m/s.
    pub pushed: bool,
    pub push_velocity: [f64; 3],
    /// Horizontal travel of each foot in contact this step, m.
    pub foot_slip: [f64; 4],
    /// The trunk touched the ground.
    pub trunk_contact: bool,
}

/// The simulated robot of one episode and its sensors.
#[derive(Clone, Serialize, Deserialize)]
pub struct World {
    pub(super) robot: Robot,
    /// This episode's randomised values.
    pub(super) params: EpisodeParams,
    noise_rng: ChaCha8Rng,
    push_rng: ChaCha8Rng,
    /// Control step at which the next push comes.
    next_push: Option<usize>,
    pub(super) state: RobotState,
    feet: [Vector3<f64>; 4],
    /// The trunk's velocity at the previous control step (the accelerometer differentiates it).
    prev_linvel: [f64; 3],
    /// The sensors as read (noise and encoder bias included), and without noise.
    sensors: SensorRecord,
    clean: SensorRecord,
}

impl World {
    /// The world of an episode: `robot` built, the sensors read.
    pub(super) fn new(
        robot: Robot,
        params: EpisodeParams,
        noise_rng: ChaCha8Rng,
        push_rng: ChaCha8Rng,
        config: &TaskConfig,
    ) -> Self {
        let mut w = World {
            robot,
            params,
            noise_rng,
            push_rng,
            next_push: None,
            state: RobotState::default(),
            feet: [Vector3::zeros(); 4],
            prev_linvel: [0.0; 3],
            sensors: SensorRecord::default(),
            clean: SensorRecord::default(),
        };
        w.schedule_push(config, 0);
        w.robot.write_state(&mut w.state);
        w.feet = w.robot.foot_positions();
        w.prev_linvel = w.state.base_linvel;
        w.read_sensors(config);
        w
    }

    /// The model (`None`: the nominal one), physics settings and actuators of an episode
    /// with `params`.
    pub(super) fn episode_robot(
        model: &Model,
        config: &TaskConfig,
        params: &EpisodeParams,
    ) -> (Option<Model>, SimConfig, Actuators) {
        let nominal_masses = params.payload_mass == 0.0
            && params.link_mass_scale.iter().all(|&s| s == 1.0)
            && params.torque_limit_scale.iter().all(|&s| s == 1.0);
        let model = (!nominal_masses).then(|| params.apply_to_model(model));
        let mut sim = config.sim;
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
    fn schedule_push(&mut self, config: &TaskConfig, from: usize) {
        let r = &config.randomize;
        if r.push_velocity.hi > 0.0 && !self.params.nominal_episode[0] {
            let seconds = r.push_interval.at(self.push_rng.random());
            let steps = ((seconds / config.sim.control_dt).round() as usize).max(1);
            self.next_push = Some(from + steps);
        }
    }

    /// One control step `t` with `targets` (as the controller sent them) at the joints' PD.
    pub(super) fn step(&mut self, config: &TaskConfig, t: usize, targets: &[f64; 12]) -> Result<WorldStep> {
        let mut out = WorldStep::default();
        if self.next_push == Some(t) {
            let r = &config.randomize;
            let speed = r.push_velocity.at(self.push_rng.random());
            let heading = std::f64::consts::TAU * self.push_rng.random::<f64>();
            out.pushed = true;
            out.push_velocity = [speed * heading.cos(), speed * heading.sin(), 0.0];
            self.robot.push(out.push_velocity);
            self.schedule_push(config, t);
        }
        // The PD loop acts on the measured angle q + bias: the same as targets shifted by -bias.
        let bias = &self.params.encoder_bias;
        let applied: [f64; 12] = std::array::from_fn(|i| targets[i] - bias[i]);
        self.robot.step(&applied)?;
        self.prev_linvel = self.state.base_linvel;
        self.robot.write_state(&mut self.state);
        let feet = self.robot.foot_positions();
        for (leg, (now, before)) in feet.iter().zip(&self.feet).enumerate() {
            if self.state.foot_contact[leg] {
                out.foot_slip[leg] = (now - before).xy().norm();
            }
        }
        self.feet = feet;
        out.trunk_contact = self.robot.trunk_touches_ground();
        self.read_sensors(config);
        Ok(out)
    }

    /// Reads the sensors of the current state: the exact values, then the noise of this
    /// step and the encoder bias on top (none in a nominal episode of the mixture).
    fn read_sensors(&mut self, config: &TaskConfig) {
        let s = &self.state;
        let rot = attitude(&s.base_quat);
        let gyro = rot.inverse() * Vector3::from(s.base_angvel);
        let dt = config.sim.control_dt;
        let dv = (Vector3::from(s.base_linvel) - Vector3::from(self.prev_linvel)) / dt;
        let accel = rot.inverse() * (dv + Vector3::new(0.0, 0.0, config.sim.gravity));
        self.clean = SensorRecord {
            imu_quat: s.base_quat,
            gyro: [gyro.x, gyro.y, gyro.z],
            accel: Some([accel.x, accel.y, accel.z]),
            q: s.joint_pos,
            dq: s.joint_vel,
            foot_contact: Some(s.foot_contact),
        };
        let r = &config.randomize;
        let mut sensors = self.clean;
        if !self.params.nominal_episode[0] {
            let dist = r.noise_distribution;
            let rng = &mut self.noise_rng;
            let mut noise = |scale: f64| {
                if scale > 0.0 {
                    scale * unit_noise(dist, rng)
                } else {
                    0.0
                }
            };
            // Attitude noise: a tilt about the trunk's x and y axes (the gravity direction's
            // noise) and a turn about the world's vertical (the yaw's).
            let (tx, ty, yaw) = (
                noise(r.noise_gravity),
                noise(r.noise_gravity),
                noise(r.noise_yaw_error),
            );
            if tx != 0.0 || ty != 0.0 || yaw != 0.0 {
                let q = UnitQuaternion::from_euler_angles(0.0, 0.0, yaw)
                    * rot
                    * UnitQuaternion::from_scaled_axis(Vector3::new(tx, ty, 0.0));
                sensors.imu_quat = [q.w, q.i, q.j, q.k];
            }
            for g in sensors.gyro.iter_mut() {
                *g += noise(r.noise_angular_velocity);
            }
            for (i, q) in sensors.q.iter_mut().enumerate() {
                *q += noise(r.noise_joint_pos) + self.params.encoder_bias[i];
            }
            for dq in sensors.dq.iter_mut() {
                *dq += noise(r.noise_joint_vel);
            }
        }
        self.sensors = sensors;
    }

    /// The sensors as the robot reads them after the last step or reset.
    pub fn sensors(&self) -> &SensorRecord {
        &self.sensors
    }

    /// The same without noise or encoder bias.
    pub fn clean_sensors(&self) -> &SensorRecord {
        &self.clean
    }

    /// Writes the privileged observation ([`PRIVILEGED`]) into `out`.
    pub fn write_privileged(&self, out: &mut [f32]) {
        assert_eq!(out.len(), PRIV_DIM, "privileged observation buffer");
        let mut o = 0;
        for seg in PRIVILEGED {
            (seg.write)(self, &mut out[o..o + seg.size]);
            o += seg.size;
        }
    }
}

fn put(out: &mut [f32], values: &[f64]) {
    for (o, v) in out.iter_mut().zip(values) {
        *o = *v as f32;
    }
}

/// The privileged observation: the simulator's truth that no onboard sensor gives, for
/// critics (the critic group is the noise-free policy observation, then these segments).
pub const PRIVILEGED: &[ObsSegment<World>] = &[
    ObsSegment {
        name: "true_height",
        size: 1,
        unit: "m",
        doc: "trunk origin height above the ground",
        noise: "",
        sensors: "",
        write: |w, out| out[0] = w.state.base_pos[2] as f32,
    },
    ObsSegment {
        name: "linear_velocity_body",
        size: 3,
        unit: "m/s",
        doc: "trunk velocity, trunk frame",
        noise: "",
        sensors: "",
        write: |w, out| {
            let v = attitude(&w.state.base_quat).inverse() * Vector3::from(w.state.base_linvel);
            put(out, v.as_slice());
        },
    },
    ObsSegment {
        name: "true_foot_contact",
        size: 4,
        unit: "0 or 1",
        doc: "each foot (FR, FL, RR, RL) touches the ground",
        noise: "",
        sensors: "",
        write: |w, out| {
            for (o, c) in out.iter_mut().zip(&w.state.foot_contact) {
                *o = f32::from(u8::from(*c));
            }
        },
    },
    ObsSegment {
        name: "friction",
        size: 1,
        unit: "",
        doc: "this episode's foot-ground friction coefficient",
        noise: "",
        sensors: "",
        write: |w, out| out[0] = w.params.friction as f32,
    },
    ObsSegment {
        name: "payload_mass",
        size: 1,
        unit: "kg",
        doc: "this episode's payload on the trunk",
        noise: "",
        sensors: "",
        write: |w, out| out[0] = w.params.payload_mass as f32,
    },
    ObsSegment {
        name: "gain_scale",
        size: 12,
        unit: "",
        doc: "this episode's PD gain scale per joint (actual gains / nominal)",
        noise: "",
        sensors: "",
        write: |w, out| put(out, &w.params.gain_scale),
    },
];

/// Length of the privileged observation.
pub const PRIV_DIM: usize = obs_dim(PRIVILEGED);

/// The kinematics of an episode's robot (its masses, a payload included), for the commands
/// the world draws.
pub(super) fn episode_kinematics(model: &Model, config: &TaskConfig) -> Kinematics {
    crate::controller::task_kinematics(model, config.stability_margin, config.ground_clearance)
}
