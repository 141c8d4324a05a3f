//! Relaxation of an agglomerate at a case's material before `t = 0`
//! (docs/methods.md §4): an agglomerate built or grown at another surface energy γ
//! (or E) carries overlaps and springs that are not in equilibrium at the
//! case's; it is relaxed by the DEM alone — no fluid, open domain, no walls
//! — with the contact model's own damping and a FIRE minimiser (Bitzek et
//! al. 2006: velocities mixed toward the force direction and the step grown
//! up to 4 collision steps while the power `F·v + T·ω` is positive; zeroed,
//! and the step halved, when it turns negative)
//! until every particle's net contact force is below `force_tol · F_c` and
//! its net torque below `force_tol · F_c r` (F_c the pair's JKR pull-off
//! force `3πγR*`).
//!
//! An agglomerate that already meets the criterion is returned untouched
//! (zero steps). Re-importing the contacts re-evaluates the springs and the
//! warm-started JKR solutions, which moves the residual by about 1e-8 F_c
//! (the floor the minimiser reaches in an agglomerate of 600 contacts, hence
//! the default tolerance 1e-7), so relaxing a relaxed agglomerate may take a
//! few steps, moving particles by far less than the residual could.
use crate::agglomerate::radius_of_gyration;
use crate::contact::ContactModel;
use crate::domain::Domain;
use crate::history::PairState;
use crate::integrate::DemSystem;
use crate::particles::Particles;
use crate::Vec3;

/// When the relaxation stops.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct RelaxOptions {
    /// Largest net force (units of F_c) and torque (units of F_c r) left.
    pub force_tol: f64,
    /// Most DEM steps.
    pub max_steps: usize,
}

impl Default for RelaxOptions {
    fn default() -> Self {
        Self { force_tol: 1e-7, max_steps: 500_000 }
    }
}

/// What a relaxation did (recorded in the stage-2 run file).
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct RelaxReport {
    pub steps: usize,
    pub converged: bool,
    /// DEM time step used.
    pub dt: f64,
    pub rg_before: f64,
    pub rg_after: f64,
    pub coordination_before: f64,
    pub coordination_after: f64,
    /// Largest particle displacement.
    pub max_displacement: f64,
    /// Largest net force left, in units of F_c.
    pub max_force: f64,
}

/// The state of an agglomerate's contacts under a contact model: how many
/// springs sit at (or beyond) their yield limit and how far the overlaps
/// are from the model's equilibrium (docs/methods.md, "Initial contact
/// state"; recorded per case at t = 0).
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct ContactState {
    /// Live contacts.
    pub contacts: usize,
    /// Fraction of them whose rolling spring is at its limit
    /// `|ξ_R| = θ_crit R*` (or beyond).
    pub at_rolling_yield: f64,
    /// Fraction whose sliding force `k_T a |ξ_s|` is at the Coulomb limit
    /// `μ_f |F_ne + 2F_c|` (or beyond).
    pub at_sliding_yield: f64,
    /// Largest `|δ − δ0| / δ_c` over them (δ0 the zero-force overlap, δ_c
    /// the critical overlap, both of the model).
    pub max_overlap_offset: f64,
    /// Median `|δ − δ0| / δ_c`.
    pub median_overlap_offset: f64,
}

/// Relative margin below a limit at which a spring counts as at its limit
/// (a spring truncated to its limit sits there to round-off).
const AT_LIMIT: f64 = 1.0 - 1e-9;

