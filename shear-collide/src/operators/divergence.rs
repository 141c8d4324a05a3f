//! The 2nd-order centred divergence.
use super::stencil::{interior_lines, pad_line, wrap};
use super::ShearGrid;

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
