//! Print the time series of a run file (development aid until postproc lands).
fn main() {
    let path = std::env::args().nth(1).expect("run file");
    let r = data_schema::RunFile::read(std::path::Path::new(&path)).unwrap_or_else(|e| {
        eprintln!("{e}");
        std::process::exit(2)
    });
    println!("case {} ({}), finished = {}, Ad = {}, γ = {:.5}, X0 = {:.3}", r.info.case, r.info.kind, r.finished, r.info.ad, r.info.gamma, r.info.x0);
    for p in &r.pair {
        println!("  t = {:6.2}  cross-origin contacts {:4}  compressive force {:.3e}", p[0], p[1], p[2]);
    }
    for g in r.global.iter().step_by((r.global.len() / 10).max(1)) {
        println!("  t = {:6.2}  agglomerates {}  max|Du| {:.2e}  KE {:.3e}", g[0], g[1], g[2], g[3]);
    }
    let t_last = r.agglomerates.last().map(|a| a[0]).unwrap_or(0.0);
    for a in r.agglomerates.iter().filter(|a| a[0] == t_last) {
        println!("  final agglomerate {}: N = {}, Rg = {:.4}, coordination {:.2}, centroid ({:.3}, {:.3}, {:.3})", a[1], a[2], a[6], a[7], a[3], a[4], a[5]);
    }
    println!("  {} snapshots, fields: {:?}", r.snapshots.len(), r.field_files);
    // Rotation rate of the largest agglomerate about z from its particles'
    // angular momentum about the centroid: Ω_z = Σ [(x − c) × (v − v_c)]_z / Σ ((x−c)_x² + (x−c)_y²)
    // (equal masses), against the fluid element rate −S/2.
    let mut rates = Vec::new();
    for snap in &r.snapshots {
        let Some(big) = largest_label(&snap.agglomerate) else { continue };
        let idx: Vec<usize> = (0..snap.position.len()).filter(|&i| snap.agglomerate[i] == big).collect();
        let n = idx.len() as f64;
        let mean = |v: &Vec<[f64; 3]>, c: usize| idx.iter().map(|&i| v[i][c]).sum::<f64>() / n;
        let (cx, cy) = (mean(&snap.position, 0), mean(&snap.position, 1));
        let (vx, vy) = (mean(&snap.velocity, 0), mean(&snap.velocity, 1));
        let (mut l, mut i2) = (0.0, 0.0);
        for &i in &idx {
            let (dx, dy) = (snap.position[i][0] - cx, snap.position[i][1] - cy);
            let (ux, uy) = (snap.velocity[i][0] - vx, snap.velocity[i][1] - vy);
            l += dx * uy - dy * ux;
            i2 += dx * dx + dy * dy;
        }
        let w = l / i2;
        rates.push(w);
        println!("  t = {:6.2}: largest agglomerate N = {}, rotation rate Ω_z = {:+.4} (−S/2 = {:+.4})", snap.time, idx.len(), w, -0.5 * r.info.shear_rate);
    }
    if rates.len() > 2 {
        let late = &rates[rates.len() / 3..];
        let m = late.iter().sum::<f64>() / late.len() as f64;
        let sd = (late.iter().map(|w| (w - m).powi(2)).sum::<f64>() / (late.len() as f64 - 1.0).max(1.0)).sqrt();
        println!("  mean rotation rate over the last two thirds: {m:+.4} ± {:.4} (standard error), i.e. {:.3} × (−S/2); frequency |Ω|/2π = {:.4}", sd / (late.len() as f64).sqrt(), m / (-0.5 * r.info.shear_rate), m.abs() / (2.0 * std::f64::consts::PI));
    }
}

fn largest_label(labels: &[i64]) -> Option<i64> {
    let mut counts = std::collections::BTreeMap::new();
    for &l in labels.iter().filter(|&&l| l >= 0) {
        *counts.entry(l).or_insert(0usize) += 1;
    }
    counts.into_iter().max_by_key(|&(l, c)| (c, -l)).map(|(l, _)| l)
}
