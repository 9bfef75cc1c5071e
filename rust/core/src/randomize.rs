//! Per-episode randomisation: the robot and floor, actuator latency, observation noise and
//! pushes.
//!
//! Every range is drawn once per episode ([`EpisodeParams::draw`]) from a stream of its own,
//! derived from the env's seed, in a fixed order whatever the ranges are: widening one range
//! never changes what another draws, and ranges of one value (the defaults) reproduce the
//! nominal robot bit for bit. The presets ([`Preset`]) are sets of these settings.

use crate::model::Model;
use crate::spec::{float, range, Group, InfoField, Kind, Range, Read, Value};
use rand::{Rng, SeedableRng};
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

/// Declares the randomised quantities, each once: its setting (a range) and the episode
/// value drawn from it (its type, default, unit, info doc and how it is drawn, from
/// uniform numbers `u()` of a stream of its own). From the list come [`RandomizeConfig`] (with
/// the settings that are not drawn per episode, given after `then`), [`EpisodeParams`], its
/// default, [`EpisodeParams::draw`] and [`EPISODE_INFO`]. Each quantity's stream is named for
/// it, so adding, removing or reordering quantities changes no other draw.
macro_rules! randomized {
    (
        $(
            $(#[doc = $sdoc:literal])+
            $setting:ident : Range = $sdefault:expr, $skind:expr, $sunit:literal;
            => $(#[doc = $fdoc:literal])+
            $field:ident : $fty:ty = $fdefault:expr, $funit:literal, $info:literal,
                |$c:ident, $x:ident, $u:ident| $draw:expr;
        )*
        then { $($rest:tt)* }
    ) => {
        crate::settings! {
            /// Randomisation of the robot, the floor, the actuators, the sensors and pushes.
            pub struct RandomizeConfig [Group::Randomization] {
                nested {}
                /// Preset the other randomisation settings start from (given ones override it).
                randomize: Preset = Preset::Nominal, Kind::Choice(Preset::NAMES), "";
                $($(#[doc = $sdoc])+ $setting: Range = $sdefault, $skind, $sunit;)*
                $($rest)*
            }
        }

        /// The values drawn for one episode.
        #[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
        pub struct EpisodeParams {
            $($(#[doc = $fdoc])+ pub $field: $fty,)*
            /// Latency in solver substeps (`latency` in whole substeps).
            pub latency_substeps: usize,
            /// Whether `nominal_fraction` made this a nominal episode: the values above are then
            /// the nominal ones, and the episode has no observation noise and no pushes.
            pub nominal_episode: [bool; 1],
        }

        impl Default for EpisodeParams {
            fn default() -> Self {
                EpisodeParams {
                    $($field: $fdefault,)*
                    latency_substeps: 0,
                    nominal_episode: [false],
                }
            }
        }

        impl EpisodeParams {
            /// Every declared quantity drawn from its own stream of `base`.
            fn draw_each(c: &RandomizeConfig, x: &DrawContext, base: u64) -> Self {
                EpisodeParams {
                    $($field: {
                        #[allow(unused_variables)]
                        let ($c, $x) = (c, x);
                        let mut stream = sub_stream(base, stringify!($field));
                        #[allow(unused_mut)]
                        let mut $u = move || stream.random::<f64>();
                        $draw
                    },)*
                    latency_substeps: 0,
                    nominal_episode: [false],
                }
            }
        }

        /// The episode's drawn values, reported in the reset info (and by
        /// `episode_parameters()`).
        pub const EPISODE_INFO: &[InfoField<EpisodeParams>] = &[
            $(InfoField {
                name: stringify!($field),
                size: <$fty as Values>::LEN,
                unit: $funit,
                doc: $info,
                read: Read::Float(|p| Values::as_slice(&p.$field)),
            },)*
            InfoField {
                name: "nominal_episode",
                size: 1,
                unit: "",
                doc: "a nominal episode of the nominal_fraction mixture (nothing drawn, no noise or pushes)",
                read: Read::Bool(|p| &p.nominal_episode),
            },
        ];
    };
}

/// What a draw may use besides its setting: the nominal friction coefficient and the solver
/// substep (s).
pub struct DrawContext {
    pub friction: f64,
    pub substep: f64,
}

/// An episode value as the flat slice the info reports: one number or an array.
pub trait Values {
    const LEN: usize;
    fn as_slice(&self) -> &[f64];
}

impl Values for f64 {
    const LEN: usize = 1;
    fn as_slice(&self) -> &[f64] {
        std::slice::from_ref(self)
    }
}

impl<const N: usize> Values for [f64; N] {
    const LEN: usize = N;
    fn as_slice(&self) -> &[f64] {
        self
    }
}

/// The stream of `base` named `name` (FNV-1a of the name as ChaCha's stream number).
fn sub_stream(base: u64, name: &str) -> ChaCha8Rng {
    let stream = name.bytes().fold(0xcbf2_9ce4_8422_2325u64, |h, b| {
        (h ^ b as u64).wrapping_mul(0x0100_0000_01b3)
    });
    let mut rng = ChaCha8Rng::seed_from_u64(base);
    rng.set_stream(stream);
    rng
}

/// Number of links of the A1 model (the trunk and 12 leg links).
pub const NUM_LINKS: usize = 13;

randomized! {
    /// Scale of the ground and robot friction coefficient `friction`.
    friction_scale: Range = Range::fixed(1.0), range(0.0, 10.0), "";
    => /// Friction coefficient of ground and robot.
    friction: f64 = 1.0, "", "friction coefficient of ground and robot",
        |c, x, u| x.friction * c.friction_scale.at(u());

    /// Scale of each foot's friction coefficient on top of the episode's `friction` (drawn per
    /// foot): a worn or wet foot pad.
    foot_friction_scale: Range = Range::fixed(1.0), range(0.0, 1.0), "";
    => /// Friction scale of each foot (FR, FL, RR, RL).
    foot_friction_scale: [f64; 4] = [1.0; 4], "", "friction scale of each foot (FR, FL, RR, RL)",
        |c, x, u| std::array::from_fn(|_| c.foot_friction_scale.at(u()));

    /// Payload mass on top of the trunk (negative: mass taken off the trunk).
    payload_mass: Range = Range::fixed(0.0), range(-2.0, 20.0), "kg";
    => /// Payload mass, kg.
    payload_mass: f64 = 0.0, "kg", "payload mass on the trunk", |c, x, u| c.payload_mass.at(u());

    /// Payload position off the trunk's centre, x and y each drawn from this range.
    payload_offset: Range = Range::fixed(0.0), range(-0.2, 0.2), "m";
    => /// Payload position in the trunk frame, m.
    payload_position: [f64; 3] = [0.0; 3], "m", "payload centre in the trunk frame",
        |c, x, u| [c.payload_offset.at(u()), c.payload_offset.at(u()), PAYLOAD_HEIGHT];

    /// Scale of each link's mass and inertia (drawn per link).
    link_mass_scale: Range = Range::fixed(1.0), range(0.1, 10.0), "";
    => /// Mass and inertia scale of each link ([`Model::links`] order).
    link_mass_scale: [f64; NUM_LINKS] = [1.0; NUM_LINKS], "", "mass and inertia scale of each link (trunk first)",
        |c, x, u| std::array::from_fn(|_| c.link_mass_scale.at(u()));

    /// Scale of the PD gains kp and kd, motor strength (drawn per joint).
    gain_scale: Range = Range::fixed(1.0), range(0.0, 10.0), "";
    => /// PD gain scale per joint.
    gain_scale: [f64; 12] = [1.0; 12], "", "PD gain scale of each joint",
        |c, x, u| std::array::from_fn(|_| c.gain_scale.at(u()));

    /// Scale of the joint torque limits (drawn per joint).
    torque_limit_scale: Range = Range::fixed(1.0), range(0.01, 10.0), "";
    => /// Torque-limit scale per joint.
    torque_limit_scale: [f64; 12] = [1.0; 12], "", "torque-limit scale of each joint",
        |c, x, u| std::array::from_fn(|_| c.torque_limit_scale.at(u()));

    /// Joint damping added to kd (drawn per joint).
    joint_damping: Range = Range::fixed(0.0), range(0.0, 10.0), "N·m·s/rad";
    => /// Added joint damping, N·m·s/rad.
    joint_damping: [f64; 12] = [0.0; 12], "N·m·s/rad", "damping added to kd at each joint",
        |c, x, u| std::array::from_fn(|_| c.joint_damping.at(u()));

    /// Coulomb friction torque of each joint (drawn per joint).
    joint_friction: Range = Range::fixed(0.0), range(0.0, 10.0), "N·m";
    => /// Joint Coulomb friction, N·m.
    joint_friction: [f64; 12] = [0.0; 12], "N·m", "Coulomb friction torque of each joint",
        |c, x, u| std::array::from_fn(|_| c.joint_friction.at(u()));

    /// Encoder bias: measured joint angle minus true (drawn per joint).
    encoder_bias: Range = Range::fixed(0.0), range(-0.5, 0.5), "rad";
    => /// Encoder bias, rad.
    encoder_bias: [f64; 12] = [0.0; 12], "rad", "measured minus true angle of each joint",
        |c, x, u| std::array::from_fn(|_| c.encoder_bias.at(u()));

    /// Delay before joint targets act, rounded to solver substeps (physics_dt / solver_iterations).
    latency: Range = Range::fixed(0.0), range(0.0, 0.2), "s";
    => /// The latency in seconds, whole solver substeps.
    latency: [f64; 1] = [0.0], "s", "delay before joint targets act (whole solver substeps)",
        |c, x, u| [latency_substeps(c.latency, x.substep, u()) as f64 * x.substep];

    then {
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

/// Whole solver substeps of a latency in `range`, uniform over those in it (`pick` in [0, 1)).
fn latency_substeps(range: Range, substep: f64, pick: f64) -> usize {
    let (lo, hi) = (
        (range.lo / substep).round() as usize,
        (range.hi / substep).round() as usize,
    );
    if hi > lo {
        (lo + (pick * (hi - lo + 1) as f64) as usize).min(hi)
    } else {
        lo
    }
}

/// Height of the payload's centre above the trunk origin: on the trunk's top face, m.
pub const PAYLOAD_HEIGHT: f64 = 0.057;

/// Side of the solid cube the payload's inertia is taken from, m.
pub const PAYLOAD_SIZE: f64 = 0.1;

impl EpisodeParams {
    /// Draws one episode's values. `friction` is the nominal coefficient, `substep` the
    /// solver substep in seconds. `rng` gives one number, the base of each quantity's own
    /// stream; every quantity is drawn whatever its range, and with a `nominal_fraction`
    /// a stream of its own decides whether the episode is nominal.
    pub fn draw(c: &RandomizeConfig, friction: f64, substep: f64, rng: &mut ChaCha8Rng) -> Self {
        let base: u64 = rng.random();
        let params = Self::draw_each(c, &DrawContext { friction, substep }, base);
        if c.nominal_fraction > 0.0
            && sub_stream(base, "nominal_episode").random::<f64>() < c.nominal_fraction
        {
            return EpisodeParams {
                friction,
                nominal_episode: [true],
                ..EpisodeParams::default()
            };
        }
        EpisodeParams {
            latency_substeps: (params.latency[0] / substep).round() as usize,
            ..params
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
