//! The 2nd-order compact Laplacian.
use super::stencil::{interior_lines, z_neighbours, Planes};
use super::ShearGrid;

/// 2nd-order compact Laplacian at interior nodes (0 on the walls).
pub fn laplacian(g: &ShearGrid, f: &[f64], out: &mut [f64]) {
    interior_lines(g, out, |ix, iy, o, _| lap_line(g, Planes::of(g, f, ix), iy, o));
}

/// The compact Laplacian of interior line `iy` of the planes `f` into `out`.
#[inline(always)]
pub(super) fn lap_line(g: &ShearGrid, f: Planes, iy: usize, out: &mut [f64]) {
    let nz = g.nz;
    let (ihx2, ihy2, ihz2) = (1.0 / (g.hx * g.hx), 1.0 / (g.hy * g.hy), 1.0 / (g.hz * g.hz));
    let l = iy * nz;
    let c = &f.c[l..l + nz];
    let (px, mx, py, my) = (&f.p[l..l + nz], &f.m[l..l + nz], &f.c[l + nz..l + 2 * nz], &f.c[l - nz..l]);
    z_neighbours(c, &mut out[..nz], |iz, zp, zm| {
        let c2 = 2.0 * c[iz];
        (px[iz] + mx[iz] - c2) * ihx2 + (py[iz] + my[iz] - c2) * ihy2 + (zp + zm - c2) * ihz2
    });
}
