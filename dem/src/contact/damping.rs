//! Tsuji-type normal damping (METHODS.md §1.1).
//!
//! `F_nd = −η_N (v_rel·n)`, `η_N = α (m* k_N)^(1/2)`, with the normal
//! stiffness taken as the Hertzian tangent stiffness at the current contact
//! radius, `k_N = 2 E* a` (= d/dδ of `4E*a³/(3R)` with `a = √(Rδ)`).
//! This form stays positive and finite over the whole JKR branch, including
//! the necking part where the JKR force–overlap slope dF/dδ changes sign and
//! is singular at the break point; it is the elastic stiffness of the contact
//! patch, which is what sets the contact's vibration frequency.
//!
//! With `k_N ∝ δ^(1/2)` this is Tsuji's `η ∝ δ^(1/4)` law; our `α` equals
//! Tsuji's coefficient divided by √1.5. The default `α = 1.5`
//! (`data_schema::material::defaults::damping`) was chosen from the
//! restitution measured by `tests::restitution_*` in `integrate.rs`: see the
//! table printed by `cargo test -p dem restitution -- --nocapture`.

/// Normal stiffness used by the damping law: `k_N = 2 E* a`.
#[inline]
pub fn normal_stiffness(e_star: f64, a: f64) -> f64 {
    2.0 * e_star * a
}

/// Damping coefficient `η_N = α (m* k_N)^(1/2)`.
#[inline]
pub fn damping_coefficient(alpha: f64, m_eff: f64, k_n: f64) -> f64 {
    alpha * (m_eff * k_n).sqrt()
}
