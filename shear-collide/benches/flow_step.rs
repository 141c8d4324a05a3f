//! Shear-flow solver throughput: seconds per time step (three RK3 substeps,
//! 12 exact solves, the filter) at the stated grid sizes, on 1 and 2 threads.
//! `make bench` runs it; `FLOW_BENCH_N=64,128` chooses the sizes,
//! `FLOW_BENCH_THREADS=1,2` the thread counts, `FLOW_BENCH_STEPS` the timed steps.
use shear_collide::flow::{FlowParams, FlowSolver};
use shear_collide::operators::ShearGrid;
use shear_collide::run::{Kind, RunConfig, Simulation};
use std::time::Instant;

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
                let mut s = FlowSolver::new(g, FlowParams::study());
                s.set_couette();
                // A perturbation so the convective term is not trivially zero.
                for k in 0..g.len() {
                    s.u[1][k] += 1e-3 * ((k % 97) as f64 / 97.0 - 0.5);
                }
                s.apply_wall_values();
                s.advance();
                let steps = steps_override.unwrap_or(if n >= 128 { 4 } else { 10 });
                let t0 = Instant::now();
                for _ in 0..steps {
                    s.advance();
                }
                let per = t0.elapsed().as_secs_f64() / steps as f64;
                println!(
                    "  {n}³  threads={threads}  fluid alone            {per:.4} s/step  ({:.1} min for a 6000-step case; {:.2} Jacobi sweeps per Helmholtz solve, {:.0} % of solves beyond the fused sweeps)",
                    per * 6000.0 / 60.0,
                    s.jacobi_sweeps as f64 / (9.0 * (steps + 1) as f64),
                    100.0 * s.extra_sweep_solves as f64 / (9.0 * (steps + 1) as f64)
                );
                // Four-way coupled: the blob radius of earlier builds (Δx)
                // without and with the secondary forces, then the defaults.
                let variants: [(&str, Option<f64>, data_schema::SecondaryForces); 3] = [
                    ("R = Δx, drag + torque", Some(1.0), data_schema::SecondaryForces::NONE),
                    ("R = Δx, all forces   ", Some(1.0), data_schema::SecondaryForces::ALL),
                    ("defaults             ", None, data_schema::SecondaryForces::ALL),
                ];
                for (name, blob_radius, forces) in variants {
                    let out = std::env::temp_dir().join(format!("agglo-bench-run-{}", std::process::id()));
                    let cfg = RunConfig {
                        case: "bench".into(),
                        kind: Kind::Single,
                        agglomerate: agglomerate_file(),
                        ad: 999.0,
                        da_over_rg0: 0.0,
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
                        blob_radius,
                        forces,
                        relax: true,
                    };
                    let r = cfg.blob_radius_dx();
                    let mut sim = Simulation::new(cfg).expect("bench simulation");
                    sim.step().unwrap();
                    sim.exchange.timing = Default::default();
                    let t0 = Instant::now();
                    for _ in 0..steps {
                        sim.step().unwrap();
                    }
                    let per = t0.elapsed().as_secs_f64() / steps as f64;
                    println!(
                        "  {n}³  threads={threads}  577 particles, {name} (R = {r:.2} Δx)  {per:.4} s/step  ({:.1} min for a 6000-step case; {} collision sub-steps per step)",
                        per * 6000.0 / 60.0,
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
