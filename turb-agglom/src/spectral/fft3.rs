//! 3-D real-to-complex FFTs of an N³ periodic field (METHODS.md §2).
//!
//! Physical fields use the layout `(ix, iy, iz)` with z fastest; spectra
//! the layout `(kz, ky, kx)` with kx fastest and `kz = 0..N/2` (the
//! Hermitian half, `N/2 + 1` planes). The spectral layout is chosen so that
//! no separate transpose pass is needed:
//!
//! - forward, per x slab (in parallel): r2c of every z line, written
//!   straight into the slab's `(kz, iy)` layout of a work array, then the y
//!   transforms in place; per kz plane (in parallel): the plane is gathered
//!   row by row from the slabs (contiguous reads) and the x transforms run
//!   in place;
//! - inverse, the same backwards: x transforms in place per kz plane, then
//!   per block of x slabs a gather of the block (contiguous runs of the
//!   block's width), the y transforms and c2r of every z line straight into
//!   the physical array.
//!
//! Plans are made once; every buffer (work array, per-task scratch) is
//! allocated at construction, so a transform allocates nothing. The forward
//! transform is unnormalised; the inverse is the exact inverse times N³
//! (the solver folds the 1/N³ into its own passes). The inverse overwrites
//! its spectral input. Results do not depend on the thread count: each
//! line is transformed by the same plan whatever thread runs it.
use rayon::prelude::*;
use realfft::{ComplexToReal, RealFftPlanner, RealToComplex};
use rustfft::num_complex::Complex;
use rustfft::{Fft, FftPlanner};
use std::sync::Arc;

pub type C64 = Complex<f64>;

/// Lines per run in the slab (re)ordering: runs of G complex values
/// (G·16 bytes, two cache lines) instead of single values.
const G: usize = 8;

/// Per-task scratch.
struct Scratch {
    /// G real lines and G complex lines (z transforms G lines at a time,
    /// so that the slab is written and read in runs of G).
    line_r: Vec<f64>,
    line_c: Vec<C64>,
    fft: Vec<C64>,
    /// A block of x slabs in the `(b, kz, ky)` layout (inverse gather).
    block: Vec<C64>,
}

pub struct Fft3 {
    pub n: usize,
    /// N/2 + 1.
    pub nzc: usize,
    r2c: Arc<dyn RealToComplex<f64>>,
    c2r: Arc<dyn ComplexToReal<f64>>,
    fwd: Arc<dyn Fft<f64>>,
    inv: Arc<dyn Fft<f64>>,
    /// Work array `(ix, kz, iy)` of the forward transform.
    work: Vec<C64>,
    /// x slabs per task (phase A).
    block: usize,
    /// kz planes per task (phase B).
    planes: usize,
    pool: Vec<Scratch>,
}

impl Fft3 {
    pub fn new(n: usize) -> Self {
        assert!(n >= 4 && n % 2 == 0, "FFT size must be even and ≥ 4, found {n}");
        let mut rp = RealFftPlanner::<f64>::new();
        let mut cp = FftPlanner::<f64>::new();
        let nzc = n / 2 + 1;
        let r2c = rp.plan_fft_forward(n);
        let c2r = rp.plan_fft_inverse(n);
        let fwd = cp.plan_fft_forward(n);
        let inv = cp.plan_fft_inverse(n);
        let block = (n / 16).max(1);
        let planes = (n / 32).max(1);
        let tasks = n.div_ceil(block).max(nzc.div_ceil(planes));
        let fft_len = [r2c.get_scratch_len(), c2r.get_scratch_len(), fwd.get_inplace_scratch_len(), inv.get_inplace_scratch_len()].into_iter().max().unwrap();
        let pool = (0..tasks)
            .map(|_| Scratch { line_r: vec![0.0; G * n], line_c: vec![C64::default(); G * nzc], fft: vec![C64::default(); fft_len], block: vec![C64::default(); block * nzc * n] })
            .collect();
        Self { n, nzc, r2c, c2r, fwd, inv, work: vec![C64::default(); n * nzc * n], block, planes, pool }
    }

    /// Number of real values of a physical field (N³).
    pub fn physical_len(&self) -> usize {
        self.n * self.n * self.n
    }

    /// Number of complex values of a spectrum (N² (N/2 + 1)).
    pub fn spectral_len(&self) -> usize {
        self.nzc * self.n * self.n
    }

