//! Exact solvers of the discrete Poisson (projection) and Helmholtz
//! (Crank–Nicolson) problems: FFT in x and z, a banded direct solve in y per
//! wavenumber pair (docs/methods.md §4; CaNS-style, with the eigenvalues of the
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

/// LU factors (no pivoting) of a real banded matrix with bandwidth 2 on
/// each side. Row i stores columns i−2 ..= i+2: L below the diagonal (unit
/// diagonal implied), U on and above it.
fn factor_banded5(mut rows: Vec<[f64; 5]>) -> Vec<[f64; 5]> {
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
    rows
}

fn sin_wavenumber2(m: i64, n: usize, h: f64) -> f64 {
    let s = (2.0 * std::f64::consts::PI * m as f64 / n as f64).sin() / h;
    s * s
}

fn compact_wavenumber2(m: i64, n: usize, h: f64) -> f64 {
    (2.0 - 2.0 * (2.0 * std::f64::consts::PI * m as f64 / n as f64).cos()) / (h * h)
}

/// The class of wavenumber index `m` (FFT order) under the symmetries of
/// `sin²(2πm/n)`: `m ↔ −m` and `m ↔ n/2 − m`. Wavenumbers of one class
/// share the wide operator's eigenvalue, hence one y matrix.
fn sin_class(m: i64, n: usize) -> usize {
    let a = m.unsigned_abs() as usize;
    a.min(n / 2 - a)
}

/// The projection (pressure Poisson) solver: the factorised y matrices,
/// built once, one per pair of wavenumber classes (`(nx/4 + 1)(nz/4 + 1)`
/// matrices instead of `nx (nz/2 + 1)`: 5.4 MB instead of 43 MB at 128³, so
/// the factors stay in cache during the solve).
pub struct Projection {
    g: ShearGrid,
    /// Class of each kx row, of each kz.
    cx: Vec<usize>,
    cz: Vec<usize>,
    /// Number of kx classes.
    ncx: usize,
    /// Factor rows, index `(cz · ny + row) · ncx + cx`.
    fac: Vec<[f64; 5]>,
}

impl Projection {
    pub fn new(g: ShearGrid, t: &Transform2D) -> Self {
        let ny = g.ny;
        let q = 1.0 / (4.0 * g.hy * g.hy);
        let cx: Vec<usize> = (0..g.nx).map(|kx| sin_class(t.kx_index(kx), g.nx)).collect();
        let cz: Vec<usize> = (0..t.nzc).map(|kz| sin_class(kz as i64, g.nz)).collect();
        let (ncx, ncz) = (g.nx / 4 + 1, g.nz / 4 + 1);
        let mut fac = vec![[0.0; 5]; ncz * ny * ncx];
        for iz in 0..ncz {
            for ix in 0..ncx {
                // Class (0, 0) holds the four modes with k' = 0.
                let k2 = sin_wavenumber2(ix as i64, g.nx, g.hx) + sin_wavenumber2(iz as i64, g.nz, g.hz);
                let singular = ix == 0 && iz == 0;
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
                for (i, r) in factor_banded5(rows).into_iter().enumerate() {
                    fac[(iz * ny + i) * ncx + ix] = r;
                }
            }
        }
        Self { g, cx, cz, ncx, fac }
    }

