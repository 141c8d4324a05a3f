//! Tests of the operators against closed forms.
use super::stencil::{line_abs_max, x_offsets, x_stencil, y_stencil, z_stencil};
use super::*;
use std::f64::consts::PI;

fn field(g: &ShearGrid, f: impl Fn(f64, f64, f64) -> f64) -> Vec<f64> {
    let mut v = vec![0.0; g.len()];
    for ix in 0..g.nx {
        for iy in 0..g.ny {
            for iz in 0..g.nz {
                v[g.idx(ix, iy, iz)] = f(g.x(ix), g.y(iy), g.z(iz));
            }
        }
    }
    v
}

#[test]
fn tenth_order_derivative_matches_its_modified_wavenumber() {
    let g = ShearGrid::cube(32).unwrap();
    for m in [1usize, 3, 7, 12, 16] {
        let k = 2.0 * PI * m as f64 / 4.0;
        // u = sin(k x) along x, derivative in the convective term via u·∂x with u ≡ 1 for the x component...
        let s = field(&g, |x, _, _| (k * x).sin());
        let ones = vec![1.0; g.len()];
        let zeros = vec![0.0; g.len()];
        let u = [ones.clone(), zeros.clone(), zeros.clone()];
        let mut h = [zeros.clone(), zeros.clone(), zeros.clone()];
        // Put the test function in the w component so H_2 = 1·∂x sin(kx).
        let u = [u[0].clone(), u[1].clone(), s];
        convective(&g, &u, &[zeros.clone(), zeros.clone(), zeros.clone()], &mut h);
        let kp = d10_modified_wavenumber(k * g.hx, g.hx);
        for ix in 0..g.nx {
            for iy in 1..g.ny - 1 {
                let n = g.idx(ix, iy, 3);
                let expect = kp * (k * g.x(ix)).cos();
                assert!((h[2][n] - expect).abs() < 1e-12 * k.max(1.0), "m = {m}: {} vs {expect}", h[2][n]);
            }
        }
        // 10th order: the leading relative error of k' is (kh)¹⁰/2772.
        let th = k * g.hx;
        let err = (k - kp) / k;
        assert!(err > 0.0 && err <= th.powi(10) / 2772.0, "m = {m}: relative error {err}, bound {}", th.powi(10) / 2772.0);
    }
}

#[test]
fn convective_fused_pass_equals_the_three_stencils_bitwise() {
    // Random u and F: every line, wall-adjacent (stencil path) and
    // interior (fused path), against the derivatives taken one stencil
    // at a time.
    let g = ShearGrid::cube(24).unwrap();
    let mut rng = dem::rng::Rng::new(11);
    let mut rnd = || (0..g.len()).map(|_| rng.uniform() - 0.5).collect::<Vec<f64>>();
    let u = [rnd(), rnd(), rnd()];
    let f = [rnd(), rnd(), rnd()];
    let mut h = [vec![0.0; g.len()], vec![0.0; g.len()], vec![0.0; g.len()]];
    convective(&g, &u, &f, &mut h);
    let (ny, nz) = (g.ny, g.nz);
    let slab = ny * nz;
    let mut pad = vec![0.0; nz + 10];
    for ix in 0..g.nx {
        let (xp, xm) = x_offsets(&g, ix);
        let base = ix * slab;
        for iy in 1..ny - 1 {
            let line = iy * nz;
            for comp in 0..3 {
                let (mut dx, mut dy, mut dz) = (vec![0.0; nz], vec![0.0; nz], vec![0.0; nz]);
                x_stencil(&u[comp], &xp, &xm, line, nz, &D10, false, &mut dx);
                y_stencil(&u[comp][base..base + slab], ny, nz, iy, &D10, false, &mut dy);
                z_stencil(&u[comp][base + line..base + line + nz], &mut pad, &D10, false, &mut dz);
                for iz in 0..nz {
                    let k = base + line + iz;
                    let want = u[0][k] * dx[iz] * (1.0 / g.hx) + u[1][k] * dy[iz] * (1.0 / g.hy) + u[2][k] * dz[iz] * (1.0 / g.hz) - f[comp][k];
                    assert_eq!(h[comp][k].to_bits(), want.to_bits(), "comp {comp} at ({ix}, {iy}, {iz})");
                }
            }
        }
    }
}