/// The [`ContactState`] of the live `contacts` among particles `p` under `model`.
pub fn contact_state(p: &Particles, contacts: &[([u32; 2], PairState)], model: &ContactModel) -> ContactState {
    let mut rolling = 0usize;
    let mut sliding = 0usize;
    let mut offsets = Vec::with_capacity(contacts.len());
    for ([i, j], st) in contacts.iter().filter(|(_, s)| s.alive) {
        let (i, j) = (*i as usize, *j as usize);
        let pc = model.pair_constants(p.radius[i], p.radius[j], p.mass[i], p.mass[j]);
        let delta = p.radius[i] + p.radius[j] - (p.pos[j] - p.pos[i]).norm();
        let (a, f_ne) = pc.jkr.force(delta);
        if st.xi_r.norm() >= AT_LIMIT * pc.xi_crit {
            rolling += 1;
        }
        let f_crit = crate::contact::sliding::critical_force(model.material.friction, f_ne, pc.jkr.f_c);
        if pc.k_t_per_a * a * st.xi_s.norm() >= AT_LIMIT * f_crit {
            sliding += 1;
        }
        if pc.jkr.delta_c > 0.0 {
            offsets.push((delta - pc.jkr.equilibrium_overlap()).abs() / pc.jkr.delta_c);
        }
    }
    let live = contacts.iter().filter(|(_, s)| s.alive).count();
    offsets.sort_by(f64::total_cmp);
    ContactState {
        contacts: live,
        at_rolling_yield: rolling as f64 / live.max(1) as f64,
        at_sliding_yield: sliding as f64 / live.max(1) as f64,
        max_overlap_offset: offsets.last().copied().unwrap_or(0.0),
        median_overlap_offset: offsets.get(offsets.len() / 2).copied().unwrap_or(0.0),
    }
}

/// Contacts broken and formed between two states of the contact graph:
/// `(broken, formed)` = (pairs in `before` but not in `after`, pairs in
/// `after` but not in `before`). Both lists hold pairs `[i, j]` with
/// `i < j`, in any order. A contact that breaks and re-forms between the two
/// states counts in neither.
pub fn contact_changes(before: &[[u32; 2]], after: &[[u32; 2]]) -> (usize, usize) {
    let sorted = |v: &[[u32; 2]]| {
        let mut v = v.to_vec();
        v.sort_unstable();
        v.dedup();
        v
    };
    let (a, b) = (sorted(before), sorted(after));
    let common = {
        let (mut i, mut j, mut n) = (0, 0, 0);
        while i < a.len() && j < b.len() {
            match a[i].cmp(&b[j]) {
                std::cmp::Ordering::Less => i += 1,
                std::cmp::Ordering::Greater => j += 1,
                std::cmp::Ordering::Equal => {
                    n += 1;
                    i += 1;
                    j += 1;
                }
            }
        }
        n
    };
    (a.len() - common, b.len() - common)
}

/// FIRE constants (Bitzek et al. 2006).
const ALPHA0: f64 = 0.1;
const F_ALPHA: f64 = 0.99;
const N_MIN: usize = 5;
const F_INC: f64 = 1.1;
const F_DEC: f64 = 0.5;
/// Largest step, in units of the given collision step (which resolves the
/// contact period several tens of times; Verlet is stable to a third of it).
const DT_MAX: f64 = 4.0;

fn at_rest(p: &mut Particles) {
    p.vel.iter_mut().chain(p.omega.iter_mut()).for_each(|v| *v = Vec3::zeros());
}

/// Relax the agglomerate `p` with its live contacts `contacts` at `model`'s
/// material; on return `p` is at rest and `contacts` holds the relaxed
/// contacts (those still alive). `dt` is the DEM step (a collision sub-step
/// of the model).
pub fn relax(p: &mut Particles, contacts: &mut Vec<([u32; 2], PairState)>, model: &ContactModel, dt: f64, opts: &RelaxOptions) -> Result<RelaxReport, String> {
    // One agglomerate is too small a job to share out per step: on one
    // thread the many short steps skip the pool's wake-ups (the result is
    // the same on any number of threads).
    let pool = rayon::ThreadPoolBuilder::new().num_threads(1).build().map_err(|e| format!("relaxation: {e}"))?;
    pool.install(|| relax_here(p, contacts, model, dt, opts))
}

