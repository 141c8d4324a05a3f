//! The fractional-step shear-flow solver (docs/methods.md §4).
//!
//! Per Rai–Moin RK3 substep k (γ = 8/15, 5/12, 3/4; ζ = 0, −17/60, −5/12;
//! α_k = (γ_k + ζ_k)/2):
//! 1. `ũ = u + Δt [2α ν ∇²u − 2α ∇p − γ H − ζ H_old]`, `H = (u·∇)u − F_p`;
//! 2. `(1 − α ν Δt ∇²) u* = ũ − α ν Δt ∇²u` (Helmholtz, exact);
//! 3. `∇·∇φ = ∇·u*/(2αΔt)` (div-of-grad, exact; see `solvers`);
//! 4. `u = u* − 2αΔt ∇φ`;  5. `p = p + φ − α ν Δt ∇²φ`.
//!
//! After the three substeps the 10th-order filter is applied to each
//! velocity component with `q = 0.05`. Walls at y = ∓2 move with
//! `u = ∓U_w`; x and z are periodic.
use crate::fft::{Transform2D, C64};
use crate::operators::{add_pressure_correction, convective, divergence, divergence_scaled, filter_blend, helmholtz_jacobi_sweep, jacobi_contraction, rk_rhs, subtract_gradient, FusedHelmholtz, ShearGrid};
use crate::solvers::{helmholtz, Projection};

/// RK3 coefficients γ_k.
pub const GAMMA: [f64; 3] = [8.0 / 15.0, 5.0 / 12.0, 3.0 / 4.0];
/// RK3 coefficients ζ_k.
pub const ZETA: [f64; 3] = [0.0, -17.0 / 60.0, -5.0 / 12.0];

/// α_k = (γ_k + ζ_k)/2.
pub fn alpha(k: usize) -> f64 {
    0.5 * (GAMMA[k] + ZETA[k])
}

/// Use Jacobi sweeps for the Helmholtz solves below this contraction factor.
const JACOBI_MAX_CONTRACTION: f64 = 0.05;
/// Relative accuracy of the Jacobi Helmholtz solves.
const JACOBI_TOLERANCE: f64 = 1e-13;
/// Upper bound on Jacobi sweeps (at ρ < 0.05, 12 sweeps reach 1e-15 from any start).
const MAX_JACOBI_SWEEPS: usize = 16;
/// Jacobi sweeps fused with the right-hand side in one pass (the study at
/// 128³ needs 2–3 from the first iterate; more are done one at a time).
const FUSED_SWEEPS: usize = 3;

/// Flow parameters (docs/methods.md §4); every field defaults to the study's value.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct FlowParams {
    /// Kinematic viscosity ν (the study: 0.0003).
    pub nu: f64,
    /// Fixed time step Δt (the study: 0.005).
    pub dt: f64,
    /// Speed of the top wall (y = +2); the bottom wall moves at −wall_speed (the study: 1, S = 0.5).
    pub wall_speed: f64,
    /// Filter blending factor q (0 disables the filter; the study: 0.05).
    pub filter_q: f64,
}

impl Default for FlowParams {
    fn default() -> Self {
        Self::study()
    }
}

impl FlowParams {
    /// The study: ν = 0.0003, Δt = 0.005, walls at ±1 (S = 0.5), q = 0.05.
    pub fn study() -> Self {
        Self { nu: STUDY_NU, dt: STUDY_DT, wall_speed: 1.0, filter_q: 0.05 }
    }

    /// Shear rate S = 2 U_w / L_y.
    pub fn shear_rate(&self) -> f64 {
        self.wall_speed / ShearGrid::HALF
    }
}

/// The study's kinematic viscosity.
pub const STUDY_NU: f64 = 0.0003;
/// The study's time step.
pub const STUDY_DT: f64 = 0.005;

/// Velocity, pressure and the work arrays of one solver.
pub struct FlowSolver {
    pub g: ShearGrid,
    pub params: FlowParams,
    pub u: [Vec<f64>; 3],
    pub p: Vec<f64>,
    pub time: f64,
    pub step: u64,
    /// Body force per unit mass (the particles' reaction, docs/methods.md §3).
    pub body_force: [Vec<f64>; 3],
    /// Jacobi sweeps done so far (diagnostics).
    pub jacobi_sweeps: u64,
    /// Helmholtz solves that needed sweeps beyond the fused ones (diagnostics).
    pub extra_sweep_solves: u64,
    h_old: [Vec<f64>; 3],
    h: [Vec<f64>; 3],
    work: [Vec<f64>; 3],
    lap: Vec<f64>,
    phi: Vec<f64>,
    spec: Vec<C64>,
    fft: Transform2D,
    proj: Projection,
    fused: FusedHelmholtz,
}

