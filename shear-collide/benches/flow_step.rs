//! Shear-flow solver throughput: seconds per time step (three RK3 substeps,
//! 12 exact solves, the filter) at the stated grid sizes, on 1 and 2 threads.
//! `make bench` runs it; `FLOW_BENCH_N=64,128` chooses the sizes.
use shear_collide::flow::{FlowParams, FlowSolver};
use shear_collide::operators::ShearGrid;
use std::time::Instant;

fn main() {
    let sizes: Vec<usize> = std::env::var("FLOW_BENCH_N").ok().map(|s| s.split(',').filter_map(|v| v.trim().parse().ok()).collect()).unwrap_or_else(|| vec![64, 128]);
    println!("shear-flow solver: seconds per time step (RK3 + CN, 10th-order convection, filter; fluid alone)");
    for &n in &sizes {
        for threads in [1, 2] {
            let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build().unwrap();
            pool.install(|| {
                let g = ShearGrid::cube(n).unwrap();
                let mut s = FlowSolver::new(g, FlowParams::study());
                s.set_couette();
                // A perturbation so the convective term is not trivially zero.
                for k in 0..g.len() {
                    s.u[1][k] += 1e-3 * ((k % 97) as f64 / 97.0 - 0.5);
                }
                s.apply_wall_values();
                s.advance();
                let steps = if n >= 128 { 4 } else { 10 };
                let t0 = Instant::now();
                for _ in 0..steps {
                    s.advance();
                }
                let per = t0.elapsed().as_secs_f64() / steps as f64;
                println!("  {n}³  threads={threads}  {per:.4} s/step  ({:.1} min for a 6000-step case)", per * 6000.0 / 60.0);
            });
        }
    }
}
