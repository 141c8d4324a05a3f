//! Exact solvers of the discrete Poisson (projection) and Helmholtz
//! (Crank–Nicolson) problems: FFT in x and z, a banded direct solve in y per
//! wavenumber pair (METHODS.md §4; CaNS-style, with the eigenvalues of the
//! discrete operators, not of the continuous ones).
//!
//! # Projection
//! The velocity is corrected at interior nodes by `u ← u* − c Gφ` with the
//! 2nd-order centred gradient G; wall velocities are not corrected. The
//! divergence D (2nd-order centred) must vanish at every interior node, so
//! φ solves `D(Gφ) = D u*/c` there: the div-of-grad (wide) operator. In
//! Fourier space (x, z) the horizontal part is `−k'²`, `k' = sin(kh)/h`, and
//! in y, row j (1 ≤ j ≤ ny−2) is
//! `[(Gφ)_{j+1} − (Gφ)_{j−1}]/(2h_y)` with `(Gφ)_i = (φ_{i+1} − φ_{i−1})/(2h_y)`
//! for interior i and `(Gφ)_wall = 0`. That leaves φ at the two wall nodes
//! free; two closure rows fix them: `φ_0 = φ_1` and `φ_{ny−1} = φ_{ny−2}`
//! (a zero normal gradient at the walls).
//!
//! The wide operator decouples even and odd y nodes and annihilates the
//! `kh = π` modes. For the four modes with `k' = 0` ((0,0), (π,0), (0,π),
//! (π,π)) its null space is {constant on even nodes, constant on odd
//! nodes}; the closure rows remove one of the two and the remaining gauge is
//! fixed by `φ_0 = 0` instead of `φ_0 = φ_1`. The y operator then still has
//! full row rank provided ny is even (the centred difference with zero wall
//! values is invertible only on an even number of interior nodes), so those
//! modes are projected exactly too: after projection `max |D u| ` is at
//! round-off for every mode, including the mean wall-normal velocity, which
//! becomes exactly zero.
//!
//! # Helmholtz
//! `(1 − β ∇²) u = r` with the compact 2nd-order Laplacian and Dirichlet
//! walls: per wavenumber pair a tridiagonal system in y with diagonal
//! `1 + β (k''² + 2/h_y²)`, `k''² = (2 − 2cos kh)/h²`, solved by the Thomas
//! algorithm (diagonally dominant, no pivoting needed).
use crate::fft::{Transform2D, C64};
use crate::operators::ShearGrid;
use rayon::prelude::*;

/// A real banded matrix with bandwidth 2 on each side, LU-factorised in
/// place without pivoting. Row i stores columns i−2 ..= i+2.
#[derive(Clone, Debug)]
struct Banded5 {
    rows: Vec<[f64; 5]>,
}

impl Banded5 {
    fn factor(mut rows: Vec<[f64; 5]>) -> Self {
        let n = rows.len();
        for k in 0..n {
            let piv = rows[k][2];
            assert!(piv != 0.0, "zero pivot in the projection matrix at row {k}");
            for i in k + 1..(k + 3).min(n) {
                let l = rows[i][k + 2 - i] / piv;
                rows[i][k + 2 - i] = l;
                for j in k + 1..(k + 3).min(n) {
                    let ck = rows[k][j + 2 - k];
                    rows[i][j + 2 - i] -= l * ck;
                }
            }
        }
        Self { rows }
    }

    fn solve(&self, b: &mut [C64]) {
        let n = self.rows.len();
        for i in 0..n {
            let mut s = b[i];
            for k in i.saturating_sub(2)..i {
                s -= b[k] * self.rows[i][k + 2 - i];
            }
            b[i] = s;
        }
        for i in (0..n).rev() {
            let mut s = b[i];
            for j in i + 1..(i + 3).min(n) {
                s -= b[j] * self.rows[i][j + 2 - i];
            }
            b[i] = s / self.rows[i][2];
        }
    }
}

fn sin_wavenumber2(m: i64, n: usize, h: f64) -> f64 {
    let s = (2.0 * std::f64::consts::PI * m as f64 / n as f64).sin() / h;
    s * s
}

