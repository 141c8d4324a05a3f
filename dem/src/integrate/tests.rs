//! Tests of the integrator.
use super::*;
use crate::history::PairState;
use data_schema::Material;

/// A loaded loose cluster (random velocities and spins), and a random
/// permutation of its particles.
fn loaded_cluster(n: usize) -> (DemSystem, Vec<u32>, f64) {
    let m = Material { young: 1e6, surface_energy: 0.03, ..Material::default() };
    let mut p = crate::cluster::random_attachment(n, &m, 9);
    let mut rng = crate::rng::Rng::new(4);
    for (v, w) in p.vel.iter_mut().zip(p.omega.iter_mut()) {
        *v = rng.vec(0.02);
        *w = rng.vec(1.0);
    }
    let model = ContactModel::new(m);
    let h = model.collision_time_step(m.radius(), m.particle_mass(), 0.05, 30.0);
    let sys = DemSystem::new(p, model, Domain::periodic_cube(4.0), 0.1 * m.radius());
    let mut order: Vec<u32> = (0..n as u32).collect();
    for i in (1..n).rev() {
        order.swap(i, ((rng.uniform() * (i + 1) as f64) as usize).min(i));
    }
    (sys, order, h)
}

#[test]
fn renumbered_particles_move_as_before_to_round_off() {
    let (mut a, order, h) = loaded_cluster(400);
    for _ in 0..50 {
        a.advance(h, 1, None, None);
    }
    let mut b = a.clone();
    b.reorder(&order);
    assert_eq!(b.live_contacts().len(), a.live_contacts().len(), "every live contact kept");
    // The same contacts with the same springs (the sliding one flipped where the pair flips).
    let mut new_of_old = vec![0u32; order.len()];
    for (q, &o) in order.iter().enumerate() {
        new_of_old[o as usize] = q as u32;
    }
    let springs: std::collections::HashMap<[u32; 2], PairState> = b.live_contacts().into_iter().collect();
    for ([i, j], st) in a.live_contacts() {
        let (x, y) = (new_of_old[i as usize], new_of_old[j as usize]);
        let got = springs[&[x.min(y), x.max(y)]];
        let sign = if x < y { 1.0 } else { -1.0 };
        assert_eq!(got.xi_s, st.xi_s * sign);
        assert_eq!(got.xi_r, st.xi_r);
    }
    for _ in 0..400 {
        a.advance(h, 1, None, None);
        b.advance(h, 1, None, None);
    }
    let d = a.model.material.diameter;
    let mut worst = 0.0f64;
    for (q, &o) in order.iter().enumerate() {
        worst = worst.max((b.particles.pos[q] - a.particles.pos[o as usize]).norm() / d);
        assert_eq!(b.particles.radius[q], a.particles.radius[o as usize]);
    }
    println!("400 sub-steps after a renumbering: largest position difference {worst:.2e} d");
    assert!(worst > 0.0 || a.live_contacts().is_empty(), "the force sums run in another order");
    assert!(worst < 1e-12, "round-off only: {worst:e} d");
    assert_eq!(b.live_contacts().len(), a.live_contacts().len());
}

#[test]
fn renumbering_in_the_same_order_changes_nothing() {
    let (mut a, _, h) = loaded_cluster(200);
    for _ in 0..20 {
        a.advance(h, 1, None, None);
    }
    let mut b = a.clone();
    b.reorder(&(0..200).collect::<Vec<u32>>());
    for _ in 0..100 {
        a.advance(h, 1, None, None);
        b.advance(h, 1, None, None);
    }
    assert_eq!(a.particles.pos, b.particles.pos);
    assert_eq!(a.particles.omega, b.particles.omega);
}

fn two_particles(material: &Material, v_rel: f64, gap: f64) -> Particles {
    let r = material.radius();
    let mut p = Particles::default();
    p.push(Vec3::new(-r - 0.5 * gap, 0.0, 0.0), r, material, 0);
    p.push(Vec3::new(r + 0.5 * gap, 0.0, 0.0), r, material, 1);
    p.vel[0] = Vec3::new(0.5 * v_rel, 0.0, 0.0);
    p.vel[1] = Vec3::new(-0.5 * v_rel, 0.0, 0.0);
    p
}

/// Run a head-on collision; returns (final relative normal velocity
/// (positive = separating), contact alive at the end).
fn collide(model: ContactModel, v_rel: f64) -> (f64, bool) {
    let m = model.material;
    let mass = m.particle_mass();
    let h = model.collision_time_step(m.radius(), mass, v_rel, 50.0);
    let gap = 4.0 * v_rel * h;
    let mut sys = DemSystem::new(two_particles(&m, v_rel, gap), model, Domain::open(), 0.1 * m.radius());
    let contact_time = 2.0 * model.collision_time_step(m.radius(), mass, v_rel, 1.0);
    let steps = ((20.0 * contact_time) / h) as usize + 100;
    for _ in 0..steps {
        sys.advance(h, 1, None, None);
    }
    let v = sys.particles.vel[1].x - sys.particles.vel[0].x;
    (v, sys.pairs.alive_count() > 0)
}

