//! W1 throughput of one robot on one thread, the core alone (no Python): median of repeats.
//!
//!     cargo run --release -p a1posture-core --example w1_bench -- [steps] [repeats]
use a1posture_core::model::Model;
use a1posture_core::sim::{standing_pose, Robot, RobotState, SimConfig};
use nalgebra::UnitQuaternion;
use std::time::Instant;

fn main() {
    let args: Vec<usize> = std::env::args()
        .skip(1)
        .map(|a| a.parse().expect("integer"))
        .collect();
    let steps = args.first().copied().unwrap_or(5000);
    let repeats = args.get(1).copied().unwrap_or(5);
    let model = Model::a1();
    let cfg = SimConfig::default();
    let stand = standing_pose();
    let mut rates = Vec::new();
    for _ in 0..repeats {
        let mut robot =
            Robot::new(&model, &cfg, [0.0, 0.0, 0.32], UnitQuaternion::identity(), &stand).unwrap();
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
