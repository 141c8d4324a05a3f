//! Contact model: a composition of small sub-models, each tested alone
//! (the LAMMPS GRANULAR habit). docs/methods.md §1.1–1.2.
//!
//! Conventions for a pair (i, j): `dx = x_j − x_i` (minimal image),
//! `n = dx/|dx|` points from i to j, overlap `δ = r_i + r_j − |dx|`.
//! The kernel returns the force on i; j receives exactly its negative, so
//! Newton's third law holds to round-off by construction.
pub mod damping;
pub mod jkr;
pub mod rolling;
pub mod sliding;
pub mod wall;

use crate::history::PairState;
use crate::Vec3;
use data_schema::{Material, SlidingStiffness};
pub use damping::Damping;
pub use jkr::Jkr;
pub use rolling::Rolling;
pub use sliding::Tangential;
pub use wall::Wall;

/// The normal elastic-adhesive sub-model.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Normal {
    /// JKR with the material's surface energy (docs/methods.md §1.1).
    Jkr,
    /// Hertz: JKR at γ = 0 (no adhesion, no necking, no rolling stiffness).
    Hertz,
}

/// A contact model: the material and one choice per sub-model (normal,
/// damping, tangential, rolling), each of which forms its own force or
/// torque in its own module; [`ContactModel::interact`] only composes them.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ContactModel {
    pub material: Material,
    pub normal: Normal,
    pub damping: Damping,
    pub tangential: Tangential,
    /// Which shear modulus sets the sliding spring `k_T = 8 (G* or G) a`.
    pub sliding_stiffness: SlidingStiffness,
    pub rolling: Rolling,
}
/// Constants of one pair, computed when the pair enters the neighbour list.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PairConstants {
    pub jkr: Jkr,
    pub r_i: f64,
    pub r_j: f64,
    /// Reduced mass m* = m_i m_j/(m_i + m_j).
    pub m_eff: f64,
    /// `8 G*` (or `8 G`, [`SlidingStiffness`]): the sliding stiffness per
    /// unit contact radius.
    pub k_t_per_a: f64,
    /// Rolling cap ξ_crit = θ_crit R.
    pub xi_crit: f64,
    /// Breaking overlap −δ_c (0 for Hertz).
    pub break_overlap: f64,
    /// The damping coefficient at a = a0 (0 for Hertz): since k_N = 2E*a,
    /// η_N(a) = η_N(a0) (a/a0)^(1/2).
    pub eta_at_a0: f64,
}

/// What one pair exerts: the force on i (j gets `−f_i`), the torques on
/// both, and the normal elastic-adhesive force for diagnostics.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct PairForce {
    pub f_i: Vec3,
    pub t_i: Vec3,
    pub t_j: Vec3,
    /// `F_ne` (positive = compressive/repulsive); 0 when not touching.
    pub f_ne: f64,
}

/// Kinematic state of the two particles of a pair.
#[derive(Clone, Copy, Debug)]
pub struct PairKinematics {
    /// `x_j − x_i` (minimal image).
    pub dx: Vec3,
    pub v_i: Vec3,
    pub v_j: Vec3,
    pub w_i: Vec3,
    pub w_j: Vec3,
}

/// Rotate a history spring into the current contact plane, keeping its length.
#[inline]
pub fn project_to_plane(xi: &mut Vec3, n: &Vec3) {
    let len2 = xi.norm_squared();
    if len2 == 0.0 {
        return;
    }
    *xi -= n * xi.dot(n);
    let new2 = xi.norm_squared();
    if new2 > 0.0 {
        *xi *= (len2 / new2).sqrt();
    }
}

impl ContactModel {
    /// All sub-models on, with the material's parameters.
    pub fn new(material: Material) -> Self {
        Self { material, normal: Normal::Jkr, damping: Damping::Tsuji, tangential: Tangential::Mindlin, sliding_stiffness: SlidingStiffness::EffectiveShearModulus, rolling: Rolling::DominikTielens }
    }

    /// Surface energy in effect (0 for Hertz).
    pub fn gamma(&self) -> f64 {
        match self.normal {
            Normal::Jkr => self.material.surface_energy,
            Normal::Hertz => 0.0,
        }
    }

