//! The contact-network diagnostics of stage 2's `/timeseries/contacts`
//! (docs/methods.md, "Contact events"), on constructed two-particle cases:
//! a contact that slides, one that rolls, one that breaks and re-forms.
use data_schema::Material;
use dem::contact::ContactModel;
use dem::domain::Domain;
use dem::history::PairState;
use dem::integrate::DemSystem;
use dem::relax::{contact_changes, contact_state};
use dem::{Particles, Vec3};

fn material() -> Material {
    Material { surface_energy: 0.01, young: 2e5, theta_crit: 0.01, ..Material::default() }
}

/// Two particles in contact along x at the zero-force overlap, with the
/// springs `xi_s`, `xi_r`.
fn pair(xi_s: Vec3, xi_r: Vec3) -> DemSystem {
    let m = material();
    let model = ContactModel::new(m);
    let r = m.radius();
    let d0 = model.pair_constants(r, r, 1.0, 1.0).jkr.equilibrium_overlap();
    let mut p = Particles::default();
    p.push(Vec3::new(-(r - d0 / 2.0), 0.0, 0.0), r, &m, 0);
    p.push(Vec3::new(r - d0 / 2.0, 0.0, 0.0), r, &m, 0);
    let mut sys = DemSystem::new(p, model, Domain::open(), 0.1 * r);
    sys.pairs.rebuild(&sys.particles, &sys.domain, &sys.model);
    sys.pairs.import_history(&[([0, 1], PairState { xi_s, xi_r, alive: true, jkr_cache: 0.0 })]).unwrap();
    sys
}

fn edges(sys: &DemSystem) -> Vec<[u32; 2]> {
    sys.contact_edges()
}

#[test]
fn broken_and_formed_contacts_are_the_differences_of_the_two_graphs() {
    assert_eq!(contact_changes(&[], &[]), (0, 0));
    assert_eq!(contact_changes(&[[0, 1], [1, 2]], &[[1, 2], [0, 1]]), (0, 0), "order does not matter");
    assert_eq!(contact_changes(&[[0, 1], [1, 2], [2, 3]], &[[1, 2], [3, 4]]), (2, 1));
    assert_eq!(contact_changes(&[[0, 1]], &[]), (1, 0));
    assert_eq!(contact_changes(&[], &[[0, 1], [0, 2]]), (0, 2));
}

#[test]
fn a_contact_pulled_apart_breaks_and_pushed_back_re_forms() {
    let mut sys = pair(Vec3::zeros(), Vec3::zeros());
    sys.compute_contact_forces(0.0);
    let before = edges(&sys);
    assert_eq!(before, vec![[0, 1]]);
    // Within the necking range (δ > −δ_c) it holds; beyond it, it breaks.
    let jkr = sys.model.pair_constants(material().radius(), material().radius(), 1.0, 1.0).jkr;
    let gap = |sys: &mut DemSystem, delta: f64| {
        let r = material().radius();
        sys.particles.pos[0] = Vec3::new(-(r - delta / 2.0), 0.0, 0.0);
        sys.particles.pos[1] = Vec3::new(r - delta / 2.0, 0.0, 0.0);
        sys.compute_contact_forces(0.0);
    };
    gap(&mut sys, -0.5 * jkr.delta_c);
    assert_eq!(contact_changes(&before, &edges(&sys)), (0, 0), "necking: still in contact");
    gap(&mut sys, -1.01 * jkr.delta_c);
    let apart = edges(&sys);
    assert_eq!(contact_changes(&before, &apart), (1, 0), "broken");
    // Back within the necking range it stays apart (hysteresis), and it
    // re-forms only on touching (δ ≥ 0).
    gap(&mut sys, -0.5 * jkr.delta_c);
    assert_eq!(contact_changes(&apart, &edges(&sys)), (0, 0));
    gap(&mut sys, 0.1 * jkr.delta_c);
    assert_eq!(contact_changes(&apart, &edges(&sys)), (0, 1), "re-formed");
    assert_eq!(contact_state(&sys.particles, &sys.live_contacts(), &sys.model).contacts, 1);
}

#[test]
fn a_contact_sliding_or_rolling_counts_at_its_yield() {
    let m = material();
    let model = ContactModel::new(m);
    let r = m.radius();
    let pc = model.pair_constants(r, r, 1.0, 1.0);
    // Springs at half their limits: neither yields.
    let f_c = pc.jkr.f_c;
    let slide_limit = m.friction * 2.0 * f_c / (pc.k_t_per_a * pc.jkr.a0);
    let mut sys = pair(Vec3::new(0.0, 0.5 * slide_limit, 0.0), Vec3::new(0.0, 0.0, 0.5 * pc.xi_crit));
    sys.compute_contact_forces(0.0);
    let s = contact_state(&sys.particles, &sys.live_contacts(), &sys.model);
    assert_eq!((s.at_sliding_yield, s.at_rolling_yield), (0.0, 0.0), "{s:?}");
    // A sliding spring driven past the Coulomb limit is truncated to it by
    // the contact law: the contact slides.
    let mut sys = pair(Vec3::new(0.0, 3.0 * slide_limit, 0.0), Vec3::zeros());
    sys.compute_contact_forces(0.0);
    let s = contact_state(&sys.particles, &sys.live_contacts(), &sys.model);
    assert_eq!((s.at_sliding_yield, s.at_rolling_yield), (1.0, 0.0), "{s:?}");
    // Counter-rotating particles roll: the rolling spring grows to θ_crit R*
    // and stays there.
    let mut sys = pair(Vec3::zeros(), Vec3::zeros());
    sys.particles.omega[0] = Vec3::new(0.0, 0.0, 1.0);
    sys.particles.omega[1] = Vec3::new(0.0, 0.0, -1.0);
    let dt = dem::coupling::Exchange::collision_dt(&model, 2.0);
    let mut rolled = false;
    for _ in 0..2000 {
        sys.particles.omega[0] = Vec3::new(0.0, 0.0, 1.0);
        sys.particles.omega[1] = Vec3::new(0.0, 0.0, -1.0);
        sys.advance(dt, 1, None, None);
        let s = contact_state(&sys.particles, &sys.live_contacts(), &sys.model);
        rolled |= s.at_rolling_yield == 1.0;
    }
    assert!(rolled, "the rolling spring reached its limit");
    let st = sys.live_contacts()[0].1;
    assert!(st.xi_r.norm() <= pc.xi_crit * (1.0 + 1e-12), "{st:?}");
}
