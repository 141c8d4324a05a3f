//! Pseudo-spectral Navier–Stokes in the periodic box [0, 2π)³
//! (docs/methods.md §2).
//!
//! Rotational form `∂u/∂t = P[u × ω + f] − ν k² u` for the Fourier
//! coefficients `û(k)` (`P` the projection onto divergence-free fields,
//! `f` the forcing plus the particles' body force); the pressure never
//! appears. Time stepping: classical RK4 with the exact integrating factor
//! `e^{−ν k² t}` for viscosity (or explicit viscosity, for the spectralDNS
//! regression), Δt from a CFL condition or fixed.
//!
//! **Dealiasing.** Either the 2/3 rule (keep `|k_i| ≤ ⌊(N−1)/3⌋`, exact
//! for the quadratic term) or phase shifting with spherical truncation at
//! `|k| ≤ √2 N/3`: the nonlinear term of RK stages 1 and 3 is evaluated on
//! the grid shifted by a random `s` (new every step), that of stages 2 and 4
//! on the grid shifted by `s + Δ/2 (1, 1, 1)`. RK4's weights give both
//! shifts the same total weight 1/2 in the update (1/6 + 1/3 each), and
//! the aliases that wrap an odd number of directions change sign between
//! the two shifts, so they cancel to the order of the stage differences
//! (Rogallo 1981's scheme, for RK4); the aliases that wrap two directions
//! cannot reach the sphere `|k| ≤ √2 N/3` (Patterson & Orszag 1971).
//!
//! **Forcing.** Constant energy injection in the band `0 < |k| ≤ k_f`:
//! `f̂ = P/(2 E_f) û` for the band's modes, `E_f` the band's energy, so
//! the injected power `Σ f̂·û*` is exactly `P` at every stage; the force
//! is parallel to the band's velocity, hence divergence-free and, for
//! isotropic turbulence, statistically isotropic.
//!
//! Normalisation: `û` are Fourier coefficients, `u(x) = Σ_k û(k) e^{ik·x}`,
//! so `E = ½⟨u·u⟩ = ½ Σ_k |û(k)|²` (Parseval). The spectrum holds the
//! Hermitian half `kz ≥ 0`; the kz = 0 plane counts once, the others twice.
use super::{forcing, projection, rk};
use super::coupled::Coupling;
use super::fft3::{wavenumber, Fft3, C64};
use super::kernels::{cross, form_u_omega, max_abs, nan_max, ptrs};
use rayon::prelude::*;
use std::sync::atomic::{AtomicU64, Ordering};

/// How aliasing errors of the quadratic term are removed.
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize, serde::Deserialize, schemars::JsonSchema)]
#[serde(rename_all = "snake_case")]
pub enum Dealias {
    /// Keep `|k_i| ≤ ⌊(N−1)/3⌋`.
    TwoThirds,
    /// Random phase shifts (two per step) and spherical truncation at √2 N/3.
    PhaseShift,
}

/// How viscosity is integrated.
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Viscous {
    /// Exact integrating factor `e^{−ν k² t}`.
    IntegratingFactor,
    /// `−ν k² û` in the RK right-hand side.
    Explicit,
}

/// Solver parameters.
#[derive(Clone, Copy, Debug)]
pub struct NsParams {
    pub n: usize,
    pub nu: f64,
    pub dealias: Dealias,
    pub viscous: Viscous,
    /// Energy injection rate P (0: unforced).
    pub power: f64,
    /// Forcing band radius k_f.
    pub k_force: f64,
    /// CFL number for `Δt = cfl / Σ_i (max|u_i| / Δx)`.
    pub cfl: f64,
    /// Largest Δt.
    pub dt_max: f64,
    /// Fixed Δt instead of the CFL condition.
    pub dt_fixed: Option<f64>,
    /// Seed of the phase shifts.
    pub seed: u64,
}

/// The box side.
pub const BOX: f64 = 2.0 * std::f64::consts::PI;

/// Number of spectral x lines `(kz, ky)`.
fn s_len(n: usize) -> usize {
    (n / 2 + 1) * n
}

