//! W1 throughput of a batch of robots, the core alone (no Python): median of repeats per
//! thread count, and the speed-up of the most threads over one.
//!
//!     cargo run --release -p a1posture-core --example batch_bench -- [num_envs] [steps] [repeats]
use a1posture_core::batch::SimBatch;
use a1posture_core::model::Model;
use a1posture_core::sim::{standing_pose, SimConfig};
use std::time::Instant;

fn main() {
    let args: Vec<usize> = std::env::args()
        .skip(1)
        .map(|a| a.parse().expect("integer"))
        .collect();
    let n = args.first().copied().unwrap_or(64);
    let steps = args.get(1).copied().unwrap_or(200);
    let repeats = args.get(2).copied().unwrap_or(5);
    let model = Model::a1();
    let stand = standing_pose();
    let mut targets = vec![0.0; 12 * n];
    let mut medians = Vec::new();
    for threads in [1, 2] {
        let mut batch = SimBatch::new(&model, SimConfig::default(), n, Some(threads)).unwrap();
        let control_dt = SimConfig::default().control_dt;
        let mut rates = Vec::new();
        for _ in 0..repeats {
            let t0 = Instant::now();
            for k in 0..steps {
                let t = k as f64 * control_dt;
                for (i, row) in targets.chunks_exact_mut(12).enumerate() {
                    row.copy_from_slice(&stand);
                    for leg in 0..4 {
                        row[3 * leg + 1] += 0.1 * (std::f64::consts::PI * t + i as f64 * 1e-3).sin();
                    }
                }
                batch.step(&targets).unwrap();
            }
            rates.push((steps * n) as f64 / t0.elapsed().as_secs_f64());
        }
        rates.sort_by(f64::total_cmp);
        let median = rates[repeats / 2];
        println!("W1 {n} envs x {threads} thread(s): median {median:.0} env steps/s (all: {rates:.0?})");
        medians.push(median);
    }
    println!("2 threads / 1 thread: {:.2}", medians[1] / medians[0]);
}