    /// Physical → spectral (unnormalised). `phys` is left unchanged.
    pub fn forward(&mut self, phys: &[f64], spec: &mut [C64]) {
        let (n, nzc, b) = (self.n, self.nzc, self.block);
        assert_eq!(phys.len(), self.physical_len());
        assert_eq!(spec.len(), self.spectral_len());
        let (r2c, fwd) = (&self.r2c, &self.fwd);
        // Slabs: z r2c into (kz, iy), G lines at a time, then y transforms.
        let g = run_len(n);
        self.work.par_chunks_mut(b * nzc * n).zip(phys.par_chunks(b * n * n)).zip(self.pool.par_iter_mut()).for_each(|((w, ph), s)| {
            for (slab, p) in w.chunks_mut(nzc * n).zip(ph.chunks(n * n)) {
                for iy0 in (0..n).step_by(g) {
                    s.line_r[..g * n].copy_from_slice(&p[iy0 * n..(iy0 + g) * n]);
                    for q in 0..g {
                        r2c.process_with_scratch(&mut s.line_r[q * n..(q + 1) * n], &mut s.line_c[q * nzc..(q + 1) * nzc], &mut s.fft).expect("r2c lengths are planned");
                    }
                    for kz in 0..nzc {
                        let run = &mut slab[kz * n + iy0..kz * n + iy0 + g];
                        for (q, v) in run.iter_mut().enumerate() {
                            *v = s.line_c[q * nzc + kz];
                        }
                    }
                }
                fwd.process_with_scratch(slab, &mut s.fft);
            }
        });
        // Planes: transpose (ix, ky) → (ky, ix) in tiles of G rows, then x transforms.
        let (work, pb) = (&self.work, self.planes);
        spec.par_chunks_mut(pb * n * n).zip(self.pool.par_iter_mut()).enumerate().for_each(|(c, (planes, s))| {
            for (q, plane) in planes.chunks_mut(n * n).enumerate() {
                let kz = c * pb + q;
                for ix0 in (0..n).step_by(g) {
                    for ky in 0..n {
                        let run = &mut plane[ky * n + ix0..ky * n + ix0 + g];
                        for (t, v) in run.iter_mut().enumerate() {
                            *v = work[((ix0 + t) * nzc + kz) * n + ky];
                        }
                    }
                }
                fwd.process_with_scratch(plane, &mut s.fft);
            }
        });
    }

    /// Spectral → physical, times N³ (the inverse of [`Fft3::forward`]
    /// times N³). `spec` is overwritten. The imaginary parts of the kz = 0
    /// and kz = N/2 planes' real lines are ignored.
    pub fn inverse(&mut self, spec: &mut [C64], phys: &mut [f64]) {
        let (n, nzc, b) = (self.n, self.nzc, self.block);
        assert_eq!(phys.len(), self.physical_len());
        assert_eq!(spec.len(), self.spectral_len());
        let (c2r, inv) = (&self.c2r, &self.inv);
        let g = run_len(n);
        spec.par_chunks_mut(self.planes * n * n).zip(self.pool.par_iter_mut()).for_each(|(planes, s)| {
            inv.process_with_scratch(planes, &mut s.fft);
        });
        let spec = &*spec;
        phys.par_chunks_mut(b * n * n).zip(self.pool.par_iter_mut()).enumerate().for_each(|(c, (ph, s))| {
            let ix0 = c * b;
            let nb = ph.len() / (n * n);
            // Gather the block: runs of nb consecutive kx (= x after the x transform).
            for kz in 0..nzc {
                for ky in 0..n {
                    let run = &spec[(kz * n + ky) * n + ix0..(kz * n + ky) * n + ix0 + nb];
                    for (q, v) in run.iter().enumerate() {
                        s.block[(q * nzc + kz) * n + ky] = *v;
                    }
                }
            }
            for q in 0..nb {
                let slab = &mut s.block[q * nzc * n..(q + 1) * nzc * n];
                inv.process_with_scratch(slab, &mut s.fft);
                let p = &mut ph[q * n * n..(q + 1) * n * n];
                for iy0 in (0..n).step_by(g) {
                    for kz in 0..nzc {
                        for (t, v) in slab[kz * n + iy0..kz * n + iy0 + g].iter().enumerate() {
                            s.line_c[t * nzc + kz] = *v;
                        }
                    }
                    for t in 0..g {
                        let line = &mut s.line_c[t * nzc..(t + 1) * nzc];
                        line[0].im = 0.0;
                        line[nzc - 1].im = 0.0;
                        c2r.process_with_scratch(line, &mut p[(iy0 + t) * n..(iy0 + t + 1) * n], &mut s.fft).expect("c2r lengths are planned");
                    }
                }
            }
        });
    }
}

