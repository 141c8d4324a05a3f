//! Fluid forces on a particle (docs/methods.md §1.4).
//!
//! With fluid velocity `u`, vorticity `ω` and void fraction `ε` at the
//! particle centre, slip `w = v − u`, `Re_p = ρf d |w| / μ`:
//! - drag `F_d = 3π μ d (u − v) f`, `f = C_I C_C`, `C_I = 1 + 0.15 Re_p^0.687`
//!   (Schiller–Naumann), `C_C = ε^(1−ζ)`,
//!   `ζ = 3.7 − 0.65 exp(−(1.5 − ln Re_p)²/2)` (Di Felice);
//! - viscous torque `M_F = −π μ d³ (Ω − ω/2)`;
//! - the secondary forces, each a switch and all on by default (the study
//!   has them on; [`SecondaryForces`]): pressure gradient `m_f Du/Dt` and
//!   added mass `C_A m_f (Du/Dt − dv/dt)`, `C_A = 1/2`, with the fluid
//!   acceleration `Du/Dt` the stage's solver supplies at the particle
//!   ([`FluidSample::accel`]); Saffman lift with Mei's finite-`Re_p`
//!   correction ([`mei_correction`]); Magnus lift (Rubinow & Keller).
//!
//! `m_f = ρf π d³/6` is the displaced fluid mass. The reaction on the fluid
//! is the impulse of all of them ([`crate::DemSystem::advance`] measures it
//! as `m Δv` minus the contact impulse, so whatever the fluid does to the
//! particle it gets back).
use crate::Vec3;
use std::f64::consts::PI;

/// The fluid as seen by one particle (interpolated at its centre).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct FluidSample {
    pub u: Vec3,
    pub vorticity: Vec3,
    pub void_fraction: f64,
    /// Fluid acceleration Du/Dt (used by the pressure-gradient and added-mass switches).
    pub accel: Vec3,
}

impl Default for FluidSample {
    fn default() -> Self {
        Self { u: Vec3::zeros(), vorticity: Vec3::zeros(), void_fraction: 1.0, accel: Vec3::zeros() }
    }
}

/// Schiller–Naumann inertial correction `C_I = 1 + 0.15 Re_p^0.687`.
#[inline]
pub fn schiller_naumann(re_p: f64) -> f64 {
    1.0 + 0.15 * re_p.powf(0.687)
}

/// Di Felice exponent `ζ = 3.7 − 0.65 exp(−(1.5 − ln Re_p)²/2)`; the limit
/// `Re_p → 0` (ln → −∞) is `ζ = 3.7`.
#[inline]
pub fn di_felice_exponent(re_p: f64) -> f64 {
    if re_p <= 1e-300 {
        return 3.7;
    }
    let l = 1.5 - re_p.ln();
    3.7 - 0.65 * (-0.5 * l * l).exp()
}

/// Di Felice crowding factor `C_C = ε^(1−ζ)`.
#[inline]
pub fn crowding(void_fraction: f64, re_p: f64) -> f64 {
    void_fraction.powf(1.0 - di_felice_exponent(re_p))
}

/// Mei's (1992) correction of Saffman's lift for finite `Re_p`: the ratio
/// of the lift to Saffman's small-`Re_p` value, with `β = Re_ω/(2 Re_p)`,
/// `Re_ω = ρf |ω| d²/μ`:
/// `(1 − 0.3314 β^½) e^(−Re_p/10) + 0.3314 β^½` for `Re_p ≤ 40`,
/// `0.0524 (β Re_p)^½` above (Mei 1992, Int. J. Multiphase Flow 18, 145;
/// Crowe et al., Multiphase Flows with Droplets and Particles, §4.6).
/// `Re_p → 0` gives 1 (Saffman's limit).
pub fn mei_correction(re_p: f64, re_omega: f64) -> f64 {
    if re_p <= 0.0 {
        return 1.0;
    }
    let beta = 0.5 * re_omega / re_p;
    if re_p <= 40.0 {
        let b = 0.3314 * beta.sqrt();
        (1.0 - b) * (-0.1 * re_p).exp() + b
    } else {
        0.0524 * (beta * re_p).sqrt()
    }
}

pub use data_schema::SecondaryForces;

/// Fluid properties and the switches of the secondary forces.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct FluidForceModel {
    /// Dynamic viscosity μ.
    pub viscosity: f64,
    /// Fluid density ρf.
    pub density: f64,
    /// Apply the Di Felice crowding factor (else C_C = 1).
    pub crowding: bool,
    /// The secondary forces that act.
    pub forces: SecondaryForces,
}

