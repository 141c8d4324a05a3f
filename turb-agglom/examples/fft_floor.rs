//! Per-line cost of the 128-point 1-D transforms stage 1 uses, on
//! cache-resident data, one thread: the arithmetic floor of a pass.
//! `cargo run --release -p turb-agglom --example fft_floor`.
use realfft::RealFftPlanner;
use rustfft::{num_complex::Complex, FftPlanner};
use std::time::Instant;
fn main() {
    let n = 128;
    let mut p = FftPlanner::<f64>::new();
    let f = p.plan_fft_inverse(n);
    let mut line = vec![Complex::new(0.3, 0.1); n * 8];
    let mut scratch = vec![Complex::new(0.0, 0.0); f.get_inplace_scratch_len()];
    let reps = 200_000;
    let t = Instant::now();
    for r in 0..reps {
        let o = (r % 8) * n;
        f.process_with_scratch(&mut line[o..o + n], &mut scratch);
    }
    println!("c2c {n}: {:.1} ns", t.elapsed().as_secs_f64() / reps as f64 * 1e9);
    let mut rp = RealFftPlanner::<f64>::new();
    let c2r = rp.plan_fft_inverse(n);
    let r2c = rp.plan_fft_forward(n);
    let mut cl = vec![Complex::new(0.3, 0.0); n / 2 + 1];
    let mut rl = vec![0.1; n];
    let mut sc = vec![Complex::new(0.0, 0.0); c2r.get_scratch_len().max(r2c.get_scratch_len())];
    let t = Instant::now();
    for _ in 0..reps {
        cl[0].im = 0.0;
        cl[n / 2].im = 0.0;
        c2r.process_with_scratch(&mut cl, &mut rl, &mut sc).unwrap();
    }
    println!("c2r {n}: {:.1} ns", t.elapsed().as_secs_f64() / reps as f64 * 1e9);
    let t = Instant::now();
    for _ in 0..reps {
        r2c.process_with_scratch(&mut rl, &mut cl, &mut sc).unwrap();
    }
    println!("r2c {n}: {:.1} ns", t.elapsed().as_secs_f64() / reps as f64 * 1e9);
}
