//! Shear-flow solver throughput: seconds per time step (three RK3 substeps,
//! 12 exact solves, the filter) at the stated grid sizes, on 1 and 2 threads,
//! for the fluid alone and four-way coupled, each coupled step split into
//! its fluid part (`FlowSolver::advance`) and its particle part (the rest:
//! vorticity and Du/Dt at the particles, the exchange). The fluid step is set
//! against its memory traffic: the machine's copy bandwidth is measured in
//! the same run, and the step's traffic is counted from its passes over the
//! grid ([`FLUID_PASSES`]).
//! `make bench` runs it; `FLOW_BENCH_N=64,128` chooses the sizes,
//! `FLOW_BENCH_THREADS=1,2` the thread counts, `FLOW_BENCH_STEPS` the timed steps.
use shear_collide::flow::{FlowParams, FlowSolver};
use shear_collide::operators::ShearGrid;
use shear_collide::run::{Kind, RunConfig, Simulation};
use std::time::Instant;

/// Field arrays (N³ f64 each) read or written per fluid step, counted from
/// the passes of `FlowSolver::advance` (per RK substep: the convective term
/// reads u and the body force and writes H, 9; each component's fused
/// right-hand side and Jacobi sweeps read u_c, p, H_c, H_old_c and write
/// u*, 5 × 3; the projection's divergence 4, its forward and inverse
/// transforms about 4 each, the banded solve 2, the gradient update 7; the
/// pressure update 3; then the filter, 4 per component). Extra Jacobi sweeps
/// beyond the fused ones are not counted.
const FLUID_PASSES: f64 = 3.0 * (9.0 + 15.0 + 4.0 + 8.0 + 2.0 + 7.0 + 3.0) + 12.0;

/// The copy bandwidth of this machine on the current rayon pool: bytes read
/// plus written per second by a parallel copy of a 512 MB buffer, best of 5.
fn copy_bandwidth() -> f64 {
    use rayon::prelude::*;
    let n = 1 << 25;
    let src = vec![1.0f64; n];
    let mut dst = vec![0.0f64; n];
    let mut best = f64::MAX;
    for _ in 0..5 {
        let t0 = Instant::now();
        dst.par_chunks_mut(1 << 16).zip(src.par_chunks(1 << 16)).for_each(|(d, s)| d.copy_from_slice(s));
        best = best.min(t0.elapsed().as_secs_f64());
    }
    std::hint::black_box(&dst);
    2.0 * 8.0 * n as f64 / best
}

/// The shipped grown G3 (the study's largest agglomerate; its pair cases
/// are the study's most particles), if the repository has it.
fn g3_file() -> Option<std::path::PathBuf> {
    let p = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../data/agglomerates/G3.h5");
    p.exists().then_some(p)
}

/// A 577-particle loose agglomerate (the study's largest N) as a file.
fn agglomerate_file() -> std::path::PathBuf {
    let m = data_schema::Material::default();
    let c = dem::cluster::random_attachment(577, &m, 3);
    let mut sys = dem::DemSystem::new(c, dem::ContactModel::new(m), dem::Domain::open(), 0.004);
    sys.compute_contact_forces(0.0);
    let prov = data_schema::Provenance { tool: "bench".into(), version: "0".into(), config: "{}".into(), sim_time: 0.0 };
    let path = std::env::temp_dir().join(format!("agglo-bench-{}.h5", std::process::id()));
    dem::io::system_to_file(&sys, prov).write(&path).expect("write bench agglomerate");
    path
}

