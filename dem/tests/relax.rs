//! Relaxation before t = 0 (docs/methods.md §4): an agglomerate built at one γ
//! relaxes to the JKR equilibrium of another; relaxing a relaxed
//! agglomerate changes nothing; a relaxed agglomerate stays at rest in
//! quiescent fluid.
use data_schema::Material;
use dem::contact::ContactModel;
use dem::domain::Domain;
use dem::fluid_force::{FluidForceModel, FluidSample};
use dem::integrate::DemSystem;
use dem::relax::{relax, RelaxOptions};
use dem::Vec3;

fn materials() -> (Material, Material) {
    let m0 = Material::default();
    (m0, Material { surface_energy: 1.5 * m0.surface_energy, ..m0 })
}

fn dt(m: &Material) -> f64 {
    dem::coupling::Exchange::collision_dt(&ContactModel::new(*m), 2.0)
}

#[test]
fn an_fcc_ball_relaxes_to_the_new_equilibrium_distance_and_a_relaxed_one_is_untouched() {
    let (m0, m1) = materials();
    // An FCC ball at γ0's contact distance: at γ1 every contact must reach
    // γ1's JKR equilibrium distance, the lattice scaled uniformly.
    let mut p = dem::cluster::fcc_ball(150, &m0);
    let n = p.len();
    let mut contacts = Vec::new();
    let model = ContactModel::new(m1);
    let rep = relax(&mut p, &mut contacts, &model, dt(&m1), &RelaxOptions::default()).unwrap();
    println!("{n} particles: {rep:?}");
    assert!(rep.converged, "{rep:?}");
    let (d0, d1) = (dem::cluster::contact_distance(&m0), dem::cluster::contact_distance(&m1));
    assert!(d1 < d0, "more adhesion, more overlap");
    for ([i, j], _) in &contacts {
        let d = (p.pos[*i as usize] - p.pos[*j as usize]).norm();
        assert!(((d - d1) / d1).abs() < 1e-6, "contact ({i}, {j}) at {d}, equilibrium {d1} (built at {d0})");
    }
    assert!(((rep.rg_after / rep.rg_before) - d1 / d0).abs() < 1e-6, "Rg scales with the contact distance: {rep:?}");
    assert_eq!(rep.coordination_before, 0.0, "no stored contacts: the overlaps become contacts");
    assert!(rep.coordination_after > 6.0, "{rep:?}");
    assert!(p.vel.iter().chain(&p.omega).all(|v| *v == Vec3::zeros()), "left at rest");
    // Again: already relaxed, so nothing moves beyond what the residual
    // (≤ 1e-7 F_c) allows: under 1e-4 of what the first relaxation moved.
    let (pos, cts) = (p.pos.clone(), contacts.clone());
    let again = relax(&mut p, &mut contacts, &model, dt(&m1), &RelaxOptions::default()).unwrap();
    println!("again: {again:?}");
    assert!(again.converged);
    let moved = p.pos.iter().zip(&pos).map(|(a, b)| (a - b).norm()).fold(0.0, f64::max);
    assert!(moved < 1e-4 * rep.max_displacement, "moved {moved}, first relaxation {}", rep.max_displacement);
    assert!((again.rg_after - again.rg_before).abs() < 1e-4 * (rep.rg_after - rep.rg_before).abs(), "{again:?}");
    assert_eq!(contacts.iter().map(|c| c.0).collect::<Vec<_>>(), cts.iter().map(|c| c.0).collect::<Vec<_>>());
}

#[test]
fn a_relaxed_tree_stays_at_rest_in_quiescent_fluid() {
    let (m0, m1) = materials();
    let mut p = dem::cluster::random_attachment(80, &m0, 3);
    let mut contacts = Vec::new();
    let model = ContactModel::new(m1);
    let rep = relax(&mut p, &mut contacts, &model, dt(&m1), &RelaxOptions::default()).unwrap();
    println!("{rep:?}");
    assert!(rep.converged, "{rep:?}");
    assert_eq!(rep.coordination_after, 2.0 * 79.0 / 80.0, "a tree keeps its contacts");
    assert!(((rep.rg_after - rep.rg_before) / rep.rg_before).abs() < 0.01, "{rep:?}");
    // In quiescent fluid (u = 0, ε = 1, every force on) for one time unit of
    // stage-2 steps: nothing drives it, so it stays where it is.
    let start = p.pos.clone();
    let mut sys = DemSystem::new(p, model, Domain::open(), 0.1 * m1.radius());
    sys.pairs.rebuild(&sys.particles, &sys.domain, &sys.model);
    sys.pairs.import_history(&contacts).unwrap();
    let fluid = FluidForceModel::new(3e-4 * m1.density_fluid, m1.density_fluid);
    let samples = vec![FluidSample::default(); sys.len()];
    let step = 0.005;
    let n_sub = (step / dt(&m1)).ceil() as usize;
    for _ in 0..200 {
        sys.advance(step, n_sub, Some((&fluid, &samples)), None);
    }
    let moved = sys.particles.pos.iter().zip(&start).map(|(a, b)| (a - b).norm()).fold(0.0, f64::max);
    let speed = sys.particles.vel.iter().map(|v| v.norm()).fold(0.0, f64::max);
    println!("after t = 1: largest displacement {moved:.3e} (d = {}), speed {speed:.3e}", m1.diameter);
    // At rest on the shear flow's scales (S Rg ≈ 0.1, S Rg t ≈ 2.5 d): what
    // moves is the residual (≤ 1e-7 F_c) finishing the relaxation.
    assert!(moved < 1e-4 * m1.diameter, "moved {moved}");
    assert!(speed < 1e-6, "speed {speed}");
    assert_eq!(sys.live_contacts().len(), 79);
}
