//! Grid and finite-difference operators of the shear-flow solver
//! (METHODS.md §4).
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
use rayon::prelude::*;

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

/// Value at y index `j` (possibly a ghost) of the column starting at `base`
/// with stride `nz`: linear extrapolation through the wall node and the
/// first interior node beyond either wall.
#[inline(always)]
fn ycol(f: &[f64], base: usize, nz: usize, ny: usize, j: i64) -> f64 {
    if j < 0 {
        let f0 = f[base];
        let f1 = f[base + nz];
        f0 + j as f64 * (f1 - f0)
    } else if j >= ny as i64 {
        let fn_ = f[base + (ny - 1) * nz];
        let fn1 = f[base + (ny - 2) * nz];
        fn_ + (j - ny as i64 + 1) as f64 * (fn_ - fn1)
    } else {
        f[base + j as usize * nz]
    }
}

#[inline(always)]
fn wrap(i: i64, n: usize) -> usize {
    i.rem_euclid(n as i64) as usize
}

/// 10th-order derivatives of `f` at node (ix, iy, iz): (∂x, ∂y, ∂z).
#[inline(always)]
fn grad10(g: &ShearGrid, f: &[f64], ix: usize, iy: usize, iz: usize) -> [f64; 3] {
    let (nx, ny, nz) = (g.nx, g.ny, g.nz);
    let mut dx = 0.0;
    let mut dy = 0.0;
    let mut dz = 0.0;
    let row = |i: usize| (i * ny + iy) * nz + iz;
    let base_y = ix * ny * nz + iz;
    let line = (ix * ny + iy) * nz;
    for (m, a) in D10.iter().enumerate() {
        let m1 = m as i64 + 1;
        dx += a * (f[row(wrap(ix as i64 + m1, nx))] - f[row(wrap(ix as i64 - m1, nx))]);
        dy += a * (ycol(f, base_y, nz, ny, iy as i64 + m1) - ycol(f, base_y, nz, ny, iy as i64 - m1));
        dz += a * (f[line + wrap(iz as i64 + m1, nz)] - f[line + wrap(iz as i64 - m1, nz)]);
    }
    [dx / g.hx, dy / g.hy, dz / g.hz]
}

/// Convective term `H_c = (u·∇) u_c` at interior nodes (0 on the walls),
/// with the 10th-order derivative.
pub fn convective(g: &ShearGrid, u: &[Vec<f64>; 3], h: &mut [Vec<f64>; 3]) {
    let slab = g.ny * g.nz;
    let [h0, h1, h2] = h;
    h0.par_chunks_mut(slab).zip(h1.par_chunks_mut(slab)).zip(h2.par_chunks_mut(slab)).enumerate().for_each(|(ix, ((a, b), c))| {
        for iy in 0..g.ny {
            for iz in 0..g.nz {
                let k = iy * g.nz + iz;
                if iy == 0 || iy == g.ny - 1 {
                    a[k] = 0.0;
                    b[k] = 0.0;
                    c[k] = 0.0;
                    continue;
                }
                let n = g.idx(ix, iy, iz);
                let (uu, vv, ww) = (u[0][n], u[1][n], u[2][n]);
                let out = [&mut a[k], &mut b[k], &mut c[k]];
                for (comp, o) in out.into_iter().enumerate() {
                    let d = grad10(g, &u[comp], ix, iy, iz);
                    *o = uu * d[0] + vv * d[1] + ww * d[2];
                }
            }
        }
    });
}

/// Apply `op(ix, iy, iz)` at interior nodes, writing `out` (walls set to `wall`).
fn interior_map(g: &ShearGrid, out: &mut [f64], wall: f64, op: impl Fn(usize, usize, usize) -> f64 + Sync) {
    out.par_chunks_mut(g.ny * g.nz).enumerate().for_each(|(ix, s)| {
        for iy in 0..g.ny {
            for iz in 0..g.nz {
                s[iy * g.nz + iz] = if iy == 0 || iy == g.ny - 1 { wall } else { op(ix, iy, iz) };
            }
        }
    });
}

/// 2nd-order compact Laplacian at interior nodes (0 on the walls).
pub fn laplacian(g: &ShearGrid, f: &[f64], out: &mut [f64]) {
    let (ihx2, ihy2, ihz2) = (1.0 / (g.hx * g.hx), 1.0 / (g.hy * g.hy), 1.0 / (g.hz * g.hz));
    interior_map(g, out, 0.0, |ix, iy, iz| {
        let c = f[g.idx(ix, iy, iz)];
        let xp = f[g.idx(wrap(ix as i64 + 1, g.nx), iy, iz)];
        let xm = f[g.idx(wrap(ix as i64 - 1, g.nx), iy, iz)];
        let yp = f[g.idx(ix, iy + 1, iz)];
        let ym = f[g.idx(ix, iy - 1, iz)];
        let zp = f[g.idx(ix, iy, wrap(iz as i64 + 1, g.nz))];
        let zm = f[g.idx(ix, iy, wrap(iz as i64 - 1, g.nz))];
        (xp - 2.0 * c + xm) * ihx2 + (yp - 2.0 * c + ym) * ihy2 + (zp - 2.0 * c + zm) * ihz2
    });
}

