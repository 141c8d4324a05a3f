//! Steps of the shear-flow solver alone, for profiling (`perf record`):
//! `cargo run --release -p shear-collide --example flow_steps -- N STEPS`.
use shear_collide::flow::{FlowParams, FlowSolver};
use shear_collide::operators::ShearGrid;
use std::time::Instant;

fn main() {
    let n: usize = std::env::args().nth(1).and_then(|s| s.parse().ok()).unwrap_or(128);
    let steps: usize = std::env::args().nth(2).and_then(|s| s.parse().ok()).unwrap_or(5);
    let g = ShearGrid::cube(n).expect("grid");
    let mut s = FlowSolver::new(g, FlowParams::study());
    s.set_couette();
    for k in 0..g.len() {
        s.u[1][k] += 1e-3 * ((k % 97) as f64 / 97.0 - 0.5);
    }
    s.apply_wall_values();
    s.advance();
    let t0 = Instant::now();
    for _ in 0..steps {
        s.advance();
    }
    println!("{n}³: {:.4} s per step over {steps} steps", t0.elapsed().as_secs_f64() / steps as f64);
}
