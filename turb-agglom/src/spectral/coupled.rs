//! The particles' side of the spectral solver (docs/methods.md §2, §3): the
//! [`Coupling`] a particle system implements, and the first stage of a step
//! with particles — u and ω on the shifted grid, `Du/Dt` there, the
//! exchange, and the spectrum of the particles' body force.
use super::fft3::C64;
use super::kernels::{cross, form_u_omega, max_abs, nan_max, ptrs, PtrF};
use super::ns::{kept, SpectralNs};
use rayon::prelude::*;

/// What the particles do to the fluid: called once per step, at the first
/// RK stage, with u and ω on the grid shifted by `shift` (node j at
/// `j Δx + shift`).
pub trait Coupling {
    /// Sample u, ω and (when [`Coupling::needs_acceleration`] and the
    /// solver tracks it, [`SpectralNs::track_acceleration`]) the fluid
    /// acceleration `Du/Dt` at the particles and advance them over `dt`.
    fn sample_and_advance(&mut self, shift: [f64; 3], u: [&[f64]; 3], w: [&[f64]; 3], accel: Option<[&[f64]; 3]>, dt: f64) -> Result<(), String>;
    /// Whether the particles' forces need `Du/Dt` (pressure gradient, added mass).
    fn needs_acceleration(&self) -> bool {
        false
    }
    /// Write the body force per unit mass on the shifted grid into `out`;
    /// false: no force (one-way coupling).
    fn spread(&mut self, out: [&mut [f64]; 3]) -> bool;
    /// The body force per unit mass on the shifted grid as a source of
    /// grid rows for its forward transforms (the spreading then runs
    /// inside their x-slab pass and the field is never stored; the same
    /// values as [`Coupling::spread`] writes). None: the solver calls
    /// [`Coupling::spread`] instead.
    fn force_rows(&mut self) -> Option<dem::coupling::PlaneRows<'_, 3>> {
        None
    }
}

impl SpectralNs {
    /// Stage step 2 of the first stage of a step with particles: u and ω
    /// on the grid (the same slab pass, writing `phys`), the CFL Δt, the
    /// particle–fluid exchange and the spectrum of its body force
    /// ([`SpectralNs::body_force_spectrum`]), then the forward z–y passes
    /// of u × ω from the grid fields.
    pub(super) fn nonlinear_with_particles(&mut self, shift: [f64; 3], cp: &mut dyn Coupling, t1: std::time::Instant) -> Result<(), String> {
        let n = self.p.n;
        let line_kept = &self.line_kept;
        let form = |kz: usize, x: [&[C64]; 5], out: [&mut [C64]; 6]| form_u_omega(n, kz, x, out);
        let ph: [PtrF; 6] = std::array::from_fn(|c| PtrF(self.phys[c].as_mut_ptr()));
        let [w0, w1, w2, w3, w4] = &self.wk;
        self.fft.inverse_forward_slabs::<5, 6, 0>([w0, w1, w2, w3, w4], Some(line_kept), form, |ix, iy0, lines, []| {
            let o = (ix * n + iy0) * n;
            for (p, l) in ph.iter().zip(lines) {
                // SAFETY: each call writes only its own z lines of the grid fields.
                unsafe { std::slice::from_raw_parts_mut(p.0.add(o), l.len()) }.copy_from_slice(l);
            }
        });
        let t2 = std::time::Instant::now();
        self.profile.slabs += (t2 - t1).as_secs_f64();
        for c in 0..3 {
            self.max_speed[c] = self.phys[c].par_chunks(4096).map(max_abs).reduce(|| 0.0, nan_max);
        }
        self.dt = self.cfl_dt()?;
        let tp = std::time::Instant::now();
        self.profile.cfl += (tp - t2).as_secs_f64();
        if cp.needs_acceleration() {
            self.acceleration_on_grid();
        }
        self.profile.acceleration += tp.elapsed().as_secs_f64();
        let [u0, u1, u2, w0, w1, w2] = &self.phys;
        let accel = match &self.dudt {
            Some(d) if cp.needs_acceleration() => Some([d.accel[0].as_slice(), &d.accel[1], &d.accel[2]]),
            _ => None,
        };
        cp.sample_and_advance(shift, [u0, u1, u2], [w0, w1, w2], accel, self.dt)?;
        if let Some(rows) = cp.force_rows() {
            self.body_force_spectrum(Some(&rows));
        } else {
            if self.fphys[0].is_empty() {
                let lp = self.fft.physical_len();
                self.fphys = std::array::from_fn(|_| dem::mem::field_vec(lp, 0.0));
            }
            let [f0, f1, f2] = &mut self.fphys;
            if cp.spread([f0, f1, f2]) {
                self.body_force_spectrum(None);
            }
        }
        self.profile.particles += tp.elapsed().as_secs_f64();
        let t4 = std::time::Instant::now();
        let ph6 = &self.phys;
        self.fft.forward_slabs::<3>(Some(&self.line_kept), |ix, iy0, [x, y, z]| {
            let o = (ix * n + iy0) * n;
            let r = o..o + x.len();
            let [a0, a1, a2, b0, b1, b2] = ph6;
            cross(&a0[r.clone()], &a1[r.clone()], &a2[r.clone()], &b0[r.clone()], &b1[r.clone()], &b2[r], x, y, z);
        });
        self.profile.slabs += t4.elapsed().as_secs_f64();
        Ok(())
    }