fn main() {
    let sizes: Vec<usize> = std::env::var("FLOW_BENCH_N").ok().map(|s| s.split(',').filter_map(|v| v.trim().parse().ok()).collect()).unwrap_or_else(|| vec![64, 128]);
    let threads: Vec<usize> = std::env::var("FLOW_BENCH_THREADS").ok().map(|s| s.split(',').filter_map(|v| v.trim().parse().ok()).collect()).unwrap_or_else(|| vec![1, 2]);
    let steps_override: Option<usize> = std::env::var("FLOW_BENCH_STEPS").ok().and_then(|s| s.trim().parse().ok());
    println!("shear-flow solver: seconds per time step (RK3 + CN, 10th-order convection, filter), fluid alone and four-way coupled");
    for &n in &sizes {
        for threads in threads.iter().copied() {
            let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build().unwrap();
            pool.install(|| {
                let g = ShearGrid::cube(n).unwrap();
                let mut s = FlowSolver::perturbed_couette(g);
                let steps = steps_override.unwrap_or(if n >= 128 { 4 } else { 10 });
                let bw = copy_bandwidth();
                let t0 = Instant::now();
                for _ in 0..steps {
                    s.advance();
                }
                let per = t0.elapsed().as_secs_f64() / steps as f64;
                let floor = FLUID_PASSES * 8.0 * g.len() as f64 / bw;
                println!(
                    "  {n}³  threads={threads}  fluid alone            {per:.4} s/step  ({:.1} min for a 6000-step case; {:.2} Jacobi sweeps per Helmholtz solve, {:.0} % of solves beyond the fused sweeps)",
                    per * 6000.0 / 60.0,
                    s.jacobi_sweeps as f64 / (9.0 * (steps + 1) as f64),
                    100.0 * s.extra_sweep_solves as f64 / (9.0 * (steps + 1) as f64)
                );
                println!(
                    "        memory traffic: copy bandwidth {:.1} GB/s; {FLUID_PASSES:.0} field arrays read or written per step = {:.0} MB, {floor:.4} s at that bandwidth: the step takes {:.2}× its traffic ({:.0} field copies' worth of time)",
                    bw / 1e9,
                    FLUID_PASSES * 8.0 * g.len() as f64 / 1e6,
                    per / floor,
                    per * bw / (2.0 * 8.0 * g.len() as f64)
                );
                // Four-way coupled: the blob radius of earlier builds (Δx)
                // without and with the secondary forces, then the defaults.
                let loose = agglomerate_file();
                let mut variants: Vec<(&str, Option<f64>, data_schema::SecondaryForces, std::path::PathBuf, Kind)> = vec![
                    ("577 particles, R = Δx, drag + torque", Some(1.0), data_schema::SecondaryForces::NONE, loose.clone(), Kind::Single),
                    ("577 particles, R = Δx, all forces   ", Some(1.0), data_schema::SecondaryForces::ALL, loose.clone(), Kind::Single),
                    ("577 particles, defaults             ", None, data_schema::SecondaryForces::ALL, loose.clone(), Kind::Single),
                ];
                if let Some(g3) = g3_file() {
                    variants.push(("G3 pair (B.27), defaults           ", None, data_schema::SecondaryForces::ALL, g3.clone(), Kind::Pair));
                    // The blob of 2 Δx at 128³ (the same length on every grid).
                    variants.push(("G3 pair (B.27), blob 2 Δx₁₂₈       ", Some(2.0 * n as f64 / 128.0), data_schema::SecondaryForces::ALL, g3, Kind::Pair));
                }
                for (name, blob_radius, forces, agglomerate, kind) in variants {
                    let out = std::env::temp_dir().join(format!("agglo-bench-run-{}", std::process::id()));
                    let cfg = RunConfig {
                        case: "bench".into(),
                        kind,
                        agglomerate,
                        agglomerate_b: None,
                        orientation: None,
                        ad: if kind == Kind::Pair { 778.0 } else { 999.0 },
                        da_over_rg0: if kind == Kind::Pair { 0.61 } else { 0.0 },
                        x0: None,
                        x0_offset: None,
                        grid: n,
                        flow: FlowParams::study(),
                        t_end: 1.0,
                        diag_every: 1.0,
                        snapshot_every: 1.0,
                        field_times: vec![],
                        out,
                        young: None,
                        theta_crit: None,
                        friction: None,
                        sliding_stiffness: Default::default(),
                        sampling: Default::default(),
                        blob_radius,
                        forces,
                        // The contacts as the file holds them: the relaxation
                        // before t = 0 is not what is timed.
                        initial_state: data_schema::InitialState::AsGrown,
                        rg0_over_d: None,
                    };
                    let r = cfg.blob_radius_dx();
                    let mut sim = Simulation::new(cfg).expect("bench simulation");
                    sim.step().unwrap();
                    sim.exchange.timing = Default::default();
                    sim.fluid_seconds = 0.0;
                    let t0 = Instant::now();
                    for _ in 0..steps {
                        sim.step().unwrap();
                    }
                    let per = t0.elapsed().as_secs_f64() / steps as f64;
                    let fluid = sim.fluid_seconds / steps as f64;
                    println!(
                        "  {n}³  threads={threads}  {name} (R = {r:.2} Δx)  {per:.4} s/step = fluid {fluid:.4} + particles {:.4}  ({:.1} min for a 6000-step case; {} particles, {} collision sub-steps per step)",
                        per - fluid,
                        per * 6000.0 / 60.0,
                        sim.dem.len(),
                        sim.n_sub()
                    );
                    let (tm, k) = (sim.exchange.timing, steps as f64 / 1e3);
                    println!(
                        "        exchange per step: stencils {:.1} ms, concentration {:.1} ms, u, ω, c, Du/Dt at the particles {:.1} ms, DEM {:.1} ms, reaction spread {:.1} ms",
                        tm.stencils / k,
                        tm.concentration / k,
                        tm.interpolation / k,
                        tm.dem / k,
                        tm.spread / k
                    );
                }
            });
        }
    }
}
