//! Each randomisation acts, and acts as declared: payload sag against the PD prediction,
//! latency in whole substeps, fixed ranges bit-identical to nominal, the same draws across
//! thread counts, noise within its scale, pushes on schedule.

#![allow(clippy::needless_range_loop)]

use a1posture_core::batch::EnvBatch;
use a1posture_core::kinematics::{Kinematics, Leg};
use a1posture_core::model::Model;
use a1posture_core::sim::{standing_pose, Actuators, Robot, SimConfig};
use a1posture_core::spec::Value;
use a1posture_core::task::{Env, StepInfo, TaskConfig, OBS_DIM};
use nalgebra::UnitQuaternion;

fn pairs(p: &[(&str, Value)]) -> Vec<(String, Value)> {
    p.iter().map(|(n, v)| (n.to_string(), v.clone())).collect()
}

fn env(p: &[(&str, Value)]) -> Env {
    let mut all = pairs(&[("residual", Value::Bool(true))]);
    all.extend(pairs(p));
    Env::new(&Model::a1(), TaskConfig::from_pairs(&all).unwrap()).unwrap()
}

fn range(lo: f64, hi: f64) -> Value {
    Value::Range(lo, hi)
}

/// Holds the nominal posture for `steps` with the IK controller; returns the info of each step.
fn hold(env: &mut Env, seed: u64, steps: usize) -> Vec<StepInfo> {
    let nominal = env.kinematics().nominal_posture().to_array();
    env.reset(Some(seed), Some(vec![nominal; steps])).unwrap();
    let mut info = StepInfo::default();
    (0..steps)
        .map(|_| {
            let r = env.step(&[0.0; 12], &mut info).unwrap();
            assert!(!r.terminated, "fell while holding");
            info
        })
        .collect()
}

/// A random-command episode's bits: observations and states.
fn trace(env: &mut Env, seed: u64, steps: usize) -> Vec<u64> {
    env.reset(Some(seed), None).unwrap();
    let mut info = StepInfo::default();
    let mut obs = vec![0.0f32; OBS_DIM];
    let mut out = Vec::new();
    for _ in 0..steps {
        env.step(&[0.0; 12], &mut info).unwrap();
        env.write_observation(&mut obs);
        out.extend(obs.iter().map(|v| v.to_bits() as u64));
        out.extend(env.state().base_pos.iter().map(|v| v.to_bits()));
    }
    out
}

#[test]
fn ranges_of_one_nominal_value_reproduce_the_nominal_episode_bit_for_bit() {
    let nominal = trace(&mut env(&[]), 5, 300);
    let fixed = trace(
        &mut env(&[
            ("friction_scale", range(1.0, 1.0)),
            ("payload_mass", range(0.0, 0.0)),
            ("payload_offset", range(0.03, 0.03)),
            ("link_mass_scale", range(1.0, 1.0)),
            ("gain_scale", range(1.0, 1.0)),
            ("torque_limit_scale", range(1.0, 1.0)),
            ("joint_damping", range(0.0, 0.0)),
            ("encoder_bias", range(0.0, 0.0)),
            ("latency", range(0.0, 0.0)),
            ("push_velocity", range(0.0, 0.0)),
            ("randomize", Value::Str("nominal".into())),
        ]),
        5,
        300,
    );
    assert_eq!(nominal, fixed);
}

