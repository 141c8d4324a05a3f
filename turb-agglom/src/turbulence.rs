//! Initial turbulence: a random solenoidal field with a prescribed
//! spectrum shape (docs/methods.md §2, spin-up).
use crate::spectral::fft3::wavenumber;
use crate::spectral::SpectralNs;

/// Fill the solver's velocity with a random divergence-free field of
/// r.m.s. velocity `u_rms` (per component) and spectrum
/// `E(k) ∝ k⁴ exp(−2 (k/k_peak)²)`, zero mean, truncated as the solver
/// dealiases. White noise on the grid (seeded) is transformed, shaped,
/// projected and rescaled, so the field is real by construction.
pub fn random_field(ns: &mut SpectralNs, u_rms: f64, k_peak: f64, seed: u64) {
    let n = ns.p.n;
    let len = ns.fft.physical_len();
    let mut rng = dem::rng::Rng::new(seed);
    let mut u: [Vec<f64>; 3] = std::array::from_fn(|_| vec![0.0; len]);
    for c in 0..3 {
        for v in u[c].iter_mut() {
            *v = rng.uniform() - 0.5;
        }
    }
    ns.set_velocity([&u[0], &u[1], &u[2]]);
    for c in 0..3 {
        for kz in 0..ns.fft.nzc {
            for ky in 0..n {
                for kx in 0..n {
                    let (a, b, z) = (wavenumber(kx, n), wavenumber(ky, n), kz as f64);
                    let k = (a * a + b * b + z * z).sqrt();
                    ns.u_hat[c][(kz * n + ky) * n + kx] *= k * (-(k / k_peak).powi(2)).exp();
                }
            }
        }
        ns.u_hat[c][0] = Default::default();
    }
    ns.project_and_truncate();
    let e = ns.energy_and_enstrophy().0;
    let scale = (1.5 * u_rms * u_rms / e).sqrt();
    for c in 0..3 {
        ns.u_hat[c].iter_mut().for_each(|v| *v *= scale);
    }
}
