//! Fluid forces on a particle (METHODS.md §1.4).
//!
//! With fluid velocity `u`, vorticity `ω` and void fraction `ε` at the
//! particle centre, slip `w = v − u`, `Re_p = ρf d |w| / μ`:
//! - drag `F_d = 3π μ d (u − v) f`, `f = C_I C_C`, `C_I = 1 + 0.15 Re_p^0.687`
//!   (Schiller–Naumann), `C_C = ε^(1−ζ)`,
//!   `ζ = 3.7 − 0.65 exp(−(1.5 − ln Re_p)²/2)` (Di Felice);
//! - viscous torque `M_F = −π μ d³ (Ω − ω/2)`;
//! - switchable: added mass (C_A = 1/2), pressure gradient (fluid
//!   acceleration), Saffman lift, Magnus lift.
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

/// Fluid properties and the switches of the secondary forces.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct FluidForceModel {
    /// Dynamic viscosity μ.
    pub viscosity: f64,
    /// Fluid density ρf.
    pub density: f64,
    /// Apply the Di Felice crowding factor (else C_C = 1).
    pub crowding: bool,
    pub added_mass: bool,
    pub pressure_gradient: bool,
    pub saffman: bool,
    pub magnus: bool,
}

impl FluidForceModel {
    /// Drag and torque only, the study's set-up.
    pub fn new(viscosity: f64, density: f64) -> Self {
        Self { viscosity, density, crowding: true, added_mass: false, pressure_gradient: false, saffman: false, magnus: false }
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

    /// Saffman lift `1.61 d² (ρf μ)^(1/2) |ω|^(−1/2) ((u − v) × ω)`.
    pub fn saffman_lift(&self, d: f64, u_minus_v: &Vec3, vorticity: &Vec3) -> Vec3 {
        let wn = vorticity.norm();
        if wn == 0.0 {
            return Vec3::zeros();
        }
        1.61 * d * d * (self.density * self.viscosity).sqrt() / wn.sqrt() * u_minus_v.cross(vorticity)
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
        if self.pressure_gradient {
            f += s.accel * m_f;
        }
        if self.added_mass {
            f += s.accel * (0.5 * m_f);
        }
        let u_minus_v = s.u - vel;
        if self.saffman {
            f += self.saffman_lift(d, &u_minus_v, &s.vorticity);
        }
        if self.magnus {
            f += self.magnus_lift(d, omega, &s.vorticity, &u_minus_v);
        }
        f
    }

    /// Inertia for the translational update: `m + C_A m_f` with added mass.
    #[inline]
    pub fn inertia_mass(&self, m: f64, d: f64) -> f64 {
        if self.added_mass {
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
        let fm = FluidForceModel { saffman: true, ..FluidForceModel::new(0.0003, 1.0) };
        let (s, y, d) = (0.5, 0.3, 0.04);
        // Particle at rest in u = (S y, 0, 0): ω = (0, 0, −S).
        let u_minus_v = Vec3::new(s * y, 0.0, 0.0);
        let f = fm.saffman_lift(d, &u_minus_v, &Vec3::new(0.0, 0.0, -s));
        let mag = 1.61 * d * d * (1.0f64 * 0.0003).sqrt() / s.sqrt() * (s * y) * s;
        assert!((f - Vec3::new(0.0, mag, 0.0)).norm() < 1e-15 * mag.max(1e-300) + 1e-20);
        assert!(f.y > 0.0);
    }

    #[test]
    fn magnus_lift_of_a_spinning_particle() {
        let fm = FluidForceModel { magnus: true, ..FluidForceModel::new(0.0003, 1.0) };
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
        let fm = FluidForceModel { added_mass: true, pressure_gradient: true, ..FluidForceModel::new(0.0, 1.0) };
        let a = Vec3::new(0.2, -0.1, 0.05);
        let sample = [crate::FluidSample { accel: a, ..Default::default() }];
        let mut sys = DemSystem::new(p, ContactModel::new(m), Domain::open(), 0.001);
        for _ in 0..10 {
            sys.advance(0.01, 3, Some((&fm, &sample)), None);
        }
        assert!((sys.particles.vel[0] - a * 0.1).norm() < 1e-15);
    }
}
