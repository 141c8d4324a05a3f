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

/// Add `Σ_m c_m (f(+m) − f(−m))` (antisymmetric, `sym = false`) or
/// `Σ_m c_m (f(+m) + f(−m))` (`sym = true`) along y to `out` for the line
/// (ix, iy, ·) of a slab; rows beyond the walls are linear extrapolations.
#[inline]
fn y_stencil(slab: &[f64], ny: usize, nz: usize, iy: usize, coef: &[f64], sym: bool, out: &mut [f64]) {
    let sgn = if sym { 1.0 } else { -1.0 };
    let reach = coef.len();
    if iy >= reach && iy + reach < ny {
        let p: [&[f64]; 5] = std::array::from_fn(|m| &slab[(iy + m + 1) * nz..(iy + m + 2) * nz]);
        let q: [&[f64]; 5] = std::array::from_fn(|m| &slab[(iy - m - 1) * nz..(iy - m) * nz]);
        stencil5(p, q, coef, sgn, out);
    } else {
        // Near a wall: the ghost rows are linear extrapolations of the wall
        // row and the first interior row, built a whole row at a time.
        let row = |j: i64, iz: usize| ycol(slab, iz, nz, ny, j);
        for (m, c) in coef.iter().enumerate() {
            let m1 = m as i64 + 1;
            let (jp, jm) = (iy as i64 + m1, iy as i64 - m1);
            let inside = |j: i64| j >= 0 && j < ny as i64;
            match (inside(jp), inside(jm)) {
                (true, true) => {
                    let p = &slab[jp as usize * nz..(jp as usize + 1) * nz];
                    let q = &slab[jm as usize * nz..(jm as usize + 1) * nz];
                    for ((o, a), b) in out.iter_mut().zip(p).zip(q) {
                        *o += c * (a + sgn * b);
                    }
                }
                _ => {
                    for (iz, o) in out.iter_mut().enumerate() {
                        *o += c * (row(jp, iz) + sgn * row(jm, iz));
                    }
                }
            }
        }
    }
}

/// The same along x: `xs[m]`, `xm[m]` are the slab offsets of ix ± (m+1).
#[inline]
fn x_stencil(f: &[f64], xp: &[usize], xm: &[usize], line: usize, nz: usize, coef: &[f64], sym: bool, out: &mut [f64]) {
    let sgn = if sym { 1.0 } else { -1.0 };
    let p: [&[f64]; 5] = std::array::from_fn(|m| &f[xp[m] + line..xp[m] + line + nz]);
    let q: [&[f64]; 5] = std::array::from_fn(|m| &f[xm[m] + line..xm[m] + line + nz]);
    stencil5(p, q, coef, sgn, out);
}

/// The same along z on a line copied into `pad` with five periodic ghosts each side.
#[inline]
fn z_stencil(line: &[f64], pad: &mut [f64], coef: &[f64], sym: bool, out: &mut [f64]) {
    let r = 5;
    pad_periodic(line, pad, r);
    let nz = line.len();
    let sgn = if sym { 1.0 } else { -1.0 };
    let p: [&[f64]; 5] = std::array::from_fn(|m| &pad[r + m + 1..r + m + 1 + nz]);
    let q: [&[f64]; 5] = std::array::from_fn(|m| &pad[r - m - 1..r - m - 1 + nz]);
    stencil5(p, q, coef, sgn, out);
}

/// Copy a line into `pad[r..r + n]` with `r` periodic ghosts on each side.
#[inline]
fn pad_periodic(line: &[f64], pad: &mut [f64], r: usize) {
    let nz = line.len();
    pad[r..r + nz].copy_from_slice(line);
    for k in 0..r {
        pad[k] = line[nz - r + k];
        pad[r + nz + k] = line[k];
    }
}

/// `out += Σ_m c_m (p_m + sgn q_m)` over a line, the five terms summed in
/// registers in the order m = 0..4 (one load and store of `out` per node
/// instead of five; the same sums as adding one term at a time).
#[inline(always)]
fn stencil5(p: [&[f64]; 5], q: [&[f64]; 5], coef: &[f64], sgn: f64, out: &mut [f64]) {
    let n = out.len();
    let c: [f64; 5] = coef.try_into().expect("five stencil coefficients");
    let p = p.map(|s| &s[..n]);
    let q = q.map(|s| &s[..n]);
    for i in 0..n {
        let mut o = out[i];
        o += c[0] * (p[0][i] + sgn * q[0][i]);
        o += c[1] * (p[1][i] + sgn * q[1][i]);
        o += c[2] * (p[2][i] + sgn * q[2][i]);
        o += c[3] * (p[3][i] + sgn * q[3][i]);
        o += c[4] * (p[4][i] + sgn * q[4][i]);
        out[i] = o;
    }
}

/// Slab offsets of ix ± 1..=5 (periodic).
fn x_offsets(g: &ShearGrid, ix: usize) -> ([usize; 5], [usize; 5]) {
    let slab = g.ny * g.nz;
    let mut xp = [0; 5];
    let mut xm = [0; 5];
    for m in 0..5 {
        xp[m] = wrap(ix as i64 + m as i64 + 1, g.nx) * slab;
        xm[m] = wrap(ix as i64 - m as i64 - 1, g.nx) * slab;
    }
    (xp, xm)
}

