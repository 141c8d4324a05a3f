//! JKR elastic-adhesive normal force and contact radius (docs/methods.md §1.1).
//!
//! Constants: `F_c = 3πγR`, `a0 = (9πγR²/E*)^(1/3)`,
//! `δ_c = a0²/(2·6^(1/3) R)`. The contact radius solves
//! `δ/δ_c = 6^(1/3) [2 (a/a0)² − (4/3)(a/a0)^(1/2)]` on the stable branch and
//! `F_ne/F_c = 4 (a/a0)³ − 4 (a/a0)^(3/2)` (positive = repulsive).
//!
//! # The contact-radius solve
//! With `s = (a/a0)^(1/2)` and `t = δ/δ_c` the relation is the quartic
//! `2s⁴ − (4/3)s = t/6^(1/3)`. Its turning point (the end of the stable
//! branch) is `s_t = 6^(−1/3)`, `t = −1`. Writing `s = s_t + u` the linear
//! term cancels exactly (8 s_t³ = 4/3) and the branch is
//! `h(u) = u² (12 s_t² + 8 s_t u + 2u²) = (t + 1)/6^(1/3)`, `u ≥ 0`.
//! `h` is increasing and convex for `u ≥ 0`, so Newton's method started to
//! the right of the root converges monotonically; the start
//! `min(√(c/(12 s_t²)), (c/2)^(1/4))` is above the root (both are upper
//! bounds). Unlike the quartic in `s`, this form keeps full relative
//! accuracy down to the turning point, where `a` has a square-root
//! singularity in `δ`, so the break point `δ = −δ_c` is hit exactly.
//! For `γ = 0` the law is Hertz's (`a = √(Rδ)`, `F = 4E*a³/(3R)`).

/// 6^(1/3).
pub const CBRT6: f64 = 1.817_120_592_832_139_6;
/// The turning point s_t = 6^(−1/3) of the stable branch.
const S_T: f64 = 1.0 / CBRT6;

/// Effective modulus `1/E* = (1−σi²)/Ei + (1−σj²)/Ej` (docs/methods.md §1.1).
pub fn effective_modulus(e_i: f64, sigma_i: f64, e_j: f64, sigma_j: f64) -> f64 {
    1.0 / ((1.0 - sigma_i * sigma_i) / e_i + (1.0 - sigma_j * sigma_j) / e_j)
}

/// Reduced radius `1/R = 1/ri + 1/rj` (docs/methods.md §1.1).
pub fn reduced_radius(r_i: f64, r_j: f64) -> f64 {
    r_i * r_j / (r_i + r_j)
}

/// The JKR constants of one particle pair.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Jkr {
    /// Reduced radius R.
    pub r: f64,
    /// Effective modulus E*.
    pub e_star: f64,
    /// Surface energy γ.
    pub gamma: f64,
    /// Pull-off force F_c = 3πγR.
    pub f_c: f64,
    /// Equilibrium contact radius a0 = (9πγR²/E*)^(1/3).
    pub a0: f64,
    /// Critical (necking) overlap δ_c = a0²/(2·6^(1/3) R).
    pub delta_c: f64,
    /// 1/(6^(1/3) δ_c), to map δ to the quartic's right-hand side.
    inv_scale: f64,
}

impl Jkr {
    pub fn new(r: f64, e_star: f64, gamma: f64) -> Self {
        let f_c = 3.0 * std::f64::consts::PI * gamma * r;
        let a0 = (9.0 * std::f64::consts::PI * gamma * r * r / e_star).cbrt();
        let delta_c = a0 * a0 / (2.0 * CBRT6 * r);
        Self { r, e_star, gamma, f_c, a0, delta_c, inv_scale: 1.0 / (CBRT6 * delta_c) }
    }

    /// Whether adhesion is off (γ = 0: the Hertz law).
    #[inline]
    pub fn is_hertz(&self) -> bool {
        self.gamma == 0.0
    }

    /// Contact radius `a` at overlap `δ` on the stable branch. For
    /// `δ < −δ_c` (past the break) the turning-point radius is returned; the
    /// caller breaks the contact there. Returns 0 for Hertz with `δ ≤ 0`.
    #[inline]
    pub fn contact_radius(&self, delta: f64) -> f64 {
        let mut cache = 0.0;
        self.contact_radius_cached(delta, &mut cache)
    }

    /// As [`Jkr::contact_radius`], warm-started from `cache` (the branch
    /// offset `u` of the previous call on this contact, or 0 for none) and
    /// updating it. Contacts change little per collision step, so the solve
    /// then takes one or two Newton steps instead of about six; the result
    /// agrees with the cold solve to round-off (≤ 1e-15 relative).
    #[inline]
    pub fn contact_radius_cached(&self, delta: f64, cache: &mut f64) -> f64 {
        self.solve_cached(delta, cache).0
    }

