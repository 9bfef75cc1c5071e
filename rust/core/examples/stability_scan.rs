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
//! Defaults: 2000 targets, 2 threads, margin `DEFAULT_STABILITY_MARGIN`; 0 targets: timing only.
use a1posture_core::kinematics::{Kinematics, Posture, PostureAxis, DEFAULT_STABILITY_MARGIN};
use a1posture_core::model::{Geometry, Model};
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

/// How one target's episode ended.
#[derive(Clone, Copy, Debug)]
struct Outcome {
    /// Terminated (a fall) rather than truncated at the schedule's end.
    fell: bool,
    /// What terminated it: "trunk" (trunk touched the ground), "tilt" (past `max_tilt`),
    /// "low" (base below `min_base_height`), "other"; "" if it did not fall.
    cause: &'static str,
    /// Largest measured tilt of the trunk's z axis from vertical, rad.
    max_tilt: f64,
}

/// Runs each target's schedule under the IK controller (zero residual action).
fn run(model: &Model, friction: Option<f64>, nominal: &Posture, targets: &[Posture]) -> Vec<Outcome> {
    let cfg = config(friction);
    let (tilt_limit, low) = (cfg.max_tilt, cfg.min_base_height);
    targets
        .par_iter()
        .enumerate()
        .map_init(
            || Env::new(model, config(friction)).unwrap(),
            |env, (i, t)| {
                env.reset(Some(i as u64), Some(schedule(nominal, t))).unwrap();
                let mut info = StepInfo::default();
                let mut max_tilt = 0.0f64;
                loop {
                    let r = env.step(&[0.0; 12], &mut info).unwrap();
                    let tilt = tilt_of(info.posture[0], info.posture[1]);
                    max_tilt = max_tilt.max(tilt);
                    if r.terminated {
                        let cause = if info.trunk_contact {
                            "trunk"
                        } else if tilt > tilt_limit {
                            "tilt"
                        } else if info.posture[3] < low {
                            "low"
                        } else {
                            "other"
                        };
                        return Outcome {
                            fell: true,
                            cause,
                            max_tilt,
                        };
                    }
                    if r.truncated {
                        return Outcome {
                            fell: false,
                            cause: "",
                            max_tilt,
                        };
                    }
                }
            },
        )
        .collect()
}

/// Angle (rad) between the trunk's z axis and the vertical for roll `r`, pitch `p`.
fn tilt_of(r: f64, p: f64) -> f64 {
    (r.cos() * p.cos()).clamp(-1.0, 1.0).acos()
}

/// Height (m) of the lowest corner of the trunk's collision box above the ground at `p`.
fn trunk_clearance(model: &Model, p: &Posture) -> f64 {
    let rot = p.rotation();
    model.links[0]
        .collisions
        .iter()
        .filter_map(|c| match c.geometry {
            Geometry::Box { size } => {
                let row = rot.matrix().row(2) * c.rotation.matrix();
                let centre = p.height + (rot.matrix().row(2) * c.xyz)[0];
                Some(centre - 0.5 * (row[0].abs() * size.x + row[1].abs() * size.y + row[2].abs() * size.z))
            }
            _ => None,
        })
        .fold(f64::INFINITY, f64::min)
}

