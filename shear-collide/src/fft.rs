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

/// Consecutive lines moved together in the transposes: RUN complex values
/// are one 64-byte cache line.
const RUN: usize = 4;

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
        // Transpose in runs of RUN consecutive kx (one cache line of t2 per read).
        let t2 = &self.t2;
        spec.par_chunks_mut(RUN * nzc * ny).enumerate().for_each(|(c, blocks)| {
            let (kx0, nk) = (c * RUN, blocks.len() / (nzc * ny));
            for iy in 0..ny {
                for kz in 0..nzc {
                    let run = &t2[(iy * nzc + kz) * nx + kx0..(iy * nzc + kz) * nx + kx0 + nk];
                    for (t, v) in run.iter().enumerate() {
                        blocks[(t * nzc + kz) * ny + iy] = *v;
                    }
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
        // Per RUN y planes: gather (runs of RUN consecutive iy), x transforms.
        self.t2.par_chunks_mut(RUN * nzc * nx).enumerate().for_each_init(
            || vec![C64::default(); ifx.get_inplace_scratch_len()],
            |scratch, (c, planes)| {
                let (iy0, np) = (c * RUN, planes.len() / (nzc * nx));
                for kx in 0..nx {
                    for kz in 0..nzc {
                        let run = &spec[(kx * nzc + kz) * ny + iy0..(kx * nzc + kz) * ny + iy0 + np];
                        for (t, v) in run.iter().enumerate() {
                            planes[(t * nzc + kz) * nx + kx] = *v;
                        }
                    }
                }
                ifx.process_with_scratch(planes, scratch);
            },
        );
        // c2r per (ix, iy) line, in parallel over runs of RUN x slabs of the output.
        let t2 = &self.t2;
        let c2r = &self.c2r;
        let norm = 1.0 / (nx * nz) as f64;
        phys.par_chunks_mut(RUN * ny * nz).enumerate().for_each_init(
            || (vec![C64::default(); RUN * nzc], c2r.make_scratch_vec()),
            |(lines, scratch), (c, out)| {
                let (i0, ns) = (c * RUN, out.len() / (ny * nz));
                for iy in 0..ny {
                    for kz in 0..nzc {
                        let run = &t2[(iy * nzc + kz) * nx + i0..(iy * nzc + kz) * nx + i0 + ns];
                        for (t, v) in run.iter().enumerate() {
                            lines[t * nzc + kz] = *v;
                        }
                    }
                    for t in 0..ns {
                        let line = &mut lines[t * nzc..(t + 1) * nzc];
                        // Real fields: the DC and Nyquist imaginary parts are round-off.
                        line[0].im = 0.0;
                        if nz % 2 == 0 {
                            line[nzc - 1].im = 0.0;
                        }
                        let o = &mut out[(t * ny + iy) * nz..(t * ny + iy + 1) * nz];
                        c2r.process_with_scratch(line, o, scratch).expect("c2r lengths");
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