#[test]
fn filter_blend_equals_its_three_passes_and_the_blend_bitwise() {
    let g = ShearGrid::cube(20).unwrap();
    let mut rng = dem::rng::Rng::new(5);
    let u: Vec<f64> = (0..g.len()).map(|_| rng.uniform() - 0.5).collect();
    let (mut t1, mut t2) = (vec![0.0; g.len()], vec![0.0; g.len()]);
    filter_axis(&g, &u, &mut t1, 2);
    filter_axis(&g, &t1, &mut t2, 1);
    filter_axis(&g, &t2, &mut t1, 0);
    let q = 0.05;
    let want: Vec<f64> = (0..g.len()).map(|k| if k % (g.ny * g.nz) < g.nz || k % (g.ny * g.nz) >= (g.ny - 1) * g.nz { u[k] } else { (1.0 - q) * u[k] + q * t1[k] }).collect();
    let mut got = u.clone();
    filter_blend(&g, &mut got, q, &mut t2);
    assert!(got.iter().zip(&want).all(|(a, b)| a.to_bits() == b.to_bits()));
}

#[test]
fn fused_projection_updates_equal_their_parts_bitwise() {
    let g = ShearGrid::cube(16).unwrap();
    let mut rng = dem::rng::Rng::new(9);
    let mut rnd = || (0..g.len()).map(|_| rng.uniform() - 0.5).collect::<Vec<f64>>();
    let (phi, p0) = (rnd(), rnd());
    let u = [rnd(), rnd(), rnd()];
    let (c, beta) = (0.013, 2.7e-6);
    // u − c ∇φ.
    let mut gp = [vec![0.0; g.len()], vec![0.0; g.len()], vec![0.0; g.len()]];
    gradient(&g, &phi, &mut gp);
    let mut got = u.clone();
    subtract_gradient(&g, &phi, c, &mut got);
    for k in 0..3 {
        let want: Vec<f64> = u[k].iter().zip(&gp[k]).map(|(a, b)| a - c * b).collect();
        assert!(got[k].iter().zip(&want).all(|(a, b)| a.to_bits() == b.to_bits()), "component {k}");
    }
    // p + φ − β ∇²φ.
    let mut lap = vec![0.0; g.len()];
    laplacian(&g, &phi, &mut lap);
    let want: Vec<f64> = (0..g.len()).map(|k| p0[k] + (phi[k] - beta * lap[k])).collect();
    let mut p = p0.clone();
    add_pressure_correction(&g, &phi, beta, &mut p);
    assert!(p.iter().zip(&want).all(|(a, b)| a.to_bits() == b.to_bits()));
    // D u / c.
    let mut d = vec![0.0; g.len()];
    divergence(&g, &u, &mut d);
    let mut ds = vec![0.0; g.len()];
    divergence_scaled(&g, &u, 1.0 / c, &mut ds);
    assert!(d.iter().zip(&ds).all(|(a, b)| (a * (1.0 / c)).to_bits() == b.to_bits()));
}

#[test]
fn filter_matches_its_transfer_function_in_x_and_z() {
    let g = ShearGrid::cube(32).unwrap();
    let mut out = vec![0.0; g.len()];
    for (axis, m) in [(0usize, 1usize), (0, 5), (0, 11), (0, 16), (2, 3), (2, 16)] {
        let k = 2.0 * PI * m as f64 / 4.0;
        let f = if axis == 0 { field(&g, |x, _, _| (k * x).cos()) } else { field(&g, |_, _, z| (k * z).cos()) };
        filter_axis(&g, &f, &mut out, axis);
        let t = filter_transfer(k * g.hx);
        for (a, b) in out.iter().zip(&f) {
            assert!((a - t * b).abs() < 1e-12, "axis {axis}, m = {m}");
        }
    }
    // Nyquist removed entirely.
    assert!(filter_transfer(PI).abs() < 1e-15);
}

