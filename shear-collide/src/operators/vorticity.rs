//! The vorticity ω = ∇ × u.
use super::stencil::wrap;
use super::ShearGrid;
use rayon::prelude::*;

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
