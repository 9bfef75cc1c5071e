//! Cost of the posture kinematics, the core alone (no Python): `posture_ik`, `feasible_range`
//! and `project`, in µs per call.
//!
//!     cargo run --release -p a1posture-core --example kinematics_bench
use a1posture_core::kinematics::{Kinematics, Posture, PostureAxis};
use std::hint::black_box;
use std::time::Instant;

fn main() {
    let k = Kinematics::a1();
    let n = k.nominal_posture();
    for axis in PostureAxis::ALL {
        println!(
            "{axis:?}: feasible at nominal {:?}, box {:?}",
            k.feasible_range(axis, &n),
            k.limits.range(axis)
        );
    }
    let postures = [
        n,
        Posture::new(0.2, -0.1, 0.15, 0.25),
        Posture::new(0.4, 0.3, 0.0, 0.33),
        Posture::new(0.5, 0.5, 0.0, 0.13),
    ];
    let iters = 2000;
    for axis in PostureAxis::ALL {
        for p in &postures {
            let t = Instant::now();
            for _ in 0..iters {
                black_box(k.feasible_range(black_box(axis), black_box(p)));
            }
            let us = t.elapsed().as_secs_f64() / iters as f64 * 1e6;
            println!("feasible_range {axis:?} at {:?}: {us:.2} us", p.to_array());
        }
    }
    // Random box postures (feasible or not), each call timed on its own.
    let mut seed: u64 = 0x9e37_79b9_7f4a_7c15;
    let mut uniform = move || {
        seed ^= seed << 13;
        seed ^= seed >> 7;
        seed ^= seed << 17;
        (seed >> 11) as f64 / (1u64 << 53) as f64
    };
    let (lo, hi) = (k.limits.lower.to_array(), k.limits.upper.to_array());
    let mut random_posture =
        || Posture::from_array(std::array::from_fn(|i| lo[i] + uniform() * (hi[i] - lo[i])));
    let mut samples = Vec::new();
    for _ in 0..4000 {
        let p = random_posture();
        for axis in PostureAxis::ALL {
            let t = Instant::now();
            black_box(k.feasible_range(axis, black_box(&p)));
            samples.push(t.elapsed().as_secs_f64() * 1e6);
        }
    }
    samples.sort_by(f64::total_cmp);
    let mut project_us = Vec::new();
    for _ in 0..2000 {
        let p = random_posture();
        if !k.is_feasible(&p) {
            let t = Instant::now();
            black_box(k.project(black_box(&p)));
            project_us.push(t.elapsed().as_secs_f64() * 1e6);
        }
    }
    project_us.sort_by(f64::total_cmp);
    println!(
        "project over {} random infeasible box postures: mean {:.1} us, p99 {:.1}",
        project_us.len(),
        project_us.iter().sum::<f64>() / project_us.len() as f64,
        project_us[project_us.len() * 99 / 100]
    );
    let mean = samples.iter().sum::<f64>() / samples.len() as f64;
    println!(
        "feasible_range over {} random box calls: mean {mean:.2} us, median {:.2}, p99 {:.2}, max {:.2}",
        samples.len(),
        samples[samples.len() / 2],
        samples[samples.len() * 99 / 100],
        samples[samples.len() - 1]
    );
    let t = Instant::now();
    let iters = 200_000;
    for i in 0..iters {
        let p = n.with(PostureAxis::Roll, (i % 100) as f64 * 0.004);
        black_box(k.posture_ik(black_box(&p)));
    }
    println!(
        "posture_ik: {:.3} us",
        t.elapsed().as_secs_f64() / iters as f64 * 1e6
    );
    let t = Instant::now();
    let iters = 500;
    for p in postures.iter().cycle().take(iters) {
        black_box(k.project(&p.with(PostureAxis::Yaw, 0.5)));
    }
    println!(
        "project (mixed): {:.1} us",
        t.elapsed().as_secs_f64() / iters as f64 * 1e6
    );
    let t = Instant::now();
    black_box(Kinematics::a1());
    println!("Kinematics::a1(): {:.1} us", t.elapsed().as_secs_f64() * 1e6);
}