/// Whether mode (kx, ky, kz) survives dealiasing on an N³ grid (no Nyquist
/// modes; the 2/3 rule's cube or the sphere of radius √2 N/3).
#[inline]
pub(super) fn kept(n: usize, dealias: Dealias, kx: usize, ky: usize, kz: usize) -> bool {
    let (a, b, c) = (wavenumber(kx, n).abs(), wavenumber(ky, n).abs(), kz as f64);
    if 2 * kx == n || 2 * ky == n || 2 * kz == n {
        return false;
    }
    match dealias {
        Dealias::TwoThirds => {
            let m = ((n - 1) / 3) as f64;
            a <= m && b <= m && c <= m
        }
        Dealias::PhaseShift => {
            let r = 2f64.sqrt() * n as f64 / 3.0;
            a * a + b * b + c * c <= r * r
        }
    }
}

pub struct SpectralNs {
    pub p: NsParams,
    pub fft: Fft3,
    /// Fourier coefficients of the velocity (the state).
    pub u_hat: [Vec<C64>; 3],
    /// Particle body force per unit mass, Fourier coefficients (held over a step).
    pub fp_hat: [Vec<C64>; 3],
    /// Physical work fields: u and ω on the shifted grid of the first stage
    /// of the last step with particles (the other stages keep no grid
    /// fields), and [`SpectralNs::diagonal_gradients`]' output; use
    /// [`SpectralNs::velocity`] for the physical velocity.
    pub phys: [Vec<f64>; 6],
    /// The particles' body force on the shifted grid (first stage), for a
    /// coupling without [`Coupling::force_rows`] (allocated on first use).
    pub(super) fphys: [Vec<f64>; 3],
    /// Whether the x line `(kz, ky)` holds any kept mode.
    pub(super) line_kept: Vec<bool>,
    acc: [Vec<C64>; 3],
    stage: [Vec<C64>; 3],
    pub(super) wk: [Vec<C64>; 5],
    /// Per axis, e^{−ν k_i² Δt/2} of the current step: their product is the
    /// half-step integrating factor e^{−ν k² Δt/2}.
    eh: [Vec<f64>; 3],
    /// Per-axis phase factors e^{i k s} of the current shift.
    pub(super) phase: [Vec<C64>; 3],
    /// Forcing band: spectral index and Hermitian weight.
    band: Vec<(usize, f64)>,
    pub time: f64,
    pub step: u64,
    /// Δt of the last step.
    pub dt: f64,
    /// Whether the particle force of the current step is non-zero.
    pub(super) fp_on: bool,
    /// Largest |u_i| on the grid at the last step's first stage.
    pub max_speed: [f64; 3],
    /// Cap on the CFL Δt of the current step ([`SpectralNs::advance_capped`]).
    dt_cap: f64,
    /// Per x slab, the bits of max |u_i| (the fused first stage).
    cfl_rows: Vec<[AtomicU64; 3]>,
    /// Wall time spent per part of the stages (for `make bench`).
    pub profile: StageProfile,
    /// `∂u/∂t` for the particles' `Du/Dt` (None: not tracked).
    pub dudt: Option<TimeDerivative>,
}

/// The time derivative of the velocity at the start of a step, for the
/// particles' `Du/Dt` (docs/methods.md §1.4): `(ûⁿ − ûⁿ⁻¹)/Δtₙ₋₁` from the last
/// two steps' coefficients (backward, first order; zero at the first
/// tracked step), formed while it is transformed onto the particles'
/// shifted grid at the first stage, where the convective term `(u·∇)u` is
/// added on the grid ([`dem::coupling::accel::add_convective`]).
pub struct TimeDerivative {
    /// `ûⁿ⁻¹` during a step's first stage (the state at the start of the
    /// last step), `ûⁿ` after it.
    pub prev: [Vec<C64>; 3],
    /// Δt of the last step (0: no last step yet).
    pub dt_prev: f64,
    /// `Du/Dt` on the shifted grid of the first stage.
    pub(super) accel: [Vec<f64>; 3],
}