#[test]
fn linear_profiles_are_exact_under_all_operators() {
    // Couette: u = y/2 is untouched by convection, diffusion and the filter, walls included.
    let g = ShearGrid::cube(16).unwrap();
    let u0 = field(&g, |_, y, _| 0.5 * y);
    let zeros = vec![0.0; g.len()];
    let u = [u0.clone(), zeros.clone(), zeros.clone()];
    let mut h = [zeros.clone(), zeros.clone(), zeros.clone()];
    convective(&g, &u, &[zeros.clone(), zeros.clone(), zeros.clone()], &mut h);
    assert!(h.iter().all(|c| c.iter().all(|v| v.abs() < 1e-15)));
    let mut lap = zeros.clone();
    laplacian(&g, &u0, &mut lap);
    assert!(lap.iter().all(|v| v.abs() < 1e-12));
    let mut f = u0.clone();
    let mut t1 = zeros.clone();
    filter_blend(&g, &mut f, 0.05, &mut t1);
    assert!(f.iter().zip(&u0).all(|(a, b)| (a - b).abs() < 1e-15));
    // The y ghosts extrapolate linearly: the y derivative of y/2 is exact at the walls' neighbours too.
    let v = [zeros.clone(), zeros.clone(), zeros.clone()];
    let w = [zeros.clone(), vec![1.0; g.len()], u0.clone()];
    let mut h = v;
    convective(&g, &w, &[zeros.clone(), zeros.clone(), zeros.clone()], &mut h);
    for iy in 1..g.ny - 1 {
        assert!((h[2][g.idx(0, iy, 0)] - 0.5).abs() < 1e-13);
    }
}

#[test]
fn fused_rk_rhs_equals_its_parts() {
    let g = ShearGrid::cube(16).unwrap();
    let mut rng = dem::rng::Rng::new(6);
    let mut rnd = || (0..g.len()).map(|_| rng.uniform() - 0.5).collect::<Vec<f64>>();
    let (u, p, h, ho) = (rnd(), rnd(), rnd(), rnd());
    let coef = [0.3, 0.7, 1.1, -0.4];
    let mut lap = vec![0.0; g.len()];
    laplacian(&g, &u, &mut lap);
    let mut gp = [vec![0.0; g.len()], vec![0.0; g.len()], vec![0.0; g.len()]];
    gradient(&g, &p, &mut gp);
    for comp in 0..3 {
        let mut r = vec![0.0; g.len()];
        let mut guess = vec![0.0; g.len()];
        let m = rk_rhs(&g, comp, &u, &p, &h, &ho, coef, &mut r, &mut guess);
        let mut mx: f64 = 0.0;
        for ix in 0..g.nx {
            for iy in 0..g.ny {
                for iz in 0..g.nz {
                    let k = g.idx(ix, iy, iz);
                    let want = if iy == 0 || iy == g.ny - 1 { u[k] } else { u[k] + coef[0] * lap[k] - coef[1] * gp[comp][k] - coef[2] * h[k] - coef[3] * ho[k] };
                    assert!((r[k] - want).abs() < 1e-13, "comp {comp} at ({ix}, {iy}, {iz})");
                    let want_guess = if iy == 0 || iy == g.ny - 1 { u[k] } else { want + coef[0] * lap[k] };
                    assert!((guess[k] - want_guess).abs() < 1e-13, "guess, comp {comp} at ({ix}, {iy}, {iz})");
                    mx = mx.max(want.abs());
                }
            }
        }
        assert!((m - mx).abs() < 1e-13);
    }
}

