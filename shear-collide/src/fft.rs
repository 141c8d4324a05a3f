//! 2-D real FFTs over the periodic directions x and z, for every y.
//!
//! Physical fields use the grid layout `(ix, iy, iz)` (z fastest); spectra
//! the kz-major layout `(kz, iy, kx)` (kx fastest): the wall-normal solves
//! of the projection and the Helmholtz problem (`solvers`) sweep y across
//! all kx of a kz at once, and neither direction needs a transpose. Plans
//! are made once. The forward transform is unnormalised; the inverse
//! divides by `nx·nz`.
use rayon::prelude::*;
use realfft::{ComplexToReal, RealFftPlanner, RealToComplex};
use rustfft::num_complex::Complex;
use rustfft::{Fft, FftPlanner};
use std::sync::Arc;

pub type C64 = Complex<f64>;

/// Consecutive lines moved together in the transposes: RUN complex values
/// are one 64-byte cache line.
const RUN: usize = 4;

/// A pointer to hand disjoint rows of an output to parallel tasks.
struct RowPtr<T>(*mut T);
// SAFETY: used only where each task writes its own rows.
unsafe impl<T: Send> Send for RowPtr<T> {}
unsafe impl<T: Send> Sync for RowPtr<T> {}

impl<T> RowPtr<T> {
    /// The `len` elements from `at`.
    /// SAFETY: the caller's task must be the only one touching them.
    #[allow(clippy::mut_from_ref)]
    unsafe fn row(&self, at: usize, len: usize) -> &mut [T] {
        std::slice::from_raw_parts_mut(self.0.add(at), len)
    }
}

pub struct Transform2D {
    pub nx: usize,
    pub ny: usize,
    pub nz: usize,
    /// nz/2 + 1.
    pub nzc: usize,
    r2c: Arc<dyn RealToComplex<f64>>,
    c2r: Arc<dyn ComplexToReal<f64>>,
    fx: Arc<dyn Fft<f64>>,
    ix: Arc<dyn Fft<f64>>,
}

impl Transform2D {
    pub fn new(nx: usize, ny: usize, nz: usize) -> Self {
        let mut rp = RealFftPlanner::<f64>::new();
        let mut cp = FftPlanner::<f64>::new();
        let nzc = nz / 2 + 1;
        Self {
            nx,
            ny,
            nz,
            nzc,
            r2c: rp.plan_fft_forward(nz),
            c2r: rp.plan_fft_inverse(nz),
            fx: cp.plan_fft_forward(nx),
            ix: cp.plan_fft_inverse(nx),
        }
    }

    /// Length of a spectrum.
    pub fn spectral_len(&self) -> usize {
        self.nx * self.ny * self.nzc
    }

    /// Physical `(ix, iy, iz)` → spectral `(kz, iy, kx)` ("kz-major": for
    /// each kz a block of y rows of nx wavenumbers), for solvers that sweep
    /// in y across all kx at once (`solvers::Projection`). No transpose:
    /// per y plane (in parallel) r2c of RUN z lines at a time, scattered as
    /// runs of RUN kx into a plane buffer `(kz, ix)`, the x transforms in
    /// that buffer, and each kz row copied to its place. The values are
    /// the 2-D DFT over (x, z) of each y plane.
    pub fn forward(&self, phys: &[f64], spec: &mut [C64]) {
        let (nx, ny, nz, nzc) = (self.nx, self.ny, self.nz, self.nzc);
        assert_eq!(phys.len(), nx * ny * nz);
        assert_eq!(spec.len(), nx * ny * nzc);
        let (r2c, fx) = (&self.r2c, &self.fx);
        let out = RowPtr(spec.as_mut_ptr());
        (0..ny).into_par_iter().for_each_init(
            || (vec![0.0; nz], vec![C64::default(); RUN * nzc], r2c.make_scratch_vec(), vec![C64::default(); nzc * nx], vec![C64::default(); fx.get_inplace_scratch_len()]),
            |(buf, lines, rs, plane, xs), iy| {
                for i0 in (0..nx).step_by(RUN) {
                    let nl = RUN.min(nx - i0);
                    for t in 0..nl {
                        let at = ((i0 + t) * ny + iy) * nz;
                        buf.copy_from_slice(&phys[at..at + nz]);
                        r2c.process_with_scratch(buf, &mut lines[t * nzc..(t + 1) * nzc], rs).expect("r2c lengths");
                    }
                    for kz in 0..nzc {
                        for t in 0..nl {
                            plane[kz * nx + i0 + t] = lines[t * nzc + kz];
                        }
                    }
                }
                fx.process_with_scratch(plane, xs);
                for kz in 0..nzc {
                    // SAFETY: row (kz, iy) is written by the task of this iy only.
                    let row = unsafe { out.row((kz * ny + iy) * nx, nx) };
                    row.copy_from_slice(&plane[kz * nx..(kz + 1) * nx]);
                }
            },
        );
    }

