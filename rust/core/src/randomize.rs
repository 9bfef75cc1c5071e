//! Per-episode randomisation: the robot and floor, actuator latency, observation noise and
//! pushes.
//!
//! Every range is drawn once per episode ([`EpisodeParams::draw`]) from a stream of its own,
//! derived from the env's seed, in a fixed order whatever the ranges are: widening one range
//! never changes what another draws, and ranges of one value (the defaults) reproduce the
//! nominal robot bit for bit. The presets ([`Preset`]) are sets of these settings.

use crate::model::Model;
use crate::spec::{float, range, Group, InfoField, Kind, Range, Read, Value};
use rand::Rng;
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

/// A named set of randomisation settings.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
pub enum Preset {
    /// Nothing randomised: the nominal robot on the nominal floor, exact sensors, no delay.
    #[default]
    Nominal,
    /// Ranges in the style of legged_gym, MuJoCo Playground and walk-these-ways, scaled to the
    /// A1 ([`ROBUST`]).
    Robust,
}

crate::choice_setting!(Preset {
    Preset::Nominal => "nominal",
    Preset::Robust => "robust",
});

/// How observation noise is drawn.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
pub enum NoiseDistribution {
    /// Uniform in ±scale (legged_gym's choice).
    #[default]
    Uniform,
    /// Gaussian with standard deviation scale.
    Gaussian,
}

crate::choice_setting!(NoiseDistribution {
    NoiseDistribution::Uniform => "uniform",
    NoiseDistribution::Gaussian => "gaussian",
});

crate::settings! {
    /// Randomisation of the robot, the floor, the actuators, the sensors and pushes.
    pub struct RandomizeConfig [Group::Randomization] {
        nested {}
        /// Preset the other randomisation settings start from (given ones override it).
        randomize: Preset = Preset::Nominal, Kind::Choice(Preset::NAMES), "";
        /// Scale of the ground and robot friction coefficient `friction`.
        friction_scale: Range = Range::fixed(1.0), range(0.0, 10.0), "";
        /// Payload mass on top of the trunk (negative: mass taken off the trunk).
        payload_mass: Range = Range::fixed(0.0), range(-2.0, 20.0), "kg";
        /// Payload position off the trunk's centre, x and y each drawn from this range.
        payload_offset: Range = Range::fixed(0.0), range(-0.2, 0.2), "m";
        /// Scale of each link's mass and inertia (drawn per link).
        link_mass_scale: Range = Range::fixed(1.0), range(0.1, 10.0), "";
        /// Scale of the PD gains kp and kd, motor strength (drawn per joint).
        gain_scale: Range = Range::fixed(1.0), range(0.0, 10.0), "";
        /// Scale of the joint torque limits (drawn per joint).
        torque_limit_scale: Range = Range::fixed(1.0), range(0.01, 10.0), "";
        /// Joint damping added to kd (drawn per joint).
        joint_damping: Range = Range::fixed(0.0), range(0.0, 10.0), "N·m·s/rad";
        /// Coulomb friction torque of each joint (drawn per joint).
        joint_friction: Range = Range::fixed(0.0), range(0.0, 10.0), "N·m";
        /// Encoder bias: measured joint angle minus true (drawn per joint).
        encoder_bias: Range = Range::fixed(0.0), range(-0.5, 0.5), "rad";
        /// Delay before joint targets act, rounded to solver substeps (physics_dt / solver_iterations).
        latency: Range = Range::fixed(0.0), range(0.0, 0.2), "s";
        /// Horizontal velocity kick of the whole robot at each push.
        push_velocity: Range = Range::fixed(0.0), range(0.0, 10.0), "m/s";
        /// Time between pushes, drawn anew after each push.
        push_interval: Range = Range { lo: 3.0, hi: 6.0 }, range(0.02, 1000.0), "s";
        /// Distribution of the sensor noise: uniform in ±scale or Gaussian with σ = scale.
        noise_distribution: NoiseDistribution = NoiseDistribution::Uniform, Kind::Choice(NoiseDistribution::NAMES), "";
        /// Noise of the IMU attitude: a tilt about the trunk's x and y axes, rad (the observed gravity direction's noise).
        noise_gravity: f64 = 0.0, float(0.0, 1.0), "";
        /// Noise of the IMU attitude: a turn about the vertical (the observed yaw's noise).
        noise_yaw_error: f64 = 0.0, float(0.0, 1.0), "rad";
        /// Noise of the gyroscope.
        noise_angular_velocity: f64 = 0.0, float(0.0, 10.0), "rad/s";
        /// Noise of the joint encoders (on top of the encoder bias).
        noise_joint_pos: f64 = 0.0, float(0.0, 1.0), "rad";
        /// Noise of the joint velocities.
        noise_joint_vel: f64 = 0.0, float(0.0, 20.0), "rad/s";
        /// Share of episodes run as the nominal robot (no drawn values, noise, latency or
        /// pushes) among the randomised ones: a training mixture.
        nominal_fraction: f64 = 0.0, float(0.0, 1.0), "";
    }
}