#[test]
fn fused_helmholtz_equals_rk_rhs_and_its_sweeps_bitwise_for_any_blocking() {
    // n = 18: 1, 2 and 3 threads give 1, 2 and 3 blocks of x planes.
    let g = ShearGrid::cube(18).unwrap();
    let mut rng = dem::rng::Rng::new(9);
    let mut rnd = || (0..g.len()).map(|_| rng.uniform() - 0.5).collect::<Vec<f64>>();
    let (u, p, h, ho) = (rnd(), rnd(), rnd(), rnd());
    let coef = [0.002, 0.7, 1.1, -0.4];
    let beta = 0.002;
    for comp in 0..3 {
        for sweeps in 1..=3 {
            // The separate passes.
            let (mut r, mut it, mut next) = (vec![0.0; g.len()], vec![0.0; g.len()], vec![0.0; g.len()]);
            let rmax = rk_rhs(&g, comp, &u, &p, &h, &ho, coef, &mut r, &mut it);
            let mut d = 0.0;
            for _ in 0..sweeps {
                d = helmholtz_jacobi_sweep(&g, beta, &r, &it, &mut next);
                std::mem::swap(&mut it, &mut next);
            }
            for threads in 1..=3 {
                let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build().unwrap();
                let (got, (fr, fd)) = pool.install(|| {
                    let mut f = FusedHelmholtz::new(g, sweeps);
                    assert_eq!(f.scratch.len(), threads);
                    let mut out = vec![0.0; g.len()];
                    let res = f.solve(comp, &u, &p, &h, &ho, coef, beta, &mut out);
                    (out, res)
                });
                assert!(got.iter().zip(&it).all(|(a, b)| a.to_bits() == b.to_bits()), "comp {comp}, {sweeps} sweeps, {threads} threads");
                assert_eq!((fr.to_bits(), fd.to_bits()), (rmax.to_bits(), d.to_bits()), "comp {comp}, {sweeps} sweeps, {threads} threads");
            }
        }
    }
}

#[test]
fn line_abs_max_is_the_largest_magnitude_for_every_length() {
    for n in 0..11 {
        let a: Vec<f64> = (0..n).map(|i| ((i * 37) % 11) as f64 - 5.3).collect();
        let b: Vec<f64> = (0..n + 2).map(|i| ((i * 17) % 7) as f64 * 0.7).collect();
        let want_a = a.iter().fold(0.25f64, |m, v| m.max(v.abs()));
        let want_ab = a.iter().zip(&b).fold(0.25f64, |m, (x, y)| m.max((x - y).abs()));
        assert_eq!(line_abs_max(0.25, &a, None), want_a, "n = {n}");
        assert_eq!(line_abs_max(0.25, &a, Some(&b)), want_ab, "n = {n}");
    }
}

/// u = (sin(πz/2) + y², cos(πx/2) sin(πz/2), sin(πx/2) y), periodic in x
/// and z on the 4-wide box, and its curl in closed form.
fn curl_case(g: &ShearGrid) -> ([Vec<f64>; 3], [Vec<f64>; 3]) {
    let h = PI / 2.0;
    let u = [field(g, |_, y, z| (h * z).sin() + y * y), field(g, |x, _, z| (h * x).cos() * (h * z).sin()), field(g, |x, y, _| (h * x).sin() * y)];
    let w = [
        field(g, |x, _, z| (h * x).sin() - (h * x).cos() * h * (h * z).cos()),
        field(g, |x, y, z| h * (h * z).cos() - h * (h * x).cos() * y),
        field(g, |x, y, z| -h * (h * x).sin() * (h * z).sin() - 2.0 * y),
    ];
    (u, w)
}

/// The largest error of `vorticity` on the interior and on the wall nodes.
fn curl_errors(n: usize) -> (f64, f64) {
    let g = ShearGrid::cube(n).unwrap();
    let (u, exact) = curl_case(&g);
    let mut w = [vec![0.0; g.len()], vec![0.0; g.len()], vec![0.0; g.len()]];
    vorticity(&g, &u, &mut w);
    let (mut interior, mut wall) = (0.0f64, 0.0f64);
    for ix in 0..g.nx {
        for iy in 0..g.ny {
            for iz in 0..g.nz {
                let k = g.idx(ix, iy, iz);
                let e = (0..3).map(|c| (w[c][k] - exact[c][k]).abs()).fold(0.0, f64::max);
                if iy == 0 || iy == g.ny - 1 {
                    wall = wall.max(e);
                } else {
                    interior = interior.max(e);
                }
            }
        }
    }
    (interior, wall)
}