    /// Solve in place on a kz-major spectrum (`Transform2D::forward`):
    /// it holds the transformed right-hand side (rows 0 and ny−1 are ignored
    /// and set by the closure) and returns φ̂. In parallel over kz; within a
    /// kz the forward and back substitutions sweep y across all kx at once.
    pub fn solve(&self, spec: &mut [C64]) {
        let (nx, ny, ncx) = (self.g.nx, self.g.ny, self.ncx);
        assert_eq!(spec.len(), nx * ny * self.cz.len(), "projection: spectrum size");
        let cx = &self.cx;
        spec.par_chunks_mut(ny * nx).zip(self.cz.par_iter()).for_each(|(block, &cz)| {
            let f = &self.fac[cz * ny * ncx..(cz + 1) * ny * ncx];
            block[..nx].fill(C64::default());
            block[(ny - 1) * nx..].fill(C64::default());
            // L: row_i −= Σ_{k = i−2}^{i−1} L_ik row_k (in that order).
            for i in 1..ny {
                let (done, rest) = block.split_at_mut(i * nx);
                let row = &mut rest[..nx];
                let fi = &f[i * ncx..(i + 1) * ncx];
                for k in i.saturating_sub(2)..i {
                    let (rk, c) = (&done[k * nx..(k + 1) * nx], k + 2 - i);
                    for ((v, &a), &x) in row.iter_mut().zip(rk).zip(cx) {
                        *v -= a * fi[x][c];
                    }
                }
            }
            // U: row_i = (row_i − Σ_{j = i+1}^{i+2} U_ij row_j) / U_ii.
            for i in (0..ny).rev() {
                let (head, after) = block.split_at_mut((i + 1) * nx);
                let row = &mut head[i * nx..];
                let fi = &f[i * ncx..(i + 1) * ncx];
                for j in i + 1..(i + 3).min(ny) {
                    let (rj, c) = (&after[(j - i - 1) * nx..(j - i) * nx], j + 2 - i);
                    for ((v, &a), &x) in row.iter_mut().zip(rj).zip(cx) {
                        *v -= a * fi[x][c];
                    }
                }
                for (v, &x) in row.iter_mut().zip(cx) {
                    *v /= fi[x][2];
                }
            }
        });
    }
}

/// Solve `(1 − β ∇²) u = r` in place on a kz-major spectrum
/// (`Transform2D::forward`) whose wall rows hold the transformed
/// Dirichlet values and interior rows the transformed `r`: per wavenumber
/// pair a tridiagonal system in y (Thomas algorithm), swept across all kx
/// of a kz at once.
pub fn helmholtz(g: &ShearGrid, t: &Transform2D, beta: f64, spec: &mut [C64]) {
    let (nx, ny) = (g.nx, g.ny);
    assert_eq!(spec.len(), nx * ny * t.nzc, "helmholtz: spectrum size");
    let ihy2 = 1.0 / (g.hy * g.hy);
    let off = -beta * ihy2;
    spec.par_chunks_mut(ny * nx).enumerate().for_each_init(
        || (vec![0.0; nx], vec![0.0; ny * nx]),
        |(diag, cp), (kz, block)| {
            let k2z = compact_wavenumber2(kz as i64, g.nz, g.hz);
            for (kx, d) in diag.iter_mut().enumerate() {
                let k2 = compact_wavenumber2(t.kx_index(kx), nx, g.hx) + k2z;
                *d = 1.0 + beta * (k2 + 2.0 * ihy2);
            }
            // Unknowns: rows 1..ny−2 (walls known). Forward elimination
            // leaves d'_j in row j (c'_j in cp), then back substitution:
            // per kx the arithmetic of the Thomas algorithm, in its order.
            let last = ny - 2;
            for j in 1..=last {
                let i = j - 1;
                for kx in 0..nx {
                    let mut r = block[j * nx + kx];
                    if j == 1 {
                        r -= block[kx] * off;
                    }
                    if j == last {
                        r -= block[(ny - 1) * nx + kx] * off;
                    }
                    if i == 0 {
                        cp[kx] = off / diag[kx];
                        block[j * nx + kx] = r / diag[kx];
                    } else {
                        let m = diag[kx] - off * cp[(i - 1) * nx + kx];
                        cp[i * nx + kx] = off / m;
                        block[j * nx + kx] = (r - block[(j - 1) * nx + kx] * off) / m;
                    }
                }
            }
            for i in (0..last - 1).rev() {
                for kx in 0..nx {
                    block[(i + 1) * nx + kx] = block[(i + 1) * nx + kx] - block[(i + 2) * nx + kx] * cp[i * nx + kx];
                }
            }
        },
    );
}