impl FlowSolver {
    /// A solver with the fluid at rest inside moving walls.
    pub fn new(g: ShearGrid, params: FlowParams) -> Self {
        let n = g.len();
        let fft = Transform2D::new(g.nx, g.ny, g.nz);
        let proj = Projection::new(g, &fft);
        let z = || dem::mem::field_vec(n, 0.0);
        let mut s = Self {
            g,
            params,
            u: [z(), z(), z()],
            p: z(),
            time: 0.0,
            step: 0,
            body_force: [z(), z(), z()],
            jacobi_sweeps: 0,
            extra_sweep_solves: 0,
            h_old: [z(), z(), z()],
            h: [z(), z(), z()],
            work: [z(), z(), z()],
            lap: z(),
            phi: z(),
            spec: dem::mem::field_vec(fft.spectral_len(), C64::default()),
            fft,
            proj,
            fused: FusedHelmholtz::new(g, FUSED_SWEEPS),
        };
        s.apply_wall_values();
        s
    }

    /// The state the throughput bench and the profiling example time: the
    /// Couette flow on `g` at the study's parameters with v perturbed by up
    /// to 5e-4 (so the convective term is not zero), after one step.
    pub fn perturbed_couette(g: ShearGrid) -> Self {
        let mut s = Self::new(g, FlowParams::study());
        s.set_couette();
        for k in 0..g.len() {
            s.u[1][k] += 1e-3 * ((k % 97) as f64 / 97.0 - 0.5);
        }
        s.apply_wall_values();
        s.advance();
        s
    }

    /// Set the linear Couette profile `u = S y` (the study's initial state).
    pub fn set_couette(&mut self) {
        let g = self.g;
        let s = self.params.shear_rate();
        for ix in 0..g.nx {
            for iy in 0..g.ny {
                for iz in 0..g.nz {
                    let n = g.idx(ix, iy, iz);
                    self.u[0][n] = s * g.y(iy);
                    self.u[1][n] = 0.0;
                    self.u[2][n] = 0.0;
                }
            }
        }
        self.apply_wall_values();
    }

    /// Impose the wall velocities on the wall rows.
    pub fn apply_wall_values(&mut self) {
        let g = self.g;
        let uw = self.params.wall_speed;
        for ix in 0..g.nx {
            for iz in 0..g.nz {
                for (iy, val) in [(0, -uw), (g.ny - 1, uw)] {
                    let n = g.idx(ix, iy, iz);
                    self.u[0][n] = val;
                    self.u[1][n] = 0.0;
                    self.u[2][n] = 0.0;
                }
            }
        }
    }

    /// One full time step (three RK3 substeps and the filter).
    pub fn advance(&mut self) {
        for k in 0..3 {
            self.substep(k);
        }
        if self.params.filter_q > 0.0 {
            let g = self.g;
            let q = self.params.filter_q;
            let [t1, _, _] = &mut self.work;
            for c in 0..3 {
                filter_blend(&g, &mut self.u[c], q, t1);
            }
        }
        self.time += self.params.dt;
        self.step += 1;
    }

    fn substep(&mut self, k: usize) {
        let g = self.g;
        let FlowParams { nu, dt, .. } = self.params;
        let a = alpha(k);
        let (gam, zet) = (GAMMA[k], ZETA[k]);
        // H = (u·∇)u − F_p at interior nodes.
        convective(&g, &self.u, &self.body_force, &mut self.h);
        for c in 0..3 {
            // r = u + Δt[α ν ∇²u − 2α ∇p − γ H − ζ H_old] (interior); walls keep their values;
            // then (1 − α ν Δt ∇²) u* = r.
            let coef = [dt * a * nu, dt * 2.0 * a, dt * gam, dt * zet];
            self.solve_helmholtz(c, coef, a * nu * dt);
        }
        self.apply_wall_values();
        // Projection.
        self.project(2.0 * a * dt);
        // p ← p + φ − α ν Δt ∇²φ (interior); walls p ← p + φ.
        add_pressure_correction(&g, &self.phi, a * nu * dt, &mut self.p);
        std::mem::swap(&mut self.h, &mut self.h_old);
    }

    /// Solve `(1 − β∇²) u_c = r`, r = `rk_rhs(c, u_c, p, H_c, H_old_c, coef)`,
    /// into `u[c]`. Jacobi sweeps from the first iterate `r + β∇²u_c` when
    /// they contract fast (the study: factor 2.4e-3 per sweep), the first
    /// `FUSED_SWEEPS` of them in one pass with the right-hand side; else the
    /// exact FFT + tridiagonal solve. Both reach round-off.
    fn solve_helmholtz(&mut self, c: usize, coef: [f64; 4], beta: f64) {
        let jacobi = jacobi_contraction(&self.g, beta) < JACOBI_MAX_CONTRACTION;
        self.solve_helmholtz_by(c, coef, beta, jacobi);
    }

