//! The 10th-order filter, one axis at a time, and its blend into a field.
use super::stencil::{x_offsets, x_stencil, y_stencil, z_stencil};
use super::{ShearGrid, FILTER};
use rayon::prelude::*;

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

/// Transfer function of one filter pass: `1 − sin¹⁰(θ/2)`.
pub fn filter_transfer(theta: f64) -> f64 {
    1.0 - (0.5 * theta).sin().powi(10)
}
