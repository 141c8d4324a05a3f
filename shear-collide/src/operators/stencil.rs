//! The stencils and line helpers the operators share: the 10th-order and
//! filter stencils along each axis with their ghosts, padded z lines, the
//! three x planes around a plane, and vectorising maxima.
use super::ShearGrid;
use rayon::prelude::*;

/// Value at y index `j` (possibly a ghost) of the column starting at `base`
/// with stride `nz`: linear extrapolation through the wall node and the
/// first interior node beyond either wall.
#[inline(always)]
pub(super) fn ycol(f: &[f64], base: usize, nz: usize, ny: usize, j: i64) -> f64 {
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
pub(super) fn wrap(i: i64, n: usize) -> usize {
    i.rem_euclid(n as i64) as usize
}

/// Add `Σ_m c_m (f(+m) − f(−m))` (antisymmetric, `sym = false`) or
/// `Σ_m c_m (f(+m) + f(−m))` (`sym = true`) along y to `out` for the line
/// (ix, iy, ·) of a slab; rows beyond the walls are linear extrapolations.
#[inline]
pub(super) fn y_stencil(slab: &[f64], ny: usize, nz: usize, iy: usize, coef: &[f64], sym: bool, out: &mut [f64]) {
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
pub(super) fn x_stencil(f: &[f64], xp: &[usize], xm: &[usize], line: usize, nz: usize, coef: &[f64], sym: bool, out: &mut [f64]) {
    let sgn = if sym { 1.0 } else { -1.0 };
    let p: [&[f64]; 5] = std::array::from_fn(|m| &f[xp[m] + line..xp[m] + line + nz]);
    let q: [&[f64]; 5] = std::array::from_fn(|m| &f[xm[m] + line..xm[m] + line + nz]);
    stencil5(p, q, coef, sgn, out);
}

/// The same along z on a line copied into `pad` with five periodic ghosts each side.
#[inline]
pub(super) fn z_stencil(line: &[f64], pad: &mut [f64], coef: &[f64], sym: bool, out: &mut [f64]) {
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
pub(super) fn pad_periodic(line: &[f64], pad: &mut [f64], r: usize) {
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
pub(super) fn stencil5(p: [&[f64]; 5], q: [&[f64]; 5], coef: &[f64], sgn: f64, out: &mut [f64]) {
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
pub(super) fn x_offsets(g: &ShearGrid, ix: usize) -> ([usize; 5], [usize; 5]) {
    let slab = g.ny * g.nz;
    let mut xp = [0; 5];
    let mut xm = [0; 5];
    for m in 0..5 {
        xp[m] = wrap(ix as i64 + m as i64 + 1, g.nx) * slab;
        xm[m] = wrap(ix as i64 - m as i64 - 1, g.nx) * slab;
    }
    (xp, xm)
}

/// Run `body(ix, iy, line_out, slab_base)` over the interior lines of a
/// field, in parallel over x slabs; wall rows of `out` are set to 0.
pub(super) fn interior_lines(g: &ShearGrid, out: &mut [f64], body: impl Fn(usize, usize, &mut [f64], &mut [f64]) + Sync) {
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

/// `f(iz, c[iz + 1], c[iz − 1])` at every node of a periodic z line `c`
/// (the compact stencils' z neighbours, wrapped at the two ends) without
/// copying the line into a padded buffer: the interior nodes in one loop
/// that vectorises, the two end nodes apart. `f` sees the same values as
/// with `pad_line`, so the results are bitwise the padded ones.
#[inline(always)]
pub(super) fn z_line(c: &[f64], mut f: impl FnMut(usize, f64, f64)) {
    let nz = c.len();
    debug_assert!(nz >= 2);
    f(0, c[1], c[nz - 1]);
    for iz in 1..nz - 1 {
        f(iz, c[iz + 1], c[iz - 1]);
    }
    f(nz - 1, c[0], c[nz - 2]);
}

/// `out[iz] = f(iz, c[iz + 1], c[iz − 1])` along a periodic z line `c`
/// ([`z_line`]).
#[inline(always)]
pub(super) fn z_neighbours(c: &[f64], out: &mut [f64], f: impl Fn(usize, f64, f64) -> f64) {
    let out = &mut out[..c.len()];
    z_line(c, |iz, zp, zm| out[iz] = f(iz, zp, zm));
}

/// Copy a z line into `pad` with one periodic ghost on each side (at pad[4], pad[5 + nz]).
#[inline]
pub(super) fn pad_line(line: &[f64], pad: &mut [f64]) {
    let nz = line.len();
    pad[5..5 + nz].copy_from_slice(line);
    pad[4] = line[nz - 1];
    pad[5 + nz] = line[0];
}

/// Planes ix − 1, ix, ix + 1 of one field (each `ny·nz` long).
#[derive(Clone, Copy)]
pub(super) struct Planes<'a> {
    pub(super) m: &'a [f64],
    pub(super) c: &'a [f64],
    pub(super) p: &'a [f64],
}

impl<'a> Planes<'a> {
    /// The planes around `ix` of a whole field (periodic in x).
    pub(super) fn of(g: &ShearGrid, f: &'a [f64], ix: usize) -> Self {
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
pub(super) fn abs_max(m: f64, v: f64) -> f64 {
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
pub(super) fn line_abs_max(m: f64, a: &[f64], b: Option<&[f64]>) -> f64 {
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