#[test]
fn observation_noise_changes_the_observation_only_within_its_scale() {
    let scales = [
        ("noise_gravity", 0.05),
        ("noise_yaw_error", 0.01),
        ("noise_angular_velocity", 0.2),
        ("noise_joint_pos", 0.01),
        ("noise_joint_vel", 1.5),
    ];
    let p: Vec<_> = scales.iter().map(|(n, s)| (*n, Value::Float(*s))).collect();
    let mut noisy = env(&p);
    let mut clean = env(&[]);
    for e in [&mut noisy, &mut clean] {
        e.reset(Some(3), None).unwrap();
    }
    let (mut a, mut b) = (StepInfo::default(), StepInfo::default());
    let (mut obs, mut free) = (vec![0.0f32; OBS_DIM], vec![0.0f32; OBS_DIM]);
    let mut joint_vel_noise = Vec::new();
    for _ in 0..200 {
        noisy.step(&[0.0; 12], &mut a).unwrap();
        clean.step(&[0.0; 12], &mut b).unwrap();
        assert_eq!(noisy.state(), clean.state(), "noise must not touch the physics");
        noisy.write_observation(&mut obs);
        noisy.write_clean_observation(&mut free);
        let f64_free: Vec<f64> = free.iter().map(|&v| v as f64).collect();
        assert_eq!(a.observation_clean.to_vec(), f64_free);
        // Segments in order: command 4, gravity 3, yaw 1, angvel 3, height 1, joints 12, 12, prev 12.
        // The noise is on the sensors: the attitude's tilt about two axes moves the gravity
        // direction by at most √2 · 0.05; the height estimate carries the noise of the joint
        // angles and the attitude it is computed from.
        let bounds = [
            (0..4, 0.0),
            (4..7, 0.05 * std::f64::consts::SQRT_2),
            (7..8, 0.01 + 0.05), // the turn, and the tilt seen as yaw when the trunk leans
            (8..11, 0.2),
            (11..12, 0.02),
            (12..24, 0.01),
            (24..36, 1.5),
            (36..48, 0.0),
        ];
        for (r, s) in bounds {
            for k in r {
                let n = (obs[k] - free[k]).abs() as f64;
                assert!(n <= s * 1.0001 + 1e-6, "slot {k}: noise {n} over scale {s}");
                if s == 0.0 {
                    assert_eq!(obs[k], free[k], "slot {k} has no noise");
                }
            }
        }
        joint_vel_noise.extend((24..36).map(|k| (obs[k] - free[k]) as f64));
    }
    // Uniform in ±1.5: standard deviation 1.5/√3 = 0.866.
    let n = joint_vel_noise.len() as f64;
    let mean = joint_vel_noise.iter().sum::<f64>() / n;
    let sd = (joint_vel_noise.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / n).sqrt();
    assert!(
        mean.abs() < 0.05 && (sd - 0.866).abs() < 0.05,
        "mean {mean}, sd {sd}"
    );

    let mut gauss = env(&[
        ("noise_joint_vel", Value::Float(1.5)),
        ("noise_distribution", Value::Str("gaussian".into())),
    ]);
    gauss.reset(Some(3), None).unwrap();
    let mut draws = Vec::new();
    for _ in 0..200 {
        gauss.step(&[0.0; 12], &mut a).unwrap();
        gauss.write_observation(&mut obs);
        gauss.write_clean_observation(&mut free);
        draws.extend((24..36).map(|k| (obs[k] - free[k]) as f64));
    }
    let sd = (draws.iter().map(|v| v * v).sum::<f64>() / draws.len() as f64).sqrt();
    assert!((sd - 1.5).abs() < 0.1, "gaussian sd {sd}");
    assert!(
        draws.iter().any(|v| v.abs() > 1.5),
        "a gaussian goes past one sigma"
    );
}

/// Vertical compliance of the four legs at the nominal stance, m/N per leg: `Σ (∂z/∂q)² / kp`.
fn leg_compliance(kin: &Kinematics, q: &[f64; 12], kp: f64) -> [f64; 4] {
    std::array::from_fn(|i| {
        let leg = Leg::ALL[i];
        let q3 = [q[3 * i], q[3 * i + 1], q[3 * i + 2]];
        let z = |q3: [f64; 3]| kin.leg_fk(leg, q3).z;
        (0..3)
            .map(|k| {
                let h = 1e-6;
                let (mut a, mut b) = (q3, q3);
                a[k] += h;
                b[k] -= h;
                ((z(a) - z(b)) / (2.0 * h)).powi(2)
            })
            .sum::<f64>()
            / kp
    })
}