/// Accumulated wall time (seconds) of the parts of the RK stages.
#[derive(Clone, Copy, Debug, Default)]
pub struct StageProfile {
    /// The x pass of the five inverse transforms, fused with forming the
    /// shifted û and i kx û_z, i kx û_y.
    pub inverse_x: f64,
    /// The inverse y–z passes, u × ω and the forward z–y passes (per slab
    /// without particles; through grid fields with them).
    pub slabs: f64,
    /// The CFL maximum over the grid fields (first stage with particles;
    /// without, it is part of `slabs`).
    pub cfl: f64,
    /// The particles (sampling, DEM, spreading, the force's transforms).
    pub particles: f64,
    /// Of `particles`: `Du/Dt` on the grid (the transforms of ∂u/∂t and
    /// the convective term).
    pub acceleration: f64,
    /// Of `particles`: the forward transforms of the body force.
    pub force_spectrum: f64,
    /// The forward x transforms, fused with the projection, forcing and
    /// the RK combination.
    pub planes: f64,
}

impl SpectralNs {
    pub fn new(p: NsParams) -> Self {
        let fft = Fft3::with_fields(p.n, 3);
        let (ls, lp) = (fft.spectral_len(), fft.physical_len());
        let z = || dem::mem::field_vec(ls, C64::default());
        let mut s = Self {
            p,
            u_hat: [z(), z(), z()],
            fp_hat: [z(), z(), z()],
            phys: std::array::from_fn(|_| dem::mem::field_vec(lp, 0.0)),
            fphys: std::array::from_fn(|_| Vec::new()),
            line_kept: vec![false; s_len(p.n)],
            acc: [z(), z(), z()],
            stage: [z(), z(), z()],
            wk: std::array::from_fn(|_| z()),
            eh: std::array::from_fn(|_| vec![1.0; p.n]),
            phase: std::array::from_fn(|_| vec![C64::new(1.0, 0.0); p.n]),
            band: Vec::new(),
            time: 0.0,
            step: 0,
            dt: 0.0,
            fp_on: false,
            max_speed: [0.0; 3],
            dt_cap: f64::INFINITY,
            cfl_rows: (0..p.n).map(|_| Default::default()).collect(),
            profile: StageProfile::default(),
            dudt: None,
            fft,
        };
        let n = p.n;
        for kz in 0..s.fft.nzc {
            for ky in 0..n {
                s.line_kept[kz * n + ky] = (0..n).any(|kx| s.kept(kx, ky, kz));
                for kx in 0..n {
                    let k2 = s.k2(kx, ky, kz);
                    if k2 > 0.0 && k2 <= p.k_force * p.k_force && s.kept(kx, ky, kz) {
                        s.band.push(((kz * n + ky) * n + kx, s.weight(kz)));
                    }
                }
            }
        }
        s
    }

    /// Grid spacing.
    pub fn dx(&self) -> f64 {
        BOX / self.p.n as f64
    }

    #[inline]
    pub(super) fn k2(&self, kx: usize, ky: usize, kz: usize) -> f64 {
        let n = self.p.n;
        let (a, b, c) = (wavenumber(kx, n), wavenumber(ky, n), kz as f64);
        a * a + b * b + c * c
    }

    /// Hermitian weight of a kz plane (kz = 0 and kz = N/2 once, others twice).
    #[inline]
    pub fn weight(&self, kz: usize) -> f64 {
        if kz == 0 || 2 * kz == self.p.n {
            1.0
        } else {
            2.0
        }
    }

    /// Largest kept wavenumber magnitude along an axis (2/3 rule) or the
    /// truncation radius (phase shift): the k_max of k_max η.
    pub fn k_max(&self) -> f64 {
        let n = self.p.n;
        match self.p.dealias {
            Dealias::TwoThirds => ((n - 1) / 3) as f64,
            Dealias::PhaseShift => 2f64.sqrt() * n as f64 / 3.0,
        }
    }

    /// Whether a mode survives dealiasing.
    #[inline]
    pub fn kept(&self, kx: usize, ky: usize, kz: usize) -> bool {
        kept(self.p.n, self.p.dealias, kx, ky, kz)
    }

    /// Set the velocity from physical fields (projected and truncated).
    pub fn set_velocity(&mut self, u: [&[f64]; 3]) {
        let inv = 1.0 / self.fft.physical_len() as f64;
        for c in 0..3 {
            self.fft.forward(u[c], &mut self.u_hat[c]);
            self.u_hat[c].iter_mut().for_each(|v| *v *= inv);
        }
        self.project_and_truncate();
    }

