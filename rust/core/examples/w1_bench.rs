//! W1 throughput of one robot on one thread, the core alone (no Python): median of repeats.
//!
//!     cargo run --release -p a1posture-core --example w1_bench -- [steps] [repeats] [joint_model [solver_iterations [pgs_iterations]]]
//!
//! Without the optional settings, the default `SimConfig`; `impulse` (and `multibody`) start
//! from `SimConfig::impulse_joints()`, the setting calibrated for rapier's impulse joints.
//! `W1_PREDICTION=<metres>` sets the contact prediction.
use a1posture_core::model::Model;
use a1posture_core::sim::{standing_pose, JointModel, Robot, RobotState, SimConfig};
use std::time::Instant;

fn main() {
    let raw: Vec<String> = std::env::args().skip(1).collect();
    let int = |i: usize, default: usize| raw.get(i).map(|a| a.parse().expect("integer")).unwrap_or(default);
    let steps = int(0, 5000);
    let repeats = int(1, 5);
    let mut cfg = SimConfig::default();
    if let Some(name) = raw.get(2) {
        let joint_model = JointModel::parse(name).expect("joint model");
        if matches!(joint_model, JointModel::Impulse | JointModel::Multibody) {
            cfg = SimConfig::impulse_joints();
        }
        cfg.joint_model = joint_model;
        cfg.solver_iterations = int(3, cfg.solver_iterations);
        cfg.pgs_iterations = int(4, cfg.pgs_iterations);
    }
    if let Ok(p) = std::env::var("W1_PREDICTION") {
        cfg.contact_prediction = p.parse().expect("metres");
    }
    let model = Model::a1();
    let stand = standing_pose();
    let mut rates = Vec::new();
    for _ in 0..repeats {
        let mut robot = Robot::standing(&model, &cfg).unwrap();
        let mut state = RobotState::default();
        let t0 = Instant::now();
        for k in 0..steps {
            let t = k as f64 * cfg.control_dt;
            let mut q = stand;
            for leg in 0..4 {
                q[3 * leg + 1] += 0.1 * (std::f64::consts::PI * t).sin();
            }
            robot.step(&q).unwrap();
            robot.write_state(&mut state);
        }
        rates.push(steps as f64 / t0.elapsed().as_secs_f64());
    }
    rates.sort_by(f64::total_cmp);
    println!(
        "W1 one env one thread: median {:.0} env steps/s over {repeats} x {steps} steps (all: {rates:.0?})",
        rates[repeats / 2]
    );
}