#[test]
fn a_payload_lowers_the_stand_by_what_the_pd_gains_predict() {
    let settle = 150;
    let base = hold(&mut env(&[]), 0, settle);
    let loaded = hold(&mut env(&[("payload_mass", range(3.0, 3.0))]), 0, settle);
    let height = |infos: &[StepInfo]| {
        let tail = &infos[infos.len() - 25..];
        tail.iter().map(|i| i.posture[3]).sum::<f64>() / tail.len() as f64
    };
    let sag = height(&base) - height(&loaded);
    // 3 kg more weight shared by four legs, each deflecting by compliance × force.
    let kin = Kinematics::a1();
    let q = kin.posture_ik(&kin.nominal_posture()).0;
    let c = leg_compliance(&kin, &q, SimConfig::default().kp);
    let predicted = c.iter().sum::<f64>() / 4.0 * 3.0 * 9.81 / 4.0;
    println!(
        "payload 3 kg: sag {:.2} mm, PD prediction {:.2} mm",
        sag * 1e3,
        predicted * 1e3
    );
    assert!(
        (sag - predicted).abs() < 1.0e-3,
        "sag {sag} m against the PD prediction {predicted} m"
    );
    let mut e = env(&[
        ("payload_mass", range(3.0, 3.0)),
        ("payload_offset", range(0.05, 0.05)),
    ]);
    e.reset(Some(0), None).unwrap();
    let p = e.episode_params();
    assert_eq!(
        (p.payload_mass, p.payload_position[0], p.payload_position[1]),
        (3.0, 0.05, 0.05)
    );
    let trunk = &e.robot().model().links[0].inertial;
    let nominal_trunk = Model::a1().links[0].inertial;
    assert!((trunk.mass - nominal_trunk.mass - 3.0).abs() < 1e-12);
    assert!(
        trunk.com.x > nominal_trunk.com.x + 0.01,
        "the payload moves the trunk's centre of mass"
    );
}

#[test]
fn gain_mass_and_torque_scales_act_on_the_robot() {
    let settle = 150;
    let height = |p: &[(&str, Value)]| {
        let infos = hold(&mut env(p), 0, settle);
        infos[settle - 25..].iter().map(|i| i.posture[3]).sum::<f64>() / 25.0
    };
    let nominal = height(&[]);
    let soft = height(&[("gain_scale", range(0.5, 0.5))]);
    let heavy = height(&[("link_mass_scale", range(1.3, 1.3))]);
    // Half the stiffness doubles the PD sag under the same weight (14 mm nominal).
    assert!(nominal - soft > 0.008, "gain x0.5: {nominal} -> {soft}");
    assert!(nominal - heavy > 0.002, "mass x1.3: {nominal} -> {heavy}");

    let mut e = env(&[("torque_limit_scale", range(0.2, 0.2))]);
    let nominal_posture = e.kinematics().nominal_posture().to_array();
    e.reset(Some(0), Some(vec![nominal_posture; 100])).unwrap();
    let efforts = Model::a1().efforts();
    let mut info = StepInfo::default();
    for _ in 0..5 {
        e.step(&[0.0; 12], &mut info).unwrap();
    }
    for i in 0..12 {
        assert!(info.joint_torque[i].abs() <= 0.2 * efforts[i] + 1e-9);
    }
    assert_eq!(e.robot().model().joints[2].effort, 0.2 * efforts[2]);
}

#[test]
fn joint_damping_and_friction_slow_a_joint_down() {
    // A hip swinging freely with the robot held in the air would need a fixture; a standing
    // robot's hip stepped by 0.2 rad shows both well enough.
    let swing = |act: &Actuators| {
        let model = Model::a1();
        let c = SimConfig::default();
        let stand = standing_pose();
        let mut r = Robot::with_actuators(
            &model,
            &c,
            [0.0, 0.0, 0.6],
            UnitQuaternion::identity(),
            &stand,
            act,
        )
        .unwrap();
        let mut t = stand;
        t[0] += 0.3;
        r.step(&t).unwrap();
        r.step(&t).unwrap();
        r.joint_state().0[0] - stand[0]
    };
    let c = SimConfig::default();
    let nominal = Actuators::nominal(&c);
    let free = swing(&nominal);
    let mut damped = nominal;
    damped.kd = [c.kd + 3.0; 12];
    let mut rubbing = nominal;
    rubbing.friction = [9.0; 12];
    let (d, f) = (swing(&damped), swing(&rubbing));
    println!("hip after 40 ms in the air: free {free:.4}, damped {d:.4}, friction {f:.4} rad");
    assert!(free > 0.05, "{free}");
    assert!(d < 0.8 * free, "damping: {d} vs {free}");
    // 9 N·m of friction against 18 N·m of PD torque: about half the swing.
    assert!(f < 0.7 * free, "friction: {f} vs {free}");
}

