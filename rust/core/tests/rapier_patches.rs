//! The vendored rapier's patches (vendor/README.md) against upstream.
//!
//! Each scheduling patch changes only the order and the SIMD packing of the same joint rows,
//! so a robot stepped with any set of them must follow the upstream trajectory to f32
//! rounding. The limit patches change the limit rows: they must change nothing away from the
//! limits and keep a joint driven into its limit close to it. The patches are switched through
//! a process-wide flag, so the tests of this file (its own test binary) take turns.
use a1posture_core::model::Model;
use a1posture_core::sim::{standing_pose, Robot, SimConfig};
use rapier3d::dynamics::a1posture_patches as patches;
use std::sync::{Mutex, MutexGuard};

/// Held by each test while it switches the patches.
static PATCH_FLAG: Mutex<()> = Mutex::new(());

fn patch_flag() -> MutexGuard<'static, ()> {
    PATCH_FLAG.lock().unwrap_or_else(|e| e.into_inner())
}

/// Base position, base orientation (w, x, y, z) and joint angles after each control step.
type TrajectoryPoint = ([f64; 3], [f64; 4], [f64; 12]);
type Trajectory = Vec<TrajectoryPoint>;

/// 2.5 s from the W1 start: the W1 squat, then an instant roll-like target jump (friction-
/// saturated foot slides), then one hip commanded next to its limit (its limit row in the
/// solve). Longer runs of the last phase turn chaotic: a 1e-7 rad nudge of the targets then
/// moves the base by centimetres, and so does any other rounding. `perturb` (rad) is added
/// to the first thigh target.
fn run(config: &SimConfig, perturb: f64) -> Trajectory {
    let stand = standing_pose();
    let mut robot = Robot::standing(&Model::a1(), config).unwrap();
    let steps = (2.5 / config.control_dt).round() as usize;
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
                q[3] = -0.77;
            }
            q[1] += perturb;
            robot.step(&q).unwrap();
            let s = robot.state();
            (s.base_pos, s.base_quat, s.joint_pos)
        })
        .collect()
}

/// Largest base-position (m), base-attitude (rad) and joint-angle (rad) differences.
fn max_diff(a: &[TrajectoryPoint], b: &[TrajectoryPoint]) -> (f64, f64, f64) {
    let mut out = (0.0f64, 0.0f64, 0.0f64);
    for ((pa, qa, ja), (pb, qb, jb)) in a.iter().zip(b) {
        let dp = (0..3).map(|i| (pa[i] - pb[i]).powi(2)).sum::<f64>().sqrt();
        // Twice the distance of the unit quaternions (q and -q alike): the rotation angle
        // between them for small angles, and well conditioned there (acos of the dot is not).
        let minus = (0..4).map(|i| (qa[i] - qb[i]).powi(2)).sum::<f64>();
        let plus = (0..4).map(|i| (qa[i] + qb[i]).powi(2)).sum::<f64>();
        let dq = 2.0 * minus.min(plus).sqrt();
        let dj = (0..12).map(|i| (ja[i] - jb[i]).abs()).fold(0.0, f64::max);
        out = (out.0.max(dp), out.1.max(dq), out.2.max(dj));
    }
    out
}