#[test]
fn restitution_of_head_on_collision_with_default_damping() {
    // The study's material at the weakest and strongest adhesion, and
    // without adhesion, over a range of impact speeds.
    println!("gamma     v_rel   e        stuck");
    for gamma in [0.0, 0.00385, 0.0577] {
        for v in [0.01, 0.1, 1.0] {
            let model = ContactModel::new(Material { surface_energy: gamma, ..Material::default() });
            let (v_out, stuck) = collide(model, v);
            let e = v_out.max(0.0) / v;
            println!("{gamma:<9} {v:<7} {e:<8.5} {stuck}");
            assert!(stuck || e < 0.05, "γ = {gamma}, v = {v}: e = {e}");
        }
    }
}

#[test]
fn energy_conserved_without_damping_and_adhesion() {
    let m = Material::default();
    let model = ContactModel { normal: crate::contact::Normal::Hertz, damping: crate::contact::Damping::Off, ..ContactModel::new(m) };
    let mass = m.particle_mass();
    let v_rel = 0.2;
    let h = model.collision_time_step(m.radius(), mass, v_rel, 2000.0);
    let gap = 10.0 * v_rel * h;
    let mut sys = DemSystem::new(two_particles(&m, v_rel, gap), model, Domain::open(), 0.1 * m.radius());
    let e0 = sys.particles.kinetic_energy();
    let mut touched = false;
    for _ in 0..6000 {
        sys.advance(h, 1, None, None);
        touched |= sys.pairs.alive_count() > 0;
    }
    assert!(touched, "the particles collided");
    assert_eq!(sys.pairs.alive_count(), 0, "and separated");
    let e1 = sys.particles.kinetic_energy();
    let rel = ((e1 - e0) / e0).abs();
    println!("relative energy change: {rel:e}");
    assert!(rel < 1e-6, "relative energy change {rel}");
    // Elastic rebound: restitution 1.
    let v = sys.particles.vel[1].x - sys.particles.vel[0].x;
    assert!(((v - v_rel) / v_rel).abs() < 1e-3);
}

#[test]
fn lone_particle_relaxes_with_stokes_time_constant() {
    let m = Material::default();
    let mut p = Particles::default();
    p.push(Vec3::zeros(), m.radius(), &m, 0);
    let mu = 0.0003;
    let fm = FluidForceModel { crowding: false, ..FluidForceModel::drag_only(mu, 1.0) };
    let u = Vec3::new(1e-6, -2e-6, 0.5e-6); // small slip: Re_p ~ 1e-4, so f − 1 ~ 3e-4
    let samples = [FluidSample { u, ..FluidSample::default() }];
    let mut sys = DemSystem::new(p, ContactModel::new(m), Domain::open(), 0.001);
    let mass = m.particle_mass();
    let dt = 0.01;
    let mut t = 0.0;
    for _ in 0..300 {
        // Hold f at the start of each particle step, as the integrator does.
        let slip = (sys.particles.vel[0] - u).norm();
        let f = fm.drag_factor(m.diameter, slip, 1.0);
        let tau = mass / (3.0 * std::f64::consts::PI * mu * m.diameter * f);
        let v0 = sys.particles.vel[0];
        sys.advance(dt, 4, Some((&fm, &samples)), None);
        t += dt;
        let expect = u + (v0 - u) * (-dt / tau).exp();
        assert!((sys.particles.vel[0] - expect).norm() <= 1e-13 * u.norm(), "t = {t}");
    }
    // Overall: with f → 1 as the slip decays, v − u decays at 1/τ_p, τ_p = m/(3πμd).
    let tau0 = mass / (3.0 * std::f64::consts::PI * mu * m.diameter);
    let ratio = (sys.particles.vel[0] - u).norm() / u.norm();
    let expect = (-t / tau0).exp();
    assert!(((ratio - expect) / expect).abs() < 2e-3, "{ratio} vs {expect}");
}