impl FluidForceModel {
    /// The study's set-up: drag with the crowding factor, viscous torque and
    /// all secondary forces.
    pub fn new(viscosity: f64, density: f64) -> Self {
        Self::with(viscosity, density, SecondaryForces::ALL)
    }

    /// Drag (with crowding) and viscous torque, and the chosen secondary forces.
    pub fn with(viscosity: f64, density: f64, f: SecondaryForces) -> Self {
        Self { viscosity, density, crowding: true, forces: f }
    }

    /// Drag (with crowding) and viscous torque only.
    pub fn drag_only(viscosity: f64, density: f64) -> Self {
        Self::with(viscosity, density, SecondaryForces::NONE)
    }

    /// Particle Reynolds number `ρf d |w| / μ`.
    #[inline]
    pub fn reynolds(&self, d: f64, slip: f64) -> f64 {
        self.density * d * slip / self.viscosity
    }

    /// Drag factor `f = C_I C_C`.
    #[inline]
    pub fn drag_factor(&self, d: f64, slip: f64, void_fraction: f64) -> f64 {
        let re = self.reynolds(d, slip);
        let cc = if self.crowding { crowding(void_fraction, re) } else { 1.0 };
        schiller_naumann(re) * cc
    }

    /// Drag coefficient β with `F_d = β (u − v)`: `β = 3π μ d f`.
    #[inline]
    pub fn drag_coefficient(&self, d: f64, slip: f64, void_fraction: f64) -> f64 {
        if self.viscosity == 0.0 {
            return 0.0; // inviscid: no drag (and no 0/0 in Re_p)
        }
        3.0 * PI * self.viscosity * d * self.drag_factor(d, slip, void_fraction)
    }

    /// Rotational drag coefficient with `M_F = −β_R (Ω − ω/2)`: `β_R = π μ d³`.
    #[inline]
    pub fn torque_coefficient(&self, d: f64) -> f64 {
        PI * self.viscosity * d * d * d
    }

    /// Saffman lift with Mei's correction:
    /// `1.61 d² (ρf μ)^(1/2) |ω|^(−1/2) ((u − v) × ω) · C_Mei(Re_p, Re_ω)`
    /// ([`mei_correction`]; Saffman's value is the factor 1). It pushes a
    /// particle that lags the fluid towards the faster fluid.
    pub fn saffman_lift(&self, d: f64, u_minus_v: &Vec3, vorticity: &Vec3) -> Vec3 {
        let wn = vorticity.norm();
        if wn == 0.0 || self.viscosity == 0.0 {
            return Vec3::zeros();
        }
        let re_p = self.reynolds(d, u_minus_v.norm());
        let re_w = self.density * wn * d * d / self.viscosity;
        1.61 * d * d * (self.density * self.viscosity).sqrt() / wn.sqrt() * mei_correction(re_p, re_w) * u_minus_v.cross(vorticity)
    }

    /// Magnus lift (Rubinow & Keller) `(π/8) ρf d³ (Ω − ω/2) × (v − u)`.
    pub fn magnus_lift(&self, d: f64, omega: &Vec3, vorticity: &Vec3, u_minus_v: &Vec3) -> Vec3 {
        PI / 8.0 * self.density * d * d * d * (omega - vorticity * 0.5).cross(&(-u_minus_v))
    }

    /// Mass of fluid displaced, `ρf π d³/6`.
    #[inline]
    pub fn displaced_mass(&self, d: f64) -> f64 {
        self.density * PI * d * d * d / 6.0
    }

    /// Forces held over a particle step, other than drag: pressure gradient
    /// `m_f Du/Dt`, the explicit part `C_A m_f Du/Dt` of added mass, and the
    /// lifts. (The implicit part of added mass, `−C_A m_f dv/dt`, enters the
    /// integrator as extra inertia: see [`FluidForceModel::inertia_mass`].)
    pub fn held_force(&self, d: f64, vel: &Vec3, omega: &Vec3, s: &FluidSample) -> Vec3 {
        let mut f = Vec3::zeros();
        let m_f = self.displaced_mass(d);
        if self.forces.pressure_gradient {
            f += s.accel * m_f;
        }
        if self.forces.added_mass {
            f += s.accel * (0.5 * m_f);
        }
        let u_minus_v = s.u - vel;
        if self.forces.saffman {
            f += self.saffman_lift(d, &u_minus_v, &s.vorticity);
        }
        if self.forces.magnus {
            f += self.magnus_lift(d, omega, &s.vorticity, &u_minus_v);
        }
        f
    }