/// 2nd-order centred divergence at interior nodes (0 on the walls).
pub fn divergence(g: &ShearGrid, u: &[Vec<f64>; 3], out: &mut [f64]) {
    interior_map(g, out, 0.0, |ix, iy, iz| {
        let du = u[0][g.idx(wrap(ix as i64 + 1, g.nx), iy, iz)] - u[0][g.idx(wrap(ix as i64 - 1, g.nx), iy, iz)];
        let dv = u[1][g.idx(ix, iy + 1, iz)] - u[1][g.idx(ix, iy - 1, iz)];
        let dw = u[2][g.idx(ix, iy, wrap(iz as i64 + 1, g.nz))] - u[2][g.idx(ix, iy, wrap(iz as i64 - 1, g.nz))];
        du / (2.0 * g.hx) + dv / (2.0 * g.hy) + dw / (2.0 * g.hz)
    });
}

/// 2nd-order centred gradient at interior nodes (0 on the walls); uses the
/// wall-row values of `f` for the y difference at the first interior nodes.
pub fn gradient(g: &ShearGrid, f: &[f64], out: &mut [Vec<f64>; 3]) {
    let [o0, o1, o2] = out;
    interior_map(g, o0, 0.0, |ix, iy, iz| (f[g.idx(wrap(ix as i64 + 1, g.nx), iy, iz)] - f[g.idx(wrap(ix as i64 - 1, g.nx), iy, iz)]) / (2.0 * g.hx));
    interior_map(g, o1, 0.0, |ix, iy, iz| (f[g.idx(ix, iy + 1, iz)] - f[g.idx(ix, iy - 1, iz)]) / (2.0 * g.hy));
    interior_map(g, o2, 0.0, |ix, iy, iz| (f[g.idx(ix, iy, wrap(iz as i64 + 1, g.nz))] - f[g.idx(ix, iy, wrap(iz as i64 - 1, g.nz))]) / (2.0 * g.hz));
}

/// One 1-D filter pass along `axis` (0 x, 1 y, 2 z), written to `out` at
/// every node; y uses the linear-extrapolation ghosts.
pub fn filter_axis(g: &ShearGrid, f: &[f64], out: &mut [f64], axis: usize) {
    out.par_chunks_mut(g.ny * g.nz).enumerate().for_each(|(ix, s)| {
        for iy in 0..g.ny {
            for iz in 0..g.nz {
                let mut acc = FILTER[0] * f[g.idx(ix, iy, iz)];
                for m in 1..=5i64 {
                    let w = FILTER[m as usize];
                    acc += w * match axis {
                        0 => f[g.idx(wrap(ix as i64 + m, g.nx), iy, iz)] + f[g.idx(wrap(ix as i64 - m, g.nx), iy, iz)],
                        1 => {
                            let base = ix * g.ny * g.nz + iz;
                            ycol(f, base, g.nz, g.ny, iy as i64 + m) + ycol(f, base, g.nz, g.ny, iy as i64 - m)
                        }
                        _ => f[g.idx(ix, iy, wrap(iz as i64 + m, g.nz))] + f[g.idx(ix, iy, wrap(iz as i64 - m, g.nz))],
                    };
                }
                s[iy * g.nz + iz] = acc;
            }
        }
    });
}

/// Filter and blend one field: `u ← (1 − q) u + q F_x F_y F_z u` at
/// interior nodes (wall values are kept). `t1`, `t2` are work arrays.
pub fn filter_blend(g: &ShearGrid, u: &mut [f64], q: f64, t1: &mut [f64], t2: &mut [f64]) {
    filter_axis(g, u, t1, 2);
    filter_axis(g, t1, t2, 1);
    filter_axis(g, t2, t1, 0);
    u.par_chunks_mut(g.ny * g.nz).zip(t1.par_chunks(g.ny * g.nz)).for_each(|(s, f)| {
        for iy in 1..g.ny - 1 {
            for iz in 0..g.nz {
                let k = iy * g.nz + iz;
                s[k] = (1.0 - q) * s[k] + q * f[k];
            }
        }
    });
}

/// Modified wavenumber of the 10th-order derivative: `(2/h) Σ a_m sin(m θ)`, θ = kh.
pub fn d10_modified_wavenumber(theta: f64, h: f64) -> f64 {
    2.0 / h * D10.iter().enumerate().map(|(m, a)| a * ((m + 1) as f64 * theta).sin()).sum::<f64>()
}

