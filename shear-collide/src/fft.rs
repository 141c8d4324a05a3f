//! 2-D real FFTs over the periodic directions x and z, for every y.
//!
//! Physical fields use the grid layout `(ix, iy, iz)` (z fastest); spectra
//! use `(kx, kz, iy)` (y fastest), so that the wall-normal solves of the
//! Poisson and Helmholtz problems run along contiguous lines. Plans are made
//! once; the transforms reuse one work array owned by the transform.
//! The forward transform is unnormalised; the inverse divides by `nx·nz`.
use rayon::prelude::*;
use realfft::{ComplexToReal, RealFftPlanner, RealToComplex};
use rustfft::num_complex::Complex;
use rustfft::{Fft, FftPlanner};
use std::sync::Arc;

pub type C64 = Complex<f64>;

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
    /// Work array in the `(iy, kz, kx)` layout.
    t2: Vec<C64>,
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
            t2: vec![C64::default(); nx * ny * nzc],
        }
    }

    /// Length of a spectrum.
    pub fn spectral_len(&self) -> usize {
        self.nx * self.ny * self.nzc
    }

    /// Physical `(ix, iy, iz)` → spectral `(kx, kz, iy)`.
    ///
    /// Per y plane (in parallel): r2c of every z line straight into the
    /// plane's `(kz, ix)` layout, then the x transforms in place; then one
    /// transpose into the spectral layout.
    pub fn forward(&mut self, phys: &[f64], spec: &mut [C64]) {
        let (nx, ny, nz, nzc) = (self.nx, self.ny, self.nz, self.nzc);
        assert_eq!(phys.len(), nx * ny * nz);
        assert_eq!(spec.len(), nx * ny * nzc);
        let (r2c, fx) = (&self.r2c, &self.fx);
        self.t2.par_chunks_mut(nzc * nx).enumerate().for_each_init(
            || (vec![0.0; nz], vec![C64::default(); nzc], r2c.make_scratch_vec(), vec![C64::default(); fx.get_inplace_scratch_len()]),
            |(buf, line, rs, xs), (iy, plane)| {
                for i in 0..nx {
                    let at = (i * ny + iy) * nz;
                    buf.copy_from_slice(&phys[at..at + nz]);
                    r2c.process_with_scratch(buf, line, rs).expect("r2c lengths");
                    for (kz, v) in line.iter().enumerate() {
                        plane[kz * nx + i] = *v;
                    }
                }
                fx.process_with_scratch(plane, xs);
            },
        );
        let t2 = &self.t2;
        spec.par_chunks_mut(nzc * ny).enumerate().for_each(|(kx, block)| {
            for kz in 0..nzc {
                for iy in 0..ny {
                    block[kz * ny + iy] = t2[(iy * nzc + kz) * nx + kx];
                }
            }
        });
    }

    /// Spectral `(kx, kz, iy)` → physical `(ix, iy, iz)`, normalised.
    pub fn inverse(&mut self, spec: &[C64], phys: &mut [f64]) {
        let (nx, ny, nz, nzc) = (self.nx, self.ny, self.nz, self.nzc);
        assert_eq!(phys.len(), nx * ny * nz);
        assert_eq!(spec.len(), nx * ny * nzc);
        let ifx = &self.ix;
        self.t2.par_chunks_mut(nzc * nx).enumerate().for_each_init(
            || vec![C64::default(); ifx.get_inplace_scratch_len()],
            |scratch, (iy, plane)| {
                for kz in 0..nzc {
                    for kx in 0..nx {
                        plane[kz * nx + kx] = spec[(kx * nzc + kz) * ny + iy];
                    }
                }
                ifx.process_with_scratch(plane, scratch);
            },
        );
        // c2r per (ix, iy) line, in parallel over ix slabs of the output.
        let t2 = &self.t2;
        let c2r = &self.c2r;
        let norm = 1.0 / (nx * nz) as f64;
        phys.par_chunks_mut(ny * nz).enumerate().for_each_init(
            || (vec![C64::default(); nzc], c2r.make_scratch_vec()),
            |(line, scratch), (i, out)| {
                for iy in 0..ny {
                    for (kz, v) in line.iter_mut().enumerate() {
                        *v = t2[(iy * nzc + kz) * nx + i];
                    }
                    // Real fields: the DC and Nyquist imaginary parts are round-off.
                    line[0].im = 0.0;
                    if nz % 2 == 0 {
                        line[nzc - 1].im = 0.0;
                    }
                    let o = &mut out[iy * nz..(iy + 1) * nz];
                    c2r.process_with_scratch(line, o, scratch).expect("c2r lengths");
                    o.iter_mut().for_each(|v| *v *= norm);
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
        let mut t = Transform2D::new(nx, ny, nz);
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
        let nzc = t.nzc;
        for iy in 0..ny {
            let v = spec[(2 * nzc + 1) * ny + iy];
            assert!((v.re - (nx * nz) as f64 / 2.0 * (iy as f64 + 1.0)).abs() < 1e-11 && v.im.abs() < 1e-11);
            assert!((spec[iy].re - 0.5 * (nx * nz) as f64).abs() < 1e-11);
        }
        let mut back = vec![0.0; phys.len()];
        t.inverse(&spec, &mut back);
        for (a, b) in phys.iter().zip(&back) {
            assert!((a - b).abs() < 1e-14);
        }
    }
}