/// Convective term `H_c = (u·∇) u_c − F_c` at interior nodes (0 on the
/// walls), with the 10th-order derivative and the body force `F` per unit
/// mass (docs/methods.md §4: `H = (u·∇)u − F_p`). Line-by-line, so the inner
/// loops run over contiguous z and vectorise.
pub fn convective(g: &ShearGrid, u: &[Vec<f64>; 3], force: &[Vec<f64>; 3], h: &mut [Vec<f64>; 3]) {
    let (ny, nz) = (g.ny, g.nz);
    let slab = ny * nz;
    let [h0, h1, h2] = h;
    h0.par_chunks_mut(slab).zip(h1.par_chunks_mut(slab)).zip(h2.par_chunks_mut(slab)).enumerate().for_each_init(
        || (vec![0.0; nz + 10], vec![0.0; nz], vec![0.0; nz], vec![0.0; nz]),
        |(pad, dx, dy, dz), (ix, ((a, b), c))| {
            let (xp, xm) = x_offsets(g, ix);
            let out = [a, b, c];
            for o in out.iter() {
                debug_assert_eq!(o.len(), slab);
            }
            let mut out = out;
            for o in out.iter_mut() {
                o[..nz].iter_mut().for_each(|v| *v = 0.0);
                o[(ny - 1) * nz..].iter_mut().for_each(|v| *v = 0.0);
            }
            let base = ix * slab;
            for iy in 1..ny - 1 {
                let line = iy * nz;
                let (uu, vv, ww) = (&u[0][base + line..base + line + nz], &u[1][base + line..base + line + nz], &u[2][base + line..base + line + nz]);
                for comp in 0..3 {
                    let f = &u[comp];
                    let o = &mut out[comp][line..line + nz];
                    let fl = &force[comp][base + line..base + line + nz];
                    let (ihx, ihy, ihz) = (1.0 / g.hx, 1.0 / g.hy, 1.0 / g.hz);
                    if iy >= D10.len() && iy + D10.len() < ny {
                        // Away from the walls: the three derivatives and the
                        // sum in one pass (the same arithmetic as below).
                        let xs = |m: usize, off: &[usize; 5]| &f[off[m] + line..off[m] + line + nz];
                        let ys = |j: usize| &f[base + j * nz..base + (j + 1) * nz];
                        let l = &f[base + line..base + line + nz];
                        pad_periodic(l, pad, D10.len());
                        let r = D10.len();
                        let px: [&[f64]; 5] = std::array::from_fn(|m| xs(m, &xp));
                        let qx: [&[f64]; 5] = std::array::from_fn(|m| xs(m, &xm));
                        let py: [&[f64]; 5] = std::array::from_fn(|m| ys(iy + m + 1));
                        let qy: [&[f64]; 5] = std::array::from_fn(|m| ys(iy - m - 1));
                        let pz: [&[f64]; 5] = std::array::from_fn(|m| &pad[r + m + 1..r + m + 1 + nz]);
                        let qz: [&[f64]; 5] = std::array::from_fn(|m| &pad[r - m - 1..r - m - 1 + nz]);
                        for i in 0..nz {
                            let d = |p: &[&[f64]; 5], q: &[&[f64]; 5]| {
                                let mut o = 0.0;
                                for m in 0..5 {
                                    o += D10[m] * (p[m][i] + -1.0 * q[m][i]);
                                }
                                o
                            };
                            let (x, y, z) = (d(&px, &qx), d(&py, &qy), d(&pz, &qz));
                            o[i] = uu[i] * x * ihx + vv[i] * y * ihy + ww[i] * z * ihz - fl[i];
                        }
                        continue;
                    }
                    dx.iter_mut().for_each(|v| *v = 0.0);
                    dy.iter_mut().for_each(|v| *v = 0.0);
                    dz.iter_mut().for_each(|v| *v = 0.0);
                    x_stencil(f, &xp, &xm, line, nz, &D10, false, dx);
                    y_stencil(&f[base..base + slab], ny, nz, iy, &D10, false, dy);
                    z_stencil(&f[base + line..base + line + nz], pad, &D10, false, dz);
                    let terms = uu.iter().zip(vv.iter()).zip(ww.iter()).zip(dx.iter()).zip(dy.iter()).zip(dz.iter()).zip(fl.iter());
                    for (o, ((((((a, b), c), x), y), z), f)) in o.iter_mut().zip(terms) {
                        *o = a * x * ihx + b * y * ihy + c * z * ihz - f;
                    }
                }
            }
        },
    );
}

/// Run `body(ix, iy, line_out, slab_base)` over the interior lines of a
/// field, in parallel over x slabs; wall rows of `out` are set to 0.
fn interior_lines(g: &ShearGrid, out: &mut [f64], body: impl Fn(usize, usize, &mut [f64], &mut [f64]) + Sync) {
    let (ny, nz) = (g.ny, g.nz);
    out.par_chunks_mut(ny * nz).enumerate().for_each_init(
        || vec![0.0; nz + 10],
        |pad, (ix, s)| {
            s[..nz].iter_mut().for_each(|v| *v = 0.0);
            s[(ny - 1) * nz..].iter_mut().for_each(|v| *v = 0.0);
            for iy in 1..ny - 1 {
                body(ix, iy, &mut s[iy * nz..(iy + 1) * nz], pad);
            }
        },
    );
}

/// Copy a z line into `pad` with one periodic ghost on each side (at pad[4], pad[5 + nz]).
#[inline]
fn pad_line(line: &[f64], pad: &mut [f64]) {
    let nz = line.len();
    pad[5..5 + nz].copy_from_slice(line);
    pad[4] = line[nz - 1];
    pad[5 + nz] = line[0];
}

/// 2nd-order compact Laplacian at interior nodes (0 on the walls).
pub fn laplacian(g: &ShearGrid, f: &[f64], out: &mut [f64]) {
    interior_lines(g, out, |ix, iy, o, pad| lap_line(g, Planes::of(g, f, ix), iy, pad, o));
}

/// The compact Laplacian of interior line `iy` of the planes `f` into `out`.
#[inline(always)]
fn lap_line(g: &ShearGrid, f: Planes, iy: usize, pad: &mut [f64], out: &mut [f64]) {
    let nz = g.nz;
    let (ihx2, ihy2, ihz2) = (1.0 / (g.hx * g.hx), 1.0 / (g.hy * g.hy), 1.0 / (g.hz * g.hz));
    let l = iy * nz;
    let c = &f.c[l..l + nz];
    pad_line(c, pad);
    let (px, mx, py, my) = (&f.p[l..l + nz], &f.m[l..l + nz], &f.c[l + nz..l + 2 * nz], &f.c[l - nz..l]);
    let (zp, zm, o) = (&pad[6..6 + nz], &pad[4..4 + nz], &mut out[..nz]);
    for iz in 0..nz {
        let c2 = 2.0 * c[iz];
        o[iz] = (px[iz] + mx[iz] - c2) * ihx2 + (py[iz] + my[iz] - c2) * ihy2 + (zp[iz] + zm[iz] - c2) * ihz2;
    }
}

