//! Print the JKR force–overlap curve of two equal spheres as CSV
//! (`delta,a,force`; docs/methods.md §1.1): loading from first touch (δ = 0) to
//! `--max-load` × δ_c, then unloading through δ = 0 along the necking branch
//! down to the break at δ = −δ_c. Force positive = repulsive.
//!
//! cargo run --release -p dem --example jkr_curve -- --radius 0.02 --young 2e5 --poisson 0.25 --gamma 0.0192
use clap::Parser;
use dem::contact::jkr::{effective_modulus, reduced_radius, Jkr};

#[derive(Parser)]
#[command(about = "JKR force-overlap curve of two equal spheres as CSV (delta,a,force)")]
struct Args {
    /// Radius of each particle.
    #[arg(long)]
    radius: f64,
    /// Young's modulus of each particle.
    #[arg(long)]
    young: f64,
    /// Poisson ratio of each particle.
    #[arg(long)]
    poisson: f64,
    /// Surface energy γ (F_c = 3πγR).
    #[arg(long)]
    gamma: f64,
    /// Deepest loading overlap, in units of δ_c (at least 2).
    #[arg(long, default_value_t = 3.0)]
    max_load: f64,
    /// Points on each of the loading and unloading branches.
    #[arg(long, default_value_t = 200)]
    points: usize,
}

fn main() {
    let a = Args::parse();
    let bad = |what: &str| -> ! {
        eprintln!("jkr_curve: {what}");
        std::process::exit(2)
    };
    if !(a.radius > 0.0) {
        bad("--radius must be > 0");
    }
    if !(a.young > 0.0) {
        bad("--young must be > 0");
    }
    if !(a.poisson > -1.0 && a.poisson < 0.5) {
        bad("--poisson must lie in (-1, 0.5)");
    }
    if !(a.gamma > 0.0) {
        bad("--gamma must be > 0 (γ = 0 is the Hertz law, which has no δ_c)");
    }
    if !(a.max_load >= 2.0) {
        bad("--max-load must be >= 2");
    }
    if a.points < 2 {
        bad("--points must be >= 2");
    }
    let jkr = Jkr::new(reduced_radius(a.radius, a.radius), effective_modulus(a.young, a.poisson, a.young, a.poisson), a.gamma);
    eprintln!("# F_c = {:e}, a0 = {:e}, delta_c = {:e}, equilibrium overlap = {:e}", jkr.f_c, jkr.a0, jkr.delta_c, jkr.equilibrium_overlap());
    println!("delta,a,force");
    let n = a.points;
    let top = a.max_load * jkr.delta_c;
    for k in 0..n {
        let d = top * k as f64 / (n - 1) as f64;
        let (r, f) = jkr.force(d);
        println!("{d:e},{r:e},{f:e}");
    }
    // Unloading: from the top down to −δ_c, the last point exactly at the break.
    for k in 1..n {
        let d = top - (top + jkr.delta_c) * k as f64 / (n - 1) as f64;
        let d = if k == n - 1 { -jkr.delta_c } else { d };
        let (r, f) = jkr.force(d);
        println!("{d:e},{r:e},{f:e}");
    }
}
