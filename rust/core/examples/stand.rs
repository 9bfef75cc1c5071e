//! Prints the F1 static stand and the W1 squat trajectories (height, tilt, drift) and times W1.
//!
//!     cargo run --release -p a1posture-core --example stand -- [physics_dt] [solver_iters] [pgs_iters]
use a1posture_core::model::Model;
use a1posture_core::sim::{standing_pose, Robot, SimConfig};
use nalgebra::UnitQuaternion;
use std::time::Instant;

fn main() {
    let args: Vec<f64> = std::env::args().skip(1).map(|a| a.parse().unwrap()).collect();
    let mut cfg = SimConfig::default();
    if let Some(&dt) = args.first() {
        cfg.physics_dt = dt;
    }
    if let Some(&n) = args.get(1) {
        cfg.solver_iterations = n as usize;
    }
    if let Some(&n) = args.get(2) {
        cfg.pgs_iterations = n as usize;
    }
    let model = Model::a1();
    let stand = standing_pose();
    for scenario in ["F1", "W1"] {
        let mut robot = Robot::standing(&model, &cfg).unwrap();
        let steps = if scenario == "F1" { 250 } else { 1000 };
        let t0 = Instant::now();
        let (mut hmin, mut hmax, mut tilt) = (f64::MAX, f64::MIN, 0.0f64);
        for k in 0..steps {
            let t = k as f64 * cfg.control_dt;
            let mut q = stand;
            if scenario == "W1" {
                for leg in 0..4 {
                    q[3 * leg + 1] += 0.1 * (2.0 * std::f64::consts::PI * 0.5 * t).sin();
                }
            }
            robot.step(&q).unwrap();
            let s = robot.state();
            if k >= 50 {
                hmin = hmin.min(s.base_pos[2]);
                hmax = hmax.max(s.base_pos[2]);
                let [w, x, y, z] = s.base_quat;
                let rot = UnitQuaternion::from_quaternion(nalgebra::Quaternion::new(w, x, y, z));
                let (r, p, _) = rot.euler_angles();
                tilt = tilt.max(r.abs()).max(p.abs());
            }
            if k % 50 == 49 && scenario == "F1" {
                println!(
                    "{scenario} t={:.2} pos={:?} q_fr={:?} contact={:?}",
                    t + cfg.control_dt,
                    s.base_pos.map(|v| (v * 1e4).round() / 1e4),
                    [
                        s.joint_pos[0] - stand[0],
                        s.joint_pos[1] - stand[1],
                        s.joint_pos[2] - stand[2]
                    ]
                    .map(|v| (v * 1e4).round() / 1e4),
                    s.foot_contact
                );
            }
        }
        let el = t0.elapsed().as_secs_f64();
        let s = robot.state();
        println!(
            "{scenario}: height band {hmin:.4}-{hmax:.4} tilt {tilt:.4} drift ({:.4}, {:.4}) steps/s {:.0}",
            s.base_pos[0],
            s.base_pos[1],
            steps as f64 / el
        );
    }
}
