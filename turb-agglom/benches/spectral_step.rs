//! Stage-1 solver throughput (`make bench`): the time of one 3-D
//! r2c + c2r transform pair, and seconds per RK4 step and per RK stage of
//! the pseudo-spectral solver, fluid alone and two-way coupled with
//! 46,656 particles, on 1 and 2 threads. `SPECTRAL_BENCH_N=64,128` chooses
//! the sizes (default 128).
use std::time::Instant;
use turb_agglom::spectral::{Dealias, Fft3, NsParams, SpectralNs, Viscous, C64};

fn main() {
    let sizes: Vec<usize> = std::env::var("SPECTRAL_BENCH_N").ok().map(|s| s.split(',').filter_map(|v| v.trim().parse().ok()).collect()).unwrap_or_else(|| vec![128]);
    let particles: bool = std::env::var("SPECTRAL_BENCH_PARTICLES").map(|v| v != "0").unwrap_or(true);
    println!("pseudo-spectral solver: transform pair, RK4 step (4 stages, 9 transforms each (the x pass of 8) + 3 for the particle force), fluid alone and two-way coupled");
    for &n in &sizes {
        for threads in [1, 2] {
            let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build().unwrap();
            pool.install(|| {
                let mut f = Fft3::new(n);
                let phys: Vec<f64> = (0..f.physical_len()).map(|k| ((k * 7919) % 1013) as f64 / 1013.0).collect();
                let mut out = vec![0.0; phys.len()];
                let mut spec = vec![C64::default(); f.spectral_len()];
                f.forward(&phys, &mut spec);
                f.inverse(&spec, &mut out);
                let reps = if n >= 128 { 10 } else { 40 };
                let t0 = Instant::now();
                for _ in 0..reps {
                    f.forward(&phys, &mut spec);
                    f.inverse(&spec, &mut out);
                }
                let pair = t0.elapsed().as_secs_f64() / reps as f64;
                println!("  {n}³  threads={threads}  r2c + c2r pair          {:.2} ms", pair * 1e3);
                let p = NsParams { n, nu: 0.0067, dealias: Dealias::PhaseShift, viscous: Viscous::IntegratingFactor, power: 1.0, k_force: 2.5, cfl: 1.0, dt_max: 0.01, dt_fixed: None, seed: 1 };
                let mut ns = SpectralNs::new(p);
                turb_agglom::turbulence::random_field(&mut ns, 1.0, 3.0, 1);
                ns.advance(None).unwrap();
                let steps = if n >= 128 { 5 } else { 20 };
                ns.profile = Default::default();
                let t0 = Instant::now();
                for _ in 0..steps {
                    ns.advance(None).unwrap();
                }
                let per = t0.elapsed().as_secs_f64() / steps as f64;
                println!(
                    "  {n}³  threads={threads}  fluid alone             {per:.4} s/step, {:.4} s/stage ({:.2}× its 4.5 transform pairs)",
                    per / 4.0,
                    per / 4.0 / (4.5 * pair)
                );
                let q = ns.profile;
                let st = 4.0 * steps as f64 / 1e3;
                println!(
                    "        per stage: x pass of 5 inverse (with û, i kx û_z, i kx û_y) {:.1} ms, per x slab ω̂ + 6 y–z inverse + u×ω + 3 z–y forward {:.1} ms, x pass of the 3 forward (with projection, RK) {:.1} ms",
                    q.inverse_x / st,
                    q.slabs / st,
                    q.planes / st
                );
                if particles {
                    bench_coupled(n, pair, data_schema::SecondaryForces::ALL);
                    bench_coupled(n, pair, data_schema::SecondaryForces::NONE);
                }
            });
        }
    }
}

/// The same solver two-way coupled with 46,656 particles (36³) seeded at
/// random in the developed field, after one step so the neighbour lists
/// exist, with the given secondary fluid forces: all (the default, which
/// samples u, ω, c and Du/Dt and forms Du/Dt on the grid) or none (drag
/// and viscous torque: u, ω, c only, the set the bench had when issue #15
/// set its particle-part target).
fn bench_coupled(n: usize, pair: f64, forces: data_schema::SecondaryForces) {
    let p = NsParams { n, nu: 0.0067, dealias: Dealias::PhaseShift, viscous: Viscous::IntegratingFactor, power: 1.0, k_force: 2.5, cfl: 1.0, dt_max: 0.01, dt_fixed: None, seed: 1 };
    let mut ns = SpectralNs::new(p);
    ns.track_acceleration();
    turb_agglom::turbulence::random_field(&mut ns, 1.3, 3.0, 1);
    let material = data_schema::Material { surface_energy: 0.0577, ..data_schema::Material::default() };
    let parts = turb_agglom::particles::seed_particles(46656, &material, 2).expect("seed");
    let mut c = turb_agglom::particles::ParticleCoupling::new(parts, material, n, 0.0067, true, 1.0, forces);
    ns.advance(Some(&mut c)).unwrap();
    let steps = if n >= 128 { 4 } else { 10 };
    ns.profile = Default::default();
    c.exchange.timing = Default::default();
    let t0 = Instant::now();
    for _ in 0..steps {
        ns.advance(Some(&mut c)).unwrap();
    }
    let per = t0.elapsed().as_secs_f64() / steps as f64;
    let q = ns.profile;
    println!(
        "  {n}³  threads={}  with 46,656 particles, {}   {per:.4} s/step (particles {:.4} s/step: {} collision sub-steps of Δt = {:.2e}; fluid {:.4} s/step = {:.2}× its 18 transform pairs; the force's 1.5 are in the particles' part)",
        rayon::current_num_threads(),
        if forces == data_schema::SecondaryForces::ALL { "all fluid forces (the default)" } else { "drag and torque only" },
        q.particles / steps as f64,
        c.exchange.n_sub,
        ns.dt,
        per - q.particles / steps as f64,
        (per - q.particles / steps as f64) / (18.0 * pair)
    );
    let k = steps as f64;
    let subs = (c.exchange.n_sub * c.dem.len()) as f64;
    let tm = c.exchange.timing;
    println!(
        "        particles per step: Du/Dt on the grid {:.4} s, blob sampling {:.4} s (stencils {:.4}, concentration {:.4}, u, ω, c{} at the particles {:.4}), DEM {:.4} s ({:.0} ns per particle sub-step), the force spread inside its transforms {:.4} s (and its scaling {:.4} s)",
        q.acceleration / k,
        tm.sample() / k,
        tm.stencils / k,
        tm.concentration / k,
        if forces.need_acceleration() { ", Du/Dt" } else { "" },
        tm.interpolation / k,
        tm.dem / k,
        tm.dem / k / subs * 1e9,
        q.force_spectrum / k,
        tm.spread / k
    );
}