/// The `robust` preset: payload 0–3 kg within ±5 cm, floor friction ×0.4–1.25, link masses
/// ×0.9–1.1, gains ×0.8–1.2, torque limits ×0.9–1.1, up to 0.1 N·m·s/rad more damping,
/// encoder bias ±0.015 rad, latency 0–10 ms, legged_gym's noise scales, pushes up to 0.5 m/s
/// every 3–6 s.
pub const ROBUST: &[(&str, PresetValue)] = &[
    ("friction_scale", PresetValue::Range(0.4, 1.25)),
    ("payload_mass", PresetValue::Range(0.0, 3.0)),
    ("payload_offset", PresetValue::Range(-0.05, 0.05)),
    ("link_mass_scale", PresetValue::Range(0.9, 1.1)),
    ("gain_scale", PresetValue::Range(0.8, 1.2)),
    ("torque_limit_scale", PresetValue::Range(0.9, 1.1)),
    ("joint_damping", PresetValue::Range(0.0, 0.1)),
    ("encoder_bias", PresetValue::Range(-0.015, 0.015)),
    ("latency", PresetValue::Range(0.0, 0.01)),
    ("push_velocity", PresetValue::Range(0.0, 0.5)),
    ("push_interval", PresetValue::Range(3.0, 6.0)),
    ("noise_gravity", PresetValue::Float(0.05)),
    ("noise_yaw_error", PresetValue::Float(0.01)),
    ("noise_angular_velocity", PresetValue::Float(0.2)),
    ("noise_joint_pos", PresetValue::Float(0.01)),
    ("noise_joint_vel", PresetValue::Float(1.5)),
];

/// A preset's value of one setting (a `const`-friendly [`Value`]).
#[derive(Debug, Clone, Copy)]
pub enum PresetValue {
    Float(f64),
    Range(f64, f64),
}

impl PresetValue {
    pub fn value(&self) -> Value {
        match *self {
            PresetValue::Float(x) => Value::Float(x),
            PresetValue::Range(lo, hi) => Value::Range(lo, hi),
        }
    }
}

impl Preset {
    /// The settings this preset sets (the nominal preset: none, every default).
    pub fn settings(&self) -> &'static [(&'static str, PresetValue)] {
        match self {
            Preset::Nominal => &[],
            Preset::Robust => ROBUST,
        }
    }
}

/// Number of links of the A1 model (the trunk and 12 leg links).
pub const NUM_LINKS: usize = 13;

/// The values drawn for one episode.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct EpisodeParams {
    /// Friction coefficient of ground and robot.
    pub friction: f64,
    /// Payload mass, kg.
    pub payload_mass: f64,
    /// Payload position in the trunk frame, m.
    pub payload_position: [f64; 3],
    /// Mass and inertia scale of each link ([`Model::links`] order).
    pub link_mass_scale: [f64; NUM_LINKS],
    /// PD gain scale per joint.
    pub gain_scale: [f64; 12],
    /// Torque-limit scale per joint.
    pub torque_limit_scale: [f64; 12],
    /// Added joint damping, N·m·s/rad.
    pub joint_damping: [f64; 12],
    /// Joint Coulomb friction, N·m.
    pub joint_friction: [f64; 12],
    /// Encoder bias, rad.
    pub encoder_bias: [f64; 12],
    /// Latency in solver substeps.
    pub latency_substeps: usize,
    /// The latency in seconds (`latency_substeps` × the solver substep).
    pub latency: [f64; 1],
    /// Whether `nominal_fraction` made this a nominal episode: the values above are then the
    /// nominal ones, and the episode has no observation noise and no pushes.
    pub nominal_episode: [bool; 1],
}