    fn solve_helmholtz_by(&mut self, c: usize, coef: [f64; 4], beta: f64, jacobi: bool) {
        let g = self.g;
        if !jacobi {
            let [first, _, _] = &mut self.work;
            rk_rhs(&g, c, &self.u[c], &self.p, &self.h[c], &self.h_old[c], coef, &mut self.lap, first);
            self.fft.forward(&self.lap, &mut self.spec);
            helmholtz(&g, &self.fft, beta, &mut self.spec);
            self.fft.inverse(&self.spec, &mut self.u[c]);
            return;
        }
        let rho = jacobi_contraction(&g, beta);
        let (scale, mut d) = self.fused.solve(c, &self.u[c], &self.p, &self.h[c], &self.h_old[c], coef, beta, &mut self.phi);
        self.jacobi_sweeps += self.fused.sweeps() as u64;
        // The remaining error is about ρ/(1−ρ) times the last change; stop
        // below 1e-13 of the field (docs/methods.md §4.1).
        let scale = scale.max(1e-300);
        let converged = |d: f64| d * rho / (1.0 - rho) <= JACOBI_TOLERANCE * scale;
        if !converged(d) {
            // More sweeps, one pass each: r into `lap` (the iterate stays in φ).
            self.extra_sweep_solves += 1;
            let [first, _, _] = &mut self.work;
            rk_rhs(&g, c, &self.u[c], &self.p, &self.h[c], &self.h_old[c], coef, &mut self.lap, first);
            let mut sweeps = self.fused.sweeps();
            while !converged(d) && sweeps < MAX_JACOBI_SWEEPS {
                d = helmholtz_jacobi_sweep(&g, beta, &self.lap, &self.phi, &mut self.u[c]);
                std::mem::swap(&mut self.u[c], &mut self.phi);
                sweeps += 1;
                self.jacobi_sweeps += 1;
            }
        }
        std::mem::swap(&mut self.u[c], &mut self.phi);
    }

    /// Make the velocity discretely divergence-free: `u ← u − c Gφ` with
    /// `D G φ = D u / c`. Leaves φ in `self.phi`.
    pub fn project(&mut self, c: f64) {
        let g = self.g;
        divergence_scaled(&g, &self.u, 1.0 / c, &mut self.phi);
        self.fft.forward(&self.phi, &mut self.spec);
        self.proj.solve(&mut self.spec);
        self.fft.inverse(&self.spec, &mut self.phi);
        subtract_gradient(&g, &self.phi, c, &mut self.u);
    }

    /// Maximum |D u| over interior nodes.
    pub fn max_divergence(&mut self) -> f64 {
        let g = self.g;
        divergence(&g, &self.u, &mut self.lap);
        self.lap.iter().fold(0.0, |m, v| m.max(v.abs()))
    }
}

/// The explicit part of one RK3 substep on a scalar ODE du/dt = f(u): what
/// the solver's step 1 does to each node without the implicit terms.
pub fn rk3_explicit_step(mut u: f64, dt: f64, f: impl Fn(f64) -> f64) -> f64 {
    let mut h_old = 0.0;
    for k in 0..3 {
        let h = -f(u); // H is the negative tendency
        u += dt * (-GAMMA[k] * h - ZETA[k] * h_old);
        h_old = h;
    }
    u
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn jacobi_and_fft_helmholtz_agree_to_round_off() {
        let g = ShearGrid::cube(24).unwrap();
        let mut s = FlowSolver::new(g, FlowParams::study());
        let mut rng = dem::rng::Rng::new(2);
        for v in s.u[0].iter_mut() {
            *v = rng.uniform() - 0.5;
        }
        s.apply_wall_values();
        for f in [&mut s.p, &mut s.h[0], &mut s.h_old[0]] {
            for v in f.iter_mut() {
                *v = rng.uniform() - 0.5;
            }
        }
        // The study's largest β = α1 ν Δt (the Laplacian coefficient of r too).
        let beta = alpha(0) * 0.0003 * 0.005;
        let coef = [beta, 0.01, 0.02, -0.01];
        let mut r = vec![0.0; g.len()];
        let mut first = vec![0.0; g.len()];
        rk_rhs(&g, 0, &s.u[0], &s.p, &s.h[0], &s.h_old[0], coef, &mut r, &mut first);
        let u0 = s.u[0].clone();
        assert!(jacobi_contraction(&g, beta) < JACOBI_MAX_CONTRACTION);
        s.solve_helmholtz_by(0, coef, beta, true);
        let jac = s.u[0].clone();
        s.u[0].copy_from_slice(&u0);
        s.solve_helmholtz_by(0, coef, beta, false);
        let diff = jac.iter().zip(&s.u[0]).fold(0.0f64, |m, (a, b)| m.max((a - b).abs()));
        assert!(diff < 1e-14, "max difference {diff}");
        // And it is a solution: residual of (1 − β∇²)u − r at round-off.
        let mut lap = vec![0.0; g.len()];
        crate::operators::laplacian(&g, &jac, &mut lap);
        for iy in 1..g.ny - 1 {
            let n = g.idx(2, iy, 3);
            assert!((jac[n] - beta * lap[n] - r[n]).abs() < 1e-14);
        }
    }
}
