//! Turbulence statistics of the spectral solver (docs/methods.md §2).
//!
//! From the spectrum, with `E = Σ E(k)` and `ε = 2ν Σ k² E(k)` (= ν⟨ω·ω⟩):
//! `u' = (2E/3)^½`, `λ = (15 ν u'²/ε)^½`, `Re_λ = u' λ/ν`,
//! `η = (ν³/ε)^¼`, `L = π/(2u'²) Σ E(k)/k`, `T_L = L/u'`,
//! `τ_η = (ν/ε)^½`, `u_η = (νε)^¼`. The velocity-derivative skewness
//! `⟨(∂u_i/∂x_i)³⟩ / ⟨(∂u_i/∂x_i)²⟩^{3/2}` (no sum; averaged over the three
//! components) comes from the diagonal gradients on the grid.
use super::fft3::wavenumber;
use super::ns::SpectralNs;

data_schema::series_row!(
    /// The fluid statistics at one time; a row of spinup_stats.csv (the
    /// column names are the CSV header).
    TurbStats {
        time => "t",
        energy => "E",
        dissipation => "epsilon",
        u_rms => "u_rms",
        taylor_microscale => "lambda",
        re_lambda => "Re_lambda",
        kolmogorov_length => "eta",
        kolmogorov_time => "tau_eta",
        kolmogorov_velocity => "u_eta",
        kmax_eta => "kmax_eta",
        integral_length => "L",
        large_eddy_time => "T_L",
        skewness => "skewness",
        dt => "dt",
    }
);

/// Statistics from the spectrum (energy, ε and the scales).
pub fn from_spectrum(spec: &[f64], nu: f64, k_max: f64) -> TurbStats {
    let energy: f64 = spec.iter().sum();
    let dissipation = 2.0 * nu * spec.iter().enumerate().map(|(k, e)| (k * k) as f64 * e).sum::<f64>();
    let u_rms = (2.0 * energy / 3.0).sqrt();
    let lam = (15.0 * nu * u_rms * u_rms / dissipation).sqrt();
    let eta = (nu * nu * nu / dissipation).powf(0.25);
    let l = std::f64::consts::PI / (2.0 * u_rms * u_rms) * spec.iter().enumerate().skip(1).map(|(k, e)| e / k as f64).sum::<f64>();
    TurbStats {
        energy,
        dissipation,
        u_rms,
        taylor_microscale: lam,
        re_lambda: u_rms * lam / nu,
        kolmogorov_length: eta,
        kolmogorov_time: (nu / dissipation).sqrt(),
        kolmogorov_velocity: (nu * dissipation).powf(0.25),
        kmax_eta: k_max * eta,
        integral_length: l,
        large_eddy_time: l / u_rms,
        ..TurbStats::default()
    }
}

/// All statistics of the solver's current state (uses its work arrays).
pub fn measure(ns: &mut SpectralNs) -> TurbStats {
    let spec = ns.spectrum();
    let mut s = from_spectrum(&spec, ns.p.nu, ns.k_max());
    s.time = ns.time;
    s.dt = ns.dt;
    s.skewness = skewness(ns);
    s
}

/// Mean of the three velocity-derivative skewnesses.
pub fn skewness(ns: &mut SpectralNs) -> f64 {
    let g = ns.diagonal_gradients();
    let mut total = 0.0;
    for comp in g {
        // Fixed chunks summed in order: the same result on any thread count.
        let (m2, m3) = comp.chunks(1 << 16).map(|ch| ch.iter().fold((0.0, 0.0), |(a, b), v| (a + v * v, b + v * v * v))).fold((0.0, 0.0), |(a, b), (c, d)| (a + c, b + d));
        let n = comp.len() as f64;
        total += (m3 / n) / (m2 / n).powf(1.5);
    }
    total / 3.0
}

/// The statistics the solver gives directly from its coefficients.
impl SpectralNs {
    /// `f(k², e)` for every mode of the Hermitian half in storage order, `e`
    /// its energy `½ w |û|²` (`w` the Hermitian weight of its kz plane).
    fn for_each_mode_energy(&self, mut f: impl FnMut(f64, f64)) {
        let n = self.p.n;
        for kz in 0..self.fft.nzc {
            let w = self.weight(kz);
            for ky in 0..n {
                for kx in 0..n {
                    let m = (kz * n + ky) * n + kx;
                    let a = self.u_hat[0][m].norm_sqr() + self.u_hat[1][m].norm_sqr() + self.u_hat[2][m].norm_sqr();
                    f(self.k2(kx, ky, kz), 0.5 * w * a);
                }
            }
        }
    }

    /// Kinetic energy ½⟨u·u⟩ and ½⟨ω·ω⟩ from the spectrum.
    pub fn energy_and_enstrophy(&self) -> (f64, f64) {
        let (mut e, mut z) = (0.0, 0.0);
        self.for_each_mode_energy(|k2, em| {
            e += em;
            z += em * k2;
        });
        (e, z)
    }

    /// Shell-summed energy spectrum E(k), shells `k − ½ ≤ |k| < k + ½`.
    pub fn spectrum(&self) -> Vec<f64> {
        let n = self.p.n;
        let mut s = vec![0.0; n];
        self.for_each_mode_energy(|k2, em| {
            let b = k2.sqrt().round() as usize;
            if b < n {
                s[b] += em;
            }
        });
        let last = s.iter().rposition(|v| *v > 0.0).unwrap_or(0);
        s.truncate(last + 1);
        s
    }

    /// Mean velocity (the k = 0 coefficients).
    pub fn mean_velocity(&self) -> [f64; 3] {
        [self.u_hat[0][0].re, self.u_hat[1][0].re, self.u_hat[2][0].re]
    }

    /// Largest |k·û| / |k| |û| over the modes: the divergence left (round-off).
    pub fn max_divergence(&self) -> f64 {
        let n = self.p.n;
        let mut worst: f64 = 0.0;
        let scale = self.energy_and_enstrophy().0.sqrt().max(1e-300);
        for kz in 0..self.fft.nzc {
            for ky in 0..n {
                for kx in 0..n {
                    let m = (kz * n + ky) * n + kx;
                    let k = [wavenumber(kx, n), wavenumber(ky, n), kz as f64];
                    let d = self.u_hat[0][m] * k[0] + self.u_hat[1][m] * k[1] + self.u_hat[2][m] * k[2];
                    worst = worst.max(d.norm());
                }
            }
        }
        worst / scale
    }
}
