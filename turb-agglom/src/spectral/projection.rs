//! The projection onto divergence-free modes (docs/methods.md §2):
//! `r ← r − k (k·r)/|k|²`, leaving the k = 0 mode untouched.
use super::C64;

/// Project one mode's right-hand side `r` at wavenumber `k` (`k2 = |k|² > 0`).
#[inline(always)]
pub fn project(r: &mut [C64; 3], k: &[f64; 3], k2: f64) {
    let kr = (r[0] * k[0] + r[1] * k[1] + r[2] * k[2]) / k2;
    for c in 0..3 {
        r[c] -= kr * k[c];
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_projected_mode_is_divergence_free_and_a_solenoidal_one_unchanged() {
        let k = [2.0, -1.0, 3.0];
        let k2: f64 = 14.0;
        let mut r = [C64::new(1.0, 0.5), C64::new(-0.3, 2.0), C64::new(0.7, -1.1)];
        let scale = k2.sqrt() * r.iter().map(|c| c.norm_sqr()).sum::<f64>().sqrt();
        project(&mut r, &k, k2);
        let div = r[0] * k[0] + r[1] * k[1] + r[2] * k[2];
        // Round-off of the sums: a few ulps of |k| |r|.
        assert!(div.norm() <= 8.0 * f64::EPSILON * scale, "{div} vs {}", f64::EPSILON * scale);
        let before = r;
        project(&mut r, &k, k2);
        for c in 0..3 {
            assert!((r[c] - before[c]).norm() <= 8.0 * f64::EPSILON * scale);
        }
    }
}