    /// Constants of a pair of radii `r_i`, `r_j` and masses `m_i`, `m_j`.
    pub fn pair_constants(&self, r_i: f64, r_j: f64, m_i: f64, m_j: f64) -> PairConstants {
        let m = &self.material;
        let r = jkr::reduced_radius(r_i, r_j);
        let e_star = jkr::effective_modulus(m.young, m.poisson, m.young, m.poisson);
        let jkr = Jkr::new(r, e_star, self.gamma());
        let g_star = match self.sliding_stiffness {
            SlidingStiffness::EffectiveShearModulus => sliding::effective_shear_modulus(m.young, m.poisson, m.young, m.poisson),
            SlidingStiffness::ShearModulus => sliding::shear_modulus(m.young, m.poisson),
        };
        PairConstants {
            jkr,
            r_i,
            r_j,
            m_eff: m_i * m_j / (m_i + m_j),
            k_t_per_a: 8.0 * g_star,
            xi_crit: m.theta_crit * r,
            break_overlap: -jkr.delta_c,
            eta_at_a0: damping::damping_coefficient(m.damping, m_i * m_j / (m_i + m_j), damping::normal_stiffness(e_star, jkr.a0)),
        }
    }

    /// Largest separation beyond contact at which a pair can still be
    /// connected (the necking range δ_c); neighbour lists must cover it.
    pub fn max_necking(&self, r_max: f64) -> f64 {
        self.pair_constants(r_max, r_max, 1.0, 1.0).jkr.delta_c
    }

    /// Evaluate one pair and advance its history by `dt`.
    ///
    /// Hysteresis (docs/methods.md §1.1): a contact forms when `δ ≥ 0`, persists
    /// while `δ > −δ_c`, and breaks (springs reset) when `δ ≤ −δ_c`.
    #[inline]
    pub fn interact(&self, pc: &PairConstants, st: &mut PairState, k: &PairKinematics, dt: f64) -> PairForce {
        let dist = k.dx.norm();
        let delta = pc.r_i + pc.r_j - dist;
        if st.alive {
            if delta <= pc.break_overlap {
                *st = PairState::default();
                return PairForce::default();
            }
        } else if delta < 0.0 {
            return PairForce::default();
        } else {
            *st = PairState { alive: true, ..PairState::default() };
        }
        let n = k.dx * (1.0 / dist);
        let (a, f_ne, s) = pc.jkr.solve_cached(delta, &mut st.jkr_cache);

        // Relative velocity of i with respect to j at the contact point.
        let v_r = k.v_i - k.v_j + (k.w_i * pc.r_i + k.w_j * pc.r_j).cross(&n);
        let v_n = v_r.dot(&n);
        let hertz = pc.jkr.is_hertz();
        let f_nd = self.damping.force(hertz, self.material.damping, pc.m_eff, pc.jkr.e_star, a, pc.eta_at_a0, s, v_n);
        let mut out = PairForce { f_i: -(f_ne + f_nd) * n, f_ne, ..PairForce::default() };
        if let Some(f_s) = self.tangential.force(&mut st.xi_s, &n, &v_r, v_n, dt, pc.k_t_per_a, a, self.material.friction, f_ne, pc.jkr.f_c) {
            out.f_i += f_s;
            let arm = n.cross(&f_s);
            out.t_i += arm * pc.r_i;
            out.t_j += arm * pc.r_j;
        }
        if let Some(m_r) = self.rolling.torque(&mut st.xi_r, &n, &k.w_i, &k.w_j, pc.jkr.r, pc.jkr.f_c, s * s * s, pc.xi_crit, dt, hertz) {
            out.t_i += m_r;
            out.t_j -= m_r;
        }
        out
    }

