//! The initial contact state (docs/methods.md, "Initial contact state") on
//! one contact of two particles with known overlap and springs, against the
//! JKR closed forms: δ0 = a0²/(3R*), δ_c = a0²/(2·6^(1/3) R*),
//! a0 = (9π γ R*²/E*)^(1/3), E* = E/(2(1 − σ²)), R* = r/2.
use data_schema::{InitialState, Material};
use dem::history::PairState;
use dem::{ContactModel, Particles, Vec3};
use shear_collide::run::prepare_contacts;

/// Growth (the file's) and case surface energies: the growth's 30× the case's,
/// as in the study's cases on grown agglomerates.
const GROWTH: f64 = 0.3;
const CASE: f64 = 0.01;

fn material(gamma: f64) -> Material {
    Material { surface_energy: gamma, young: 2e5, theta_crit: 0.01, ..Material::default() }
}

/// (δ0, δ_c) of two equal particles of `m` (closed forms).
fn jkr_overlaps(m: &Material) -> (f64, f64) {
    let r_star = m.radius() / 2.0;
    let e_star = m.young / (2.0 * (1.0 - m.poisson * m.poisson));
    let a0 = (9.0 * std::f64::consts::PI * m.surface_energy * r_star * r_star / e_star).cbrt();
    (a0 * a0 / (3.0 * r_star), a0 * a0 / (2.0 * 6f64.cbrt() * r_star))
}

/// Two particles in contact along x at overlap `delta`: the rolling spring
/// at its limit θ_crit R* (along y), a sliding spring of a tenth of the
/// rolling limit (along z), as a growth leaves them.
fn pair(delta: f64) -> (Particles, Vec<([u32; 2], PairState)>) {
    let m = material(GROWTH);
    let r = m.radius();
    let mut p = Particles::default();
    p.push(Vec3::new(-(r - delta / 2.0), 0.0, 0.0), r, &m, 0);
    p.push(Vec3::new(r - delta / 2.0, 0.0, 0.0), r, &m, 0);
    let xi_crit = m.theta_crit * r / 2.0;
    let st = PairState { xi_s: Vec3::new(0.0, 0.0, 0.1 * xi_crit), xi_r: Vec3::new(0.0, xi_crit, 0.0), alive: true, jkr_cache: 0.0 };
    (p, vec![([0, 1], st)])
}

fn overlap(p: &Particles) -> f64 {
    2.0 * p.radius[0] - (p.pos[1] - p.pos[0]).norm()
}

fn close(a: f64, b: f64, rel: f64) -> bool {
    (a - b).abs() <= rel * b.abs()
}

#[test]
fn as_grown_keeps_the_overlap_and_the_springs_and_reports_them_at_the_cases_material() {
    let (d0_growth, _) = jkr_overlaps(&material(GROWTH));
    let (d0_case, dc_case) = jkr_overlaps(&material(CASE));
    let (mut p, mut c) = pair(d0_growth);
    let (p0, c0) = (p.pos.clone(), c.clone());
    let case = ContactModel::new(material(CASE));
    let r = prepare_contacts(&mut p, &mut c, &case, GROWTH, InitialState::AsGrown, 1.0).unwrap();
    assert_eq!(p.pos, p0);
    assert_eq!(c, c0);
    assert!(r.relaxation.is_none() && r.relax_gamma.is_none(), "{r:?}");
    assert_eq!(r.as_read, r.at_start);
    let s = r.at_start;
    assert_eq!(s.contacts, 1);
    assert_eq!(s.at_rolling_yield, 1.0, "the rolling spring sits at θ_crit R*: {s:?}");
    // Under the case's γ the overlap made at the growth's is (δ0(γ_g) − δ0(γ_c))/δ_c(γ_c) off.
    let want = (d0_growth - d0_case) / dc_case;
    assert!(close(s.max_overlap_offset, want, 1e-9), "{} vs {want}", s.max_overlap_offset);
    assert!(want > 5.0, "30× the case's γ is far from its equilibrium: {want}");
    // The sliding limit μ_f |F_ne + 2F_c| at that overlap is far above a
    // spring of 0.1 ξ_crit: not at its yield.
    assert_eq!(s.at_sliding_yield, 0.0, "{s:?}");
}

