//! Tests of the blob spreading and interpolation.
use super::*;
use crate::rng::Rng;

fn check_conservation(grid: UniformGrid, pos: Vec<Vec3>) {
    let mut rng = Rng::new(3);
    let forces: Vec<Vec3> = pos.iter().map(|_| rng.vec(1.0)).collect();
    let mut sp = BlobSpreader::new(grid, grid.spacing[0], 3.0);
    assert_eq!(sp.prepare(&pos), 0);
    let mut field = vec![Vec3::zeros(); grid.len()];
    sp.spread(&forces, &mut field);
    let total: Vec3 = field.iter().fold(Vec3::zeros(), |a, f| a + f) * grid.cell_volume();
    let expect: Vec3 = forces.iter().fold(Vec3::zeros(), |a, f| a + f);
    let scale: f64 = forces.iter().map(|f| f.norm()).sum();
    assert!((total - expect).norm() <= 1e-12 * scale, "{total:?} vs {expect:?}");
    // Per particle, too (the scheme is conservative particle by particle).
    for (k, f) in forces.iter().enumerate().take(5) {
        let mut one = vec![Vec3::zeros(); forces.len()];
        one[k] = *f;
        sp.spread(&one, &mut field);
        let t: Vec3 = field.iter().fold(Vec3::zeros(), |a, g| a + g) * grid.cell_volume();
        assert!((t - f).norm() <= 1e-13 * f.norm());
    }
}

#[test]
fn spreading_conserves_force_in_a_periodic_box() {
    let l = 2.0 * std::f64::consts::PI;
    let grid = UniformGrid::periodic_cube(24, l);
    let mut rng = Rng::new(1);
    // Including particles right at the periodic boundary.
    let mut pos: Vec<Vec3> = (0..300).map(|_| Vec3::new(rng.uniform() * l, rng.uniform() * l, rng.uniform() * l)).collect();
    pos.push(Vec3::new(0.0, l - 1e-9, 1e-9));
    check_conservation(grid, pos);
}

#[test]
fn spreading_conserves_force_next_to_a_wall() {
    // Walls at y = ±2 (nodes on the walls), periodic in x and z.
    let n = 20;
    let h = 4.0 / (n - 1) as f64;
    let grid = UniformGrid { n: [n, n, n], origin: [-2.0, -2.0, -2.0], spacing: [4.0 / n as f64, h, 4.0 / n as f64], periodic: [true, false, true] };
    let mut rng = Rng::new(2);
    let pos: Vec<Vec3> = (0..200)
        .map(|k| {
            // Half of them within one blob radius of a wall.
            let y = if k % 2 == 0 { 2.0 - rng.uniform() * h } else { -2.0 + 4.0 * rng.uniform() };
            Vec3::new(4.0 * rng.uniform() - 2.0, y, 4.0 * rng.uniform() - 2.0)
        })
        .collect();
    check_conservation(grid, pos);
}

#[test]
fn interpolation_reproduces_uniform_and_is_thread_independent() {
    let grid = UniformGrid::periodic_cube(16, 1.0);
    let mut rng = Rng::new(8);
    let pos: Vec<Vec3> = (0..500).map(|_| Vec3::new(rng.uniform(), rng.uniform(), rng.uniform())).collect();
    let mut sp = BlobSpreader::new(grid, grid.spacing[0], 3.0);
    sp.prepare(&pos);
    let u = Vec3::new(0.3, -1.0, 2.0);
    let field = vec![u; grid.len()];
    let mut out = vec![Vec3::zeros(); pos.len()];
    sp.interpolate(&field, &mut out);
    for o in &out {
        assert!((o - u).norm() < 1e-14);
    }
    let vals: Vec<f64> = (0..pos.len()).map(|_| rng.uniform()).collect();
    let run = |t: usize| {
        let pool = rayon::ThreadPoolBuilder::new().num_threads(t).build().unwrap();
        let mut f = vec![0.0; grid.len()];
        pool.install(|| sp.spread(&vals, &mut f));
        f
    };
    assert_eq!(run(1), run(4));
}