    /// Remove the divergent part and the modes dealiasing drops.
    pub fn project_and_truncate(&mut self) {
        let n = self.p.n;
        let pl = n * n;
        let u = ptrs(&mut self.u_hat);
        let this = &*self;
        (0..self.fft.nzc).into_par_iter().for_each(|kz| {
            for ky in 0..n {
                for kx in 0..n {
                    let m = kz * pl + ky * n + kx;
                    // SAFETY: each task writes only its own kz plane.
                    unsafe {
                        if !this.kept(kx, ky, kz) {
                            for c in 0..3 {
                                u[c].set(m, C64::default());
                            }
                            continue;
                        }
                        let k = [wavenumber(kx, n), wavenumber(ky, n), kz as f64];
                        let k2 = k[0] * k[0] + k[1] * k[1] + k[2] * k[2];
                        if k2 == 0.0 {
                            continue;
                        }
                        let v = [u[0].get(m), u[1].get(m), u[2].get(m)];
                        let kv = (v[0] * k[0] + v[1] * k[1] + v[2] * k[2]) / k2;
                        for c in 0..3 {
                            u[c].set(m, v[c] - kv * k[c]);
                        }
                    }
                }
            }
        });
    }

    /// The physical velocity into `out`.
    pub fn velocity(&mut self, out: &mut [Vec<f64>; 3]) {
        for c in 0..3 {
            self.fft.inverse(&self.u_hat[c], &mut out[c]);
        }
    }

    /// Fill `wk[0..3]` with `i k_c û_c` (no sum) and transform: the
    /// diagonal velocity gradients ∂u_c/∂x_c in `phys[0..3]`.
    pub fn diagonal_gradients(&mut self) -> [&[f64]; 3] {
        let n = self.p.n;
        for c in 0..3 {
            let (src, dst) = (&self.u_hat[c], &mut self.wk[c]);
            dst.par_chunks_mut(n * n).zip(src.par_chunks(n * n)).enumerate().for_each(|(kz, (d, s))| {
                for ky in 0..n {
                    for kx in 0..n {
                        let k = [wavenumber(kx, n), wavenumber(ky, n), kz as f64][c];
                        d[ky * n + kx] = s[ky * n + kx] * C64::new(0.0, k);
                    }
                }
            });
            self.fft.inverse(&self.wk[c], &mut self.phys[c]);
        }
        [&self.phys[0], &self.phys[1], &self.phys[2]]
    }

    /// Energy of the forcing band of `src`.
    fn band_energy(&self, src: &[Vec<C64>; 3]) -> f64 {
        self.band.iter().map(|&(m, w)| 0.5 * w * (src[0][m].norm_sqr() + src[1][m].norm_sqr() + src[2][m].norm_sqr())).sum()
    }

    fn set_phase(&mut self, s: [f64; 3]) {
        let n = self.p.n;
        for a in 0..3 {
            for i in 0..n {
                let (sn, cs) = (wavenumber(i, n) * s[a]).sin_cos();
                self.phase[a][i] = C64::new(cs, sn);
            }
        }
    }

    /// The two grid shifts of a step.
    fn shifts(&self) -> [[f64; 3]; 2] {
        match self.p.dealias {
            Dealias::TwoThirds => [[0.0; 3]; 2],
            Dealias::PhaseShift => {
                let mut r = dem::rng::Rng::new(self.p.seed ^ self.step.wrapping_mul(0x9E37_79B9_7F4A_7C15).wrapping_add(0x632B_E59B_D9B4_E019));
                let dx = self.dx();
                let s = [r.uniform() * dx, r.uniform() * dx, r.uniform() * dx];
                [s, [s[0] + 0.5 * dx, s[1] + 0.5 * dx, s[2] + 0.5 * dx]]
            }
        }
    }

    /// Keep `∂u/∂t` from now on, so a coupling that asks for it gets
    /// `Du/Dt` ([`TimeDerivative`]; the first step after this has ∂u/∂t = 0).
    pub fn track_acceleration(&mut self) {
        if self.dudt.is_none() {
            let (ls, lp) = (self.fft.spectral_len(), self.fft.physical_len());
            let z = || dem::mem::field_vec(ls, C64::default());
            self.dudt = Some(TimeDerivative { prev: [z(), z(), z()], dt_prev: 0.0, accel: std::array::from_fn(|_| dem::mem::field_vec(lp, 0.0)) });
        }
    }