/// Planes ix − 1, ix, ix + 1 of one field (each `ny·nz` long).
#[derive(Clone, Copy)]
struct Planes<'a> {
    m: &'a [f64],
    c: &'a [f64],
    p: &'a [f64],
}

impl<'a> Planes<'a> {
    /// The planes around `ix` of a whole field (periodic in x).
    fn of(g: &ShearGrid, f: &'a [f64], ix: usize) -> Self {
        let slab = g.ny * g.nz;
        let at = |i: i64| {
            let k = wrap(i, g.nx) * slab;
            &f[k..k + slab]
        };
        Self { m: at(ix as i64 - 1), c: at(ix as i64), p: at(ix as i64 + 1) }
    }
}

/// Largest |v| (not `f64::max`: its NaN rule blocks vectorisation; a NaN is
/// caught by the run's NaN check).
#[inline(always)]
fn abs_max(m: f64, v: f64) -> f64 {
    let a = v.abs();
    if a > m {
        a
    } else {
        m
    }
}

/// `max(m, max_i |a_i − b_i|)` (`b = None`: `max |a_i|`), in lanes of four
/// so that it vectorises (a separate pass over a line in L1: the select in a
/// running maximum keeps the loop that computes `a` from vectorising). The
/// maximum is the same in any order.
#[inline(always)]
fn line_abs_max(m: f64, a: &[f64], b: Option<&[f64]>) -> f64 {
    let mut lanes = [m; 4];
    let chunks = a.chunks_exact(4);
    let tail = chunks.remainder();
    match b {
        Some(b) => {
            let b = &b[..a.len()];
            for (p, q) in chunks.zip(b.chunks_exact(4)) {
                for k in 0..4 {
                    lanes[k] = abs_max(lanes[k], p[k] - q[k]);
                }
            }
            for (p, q) in tail.iter().zip(&b[a.len() - tail.len()..]) {
                lanes[0] = abs_max(lanes[0], p - q);
            }
        }
        None => {
            for p in chunks {
                for k in 0..4 {
                    lanes[k] = abs_max(lanes[k], p[k]);
                }
            }
            for p in tail {
                lanes[0] = abs_max(lanes[0], *p);
            }
        }
    }
    lanes.iter().fold(m, |a, &b| if b > a { b } else { a })
}

/// One Jacobi sweep of `(1 − β ∇²) u = r` on one x plane: `out = (r + β
/// Σ_neighbours/h²)/(1 + β Σ 2/h²)` at interior nodes, wall rows copied from
/// `u.c` (Dirichlet). Returns max |out − u| over the interior.
#[inline]
fn jacobi_plane(g: &ShearGrid, beta: f64, r: &[f64], u: Planes, out: &mut [f64], pad: &mut [f64]) -> f64 {
    let (ny, nz) = (g.ny, g.nz);
    let slab = ny * nz;
    let (ihx2, ihy2, ihz2) = (1.0 / (g.hx * g.hx), 1.0 / (g.hy * g.hy), 1.0 / (g.hz * g.hz));
    let inv_diag = 1.0 / (1.0 + 2.0 * beta * (ihx2 + ihy2 + ihz2));
    out[..nz].copy_from_slice(&u.c[..nz]);
    out[slab - nz..].copy_from_slice(&u.c[slab - nz..]);
    let mut dmax: f64 = 0.0;
    for iy in 1..ny - 1 {
        let l = iy * nz;
        let c = &u.c[l..l + nz];
        pad_line(c, pad);
        let (px, mx, py, my, rr) = (&u.p[l..l + nz], &u.m[l..l + nz], &u.c[l + nz..l + 2 * nz], &u.c[l - nz..l], &r[l..l + nz]);
        let (zp, zm) = (&pad[6..6 + nz], &pad[4..4 + nz]);
        let o = &mut out[l..l + nz];
        for iz in 0..nz {
            let nb = (px[iz] + mx[iz]) * ihx2 + (py[iz] + my[iz]) * ihy2 + (zp[iz] + zm[iz]) * ihz2;
            o[iz] = (rr[iz] + beta * nb) * inv_diag;
        }
        dmax = line_abs_max(dmax, o, Some(c));
    }
    dmax
}

/// The inputs of `rk_rhs` (see there).
#[derive(Clone, Copy)]
struct RkInputs<'a> {
    comp: usize,
    u: &'a [f64],
    p: &'a [f64],
    h: &'a [f64],
    ho: &'a [f64],
    coef: [f64; 4],
}

impl RkInputs<'_> {
    /// `rk_rhs` on x plane `ix`: r and the first iterate into `r`, `guess`
    /// (plane-sized). Returns max |r| (walls included).
    #[inline]
    fn plane(&self, g: &ShearGrid, ix: usize, r: &mut [f64], guess: &mut [f64], pad: &mut [f64]) -> f64 {
        let (ny, nz) = (g.ny, g.nz);
        let slab = ny * nz;
        let u = Planes::of(g, self.u, ix);
        let p = Planes::of(g, self.p, ix);
        let base = ix * slab;
        let (h, ho) = (&self.h[base..base + slab], &self.ho[base..base + slab]);
        for out in [&mut *r, &mut *guess] {
            out[..nz].copy_from_slice(&u.c[..nz]);
            out[slab - nz..].copy_from_slice(&u.c[slab - nz..]);
        }
        let mut m = u.c[..nz].iter().chain(&u.c[slab - nz..]).fold(0.0f64, |a, &v| abs_max(a, v));
        let (ihx2, ihy2, ihz2) = (1.0 / (g.hx * g.hx), 1.0 / (g.hy * g.hy), 1.0 / (g.hz * g.hz));
        let [c_lap, c_gp, c_h, c_ho] = self.coef;
        let comp = self.comp;
        for iy in 1..ny - 1 {
            let l = iy * nz;
            let c = &u.c[l..l + nz];
            pad_line(c, &mut pad[..nz + 10]);
            let (px, mx, py, my) = (&u.p[l..l + nz], &u.m[l..l + nz], &u.c[l + nz..l + 2 * nz], &u.c[l - nz..l]);
            let (hl, hol) = (&h[l..l + nz], &ho[l..l + nz]);
            let (upad, ppad) = pad.split_at_mut(nz + 10);
            // The centred pressure difference along `comp` (periodic wrap in z).
            let (pp, pm, inv2h): (&[f64], &[f64], f64) = match comp {
                0 => (&p.p[l..l + nz], &p.m[l..l + nz], 0.5 / g.hx),
                1 => (&p.c[l + nz..l + 2 * nz], &p.c[l - nz..l], 0.5 / g.hy),
                _ => {
                    pad_line(&p.c[l..l + nz], ppad);
                    (&ppad[6..6 + nz], &ppad[4..4 + nz], 0.5 / g.hz)
                }
            };
            let (zp, zm) = (&upad[6..6 + nz], &upad[4..4 + nz]);
            let (o, gl) = (&mut r[l..l + nz], &mut guess[l..l + nz]);
            for iz in 0..nz {
                let c2 = 2.0 * c[iz];
                let lap = (px[iz] + mx[iz] - c2) * ihx2 + (py[iz] + my[iz] - c2) * ihy2 + (zp[iz] + zm[iz] - c2) * ihz2;
                let dp = (pp[iz] - pm[iz]) * inv2h;
                let v = c[iz] + c_lap * lap - c_gp * dp - c_h * hl[iz] - c_ho * hol[iz];
                o[iz] = v;
                gl[iz] = v + c_lap * lap;
            }
            m = line_abs_max(m, o, None);
        }
        m
    }
}