/// Each field interpolated on its own at the `n` prepared particles:
/// what `interpolate_many` must give bitwise.
fn each_interpolated(sp: &BlobSpreader, fields: &[Vec<f64>], n: usize) -> Vec<Vec<f64>> {
    fields
        .iter()
        .map(|f| {
            let mut out = vec![0.0; n];
            sp.interpolate(f, &mut out);
            out
        })
        .collect()
}

#[test]
fn interpolating_many_fields_at_once_matches_one_at_a_time() {
    for grid in [UniformGrid::periodic_cube(12, 1.0), UniformGrid { n: [10, 9, 12], origin: [0.0, -0.5, 0.0], spacing: [0.1; 3], periodic: [true, false, true] }] {
        let mut rng = Rng::new(5);
        let pos: Vec<Vec3> = (0..50).map(|_| Vec3::new(rng.uniform(), rng.uniform() * 0.8 - 0.45, rng.uniform() * 0.8)).collect();
        let mut sp = BlobSpreader::new(grid, grid.spacing[0], 3.0);
        sp.prepare(&pos);
        let f: Vec<Vec<f64>> = (0..3).map(|_| (0..grid.len()).map(|_| rng.uniform()).collect()).collect();
        let one = each_interpolated(&sp, &f, pos.len());
        let (mut a, mut b, mut c) = (vec![0.0; pos.len()], vec![0.0; pos.len()], vec![0.0; pos.len()]);
        sp.interpolate_many([&f[0], &f[1], &f[2]], [&mut a, &mut b, &mut c]);
        assert_eq!([a, b, c].to_vec(), one, "bitwise the same");
    }
}

/// The production shape: ten fields (u, ω, c, Du/Dt) at once, a grid
/// wide enough for several y bands per plane, and particles on both
/// sides of the periodic seams (z rows that wrap take the general
/// path, the others the fixed-width kernel).
#[test]
fn interpolating_ten_fields_over_many_y_bands_matches_one_at_a_time() {
    // Periodic, and walled in y with nodes on the walls (stage 2's
    // layout): the bands' gathered rows wrap in the one and are
    // clipped at the walls in the other.
    // Blobs of one spacing (rows of 7 nodes) and, on finer grids, of 4.4
    // (rows of 29, wider than the fixed kernels: two particles at a time).
    let walled = UniformGrid { n: [12, 40, 14], origin: [0.0, -0.5, 0.0], spacing: [1.0 / 12.0, 1.0 / 39.0, 1.0 / 14.0], periodic: [true, false, true] };
    let walled_wide = UniformGrid { n: [32, 40, 34], origin: [0.0, -0.5, 0.0], spacing: [1.0 / 32.0, 1.0 / 39.0, 1.0 / 34.0], periodic: [true, false, true] };
    for (grid, blob) in [(UniformGrid::periodic_cube(40, 1.0), 1.0), (walled, 1.0), (UniformGrid::periodic_cube(40, 1.0), 4.4), (walled_wide, 4.4)] {
        let mut rng = Rng::new(11);
        let lo = grid.origin[1];
        let pos: Vec<Vec3> = (0..600).map(|_| Vec3::new(rng.uniform(), lo + rng.uniform() * 1.1 - 0.05, rng.uniform() * 1.1 - 0.05)).collect();
        let pos: Vec<Vec3> = if grid.periodic[1] { pos } else { pos.into_iter().map(|x| Vec3::new(x.x, x.y.clamp(lo, lo + 1.0), x.z)).collect() };
        let mut sp = BlobSpreader::new(grid, blob * grid.spacing[0], 3.0);
        sp.prepare(&pos);
        let f: Vec<Vec<f64>> = (0..10).map(|_| (0..grid.len()).map(|_| rng.uniform()).collect()).collect();
        let one = each_interpolated(&sp, &f, pos.len());
        // The y bands depend on the thread count (at least four per
        // thread); the sums may not.
        for threads in [1, 2, 3] {
            let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build().unwrap();
            let mut many = vec![vec![0.0; pos.len()]; 10];
            {
                let [a, b, c, d, e, g, h, i, j, k] = &mut many[..] else { unreachable!() };
                pool.install(|| sp.interpolate_many(std::array::from_fn(|q| f[q].as_slice()), [a, b, c, d, e, g, h, i, j, k]));
            }
            assert_eq!(many, one, "bitwise the same on {threads} threads, blob {blob}, grid {:?}", grid.n);
        }
    }
}

