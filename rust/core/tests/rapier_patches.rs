//! The vendored rapier's scheduling patches (vendor/README.md) against upstream's scalar path.
//!
//! Each patch changes only the order and the SIMD packing of the same joint rows, so a robot
//! stepped with any set of patches must follow the upstream trajectory to f32 rounding. The
//! patches are switched through a process-wide flag, so this file holds one test (its own
//! test binary, no other test shares the flag).
use a1posture_core::model::Model;
use a1posture_core::sim::{standing_pose, Robot, SimConfig};
use nalgebra::UnitQuaternion;
use rapier3d::dynamics::a1posture_patches as patches;

/// Base position, base orientation (w, x, y, z) and joint angles after each control step.
type Trajectory = Vec<([f64; 3], [f64; 4], [f64; 12])>;

/// 3 s from the W1 start: the W1 squat, then an instant roll-like target jump (friction-
/// saturated foot slides), then one hip commanded next to its limit (the limit row on).
fn run(config: &SimConfig) -> Trajectory {
    let stand = standing_pose();
    let mut robot = Robot::new(
        &Model::a1(),
        config,
        [0.0, 0.0, 0.32],
        UnitQuaternion::identity(),
        &stand,
    )
    .unwrap();
    let steps = (3.0 / config.control_dt).round() as usize;
    (0..steps)
        .map(|k| {
            let t = k as f64 * config.control_dt;
            let mut q = stand;
            for leg in 0..4 {
                q[3 * leg + 1] += 0.1 * (std::f64::consts::PI * t).sin();
            }
            if t >= 1.0 {
                q[0] += 0.25;
                q[6] += 0.25;
                q[4] -= 0.2;
            }
            if t >= 2.0 {
                q[3] = -0.79;
            }
            robot.step(&q).unwrap();
            let s = robot.state();
            (s.base_pos, s.base_quat, s.joint_pos)
        })
        .collect()
}

/// Largest base-position (m), base-attitude (rad) and joint-angle (rad) differences.
fn max_diff(a: &Trajectory, b: &Trajectory) -> (f64, f64, f64) {
    let mut out = (0.0f64, 0.0f64, 0.0f64);
    for ((pa, qa, ja), (pb, qb, jb)) in a.iter().zip(b) {
        let dp = (0..3).map(|i| (pa[i] - pb[i]).powi(2)).sum::<f64>().sqrt();
        let dot = (0..4).map(|i| qa[i] * qb[i]).sum::<f64>().abs().min(1.0);
        let dq = 2.0 * dot.acos();
        let dj = (0..12).map(|i| (ja[i] - jb[i]).abs()).fold(0.0, f64::max);
        out = (out.0.max(dp), out.1.max(dq), out.2.max(dj));
    }
    out
}

#[test]
fn every_patched_solver_path_follows_upstream_rapier_to_f32_rounding() {
    let config = SimConfig::default();
    patches::set_enabled(0);
    let upstream = run(&config);
    let cases = [
        ("all patches", patches::ALL),
        ("wide revolute motor rows", patches::WIDE_REVOLUTE_MOTOR),
        (
            "+ small colors in SIMD chunks",
            patches::WIDE_REVOLUTE_MOTOR | patches::SMALL_COLORS_SIMD,
        ),
        (
            "+ chunk-filling coloring",
            patches::WIDE_REVOLUTE_MOTOR | patches::SMALL_COLORS_SIMD | patches::SIMD_AWARE_COLORING,
        ),
        ("velocities per joint alone", patches::VELOCITIES_PER_JOINT),
        ("all but velocities per joint", patches::ALL & !patches::VELOCITIES_PER_JOINT),
    ];
    let mut report = Vec::new();
    for (name, mask) in cases {
        patches::set_enabled(mask);
        let patched = run(&config);
        let (dp, dq, dj) = max_diff(&patched, &upstream);
        report.push(format!(
            "{name}: base {:.2} um, attitude {:.2} urad, joints {:.2} urad",
            dp * 1e6,
            dq * 1e6,
            dj * 1e6
        ));
        // f32 rounding from another row order within a joint, grown over 150 steps with
        // friction-saturated slides: a few µm / µrad (docs: F1–F3 differ by ≤ 1.7 µm and
        // 1.4 µrad). A wrong row shows up as millimetres and milliradians.
        assert!(
            dp < 20e-6 && dq < 20e-6 && dj < 200e-6,
            "{name} left upstream rapier's trajectory:\n{}",
            report.join("\n")
        );
    }
    patches::set_enabled(patches::ALL);
    eprintln!("{}", report.join("\n"));
}
