//! The explicit RK3 right-hand side and the Jacobi sweeps of the implicit
//! `(1 − β∇²)` solve, separate and fused in one pass (docs/methods.md §4,
//! steps 1–2).
use super::stencil::{abs_max, line_abs_max, pad_line, wrap, z_neighbours, Planes};
use super::ShearGrid;
use rayon::prelude::*;

/// One Jacobi sweep of `(1 − β ∇²) u = r` on one x plane: `out = (r + β
/// Σ_neighbours/h²)/(1 + β Σ 2/h²)` at interior nodes, wall rows copied from
/// `u.c` (Dirichlet). Returns max |out − u| over the interior when
/// `change` (else 0: an intermediate sweep of the fused solve).
#[inline]
fn jacobi_plane(g: &ShearGrid, beta: f64, r: &[f64], u: Planes, out: &mut [f64], change: bool) -> f64 {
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
        let (px, mx, py, my, rr) = (&u.p[l..l + nz], &u.m[l..l + nz], &u.c[l + nz..l + 2 * nz], &u.c[l - nz..l], &r[l..l + nz]);
        let o = &mut out[l..l + nz];
        z_neighbours(c, o, |iz, zp, zm| {
            let nb = (px[iz] + mx[iz]) * ihx2 + (py[iz] + my[iz]) * ihy2 + (zp + zm) * ihz2;
            (rr[iz] + beta * nb) * inv_diag
        });
        if change {
            dmax = line_abs_max(dmax, o, Some(c));
        }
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
        .map(|(ix, o)| jacobi_plane(g, beta, &r[ix * slab..(ix + 1) * slab], Planes::of(g, u, ix), o, true))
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
    pub(super) scratch: Vec<FusedScratch>,
}

/// One task's planes: r for the last `sweeps + 1` planes, three planes of
/// each iterate level below the last, and the z padding.
pub(super) struct FusedScratch {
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
                            let d = jacobi_plane(&g, beta, r, planes, o, true);
                            dmax = if d > dmax { d } else { dmax };
                        } else {
                            jacobi_plane(&g, beta, r, planes, &mut above[0][ring(i, 3)], false);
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