#[test]
fn latency_delays_the_targets_by_whole_substeps() {
    let model = Model::a1();
    // One solver substep per control step: a delay of k substeps is k control steps.
    let fine = SimConfig {
        physics_dt: 0.0025,
        control_dt: 0.0025,
        solver_iterations: 1,
        ..SimConfig::default()
    };
    let stand = standing_pose();
    let mut moved = stand;
    moved[1] += 0.3;
    let run = |c: &SimConfig, delay: usize, change_at: usize, steps: usize| {
        let mut act = Actuators::nominal(c);
        act.delay_substeps = delay;
        let mut r = Robot::with_actuators(
            &model,
            c,
            [0.0, 0.0, 0.6],
            UnitQuaternion::identity(),
            &stand,
            &act,
        )
        .unwrap();
        (0..steps)
            .map(|t| {
                r.step(if t >= change_at { &moved } else { &stand }).unwrap();
                r.joint_state().0[1]
            })
            .collect::<Vec<_>>()
    };
    for k in [1usize, 3] {
        let delayed = run(&fine, k, 10, 40);
        let later = run(&fine, 0, 10 + k, 40);
        // Still at the old target for exactly k steps after the change, then the same motion
        // as a change issued k steps later, bit for bit.
        assert_eq!(delayed, later, "delay {k}");
        let unchanged = run(&fine, 0, usize::MAX, 40);
        assert_eq!(
            delayed[..10 + k],
            unchanged[..10 + k],
            "delay {k}: nothing moves before"
        );
        assert!(
            (delayed[10 + k] - unchanged[10 + k]).abs() > 1e-4,
            "delay {k}: moves at substep {k}"
        );
    }
    // 8 substeps a step (the impulse-joint setting). A delay of 8 is one control step,
    // exactly; 3 splits the step and lands between 0 and 8.
    let c = SimConfig::impulse_joints();
    let d8 = run(&c, 8, 5, 20);
    let later = run(&c, 0, 6, 20);
    assert_eq!(d8, later);
    let (d0, d3) = (run(&c, 0, 5, 20), run(&c, 3, 5, 20));
    let first = |v: &[f64]| v[5] - v[4];
    assert!(
        first(&d0) > first(&d3) && first(&d3) > first(&d8),
        "{} {} {}",
        first(&d0),
        first(&d3),
        first(&d8)
    );
}

#[test]
fn latency_setting_rounds_to_substeps_and_is_reported() {
    let mut e = env(&[("latency", range(0.01, 0.01))]);
    e.reset(Some(0), None).unwrap();
    // The default physics: 4 substeps of 5 ms a control step.
    assert_eq!(e.episode_params().latency_substeps, 2);
    assert!((e.episode_params().latency[0] - 0.01).abs() < 1e-12);
    assert_eq!(e.robot().actuators().delay_substeps, 2);
    let mut seen = std::collections::BTreeSet::new();
    let mut e = env(&[("latency", range(0.0, 0.01))]);
    for s in 0..60 {
        e.reset(Some(s), None).unwrap();
        seen.insert(e.episode_params().latency_substeps);
    }
    assert_eq!(seen.into_iter().collect::<Vec<_>>(), vec![0, 1, 2]);
}

#[test]
fn encoder_bias_shifts_what_the_robot_measures_and_where_it_stands() {
    let bias = 0.05;
    let mut e = env(&[("encoder_bias", range(bias, bias))]);
    let infos = hold(&mut e, 0, 100);
    let mut obs = vec![0.0f32; OBS_DIM];
    e.write_observation(&mut obs);
    let clean = infos.last().unwrap().observation_clean;
    for k in 12..24 {
        assert!(((obs[k] as f64 - clean[k]) - bias).abs() < 1e-6, "slot {k}");
    }
    // The PD loop holds the measured angle at the target: the true angle sits `bias` lower.
    let nominal = hold(&mut env(&[]), 0, 100);
    let _ = nominal;
    let q = e.state().joint_pos;
    let mut reference = env(&[]);
    hold(&mut reference, 0, 100);
    let q0 = reference.state().joint_pos;
    let shift: f64 = (0..12).map(|i| q0[i] - q[i]).sum::<f64>() / 12.0;
    assert!((shift - bias).abs() < 0.02, "mean shift {shift}");
}

