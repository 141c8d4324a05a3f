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
}
