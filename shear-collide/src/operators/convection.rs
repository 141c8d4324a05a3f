//! The convective term with the 10th-order first derivative (docs/methods.md §4).
use super::stencil::{pad_periodic, x_offsets, x_stencil, y_stencil, z_stencil};
use super::{ShearGrid, D10};
use rayon::prelude::*;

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

/// Modified wavenumber of the 10th-order derivative: `(2/h) Σ a_m sin(m θ)`, θ = kh.
pub fn d10_modified_wavenumber(theta: f64, h: f64) -> f64 {
    2.0 / h * D10.iter().enumerate().map(|(m, a)| a * ((m + 1) as f64 * theta).sin()).sum::<f64>()
}