#[test]
fn friction_scale_sets_the_episode_friction() {
    let mut e = env(&[("friction_scale", range(0.4, 1.25))]);
    let mut seen = Vec::new();
    for s in 0..20 {
        e.reset(Some(s), None).unwrap();
        let f = e.episode_params().friction;
        assert!((0.4..=1.25).contains(&f));
        assert_eq!(e.robot().config().friction, f);
        seen.push(f);
    }
    assert!(
        seen.iter().any(|&f| f < 0.6) && seen.iter().any(|&f| f > 1.05),
        "{seen:?}"
    );
    // On ice a fast yaw slides the feet further than on the nominal floor.
    let slip = |p: &[(&str, Value)]| {
        let mut e = env(&p
            .iter()
            .cloned()
            .chain([("command_filter", Value::Str("none".into()))])
            .collect::<Vec<_>>());
        let kin = e.kinematics().clone();
        let mut rows = vec![kin.nominal_posture().to_array(); 30];
        let mut turned = kin.nominal_posture().to_array();
        turned[2] = 0.4;
        rows.extend(vec![turned; 50]);
        e.reset(Some(0), Some(rows)).unwrap();
        let mut info = StepInfo::default();
        (0..80)
            .map(|_| {
                e.step(&[0.0; 12], &mut info).unwrap();
                info.foot_slip.iter().sum::<f64>()
            })
            .sum::<f64>()
    };
    let (grippy, icy) = (slip(&[]), slip(&[("friction_scale", range(0.1, 0.1))]));
    assert!(icy > 1.5 * grippy, "slip {grippy} -> {icy}");
}

#[test]
fn pushes_kick_the_trunk_on_their_schedule() {
    let mut e = env(&[
        ("push_velocity", range(0.5, 0.5)),
        ("push_interval", range(1.0, 1.0)),
    ]);
    let nominal = e.kinematics().nominal_posture().to_array();
    e.reset(Some(0), Some(vec![nominal; 260])).unwrap();
    let mut info = StepInfo::default();
    let mut pushes = Vec::new();
    for t in 0..260 {
        let before = e.state().base_linvel;
        e.step(&[0.0; 12], &mut info).unwrap();
        if info.pushed {
            let v = info.push_velocity;
            assert!(((v[0] * v[0] + v[1] * v[1]).sqrt() - 0.5).abs() < 1e-12);
            let after = e.state().base_linvel;
            let dv = [(after[0] - before[0]), (after[1] - before[1])];
            // The kick is along the push (friction takes some back within the step).
            assert!(dv[0] * v[0] + dv[1] * v[1] > 0.5 * 0.25 * 0.5, "{dv:?} vs {v:?}");
            pushes.push(t);
        }
    }
    assert_eq!(pushes, vec![50, 100, 150, 200, 250]);
}

#[test]
fn the_same_seeds_draw_the_same_episodes_on_any_number_of_threads() {
    let config = TaskConfig::from_pairs(&pairs(&[
        ("residual", Value::Bool(true)),
        ("randomize", Value::Str("robust".into())),
    ]))
    .unwrap();
    let run = |threads| {
        let mut b = EnvBatch::new(&Model::a1(), config, 6, Some(threads), 0).unwrap();
        b.reset(Some(11), None).unwrap();
        let params: Vec<_> = b.envs().iter().map(|e| *e.episode_params()).collect();
        for _ in 0..60 {
            b.step(&[0.0; 72], false, None, None).unwrap();
        }
        (params, b.obs.clone())
    };
    let (p1, o1) = run(1);
    let (p2, o2) = run(2);
    assert_eq!(p1, p2);
    assert_eq!(o1, o2);
    assert_ne!(p1[0], p1[1], "envs draw their own values");
    assert!(p1.iter().all(|p| (0.0..=3.0).contains(&p.payload_mass)));
}

#[test]
fn the_robust_preset_sets_its_ranges_and_given_settings_override_it() {
    let c = TaskConfig::from_pairs(&pairs(&[
        ("randomize", Value::Str("robust".into())),
        ("payload_mass", range(1.0, 2.0)),
    ]))
    .unwrap();
    assert_eq!(c.randomize.payload_mass.lo, 1.0);
    assert_eq!(c.randomize.friction_scale.lo, 0.4);
    assert_eq!(c.randomize.noise_joint_vel, 1.5);
    // Order does not matter: the preset is applied first.
    let d = TaskConfig::from_pairs(&pairs(&[
        ("payload_mass", range(1.0, 2.0)),
        ("randomize", Value::Str("robust".into())),
    ]))
    .unwrap();
    assert_eq!(c, d);
    assert!(TaskConfig::from_pairs(&pairs(&[("payload_mass", range(2.0, 1.0))])).is_err());
}