    /// `Du/Dt` on the first stage's shifted grid (phase factors set):
    /// `∂u/∂t = (ûⁿ − ûⁿ⁻¹)/Δtₙ₋₁` ([`TimeDerivative`]) through three
    /// inverse transforms, plus `(u·∇)u` from the grid velocity in `phys`.
    /// Nothing without [`SpectralNs::track_acceleration`].
    pub(super) fn acceleration_on_grid(&mut self) {
        let Some(d) = &mut self.dudt else { return };
        let n = self.p.n;
        {
            let (phase, line_kept, prev, u_hat) = (&self.phase, &self.line_kept, &d.prev, &self.u_hat);
            let inv = if d.dt_prev > 0.0 { 1.0 / d.dt_prev } else { 0.0 };
            let [w0, w1, w2, ..] = &mut self.wk;
            self.fft.inverse_x_with::<3>([w0, w1, w2], |kz, ky, lines| {
                if !line_kept[kz * n + ky] {
                    return false;
                }
                let pyz = phase[1][ky] * phase[2][kz];
                let base = (kz * n + ky) * n;
                for kx in 0..n {
                    let ph = phase[0][kx] * pyz;
                    for c in 0..3 {
                        lines[c][kx] = (u_hat[c][base + kx] - prev[c][base + kx]) * inv * ph;
                    }
                }
                true
            });
        }
        for c in 0..3 {
            self.fft.inverse_yz(&self.wk[c], &mut d.accel[c]);
        }
        let g = dem::grid::UniformGrid::periodic_cube(n, 2.0 * std::f64::consts::PI);
        let [a0, a1, a2] = &mut d.accel;
        dem::coupling::accel::add_convective(&g, [&self.phys[0], &self.phys[1], &self.phys[2]], [a0, a1, a2]);
    }

    /// The spectrum of the particles' body force on the stage's shifted
    /// grid — from `rows` ([`Coupling::force_rows`]), else from `fphys` —
    /// into `fp_hat`: normalised, unshifted and truncated to the kept
    /// modes; the solver holds it over the step (`fp_on`). Timed in
    /// `profile.force_spectrum`.
    pub(super) fn body_force_spectrum(&mut self, rows: Option<&dem::coupling::PlaneRows<'_, 3>>) {
        let tf = std::time::Instant::now();
        self.fp_on = true;
        let n = self.p.n;
        let pl = n * n;
        let inv_n3 = 1.0 / self.fft.physical_len() as f64;
        let (dealias, line_kept) = (self.p.dealias, &self.line_kept);
        let (fph, phase) = (&self.fphys, &self.phase);
        let fp = ptrs(&mut self.fp_hat);
        self.fft.forward_with::<3>(
            Some(line_kept),
            |ix, iy0, lines| match rows {
                Some(r) => r.rows(ix, iy0, lines),
                None => {
                    let o = (ix * n + iy0) * n;
                    for (c, l) in lines.into_iter().enumerate() {
                        l.copy_from_slice(&fph[c][o..o + l.len()]);
                    }
                }
            },
            |kz, planes| {
                for ky in (0..n).filter(|&ky| line_kept[kz * n + ky]) {
                    let pyz = (phase[1][ky] * phase[2][kz]).conj() * inv_n3;
                    for kx in 0..n {
                        let (m, q) = (kz * pl + ky * n + kx, ky * n + kx);
                        let keep = kept(n, dealias, kx, ky, kz);
                        let ph = phase[0][kx].conj() * pyz;
                        for c in 0..3 {
                            // SAFETY: each call writes only its own kz plane.
                            unsafe { fp[c].set(m, if keep { planes[c][q] * ph } else { C64::default() }) };
                        }
                    }
                }
            },
        );
        self.profile.force_spectrum += tf.elapsed().as_secs_f64();
    }
}