impl Default for EpisodeParams {
    fn default() -> Self {
        EpisodeParams {
            friction: 1.0,
            payload_mass: 0.0,
            payload_position: [0.0; 3],
            link_mass_scale: [1.0; NUM_LINKS],
            gain_scale: [1.0; 12],
            torque_limit_scale: [1.0; 12],
            joint_damping: [0.0; 12],
            joint_friction: [0.0; 12],
            encoder_bias: [0.0; 12],
            latency_substeps: 0,
            latency: [0.0],
            nominal_episode: [false],
        }
    }
}

/// Height of the payload's centre above the trunk origin: on the trunk's top face, m.
pub const PAYLOAD_HEIGHT: f64 = 0.057;

/// Side of the solid cube the payload's inertia is taken from, m.
pub const PAYLOAD_SIZE: f64 = 0.1;

impl EpisodeParams {
    /// Draws one episode's values. `friction` is the nominal coefficient, `substep` the
    /// solver substep in seconds. Every value is drawn whatever its range, in a fixed order;
    /// with a `nominal_fraction`, one more draw then decides whether the episode is nominal.
    pub fn draw(c: &RandomizeConfig, friction: f64, substep: f64, rng: &mut ChaCha8Rng) -> Self {
        let mut u = || rng.random::<f64>();
        let nominal_friction = friction;
        let friction = friction * c.friction_scale.at(u());
        let payload_mass = c.payload_mass.at(u());
        let payload_position = [c.payload_offset.at(u()), c.payload_offset.at(u()), PAYLOAD_HEIGHT];
        let link_mass_scale = std::array::from_fn(|_| c.link_mass_scale.at(u()));
        let gain_scale = std::array::from_fn(|_| c.gain_scale.at(u()));
        let torque_limit_scale = std::array::from_fn(|_| c.torque_limit_scale.at(u()));
        let joint_damping = std::array::from_fn(|_| c.joint_damping.at(u()));
        let joint_friction = std::array::from_fn(|_| c.joint_friction.at(u()));
        let encoder_bias = std::array::from_fn(|_| c.encoder_bias.at(u()));
        // Whole substeps, uniform over those in the range.
        let (lo, hi) = (
            (c.latency.lo / substep).round() as usize,
            (c.latency.hi / substep).round() as usize,
        );
        let pick = u();
        let latency_substeps = if hi > lo {
            (lo + (pick * (hi - lo + 1) as f64) as usize).min(hi)
        } else {
            lo
        };
        if c.nominal_fraction > 0.0 && u() < c.nominal_fraction {
            return EpisodeParams {
                friction: nominal_friction,
                nominal_episode: [true],
                ..EpisodeParams::default()
            };
        }
        EpisodeParams {
            friction,
            payload_mass,
            payload_position,
            link_mass_scale,
            gain_scale,
            torque_limit_scale,
            joint_damping,
            joint_friction,
            encoder_bias,
            latency_substeps,
            latency: [latency_substeps as f64 * substep],
            nominal_episode: [false],
        }
    }

