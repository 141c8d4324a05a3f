//! A small, fast, seedable generator (SplitMix64) so that every random
//! placement in agglo is reproducible from a seed on any platform and
//! independent of the thread count.
use crate::Vec3;

#[derive(Clone, Debug)]
pub struct Rng(u64);

impl Rng {
    pub fn new(seed: u64) -> Self {
        Self(seed)
    }

    pub fn next_u64(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }

    /// Uniform in [0, 1).
    pub fn uniform(&mut self) -> f64 {
        (self.next_u64() >> 11) as f64 / (1u64 << 53) as f64
    }

    /// Uniform in the cube [−s, s)³.
    pub fn vec(&mut self, s: f64) -> Vec3 {
        Vec3::new(self.uniform() - 0.5, self.uniform() - 0.5, self.uniform() - 0.5) * (2.0 * s)
    }

    /// A uniformly distributed unit vector.
    pub fn unit_vector(&mut self) -> Vec3 {
        let z = 2.0 * self.uniform() - 1.0;
        let phi = 2.0 * std::f64::consts::PI * self.uniform();
        let s = (1.0 - z * z).max(0.0).sqrt();
        Vec3::new(s * phi.cos(), s * phi.sin(), z)
    }

    /// Uniform integer in [0, n).
    pub fn below(&mut self, n: usize) -> usize {
        ((self.uniform() * n as f64) as usize).min(n - 1)
    }
}

/// Seeded damage of a file's bytes, for the corruption tests of the readers
/// (issue #20): damage `k` is a truncation (even k) or 1–8 flipped bytes
/// (odd k), the same for the same `k`.
pub fn damage(bytes: &[u8], k: u64) -> Vec<u8> {
    let mut rng = Rng::new(1000 + k);
    if k % 2 == 0 {
        bytes[..rng.below(bytes.len())].to_vec()
    } else {
        let mut b = bytes.to_vec();
        for _ in 0..1 + rng.below(8) {
            let at = rng.below(b.len());
            b[at] ^= 1 + rng.below(255) as u8;
        }
        b
    }
}
