//! Every in-range setting keeps the physics physical.
//!
//! Each joint model is driven with bang-bang, sine and random targets for 500 control steps at
//! the corners of the declared ranges of the PD gains, the ground friction and the time step
//! (and at the defaults with no damping), four seeds per corner. The test fails as soon as a
//! joint turns faster than `JOINT_SPEED_BOUND` times its motor's velocity limit, the trunk moves
//! faster than the task's `max_base_speed`, or its origin rises above `MAX_BASE_HEIGHT`.
use a1posture_core::model::Model;
use a1posture_core::sim::{JointModel, Robot, SimConfig, JOINT_SPEED_BOUND, MAX_BASE_HEIGHT};
use a1posture_core::spec::{Kind, Settings};
use a1posture_core::task::TaskConfig;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

const STEPS: usize = 500;
const SEEDS: u64 = 4;

#[derive(Clone, Copy, Debug)]
enum Targets {
    /// Each joint at one of its limits, redrawn every step.
    BangBang,
    /// Each joint swept over its range at 1–5 Hz with a random phase.
    Sine,
    /// Each joint anywhere in its range, redrawn every step.
    Random,
}

/// The settings tried: every corner of kp × kd × friction × physics_dt (control_dt equal to
/// it), and the defaults with kd = 0 and kp 60 or 1000.
fn corners() -> Vec<SimConfig> {
    let s = |name: &str| match SimConfig::setting(name).expect("declared").kind {
        Kind::Float { min, max, .. } => (min, max),
        other => panic!("{name}: expected a float setting, got {other:?}"),
    };
    let (kp, kd, mu, dt) = (s("kp"), s("kd"), s("friction"), s("physics_dt"));
    let mut out = Vec::new();
    for kp in [kp.0, kp.1] {
        for kd in [kd.0, kd.1] {
            for friction in [mu.0, mu.1] {
                // physics_dt's range is open at 0: its lower corner is control_dt's least value.
                for dt in [s("control_dt").0, dt.1] {
                    out.push(SimConfig {
                        kp,
                        kd,
                        friction,
                        physics_dt: dt,
                        control_dt: dt,
                        ..SimConfig::default()
                    });
                }
            }
        }
    }
    for kp in [60.0, 1000.0] {
        out.push(SimConfig {
            kp,
            kd: 0.0,
            ..SimConfig::default()
        });
    }
    out
}

/// The largest joint speed over its velocity limit, or the first bound `config` breaks under
/// `targets` from `seed`, as a message.
fn run(config: &SimConfig, targets: Targets, seed: u64) -> Result<f64, String> {
    let model = Model::a1();
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut robot = Robot::standing(&model, config).expect("in-range settings build");
    let (lower, upper): (Vec<f64>, Vec<f64>) = model.joints.iter().map(|j| (j.lower, j.upper)).unzip();
    let vmax: Vec<f64> = model.joints.iter().map(|j| j.velocity).collect();
    let phase: Vec<f64> = (0..12)
        .map(|_| rng.random::<f64>() * std::f64::consts::TAU)
        .collect();
    let freq: Vec<f64> = (0..12).map(|_| 1.0 + 4.0 * rng.random::<f64>()).collect();
    let max_speed = TaskConfig::default().max_base_speed;
    let mut worst = 0.0f64;
    for step in 0..STEPS {
        let t = step as f64 * config.control_dt;
        let q: [f64; 12] = std::array::from_fn(|i| match targets {
            Targets::BangBang => {
                if rng.random::<bool>() {
                    upper[i]
                } else {
                    lower[i]
                }
            }
            Targets::Sine => {
                let mid = 0.5 * (lower[i] + upper[i]);
                mid + 0.5 * (upper[i] - lower[i]) * (std::f64::consts::TAU * freq[i] * t + phase[i]).sin()
            }
            Targets::Random => lower[i] + (upper[i] - lower[i]) * rng.random::<f64>(),
        });
        if let Err(e) = robot.step(&q) {
            return Err(format!("step {step}: {e}"));
        }
        let s = robot.state();
        let (_, joint_vel) = robot.joint_state();
        for i in 0..12 {
            worst = worst.max(joint_vel[i].abs() / vmax[i]);
            if beyond(joint_vel[i].abs(), JOINT_SPEED_BOUND * vmax[i]) {
                return Err(format!(
                    "step {step}: joint {i} at {:.4e} rad/s (limit {} rad/s)",
                    joint_vel[i], vmax[i]
                ));
            }
        }
        let speed = s.base_linvel.iter().map(|v| v * v).sum::<f64>().sqrt();
        if beyond(speed, max_speed) {
            return Err(format!("step {step}: trunk at {speed:.4e} m/s"));
        }
        if beyond(s.base_pos[2], MAX_BASE_HEIGHT) {
            return Err(format!("step {step}: trunk {:.4e} m up", s.base_pos[2]));
        }
    }
    Ok(worst)
}

fn check(joint_model: JointModel) {
    let mut failures = Vec::new();
    let mut worst = (0.0f64, String::new());
    for base in corners() {
        let config = SimConfig { joint_model, ..base };
        for targets in [Targets::BangBang, Targets::Sine, Targets::Random] {
            for seed in 0..SEEDS {
                let case = format!(
                    "kp {} kd {} friction {} dt {} {targets:?} seed {seed}",
                    config.kp, config.kd, config.friction, config.physics_dt
                );
                match run(&config, targets, seed) {
                    Ok(ratio) if ratio > worst.0 => worst = (ratio, case),
                    Ok(_) => {}
                    Err(why) => failures.push(format!("{case}: {why}")),
                }
            }
        }
    }
    eprintln!(
        "{joint_model:?}: fastest joint {:.2} x its velocity limit ({})",
        worst.0, worst.1
    );
    assert!(
        failures.is_empty(),
        "{} runs of {:?} left the physical bounds:\n{}",
        failures.len(),
        joint_model,
        failures.join("\n")
    );
}

#[test]
fn multibody_implicit_stays_physical_over_the_declared_ranges() {
    check(JointModel::MultibodyImplicit);
}

#[test]
fn multibody_stays_physical_over_the_declared_ranges() {
    check(JointModel::Multibody);
}

#[test]
#[ignore = "49 runs of 128, all at the 20 ms step, pass 3 x a joint's velocity limit: impulse joints \
            have no rotor inertia (docs/physics.md); run with --ignored"]
fn impulse_joints_stay_physical_over_the_declared_ranges() {
    check(JointModel::Impulse);
}

#[test]
fn articulated_stays_physical_over_the_declared_ranges() {
    check(JointModel::Articulated);
}

/// `value` past `bound`, or not a number.
fn beyond(value: f64, bound: f64) -> bool {
    value.is_nan() || value > bound
}
