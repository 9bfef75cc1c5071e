//! The task's step for an instruction count: one env, zero actions (the IK controller tracking
//! the drawn commands), `steps` steps from `reset(0)`, episodes restarting with the next seed.
//! Repeatable where wall clock on a shared machine is not, and the same workload for two builds:
//!
//!     cargo build --release -p a1posture-core --example task_cost
//!     valgrind --tool=callgrind --collect-atstart=no \
//!         '--toggle-collect=a1posture_core::task::env::Env::step' \
//!         target/release/examples/task_cost [steps] [none|robust]
use a1posture_core::model::Model;
use a1posture_core::spec::Value;
use a1posture_core::task::{Env, StepInfo, TaskConfig};

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let steps: usize = args.first().map_or(500, |s| s.parse().unwrap());
    let preset = args.get(1).cloned().unwrap_or_else(|| "none".into());
    let mut pairs = vec![("residual".to_string(), Value::Bool(true))];
    if preset != "none" {
        pairs.push(("randomize".into(), Value::Str(preset)));
    }
    let model = Model::a1();
    let mut env = Env::new(&model, TaskConfig::from_pairs(&pairs).unwrap()).unwrap();
    let mut info = StepInfo::default();
    let mut seed = 0u64;
    env.reset(Some(seed), None).unwrap();
    for _ in 0..steps {
        let r = env.step(&[0.0; 12], &mut info).unwrap();
        if r.terminated || r.truncated {
            seed += 1;
            env.reset(Some(seed), None).unwrap();
        }
    }
    // The last height, so that the loop is not optimised away.
    println!("{}", info.posture[3]);
}