#[test]
fn spreading_many_values_at_once_matches_one_at_a_time() {
    // Walled in y; periodic, with stencils that wrap across the y
    // seam; a periodic grid hardly wider than a stencil; on 1 and 3
    // threads (the x planes dealt to the threads in turn).
    // Blobs of one spacing (rows of 7 nodes, one plane of 4-vectors) and
    // of 4.4 spacings (rows of 29, wider than the fixed kernels: a plane
    // per value).
    let walled = UniformGrid { n: [10, 9, 12], origin: [0.0, -0.5, 0.0], spacing: [0.1; 3], periodic: [true, false, true] };
    let walled_wide = UniformGrid { n: [32, 30, 34], origin: [0.0, -0.5, 0.0], spacing: [0.05; 3], periodic: [true, false, true] };
    for (grid, blob) in [(walled, 1.0), (UniformGrid::periodic_cube(40, 1.2), 1.0), (UniformGrid::periodic_cube(12, 1.2), 1.0), (walled_wide, 4.4), (UniformGrid::periodic_cube(40, 1.2), 4.4)] {
        let mut rng = Rng::new(6);
        let pos: Vec<Vec3> = (0..300).map(|_| Vec3::new(rng.uniform(), rng.uniform() * 0.8 - 0.45, rng.uniform() * 1.2)).collect();
        let pos: Vec<Vec3> = if grid.periodic[1] { pos.into_iter().map(|x| Vec3::new(x.x, x.y * 1.5 + 0.6, x.z)).collect() } else { pos };
        let mut sp = BlobSpreader::new(grid, blob * grid.spacing[0], 3.0);
        sp.prepare(&pos);
        let v: Vec<Vec<f64>> = (0..2).map(|_| pos.iter().map(|_| rng.uniform() - 0.5).collect()).collect();
        let mut one = vec![vec![0.0; grid.len()]; 2];
        for k in 0..2 {
            sp.spread(&v[k], &mut one[k]);
        }
        for threads in [1, 3] {
            let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build().unwrap();
            let (mut a, mut b) = (vec![1.0; grid.len()], vec![1.0; grid.len()]);
            pool.install(|| sp.spread_many([&v[0], &v[1]], [&mut a, &mut b]));
            assert_eq!([a, b].to_vec(), one, "bitwise the same on {threads} threads, grid {:?}", grid.n);
        }
    }
}

/// The spread handed out as rows equals the spread fields bitwise, when
/// the planes' rows are asked for in chunks from the pool's threads (a
/// plane per task, as the forward transforms do), in any order, and from
/// a thread outside the pool.
#[test]
fn spread_rows_equal_the_spread_fields() {
    let grid = UniformGrid { n: [10, 9, 12], origin: [0.0, -0.5, 0.0], spacing: [0.1; 3], periodic: [true, false, true] };
    let mut rng = Rng::new(8);
    let pos: Vec<Vec3> = (0..300).map(|_| Vec3::new(rng.uniform(), rng.uniform() * 0.8 - 0.45, rng.uniform() * 1.2)).collect();
    let v: Vec<Vec<f64>> = (0..3).map(|_| pos.iter().map(|_| rng.uniform() - 0.5).collect()).collect();
    let mut sp = BlobSpreader::new(grid, grid.spacing[0], 3.0);
    sp.prepare(&pos);
    let mut fields = vec![vec![0.0; grid.len()]; 3];
    {
        let [a, b, c] = &mut fields[..] else { unreachable!() };
        sp.spread_many([&v[0], &v[1], &v[2]], [a, b, c]);
    }
    let (plane, nz) = (grid.n[1] * grid.n[2], grid.n[2]);
    for threads in [1, 3] {
        let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build().unwrap();
        let got: Vec<Vec<Vec<f64>>> = pool.install(|| {
            let rows = sp.plane_rows([&v[0], &v[1], &v[2]]);
            // Planes in reverse order, rows in chunks of 4 (the last one short).
            (0..grid.n[0]).into_par_iter().rev().map(|ix| {
                let mut out = vec![vec![0.0; plane]; 3];
                for iy0 in (0..grid.n[1]).step_by(4) {
                    let r = iy0 * nz..(iy0 + 4).min(grid.n[1]) * nz;
                    let [a, b, c] = &mut out[..] else { unreachable!() };
                    rows.rows(ix, iy0, [&mut a[r.clone()], &mut b[r.clone()], &mut c[r]]);
                }
                out
            }).collect::<Vec<_>>().into_iter().rev().collect()
        });
        for (ix, planes) in got.iter().enumerate() {
            for k in 0..3 {
                assert_eq!(planes[k], fields[k][ix * plane..(ix + 1) * plane], "value {k}, plane {ix}, {threads} threads");
            }
        }
    }
    // From outside any pool the calling thread spreads a plane of its own.
    let rows = sp.plane_rows([&v[0], &v[1], &v[2]]);
    let mut out = vec![vec![0.0; plane]; 3];
    let [a, b, c] = &mut out[..] else { unreachable!() };
    std::thread::scope(|s| {
        s.spawn(|| rows.rows(4, 0, [a, b, c]));
    });
    for k in 0..3 {
        assert_eq!(out[k], fields[k][4 * plane..5 * plane]);
    }
}