fn compact_wavenumber2(m: i64, n: usize, h: f64) -> f64 {
    (2.0 - 2.0 * (2.0 * std::f64::consts::PI * m as f64 / n as f64).cos()) / (h * h)
}

/// The projection (pressure Poisson) solver: one factorised y matrix per
/// wavenumber pair, built once.
pub struct Projection {
    g: ShearGrid,
    mats: Vec<Banded5>,
}

impl Projection {
    pub fn new(g: ShearGrid, t: &Transform2D) -> Self {
        let ny = g.ny;
        let q = 1.0 / (4.0 * g.hy * g.hy);
        let mut mats = Vec::with_capacity(g.nx * t.nzc);
        for kx in 0..g.nx {
            for kz in 0..t.nzc {
                let mx = t.kx_index(kx);
                let k2 = sin_wavenumber2(mx, g.nx, g.hx) + sin_wavenumber2(kz as i64, g.nz, g.hz);
                let singular = (kx == 0 || 2 * kx == g.nx) && (kz == 0 || 2 * kz == g.nz);
                let mut rows = vec![[0.0; 5]; ny];
                // Closure rows (column offset: c = j − i + 2).
                rows[0] = if singular { [0.0, 0.0, 1.0, 0.0, 0.0] } else { [0.0, 0.0, 1.0, -1.0, 0.0] };
                rows[ny - 1] = [0.0, -1.0, 1.0, 0.0, 0.0];
                for (j, row) in rows.iter_mut().enumerate().take(ny - 1).skip(1) {
                    row[2] -= k2;
                    if j + 1 <= ny - 2 {
                        // (Gφ)_{j+1} = (φ_{j+2} − φ_j)/(2h)
                        row[4] += q;
                        row[2] -= q;
                    }
                    if j >= 2 {
                        // −(Gφ)_{j−1} = −(φ_j − φ_{j−2})/(2h)
                        row[2] -= q;
                        row[0] += q;
                    }
                }
                mats.push(Banded5::factor(rows));
            }
        }
        Self { g, mats }
    }

    /// Solve in place: `spec` holds the transformed right-hand side (rows 0
    /// and ny−1 are ignored and set by the closure) and returns φ̂.
    pub fn solve(&self, spec: &mut [C64]) {
        let ny = self.g.ny;
        spec.par_chunks_mut(ny).zip(self.mats.par_iter()).for_each(|(line, m)| {
            line[0] = C64::default();
            line[ny - 1] = C64::default();
            m.solve(line);
        });
    }
}

/// Solve `(1 − β ∇²) u = r` in place on a spectrum whose wall rows hold the
/// transformed Dirichlet values and interior rows the transformed `r`.
pub fn helmholtz(g: &ShearGrid, t: &Transform2D, beta: f64, spec: &mut [C64]) {
    let ny = g.ny;
    let nzc = t.nzc;
    let ihy2 = 1.0 / (g.hy * g.hy);
    spec.par_chunks_mut(nzc * ny).enumerate().for_each_init(
        || (vec![0.0; ny], vec![C64::default(); ny]),
        |(cp, dp), (kx, block)| {
            let k2x = compact_wavenumber2(t.kx_index(kx), g.nx, g.hx);
            for kz in 0..nzc {
                let line = &mut block[kz * ny..(kz + 1) * ny];
                let k2 = k2x + compact_wavenumber2(kz as i64, g.nz, g.hz);
                let diag = 1.0 + beta * (k2 + 2.0 * ihy2);
                let off = -beta * ihy2;
                // Unknowns 1..ny−2; walls known.
                let n = ny - 2;
                let mut r: C64;
                for i in 0..n {
                    let j = i + 1;
                    r = line[j];
                    if j == 1 {
                        r -= line[0] * off;
                    }
                    if j == ny - 2 {
                        r -= line[ny - 1] * off;
                    }
                    if i == 0 {
                        cp[0] = off / diag;
                        dp[0] = r / diag;
                    } else {
                        let m = diag - off * cp[i - 1];
                        cp[i] = off / m;
                        dp[i] = (r - dp[i - 1] * off) / m;
                    }
                }
                line[n] = dp[n - 1];
                for i in (0..n - 1).rev() {
                    line[i + 1] = dp[i] - line[i + 2] * cp[i];
                }
            }
        },
    );
}
