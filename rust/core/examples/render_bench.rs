//! Frame time of the CPU renderer, the core alone (no Python): the standing A1 in every view,
//! median, 10th and 90th percentile of `frames` frames, in ms.
//!
//!     cargo run --release -p a1posture-core --example render_bench -- [frames] [width] [height]
use a1posture_core::model::Model;
use a1posture_core::render::{Camera, Renderer, View};
use a1posture_core::sim::{Robot, SimConfig};
use nalgebra::Point3;
use std::time::Instant;

fn main() {
    let args: Vec<usize> = std::env::args()
        .skip(1)
        .map(|a| a.parse().expect("integer"))
        .collect();
    let frames = args.first().copied().unwrap_or(300).max(1);
    let width = args.get(1).copied().unwrap_or(640);
    let height = args.get(2).copied().unwrap_or(480);
    let model = Model::a1();
    let robot = Robot::standing(&model, &SimConfig::default()).expect("the A1 builds");
    let mut prims = Vec::new();
    robot.render_primitives(&mut prims);
    let trunk = robot.link_poses()[0].translation.vector.cast::<f32>();
    let mut renderer = Renderer::new();
    let mut out = vec![0u8; width * height * 3];
    println!("{width}x{height}, {frames} frames per view: median / p10 / p90 ms");
    for view in View::ALL {
        let camera = Camera {
            view,
            width,
            height,
            ..Camera::default()
        };
        let mut ms = Vec::with_capacity(frames);
        // One untimed frame first: it builds the meshes and buffers the renderer keeps.
        for k in 0..=frames {
            // A target moving by a millimetre a frame, so no frame repeats the previous one.
            let target = Point3::from(trunk) + nalgebra::Vector3::new(0.001 * k as f32, 0.0, 0.0);
            let t = Instant::now();
            renderer
                .render(&camera, target, &prims, &mut out)
                .expect("valid camera and buffer");
            if k > 0 {
                ms.push(t.elapsed().as_secs_f64() * 1e3);
            }
        }
        ms.sort_by(f64::total_cmp);
        let q = |p: usize| ms[(ms.len() - 1) * p / 100];
        println!(
            "{:<7} {:6.2} {:6.2} {:6.2}",
            format!("{view:?}").to_lowercase(),
            q(50),
            q(10),
            q(90)
        );
    }
}
