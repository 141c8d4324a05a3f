//! Tsuji-type normal damping (docs/methods.md §1.1).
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

/// The normal damping sub-model of a [`ContactModel`](super::ContactModel).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Damping {
    /// `F_nd = η_N (v_rel·n)` with `η_N = α (m* 2E*a)^(1/2)`.
    Tsuji,
    /// No normal damping.
    Off,
}

impl Damping {
    /// The damping force magnitude along `n` on particle i (the force on i
    /// is `−F_nd n`, as for the elastic force), for the normal relative
    /// velocity `v_n` of i with respect to j (positive = approaching).
    /// `eta_at_a0` is `η_N` at `a = a0` (adhesive contacts: since
    /// `k_N ∝ a`, `η_N(a) = η_N(a0) s` with `s = (a/a0)^(1/2)`); a Hertz
    /// contact (`a0 = 0`) forms `η_N` from `α`, `m*`, `E*` and `a` directly.
    #[inline]
    #[allow(clippy::too_many_arguments)]
    pub fn force(self, hertz: bool, alpha: f64, m_eff: f64, e_star: f64, a: f64, eta_at_a0: f64, s: f64, v_n: f64) -> f64 {
        match self {
            Damping::Off => 0.0,
            Damping::Tsuji if hertz => damping_coefficient(alpha, m_eff, normal_stiffness(e_star, a)) * v_n,
            Damping::Tsuji => eta_at_a0 * s * v_n,
        }
    }
}