    /// Inertia for the translational update: `m + C_A m_f` with added mass.
    #[inline]
    pub fn inertia_mass(&self, m: f64, d: f64) -> f64 {
        if self.forces.added_mass {
            m + 0.5 * self.displaced_mass(d)
        } else {
            m
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn schiller_naumann_at_hand_computed_points() {
        // 1 + 0.15·Re^0.687: Re = 1 → 1.15; Re = 10 → 1 + 0.15·10^0.687 = 1.72961...
        assert!((schiller_naumann(1.0) - 1.15).abs() < 1e-15);
        let v10 = 1.0 + 0.15 * 10f64.powf(0.687);
        assert!((schiller_naumann(10.0) - v10).abs() < 1e-15);
        assert!((schiller_naumann(10.0) - 1.729_610_808_537_192).abs() < 1e-12);
        assert_eq!(schiller_naumann(0.0), 1.0);
    }

    #[test]
    fn di_felice_at_hand_computed_points() {
        // At Re = e^1.5 the Gaussian is 1: ζ = 3.7 − 0.65 = 3.05.
        assert!((di_felice_exponent(1.5f64.exp()) - 3.05).abs() < 1e-14);
        // At Re = 1: ζ = 3.7 − 0.65 e^(−1.125) = 3.48897589...
        let z1 = 3.7 - 0.65 * (-1.125f64).exp();
        assert!((di_felice_exponent(1.0) - z1).abs() < 1e-15);
        assert!((z1 - 3.488_975_896_217).abs() < 1e-10);
        // Re → 0: ζ → 3.7 (guarded, finite).
        assert_eq!(di_felice_exponent(0.0), 3.7);
        assert!((di_felice_exponent(1e-12) - 3.7).abs() < 1e-10);
        // ε = 0.9, Re = 1: C_C = 0.9^(1 − ζ).
        assert!((crowding(0.9, 1.0) - 0.9f64.powf(1.0 - z1)).abs() < 1e-15);
        assert!((crowding(0.9, 1.0) - 1.299_838_185_314_794).abs() < 1e-12);
        assert_eq!(crowding(1.0, 3.0), 1.0);
    }

    #[test]
    fn saffman_lift_moves_a_lagging_particle_towards_faster_fluid() {
        let fm = FluidForceModel::with(0.0003, 1.0, SecondaryForces { saffman: true, ..SecondaryForces::NONE });
        let (s, y, d) = (0.5, 0.3, 0.04);
        // Particle at rest in u = (S y, 0, 0): ω = (0, 0, −S). Re_p = ρ d S y/μ = 20,
        // Re_ω = ρ S d²/μ = 8/3, β = Re_ω/(2 Re_p) = 1/15.
        let u_minus_v = Vec3::new(s * y, 0.0, 0.0);
        let f = fm.saffman_lift(d, &u_minus_v, &Vec3::new(0.0, 0.0, -s));
        let b = 0.3314 * (1.0f64 / 15.0).sqrt();
        let mei = (1.0 - b) * (-2.0f64).exp() + b;
        let mag = 1.61 * d * d * (1.0f64 * 0.0003).sqrt() / s.sqrt() * (s * y) * s * mei;
        assert!((f - Vec3::new(0.0, mag, 0.0)).norm() < 1e-14 * mag, "{f:?} vs {mag}");
        assert!(f.y > 0.0);
        // A particle ahead of the fluid (v > u) is pushed the other way.
        assert!(fm.saffman_lift(d, &-u_minus_v, &Vec3::new(0.0, 0.0, -s)).y < 0.0);
    }

    #[test]
    fn mei_correction_at_hand_computed_points() {
        // Re_p → 0: Saffman's value.
        assert_eq!(mei_correction(0.0, 1.0), 1.0);
        assert!((mei_correction(1e-9, 1e-9) - 1.0).abs() < 1e-6);
        // Re_p = 1, Re_ω = 1 (β = 1/2): (1 − 0.3314 √½) e^(−0.1) + 0.3314 √½ = 0.927137...
        let b = 0.3314 * 0.5f64.sqrt();
        assert!((mei_correction(1.0, 1.0) - ((1.0 - b) * (-0.1f64).exp() + b)).abs() < 1e-15);
        assert!((mei_correction(1.0, 1.0) - 0.927_137_36).abs() < 1e-8);
        // Re_p = 100, Re_ω = 20 (β = 0.1): 0.0524 √10.
        assert!((mei_correction(100.0, 20.0) - 0.0524 * 10f64.sqrt()).abs() < 1e-15);
        // Re_p = 40 is the low branch, just above it the high one (Mei's fit
        // jumps there: 0.12119 → 0.10480 at β = 0.1).
        let b = 0.3314 * 0.1f64.sqrt();
        assert!((mei_correction(40.0, 8.0) - ((1.0 - b) * (-4.0f64).exp() + b)).abs() < 1e-15);
        assert!((mei_correction(40.0 + 1e-9, 8.0 + 2e-10) - 0.0524 * (0.1f64 * (40.0 + 1e-9)).sqrt()).abs() < 1e-12);
    }

    #[test]
    fn the_study_set_up_has_every_secondary_force_and_each_is_a_switch() {
        let fm = FluidForceModel::new(0.0003, 1.0);
        assert_eq!(fm.forces, SecondaryForces::ALL);
        assert!(fm.crowding);
        assert_eq!(FluidForceModel::drag_only(0.0003, 1.0).forces, SecondaryForces::NONE);
        let f: SecondaryForces = serde_json::from_str(r#"{"saffman": false}"#).unwrap();
        assert_eq!(f, SecondaryForces { saffman: false, ..SecondaryForces::ALL });
        assert!(serde_json::from_str::<SecondaryForces>(r#"{"lift": false}"#).is_err());
        assert_eq!(SecondaryForces::NONE.describe(), "none");
        // Each force is added only when its switch is on.
        let (d, v, om) = (0.04, Vec3::new(0.1, 0.0, 0.0), Vec3::new(0.0, 0.0, 3.0));
        let s = FluidSample { u: Vec3::new(0.0, 0.05, 0.0), vorticity: Vec3::new(0.0, 0.0, -0.5), void_fraction: 1.0, accel: Vec3::new(0.2, 0.1, -0.3) };
        let m_f = fm.displaced_mass(d);
        let parts = [
            SecondaryForces { pressure_gradient: true, ..SecondaryForces::NONE },
            SecondaryForces { added_mass: true, ..SecondaryForces::NONE },
            SecondaryForces { saffman: true, ..SecondaryForces::NONE },
            SecondaryForces { magnus: true, ..SecondaryForces::NONE },
        ];
        let expect = [s.accel * m_f, s.accel * (0.5 * m_f), fm.saffman_lift(d, &(s.u - v), &s.vorticity), fm.magnus_lift(d, &om, &s.vorticity, &(s.u - v))];
        let mut sum = Vec3::zeros();
        for (p, e) in parts.iter().zip(&expect) {
            let f = FluidForceModel::with(0.0003, 1.0, *p).held_force(d, &v, &om, &s);
            assert!((f - e).norm() <= 1e-15 * e.norm() && e.norm() > 0.0);
            sum += f;
        }
        assert!((fm.held_force(d, &v, &om, &s) - sum).norm() < 1e-15 * sum.norm());
        assert_eq!(FluidForceModel::drag_only(0.0003, 1.0).held_force(d, &v, &om, &s), Vec3::zeros());
    }

    #[test]
    fn magnus_lift_of_a_spinning_particle() {
        let fm = FluidForceModel::with(0.0003, 1.0, SecondaryForces { magnus: true, ..SecondaryForces::NONE });
        let d = 0.04;
        // Moving +x through still fluid, spinning about +z: lift along +y, (π/8) ρ d³ |Ω| |v|.
        let f = fm.magnus_lift(d, &Vec3::new(0.0, 0.0, 2.0), &Vec3::zeros(), &Vec3::new(-0.1, 0.0, 0.0));
        let mag = PI / 8.0 * d * d * d * 2.0 * 0.1;
        assert!((f - Vec3::new(0.0, mag, 0.0)).norm() < 1e-15 * mag);
    }

    #[test]
    fn neutrally_buoyant_particle_follows_an_accelerating_flow() {
        // Pressure gradient + added mass: (m + m_f/2) dv/dt = (3/2) m_f a, so
        // with ρp = ρf the particle accelerates with the fluid exactly.
        use crate::{ContactModel, DemSystem, Domain, Particles};
        let m = data_schema::Material { density_particle: 1.0, ..data_schema::Material::default() };
        let mut p = Particles::default();
        p.push(Vec3::zeros(), m.radius(), &m, 0);
        let fm = FluidForceModel::with(0.0, 1.0, SecondaryForces { added_mass: true, pressure_gradient: true, ..SecondaryForces::NONE });
        let a = Vec3::new(0.2, -0.1, 0.05);
        let sample = [crate::FluidSample { accel: a, ..Default::default() }];
        let mut sys = DemSystem::new(p, ContactModel::new(m), Domain::open(), 0.001);
        for _ in 0..10 {
            sys.advance(0.01, 3, Some((&fm, &sample)), None);
        }
        assert!((sys.particles.vel[0] - a * 0.1).norm() < 1e-15);
    }
}
