//! Joint speeds against the motors' velocity limits under bang-bang targets.
//!
//! Each joint's target is one of its limits, redrawn every control step, for `steps` control
//! steps on each of `envs` robots (seeds 0..envs) standing at the W1 start, default gains. The
//! table gives, per joint model and joint kind, the largest |q̇| / v_max over every sample, its
//! 99th percentile and the share of samples above 1.1 v_max, from the raw joint rates (not the
//! state's, which are clipped at `JOINT_SPEED_BOUND` times the limit).
//!
//!     cargo run --release -p a1posture-core --example joint_speeds -- [steps] [envs] [name=value ...]
//!
//! Defaults: 300 steps, 8 robots; `name=value` pairs set physics settings (`armature=0`,
//! `physics_dt=0.005`, ...) for every joint model. With `JS_DEBUG=1` every sample above
//! 1.1 v_max is printed with the joint's distance to its limits, its target, the foot's
//! contact and the leg's three rates.
use a1posture_core::model::Model;
use a1posture_core::sim::{JointModel, Robot, SimConfig};
use a1posture_core::spec::{Settings, Value};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

const KINDS: [&str; 3] = ["hip", "thigh", "calf"];

/// Per joint kind, every sample's |q̇| / v_max.
fn ratios(config: &SimConfig, steps: usize, envs: u64) -> [Vec<f64>; 3] {
    let model = Model::a1();
    let mut out: [Vec<f64>; 3] = Default::default();
    for seed in 0..envs {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let mut robot = Robot::standing(&model, config).expect("in-range settings build");
        for _ in 0..steps {
            let q: [f64; 12] = std::array::from_fn(|i| {
                let j = &model.joints[i];
                if rng.random::<bool>() {
                    j.upper
                } else {
                    j.lower
                }
            });
            robot.step(&q).expect("finite targets");
            let (qq, qd) = robot.joint_state();
            if std::env::var("JS_DEBUG").is_ok() {
                for i in 0..12 {
                    let j = &model.joints[i];
                    if qd[i].abs() > 1.1 * j.velocity {
                        let st = robot.state();
                        println!(
                            "seed {seed} joint {i} qd/v {:.2} q-lo {:.3} hi-q {:.3} target {} contact {:?} leg qd/v {:?}",
                            qd[i] / j.velocity, qq[i] - j.lower, j.upper - qq[i],
                            if q[i] == j.upper { "up" } else { "lo" }, st.foot_contact[i / 3],
                            (0..3).map(|k| (qd[3 * (i / 3) + k] / model.joints[3 * (i / 3) + k].velocity * 100.0).round() / 100.0).collect::<Vec<_>>()
                        );
                    }
                }
            }
            for i in 0..12 {
                out[i % 3].push(qd[i].abs() / model.joints[i].velocity);
            }
        }
    }
    out
}

fn quantile(sorted: &[f64], p: f64) -> f64 {
    sorted[((sorted.len() - 1) as f64 * p).round() as usize]
}

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let numbers: Vec<&String> = args.iter().filter(|a| !a.contains('=')).collect();
    let steps = numbers
        .first()
        .map_or(300, |s| s.parse().expect("steps: an integer"));
    let envs = numbers.get(1).map_or(8, |s| s.parse().expect("envs: an integer"));
    let pairs: Vec<(String, f64)> = args
        .iter()
        .filter_map(|a| a.split_once('='))
        .map(|(k, v)| (k.to_string(), v.parse().expect("name=number")))
        .collect();
    println!("bang-bang targets, {steps} control steps x {envs} robots; settings {pairs:?}");
    println!("| joint model | joint | max |q̇|/v_max | 99 % | > 1.1 v_max |");
    println!("|---|---|---|---|---|");
    for joint_model in [
        JointModel::MultibodyImplicit,
        JointModel::Multibody,
        JointModel::Impulse,
        JointModel::Articulated,
    ] {
        let mut config = match joint_model {
            JointModel::Impulse | JointModel::Multibody => SimConfig {
                joint_model,
                ..SimConfig::impulse_joints()
            },
            _ => SimConfig {
                joint_model,
                ..SimConfig::default()
            },
        };
        for (k, v) in &pairs {
            config
                .set(k, &Value::Float(*v))
                .expect("a declared physics setting");
        }
        if config.control_dt < config.physics_dt {
            config.control_dt = config.physics_dt;
        }
        for (kind, mut r) in KINDS.iter().zip(ratios(&config, steps, envs)) {
            r.sort_by(f64::total_cmp);
            let over = r.iter().filter(|&&x| x > 1.1).count() as f64 / r.len() as f64;
            println!(
                "| {} | {kind} | {:.2} | {:.2} | {:.1} % |",
                joint_model.name(),
                r[r.len() - 1],
                quantile(&r, 0.99),
                100.0 * over
            );
        }
    }
}