    /// One RK4 step. `coupling` (if any) is called at the first stage.
    pub fn advance(&mut self, coupling: Option<&mut dyn Coupling>) -> Result<(), String> {
        self.advance_capped(f64::INFINITY, coupling)
    }

    /// One RK4 step whose CFL Δt is at most `dt_cap` as well as `dt_max`
    /// (a run ending at a given time caps the last steps by what is left).
    pub fn advance_capped(&mut self, dt_cap: f64, mut coupling: Option<&mut dyn Coupling>) -> Result<(), String> {
        self.dt_cap = dt_cap;
        let shifts = self.shifts();
        for s in 0..4 {
            let c = if s == 0 { coupling.take() } else { None };
            self.stage(s, shifts[s % 2], c)?;
            if s == 0 {
                // The first stage used ûⁿ⁻¹ (û stays ûⁿ until the last stage).
                if let Some(d) = &mut self.dudt {
                    for (p, u) in d.prev.iter_mut().zip(&self.u_hat) {
                        p.copy_from_slice(u);
                    }
                }
            }
        }
        if let Some(d) = &mut self.dudt {
            d.dt_prev = self.dt;
        }
        self.time += self.dt;
        self.step += 1;
        Ok(())
    }

    /// Δt of the step from the CFL maximum of its first stage (or the
    /// fixed Δt); an error if the velocity is not finite (docs/methods.md §2).
    pub(super) fn cfl_dt(&self) -> Result<f64, String> {
        if let Some(c) = (0..3).find(|&c| !self.max_speed[c].is_finite()) {
            return Err(format!("velocity component {c} is not finite at step {}, t = {:.5}", self.step, self.time));
        }
        Ok(match self.p.dt_fixed {
            Some(dt) => dt,
            None => {
                let rate: f64 = self.max_speed.iter().sum::<f64>() / self.dx();
                if rate > 0.0 {
                    (self.p.cfl / rate).min(self.p.dt_max).min(self.dt_cap)
                } else {
                    self.p.dt_max.min(self.dt_cap)
                }
            }
        })
    }

