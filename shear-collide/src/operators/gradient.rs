//! The 2nd-order centred gradient, and its subtraction from the velocity
//! (the projection's correction).
use super::stencil::{interior_lines, wrap, z_line, z_neighbours};
use super::ShearGrid;
use rayon::prelude::*;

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
    interior_lines(g, o2, |ix, iy, o, _| {
        let l = ix * slab + iy * nz;
        z_neighbours(&f[l..l + nz], o, |_, zp, zm| (zp - zm) * az);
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
    u0.par_chunks_mut(slab).zip(u1.par_chunks_mut(slab)).zip(u2.par_chunks_mut(slab)).enumerate().for_each(
        |(ix, ((s0, s1), s2))| {
            for iy in 1..ny - 1 {
                let (xp, xm) = (wrap(ix as i64 + 1, g.nx) * slab + iy * nz, wrap(ix as i64 - 1, g.nx) * slab + iy * nz);
                let l = ix * slab + iy * nz;
                let line = iy * nz..(iy + 1) * nz;
                for (iz, v) in s0[line.clone()].iter_mut().enumerate() {
                    *v -= c * ((f[xp + iz] - f[xm + iz]) * ax);
                }
                for (iz, v) in s1[line.clone()].iter_mut().enumerate() {
                    *v -= c * ((f[l + nz + iz] - f[l - nz + iz]) * ay);
                }
                let s2 = &mut s2[line];
                z_line(&f[l..l + nz], |iz, zp, zm| s2[iz] -= c * ((zp - zm) * az));
            }
        },
    );
}
