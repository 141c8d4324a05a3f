//! Large-scale forcing at constant power (docs/methods.md §2): the modes with
//! `0 < |k| ≤ k_f` get `f = c û` with `c = P/(2 E_f)`, `E_f` the energy in
//! that band, so the forcing injects exactly the power `P` into the
//! discrete field (linear forcing restricted to the low-wavenumber band).

/// The forcing coefficient `c = P/(2 E_f)` (0 without power or band energy).
#[inline]
pub fn coefficient(power: f64, band_energy: f64) -> f64 {
    if power > 0.0 && band_energy > 0.0 {
        power / (2.0 * band_energy)
    } else {
        0.0
    }
}

/// Whether the mode with `|k|² = k2` is forced (`0 < |k| ≤ k_f`).
#[inline(always)]
pub fn forced(k2: f64, kf2: f64) -> bool {
    k2 > 0.0 && k2 <= kf2
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_coefficient_injects_the_power_into_the_band() {
        // Power injected: Σ_band Re(f · û*) = c Σ |û|² = c · 2E_f = P.
        let e_f = 0.37;
        assert!((coefficient(0.1, e_f) * 2.0 * e_f - 0.1).abs() < 1e-16);
        assert_eq!(coefficient(0.0, e_f), 0.0);
        assert_eq!(coefficient(0.1, 0.0), 0.0);
        assert!(forced(1.0, 6.25) && forced(6.25, 6.25) && !forced(0.0, 6.25) && !forced(7.0, 6.25));
    }
}