/// The run length: the largest divisor of n not above G.
fn run_len(n: usize) -> usize {
    (1..=G.min(n)).rev().find(|d| n % d == 0).unwrap_or(1)
}

/// Signed wavenumber of FFT index `i` on an N-point axis.
#[inline]
pub fn wavenumber(i: usize, n: usize) -> f64 {
    if i <= n / 2 {
        i as f64
    } else {
        i as f64 - n as f64
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn field(n: usize, f: impl Fn(f64, f64, f64) -> f64) -> Vec<f64> {
        let h = 2.0 * std::f64::consts::PI / n as f64;
        let mut v = vec![0.0; n * n * n];
        for ix in 0..n {
            for iy in 0..n {
                for iz in 0..n {
                    v[(ix * n + iy) * n + iz] = f(ix as f64 * h, iy as f64 * h, iz as f64 * h);
                }
            }
        }
        v
    }

    #[test]
    fn a_single_mode_lands_on_its_wavenumber() {
        let n = 16;
        let mut t = Fft3::new(n);
        // cos(2x + 3y − 5z) = Re e^{i(2x+3y−5z)}: coefficient 1/2 at (2, 3, −5) and (−2, −3, 5).
        let u = field(n, |x, y, z| (2.0 * x + 3.0 * y - 5.0 * z).cos());
        let mut s = vec![C64::default(); t.spectral_len()];
        t.forward(&u, &mut s);
        let n3 = (n * n * n) as f64;
        // Stored half: kz = 5 holds (−2, −3, 5).
        let at = |kx: usize, ky: usize, kz: usize| s[(kz * n + ky) * n + kx] / n3;
        let c = at(n - 2, n - 3, 5);
        assert!((c.re - 0.5).abs() < 1e-14 && c.im.abs() < 1e-14, "{c}");
        let total: f64 = s.iter().map(|v| v.norm_sqr()).sum::<f64>() / (n3 * n3);
        assert!((total - 0.25).abs() < 1e-13, "only that mode: {total}");
    }

    #[test]
    fn inverse_undoes_forward() {
        for n in [8, 12, 32] {
            let mut t = Fft3::new(n);
            let u = field(n, |x, y, z| (x + 0.3).sin() * (2.0 * y).cos() + (3.0 * z - x).sin() + 0.7 * (y * z).sin().exp());
            let mut s = vec![C64::default(); t.spectral_len()];
            t.forward(&u, &mut s);
            let mut back = vec![0.0; u.len()];
            t.inverse(&mut s, &mut back);
            let n3 = (n * n * n) as f64;
            let err = u.iter().zip(&back).map(|(a, b)| (a - b / n3).abs()).fold(0.0, f64::max);
            assert!(err < 1e-13, "n = {n}: {err}");
        }
    }

    #[test]
    fn derivative_by_ik_is_exact_for_resolved_modes() {
        let n = 16;
        let mut t = Fft3::new(n);
        let u = field(n, |x, y, z| (x + 2.0 * y).sin() * (3.0 * z).cos());
        let dudy = field(n, |x, y, z| 2.0 * (x + 2.0 * y).cos() * (3.0 * z).cos());
        let mut s = vec![C64::default(); t.spectral_len()];
        t.forward(&u, &mut s);
        for kz in 0..t.nzc {
            for ky in 0..n {
                for kx in 0..n {
                    s[(kz * n + ky) * n + kx] *= C64::new(0.0, wavenumber(ky, n));
                }
            }
        }
        let mut back = vec![0.0; u.len()];
        t.inverse(&mut s, &mut back);
        let n3 = (n * n * n) as f64;
        let err = dudy.iter().zip(&back).map(|(a, b)| (a - b / n3).abs()).fold(0.0, f64::max);
        assert!(err < 1e-12, "{err}");
    }
}
