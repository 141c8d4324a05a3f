//! DEM throughput: ns per contact-step and per particle-step for two
//! clusters of about 4000 adhesive particles (no fluid), on 1 and 2 threads.
//!
//! Material: d = 0.04, ρp = 10, E = 1e6, σ = 0.25, γ = 0.03, μ_f = 0.3;
//! JKR + damping + sliding + rolling. Clusters:
//! - a dense FCC ball, nearest neighbours at the JKR equilibrium overlap
//!   (12 contacts per interior particle);
//! - a loose cluster grown by random particle–cluster attachment (a random
//!   tree, coordination ≈ 2).
//!
//! - stage 1's layout: twelve loose clusters of 4000 (48,000 particles)
//!   side by side with their particle indices shuffled, as grown
//!   agglomerates are made of particles seeded far apart — the contacts
//!   reach particle data all over memory, beyond the caches; and the same
//!   particles renumbered in space order (`DemSystem::reorder`, as stage 1
//!   does every few steps; the renumbering's own time is printed).
//!
//! Each particle gets a small random velocity so contacts are loaded and
//! springs move. One step = one collision step (neighbour-list upkeep,
//! every pair, the gather, two half-kicks and a drift).
//!
//! Run with `make bench` (or `cargo bench -p dem --bench dem_throughput`).
use data_schema::Material;
use dem::contact::ContactModel;
use dem::cluster::{fcc_ball, random_attachment};
use dem::rng::Rng;
use dem::{DemSystem, Domain, Particles};
use std::time::Instant;

fn material() -> Material {
    Material { diameter: 0.04, density_particle: 10.0, young: 1e6, poisson: 0.25, surface_energy: 0.03, friction: 0.3, ..Material::default() }
}

fn run(name: &str, particles: &Particles, threads: usize) {
    let m = material();
    let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build().unwrap();
    pool.install(|| {
        let mut p = particles.clone();
        let mut rng = Rng::new(17);
        for v in p.vel.iter_mut() {
            *v = rng.vec(0.01);
        }
        for w in p.omega.iter_mut() {
            *w = rng.vec(0.5);
        }
        let model = ContactModel::new(m);
        let h = model.collision_time_step(m.radius(), m.particle_mass(), 0.02, 30.0);
        let mut sys = DemSystem::new(p, model, Domain::open(), 0.1 * m.radius());
        for _ in 0..50 {
            sys.advance(h, 1, None, None);
        }
        let steps = 400;
        let mut contacts = 0usize;
        let t0 = Instant::now();
        for _ in 0..steps {
            sys.advance(h, 1, None, None);
            contacts += sys.pairs.alive_count();
        }
        let secs = t0.elapsed().as_secs_f64();
        // alive_count is outside the hot path but inside the timer: measure and subtract it.
        let t1 = Instant::now();
        let mut sink = 0usize;
        for _ in 0..steps {
            sink += sys.pairs.alive_count();
        }
        let overhead = t1.elapsed().as_secs_f64();
        let secs = secs - overhead;
        let n = sys.len();
        let mean_contacts = contacts as f64 / steps as f64;
        println!(
            "{name:<12} threads={threads}  N={n:5}  contacts={mean_contacts:7.0}  pairs listed={:6}  {:7.1} ns/contact-step  {:7.1} ns/particle-step  {:.3} ms/step  (rebuilds {}, check {sink})",
            sys.pairs.pairs.len(),
            secs * 1e9 / (steps as f64 * mean_contacts),
            secs * 1e9 / (steps as f64 * n as f64),
            secs * 1e3 / steps as f64,
            sys.pairs.rebuilds,
        );
    });
}

/// Twelve loose clusters of 4000, 30 diameters apart, in shuffled order.
fn shuffled_clusters() -> Particles {
    let m = material();
    let mut all: Vec<(dem::Vec3, u32)> = Vec::new();
    for c in 0..12u32 {
        let cl = random_attachment(4000, &m, 100 + c as u64);
        let shift = dem::Vec3::new((c % 4) as f64, ((c / 4) % 3) as f64, 0.0) * (30.0 * m.diameter);
        all.extend(cl.pos.iter().map(|x| (x + shift, c)));
    }
    let mut rng = Rng::new(5);
    for i in (1..all.len()).rev() {
        let j = ((rng.uniform() * (i + 1) as f64) as usize).min(i);
        all.swap(i, j);
    }
    let mut p = Particles::default();
    for (x, c) in all {
        p.push(x, m.radius(), &m, c);
    }
    p
}

/// The same particles renumbered in space order (what stage 1 does).
fn in_space_order(p: &Particles) -> Particles {
    let m = material();
    let mut sys = DemSystem::new(p.clone(), ContactModel::new(m), Domain::open(), 0.1 * m.radius());
    sys.compute_contact_forces(0.0);
    let t0 = Instant::now();
    let order = sys.space_order(2.0 * m.diameter);
    sys.reorder(&order);
    println!("renumbering {} particles in space order ({} live contacts kept): {:.1} ms", sys.len(), sys.pairs.alive_count(), t0.elapsed().as_secs_f64() * 1e3);
    sys.particles
}

fn main() {
    // `cargo bench` passes --bench; ignore arguments.
    let ball = fcc_ball(4000, &material());
    let loose = random_attachment(4000, &material(), 3);
    let shuffled = shuffled_clusters();
    println!("DEM throughput (JKR + damping + sliding + rolling, no fluid; d = 0.04, E = 1e6, γ = 0.03)");
    for threads in [1, 2] {
        run("fcc-ball", &ball, threads);
        run("loose", &loose, threads);
        run("12 shuffled", &shuffled, threads);
        run("12 in order", &in_space_order(&shuffled), threads);
    }
}