    /// The warm-started solve: `(a, F_ne, s)` at overlap `δ`, with
    /// `s = (a/a0)^(1/2)` (0 for Hertz). With s known, the force
    /// `F_c (4s⁶ − 4s³)` needs no further root or division, nor do the
    /// rolling stiffness (∝ s³) and the damping (∝ √a ∝ s).
    #[inline]
    pub fn solve_cached(&self, delta: f64, cache: &mut f64) -> (f64, f64, f64) {
        if self.is_hertz() {
            let a = (self.r * delta.max(0.0)).sqrt();
            return (a, self.force_at_radius(a), 0.0);
        }
        // (t + 1)/6^(1/3) with t = δ/δ_c.
        let c = (delta * self.inv_scale + 1.0 / CBRT6).max(0.0);
        let u = branch_offset(c, *cache);
        *cache = u;
        let s = S_T + u;
        let s3 = s * s * s;
        (self.a0 * s * s, self.f_c * (4.0 * s3 * s3 - 4.0 * s3), s)
    }

    /// Normal force `F_ne` at contact radius `a` (positive = repulsive).
    #[inline]
    pub fn force_at_radius(&self, a: f64) -> f64 {
        if self.is_hertz() {
            return 4.0 * self.e_star * a * a * a / (3.0 * self.r);
        }
        let x = a / self.a0;
        let x15 = x * x.sqrt();
        self.f_c * (4.0 * x * x * x - 4.0 * x15)
    }

    /// `(a, F_ne)` at overlap `δ`.
    #[inline]
    pub fn force(&self, delta: f64) -> (f64, f64) {
        let a = self.contact_radius(delta);
        (a, self.force_at_radius(a))
    }

    /// `(a, F_ne)` at overlap `δ`, warm-started (see [`Jkr::contact_radius_cached`]).
    #[inline]
    pub fn force_cached(&self, delta: f64, cache: &mut f64) -> (f64, f64) {
        let (a, f, _) = self.solve_cached(delta, cache);
        (a, f)
    }

    /// Overlap on the JKR curve at contact radius `a` (the inverse relation).
    pub fn overlap_at_radius(&self, a: f64) -> f64 {
        if self.is_hertz() {
            return a * a / self.r;
        }
        let x = a / self.a0;
        self.delta_c * CBRT6 * (2.0 * x * x - 4.0 / 3.0 * x.sqrt())
    }

    /// Equilibrium overlap (zero force, `a = a0`): `δ0 = a0²/(3R)`.
    pub fn equilibrium_overlap(&self) -> f64 {
        self.overlap_at_radius(self.a0)
    }
}

/// Solve `u²(12 s_t² + 8 s_t u + 2u²) = c` for `u ≥ 0` (see the module
/// docs), starting from `guess` when it is positive.
///
/// Newton's method on the convex, increasing `h`: from the right it
/// descends monotonically; from the left its first step lands to the right
/// of the root. It stops once a step is below 1e-8 of `u`: the error after
/// that step is of the order of step²/u, i.e. below 1e-16 relative.
#[inline]
fn branch_offset(c: f64, guess: f64) -> f64 {
    if c <= 0.0 {
        return 0.0;
    }
    const A2: f64 = 12.0 * S_T * S_T;
    const A3: f64 = 8.0 * S_T;
    let mut u = if guess > 0.0 { guess } else { (c / A2).sqrt().min((0.5 * c).sqrt().sqrt()) };
    for _ in 0..100 {
        let u2 = u * u;
        let h = u2 * (A2 + A3 * u + 2.0 * u2) - c;
        let dh = u * (2.0 * A2 + 3.0 * A3 * u + 8.0 * u2);
        let step = h / dh;
        u -= step;
        if step.abs() <= 1e-8 * u {
            break;
        }
    }
    u
}

#[cfg(test)]
mod tests {
    use super::*;

    fn pair() -> Jkr {
        // Study values: d = 0.04 (R = 0.01), E = 2e5, σ = 0.25, γ = 0.0577.
        let e = effective_modulus(2e5, 0.25, 2e5, 0.25);
        Jkr::new(reduced_radius(0.02, 0.02), e, 0.0577)
    }

    fn rel(a: f64, b: f64) -> f64 {
        ((a - b) / b).abs()
    }