/// One Jacobi sweep of `(1 − β ∇²) u = r` (compact Laplacian) at interior
/// nodes: `out = (r + β Σ_neighbours/h²) / (1 + β Σ 2/h²)`; wall rows of
/// `out` are copied from `u` (Dirichlet). Returns max |out − u|.
pub fn helmholtz_jacobi_sweep(g: &ShearGrid, beta: f64, r: &[f64], u: &[f64], out: &mut [f64]) -> f64 {
    let slab = g.ny * g.nz;
    out.par_chunks_mut(slab)
        .enumerate()
        .map_init(|| vec![0.0; g.nz + 10], |pad, (ix, o)| jacobi_plane(g, beta, &r[ix * slab..(ix + 1) * slab], Planes::of(g, u, ix), o, pad))
        .reduce(|| 0.0, |a, b| if a > b { a } else { b })
}

/// The explicit part of one RK3 substep for velocity component `comp`,
/// fused with its 2nd-order Laplacian and the component of the centred
/// pressure gradient (docs/methods.md §4, steps 1–2 right-hand side):
/// `r = u + c_lap ∇²u − c_gp ∂p − c_h H − c_ho H_old` at interior nodes,
/// wall rows copied from `u`. Returns max |r|.
///
/// Also writes `r + c_lap ∇²u` to `guess` (walls from `u`): for `c_lap = β`
/// the first-order solution of `(1 − β∇²) u* = r`, an initial iterate whose
/// error is `β∇²(u* − u)` instead of `β∇²u*` (one Jacobi sweep fewer to
/// round-off).
#[allow(clippy::too_many_arguments)]
pub fn rk_rhs(g: &ShearGrid, comp: usize, u: &[f64], p: &[f64], h: &[f64], ho: &[f64], coef: [f64; 4], r: &mut [f64], guess: &mut [f64]) -> f64 {
    assert_eq!(guess.len(), u.len(), "rk_rhs: guess size");
    let slab = g.ny * g.nz;
    let inp = RkInputs { comp, u, p, h, ho, coef };
    r.par_chunks_mut(slab)
        .zip(guess.par_chunks_mut(slab))
        .enumerate()
        .map_init(|| vec![0.0; 2 * (g.nz + 10)], |pad, (ix, (rs, gs))| inp.plane(g, ix, rs, gs, pad))
        .reduce(|| 0.0, |a, b| if a > b { a } else { b })
}

/// `rk_rhs` followed by `sweeps` Jacobi sweeps from its first iterate, in
/// one pass over the grid (docs/methods.md §4, steps 1–2): each x plane goes
/// through the right-hand side and the sweeps while its neighbours are in
/// cache, instead of the field going through memory once per sweep. Each
/// task takes a block of x planes and recomputes the `sweeps` planes either
/// side of it that the stencil needs (every plane is computed by the same
/// arithmetic as the separate passes, so the result is bitwise theirs and
/// independent of the blocking). The scratch planes are allocated once.
pub struct FusedHelmholtz {
    g: ShearGrid,
    sweeps: usize,
    /// x planes per block (one block per task; nx is a multiple).
    block: usize,
    scratch: Vec<FusedScratch>,
}

/// One task's planes: r for the last `sweeps + 1` planes, three planes of
/// each iterate level below the last, and the z padding.
struct FusedScratch {
    r: Vec<Vec<f64>>,
    levels: Vec<[Vec<f64>; 3]>,
    pad: Vec<f64>,
}

impl FusedHelmholtz {
    /// `sweeps ≥ 1` Jacobi sweeps after the right-hand side, blocks for the
    /// current rayon pool.
    pub fn new(g: ShearGrid, sweeps: usize) -> Self {
        assert!(sweeps >= 1, "FusedHelmholtz needs at least one sweep");
        let slab = g.ny * g.nz;
        // Equal blocks: the largest divisor of nx up to the thread count.
        let most = rayon::current_num_threads().clamp(1, g.nx);
        let blocks = (1..=most).rev().find(|b| g.nx % b == 0).unwrap_or(1);
        let block = g.nx / blocks;
        let plane = || vec![0.0; slab];
        let scratch = (0..blocks)
            .map(|_| FusedScratch { r: (0..=sweeps).map(|_| plane()).collect(), levels: (0..sweeps).map(|_| [plane(), plane(), plane()]).collect(), pad: vec![0.0; 2 * (g.nz + 10)] })
            .collect();
        Self { g, sweeps, block, scratch }
    }

    pub fn sweeps(&self) -> usize {
        self.sweeps
    }

