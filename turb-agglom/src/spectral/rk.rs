//! The RK4 update of one Fourier mode with an exact integrating factor for
//! viscosity (docs/methods.md §2).
//!
//! With `E = exp(−ν k² Δt/2)` (`e` below; 1 for explicit viscosity) and the
//! stage right-hand sides `r_s` evaluated at the stage inputs, the classical
//! RK4 for `v = û exp(ν k² t)` written back in `û`:
//! ```text
//! stage 0: acc = (û + r₀ Δt/6) E²,   input₁ = (û + r₀ Δt/2) E
//! stage 1: acc += r₁ E Δt/3,         input₂ = û E + r₁ Δt/2
//! stage 2: acc += r₂ E Δt/3,         input₃ = û E² + r₂ E Δt
//! stage 3: û ← acc + r₃ Δt/6
//! ```
//! The solver's fused plane pass calls these per mode and component.
use super::C64;

/// Stage 0: the accumulator and the next stage's input.
#[inline(always)]
pub fn first(un: C64, r: C64, e: f64, h: f64) -> (C64, C64) {
    ((un + r * (h / 6.0)) * (e * e), (un + r * (0.5 * h)) * e)
}

/// Stage 1 or 2: the accumulator and the next stage's input.
#[inline(always)]
pub fn middle(s: usize, un: C64, acc: C64, r: C64, e: f64, h: f64) -> (C64, C64) {
    let acc = acc + r * (e * h / 3.0);
    if s == 1 {
        (acc, un * e + r * (0.5 * h))
    } else {
        (acc, un * (e * e) + r * (e * h))
    }
}

/// Stage 3: the new coefficient.
#[inline(always)]
pub fn last(acc: C64, r: C64, h: f64) -> C64 {
    acc + r * (h / 6.0)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// dû/dt = −ν k² û + a (constant forcing a): the RK4 step with the
    /// integrating factor equals the exact solution's RK4 of
    /// v' = a e^(νk²t) — and for a = 0 it is exact: û e^(−νk²Δt).
    #[test]
    fn a_free_mode_decays_exactly_and_a_forced_mode_to_fourth_order() {
        let (nu_k2, h): (f64, f64) = (3.0, 0.1);
        let e = (-0.5 * nu_k2 * h).exp();
        // With r independent of the stage input (r = a), the stage inputs drop out.
        let step = |u: C64, a: C64| {
            let (acc, _) = first(u, a, e, h);
            let (acc, _) = middle(1, u, acc, a, e, h);
            let (acc, _) = middle(2, u, acc, a, e, h);
            last(acc, a, h)
        };
        let u0 = C64::new(1.0, -0.5);
        let free = step(u0, C64::new(0.0, 0.0));
        let exact = u0 * (-nu_k2 * h).exp();
        assert!((free - exact).norm() < 1e-15, "{free} vs {exact}");
        // Forced: exact u(h) = u0 e^(−λh) + a (1 − e^(−λh))/λ; RK4 error O(h⁵).
        let a = C64::new(0.7, 0.2);
        let lam = nu_k2;
        let exact = u0 * (-lam * h).exp() + a * ((1.0 - (-lam * h).exp()) / lam);
        let err = (step(u0, a) - exact).norm();
        let err2 = {
            let h2 = h / 2.0;
            let e2 = (-0.5 * nu_k2 * h2).exp();
            let s2 = |u: C64| {
                let (acc, _) = first(u, a, e2, h2);
                let (acc, _) = middle(1, u, acc, a, e2, h2);
                let (acc, _) = middle(2, u, acc, a, e2, h2);
                last(acc, a, h2)
            };
            (s2(s2(u0)) - exact).norm()
        };
        assert!(err < 1e-6 && err2 < err / 8.0, "fourth order: {err} → {err2}");
    }
}