/// Counts and falls of the targets whose `value` lies in each `[edges[k], edges[k+1])`.
fn table(title: &str, edges: &[f64], value: &[f64], out: &[Outcome]) {
    println!("{title:20} | targets | falls | fall rate");
    for w in edges.windows(2) {
        let idx: Vec<usize> = (0..value.len())
            .filter(|&i| value[i] >= w[0] && value[i] < w[1])
            .collect();
        let f = idx.iter().filter(|&&i| out[i].fell).count();
        println!(
            "[{:>7.3}, {:>7.3})   | {:7} | {:5} | {:.3}",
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
}

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let n: usize = args.first().map_or(2000, |a| a.parse().unwrap());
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
    let mkin = kin.clone().with_stability(model.mass_model(), f64::NEG_INFINITY);
    let skin = kin.clone().with_stability(model.mass_model(), margin);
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
    if n == 0 {
        timing(&kin, &skin, &mkin);
        return;
    }

    // How much the margin changes the projected targets.
    println!(
        "\nmargin | targets changed | max |change| roll pitch yaw (rad) height (m) | mean max-axis change"
    );
    for m in [0.0, 0.01, 0.015, 0.02, 0.025, 0.03, 0.04, 0.05] {
        let k = kin.clone().with_stability(model.mass_model(), m);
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

    let clearance: Vec<f64> = targets.iter().map(|t| trunk_clearance(&model, t)).collect();
    let tilts: Vec<f64> = targets.iter().map(|t| tilt_of(t.roll, t.pitch)).collect();
    let min_margin = margins.iter().cloned().fold(f64::INFINITY, f64::min);
    println!("\nsmallest stability margin of any projected target: {min_margin:.4} m");
    let inf = f64::INFINITY;
    for friction in [None, Some(0.4)] {
        let t0 = Instant::now();
        let out = run(&model, friction, &nominal, &targets);
        let label = friction.map_or("default friction".to_string(), |f| format!("friction {f}"));
        let falls = out.iter().filter(|o| o.fell).count();
        let cause = |c: &str| out.iter().filter(|o| o.cause == c).count();
        println!(
            "\n{label}: {falls} falls in {n} kinematically projected targets ({:.0} s): \
             trunk contact {}, tilt {}, low {}, other {}",
            t0.elapsed().as_secs_f64(),
            cause("trunk"),
            cause("tilt"),
            cause("low"),
            cause("other")
        );
        table(
            "margin (m)",
            &[-inf, 0.0, 0.02, 0.04, 0.06, 0.08, 0.1, 0.12, inf],
            &margins,
            &out,
        );
        table(
            "trunk clearance (m)",
            &[-inf, 0.0, 0.01, 0.02, 0.03, 0.05, 0.08, inf],
            &clearance,
            &out,
        );
        table(
            "target tilt (rad)",
            &[0.0, 0.4, 0.6, 0.7, 0.75, 0.8, inf],
            &tilts,
            &out,
        );
        let max_fall = (0..n)
            .filter(|&i| out[i].fell)
            .map(|i| margins[i])
            .fold(-inf, f64::max);
        let min_stand = (0..n)
            .filter(|&i| !out[i].fell)
            .map(|i| margins[i])
            .fold(inf, f64::min);
        println!("largest margin that fell {max_fall:.4} m, smallest margin that stood {min_stand:.4} m");
        let mut fell: Vec<usize> = (0..n).filter(|&i| out[i].fell).collect();
        fell.sort_by(|&a, &b| margins[a].total_cmp(&margins[b]));
        for &i in fell.iter().take(20) {
            let t = targets[i].to_array();
            println!(
                "  fell ({:5}): margin {:.4}, clearance {:.4}, tilt {:.3} (max measured {:.3}), target [{:.3}, {:.3}, {:.3}, {:.3}]",
                out[i].cause, margins[i], clearance[i], tilts[i], out[i].max_tilt, t[0], t[1], t[2], t[3]
            );
        }

        // The same targets projected with the stability check: run the ones that changed.
        let changed: Vec<usize> = (0..n)
            .filter(|&i| skin.project(&raw[i]).0 != targets[i])
            .collect();
        let stable: Vec<Posture> = changed.iter().map(|&i| skin.project(&raw[i]).0).collect();
        let reout = run(&model, friction, &nominal, &stable);
        let still = (0..n).filter(|&i| out[i].fell && !changed.contains(&i)).count();
        let now = reout.iter().filter(|o| o.fell).count();
        println!(
            "with margin {margin}: {} targets change, {now} of them fall; falls overall {falls} -> {}",
            changed.len(),
            still + now
        );
    }

    timing(&kin, &skin, &mkin);
}

/// Cost of `is_feasible`, `project`, `feasible_range` and `stability_margin` without
/// (`kin`) and with (`skin`) the stability check; `mkin` carries the mass model only.
fn timing(kin: &Kinematics, skin: &Kinematics, mkin: &Kinematics) {
    // Cost with and without the check: random box postures, rounds alternating between the
    // two models, the fastest round reported (the machine is shared).
    println!("\ncost, µs per call (fastest of 7 rounds over 2000 random box postures)");
    let mut rng = ChaCha8Rng::seed_from_u64(12);
    let (lo, hi) = (kin.limits.lower.to_array(), kin.limits.upper.to_array());
    let sample: Vec<Posture> = (0..2000)
        .map(|_| Posture::from_array(std::array::from_fn(|i| rng.random_range(lo[i]..=hi[i]))))
        .collect();
    let time = |f: &dyn Fn(&Posture), set: &[Posture]| {
        let t = Instant::now();
        for p in set {
            f(black_box(p));
        }
        t.elapsed().as_secs_f64() / set.len() as f64 * 1e6
    };
    let models = [("kinematic", kin), ("stable", skin)];
    let mut best = [[f64::INFINITY; 5]; 2];
    for _ in 0..7 {
        for (m, (_, k)) in models.iter().enumerate() {
            let feasible: Vec<Posture> = sample.iter().map(|p| k.project(p).0).collect();
            let row = [
                time(
                    &|p| {
                        black_box(k.is_feasible(p));
                    },
                    &sample,
                ),
                time(
                    &|p| {
                        black_box(k.project(p));
                    },
                    &sample,
                ),
                time(
                    &|p| {
                        black_box(k.project(p));
                    },
                    &feasible,
                ),
                time(
                    &|p| {
                        for axis in PostureAxis::ALL {
                            black_box(k.feasible_range(axis, p));
                        }
                    },
                    &sample,
                ) / 4.0,
                time(
                    &|p| {
                        black_box(mkin.stability_margin(p));
                    },
                    &feasible,
                ),
            ];
            for (b, r) in best[m].iter_mut().zip(row) {
                *b = b.min(r);
            }
        }
    }
    println!("model     | is_feasible | project (box sample) | project (feasible input) | feasible_range | stability_margin");
    for (m, (name, _)) in models.iter().enumerate() {
        let b = best[m];
        println!(
            "{name:9} | {:11.3} | {:20.2} | {:24.3} | {:14.2} | {:.3}",
            b[0], b[1], b[2], b[3], b[4]
        );
    }
}