/// With every secondary force on, a particle in quiescent fluid (no
/// acceleration, no vorticity, no spin) relaxes with the added-mass time
/// `τ = (m + m_f/2)/(3π μ d f)`; the fluid impulse is still `m Δv`.
#[test]
fn added_mass_lengthens_the_relaxation_time_in_quiescent_fluid() {
    let m = Material::default();
    let mut p = Particles::default();
    p.push(Vec3::zeros(), m.radius(), &m, 0);
    let v0 = Vec3::new(2e-6, 1e-6, -1e-6);
    p.vel[0] = v0;
    let mu = 0.0003;
    let fm = FluidForceModel { crowding: false, ..FluidForceModel::new(mu, m.density_fluid) };
    assert_eq!(fm.forces, crate::fluid_force::SecondaryForces::ALL);
    let samples = [FluidSample::default()];
    let mut sys = DemSystem::new(p, ContactModel::new(m), Domain::open(), 0.001);
    let (mass, d) = (m.particle_mass(), m.diameter);
    let m_f = fm.displaced_mass(d);
    assert!(m_f > 0.05 * mass, "the added mass matters ({m_f} vs {mass})");
    let dt = 0.01;
    let mut j = [Vec3::zeros()];
    for k in 0..200 {
        let v = sys.particles.vel[0];
        let f = fm.drag_factor(d, v.norm(), 1.0);
        let tau = (mass + 0.5 * m_f) / (3.0 * std::f64::consts::PI * mu * d * f);
        sys.advance(dt, 4, Some((&fm, &samples)), Some(&mut j));
        let expect = v * (-dt / tau).exp();
        assert!((sys.particles.vel[0] - expect).norm() <= 1e-13 * v0.norm(), "step {k}");
        assert!((j[0] - (sys.particles.vel[0] - v) * mass).norm() <= 1e-15 * v0.norm() * mass);
    }
    // Without added mass the same particle relaxes faster, at τ_p = m/(3πμd f).
    let mut sys2 = DemSystem::new(sys.particles.clone(), ContactModel::new(m), Domain::open(), 0.001);
    sys2.particles.vel[0] = v0;
    let plain = FluidForceModel { forces: crate::fluid_force::SecondaryForces { added_mass: false, ..fm.forces }, ..fm };
    for _ in 0..200 {
        sys2.advance(dt, 4, Some((&plain, &samples)), None);
    }
    let (with, without) = (sys.particles.vel[0].norm() / v0.norm(), sys2.particles.vel[0].norm() / v0.norm());
    let tau_p = mass / (3.0 * std::f64::consts::PI * mu * d);
    let t = 200.0 * dt;
    assert!(((with.ln() / -t) * (mass + 0.5 * m_f) / mass * tau_p - 1.0).abs() < 1e-3, "rate {with}");
    assert!(((without.ln() / -t) * tau_p - 1.0).abs() < 1e-3, "rate {without}");
}

#[test]
fn fluid_impulse_accounts_for_all_momentum_change() {
    // Two touching particles in a moving fluid: m Δv = J_fluid + contact
    // impulses, and contact impulses cancel pairwise.
    let m = Material::default();
    let mut p = two_particles(&m, 0.05, 0.0);
    p.omega[0] = Vec3::new(0.0, 0.0, 3.0);
    let fm = FluidForceModel::new(0.0003, 1.0);
    let samples = vec![FluidSample { u: Vec3::new(0.1, 0.02, 0.0), void_fraction: 0.95, ..FluidSample::default() }; 2];
    let mut sys = DemSystem::new(p, ContactModel::new(m), Domain::open(), 0.002);
    let mut j = vec![Vec3::zeros(); 2];
    for _ in 0..50 {
        let p0 = sys.particles.momentum();
        sys.advance(0.005, 20, Some((&fm, &samples)), Some(&mut j));
        let dp = sys.particles.momentum() - p0;
        let jt = j[0] + j[1];
        assert!((dp - jt).norm() <= 1e-15 + 1e-12 * dp.norm(), "{dp:?} vs {jt:?}");
    }
}

