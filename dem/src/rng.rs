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

    /// A uniformly distributed rotation (Shoemake's unit quaternion from
    /// three uniforms), as a proper orthogonal matrix.
    pub fn rotation(&mut self) -> nalgebra::Matrix3<f64> {
        let (u1, u2, u3) = (self.uniform(), self.uniform(), self.uniform());
        let tau = 2.0 * std::f64::consts::PI;
        let (a, b) = ((1.0 - u1).sqrt(), u1.sqrt());
        let q = nalgebra::Quaternion::new(b * (tau * u3).cos(), a * (tau * u2).sin(), a * (tau * u2).cos(), b * (tau * u3).sin());
        *nalgebra::UnitQuaternion::from_quaternion(q).to_rotation_matrix().matrix()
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

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rotations_are_proper_reproducible_and_uniform() {
        let n = 20_000;
        let mut rng = Rng::new(7);
        let (mut mean, mut zz) = (Vec3::zeros(), 0.0);
        for _ in 0..n {
            let r = rng.rotation();
            assert!((r.transpose() * r - nalgebra::Matrix3::identity()).norm() < 1e-14);
            assert!((r.determinant() - 1.0).abs() < 1e-14);
            let e = r * Vec3::z();
            mean += e / n as f64;
            zz += e.z * e.z / n as f64;
        }
        // A uniform rotation takes e_z to a uniform unit vector: mean 0
        // (each component has variance 1/3) and <z²> = 1/3 (variance 4/45).
        let sigma = (1.0 / 3.0 / n as f64).sqrt();
        assert!(mean.amax() < 4.0 * sigma, "mean {mean:?}, σ {sigma}");
        assert!((zz - 1.0 / 3.0).abs() < 4.0 * (4.0 / 45.0 / n as f64).sqrt(), "<z²> = {zz}");
        // The same seed, the same rotation, bit for bit.
        let (a, b) = (Rng::new(42).rotation(), Rng::new(42).rotation());
        assert!(a.iter().zip(b.iter()).all(|(x, y)| x.to_bits() == y.to_bits()));
        assert_ne!(Rng::new(42).rotation(), Rng::new(43).rotation());
    }
}