    /// Stage `s` of RK4: evaluate the right-hand side at the stage input
    /// (û for s = 0, the stage array otherwise) and combine, in three
    /// fused passes over the spectra: (1) the x pass of five inverse
    /// transforms, the shifted û and i kx û_z, i kx û_y formed line by
    /// line inside it; (2) per x slab, ω̂ = i k × û formed row by row from
    /// those five (the ky and kz factors commute with the x transforms),
    /// the six inverse y–z passes, u × ω on the grid lines and
    /// the forward z–y passes, with no grid field stored (the first stage
    /// of a step with particles instead writes u and ω to `phys` for the
    /// particles and transforms u × ω from there); (3) the forward x
    /// transforms with projection, forcing and the RK combination done
    /// plane by plane. Only lines holding kept modes are transformed.
    fn stage(&mut self, s: usize, shift: [f64; 3], coupling: Option<&mut dyn Coupling>) -> Result<(), String> {
        let n = self.p.n;
        let pl = n * n;
        let t0 = std::time::Instant::now();
        self.set_phase(shift);
        // 1. Shifted û, i kx û_z and i kx û_y: the x pass.
        {
            let src = if s == 0 { ptrs(&mut self.u_hat) } else { ptrs(&mut self.stage) };
            let (phase, line_kept) = (&self.phase, &self.line_kept);
            let [w0, w1, w2, w3, w4] = &mut self.wk;
            self.fft.inverse_x_with::<5>([w0, w1, w2, w3, w4], |kz, ky, lines| {
                if !line_kept[kz * n + ky] {
                    return false;
                }
                let pyz = phase[1][ky] * phase[2][kz];
                let base = (kz * n + ky) * n;
                for kx in 0..n {
                    let m = base + kx;
                    let ikx = C64::new(0.0, wavenumber(kx, n));
                    let ph = phase[0][kx] * pyz;
                    // SAFETY: the source arrays are only read during the pass.
                    let u = unsafe { [src[0].get(m) * ph, src[1].get(m) * ph, src[2].get(m) * ph] };
                    lines[0][kx] = u[0];
                    lines[1][kx] = u[1];
                    lines[2][kx] = u[2];
                    lines[3][kx] = ikx * u[2];
                    lines[4][kx] = ikx * u[1];
                }
                true
            });
        }
        let t1 = std::time::Instant::now();
        self.profile.inverse_x += (t1 - t0).as_secs_f64();
        let first = s == 0;
        if first {
            self.fp_on = false;
        }
        // 2. u × ω. Without particles to sample: the y–z inverse, u × ω and
        // the z–y forward slab by slab (no grid fields), with the CFL
        // maximum of the first stage taken from the slabs' u lines.
        // Otherwise u and ω on the grid, Δt, the particles and their
        // force, then the forward z–y passes of u × ω from the grid.
        match coupling {
            None => self.nonlinear_fused(first, t1)?,
            // Only the first stage gets the particles.
            Some(cp) => self.nonlinear_with_particles(shift, cp, t1)?,
        }
        let inv_n3 = 1.0 / self.fft.physical_len() as f64;
        let (dealias, line_kept) = (self.p.dealias, &self.line_kept);
        let t3 = std::time::Instant::now();
        // 3. The forward x transforms, the right-hand side and the RK combination.
        let src_is_state = s == 0;
        let coef = if self.p.power > 0.0 {
            forcing::coefficient(self.p.power, if src_is_state { self.band_energy(&self.u_hat) } else { self.band_energy(&self.stage) })
        } else {
            0.0
        };
        let kf2 = self.p.k_force * self.p.k_force;
        let h = self.dt;
        let nu = self.p.nu;
        let explicit = self.p.viscous == Viscous::Explicit;
        let fp_on = self.fp_on;
        let u0 = ptrs(&mut self.u_hat);
        let st = ptrs(&mut self.stage);
        let acc = ptrs(&mut self.acc);
        let fp = ptrs(&mut self.fp_hat);
        if s == 0 {
            for a in 0..3 {
                for i in 0..n {
                    let k = wavenumber(i, n);
                    self.eh[a][i] = if explicit { 1.0 } else { (-0.5 * nu * k * k * h).exp() };
                }
            }
        }
        let (eh, phase) = (&self.eh, &self.phase);
        self.fft.forward_planes::<3>(
            Some(line_kept),
            |kz, wk| {
                // Lines without kept modes stay zero in every array (they start so).
                for ky in (0..n).filter(|&ky| line_kept[kz * n + ky]) {
                    let pyz = (phase[1][ky] * phase[2][kz]).conj();
                    for kx in 0..n {
                        let m = kz * pl + ky * n + kx;
                        let q = ky * n + kx;
                        // SAFETY: each call reads and writes only its own kz plane.
                        unsafe {
                            if !kept(n, dealias, kx, ky, kz) {
                                for c in 0..3 {
                                    st[c].set(m, C64::default());
                                    if s == 0 {
                                        acc[c].set(m, C64::default());
                                    }
                                }
                                continue;
                            }
                            let k = [wavenumber(kx, n), wavenumber(ky, n), kz as f64];
                            let k2 = k[0] * k[0] + k[1] * k[1] + k[2] * k[2];
                            let ph = phase[0][kx].conj() * pyz * inv_n3;
                            // The stage input is read only where the forcing or explicit viscosity needs it.
                            let inp = || if src_is_state { [u0[0].get(m), u0[1].get(m), u0[2].get(m)] } else { [st[0].get(m), st[1].get(m), st[2].get(m)] };
                            let mut r = [wk[0][q] * ph, wk[1][q] * ph, wk[2][q] * ph];
                            if fp_on {
                                for c in 0..3 {
                                    r[c] += fp[c].get(m);
                                }
                            }
                            if k2 > 0.0 {
                                projection::project(&mut r, &k, k2);
                            }
                            if forcing::forced(k2, kf2) {
                                let inp = inp();
                                for c in 0..3 {
                                    r[c] += inp[c] * coef;
                                }
                            }
                            if explicit {
                                let inp = inp();
                                for c in 0..3 {
                                    r[c] -= inp[c] * (nu * k2);
                                }
                            }
                            let e = eh[0][kx] * eh[1][ky] * eh[2][kz];
                            for c in 0..3 {
                                match s {
                                    0 => {
                                        let (a, i) = rk::first(u0[c].get(m), r[c], e, h);
                                        acc[c].set(m, a);
                                        st[c].set(m, i);
                                    }
                                    1 | 2 => {
                                        let (a, i) = rk::middle(s, u0[c].get(m), acc[c].get(m), r[c], e, h);
                                        acc[c].set(m, a);
                                        st[c].set(m, i);
                                    }
                                    _ => u0[c].set(m, rk::last(acc[c].get(m), r[c], h)),
                                }
                            }
                        }
                    }
                }
            },
        );
        self.profile.planes += t3.elapsed().as_secs_f64();
        Ok(())
    }

