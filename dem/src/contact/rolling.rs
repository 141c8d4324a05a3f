//! Dominik–Tielens rolling resistance with a critical angle (docs/methods.md §1.2).
//!
//! Rolling velocity `v_L = −R (Ωi − Ωj) × n` (R the reduced radius; exact for
//! equal spheres), rolling displacement `ξ_R = ∫ v_L dt` kept in the contact
//! plane, torque magnitude `M_r = −k_R |ξ_R|` with `k_R = 4 F_c (a/a0)^(3/2)`.
//! `|ξ_R|` is capped at `ξ_crit = θ_crit R`: beyond it the contact rolls
//! plastically at constant torque `k_R ξ_crit`. The torque on particle i is
//! `M_r (t_R × n) = −k_R ξ_R × n`; particle j receives the opposite couple.
use crate::Vec3;

/// Rolling stiffness `k_R = 4 F_c (a/a0)^(3/2)`, given `x15 = (a/a0)^(3/2)`.
#[inline]
pub fn stiffness(f_c: f64, x15: f64) -> f64 {
    4.0 * f_c * x15
}

/// Advance the rolling spring and return the rolling torque on particle i.
/// Returns `(M_i, capped)`.
#[inline]
pub fn update(xi: &mut Vec3, v_l: &Vec3, dt: f64, k_r: f64, xi_crit: f64, n: &Vec3) -> (Vec3, bool) {
    *xi += v_l * dt;
    let mag = xi.norm();
    let capped = mag > xi_crit;
    if capped {
        *xi *= xi_crit / mag;
    }
    (-k_r * xi.cross(n), capped)
}

/// The rolling sub-model of a [`ContactModel`](super::ContactModel).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Rolling {
    /// Dominik–Tielens spring `k_R = 4 F_c (a/a0)^(3/2)` capped at `θ_crit R`.
    DominikTielens,
    /// No rolling resistance.
    Off,
}

impl Rolling {
    /// The rolling torque on particle i (j receives its negative): the
    /// rolling velocity `v_L = −R (Ωi − Ωj) × n` advances the spring `xi`
    /// (kept in the contact plane) over `dt`. `x15 = (a/a0)^(3/2)`.
    /// `None` when off, and for a non-adhesive (Hertz) contact, whose
    /// `k_R = 4 F_c (a/a0)^(3/2)` is undefined (`F_c = a0 = 0`).
    #[inline]
    #[allow(clippy::too_many_arguments)]
    pub fn torque(self, xi: &mut Vec3, n: &Vec3, w_i: &Vec3, w_j: &Vec3, r: f64, f_c: f64, x15: f64, xi_crit: f64, dt: f64, hertz: bool) -> Option<Vec3> {
        match self {
            Rolling::Off => None,
            Rolling::DominikTielens if hertz => None,
            Rolling::DominikTielens => {
                super::project_to_plane(xi, n);
                let v_l = -r * (w_i - w_j).cross(n);
                Some(update(xi, &v_l, dt, stiffness(f_c, x15), xi_crit, n).0)
            }
        }
    }
}
