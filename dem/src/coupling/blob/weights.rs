//! The 1-D Gaussian weight rows of a blob stencil by a recurrence.

/// The 1-D Gaussian weights `f_k = exp(−(δ + (k − h) Δ)²/R²)` of a
/// stencil row (`k = 0..2h`, `δ` the particle's offset from its base node,
/// `Δ` the node spacing) by a recurrence, two exponentials and a division
/// a row instead of `2h + 1` exponentials: `f_{k±1} = f_k q^{±1} c_k^±`
/// with `q = exp(−2δΔ/R²)` and the constants `c_k^± = exp(−(1 ± 2(k − h))
/// Δ²/R²)`. A weight `e^(−x)` `|d|` nodes from the base node is within
/// `(4 + 8|d| + 4x)` units in the last place of its exponential (rounding
/// `x` costs about `x` of them either way), which only changes round-off
/// (docs/methods.md §3's blob is unchanged; the stencils' exponentials were about
/// 70 % of their time); for blobs narrower than Δ/4 (where `q` could
/// overflow) every weight is its own exponential.
#[derive(Clone, Debug, Default)]
pub(super) struct WeightRatios {
    /// `c_k^+` for the step from k to k + 1.
    up: Vec<f64>,
    /// `c_k^−` for the step from k to k − 1.
    down: Vec<f64>,
    /// Δ/R² · 2 (the exponent of q per unit of δ).
    two_spacing: f64,
    /// Whether the recurrence is used (Δ²/R² ≤ 16).
    pub(super) on: bool,
}

impl WeightRatios {
    pub(super) fn new(spacing: f64, radius: f64, half: i64) -> Self {
        let (r2, s2) = (radius * radius, spacing * spacing);
        let up = (-half..=half).map(|d| (-(1.0 + 2.0 * d as f64) * s2 / r2).exp()).collect();
        let down = (-half..=half).map(|d| (-(1.0 - 2.0 * d as f64) * s2 / r2).exp()).collect();
        Self { up, down, two_spacing: 2.0 * spacing / r2, on: s2 / r2 <= 16.0 }
    }

    /// The row's weights into `f` (length `2h + 1`): `delta` the offset of
    /// the base node from the particle, `dist(d)` that of node `d` (for the
    /// direct exponentials).
    #[inline]
    pub(super) fn weights(&self, delta: f64, r2: f64, f: &mut [f64], dist: impl Fn(i64) -> f64) {
        let h = f.len() / 2;
        if !self.on {
            for (k, v) in f.iter_mut().enumerate() {
                let d = dist(k as i64 - h as i64);
                *v = (-d * d / r2).exp();
            }
            return;
        }
        let q = (-delta * self.two_spacing).exp();
        let qi = 1.0 / q;
        f[h] = (-delta * delta / r2).exp();
        for k in h + 1..f.len() {
            f[k] = f[k - 1] * q * self.up[k - 1];
        }
        for k in (0..h).rev() {
            f[k] = f[k + 1] * qi * self.down[k + 1];
        }
    }
}