#[test]
fn every_patched_solver_path_follows_upstream_rapier_to_f32_rounding() {
    let _flag = patch_flag();
    // rapier's impulse joints, at the setting that holds the fidelity tolerances.
    let config = SimConfig::impulse_joints();
    patches::set_enabled(0);
    let upstream = run(&config, 0.0);
    // The scale of f32 rounding here: upstream again, with the thigh targets moved by 1e-7 rad.
    let nudged = run(&config, 1e-7);
    let (np, nq, nj) = max_diff(&nudged, &upstream);
    let mut report = vec![format!(
        "upstream, targets nudged by 1e-7 rad: base {:.2} um, attitude {:.2} urad, joints {:.2} urad",
        np * 1e6,
        nq * 1e6,
        nj * 1e6
    )];
    let cases = [
        ("all scheduling patches", patches::SCHEDULING),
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
        (
            "all but velocities per joint",
            patches::SCHEDULING & !patches::VELOCITIES_PER_JOINT,
        ),
    ];
    let mut failed = false;
    let mut all_patches = Vec::new();
    let mut runs = Vec::new();
    for (name, mask) in cases {
        patches::set_enabled(mask);
        let patched = run(&config, 0.0);
        let (dp, dq, dj) = max_diff(&patched, &upstream);
        // Another row order within a joint rounds differently: about a micrometre and a few
        // microradians here, like the nudge above. A wrong row shows up as millimetres and
        // milliradians.
        let ok = dp < 20e-6 && dq < 50e-6 && dj < 100e-6;
        failed |= !ok;
        report.push(format!(
            "{name}: base {:.2} um, attitude {:.2} urad, joints {:.2} urad{}",
            dp * 1e6,
            dq * 1e6,
            dj * 1e6,
            if ok { "" } else { "  <- FAILED" }
        ));
        if mask == patches::VELOCITIES_PER_JOINT {
            // Without SIMD chunks the per-joint gather does exactly upstream's arithmetic.
            failed |= patched != upstream;
        }
        if mask == patches::SCHEDULING {
            all_patches = patched.clone();
        }
        runs.push(patched);
    }
    report.push(format!(
        "the chunk-filling coloring changes the trajectory bitwise: {}",
        runs[2] != runs[3]
    ));
    patches::set_enabled(patches::ALL);
    let report = report.join("\n");
    eprintln!("{report}");
    assert!(
        !failed,
        "a patched path left upstream rapier's trajectory:\n{report}"
    );
    // Otherwise the patches are not in use and the comparison above proves nothing.
    assert!(
        all_patches != upstream,
        "the patched run is upstream's, bit for bit"
    );
}

#[test]
fn limit_patches_change_nothing_unless_a_joint_would_pass_its_limit() {
    let _flag = patch_flag();
    // The scenario above ends with a hip held next to its limit: the limit is handed to the
    // solver and its speculative row is built every substep, but the joint does not close the
    // gap, so the row's impulse stays zero and the trajectory must be upstream's bit for bit.
    let config = SimConfig::impulse_joints();
    patches::set_enabled(patches::SCHEDULING);
    let upstream_limits = run(&config, 0.0);
    patches::set_enabled(patches::ALL);
    let patched = run(&config, 0.0);
    patches::set_enabled(patches::ALL);
    let (dp, dq, dj) = max_diff(&patched, &upstream_limits);
    assert!(
        patched == upstream_limits,
        "the limit patches changed a trajectory that never reaches a limit: base {:.2} um, \
         attitude {:.2} urad, joints {:.2} urad",
        dp * 1e6,
        dq * 1e6,
        dj * 1e6
    );
}

/// Largest excursion past a limit per joint kind (hip, thigh, calf), rad, over 10 s of
/// targets jumping between the lower and the upper limit every `hold` control steps, from
/// the W1 stand (benchmarks/limit_overshoot.py).
fn bang_bang_overshoot(config: &SimConfig, hold: usize) -> [f64; 3] {
    let model = Model::a1();
    let lower: Vec<f64> = model.joints.iter().map(|j| j.lower).collect();
    let upper: Vec<f64> = model.joints.iter().map(|j| j.upper).collect();
    let mut robot = Robot::standing(&model, config).unwrap();
    let mut worst = [0.0f64; 3];
    for k in 0..(10.0 / config.control_dt).round() as usize {
        let up = (k / hold).is_multiple_of(2);
        let targets: [f64; 12] = std::array::from_fn(|i| if up { upper[i] } else { lower[i] });
        robot.step(&targets).unwrap();
        let (q, _) = robot.joint_state();
        for i in 0..12 {
            let past = (q[i] - upper[i]).max(lower[i] - q[i]).max(0.0);
            worst[i % 3] = worst[i % 3].max(past);
        }
    }
    worst
}