#[test]
fn a_sliding_spring_at_its_coulomb_limit_counts_as_at_its_yield() {
    let m = material(CASE);
    let case = ContactModel::new(m);
    let (d0, _) = jkr_overlaps(&m);
    let (p, mut c) = pair(d0);
    // At δ0 the normal force is 0: the limit is μ_f 2F_c, F_c = 3πγR*;
    // the spring force is k_T a0 |ξ_s| with k_T = 8G* a per unit a.
    let r_star = m.radius() / 2.0;
    let f_c = 3.0 * std::f64::consts::PI * m.surface_energy * r_star;
    let pc = case.pair_constants(m.radius(), m.radius(), p.mass[0], p.mass[1]);
    let xi_limit = m.friction * 2.0 * f_c / (pc.k_t_per_a * pc.jkr.a0);
    c[0].1.xi_s = Vec3::new(0.0, 0.0, xi_limit);
    assert_eq!(dem::relax::contact_state(&p, &c, &case).at_sliding_yield, 1.0);
    c[0].1.xi_s = Vec3::new(0.0, 0.0, 0.99 * xi_limit);
    assert_eq!(dem::relax::contact_state(&p, &c, &case).at_sliding_yield, 0.0);
    assert!(dem::relax::contact_state(&p, &c, &case).max_overlap_offset < 1e-9, "at δ0");
}

/// Relaxed at `gamma`: the pair sits at δ0(γ) with its springs released
/// (net torque below the relaxation's 1e-7 F_c r), and the report at t = 0
/// gives the offset of δ0(γ) from the case's equilibrium.
fn relaxes_to(state: InitialState, gamma: f64) {
    let (d0_growth, _) = jkr_overlaps(&material(GROWTH));
    let (d0, _) = jkr_overlaps(&material(gamma));
    let (d0_case, dc_case) = jkr_overlaps(&material(CASE));
    let (mut p, mut c) = pair(d0_growth);
    let case = ContactModel::new(material(CASE));
    let r = prepare_contacts(&mut p, &mut c, &case, GROWTH, state, 1.0).unwrap();
    let rx = r.relaxation.expect("relaxed");
    assert!(rx.converged, "{rx:?}");
    assert_eq!(r.relax_gamma, Some(gamma));
    assert_eq!(c.len(), 1, "the contact survives");
    assert!(close(overlap(&p), d0, 1e-5), "{state:?}: overlap {} vs δ0(γ = {gamma}) = {d0}", overlap(&p));
    let s = r.at_start;
    assert_eq!((s.at_rolling_yield, s.at_sliding_yield), (0.0, 0.0), "{state:?}: {s:?}");
    // At a = a0 the rolling torque is k_R |ξ_R| = 4 F_c |ξ_R|, and the
    // relaxation leaves net torques below 1e-7 F_c r (the sliding spring's
    // torque is about another axis and cannot cancel it).
    let r_p = material(GROWTH).radius();
    assert!(c[0].1.xi_r.norm() <= 1e-7 * r_p / 4.0 * (1.0 + 1e-3), "{:?}", c[0].1);
    assert!(c[0].1.xi_r.norm() < 1e-4 * material(GROWTH).theta_crit * r_p / 2.0, "far below the limit: {:?}", c[0].1);
    let want = (d0 - d0_case).abs() / dc_case;
    assert!((s.max_overlap_offset - want).abs() < 1e-4 * want.max(1.0), "{state:?}: {} vs {want}", s.max_overlap_offset);
    assert_eq!(r.as_read.at_rolling_yield, 1.0, "as read: the growth's springs");
    assert!(p.vel.iter().chain(&p.omega).all(|v| *v == Vec3::zeros()), "at rest");
}

#[test]
fn relaxed_at_the_growth_the_case_or_a_given_gamma_sits_at_that_gammas_equilibrium() {
    relaxes_to(InitialState::RelaxedAtGrowth, GROWTH);
    relaxes_to(InitialState::RelaxedAtCase, CASE);
    relaxes_to(InitialState::RelaxedAt { gamma: 0.05, max_steps: None }, 0.05);
}

#[test]
fn a_limited_relaxation_stops_after_its_steps() {
    let (d0_growth, _) = jkr_overlaps(&material(GROWTH));
    let (mut p, mut c) = pair(d0_growth);
    let case = ContactModel::new(material(CASE));
    let r = prepare_contacts(&mut p, &mut c, &case, GROWTH, InitialState::RelaxedAt { gamma: CASE, max_steps: Some(3) }, 1.0).unwrap();
    let rx = r.relaxation.unwrap();
    assert_eq!(rx.steps, 3);
    assert!(!rx.converged);
    assert!(r.at_start.max_overlap_offset < r.as_read.max_overlap_offset, "three steps move towards the case's equilibrium: {r:?}");
    let bad = prepare_contacts(&mut p, &mut c, &case, GROWTH, InitialState::RelaxedAt { gamma: -1.0, max_steps: None }, 1.0);
    assert!(bad.unwrap_err().contains("gamma"));
}