/// The recurrence's weights are the Gaussian's exponentials to round-off,
/// for the stages' radii (Δx, 3 Δx, 6 Δx) and a narrow one that takes
/// the exponentials directly. The bound: rounding the exponent `x` of
/// `e^(−x)` costs about `x` units in the last place in either way of
/// computing a weight (the direct one included), and each of the `|d|`
/// steps of the recurrence a few more.
#[test]
fn recurrence_weights_match_the_exponentials() {
    let spacing: f64 = 0.049;
    for (radius, cutoff) in [(spacing, 3.0f64), (3.0 * spacing, 3.0), (6.0 * spacing, 3.0), (0.2 * spacing, 3.0)] {
        let half = ((cutoff * radius / spacing).ceil() as i64).max(1);
        let r = WeightRatios::new(spacing, radius, half);
        assert_eq!(r.on, radius >= 0.25 * spacing);
        let width = 2 * half as usize + 1;
        for delta in [-0.5 * spacing, -0.31 * spacing, 0.0, 0.07 * spacing, 0.4999 * spacing] {
            let dist = |d: i64| delta + d as f64 * spacing;
            let mut f = vec![0.0; width];
            r.weights(delta, radius * radius, &mut f, dist);
            for (k, v) in f.iter().enumerate() {
                let (steps, d) = ((k as i64 - half).abs() as f64, dist(k as i64 - half));
                let x = d * d / (radius * radius);
                let exact = (-x).exp();
                let bound = (4.0 + 8.0 * steps + 4.0 * x) * f64::EPSILON * exact;
                assert!((v - exact).abs() <= bound, "R = {radius}, δ = {delta}, node {k}: {v} vs {exact}");
            }
        }
    }
}

#[test]
fn the_blob_check_names_each_limit() {
    let g = UniformGrid { n: [16, 8, 16], origin: [0.0; 3], spacing: [1.0; 3], periodic: [true, false, true] };
    assert!(BlobSpreader::check(&g, 1.0, 3.0).is_ok());
    assert!(BlobSpreader::check(&g, -1.0, 3.0).unwrap_err().contains("positive"));
    assert!(BlobSpreader::check(&g, f64::NAN, 3.0).unwrap_err().contains("positive"));
    // 2·⌈3·2.5⌉ + 1 = 17 nodes: wider than the periodic x axis of 16 (the bounded y axis of 8 clips).
    let e = BlobSpreader::check(&g, 2.5, 3.0).unwrap_err();
    assert!(e.contains("17 nodes") && e.contains("axis 0") && e.contains("periodic"), "{e}");
    // 2·⌈3·2.3⌉ + 1 = 15 nodes fit.
    assert!(BlobSpreader::check(&g, 2.3, 3.0).is_ok());
    let wide = UniformGrid { n: [256, 8, 256], ..g };
    let e = BlobSpreader::check(&wide, 11.0, 3.0).unwrap_err();
    assert!(e.contains("67 nodes") && e.contains(&format!("{MAX_WIDTH}")), "{e}");
}