    /// Stage step 2 without particles to sample: per x slab, the y–z
    /// inverse, u × ω on the grid lines and the z–y forward, with no grid
    /// field stored; the first stage takes the CFL maximum (and Δt) from the
    /// slabs' u lines.
    fn nonlinear_fused(&mut self, first: bool, t1: std::time::Instant) -> Result<(), String> {
        let n = self.p.n;
        let line_kept = &self.line_kept;
        let form = |kz: usize, x: [&[C64]; 5], out: [&mut [C64]; 6]| form_u_omega(n, kz, x, out);
        let rows = &self.cfl_rows;
        if first {
            rows.iter().flatten().for_each(|r| r.store(0, Ordering::Relaxed));
        }
        let [w0, w1, w2, w3, w4] = &self.wk;
        self.fft.inverse_forward_slabs::<5, 6, 3>([w0, w1, w2, w3, w4], Some(line_kept), form, |ix, _, [a0, a1, a2, b0, b1, b2], [x, y, z]| {
            cross(a0, a1, a2, b0, b1, b2, x, y, z);
            if first {
                for (r, a) in rows[ix].iter().zip([a0, a1, a2]) {
                    // |u| bit patterns order as the values; a NaN's are above all.
                    r.fetch_max(max_abs(a).to_bits(), Ordering::Relaxed);
                }
            }
        });
        if first {
            for c in 0..3 {
                self.max_speed[c] = rows.iter().map(|r| f64::from_bits(r[c].load(Ordering::Relaxed))).fold(0.0, nan_max);
            }
            self.dt = self.cfl_dt()?;
        }
        self.profile.slabs += t1.elapsed().as_secs_f64();
        Ok(())
    }

}

#[cfg(test)]
mod tests {
    use super::*;

    /// Particles that neither move nor push: the step takes the path
    /// through grid fields at its first stage.
    struct Inert;
    impl Coupling for Inert {
        fn sample_and_advance(&mut self, _: [f64; 3], _: [&[f64]; 3], _: [&[f64]; 3], _: Option<[&[f64]; 3]>, _: f64) -> Result<(), String> {
            Ok(())
        }
        fn spread(&mut self, _: [&mut [f64]; 3]) -> bool {
            false
        }
    }

    /// Records the largest error of the `Du/Dt` it is given against the
    /// decaying Taylor–Green vortex `u = F(t) (sin x cos y, −cos x sin y, 0)`,
    /// `F = e^{−2νt}`, for which `Du/Dt = −2ν u + F² (½ sin 2x, ½ sin 2y, 0)`
    /// (the convective term is a pure gradient, so the vortex stays exact).
    struct TaylorGreenCheck {
        nu: f64,
        n: usize,
        t: f64,
        got: Option<f64>,
        scale: f64,
    }
    impl Coupling for TaylorGreenCheck {
        fn sample_and_advance(&mut self, shift: [f64; 3], _: [&[f64]; 3], _: [&[f64]; 3], accel: Option<[&[f64]; 3]>, _: f64) -> Result<(), String> {
            let a = accel.expect("Du/Dt is given when asked for");
            let (n, h) = (self.n, BOX / self.n as f64);
            let f = (-2.0 * self.nu * self.t).exp();
            let (mut err, mut scale) = (0.0f64, 0.0f64);
            for ix in 0..n {
                for iy in 0..n {
                    for iz in 0..n {
                        let (x, y) = (ix as f64 * h + shift[0], iy as f64 * h + shift[1]);
                        let u = [f * x.sin() * y.cos(), -f * x.cos() * y.sin(), 0.0];
                        let want = [-2.0 * self.nu * u[0] + f * f * 0.5 * (2.0 * x).sin(), -2.0 * self.nu * u[1] + f * f * 0.5 * (2.0 * y).sin(), 0.0];
                        let k = (ix * n + iy) * n + iz;
                        for c in 0..3 {
                            err = err.max((a[c][k] - want[c]).abs());
                            scale = scale.max(want[c].abs());
                        }
                    }
                }
            }
            self.got = Some(err);
            self.scale = scale;
            Ok(())
        }
        fn spread(&mut self, _: [&mut [f64]; 3]) -> bool {
            false
        }
        fn needs_acceleration(&self) -> bool {
            true
        }
    }

