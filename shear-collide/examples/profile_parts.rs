//! Time the parts of one flow step at a given size (development aid).
use shear_collide::fft::{Transform2D, C64};
use shear_collide::operators::*;
use std::time::Instant;
fn t(name: &str, reps: usize, mut f: impl FnMut()) {
    f();
    let t0 = Instant::now();
    for _ in 0..reps { f(); }
    println!("{name:<24} {:8.2} ms", t0.elapsed().as_secs_f64() * 1e3 / reps as f64);
}
fn main() {
    let n: usize = std::env::args().nth(1).and_then(|s| s.parse().ok()).unwrap_or(128);
    let g = ShearGrid::cube(n).unwrap();
    let fft = Transform2D::new(n, n, n);
    let a: Vec<f64> = (0..g.len()).map(|k| ((k % 101) as f64).sin()).collect();
    let mut b = a.clone();
    let mut spec = vec![C64::default(); fft.spectral_len()];
    t("fft forward", 5, || fft.forward(&a, &mut spec));
    t("fft inverse", 5, || fft.inverse(&spec, &mut b));
    let u = [a.clone(), a.clone(), a.clone()];
    let mut h = [a.clone(), a.clone(), a.clone()];
    let f0 = [vec![0.0; g.len()], vec![0.0; g.len()], vec![0.0; g.len()]];
    t("convective (3 comps)", 3, || convective(&g, &u, &f0, &mut h));
    t("laplacian (1 comp)", 5, || laplacian(&g, &a, &mut b));
    t("divergence", 5, || divergence(&g, &u, &mut b));
    t("gradient (3 comps)", 5, || gradient(&g, &a, &mut h));
    let r = a.clone();
    t("jacobi sweep", 5, || { helmholtz_jacobi_sweep(&g, 1e-6, &r, &a, &mut b); });
    let mut gs = a.clone();
    t("rk_rhs (1 comp)", 5, || { rk_rhs(&g, 0, &a, &r, &r, &r, [1e-6, 0.2, 0.3, 0.4], &mut b, &mut gs); });
    let mut fused = FusedHelmholtz::new(g, 3);
    t("rk_rhs + 3 sweeps fused", 5, || { fused.solve(0, &a, &r, &r, &r, [1e-6, 0.2, 0.3, 0.4], 1e-6, &mut b); });
    let mut t1 = a.clone();
    t("filter_blend (1 comp)", 3, || filter_blend(&g, &mut b, 0.05, &mut t1));
}