/// Centred differences inside converge at second order, the one-sided y
/// differences on the walls at first (only ∂u/∂y = 2y errs there, by h_y).
#[test]
fn vorticity_converges_to_the_closed_form_curl() {
    let (i24, w24) = curl_errors(24);
    let (i48, w48) = curl_errors(48);
    let (i96, w96) = curl_errors(96);
    for (coarse, fine) in [(i24, i48), (i48, i96)] {
        let order = (coarse / fine).log2();
        assert!((1.9..2.1).contains(&order), "interior order {order} ({coarse:e} → {fine:e})");
    }
    for (coarse, fine) in [(w24, w48), (w48, w96)] {
        let order = (coarse / fine).log2();
        assert!((0.9..1.1).contains(&order), "wall order {order} ({coarse:e} → {fine:e})");
    }
    // On the walls: the one-sided ∂(y²)/∂y errs by h_y exactly, plus the
    // centred x and z differences' errors, which the interior's largest
    // error bounds (the y differences are exact inside: y² and y).
    let hy = 4.0 / 95.0;
    assert!((w96 - hy).abs() <= i96 * (1.0 + 1e-9), "{w96} vs h_y = {hy} ± {i96}");
}

/// The node-by-node formula of `vorticity`'s doc comment, every neighbour
/// wrapped: the kernel must give it bitwise (a faster one may not change
/// a digit of stage 2's coupling).
#[test]
fn vorticity_equals_the_node_by_node_differences_bitwise() {
    let g = ShearGrid::cube(14).unwrap();
    let u: [Vec<f64>; 3] = std::array::from_fn(|c| (0..g.len()).map(|k| ((k * (7 + c)) % 31) as f64 * 0.37 - 4.0).collect());
    let mut w = [vec![0.0; g.len()], vec![0.0; g.len()], vec![0.0; g.len()]];
    vorticity(&g, &u, &mut w);
    let wrap = |i: i64, n: usize| i.rem_euclid(n as i64) as usize;
    for ix in 0..g.nx {
        for iy in 0..g.ny {
            let (jp, jm, ay) = if iy == 0 {
                (1, 0, 1.0 / g.hy)
            } else if iy == g.ny - 1 {
                (g.ny - 1, g.ny - 2, 1.0 / g.hy)
            } else {
                (iy + 1, iy - 1, 0.5 / g.hy)
            };
            for iz in 0..g.nz {
                let at = |c: usize, x: usize, y: usize, z: usize| u[c][g.idx(x, y, z)];
                let (xp, xm) = (wrap(ix as i64 + 1, g.nx), wrap(ix as i64 - 1, g.nx));
                let (zp, zm) = (wrap(iz as i64 + 1, g.nz), wrap(iz as i64 - 1, g.nz));
                let (ax, az) = (0.5 / g.hx, 0.5 / g.hz);
                let dudy = (at(0, ix, jp, iz) - at(0, ix, jm, iz)) * ay;
                let dwdy = (at(2, ix, jp, iz) - at(2, ix, jm, iz)) * ay;
                let dvdx = (at(1, xp, iy, iz) - at(1, xm, iy, iz)) * ax;
                let dwdx = (at(2, xp, iy, iz) - at(2, xm, iy, iz)) * ax;
                let dudz = (at(0, ix, iy, zp) - at(0, ix, iy, zm)) * az;
                let dvdz = (at(1, ix, iy, zp) - at(1, ix, iy, zm)) * az;
                let k = g.idx(ix, iy, iz);
                assert_eq!([w[0][k], w[1][k], w[2][k]], [dwdy - dvdz, dudz - dwdx, dvdx - dudy], "node ({ix}, {iy}, {iz})");
            }
        }
    }
}
