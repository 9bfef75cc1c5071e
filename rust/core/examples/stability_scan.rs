//! Evidence for the default static stability margin: which projected posture commands make
//! the IK controller fall, against their support-polygon margin.
//!
//! Combined targets are drawn as the command generator draws them (uniform in the command
//! box, then projected by the purely kinematic `Kinematics::project`). Each is run as a
//! schedule under the task with `residual: true` and a zero action (the IK controller):
//! hold nominal 0.5 s, 2 s cosine ramp to the target, hold 2 s. A fall is a terminated
//! episode. The table gives falls per margin bucket; then the same targets are projected
//! with the stability check at the chosen margin and the changed ones are run again. Last,
//! the cost of `is_feasible`, `project` and `feasible_range` with and without the check.
//!
//!     cargo run --release -p a1posture-core --example stability_scan -- [targets] [threads] [margin]
//!
//! Defaults: 3000 targets, 2 threads, margin `DEFAULT_STABILITY_MARGIN`.
use a1posture_core::kinematics::{Kinematics, Posture, PostureAxis, DEFAULT_STABILITY_MARGIN};
use a1posture_core::model::Model;
use a1posture_core::spec::Value;
use a1posture_core::task::{Env, StepInfo, TaskConfig};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rayon::prelude::*;
use std::hint::black_box;
use std::time::Instant;

/// Control step of the task, s.
const DT: f64 = 0.02;

/// Nominal hold, cosine ramp, target hold (one row per control step).
fn schedule(nominal: &Posture, target: &Posture) -> Vec<[f64; 4]> {
    let (a, b) = (nominal.to_array(), target.to_array());
    let (hold0, ramp, hold1) = ((0.5 / DT) as usize, (2.0 / DT) as usize, (2.0 / DT) as usize);
    let mut rows = vec![a; hold0];
    for k in 1..=ramp {
        let s = 0.5 - 0.5 * (std::f64::consts::PI * k as f64 / ramp as f64).cos();
        rows.push(std::array::from_fn(|i| a[i] + s * (b[i] - a[i])));
    }
    rows.extend(std::iter::repeat_n(b, hold1));
    rows
}

fn config(friction: Option<f64>) -> TaskConfig {
    let mut pairs = vec![("residual".to_string(), Value::Bool(true))];
    if let Some(f) = friction {
        pairs.push(("friction".into(), Value::Float(f)));
    }
    TaskConfig::from_pairs(&pairs).unwrap()
}