/// The free path moves particles as sub-stepping them with the others
/// does, to round-off: a walled box with an agglomerate, a gas of free
/// particles (some thrown at the walls) and every fluid force on
/// (random samples); each particle step is taken both ways from the
/// same state, so that the list is rebuilt inside some particle steps
/// (free particles then rejoin the others mid-step) and not in others,
/// and particles meet, stick and bounce off the walls. The differences
/// are the round-off of the closed-form sums against the sub-steps'
/// term-by-term ones, grown by the contacts over one particle step
/// (measured: at most 5e-13 relative, in the spin); the bound 1e-11
/// is far below any physical change.
#[test]
fn free_particles_move_as_when_every_particle_is_sub_stepped() {
    let m = Material::default();
    let d = m.diameter;
    let mut rng = crate::rng::Rng::new(21);
    let mut p = crate::cluster::random_attachment(40, &m, 3);
    let centre = p.pos.iter().sum::<Vec3>() / p.len() as f64;
    for x in p.pos.iter_mut() {
        *x -= centre;
    }
    let (half_y, half) = (0.5, 1.0);
    let free_of = |p: &Particles, x: &Vec3| p.pos.iter().all(|y| (y - x).norm() > 1.2 * d);
    while p.len() < 500 {
        let near_wall = p.len() % 25 == 0;
        let y = if near_wall { (half_y - 0.6 * d) * if rng.uniform() < 0.5 { 1.0 } else { -1.0 } } else { (2.0 * rng.uniform() - 1.0) * (half_y - d) };
        let x = Vec3::new((2.0 * rng.uniform() - 1.0) * half, y, (2.0 * rng.uniform() - 1.0) * half);
        if free_of(&p, &x) {
            p.push(x, m.radius(), &m, 1);
            let mut v = rng.vec(0.1);
            if near_wall {
                v.y = 0.2 * y.signum();
            }
            *p.vel.last_mut().unwrap() = v;
        }
    }
    let domain = Domain { lo: [-half, -half_y, -half], hi: [half, half_y, half], periodic: [true, false, true] };
    let model = ContactModel::new(m);
    let fm = FluidForceModel::with(0.0003, 1.0, data_schema::SecondaryForces::ALL);
    let samples: Vec<FluidSample> = (0..p.len()).map(|_| FluidSample { u: rng.vec(0.1), vorticity: rng.vec(1.0), void_fraction: 0.95, accel: rng.vec(0.5) }).collect();
    let dt = 0.004;
    let n_sub = (dt / model.collision_time_step(m.radius(), m.particle_mass(), 0.3, 30.0)).ceil() as usize;
    let mut reference = DemSystem::new(p.clone(), model, domain, 0.1 * d);
    reference.walls = vec![Wall::new(1, -half_y, 1.0, &m), Wall::new(1, half_y, -1.0, &m)];
    reference.free_path = false;
    reference.par_min_work = 0;
    let (mut j_ref, mut j_free) = (vec![Vec3::zeros(); p.len()], vec![Vec3::zeros(); p.len()]);
    let (mut free_steps, mut wall_hits, mut worst) = (0, 0, [0.0f64; 4]);
    let rebuilds0 = reference.pairs.rebuilds;
    for _ in 0..60 {
        let mut free = reference.clone();
        free.free_path = true;
        free.advance(dt, n_sub, Some((&fm, &samples)), Some(&mut j_free));
        reference.advance(dt, n_sub, Some((&fm, &samples)), Some(&mut j_ref));
        assert_eq!((free.pairs.rebuilds, &free.pairs.pairs), (reference.pairs.rebuilds, &reference.pairs.pairs), "the list is rebuilt at the same sub-steps");
        let (a, b) = (&free.particles, &reference.particles);
        for i in 0..p.len() {
            let diff = [domain.minimal_image(a.pos[i] - b.pos[i]).norm(), (a.vel[i] - b.vel[i]).norm(), (a.omega[i] - b.omega[i]).norm(), (j_free[i] - j_ref[i]).norm()];
            // The impulse against the particle's momentum (it can be a small difference of two).
            let scale = [d, b.vel[i].norm(), b.omega[i].norm(), b.mass[i] * b.vel[i].norm()];
            for k in 0..4 {
                worst[k] = worst[k].max(diff[k] / scale[k].max(1e-300));
            }
        }
        free_steps += free.free.iter().any(|&f| f) as usize;
        wall_hits += b.pos.iter().filter(|x| half_y - x.y.abs() < m.radius()).count();
    }
    assert!(worst.iter().all(|&w| w < 1e-11), "largest relative differences (position/d, velocity, spin, impulse): {worst:?}");
    assert_eq!(free_steps, 60, "the free path ran in every step");
    let rebuilds = reference.pairs.rebuilds - rebuilds0;
    assert!((5..60).contains(&rebuilds), "rebuilds inside some steps and not in others: {rebuilds}");
    assert!(wall_hits > 0, "particles touched the walls");
}

#[test]
fn results_do_not_depend_on_thread_count() {
    let m = Material { surface_energy: 0.03, ..Material::default() };
    let mut rng = crate::rng::Rng::new(5);
    let mut p = Particles::default();
    // A dense random cluster with many contacts.
    while p.len() < 1500 {
        let x = rng.vec(0.3);
        if p.pos.iter().all(|y| (y - x).norm() > 0.0395) {
            p.push(x, m.radius(), &m, 0);
            let v = rng.vec(0.05);
            *p.vel.last_mut().unwrap() = v;
        }
    }
    let run = |threads: usize| {
        let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build().unwrap();
        pool.install(|| {
            let mut sys = DemSystem::new(p.clone(), ContactModel::new(m), Domain::open(), 0.004);
            sys.par_min_work = 0; // exercise the parallel path
            for _ in 0..200 {
                sys.advance(2e-4, 2, None, None);
            }
            sys.particles
        })
    };
    let a = run(1);
    let b = run(3);
    assert_eq!(a, b, "bitwise identical");
}
