//! Time the projection's parts at a given size (development aid).
use shear_collide::fft::{Transform2D, C64};
use shear_collide::operators::ShearGrid;
use shear_collide::solvers::Projection;
use std::time::Instant;
fn main() {
    let n: usize = std::env::args().nth(1).and_then(|s| s.parse().ok()).unwrap_or(128);
    let reps: usize = std::env::args().nth(2).and_then(|s| s.parse().ok()).unwrap_or(20);
    let g = ShearGrid::cube(n).unwrap();
    let fft = Transform2D::new(n, n, n);
    let proj = Projection::new(g, &fft);
    let a: Vec<f64> = (0..g.len()).map(|k| ((k % 101) as f64).sin()).collect();
    let mut b = a.clone();
    let mut spec = vec![C64::default(); fft.spectral_len()];
    let (mut tf, mut ts, mut ti) = (0.0, 0.0, 0.0);
    for _ in 0..reps {
        let t0 = Instant::now();
        fft.forward(&a, &mut spec);
        let t1 = Instant::now();
        proj.solve(&mut spec);
        let t2 = Instant::now();
        fft.inverse(&spec, &mut b);
        let t3 = Instant::now();
        tf += (t1 - t0).as_secs_f64();
        ts += (t2 - t1).as_secs_f64();
        ti += (t3 - t2).as_secs_f64();
    }
    let ms = |t: f64| t * 1e3 / reps as f64;
    println!("forward {:.2} ms, solve {:.2} ms, inverse {:.2} ms", ms(tf), ms(ts), ms(ti));
}