    /// `out` ← the iterate after `sweeps` sweeps of `(1 − β∇²) u* = r`, r
    /// as `rk_rhs(comp, u, p, h, ho, coef)` builds it (walls from `u`).
    /// Returns (max |r|, max |change| of the last sweep).
    #[allow(clippy::too_many_arguments)]
    pub fn solve(&mut self, comp: usize, u: &[f64], p: &[f64], h: &[f64], ho: &[f64], coef: [f64; 4], beta: f64, out: &mut [f64]) -> (f64, f64) {
        let g = self.g;
        let slab = g.ny * g.nz;
        assert!(u.len() == g.len() && out.len() == g.len(), "FusedHelmholtz: field size");
        let inp = RkInputs { comp, u, p, h, ho, coef };
        let k = self.sweeps as i64;
        let block = self.block;
        self.scratch
            .par_iter_mut()
            .zip(out.par_chunks_mut(block * slab))
            .enumerate()
            .map(|(b, (s, out))| {
                let (x0, x1) = ((b * block) as i64, ((b + 1) * block) as i64);
                let (mut rmax, mut dmax) = (0.0f64, 0.0f64);
                let ring = |i: i64, n: usize| i.rem_euclid(n as i64) as usize;
                for j in x0 - k..x1 + k {
                    // Level 0 (r and the first iterate) at plane j.
                    let nr = s.r.len();
                    let m = inp.plane(&g, wrap(j, g.nx), &mut s.r[ring(j, nr)], &mut s.levels[0][ring(j, 3)], &mut s.pad);
                    if (x0..x1).contains(&j) {
                        rmax = if m > rmax { m } else { rmax };
                    }
                    // Level l at plane j − l, where level l − 1 now has its planes j − l ± 1.
                    for l in 1..=k {
                        let i = j - l;
                        if i < x0 - k + l || i >= x1 + k - l {
                            continue;
                        }
                        let (below, above) = s.levels.split_at_mut(l as usize);
                        let prev = &below[l as usize - 1];
                        let planes = Planes { m: &prev[ring(i - 1, 3)], c: &prev[ring(i, 3)], p: &prev[ring(i + 1, 3)] };
                        let r = &s.r[ring(i, s.r.len())];
                        if l == k {
                            let o = &mut out[(i - x0) as usize * slab..(i - x0 + 1) as usize * slab];
                            let d = jacobi_plane(&g, beta, r, planes, o, &mut s.pad);
                            dmax = if d > dmax { d } else { dmax };
                        } else {
                            jacobi_plane(&g, beta, r, planes, &mut above[0][ring(i, 3)], &mut s.pad);
                        }
                    }
                }
                (rmax, dmax)
            })
            .reduce(|| (0.0, 0.0), |(a, b), (r, d)| (if r > a { r } else { a }, if d > b { d } else { b }))
    }
}

/// Contraction factor of the Jacobi iteration for `(1 − β ∇²)`.
pub fn jacobi_contraction(g: &ShearGrid, beta: f64) -> f64 {
    let s = 2.0 * beta * (1.0 / (g.hx * g.hx) + 1.0 / (g.hy * g.hy) + 1.0 / (g.hz * g.hz));
    s / (1.0 + s)
}

/// 2nd-order centred divergence at interior nodes (0 on the walls).
pub fn divergence(g: &ShearGrid, u: &[Vec<f64>; 3], out: &mut [f64]) {
    divergence_scaled(g, u, 1.0, out);
}

/// [`divergence`] times `scale` (the product taken last, so the values are
/// those of scaling the divergence afterwards).
pub fn divergence_scaled(g: &ShearGrid, u: &[Vec<f64>; 3], scale: f64, out: &mut [f64]) {
    let (ny, nz) = (g.ny, g.nz);
    let slab = ny * nz;
    let (ax, ay, az) = (0.5 / g.hx, 0.5 / g.hy, 0.5 / g.hz);
    interior_lines(g, out, |ix, iy, o, pad| {
        let (xp, xm) = (wrap(ix as i64 + 1, g.nx) * slab + iy * nz, wrap(ix as i64 - 1, g.nx) * slab + iy * nz);
        let l = ix * slab + iy * nz;
        pad_line(&u[2][l..l + nz], pad);
        let (pu, mu) = (&u[0][xp..xp + nz], &u[0][xm..xm + nz]);
        let (pv, mv) = (&u[1][l + nz..l + 2 * nz], &u[1][l - nz..l]);
        for iz in 0..nz {
            o[iz] = ((pu[iz] - mu[iz]) * ax + (pv[iz] - mv[iz]) * ay + (pad[iz + 6] - pad[iz + 4]) * az) * scale;
        }
    });
}

/// 2nd-order centred gradient at interior nodes (0 on the walls); uses the
/// wall-row values of `f` for the y difference at the first interior nodes.
pub fn gradient(g: &ShearGrid, f: &[f64], out: &mut [Vec<f64>; 3]) {
    let (ny, nz) = (g.ny, g.nz);
    let slab = ny * nz;
    let (ax, ay, az) = (0.5 / g.hx, 0.5 / g.hy, 0.5 / g.hz);
    let [o0, o1, o2] = out;
    interior_lines(g, o0, |ix, iy, o, _| {
        let (xp, xm) = (wrap(ix as i64 + 1, g.nx) * slab + iy * nz, wrap(ix as i64 - 1, g.nx) * slab + iy * nz);
        for iz in 0..nz {
            o[iz] = (f[xp + iz] - f[xm + iz]) * ax;
        }
    });
    interior_lines(g, o1, |ix, iy, o, _| {
        let l = ix * slab + iy * nz;
        for iz in 0..nz {
            o[iz] = (f[l + nz + iz] - f[l - nz + iz]) * ay;
        }
    });
    interior_lines(g, o2, |ix, iy, o, pad| {
        let l = ix * slab + iy * nz;
        pad_line(&f[l..l + nz], pad);
        for iz in 0..nz {
            o[iz] = (pad[iz + 6] - pad[iz + 4]) * az;
        }
    });
}

