//! Times of the stage-1 transform passes at N³ (2 threads unless
//! RAYON_NUM_THREADS): the inverse x pass of 6 fields filled from 3, six
//! inverse y–z passes into grid fields, and the forward of 3 fields built
//! from the 6 grid fields (no finishing work).
//! `cargo run --release -p turb-agglom --example fft_parts -- 128`.
use std::time::Instant;
use turb_agglom::spectral::{Fft3, C64};

fn main() {
    let n: usize = std::env::args().nth(1).and_then(|s| s.parse().ok()).unwrap_or(128);
    let mut f = Fft3::with_fields(n, 3);
    let (ls, lp) = (f.spectral_len(), f.physical_len());
    let src: Vec<Vec<C64>> = (0..3).map(|c| { let mut v = dem::mem::field_vec(ls, C64::default()); for (k, x) in v.iter_mut().enumerate() { *x = C64::new(((k * 7 + c) % 13) as f64, 0.5); } v }).collect();
    let mut wk: Vec<Vec<C64>> = (0..6).map(|_| dem::mem::field_vec(ls, C64::default())).collect();
    let mut phys: Vec<Vec<f64>> = (0..6).map(|_| dem::mem::field_vec(lp, 0.0)).collect();
    let r = 2f64.sqrt() * n as f64 / 3.0;
    let kept: Vec<bool> = (0..ls / n).map(|l| { let (kz, ky) = ((l / n) as f64, turb_agglom::spectral::fft3::wavenumber(l % n, n)); kz * kz + ky * ky <= r * r }).collect();
    for rep in 0..4 {
        let t0 = Instant::now();
        let reps = 5;
        for _ in 0..reps {
            let [w0, w1, w2, w3, w4, w5] = &mut wk[..] else { unreachable!() };
            f.inverse_x_with::<6>([w0, w1, w2, w3, w4, w5], |kz, ky, lines| {
                if !kept[kz * n + ky] { for l in lines.iter_mut() { l.fill(C64::default()); } return false; }
                let base = (kz * n + ky) * n;
                for kx in 0..n {
                    let u = [src[0][base + kx], src[1][base + kx], src[2][base + kx]];
                    lines[0][kx] = u[0]; lines[1][kx] = u[1]; lines[2][kx] = u[2];
                    lines[3][kx] = u[2] - u[1]; lines[4][kx] = u[0] - u[2]; lines[5][kx] = u[1] - u[0];
                }
                true
            });
        }
        let t1 = Instant::now();
        for _ in 0..reps { for c in 0..6 { f.inverse_yz(&wk[c], &mut phys[c]); } }
        let t2 = Instant::now();
        for _ in 0..reps {
            f.forward_with::<3>(Some(&kept), |ix, iy0, [x, y, z]| {
                let o = (ix * n + iy0) * n;
                for q in 0..x.len() {
                    let (u, v, w, p, r, t) = (phys[0][o + q], phys[1][o + q], phys[2][o + q], phys[3][o + q], phys[4][o + q], phys[5][o + q]);
                    x[q] = v * t - w * r; y[q] = w * p - u * t; z[q] = u * r - v * p;
                }
            }, |_kz, _planes| {});
        }
        let t3 = Instant::now();
        let ms = |a: Instant, b: Instant| (b - a).as_secs_f64() / reps as f64 * 1e3;
        if rep > 0 { println!("{n}³ x-pass(6) {:.1} ms  yz(6) {:.1} ms  forward(3, no finish) {:.1} ms", ms(t0, t1), ms(t1, t2), ms(t2, t3)); }
    }
}
