//! The DEM domain: which axes are periodic, and the minimal-image convention.
use crate::Vec3;

/// An axis-aligned box `[lo, hi)`; only the periodic axes use it (particles
/// are free along the others, which may be bounded by walls the caller handles).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Domain {
    pub lo: [f64; 3],
    pub hi: [f64; 3],
    pub periodic: [bool; 3],
}

impl Domain {
    /// Unbounded, no periodic axis.
    pub fn open() -> Self {
        Self { lo: [0.0; 3], hi: [0.0; 3], periodic: [false; 3] }
    }

    /// Fully periodic cube `[0, l)³`.
    pub fn periodic_cube(l: f64) -> Self {
        Self { lo: [0.0; 3], hi: [l; 3], periodic: [true; 3] }
    }

    /// Box length along an axis.
    #[inline]
    pub fn length(&self, axis: usize) -> f64 {
        self.hi[axis] - self.lo[axis]
    }

    /// The minimal image of a separation vector: `d − L round(d/L)` per
    /// periodic axis.
    ///
    /// Most separations are much shorter than half the box, and there the
    /// division is skipped: for `|d| < 0.49 L` the rounded quotient is ±0,
    /// and `d − L·(±0)` is `d + 0.0` in every case (signed zeros included),
    /// which is what the short path returns. Results are bitwise those of
    /// the formula.
    #[inline]
    pub fn minimal_image(&self, mut d: Vec3) -> Vec3 {
        for a in 0..3 {
            if self.periodic[a] {
                let l = self.length(a);
                if d[a].abs() < 0.49 * l {
                    d[a] += 0.0;
                } else {
                    d[a] -= l * (d[a] / l).round();
                }
            }
        }
        d
    }

    /// Wrap a position into `[lo, hi)` along periodic axes.
    #[inline]
    ///
    /// A position already inside (short of `hi` by more than 1e-12 L) skips
    /// the division: there `q = x − lo` lies in [0, L), so `floor(q/L)` is
    /// the zero of q's sign, `q · 0.0`, and the short path computes
    /// `x − L (q · 0.0)` (bitwise the formula).
    pub fn wrap(&self, mut x: Vec3) -> Vec3 {
        for a in 0..3 {
            if self.periodic[a] {
                let l = self.length(a);
                let q = x[a] - self.lo[a];
                if q >= 0.0 && x[a] < self.hi[a] - 1e-12 * l {
                    x[a] -= l * (q * 0.0);
                    continue;
                }
                x[a] -= l * ((x[a] - self.lo[a]) / l).floor();
                if x[a] >= self.hi[a] {
                    x[a] = self.lo[a];
                }
            }
        }
        x
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The short paths of `minimal_image` and `wrap` give bitwise the
    /// results of their formulas, signed zeros and the edges included.
    #[test]
    fn short_paths_are_bitwise_the_formulas() {
        let d = Domain { lo: [0.0, -2.0, 0.3], hi: [2.0 * std::f64::consts::PI, 2.0, 1.3], periodic: [true; 3] };
        let mut rng = crate::rng::Rng::new(11);
        for a in 0..3 {
            let l = d.length(a);
            let mut xs = vec![0.0, -0.0, d.lo[a], d.hi[a], 0.49 * l, -0.49 * l, 0.5 * l, d.hi[a] - 1e-12 * l, d.hi[a] - 1e-15, d.lo[a] - 1e-15];
            xs.extend((0..20000).map(|_| d.lo[a] + (3.0 * rng.uniform() - 1.0) * l));
            xs.extend((0..2000).map(|_| (rng.uniform() - 0.5) * 1e-9));
            for x in xs {
                let image = x - l * (x / l).round();
                let mut v = Vec3::zeros();
                v[a] = x;
                assert_eq!(d.minimal_image(v)[a].to_bits(), image.to_bits(), "minimal image of {x:e} on axis {a}");
                let mut w = x - l * ((x - d.lo[a]) / l).floor();
                if w >= d.hi[a] {
                    w = d.lo[a];
                }
                assert_eq!(d.wrap(v)[a].to_bits(), w.to_bits(), "wrap of {x:e} on axis {a}");
            }
        }
    }
}
