//! The pressure update of the projection, `p ← p + φ − β∇²φ`.
use super::laplacian::lap_line;
use super::stencil::Planes;
use super::ShearGrid;
use rayon::prelude::*;

/// `p ← p + φ − β ∇²φ` (∇²φ = 0 on the walls, as [`laplacian`] gives it):
/// the same values as `laplacian` into a work array and the update, in one
/// pass.
pub fn add_pressure_correction(g: &ShearGrid, phi: &[f64], beta: f64, p: &mut [f64]) {
    let (ny, nz) = (g.ny, g.nz);
    let slab = ny * nz;
    p.par_chunks_mut(slab).enumerate().for_each_init(
        || vec![0.0; nz],
        |lap, (ix, s)| {
            let planes = Planes::of(g, phi, ix);
            // Walls: ∇²φ = 0 there, and φ − β·0 is φ exactly.
            for iy in [0, ny - 1] {
                for (v, f) in s[iy * nz..(iy + 1) * nz].iter_mut().zip(&planes.c[iy * nz..(iy + 1) * nz]) {
                    *v += f;
                }
            }
            for iy in 1..ny - 1 {
                lap_line(g, planes, iy, lap);
                let c = &planes.c[iy * nz..(iy + 1) * nz];
                for ((v, f), l) in s[iy * nz..(iy + 1) * nz].iter_mut().zip(c).zip(lap.iter()) {
                    *v += f - beta * l;
                }
            }
        },
    );
}