/// Transfer function of one filter pass: `1 − sin¹⁰(θ/2)`.
pub fn filter_transfer(theta: f64) -> f64 {
    1.0 - (0.5 * theta).sin().powi(10)
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::f64::consts::PI;

    fn field(g: &ShearGrid, f: impl Fn(f64, f64, f64) -> f64) -> Vec<f64> {
        let mut v = vec![0.0; g.len()];
        for ix in 0..g.nx {
            for iy in 0..g.ny {
                for iz in 0..g.nz {
                    v[g.idx(ix, iy, iz)] = f(g.x(ix), g.y(iy), g.z(iz));
                }
            }
        }
        v
    }

    #[test]
    fn tenth_order_derivative_matches_its_modified_wavenumber() {
        let g = ShearGrid::cube(32).unwrap();
        for m in [1usize, 3, 7, 12, 16] {
            let k = 2.0 * PI * m as f64 / 4.0;
            // u = sin(k x) along x, derivative in the convective term via u·∂x with u ≡ 1 for the x component...
            let s = field(&g, |x, _, _| (k * x).sin());
            let ones = vec![1.0; g.len()];
            let zeros = vec![0.0; g.len()];
            let u = [ones.clone(), zeros.clone(), zeros.clone()];
            let mut h = [zeros.clone(), zeros.clone(), zeros.clone()];
            // Put the test function in the w component so H_2 = 1·∂x sin(kx).
            let u = [u[0].clone(), u[1].clone(), s];
            convective(&g, &u, &mut h);
            let kp = d10_modified_wavenumber(k * g.hx, g.hx);
            for ix in 0..g.nx {
                for iy in 1..g.ny - 1 {
                    let n = g.idx(ix, iy, 3);
                    let expect = kp * (k * g.x(ix)).cos();
                    assert!((h[2][n] - expect).abs() < 1e-12 * k.max(1.0), "m = {m}: {} vs {expect}", h[2][n]);
                }
            }
            // 10th order: the leading relative error of k' is (kh)¹⁰/2772.
            let th = k * g.hx;
            let err = (k - kp) / k;
            assert!(err > 0.0 && err <= th.powi(10) / 2772.0, "m = {m}: relative error {err}, bound {}", th.powi(10) / 2772.0);
        }
    }

    #[test]
    fn filter_matches_its_transfer_function_in_x_and_z() {
        let g = ShearGrid::cube(32).unwrap();
        let mut out = vec![0.0; g.len()];
        for (axis, m) in [(0usize, 1usize), (0, 5), (0, 11), (0, 16), (2, 3), (2, 16)] {
            let k = 2.0 * PI * m as f64 / 4.0;
            let f = if axis == 0 { field(&g, |x, _, _| (k * x).cos()) } else { field(&g, |_, _, z| (k * z).cos()) };
            filter_axis(&g, &f, &mut out, axis);
            let t = filter_transfer(k * g.hx);
            for (a, b) in out.iter().zip(&f) {
                assert!((a - t * b).abs() < 1e-12, "axis {axis}, m = {m}");
            }
        }
        // Nyquist removed entirely.
        assert!(filter_transfer(PI).abs() < 1e-15);
    }

    #[test]
    fn linear_profiles_are_exact_under_all_operators() {
        // Couette: u = y/2 is untouched by convection, diffusion and the filter, walls included.
        let g = ShearGrid::cube(16).unwrap();
        let u0 = field(&g, |_, y, _| 0.5 * y);
        let zeros = vec![0.0; g.len()];
        let u = [u0.clone(), zeros.clone(), zeros.clone()];
        let mut h = [zeros.clone(), zeros.clone(), zeros.clone()];
        convective(&g, &u, &mut h);
        assert!(h.iter().all(|c| c.iter().all(|v| v.abs() < 1e-15)));
        let mut lap = zeros.clone();
        laplacian(&g, &u0, &mut lap);
        assert!(lap.iter().all(|v| v.abs() < 1e-12));
        let mut f = u0.clone();
        let (mut t1, mut t2) = (zeros.clone(), zeros.clone());
        filter_blend(&g, &mut f, 0.05, &mut t1, &mut t2);
        assert!(f.iter().zip(&u0).all(|(a, b)| (a - b).abs() < 1e-15));
        // The y ghosts extrapolate linearly: the y derivative of y/2 is exact at the walls' neighbours too.
        let v = [zeros.clone(), zeros.clone(), zeros.clone()];
        let w = [zeros.clone(), vec![1.0; g.len()], u0.clone()];
        let mut h = v;
        convective(&g, &w, &mut h);
        for iy in 1..g.ny - 1 {
            assert!((h[2][g.idx(0, iy, 0)] - 0.5).abs() < 1e-13);
        }
    }
}