/// Whether each target's episode terminates (falls) under the IK controller.
fn run(model: &Model, friction: Option<f64>, nominal: &Posture, targets: &[Posture]) -> Vec<bool> {
    targets
        .par_iter()
        .enumerate()
        .map_init(
            || Env::new(model, config(friction)).unwrap(),
            |env, (i, t)| {
                env.reset(Some(i as u64), Some(schedule(nominal, t))).unwrap();
                let mut info = StepInfo::default();
                loop {
                    let r = env.step(&[0.0; 12], &mut info).unwrap();
                    if r.terminated {
                        return true;
                    }
                    if r.truncated {
                        return false;
                    }
                }
            },
        )
        .collect()
}

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let n: usize = args.first().map_or(3000, |a| a.parse().unwrap());
    let threads: usize = args.get(1).map_or(2, |a| a.parse().unwrap());
    let margin: f64 = args
        .get(2)
        .map_or(DEFAULT_STABILITY_MARGIN, |a| a.parse().unwrap());
    rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build_global()
        .unwrap();

    let model = Model::a1();
    let kin = Kinematics::new(model.leg_geometry());
    let mkin = kin.clone().with_model_stability(&model, f64::NEG_INFINITY);
    let skin = kin.clone().with_model_stability(&model, margin);
    let nominal = kin.nominal_posture();
    println!(
        "nominal margin {:.4} m, CoM {:?}; box with margin {margin} {}",
        mkin.stability_margin(&nominal).unwrap(),
        mkin.centre_of_mass(&nominal).unwrap().as_slice(),
        if skin.limits == kin.limits {
            "unchanged"
        } else {
            "CHANGED"
        }
    );

    let mut rng = ChaCha8Rng::seed_from_u64(11);
    let (lo, hi) = (kin.limits.lower.to_array(), kin.limits.upper.to_array());
    let raw: Vec<Posture> = (0..n)
        .map(|_| Posture::from_array(std::array::from_fn(|i| rng.random_range(lo[i]..=hi[i]))))
        .collect();
    let targets: Vec<Posture> = raw.iter().map(|p| kin.project(p).0).collect();
    let margins: Vec<f64> = targets
        .iter()
        .map(|t| mkin.stability_margin(t).unwrap())
        .collect();

    // How much the margin changes the projected targets.
    println!(
        "\nmargin | targets changed | max |change| roll pitch yaw (rad) height (m) | mean max-axis change"
    );
    for m in [0.0, 0.01, 0.015, 0.02, 0.025, 0.03, 0.04, 0.05] {
        let k = kin.clone().with_model_stability(&model, m);
        let mut changed = 0;
        let mut max = [0.0f64; 4];
        let mut sum = 0.0;
        for (r, t) in raw.iter().zip(&targets) {
            let s = k.project(r).0;
            if s != *t {
                changed += 1;
                let d: [f64; 4] = std::array::from_fn(|i| (s.to_array()[i] - t.to_array()[i]).abs());
                for i in 0..4 {
                    max[i] = max[i].max(d[i]);
                }
                sum += d.iter().cloned().fold(0.0, f64::max);
            }
        }
        println!(
            "{m:6.3} | {changed:5} ({:5.2} %) | {:.3} {:.3} {:.3} {:.3} | {:.4}",
            100.0 * changed as f64 / n as f64,
            max[0],
            max[1],
            max[2],
            max[3],
            if changed > 0 { sum / changed as f64 } else { 0.0 }
        );
    }

    let buckets = [
        f64::NEG_INFINITY,
        0.0,
        0.005,
        0.01,
        0.015,
        0.02,
        0.03,
        0.05,
        0.08,
        f64::INFINITY,
    ];
    for friction in [None, Some(0.4)] {
        let t0 = Instant::now();
        let fell = run(&model, friction, &nominal, &targets);
        let label = friction.map_or("default friction".to_string(), |f| format!("friction {f}"));
        let falls = fell.iter().filter(|&&f| f).count();
        println!(
            "\n{label}: {falls} falls in {n} kinematically projected targets ({:.0} s)",
            t0.elapsed().as_secs_f64()
        );
        println!("margin bucket (m)   | targets | falls | fall rate");
        for w in buckets.windows(2) {
            let idx: Vec<usize> = (0..n)
                .filter(|&i| margins[i] >= w[0] && margins[i] < w[1])
                .collect();
            let f = idx.iter().filter(|&&i| fell[i]).count();
            println!(
                "[{:>6.3}, {:>6.3})    | {:7} | {:5} | {:.3}",
                w[0],
                w[1],
                idx.len(),
                f,
                if idx.is_empty() {
                    0.0
                } else {
                    f as f64 / idx.len() as f64
                }
            );
        }
        let max_fall = (0..n)
            .filter(|&i| fell[i])
            .map(|i| margins[i])
            .fold(f64::NEG_INFINITY, f64::max);
        let min_stand = (0..n)
            .filter(|&i| !fell[i])
            .map(|i| margins[i])
            .fold(f64::INFINITY, f64::min);
        println!("largest margin that fell {max_fall:.4} m, smallest margin that stood {min_stand:.4} m");
        let mut worst: Vec<usize> = (0..n).filter(|&i| fell[i]).collect();
        worst.sort_by(|&a, &b| margins[b].total_cmp(&margins[a]));
        for &i in worst.iter().take(12) {
            println!(
                "  fell: margin {:.4} target {:?}",
                margins[i],
                targets[i].to_array()
            );
        }

        // The same targets projected with the stability check: run the ones that changed.
        let changed: Vec<usize> = (0..n)
            .filter(|&i| skin.project(&raw[i]).0 != targets[i])
            .collect();
        let stable: Vec<Posture> = changed.iter().map(|&i| skin.project(&raw[i]).0).collect();
        let refell = run(&model, friction, &nominal, &stable);
        let still = (0..n).filter(|&i| fell[i] && !changed.contains(&i)).count();
        let now = refell.iter().filter(|&&f| f).count();
        println!(
            "with margin {margin}: {} targets change, {now} of them fall; falls overall {falls} -> {}",
            changed.len(),
            still + now
        );
        for (j, &i) in changed.iter().enumerate() {
            if refell[j] {
                println!(
                    "  still falls: {:?} (margin {:.4})",
                    stable[j].to_array(),
                    skin.stability_margin(&stable[j]).unwrap()
                );
            }
        }
    }

    // Cost with and without the check, random box postures.
    println!("\ncost (µs per call, mean over random box postures; release build only is meaningful)");
    let sample: Vec<Posture> = raw.iter().take(2000).cloned().collect();
    for (name, k) in [("kinematic", &kin), ("stable", &skin)] {
        let t = Instant::now();
        for p in &sample {
            black_box(k.is_feasible(black_box(p)));
        }
        let feas = t.elapsed().as_secs_f64() / sample.len() as f64 * 1e6;
        let t = Instant::now();
        for p in &sample {
            black_box(k.project(black_box(p)));
        }
        let proj = t.elapsed().as_secs_f64() / sample.len() as f64 * 1e6;
        let feasible: Vec<Posture> = sample.iter().map(|p| k.project(p).0).collect();
        let t = Instant::now();
        for p in &feasible {
            black_box(k.project(black_box(p)));
        }
        let proj_ok = t.elapsed().as_secs_f64() / feasible.len() as f64 * 1e6;
        let t = Instant::now();
        for p in &sample {
            for axis in PostureAxis::ALL {
                black_box(k.feasible_range(axis, black_box(p)));
            }
        }
        let range = t.elapsed().as_secs_f64() / (4 * sample.len()) as f64 * 1e6;
        let t = Instant::now();
        for p in &feasible {
            black_box(mkin.stability_margin(black_box(p)));
        }
        let sm = t.elapsed().as_secs_f64() / feasible.len() as f64 * 1e6;
        println!(
            "{name:9}: is_feasible {feas:.3}, project (box sample) {proj:.2}, project (already feasible) {proj_ok:.3}, \
             feasible_range {range:.2}, stability_margin {sm:.3}"
        );
    }
}