    #[test]
    fn force_at_zero_overlap_is_minus_eight_ninths_fc() {
        let j = pair();
        let (_, f) = j.force(0.0);
        assert!(rel(f, -8.0 / 9.0 * j.f_c) < 1e-12, "F(0)/Fc = {}", f / j.f_c);
    }

    #[test]
    fn minimum_force_is_minus_fc_at_quarter_cube_root() {
        let j = pair();
        let x = 0.25f64.cbrt();
        let f = j.force_at_radius(x * j.a0);
        assert!(rel(f, -j.f_c) < 1e-12);
        // It is the minimum: neighbours on either side are less attractive.
        for dx in [1e-4, -1e-4] {
            assert!(j.force_at_radius((x + dx) * j.a0) > f);
        }
        // And the overlap -> radius solve lands there too.
        let d = j.overlap_at_radius(x * j.a0);
        assert!(rel(j.contact_radius(d), x * j.a0) < 1e-12);
    }

    #[test]
    fn zero_force_at_a0_and_equilibrium_overlap() {
        let j = pair();
        assert!(j.force_at_radius(j.a0).abs() < 1e-13 * j.f_c);
        let d0 = j.equilibrium_overlap();
        assert!(rel(d0, j.a0 * j.a0 / (3.0 * j.r)) < 1e-12);
        assert!(rel(j.contact_radius(d0), j.a0) < 1e-12);
    }

    #[test]
    fn break_point_is_minus_delta_c_with_minus_five_ninths_fc() {
        let j = pair();
        let (a, f) = j.force(-j.delta_c);
        assert!(rel(a, (1.0f64 / 6.0).powf(2.0 / 3.0) * j.a0) < 1e-12, "a/a0 = {}", a / j.a0);
        assert!(rel(f, -5.0 / 9.0 * j.f_c) < 1e-12, "F/Fc = {}", f / j.f_c);
        // The turning point: dδ/da = 0 there, so δ(a) has its minimum −δ_c.
        let da = 1e-6 * j.a0;
        assert!(j.overlap_at_radius(a + da) > -j.delta_c);
        assert!(j.overlap_at_radius(a - da) > -j.delta_c);
    }

    #[test]
    fn radius_solve_inverts_the_curve_everywhere() {
        let j = pair();
        // From the turning point to heavy compression, 2000 points.
        let x_t = (1.0f64 / 6.0).powf(2.0 / 3.0);
        for k in 0..2000 {
            let x = x_t + (k as f64 / 1999.0).powi(2) * (30.0 - x_t);
            let d = j.overlap_at_radius(x * j.a0);
            let a = j.contact_radius(d);
            assert!(rel(a, x * j.a0) < 1e-10, "x = {x}: got {}", a / j.a0);
            let back = j.overlap_at_radius(a);
            assert!((back - d).abs() <= 1e-12 * j.delta_c.max(d.abs()), "x = {x}");
        }
    }

    #[test]
    fn warm_started_solve_agrees_with_cold_solve() {
        let j = pair();
        let mut cache = 0.0;
        // A contact compressed, released, and pulled to the break, in small and large jumps.
        let mut deltas: Vec<f64> = (0..400).map(|k| j.delta_c * (3.0 * (k as f64 * 0.05).sin())).collect();
        deltas.extend([10.0 * j.delta_c, -0.999 * j.delta_c, 50.0 * j.delta_c, 0.0, -j.delta_c]);
        for d in deltas {
            let d = d.max(-j.delta_c);
            let warm = j.contact_radius_cached(d, &mut cache);
            let cold = j.contact_radius(d);
            assert!(rel(warm, cold) < 1e-15, "δ/δc = {}: {warm} vs {cold}", d / j.delta_c);
        }
    }

    #[test]
    fn hertz_limit_as_gamma_vanishes() {
        let e = effective_modulus(2e5, 0.25, 2e5, 0.25);
        let r: f64 = 0.01;
        let delta: f64 = 1e-4;
        let hertz = 4.0 / 3.0 * e * r.sqrt() * delta.powf(1.5);
        let mut last = f64::INFINITY;
        for gamma in [1e-4, 1e-6, 1e-8, 1e-10, 1e-12] {
            let (_, f) = Jkr::new(r, e, gamma).force(delta);
            let err = rel(f, hertz);
            assert!(err < last, "JKR → Hertz must converge as γ → 0");
            last = err;
        }
        assert!(last < 1e-5, "relative difference at γ = 1e-12: {last}");
        // And γ = 0 is the Hertz law exactly.
        let (a, f) = Jkr::new(r, e, 0.0).force(delta);
        assert!(rel(a, (r * delta).sqrt()) < 1e-15);
        assert!(rel(f, hertz) < 1e-14);
    }
}
