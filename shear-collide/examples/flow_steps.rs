//! Steps of the shear-flow solver alone, for profiling (`perf record`):
//! `cargo run --release -p shear-collide --example flow_steps -- N STEPS`.
use shear_collide::flow::FlowSolver;
use shear_collide::operators::ShearGrid;
use std::time::Instant;

fn main() {
    let n: usize = std::env::args().nth(1).and_then(|s| s.parse().ok()).unwrap_or(128);
    let steps: usize = std::env::args().nth(2).and_then(|s| s.parse().ok()).unwrap_or(5);
    let mut s = FlowSolver::perturbed_couette(ShearGrid::cube(n).expect("grid"));
    let t0 = Instant::now();
    for _ in 0..steps {
        s.advance();
    }
    println!("{n}³: {:.4} s per step over {steps} steps", t0.elapsed().as_secs_f64() / steps as f64);
}