    /// Spectral `(kz, iy, kx)` (see [`Transform2D::forward`]) →
    /// physical `(ix, iy, iz)`, normalised: per y plane the rows into a
    /// plane buffer, the inverse x transforms there, then c2r of RUN z lines
    /// at a time gathered from the buffer.
    pub fn inverse(&self, spec: &[C64], phys: &mut [f64]) {
        let (nx, ny, nz, nzc) = (self.nx, self.ny, self.nz, self.nzc);
        assert_eq!(phys.len(), nx * ny * nz);
        assert_eq!(spec.len(), nx * ny * nzc);
        let (c2r, ifx) = (&self.c2r, &self.ix);
        let norm = 1.0 / (nx * nz) as f64;
        let out = RowPtr(phys.as_mut_ptr());
        (0..ny).into_par_iter().for_each_init(
            || (vec![C64::default(); nzc * nx], vec![C64::default(); ifx.get_inplace_scratch_len()], vec![C64::default(); RUN * nzc], c2r.make_scratch_vec()),
            |(plane, xs, lines, cs), iy| {
                for kz in 0..nzc {
                    plane[kz * nx..(kz + 1) * nx].copy_from_slice(&spec[(kz * ny + iy) * nx..(kz * ny + iy + 1) * nx]);
                }
                ifx.process_with_scratch(plane, xs);
                for i0 in (0..nx).step_by(RUN) {
                    let nl = RUN.min(nx - i0);
                    for kz in 0..nzc {
                        for t in 0..nl {
                            lines[t * nzc + kz] = plane[kz * nx + i0 + t];
                        }
                    }
                    for t in 0..nl {
                        let line = &mut lines[t * nzc..(t + 1) * nzc];
                        // Real fields: the DC and Nyquist imaginary parts are round-off.
                        line[0].im = 0.0;
                        if nz % 2 == 0 {
                            line[nzc - 1].im = 0.0;
                        }
                        // SAFETY: line (ix, iy) is written by the task of this iy only.
                        let o = unsafe { out.row(((i0 + t) * ny + iy) * nz, nz) };
                        c2r.process_with_scratch(line, o, cs).expect("c2r lengths");
                        o.iter_mut().for_each(|v| *v *= norm);
                    }
                }
            },
        );
    }

    /// Integer wavenumber index of spectral row `kx` (FFT order).
    pub fn kx_index(&self, kx: usize) -> i64 {
        if kx <= self.nx / 2 {
            kx as i64
        } else {
            kx as i64 - self.nx as i64
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn round_trip_and_single_mode() {
        let (nx, ny, nz) = (8, 5, 6);
        let t = Transform2D::new(nx, ny, nz);
        let mut phys = vec![0.0; nx * ny * nz];
        for ix in 0..nx {
            for iy in 0..ny {
                for iz in 0..nz {
                    let x = 2.0 * std::f64::consts::PI * ix as f64 / nx as f64;
                    let z = 2.0 * std::f64::consts::PI * iz as f64 / nz as f64;
                    phys[(ix * ny + iy) * nz + iz] = (iy as f64 + 1.0) * (2.0 * x + z).cos() + 0.5;
                }
            }
        }
        let mut spec = vec![C64::default(); t.spectral_len()];
        t.forward(&phys, &mut spec);
        // cos(2x + z) = (e^{i(2x+z)} + e^{-i(2x+z)})/2: kx = 2, kz = 1 has nx·nz/2·(iy+1).
        let kz = 1;
        for iy in 0..ny {
            let v = spec[(kz * ny + iy) * nx + 2];
            assert!((v.re - (nx * nz) as f64 / 2.0 * (iy as f64 + 1.0)).abs() < 1e-11 && v.im.abs() < 1e-11);
            assert!((spec[iy * nx].re - 0.5 * (nx * nz) as f64).abs() < 1e-11);
        }
        let mut back = vec![0.0; phys.len()];
        t.inverse(&spec, &mut back);
        for (a, b) in phys.iter().zip(&back) {
            assert!((a - b).abs() < 1e-14);
        }
    }
}
