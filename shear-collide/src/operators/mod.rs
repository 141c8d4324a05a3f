//! Grid and finite-difference operators of the shear-flow solver
//! (docs/methods.md §4).
//!
//! Domain (−2, 2)³; x and z periodic with `n` nodes at spacing `4/n`; y
//! wall-bounded with `ny` nodes at spacing `4/(ny − 1)`, the first and last
//! on the walls y = ∓2. Fields are stored at all nodes, index
//! `(ix·ny + iy)·nz + iz` (z fastest); wall rows hold the wall values.
//!
//! - Convective term: 10th-order (11-point) centred first derivative
//!   `f′ ≈ Σ_{m=1..5} a_m (f_{i+m} − f_{i−m})/h`, a = 5/6, −5/21, 5/84,
//!   −5/504, 1/1260. All other derivatives are 2nd-order centred.
//! - Ghost values (five layers): periodic copies in x and z (index
//!   wrapping), linear extrapolation from the wall node and the first
//!   interior node in y.
//! - Filter: `u_f = Σ_{m=−5..5} w_m u_{i+m}` along each axis in turn
//!   (transfer `1 − sin¹⁰(kh/2)` per axis), then `u ← (1 − q) u + q u_f`.
//!
//! One operator per file: `convection` (the convective term), `laplacian`,
//! `helmholtz` (the RK right-hand side and the Jacobi sweeps, separate and
//! fused), `divergence`, `gradient`, `pressure_correction`,
//! `vorticity`, `filter`; the shared stencils and line helpers in
//! `stencil`.

mod convection;
mod divergence;
mod filter;
mod gradient;
mod helmholtz;
mod laplacian;
mod pressure_correction;
mod stencil;
mod vorticity;

pub use convection::{convective, d10_modified_wavenumber};
pub use divergence::{divergence, divergence_scaled};
pub use filter::{filter_axis, filter_blend, filter_transfer};
pub use gradient::{gradient, subtract_gradient};
pub use helmholtz::{helmholtz_jacobi_sweep, jacobi_contraction, rk_rhs, FusedHelmholtz};
pub use laplacian::laplacian;
pub use pressure_correction::add_pressure_correction;
pub use vorticity::vorticity;

/// 10th-order first-derivative coefficients a_1..a_5.
pub const D10: [f64; 5] = [5.0 / 6.0, -5.0 / 21.0, 5.0 / 84.0, -5.0 / 504.0, 1.0 / 1260.0];
/// Filter weights w_0..w_5 (w_{−m} = w_m).
pub const FILTER: [f64; 6] = [193.0 / 256.0, 105.0 / 512.0, -15.0 / 128.0, 45.0 / 1024.0, -5.0 / 512.0, 1.0 / 1024.0];

/// The collocated grid over (−2, 2)³.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ShearGrid {
    pub nx: usize,
    pub ny: usize,
    pub nz: usize,
    pub hx: f64,
    pub hy: f64,
    pub hz: f64,
}

impl ShearGrid {
    /// Half-width of the domain.
    pub const HALF: f64 = 2.0;

    /// `n` nodes along each axis; `n` must be even (the wide-stencil
    /// projection needs an even number of y nodes, see `projection`) and ≥ 12.
    pub fn cube(n: usize) -> Result<Self, String> {
        if n < 12 || n % 2 != 0 {
            return Err(format!("grid size must be even and at least 12, found {n}"));
        }
        let l = 2.0 * Self::HALF;
        Ok(Self { nx: n, ny: n, nz: n, hx: l / n as f64, hy: l / (n - 1) as f64, hz: l / n as f64 })
    }

    pub fn len(&self) -> usize {
        self.nx * self.ny * self.nz
    }

    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    #[inline]
    pub fn idx(&self, ix: usize, iy: usize, iz: usize) -> usize {
        (ix * self.ny + iy) * self.nz + iz
    }

    pub fn x(&self, ix: usize) -> f64 {
        -Self::HALF + ix as f64 * self.hx
    }
    pub fn y(&self, iy: usize) -> f64 {
        -Self::HALF + iy as f64 * self.hy
    }
    pub fn z(&self, iz: usize) -> f64 {
        -Self::HALF + iz as f64 * self.hz
    }

    /// The grid as the particles see it (for blob coupling).
    pub fn uniform_grid(&self) -> dem::grid::UniformGrid {
        dem::grid::UniformGrid { n: [self.nx, self.ny, self.nz], origin: [-Self::HALF; 3], spacing: [self.hx, self.hy, self.hz], periodic: [true, false, true] }
    }
}

#[cfg(test)]
mod tests;
