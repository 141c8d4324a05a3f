//! Mindlin sliding spring with the Thornton friction cap (docs/methods.md §1.2).
//!
//! `F_s = −k_T ξ_s`, `k_T = 8 G* a`, with the effective shear modulus
//! `1/G* = (2−σi)/Gi + (2−σj)/Gj`, `G = E/(2(1+σ))` (Marshall 2009), or
//! `k_T = 8 G a` as the study prints it ([`data_schema::SlidingStiffness`]).
//! `ξ_s` integrates the tangential relative surface velocity at the contact
//! point and is kept in the contact plane. The contact slips when
//! `|F_s| ≥ F_crit = μ_f |F_ne + 2F_c|`; then `|F_s| = F_crit` and `ξ_s` is
//! truncated to match.
use crate::Vec3;

/// The shear modulus `G = E/(2(1+σ))` of one material.
pub fn shear_modulus(e: f64, sigma: f64) -> f64 {
    e / (2.0 * (1.0 + sigma))
}

/// Effective shear modulus `1/G* = (2−σi)/Gi + (2−σj)/Gj`.
pub fn effective_shear_modulus(e_i: f64, sigma_i: f64, e_j: f64, sigma_j: f64) -> f64 {
    let (g_i, g_j) = (shear_modulus(e_i, sigma_i), shear_modulus(e_j, sigma_j));
    1.0 / ((2.0 - sigma_i) / g_i + (2.0 - sigma_j) / g_j)
}

/// Thornton's sliding threshold `F_crit = μ_f |F_ne + 2F_c|`.
#[inline]
pub fn critical_force(friction: f64, f_ne: f64, f_c: f64) -> f64 {
    friction * (f_ne + 2.0 * f_c).abs()
}

/// Advance the spring by `v_s dt` and return the sliding force on particle i.
/// Returns `(F_s, slipped)`.
#[inline]
pub fn update(xi: &mut Vec3, v_s: &Vec3, dt: f64, k_t: f64, f_crit: f64) -> (Vec3, bool) {
    *xi += v_s * dt;
    let f_mag = k_t * xi.norm();
    if f_mag > f_crit && f_mag > 0.0 {
        *xi *= f_crit / f_mag;
        (-k_t * *xi, true)
    } else {
        (-k_t * *xi, false)
    }
}

/// The tangential (sliding) sub-model of a [`ContactModel`](super::ContactModel).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Tangential {
    /// Mindlin spring `k_T = 8 G* a` with the Thornton cap.
    Mindlin,
    /// No tangential force.
    Off,
}

impl Tangential {
    /// The sliding force on particle i: the spring `xi` (kept in the contact
    /// plane of normal `n`) advances with the tangential part of the
    /// relative contact-point velocity `v_r` (normal part `v_n`) over `dt`;
    /// `k_T = k_t_per_a · a`, capped at `F_crit = μ_f |F_ne + 2F_c|`.
    /// `None` when the sub-model is off.
    #[inline]
    #[allow(clippy::too_many_arguments)]
    pub fn force(self, xi: &mut Vec3, n: &Vec3, v_r: &Vec3, v_n: f64, dt: f64, k_t_per_a: f64, a: f64, friction: f64, f_ne: f64, f_c: f64) -> Option<Vec3> {
        match self {
            Tangential::Off => None,
            Tangential::Mindlin => {
                super::project_to_plane(xi, n);
                let v_s = v_r - n * v_n;
                let f_crit = critical_force(friction, f_ne, f_c);
                Some(update(xi, &v_s, dt, k_t_per_a * a, f_crit).0)
            }
        }
    }
}
