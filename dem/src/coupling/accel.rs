//! The fluid acceleration `Du/Dt = ∂u/∂t + (u·∇)u` on the grid, for the
//! pressure-gradient and added-mass forces (docs/methods.md §1.4), the same for
//! both stages.
//!
//! Each stage supplies `∂u/∂t` from its solver (stage 1: the spectral
//! difference of the last two steps' velocity; stage 2: the backward
//! difference `(uⁿ − uⁿ⁻¹)/Δt`); [`add_convective`] adds the convective
//! term `u_j ∂_j u_i` with second-order centred differences (second-order
//! one-sided at the ends of a bounded axis, so a linear profile such as
//! Couette flow is differentiated exactly everywhere).
use crate::grid::UniformGrid;
use rayon::prelude::*;

/// `out_i += u_j ∂_j u_i` at every node of `grid` (all arrays in the grid's
/// layout, x slowest).
pub fn add_convective(grid: &UniformGrid, u: [&[f64]; 3], out: [&mut [f64]; 3]) {
    convective_pass(grid, u, None, None, out);
}

/// `out_i = (u_i − prev_i)/Δt + u_j ∂_j u_i` (with `inv_dt` = 1/Δt), then
/// `prev = u`, in one pass: the backward-difference `Du/Dt` of stage 2,
/// leaving `prev` ready for the next step. With `slabs`, `out` is formed
/// only on the x slabs marked true (those the particles' stencils reach;
/// [`slabs_reached`]) and left as it was elsewhere; `prev` is updated on
/// every slab.
pub fn backward_acceleration(grid: &UniformGrid, u: [&[f64]; 3], prev: [&mut [f64]; 3], inv_dt: f64, slabs: Option<&[bool]>, out: [&mut [f64]; 3]) {
    convective_pass(grid, u, Some((prev, inv_dt)), slabs, out);
}

/// Marks in `need` (one flag per x slab of `grid`) the slabs within
/// `reach` along x of any of the positions `x` (node `i` at
/// `origin + i Δx`, wrapped on a periodic x axis).
pub fn slabs_reached(grid: &UniformGrid, x: impl Iterator<Item = f64>, reach: f64, need: &mut [bool]) {
    let n = grid.n[0] as i64;
    assert_eq!(need.len(), n as usize, "one flag per x slab");
    need.iter_mut().for_each(|v| *v = false);
    let h = grid.spacing[0];
    for x in x {
        let lo = ((x - reach - grid.origin[0]) / h).floor() as i64;
        let hi = ((x + reach - grid.origin[0]) / h).ceil() as i64;
        if hi - lo + 1 >= n {
            need.iter_mut().for_each(|v| *v = true);
            return;
        }
        for i in lo..=hi {
            if let Some(k) = grid.resolve(0, i) {
                need[k] = true;
            }
        }
    }
}

/// The interior nodes of one z row: `o += u_j ∂_j u_i` (or `o = (u_i −
/// prev_i)/Δt + u_j ∂_j u_i` with `prev`) from the row's x and y
/// neighbour rows with weights `xw`, `yw` and the centred z difference of
/// `zp − zm`; every slice cut to the row's length, so the loop runs
/// without bounds checks or branches.
#[allow(clippy::too_many_arguments)]
#[inline]
fn interior_row(o: &mut [f64], lx: [&[f64]; 3], xw: [f64; 3], ly: [&[f64]; 3], yw: [f64; 3], vel: [&[f64]; 3], zm: &[f64], zp: &[f64], inv_hz: f64, prev: Option<(&[f64], &[f64], f64)>) {
    let m = o.len();
    let [x0, x1, x2] = lx.map(|l| &l[..m]);
    let [y0, y1, y2] = ly.map(|l| &l[..m]);
    let [v0, v1, v2] = vel.map(|l| &l[..m]);
    let (zm, zp) = (&zm[..m], &zp[..m]);
    macro_rules! conv {
        ($k:expr) => {{
            let k = $k;
            let dx = xw[0] * x0[k] + xw[1] * x1[k] + xw[2] * x2[k];
            let dy = yw[0] * y0[k] + yw[1] * y1[k] + yw[2] * y2[k];
            let dz = (zp[k] - zm[k]) * inv_hz;
            v0[k] * dx + v1[k] * dy + v2[k] * dz
        }};
    }
    match prev {
        Some((p, zc, inv_dt)) => {
            let (p, zc) = (&p[..m], &zc[..m]);
            for k in 0..m {
                o[k] = (zc[k] - p[k]) * inv_dt + conv!(k);
            }
        }
        None => {
            for k in 0..m {
                o[k] += conv!(k);
            }
        }
    }
}

