//! Quick A/B timing of the stage-1 fluid step alone (2 threads by default,
//! `RAYON_NUM_THREADS` to change): `cargo run --release -p turb-agglom
//! --example fluid_step -- 128 10` (grid, steps). Prints per-stage parts.
use std::time::Instant;
use turb_agglom::spectral::{Dealias, NsParams, SpectralNs, Viscous};

fn main() {
    let a: Vec<usize> = std::env::args().skip(1).filter_map(|s| s.parse().ok()).collect();
    let (n, steps) = (a.first().copied().unwrap_or(128), a.get(1).copied().unwrap_or(10));
    let p = NsParams { n, nu: 0.0067, dealias: Dealias::PhaseShift, viscous: Viscous::IntegratingFactor, power: 1.0, k_force: 2.5, cfl: 1.0, dt_max: 0.01, dt_fixed: None, seed: 1 };
    let mut ns = SpectralNs::new(p);
    turb_agglom::turbulence::random_field(&mut ns, 1.0, 3.0, 1);
    ns.advance(None).unwrap();
    for _ in 0..3 {
        ns.profile = Default::default();
        let t0 = Instant::now();
        for _ in 0..steps {
            ns.advance(None).unwrap();
        }
        let per = t0.elapsed().as_secs_f64() / steps as f64;
        let q = ns.profile;
        let st = 4.0 * steps as f64 / 1e3;
        println!("{n}³ {per:.4} s/step {:.1} ms/stage: x-inverse {:.1} slabs {:.1} cfl {:.1} planes {:.1} ms", per * 250.0, q.inverse_x / st, q.slabs / st, q.cfl / st, q.planes / st);
    }
    let (e, z) = ns.energy_and_enstrophy();
    println!("E = {e:.15e}, Z = {z:.15e}");
}