/// `u ← u − c ∇f` at interior nodes (walls untouched): the same values as
/// [`gradient`] followed by `u_i −= c (∇f)_i`, in one pass without the
/// gradient's work arrays.
pub fn subtract_gradient(g: &ShearGrid, f: &[f64], c: f64, u: &mut [Vec<f64>; 3]) {
    let (ny, nz) = (g.ny, g.nz);
    let slab = ny * nz;
    let (ax, ay, az) = (0.5 / g.hx, 0.5 / g.hy, 0.5 / g.hz);
    let [u0, u1, u2] = u;
    u0.par_chunks_mut(slab).zip(u1.par_chunks_mut(slab)).zip(u2.par_chunks_mut(slab)).enumerate().for_each_init(
        || vec![0.0; nz + 10],
        |pad, (ix, ((s0, s1), s2))| {
            for iy in 1..ny - 1 {
                let (xp, xm) = (wrap(ix as i64 + 1, g.nx) * slab + iy * nz, wrap(ix as i64 - 1, g.nx) * slab + iy * nz);
                let l = ix * slab + iy * nz;
                let line = iy * nz..(iy + 1) * nz;
                pad_line(&f[l..l + nz], pad);
                for (iz, v) in s0[line.clone()].iter_mut().enumerate() {
                    *v -= c * ((f[xp + iz] - f[xm + iz]) * ax);
                }
                for (iz, v) in s1[line.clone()].iter_mut().enumerate() {
                    *v -= c * ((f[l + nz + iz] - f[l - nz + iz]) * ay);
                }
                for (iz, v) in s2[line].iter_mut().enumerate() {
                    *v -= c * ((pad[iz + 6] - pad[iz + 4]) * az);
                }
            }
        },
    );
}

/// `p ← p + φ − β ∇²φ` (∇²φ = 0 on the walls, as [`laplacian`] gives it):
/// the same values as `laplacian` into a work array and the update, in one
/// pass.
pub fn add_pressure_correction(g: &ShearGrid, phi: &[f64], beta: f64, p: &mut [f64]) {
    let (ny, nz) = (g.ny, g.nz);
    let slab = ny * nz;
    p.par_chunks_mut(slab).enumerate().for_each_init(
        || (vec![0.0; nz + 10], vec![0.0; nz]),
        |(pad, lap), (ix, s)| {
            let planes = Planes::of(g, phi, ix);
            // Walls: ∇²φ = 0 there, and φ − β·0 is φ exactly.
            for iy in [0, ny - 1] {
                for (v, f) in s[iy * nz..(iy + 1) * nz].iter_mut().zip(&planes.c[iy * nz..(iy + 1) * nz]) {
                    *v += f;
                }
            }
            for iy in 1..ny - 1 {
                lap_line(g, planes, iy, pad, lap);
                let c = &planes.c[iy * nz..(iy + 1) * nz];
                for ((v, f), l) in s[iy * nz..(iy + 1) * nz].iter_mut().zip(c).zip(lap.iter()) {
                    *v += f - beta * l;
                }
            }
        },
    );
}

/// Vorticity ω = ∇ × u with 2nd-order centred differences at interior
/// nodes and one-sided y differences on the walls (x, z centred everywhere).
pub fn vorticity(g: &ShearGrid, u: &[Vec<f64>; 3], out: &mut [Vec<f64>; 3]) {
    let (ny, nz) = (g.ny, g.nz);
    let slab = ny * nz;
    let (ax, az) = (0.5 / g.hx, 0.5 / g.hz);
    let [o0, o1, o2] = out;
    o0.par_chunks_mut(slab).zip(o1.par_chunks_mut(slab)).zip(o2.par_chunks_mut(slab)).enumerate().for_each(|(ix, ((wx, wy), wz))| {
        let (xp, xm) = (wrap(ix as i64 + 1, g.nx) * slab, wrap(ix as i64 - 1, g.nx) * slab);
        let base = ix * slab;
        for iy in 0..ny {
            let (jp, jm, ay) = if iy == 0 {
                (1, 0, 1.0 / g.hy)
            } else if iy == ny - 1 {
                (ny - 1, ny - 2, 1.0 / g.hy)
            } else {
                (iy + 1, iy - 1, 0.5 / g.hy)
            };
            for iz in 0..nz {
                let (zp, zm) = (wrap(iz as i64 + 1, nz), wrap(iz as i64 - 1, nz));
                let at = |c: usize, b: usize, j: usize, k: usize| u[c][b + j * nz + k];
                let dudy = (at(0, base, jp, iz) - at(0, base, jm, iz)) * ay;
                let dwdy = (at(2, base, jp, iz) - at(2, base, jm, iz)) * ay;
                let dvdx = (at(1, xp, iy, iz) - at(1, xm, iy, iz)) * ax;
                let dwdx = (at(2, xp, iy, iz) - at(2, xm, iy, iz)) * ax;
                let dudz = (at(0, base, iy, zp) - at(0, base, iy, zm)) * az;
                let dvdz = (at(1, base, iy, zp) - at(1, base, iy, zm)) * az;
                let k = iy * nz + iz;
                wx[k] = dwdy - dvdz;
                wy[k] = dudz - dwdx;
                wz[k] = dvdx - dudy;
            }
        }
    });
}

/// One 1-D filter pass along `axis` (0 x, 1 y, 2 z), written to `out` at
/// every node; y uses the linear-extrapolation ghosts.
pub fn filter_axis(g: &ShearGrid, f: &[f64], out: &mut [f64], axis: usize) {
    let (ny, nz) = (g.ny, g.nz);
    let slab = ny * nz;
    let w = &FILTER[1..];
    out.par_chunks_mut(slab).enumerate().for_each_init(
        || vec![0.0; nz + 10],
        |pad, (ix, s)| {
            let (xp, xm) = x_offsets(g, ix);
            let base = ix * slab;
            for iy in 0..ny {
                let line = iy * nz;
                let o = &mut s[line..line + nz];
                let c = &f[base + line..base + line + nz];
                for iz in 0..nz {
                    o[iz] = FILTER[0] * c[iz];
                }
                match axis {
                    0 => x_stencil(f, &xp, &xm, line, nz, w, true, o),
                    1 => y_stencil(&f[base..base + slab], ny, nz, iy, w, true, o),
                    _ => z_stencil(c, pad, w, true, o),
                }
            }
        },
    );
}