fn relax_here(p: &mut Particles, contacts: &mut Vec<([u32; 2], PairState)>, model: &ContactModel, dt: f64, opts: &RelaxOptions) -> Result<RelaxReport, String> {
    let n = p.len();
    // Mean coordination: 2 × live contacts / N.
    let coordination = |c: &[([u32; 2], PairState)]| 2.0 * c.iter().filter(|(_, s)| s.alive).count() as f64 / n as f64;
    let rg_before = radius_of_gyration(&p.pos);
    let coordination_before = coordination(contacts);
    let start = p.pos.clone();
    let mut sys = DemSystem::new(std::mem::take(p), *model, Domain::open(), 0.1 * model.material.radius());
    at_rest(&mut sys.particles);
    sys.pairs.rebuild(&sys.particles, &sys.domain, &sys.model);
    sys.pairs.import_history(contacts).map_err(|pr| format!("relaxation: stored contact {pr:?} is not a neighbour pair"))?;
    sys.compute_contact_forces(0.0);
    let r = model.material.radius();
    let f_c = model.pair_constants(r, r, 1.0, 1.0).jkr.f_c;
    let residual = |s: &DemSystem| {
        let f = s.contact_force.iter().map(|f| f.norm()).fold(0.0, f64::max) / f_c;
        let t = s.contact_torque.iter().map(|t| t.norm()).fold(0.0, f64::max) / (f_c * r);
        f.max(t)
    };
    let mut alpha = ALPHA0;
    let mut h = dt;
    let mut positive = 0;
    let mut steps = 0;
    let mut res = residual(&sys);
    while res > opts.force_tol && steps < opts.max_steps {
        sys.advance(h, 1, None, None);
        steps += 1;
        let ps = &mut sys.particles;
        let (f, t) = (&sys.contact_force, &sys.contact_torque);
        let power: f64 = (0..n).map(|i| f[i].dot(&ps.vel[i]) + t[i].dot(&ps.omega[i])).sum();
        if power > 0.0 {
            // v ← (1 − α) v + α |v| F̂, translation and rotation each with its own norms.
            let mix = |v: &mut [Vec3], g: &[Vec3]| {
                let vn = v.iter().map(|x| x.norm_squared()).sum::<f64>().sqrt();
                let gn = g.iter().map(|x| x.norm_squared()).sum::<f64>().sqrt();
                if gn > 0.0 {
                    for (x, y) in v.iter_mut().zip(g) {
                        *x = *x * (1.0 - alpha) + y * (alpha * vn / gn);
                    }
                }
            };
            mix(&mut ps.vel, f);
            mix(&mut ps.omega, t);
            positive += 1;
            if positive > N_MIN {
                alpha *= F_ALPHA;
                h = (h * F_INC).min(DT_MAX * dt);
            }
        } else {
            at_rest(ps);
            h *= F_DEC;
            alpha = ALPHA0;
            positive = 0;
        }
        res = residual(&sys);
        if !res.is_finite() {
            return Err(format!("relaxation: non-finite contact force after {steps} steps"));
        }
        if res <= 0.3 * opts.force_tol {
            // Converged while moving (to 0.3 of the tolerance, so that the
            // state at rest is not left just above it): the damping
            // forces are in the sum. Judge the state at rest, as it is returned.
            at_rest(&mut sys.particles);
            sys.compute_contact_forces(0.0);
            res = residual(&sys);
            alpha = ALPHA0;
            h = dt;
            positive = 0;
        }
    }
    let live = sys.live_contacts();
    *contacts = live;
    let mut out = std::mem::take(&mut sys.particles);
    at_rest(&mut out);
    let max_displacement = out.pos.iter().zip(&start).map(|(a, b)| (a - b).norm()).fold(0.0, f64::max);
    let report = RelaxReport {
        steps,
        converged: res <= opts.force_tol,
        dt,
        rg_before,
        rg_after: radius_of_gyration(&out.pos),
        coordination_before,
        coordination_after: coordination(contacts),
        max_displacement,
        max_force: res,
    };
    *p = out;
    Ok(report)
}