    /// `model` with this episode's masses and torque limits: each link's mass and inertia
    /// scaled, the payload (a solid cube of [`PAYLOAD_SIZE`]) merged into the trunk, the
    /// effort limits scaled. The nominal values return an identical model.
    pub fn apply_to_model(&self, model: &Model) -> Model {
        let mut m = model.clone();
        for (link, &s) in m.links.iter_mut().zip(&self.link_mass_scale) {
            if s != 1.0 {
                link.inertial.mass *= s;
                link.inertial.inertia *= s;
            }
        }
        if self.payload_mass != 0.0 {
            let trunk = &mut m.links[0].inertial;
            let (m1, m2) = (trunk.mass, self.payload_mass);
            let total = m1 + m2;
            let c2 = nalgebra::Vector3::from(self.payload_position);
            let com = (trunk.com * m1 + c2 * m2) / total;
            // Parallel axis: each part's inertia about the new centre, summed.
            let shift = |mass: f64, d: nalgebra::Vector3<f64>| {
                mass * (nalgebra::Matrix3::identity() * d.norm_squared() - d * d.transpose())
            };
            let cube = nalgebra::Matrix3::identity() * (m2 * PAYLOAD_SIZE * PAYLOAD_SIZE / 6.0);
            trunk.inertia = trunk.inertia + shift(m1, trunk.com - com) + cube + shift(m2, c2 - com);
            trunk.mass = total;
            trunk.com = com;
        }
        for (joint, &s) in m.joints.iter_mut().zip(&self.torque_limit_scale) {
            if s != 1.0 {
                joint.effort *= s;
            }
        }
        m
    }
}

/// The episode's drawn values, reported in the reset info (and by `episode_parameters()`).
pub const EPISODE_INFO: &[InfoField<EpisodeParams>] = &[
    InfoField {
        name: "friction",
        size: 1,
        unit: "",
        doc: "friction coefficient of ground and robot",
        read: Read::Float(|p| std::slice::from_ref(&p.friction)),
    },
    InfoField {
        name: "payload_mass",
        size: 1,
        unit: "kg",
        doc: "payload mass on the trunk",
        read: Read::Float(|p| std::slice::from_ref(&p.payload_mass)),
    },
    InfoField {
        name: "payload_position",
        size: 3,
        unit: "m",
        doc: "payload centre in the trunk frame",
        read: Read::Float(|p| &p.payload_position),
    },
    InfoField {
        name: "link_mass_scale",
        size: NUM_LINKS,
        unit: "",
        doc: "mass and inertia scale of each link (trunk first)",
        read: Read::Float(|p| &p.link_mass_scale),
    },
    InfoField {
        name: "gain_scale",
        size: 12,
        unit: "",
        doc: "PD gain scale of each joint",
        read: Read::Float(|p| &p.gain_scale),
    },
    InfoField {
        name: "torque_limit_scale",
        size: 12,
        unit: "",
        doc: "torque-limit scale of each joint",
        read: Read::Float(|p| &p.torque_limit_scale),
    },
    InfoField {
        name: "joint_damping",
        size: 12,
        unit: "N·m·s/rad",
        doc: "damping added to kd at each joint",
        read: Read::Float(|p| &p.joint_damping),
    },
    InfoField {
        name: "joint_friction",
        size: 12,
        unit: "N·m",
        doc: "Coulomb friction torque of each joint",
        read: Read::Float(|p| &p.joint_friction),
    },
    InfoField {
        name: "encoder_bias",
        size: 12,
        unit: "rad",
        doc: "measured minus true angle of each joint",
        read: Read::Float(|p| &p.encoder_bias),
    },
    InfoField {
        name: "latency",
        size: 1,
        unit: "s",
        doc: "delay before joint targets act (whole solver substeps)",
        read: Read::Float(|p| &p.latency),
    },
    InfoField {
        name: "nominal_episode",
        size: 1,
        unit: "",
        doc: "a nominal episode of the nominal_fraction mixture (nothing drawn, no noise or pushes)",
        read: Read::Bool(|p| &p.nominal_episode),
    },
];

/// One draw of observation noise: uniform in ±1 or standard normal.
pub fn unit_noise(dist: NoiseDistribution, rng: &mut ChaCha8Rng) -> f64 {
    match dist {
        NoiseDistribution::Uniform => rng.random_range(-1.0..1.0),
        NoiseDistribution::Gaussian => {
            // Box–Muller; 1 - u keeps the logarithm finite.
            let u1: f64 = 1.0 - rng.random::<f64>();
            let u2: f64 = rng.random();
            (-2.0 * u1.ln()).sqrt() * (std::f64::consts::TAU * u2).cos()
        }
    }
}