/// Filter and blend one field: `u ← (1 − q) u + q F_x F_y F_z u` at
/// interior nodes (wall values are kept). `work` is a field-sized work
/// array. Two passes over memory: the z and y passes per x slab (the
/// z-filtered slab stays in cache), then the x pass with the blend.
pub fn filter_blend(g: &ShearGrid, u: &mut [f64], q: f64, work: &mut [f64]) {
    let (ny, nz) = (g.ny, g.nz);
    let slab = ny * nz;
    let w = &FILTER[1..];
    let src = &*u;
    work.par_chunks_mut(slab).enumerate().for_each_init(
        || (vec![0.0; nz + 10], vec![0.0; slab]),
        |(pad, zs), (ix, s)| {
            let base = ix * slab;
            for iy in 0..ny {
                let line = iy * nz;
                let c = &src[base + line..base + line + nz];
                let o = &mut zs[line..line + nz];
                for iz in 0..nz {
                    o[iz] = FILTER[0] * c[iz];
                }
                z_stencil(c, pad, w, true, o);
            }
            for iy in 0..ny {
                let line = iy * nz;
                let o = &mut s[line..line + nz];
                for iz in 0..nz {
                    o[iz] = FILTER[0] * zs[line + iz];
                }
                y_stencil(zs, ny, nz, iy, w, true, o);
            }
        },
    );
    let f = &*work;
    u.par_chunks_mut(slab).enumerate().for_each_init(
        || vec![0.0; nz],
        |o, (ix, s)| {
            let (xp, xm) = x_offsets(g, ix);
            let base = ix * slab;
            for iy in 1..ny - 1 {
                let line = iy * nz;
                for iz in 0..nz {
                    o[iz] = FILTER[0] * f[base + line + iz];
                }
                x_stencil(f, &xp, &xm, line, nz, w, true, o);
                for (v, fv) in s[line..line + nz].iter_mut().zip(o.iter()) {
                    *v = (1.0 - q) * *v + q * fv;
                }
            }
        },
    );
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
            convective(&g, &u, &[zeros.clone(), zeros.clone(), zeros.clone()], &mut h);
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
    fn convective_fused_pass_equals_the_three_stencils_bitwise() {
        // Random u and F: every line, wall-adjacent (stencil path) and
        // interior (fused path), against the derivatives taken one stencil
        // at a time.
        let g = ShearGrid::cube(24).unwrap();
        let mut rng = dem::rng::Rng::new(11);
        let mut rnd = || (0..g.len()).map(|_| rng.uniform() - 0.5).collect::<Vec<f64>>();
        let u = [rnd(), rnd(), rnd()];
        let f = [rnd(), rnd(), rnd()];
        let mut h = [vec![0.0; g.len()], vec![0.0; g.len()], vec![0.0; g.len()]];
        convective(&g, &u, &f, &mut h);
        let (ny, nz) = (g.ny, g.nz);
        let slab = ny * nz;
        let mut pad = vec![0.0; nz + 10];
        for ix in 0..g.nx {
            let (xp, xm) = x_offsets(&g, ix);
            let base = ix * slab;
            for iy in 1..ny - 1 {
                let line = iy * nz;
                for comp in 0..3 {
                    let (mut dx, mut dy, mut dz) = (vec![0.0; nz], vec![0.0; nz], vec![0.0; nz]);
                    x_stencil(&u[comp], &xp, &xm, line, nz, &D10, false, &mut dx);
                    y_stencil(&u[comp][base..base + slab], ny, nz, iy, &D10, false, &mut dy);
                    z_stencil(&u[comp][base + line..base + line + nz], &mut pad, &D10, false, &mut dz);
                    for iz in 0..nz {
                        let k = base + line + iz;
                        let want = u[0][k] * dx[iz] * (1.0 / g.hx) + u[1][k] * dy[iz] * (1.0 / g.hy) + u[2][k] * dz[iz] * (1.0 / g.hz) - f[comp][k];
                        assert_eq!(h[comp][k].to_bits(), want.to_bits(), "comp {comp} at ({ix}, {iy}, {iz})");
                    }
                }
            }
        }
    }

    #[test]
    fn filter_blend_equals_its_three_passes_and_the_blend_bitwise() {
        let g = ShearGrid::cube(20).unwrap();
        let mut rng = dem::rng::Rng::new(5);
        let u: Vec<f64> = (0..g.len()).map(|_| rng.uniform() - 0.5).collect();
        let (mut t1, mut t2) = (vec![0.0; g.len()], vec![0.0; g.len()]);
        filter_axis(&g, &u, &mut t1, 2);
        filter_axis(&g, &t1, &mut t2, 1);
        filter_axis(&g, &t2, &mut t1, 0);
        let q = 0.05;
        let want: Vec<f64> = (0..g.len()).map(|k| if k % (g.ny * g.nz) < g.nz || k % (g.ny * g.nz) >= (g.ny - 1) * g.nz { u[k] } else { (1.0 - q) * u[k] + q * t1[k] }).collect();
        let mut got = u.clone();
        filter_blend(&g, &mut got, q, &mut t2);
        assert!(got.iter().zip(&want).all(|(a, b)| a.to_bits() == b.to_bits()));
    }

    #[test]
    fn fused_projection_updates_equal_their_parts_bitwise() {
        let g = ShearGrid::cube(16).unwrap();
        let mut rng = dem::rng::Rng::new(9);
        let mut rnd = || (0..g.len()).map(|_| rng.uniform() - 0.5).collect::<Vec<f64>>();
        let (phi, p0) = (rnd(), rnd());
        let u = [rnd(), rnd(), rnd()];
        let (c, beta) = (0.013, 2.7e-6);
        // u − c ∇φ.
        let mut gp = [vec![0.0; g.len()], vec![0.0; g.len()], vec![0.0; g.len()]];
        gradient(&g, &phi, &mut gp);
        let mut got = u.clone();
        subtract_gradient(&g, &phi, c, &mut got);
        for k in 0..3 {
            let want: Vec<f64> = u[k].iter().zip(&gp[k]).map(|(a, b)| a - c * b).collect();
            assert!(got[k].iter().zip(&want).all(|(a, b)| a.to_bits() == b.to_bits()), "component {k}");
        }
        // p + φ − β ∇²φ.
        let mut lap = vec![0.0; g.len()];
        laplacian(&g, &phi, &mut lap);
        let want: Vec<f64> = (0..g.len()).map(|k| p0[k] + (phi[k] - beta * lap[k])).collect();
        let mut p = p0.clone();
        add_pressure_correction(&g, &phi, beta, &mut p);
        assert!(p.iter().zip(&want).all(|(a, b)| a.to_bits() == b.to_bits()));
        // D u / c.
        let mut d = vec![0.0; g.len()];
        divergence(&g, &u, &mut d);
        let mut ds = vec![0.0; g.len()];
        divergence_scaled(&g, &u, 1.0 / c, &mut ds);
        assert!(d.iter().zip(&ds).all(|(a, b)| (a * (1.0 / c)).to_bits() == b.to_bits()));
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
        convective(&g, &u, &[zeros.clone(), zeros.clone(), zeros.clone()], &mut h);
        assert!(h.iter().all(|c| c.iter().all(|v| v.abs() < 1e-15)));
        let mut lap = zeros.clone();
        laplacian(&g, &u0, &mut lap);
        assert!(lap.iter().all(|v| v.abs() < 1e-12));
        let mut f = u0.clone();
        let mut t1 = zeros.clone();
        filter_blend(&g, &mut f, 0.05, &mut t1);
        assert!(f.iter().zip(&u0).all(|(a, b)| (a - b).abs() < 1e-15));
        // The y ghosts extrapolate linearly: the y derivative of y/2 is exact at the walls' neighbours too.
        let v = [zeros.clone(), zeros.clone(), zeros.clone()];
        let w = [zeros.clone(), vec![1.0; g.len()], u0.clone()];
        let mut h = v;
        convective(&g, &w, &[zeros.clone(), zeros.clone(), zeros.clone()], &mut h);
        for iy in 1..g.ny - 1 {
            assert!((h[2][g.idx(0, iy, 0)] - 0.5).abs() < 1e-13);
        }
    }

    #[test]
    fn fused_rk_rhs_equals_its_parts() {
        let g = ShearGrid::cube(16).unwrap();
        let mut rng = dem::rng::Rng::new(6);
        let mut rnd = || (0..g.len()).map(|_| rng.uniform() - 0.5).collect::<Vec<f64>>();
        let (u, p, h, ho) = (rnd(), rnd(), rnd(), rnd());
        let coef = [0.3, 0.7, 1.1, -0.4];
        let mut lap = vec![0.0; g.len()];
        laplacian(&g, &u, &mut lap);
        let mut gp = [vec![0.0; g.len()], vec![0.0; g.len()], vec![0.0; g.len()]];
        gradient(&g, &p, &mut gp);
        for comp in 0..3 {
            let mut r = vec![0.0; g.len()];
            let mut guess = vec![0.0; g.len()];
            let m = rk_rhs(&g, comp, &u, &p, &h, &ho, coef, &mut r, &mut guess);
            let mut mx: f64 = 0.0;
            for ix in 0..g.nx {
                for iy in 0..g.ny {
                    for iz in 0..g.nz {
                        let k = g.idx(ix, iy, iz);
                        let want = if iy == 0 || iy == g.ny - 1 { u[k] } else { u[k] + coef[0] * lap[k] - coef[1] * gp[comp][k] - coef[2] * h[k] - coef[3] * ho[k] };
                        assert!((r[k] - want).abs() < 1e-13, "comp {comp} at ({ix}, {iy}, {iz})");
                        let want_guess = if iy == 0 || iy == g.ny - 1 { u[k] } else { want + coef[0] * lap[k] };
                        assert!((guess[k] - want_guess).abs() < 1e-13, "guess, comp {comp} at ({ix}, {iy}, {iz})");
                        mx = mx.max(want.abs());
                    }
                }
            }
            assert!((m - mx).abs() < 1e-13);
        }
    }

    #[test]
    fn fused_helmholtz_equals_rk_rhs_and_its_sweeps_bitwise_for_any_blocking() {
        // n = 18: 1, 2 and 3 threads give 1, 2 and 3 blocks of x planes.
        let g = ShearGrid::cube(18).unwrap();
        let mut rng = dem::rng::Rng::new(9);
        let mut rnd = || (0..g.len()).map(|_| rng.uniform() - 0.5).collect::<Vec<f64>>();
        let (u, p, h, ho) = (rnd(), rnd(), rnd(), rnd());
        let coef = [0.002, 0.7, 1.1, -0.4];
        let beta = 0.002;
        for comp in 0..3 {
            for sweeps in 1..=3 {
                // The separate passes.
                let (mut r, mut it, mut next) = (vec![0.0; g.len()], vec![0.0; g.len()], vec![0.0; g.len()]);
                let rmax = rk_rhs(&g, comp, &u, &p, &h, &ho, coef, &mut r, &mut it);
                let mut d = 0.0;
                for _ in 0..sweeps {
                    d = helmholtz_jacobi_sweep(&g, beta, &r, &it, &mut next);
                    std::mem::swap(&mut it, &mut next);
                }
                for threads in 1..=3 {
                    let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build().unwrap();
                    let (got, (fr, fd)) = pool.install(|| {
                        let mut f = FusedHelmholtz::new(g, sweeps);
                        assert_eq!(f.scratch.len(), threads);
                        let mut out = vec![0.0; g.len()];
                        let res = f.solve(comp, &u, &p, &h, &ho, coef, beta, &mut out);
                        (out, res)
                    });
                    assert!(got.iter().zip(&it).all(|(a, b)| a.to_bits() == b.to_bits()), "comp {comp}, {sweeps} sweeps, {threads} threads");
                    assert_eq!((fr.to_bits(), fd.to_bits()), (rmax.to_bits(), d.to_bits()), "comp {comp}, {sweeps} sweeps, {threads} threads");
                }
            }
        }
    }

    #[test]
    fn line_abs_max_is_the_largest_magnitude_for_every_length() {
        for n in 0..11 {
            let a: Vec<f64> = (0..n).map(|i| ((i * 37) % 11) as f64 - 5.3).collect();
            let b: Vec<f64> = (0..n + 2).map(|i| ((i * 17) % 7) as f64 * 0.7).collect();
            let want_a = a.iter().fold(0.25f64, |m, v| m.max(v.abs()));
            let want_ab = a.iter().zip(&b).fold(0.25f64, |m, (x, y)| m.max((x - y).abs()));
            assert_eq!(line_abs_max(0.25, &a, None), want_a, "n = {n}");
            assert_eq!(line_abs_max(0.25, &a, Some(&b)), want_ab, "n = {n}");
        }
    }
}