#[test]
fn limit_overshoot_under_bang_bang_targets_stays_within_mujoco_rigid() {
    let _flag = patch_flag();
    // MuJoCo's worst overshoot per joint kind (hip, thigh, calf), rad, in the rigid fidelity
    // setting with MuJoCo's default limit softness and the physics default's rotor inertia and
    // torque-speed curve: benchmarks/limit_overshoot.py, MuJoCo 4.2.0, 2026-12-25
    // (docs/robustness.md).
    const MUJOCO_RIGID: [(usize, [f64; 3]); 4] = [
        (2, [0.000, 0.000, 0.000]),
        (5, [0.094, 0.000, 0.062]),
        (10, [0.149, 0.059, 0.102]),
        (20, [0.110, 0.112, 0.154]),
    ];
    // Below what the comparison resolves: MuJoCo's zeros are its limits' softness at work.
    const ALLOWANCE: f64 = 0.005;
    let mut report = Vec::new();
    let mut failed = false;
    // The impulse joints and the default (the multibody with its motors in its dynamics).
    for config in [SimConfig::impulse_joints(), SimConfig::default()] {
        for (hold, mujoco) in MUJOCO_RIGID {
            patches::set_enabled(patches::SCHEDULING);
            let upstream_limits = bang_bang_overshoot(&config, hold);
            patches::set_enabled(patches::ALL);
            let patched = bang_bang_overshoot(&config, hold);
            let ok = (0..3).all(|k| patched[k] <= mujoco[k] + ALLOWANCE);
            failed |= !ok;
            report.push(format!(
                "{} hold {hold}: patched {patched:.3?}, upstream limit rows {upstream_limits:.3?}, \
                 MuJoCo {mujoco:.3?}{}",
                config.joint_model.name(),
                if ok { "" } else { "  <- FAILED" }
            ));
        }
    }
    patches::set_enabled(patches::ALL);
    let report = report.join("\n");
    eprintln!("{report}");
    assert!(!failed, "a joint kind overshot more than MuJoCo's:\n{report}");
}

#[test]
fn the_tree_factorisation_follows_the_dense_cholesky_to_f32_rounding() {
    let _flag = patch_flag();
    // The default's joint model: one multibody with its motors in its dynamics. Without the
    // rotor inertia and the torque-speed curve: with them this scenario's target jumps are
    // sensitive well beyond f32 rounding (the dense factorisation with its targets nudged by
    // 1e-7 rad moves the joints 0.1-0.35 mrad), and this test is about the factorisation.
    let config = SimConfig {
        torque_speed_curve: false,
        armature: 0.0,
        ..SimConfig::default()
    };
    patches::set_enabled(patches::ALL & !patches::TREE_FACTOR);
    let dense = run(&config, 0.0);
    let nudged = run(&config, 1e-7);
    patches::set_enabled(patches::ALL);
    let tree = run(&config, 0.0);
    let (np, nq, nj) = max_diff(&nudged, &dense);
    let (dp, dq, dj) = max_diff(&tree, &dense);
    eprintln!(
        "tree factor vs dense Cholesky: base {:.2} µm, attitude {:.2} µrad, joints {:.2} µrad \
         (dense with targets nudged by 1e-7 rad: {:.2} µm, {:.2} µrad, {:.2} µrad)",
        dp * 1e6,
        dq * 1e6,
        dj * 1e6,
        np * 1e6,
        nq * 1e6,
        nj * 1e6
    );
    assert!(
        dp < 20e-6 && dq < 50e-6 && dj < 100e-6,
        "tree factor moved the trajectory: {dp:.3e} m, {dq:.3e} rad, {dj:.3e} rad"
    );
}
