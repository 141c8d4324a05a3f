//! The particle–fluid exchange of docs/methods.md §3 on its own (`make bench`):
//! stage 1's set-up (2π periodic box, 128³ nodes, blob radius Δx, 46,656
//! particles on a jittered 36³ lattice, so no contacts), fields that vary
//! smoothly in space, one fluid step Δt = 3.05e-3 per exchange as in the
//! stage-1 bench. Prints ms per exchange for each part, on 1 and 2
//! threads, and the convective term of `Du/Dt` on the grid alone.
//! `EXCHANGE_BENCH_N=64,128` chooses the grids.
use data_schema::Material;
use dem::coupling::Exchange;
use dem::fluid_force::FluidForceModel;
use dem::grid::UniformGrid;
use dem::rng::Rng;
use dem::{ContactModel, DemSystem, Domain, Particles, Vec3};
use std::time::Instant;

fn main() {
    let sizes: Vec<usize> = std::env::var("EXCHANGE_BENCH_N").ok().map(|s| s.split(',').filter_map(|v| v.trim().parse().ok()).collect()).unwrap_or_else(|| vec![128]);
    let l = 2.0 * std::f64::consts::PI;
    let material = Material { surface_energy: 0.0577, ..Material::default() };
    let side = 36;
    let mut rng = Rng::new(3);
    let mut particles = Particles::default();
    let h = l / side as f64;
    let jitter = 0.5 * (h - 1.1 * material.diameter);
    for i in 0..side {
        for j in 0..side {
            for k in 0..side {
                let c = Vec3::new(i as f64 + 0.5, j as f64 + 0.5, k as f64 + 0.5) * h;
                let d = Vec3::new(rng.uniform() - 0.5, rng.uniform() - 0.5, rng.uniform() - 0.5) * (2.0 * jitter);
                particles.push(c + d, material.radius(), &material, 0);
            }
        }
    }
    let n_p = particles.len();
    println!("particle–fluid exchange (docs/methods.md §3): {n_p} particles, 2π box, blob radius Δx, Δt = 3.05e-3 per exchange");
    for &n in &sizes {
        let grid = UniformGrid::periodic_cube(n, l);
        let fields: Vec<Vec<f64>> = (0..6)
            .map(|c| {
                (0..grid.len())
                    .map(|q| {
                        let (ix, iy, iz) = (q / (n * n), (q / n) % n, q % n);
                        let x = [ix, iy, iz].map(|i| i as f64 * grid.spacing[0]);
                        (x[(c + 1) % 3] + 0.3 * c as f64).sin() * (x[(c + 2) % 3] * 2.0).cos()
                    })
                    .collect()
            })
            .collect();
        let u = [fields[0].as_slice(), &fields[1], &fields[2]];
        let w = [fields[3].as_slice(), &fields[4], &fields[5]];
        for threads in [1, 2] {
            let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build().unwrap();
            pool.install(|| {
                let model = ContactModel::new(material);
                let mut dem = DemSystem::new(particles.clone(), model, Domain::periodic_cube(l), 0.5 * material.diameter);
                let fluid = FluidForceModel::new(0.0067 * material.density_fluid, material.density_fluid);
                let mut ex = Exchange::new(grid, grid.spacing[0], n_p, Exchange::collision_dt(&model, 2.0));
                let mut force: [Vec<f64>; 3] = std::array::from_fn(|_| vec![0.0; grid.len()]);
                let dt = 3.05e-3;
                let mut step = |ex: &mut Exchange, dem: &mut DemSystem| {
                    ex.advance_particles(dem, &fluid, Vec3::new(0.5, 0.5, 0.5) * grid.spacing[0], u, w, Some(u), dt).expect("exchange");
                    let [a, b, c] = &mut force;
                    ex.spread_reaction(material.density_fluid, [a, b, c]);
                };
                step(&mut ex, &mut dem);
                ex.timing = Default::default();
                let reps = if n >= 128 { 6 } else { 12 };
                let t0 = Instant::now();
                for _ in 0..reps {
                    step(&mut ex, &mut dem);
                }
                let per = t0.elapsed().as_secs_f64() / reps as f64 * 1e3;
                let t = ex.timing;
                let k = reps as f64 / 1e3;
                println!(
                    "  {n}³  threads={threads}  {per:.1} ms per exchange: stencils {:.1}, concentration {:.1}, u ω c at the particles {:.1}, DEM {:.1} ({} sub-steps, {:.0} ns per particle sub-step), reaction spread {:.1}",
                    t.stencils / k,
                    t.concentration / k,
                    t.interpolation / k,
                    t.dem / k,
                    ex.n_sub,
                    t.dem / reps as f64 / (ex.n_sub * n_p) as f64 * 1e9,
                    t.spread / k
                );
                // The convective term of Du/Dt on the grid (both stages add it to their ∂u/∂t).
                let mut acc: [Vec<f64>; 3] = std::array::from_fn(|_| vec![0.0; grid.len()]);
                let [a0, a1, a2] = &mut acc;
                dem::coupling::accel::add_convective(&grid, u, [a0, a1, a2]);
                let t0 = Instant::now();
                for _ in 0..reps {
                    dem::coupling::accel::add_convective(&grid, u, [a0, a1, a2]);
                }
                println!("  {n}³  threads={threads}  (u·∇)u on the grid (added to ∂u/∂t for Du/Dt) {:.1} ms", t0.elapsed().as_secs_f64() / reps as f64 * 1e3);
            });
        }
    }
}