#[test]
fn nominal_fraction_mixes_exact_nominal_episodes_among_the_randomised_ones() {
    let robust = [("randomize", Value::Str("robust".into()))];
    let mut mixed_p = robust.to_vec();
    mixed_p.push(("nominal_fraction", Value::Float(0.5)));
    let mut nominal = env(&[]);
    let mut robust_env = env(&robust);
    let mut mixed = env(&mixed_p);
    let (mut n_nominal, mut n_random) = (0, 0);
    for seed in 0..40 {
        mixed.reset(Some(seed), None).unwrap();
        let p = *mixed.episode_params();
        if p.nominal_episode[0] {
            n_nominal += 1;
            // Nothing drawn, no noise, no pushes: the nominal env's episode bit for bit.
            assert_eq!(
                trace(&mut mixed, seed, 300),
                trace(&mut nominal, seed, 300),
                "seed {seed}"
            );
        } else {
            n_random += 1;
            // The other episodes are the robust preset's, drawn as without the mixture.
            robust_env.reset(Some(seed), None).unwrap();
            assert_eq!(p, *robust_env.episode_params(), "seed {seed}");
            assert_eq!(
                trace(&mut mixed, seed, 100),
                trace(&mut robust_env, seed, 100),
                "seed {seed}"
            );
        }
    }
    assert!(
        (10..=30).contains(&n_nominal),
        "{n_nominal} nominal episodes of 40"
    );
    assert!(n_random > 0);
    // Without a mixture no episode is nominal.
    for seed in 0..10 {
        robust_env.reset(Some(seed), None).unwrap();
        assert!(!robust_env.episode_params().nominal_episode[0]);
    }
}

/// Each randomised quantity draws from a stream of its own, so these values, pinned when the
/// streams were split, stay what they are when a quantity is added, removed or reordered (the
/// per-foot friction was added after them and left them unchanged).
#[test]
fn each_quantity_draws_from_its_own_stream_whatever_else_is_declared() {
    let settings = [
        ("randomize", Value::Str("robust".into())),
        ("joint_damping", range(0.0, 0.1)),
        ("joint_friction", range(0.0, 0.2)),
        ("nominal_fraction", Value::Float(0.3)),
    ];
    let mut e = env(&settings);
    e.reset(Some(7), None).unwrap();
    let p = *e.episode_params();
    assert!(!p.nominal_episode[0]);
    assert_eq!(p.friction, 1.1729494789051718);
    assert_eq!(p.payload_mass, 2.9494334241582703);
    assert_eq!(
        p.payload_position,
        [-0.041067296962831235, 0.028099079223393456, 0.057]
    );
    assert_eq!(p.link_mass_scale[0], 0.9058425933642589);
    assert_eq!(p.link_mass_scale[12], 1.0389761919711338);
    assert_eq!(
        p.gain_scale[..3],
        [0.9559809734920489, 1.0006177637736973, 0.8041067970930109]
    );
    assert_eq!(p.torque_limit_scale[11], 0.9351970101455044);
    assert_eq!(p.joint_damping[0], 0.009070321876146948);
    assert_eq!(p.joint_friction[8], 0.00040090218880348697);
    assert_eq!(p.encoder_bias[11], -0.0016758511360229194);
    assert_eq!(p.latency, [0.0]);
    e.reset(Some(8), None).unwrap();
    assert!(
        e.episode_params().nominal_episode[0],
        "seed 8 draws a nominal episode of the mixture"
    );
}

/// A foot with less friction slides more: the per-foot scale acts on that foot's contact.
#[test]
fn foot_friction_scale_acts_on_each_foot() {
    let slip = |scale: f64| -> f64 {
        let mut e = env(&[
            ("foot_friction_scale", range(scale, scale)),
            ("payload_mass", range(4.0, 4.0)),
        ]);
        let infos = hold(&mut e, 3, 100);
        assert_eq!(e.episode_params().foot_friction_scale, [scale; 4]);
        infos.iter().map(|i| i.foot_slip.iter().sum::<f64>()).sum()
    };
    let (nominal, slippery) = (slip(1.0), slip(0.02));
    assert!(
        slippery > nominal,
        "slip {slippery} at friction scale 0.02, {nominal} at 1"
    );
    // The articulated solver has one friction coefficient: refused when the env is built.
    let articulated = pairs(&[
        ("joint_model", Value::Str("articulated".into())),
        ("foot_friction_scale", range(0.5, 0.5)),
    ]);
    let err = Env::new(&Model::a1(), TaskConfig::from_pairs(&articulated).unwrap())
        .err()
        .expect("refused")
        .to_string();
    assert!(err.contains("foot_friction_scale"), "{err}");
}
