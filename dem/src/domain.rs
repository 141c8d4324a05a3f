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

    /// The minimal image of a separation vector.
    #[inline]
    pub fn minimal_image(&self, mut d: Vec3) -> Vec3 {
        for a in 0..3 {
            if self.periodic[a] {
                let l = self.length(a);
                d[a] -= l * (d[a] / l).round();
            }
        }
        d
    }

    /// Wrap a position into `[lo, hi)` along periodic axes.
    #[inline]
    pub fn wrap(&self, mut x: Vec3) -> Vec3 {
        for a in 0..3 {
            if self.periodic[a] {
                let l = self.length(a);
                x[a] -= l * ((x[a] - self.lo[a]) / l).floor();
                if x[a] >= self.hi[a] {
                    x[a] = self.lo[a];
                }
            }
        }
        x
    }
}