fn convective_pass(grid: &UniformGrid, u: [&[f64]; 3], prev: Option<([&mut [f64]; 3], f64)>, slabs: Option<&[bool]>, out: [&mut [f64]; 3]) {
    let [_, ny, nz] = grid.n;
    let slab = ny * nz;
    for c in 0..3 {
        assert_eq!(u[c].len(), grid.len(), "velocity field size");
        assert_eq!(out[c].len(), grid.len(), "output field size");
        assert!(grid.n[c] >= 3, "at least 3 nodes along each axis");
    }
    // Along an axis of n nodes, node i: (i−, i0, i+) and the weights of a
    // centred or one-sided second-order first derivative.
    let stencil = |axis: usize, i: usize| -> ([usize; 3], [f64; 3]) {
        let n = grid.n[axis];
        let inv = 1.0 / grid.spacing[axis];
        if grid.periodic[axis] {
            ([if i == 0 { n - 1 } else { i - 1 }, i, if i + 1 == n { 0 } else { i + 1 }], [-0.5 * inv, 0.0, 0.5 * inv])
        } else if i == 0 {
            ([0, 1, 2], [-1.5 * inv, 2.0 * inv, -0.5 * inv])
        } else if i == n - 1 {
            ([n - 3, n - 2, n - 1], [0.5 * inv, -2.0 * inv, 1.5 * inv])
        } else {
            ([i - 1, i, i + 1], [-0.5 * inv, 0.0, 0.5 * inv])
        }
    };
    let inv_dt = prev.as_ref().map_or(0.0, |p| p.1);
    // One x slab: the output's slabs `outs` and, when given, the previous velocity's `pv`.
    let body = |ix: usize, outs: [&mut [f64]; 3], mut pv: Option<[&mut [f64]; 3]>| {
        if slabs.is_some_and(|need| !need[ix]) {
            // Not reached: only the previous velocity moves on.
            if let Some(p) = pv {
                for c in 0..3 {
                    p[c].copy_from_slice(&u[c][ix * slab..(ix + 1) * slab]);
                }
            }
            return;
        }
        let (xs, xw) = stencil(0, ix);
        // The z stencils of the two end nodes (the rest are centred).
        let (z_first, z_last) = (stencil(2, 0), stencil(2, nz - 1));
        let inv_hz = 0.5 / grid.spacing[2];
        for iy in 0..ny {
            let (ys, yw) = stencil(1, iy);
            // The z line of node (x, y, ·).
            let line = |x: usize, y: usize| -> std::ops::Range<usize> { (x * ny + y) * nz..(x * ny + y + 1) * nz };
            let own = line(ix, iy);
            let vel: [&[f64]; 3] = std::array::from_fn(|c| &u[c][own.clone()]);
            let j0 = iy * nz;
            for (c, f) in u.iter().enumerate() {
                let lx: [&[f64]; 3] = std::array::from_fn(|q| &f[line(xs[q], iy)]);
                let ly: [&[f64]; 3] = std::array::from_fn(|q| &f[line(ix, ys[q])]);
                let l0 = &f[own.clone()];
                let o = &mut outs[c][j0..j0 + nz];
                let p = pv.as_ref().map(|p| &p[c][j0..j0 + nz]);
                // The node's convective term from its x and y differences and
                // its z difference `dz`, into `o` (plus the time difference).
                let node = |iz: usize, dz: f64, o: &mut f64| {
                    let dx = xw[0] * lx[0][iz] + xw[1] * lx[1][iz] + xw[2] * lx[2][iz];
                    let dy = yw[0] * ly[0][iz] + yw[1] * ly[1][iz] + yw[2] * ly[2][iz];
                    let conv = vel[0][iz] * dx + vel[1][iz] * dy + vel[2][iz] * dz;
                    *o = match p {
                        Some(p) => (l0[iz] - p[iz]) * inv_dt + conv,
                        None => *o + conv,
                    };
                };
                for (iz, (zs, zw)) in [(0, z_first), (nz - 1, z_last)] {
                    node(iz, zw[0] * l0[zs[0]] + zw[1] * l0[zs[1]] + zw[2] * l0[zs[2]], &mut o[iz]);
                }
                // The interior nodes (centred z difference) on slices of one
                // length, so the loop runs without bounds checks or branches.
                let m = nz - 2;
                let (x0, x1, x2) = (&lx[0][1..=m], &lx[1][1..=m], &lx[2][1..=m]);
                let (y0, y1, y2) = (&ly[0][1..=m], &ly[1][1..=m], &ly[2][1..=m]);
                let (v0, v1, v2) = (&vel[0][1..=m], &vel[1][1..=m], &vel[2][1..=m]);
                let (zm, zc, zp) = (&l0[..m], &l0[1..=m], &l0[2..]);
                let oi = &mut o[1..=m];
                let p = p.map(|p| (&p[1..=m], zc, inv_dt));
                interior_row(oi, [x0, x1, x2], xw, [y0, y1, y2], yw, [v0, v1, v2], zm, zp, inv_hz, p);
            }
            if let Some(p) = &mut pv {
                for c in 0..3 {
                    p[c][j0..j0 + nz].copy_from_slice(vel[c]);
                }
            }
        }
    };
    let [o0, o1, o2] = out;
    let outs = o0.par_chunks_mut(slab).zip(o1.par_chunks_mut(slab)).zip(o2.par_chunks_mut(slab));
    match prev {
        Some(([p0, p1, p2], _)) => {
            for p in [&p0, &p1, &p2] {
                assert_eq!(p.len(), grid.len(), "previous velocity field size");
            }
            let prevs = p0.par_chunks_mut(slab).zip(p1.par_chunks_mut(slab)).zip(p2.par_chunks_mut(slab));
            outs.zip(prevs).enumerate().for_each(|(ix, (((a0, a1), a2), ((q0, q1), q2)))| body(ix, [a0, a1, a2], Some([q0, q1, q2])));
        }
        None => outs.enumerate().for_each(|(ix, ((a0, a1), a2))| body(ix, [a0, a1, a2], None)),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// `u = (sin x cos y, −cos x sin y, 0.3 sin z)` has
    /// `(u·∇)u = (½ sin 2x, ½ sin 2y, 0.045 sin 2z)`: the error falls 4× per
    /// grid doubling (second order).
    #[test]
    fn convective_term_of_a_closed_form_field_converges_at_second_order() {
        let err = |n: usize| {
            let l = 2.0 * std::f64::consts::PI;
            let g = UniformGrid::periodic_cube(n, l);
            let h = g.spacing[0];
            let at = |f: &dyn Fn(f64, f64, f64) -> f64| -> Vec<f64> {
                let mut v = vec![0.0; g.len()];
                for ix in 0..n {
                    for iy in 0..n {
                        for iz in 0..n {
                            v[g.index(ix, iy, iz)] = f(ix as f64 * h, iy as f64 * h, iz as f64 * h);
                        }
                    }
                }
                v
            };
            let u = [at(&|x, y, _| x.sin() * y.cos()), at(&|x, y, _| -x.cos() * y.sin()), at(&|_, _, z| 0.3 * z.sin())];
            let want = [at(&|x, _, _| 0.5 * (2.0 * x).sin()), at(&|_, y, _| 0.5 * (2.0 * y).sin()), at(&|_, _, z| 0.045 * (2.0 * z).sin())];
            let mut out: [Vec<f64>; 3] = std::array::from_fn(|_| vec![0.0; g.len()]);
            let [a, b, c] = &mut out;
            add_convective(&g, [&u[0], &u[1], &u[2]], [a, b, c]);
            (0..3).flat_map(|c| out[c].iter().zip(&want[c]).map(|(o, w)| (o - w).abs()).collect::<Vec<_>>()).fold(0.0, f64::max)
        };
        let (e16, e32, e64) = (err(16), err(32), err(64));
        println!("max error 16³ {e16:.3e}, 32³ {e32:.3e}, 64³ {e64:.3e}");
        assert!(e16 / e32 > 3.7 && e32 / e64 > 3.9, "{e16} {e32} {e64}");
        assert!(e64 < 2e-3);
    }

    /// The fused backward form is the difference plus [`add_convective`],
    /// bitwise, and leaves `prev = u`.
    #[test]
    fn backward_acceleration_is_the_difference_plus_the_convective_term() {
        let g = UniformGrid { n: [6, 7, 5], origin: [0.0; 3], spacing: [0.3, 0.25, 0.4], periodic: [true, false, true] };
        let f = |c: usize, k: usize| ((k * (c + 2) + 3 * c) % 11) as f64 * 0.1 - 0.4;
        let u: [Vec<f64>; 3] = std::array::from_fn(|c| (0..g.len()).map(|k| f(c, k)).collect());
        let p0: [Vec<f64>; 3] = std::array::from_fn(|c| (0..g.len()).map(|k| f(c + 1, k + 5)).collect());
        let inv_dt = 1.0 / 0.005;
        let mut want: [Vec<f64>; 3] = std::array::from_fn(|c| u[c].iter().zip(&p0[c]).map(|(a, b)| (a - b) * inv_dt).collect());
        {
            let [a, b, c] = &mut want;
            add_convective(&g, [&u[0], &u[1], &u[2]], [a, b, c]);
        }
        let mut prev = p0.clone();
        let mut got: [Vec<f64>; 3] = std::array::from_fn(|_| vec![7.0; g.len()]);
        let [a, b, c] = &mut got;
        let [q0, q1, q2] = &mut prev;
        backward_acceleration(&g, [&u[0], &u[1], &u[2]], [q0, q1, q2], inv_dt, None, [a, b, c]);
        for c in 0..3 {
            // (u − p)/Δt + conv: the same two terms added once either way.
            assert!(got[c].iter().zip(&want[c]).all(|(x, y)| x.to_bits() == y.to_bits()), "component {c}");
            assert_eq!(prev[c], u[c]);
        }
        // Restricted to the slabs within reach of one position: the same
        // values there, the output untouched elsewhere, prev updated everywhere.
        let mut need = vec![false; 6];
        slabs_reached(&g, [0.1].into_iter(), 0.3, &mut need);
        assert_eq!(need, [true, true, true, false, false, true], "x = 0.1 ± 0.3 at Δx = 0.3: nodes −1 (wrapped: 5) to 2, rounded outwards");
        let mut prev = p0.clone();
        let mut part: [Vec<f64>; 3] = std::array::from_fn(|_| vec![7.0; g.len()]);
        let [a, b, c] = &mut part;
        let [q0, q1, q2] = &mut prev;
        backward_acceleration(&g, [&u[0], &u[1], &u[2]], [q0, q1, q2], inv_dt, Some(&need), [a, b, c]);
        let slab = 7 * 5;
        for c in 0..3 {
            for (k, (x, y)) in part[c].iter().zip(&got[c]).enumerate() {
                if need[k / slab] {
                    assert_eq!(x.to_bits(), y.to_bits());
                } else {
                    assert_eq!(*x, 7.0);
                }
            }
            assert_eq!(prev[c], u[c]);
        }
    }

    /// Couette flow `u = (S y, 0, 0)` between walls is steady and has no
    /// convective acceleration; a bounded y axis differentiates its linear
    /// profile exactly, wall nodes included. And the output is added to.
    #[test]
    fn couette_flow_has_no_convective_acceleration_up_to_the_walls() {
        let g = UniformGrid { n: [8, 9, 6], origin: [-2.0; 3], spacing: [0.5, 0.5, 4.0 / 6.0], periodic: [true, false, true] };
        let s = 0.5;
        let mut u: [Vec<f64>; 3] = std::array::from_fn(|_| vec![0.0; g.len()]);
        let mut v = vec![0.0; g.len()];
        for ix in 0..8 {
            for iy in 0..9 {
                for iz in 0..6 {
                    let k = g.index(ix, iy, iz);
                    u[0][k] = s * g.coord(1, iy as i64);
                    // A z velocity varying along y only: u_j ∂_j w = v ∂y w = 0 too.
                    u[2][k] = 0.1 * g.coord(1, iy as i64).powi(2);
                    v[k] = 1.0;
                }
            }
        }
        let mut out: [Vec<f64>; 3] = std::array::from_fn(|_| v.clone());
        let [a, b, c] = &mut out;
        add_convective(&g, [&u[0], &u[1], &u[2]], [a, b, c]);
        for c in 0..3 {
            assert!(out[c].iter().all(|x| (x - 1.0).abs() < 1e-15), "component {c}");
        }
        // A flow along y, v = y: u_j ∂_j v = y · 1, exact at the walls too.
        let mut w: [Vec<f64>; 3] = std::array::from_fn(|_| vec![0.0; g.len()]);
        for ix in 0..8 {
            for iy in 0..9 {
                for iz in 0..6 {
                    w[1][g.index(ix, iy, iz)] = g.coord(1, iy as i64);
                }
            }
        }
        let mut out: [Vec<f64>; 3] = std::array::from_fn(|_| vec![0.0; g.len()]);
        let [a, b, c] = &mut out;
        add_convective(&g, [&w[0], &w[1], &w[2]], [a, b, c]);
        for iy in 0..9 {
            let k = g.index(3, iy, 2);
            let y = g.coord(1, iy as i64);
            assert!((out[1][k] - y).abs() < 1e-14, "node {iy}: {} vs {y}", out[1][k]);
        }
    }
}