    /// docs/methods.md §1.4: the fluid acceleration stage 1 gives the particles, on
    /// the phase-shifted grid, against the closed form of the decaying
    /// Taylor–Green vortex: second order in space (the convective term's
    /// centred differences), the time derivative from the last two steps.
    #[test]
    fn fluid_acceleration_of_the_taylor_green_vortex() {
        let run = |n: usize| {
            let nu = 0.1;
            let p = NsParams { n, nu, dealias: Dealias::PhaseShift, viscous: Viscous::IntegratingFactor, power: 0.0, k_force: 1.5, cfl: 0.5, dt_max: 0.005, dt_fixed: Some(0.005), seed: 2 };
            let mut ns = SpectralNs::new(p);
            let h = BOX / n as f64;
            let field = |f: &dyn Fn(f64, f64) -> f64| -> Vec<f64> { (0..n * n * n).map(|k| f((k / (n * n)) as f64 * h, ((k / n) % n) as f64 * h)).collect() };
            let (u, v, w) = (field(&|x, y| x.sin() * y.cos()), field(&|x, y| -x.cos() * y.sin()), vec![0.0; n * n * n]);
            ns.set_velocity([&u, &v, &w]);
            ns.track_acceleration();
            ns.advance(None).unwrap();
            let mut check = TaylorGreenCheck { nu, n, t: ns.time, got: None, scale: 0.0 };
            ns.advance(Some(&mut check)).unwrap();
            (check.got.unwrap(), check.scale)
        };
        let (e16, s16) = run(16);
        let (e32, _) = run(32);
        println!("Du/Dt of the Taylor–Green vortex: max error 16³ {e16:.3e}, 32³ {e32:.3e} (max |Du/Dt| {s16:.3})");
        assert!(e16 / e32 > 3.5, "second order: {e16} → {e32}");
        assert!(e32 < 0.02 * s16, "{e32} against {s16}");
    }

    #[test]
    fn the_slab_by_slab_stage_and_the_grid_field_stage_give_bitwise_the_same_step() {
        let p = NsParams { n: 16, nu: 0.02, dealias: Dealias::PhaseShift, viscous: Viscous::IntegratingFactor, power: 1.0, k_force: 2.5, cfl: 0.5, dt_max: 0.05, dt_fixed: None, seed: 3 };
        let (mut a, mut b) = (SpectralNs::new(p), SpectralNs::new(p));
        crate::turbulence::random_field(&mut a, 1.0, 3.0, 7);
        crate::turbulence::random_field(&mut b, 1.0, 3.0, 7);
        for _ in 0..3 {
            a.advance(None).unwrap();
            b.advance(Some(&mut Inert)).unwrap();
            assert_eq!(a.dt, b.dt, "the CFL maximum from the slabs and from the grid");
            assert_eq!(a.u_hat, b.u_hat);
        }
        assert!(a.dt > 0.0 && a.dt < p.dt_max, "a CFL-limited step: {}", a.dt);
    }

    #[test]
    fn max_abs_is_the_largest_magnitude_and_nan_anywhere_gives_nan() {
        let v: Vec<f64> = (0..23).map(|i| ((i * 7919) % 31) as f64 - 15.5).collect();
        let want = v.iter().fold(0.0f64, |m, w| m.max(w.abs()));
        assert_eq!(max_abs(&v), want);
        // A NaN in any lane or in the remainder.
        for at in 0..v.len() {
            let mut w = v.clone();
            w[at] = f64::NAN;
            assert!(max_abs(&w).is_nan(), "NaN at {at} missed");
        }
        let mut w = v.clone();
        w[5] = f64::NEG_INFINITY;
        assert_eq!(max_abs(&w), f64::INFINITY);
        assert_eq!(max_abs(&[]), 0.0);
    }
}