    /// A collision time step that resolves the stiffest contact: 1/`per_period`
    /// of the natural period `2π √(m*/k)` of a contact at its equilibrium
    /// radius a0, with `k = 2E*a0` (or, for Hertz, of the contact duration
    /// at relative speed `v_impact`).
    pub fn collision_time_step(&self, r: f64, m: f64, v_impact: f64, per_period: f64) -> f64 {
        let pc = self.pair_constants(r, r, m, m);
        let period_eq = if pc.jkr.is_hertz() {
            f64::INFINITY
        } else {
            2.0 * std::f64::consts::PI * (pc.m_eff / damping::normal_stiffness(pc.jkr.e_star, pc.jkr.a0)).sqrt()
        };
        // Hertz contact duration 2.87 (m*²/(R E*² v))^(1/5).
        let v = v_impact.max(1e-12);
        let hertz = 2.87 * (pc.m_eff * pc.m_eff / (pc.jkr.r * pc.jkr.e_star * pc.jkr.e_star * v)).powf(0.2);
        period_eq.min(hertz) / per_period
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn model() -> ContactModel {
        ContactModel::new(Material { surface_energy: 0.03, young: 1e6, ..Material::default() })
    }

    #[test]
    fn the_sliding_stiffness_per_contact_radius_is_8_g_star_or_8_g() {
        let m = model();
        let (e, sigma) = (m.material.young, m.material.poisson);
        let g = e / (2.0 * (1.0 + sigma));
        let mass = Material::default().particle_mass();
        let star = m.pair_constants(0.02, 0.02, mass, mass).k_t_per_a;
        // Like particles: 1/G* = 2 (2 − σ)/G.
        assert!((star - 8.0 * g / (2.0 * (2.0 - sigma))).abs() < 1e-12 * star, "{star}");
        let printed = ContactModel { sliding_stiffness: SlidingStiffness::ShearModulus, ..m }.pair_constants(0.02, 0.02, mass, mass).k_t_per_a;
        assert!((printed - 8.0 * g).abs() < 1e-12 * printed, "{printed}");
    }

    #[test]
    fn newtons_third_law_over_random_contacts() {
        let m = model();
        let r = 0.02;
        let mass = Material::default().particle_mass();
        let pc = m.pair_constants(r, r, mass, mass);
        let mut rng = crate::rng::Rng::new(42);
        for _ in 0..1000 {
            let dir = rng.vec(1.0).normalize();
            let delta = (rng.uniform() * 2.0 - 0.2) * pc.jkr.a0 * pc.jkr.a0 / pc.jkr.r;
            let k = PairKinematics { dx: dir * (2.0 * r - delta), v_i: rng.vec(0.1), v_j: rng.vec(0.1), w_i: rng.vec(5.0), w_j: rng.vec(5.0) };
            let swapped = PairKinematics { dx: -k.dx, v_i: k.v_j, v_j: k.v_i, w_i: k.w_j, w_j: k.w_i };
            let mut s1 = PairState { alive: true, ..Default::default() };
            let mut s2 = s1;
            let f = m.interact(&pc, &mut s1, &k, 1e-4);
            let g = m.interact(&pc, &mut s2, &swapped, 1e-4);
            let scale = f.f_i.norm().max(1e-30);
            assert!((f.f_i + g.f_i).norm() <= 1e-14 * scale, "force on j = −force on i");
            let tscale = f.t_i.norm().max(f.t_j.norm()).max(1e-30);
            assert!((f.t_i - g.t_j).norm() <= 1e-14 * tscale && (f.t_j - g.t_i).norm() <= 1e-14 * tscale);
        }
    }

    #[test]
    fn sliding_cap_engages_at_mu_times_fne_plus_two_fc() {
        let m = model();
        let r = 0.02;
        let mass = Material::default().particle_mass();
        let pc = m.pair_constants(r, r, mass, mass);
        let delta = pc.jkr.equilibrium_overlap();
        let (a, f_ne) = pc.jkr.force(delta);
        let f_crit = m.material.friction * (f_ne + 2.0 * pc.jkr.f_c).abs();
        let k_t = pc.k_t_per_a * a;
        // Tangential velocity of i relative to j, applied for growing times.
        let kin = PairKinematics { dx: Vec3::new(2.0 * r - delta, 0.0, 0.0), v_i: Vec3::new(0.0, 1e-3, 0.0), v_j: Vec3::zeros(), w_i: Vec3::zeros(), w_j: Vec3::zeros() };
        let below = 0.99 * f_crit / k_t / 1e-3; // time that loads the spring to 0.99 F_crit
        let mut st = PairState { alive: true, ..Default::default() };
        let f = m.interact(&pc, &mut st, &kin, below);
        let fs = f.f_i.y;
        assert!(((-fs) - 0.99 * f_crit).abs() < 1e-12 * f_crit, "elastic below the cap: {} vs {}", -fs, 0.99 * f_crit);
        let f = m.interact(&pc, &mut st, &kin, below);
        assert!(((-f.f_i.y) - f_crit).abs() < 1e-12 * f_crit, "capped at F_crit");
        assert!((st.xi_s.norm() - f_crit / k_t).abs() < 1e-12 * f_crit / k_t, "spring truncated");
    }

    #[test]
    fn rolling_cap_engages_at_theta_crit_times_r() {
        let m = model();
        let r = 0.02;
        let mass = Material::default().particle_mass();
        let pc = m.pair_constants(r, r, mass, mass);
        let delta = pc.jkr.equilibrium_overlap();
        let (a, _) = pc.jkr.force(delta);
        let k_r = 4.0 * pc.jkr.f_c * (a / pc.jkr.a0).powf(1.5); // docs/methods.md §1.2, by hand
        let xi_crit = m.material.theta_crit * pc.jkr.r;
        let w = 2.0; // Ω_i = w e_z, n = e_x: |v_L| = R w
        let kin = PairKinematics { dx: Vec3::new(2.0 * r - delta, 0.0, 0.0), v_i: Vec3::zeros(), v_j: Vec3::zeros(), w_i: Vec3::new(0.0, 0.0, w), w_j: Vec3::zeros() };
        let m_sl = ContactModel { tangential: Tangential::Off, ..m };
        let t_below = 0.5 * xi_crit / (pc.jkr.r * w);
        let mut st = PairState { alive: true, ..Default::default() };
        let f = m_sl.interact(&pc, &mut st, &kin, t_below);
        assert!((f.t_i.norm() - k_r * 0.5 * xi_crit).abs() < 1e-12 * k_r * xi_crit);
        assert!(f.t_i.z < 0.0, "rolling torque opposes Ω_i");
        assert!((f.t_i + f.t_j).norm() < 1e-18, "a pure couple");
        let f = m_sl.interact(&pc, &mut st, &kin, 2.0 * t_below);
        assert!((f.t_i.norm() - k_r * xi_crit).abs() < 1e-12 * k_r * xi_crit, "capped at k_R ξ_crit");
        assert!((st.xi_r.norm() - xi_crit).abs() < 1e-15);
    }

    #[test]
    fn contact_forms_at_touch_and_breaks_at_minus_delta_c() {
        let m = model();
        let r = 0.02;
        let pc = m.pair_constants(r, r, 1.0, 1.0);
        let at = |delta: f64| PairKinematics { dx: Vec3::new(2.0 * r - delta, 0.0, 0.0), v_i: Vec3::zeros(), v_j: Vec3::zeros(), w_i: Vec3::zeros(), w_j: Vec3::zeros() };
        let mut st = PairState::default();
        // Approaching from apart: no force until touching.
        let f = m.interact(&pc, &mut st, &at(-0.5 * pc.jkr.delta_c), 1e-5);
        assert!(!st.alive && f.f_i == Vec3::zeros());
        let f = m.interact(&pc, &mut st, &at(0.0), 1e-5);
        assert!(st.alive && (f.f_ne + 8.0 / 9.0 * pc.jkr.f_c).abs() < 1e-12 * pc.jkr.f_c);
        // Pulled apart: necking holds the contact until −δ_c.
        let f = m.interact(&pc, &mut st, &at(-(1.0 - 1e-9) * pc.jkr.delta_c), 1e-5);
        assert!(st.alive && f.f_ne < 0.0 && f.f_i.x > 0.0, "attraction pulls i towards j");
        let f = m.interact(&pc, &mut st, &at(-(1.0 + 1e-9) * pc.jkr.delta_c), 1e-5);
        assert!(!st.alive && f.f_i == Vec3::zeros(), "broken just past −δ_c");
    }
}
