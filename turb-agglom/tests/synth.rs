//! Synthetic fractal agglomerates (issue 3): prescribed Rg, recovered d_f,
//! one component, no overlap beyond the equilibrium contact, determinism.
use data_schema::{AgglomerateFile, Material, Provenance};
use dem::agglomerate::{label, radius_of_gyration, LONE};
use dem::Vec3;
use turb_agglom::synth::{contacts, generate, prescribed_rg, SynthError, SynthSpec};

fn spec(n: usize, df: f64, kf: f64, seed: u64) -> SynthSpec {
    let m = Material::default();
    SynthSpec { n, df, kf, radius: m.radius(), contact_distance: dem::cluster::contact_distance(&m), seed }
}

/// Least-squares slope and intercept of y on x.
fn fit(x: &[f64], y: &[f64]) -> (f64, f64) {
    let n = x.len() as f64;
    let (mx, my) = (x.iter().sum::<f64>() / n, y.iter().sum::<f64>() / n);
    let sxy: f64 = x.iter().zip(y).map(|(a, b)| (a - mx) * (b - my)).sum();
    let sxx: f64 = x.iter().map(|a| (a - mx).powi(2)).sum();
    let slope = sxy / sxx;
    (slope, my - slope * mx)
}

fn check_structure(p: &[Vec3], s: &SynthSpec) {
    let n = p.len();
    assert_eq!(n, s.n, "exact N");
    let c = contacts(p, s.radius);
    let (labels, count) = label(n, &c);
    assert_eq!(count, 1, "one connected component");
    assert!(labels.iter().all(|&l| l != LONE));
    // Every touching pair sits at the equilibrium contact distance; no other overlaps.
    for &[i, j] in &c {
        let d = (p[i as usize] - p[j as usize]).norm();
        assert!((d - s.contact_distance).abs() < 1e-12 * s.contact_distance, "pair ({i}, {j}) at {d}, contact distance {}", s.contact_distance);
    }
    assert_eq!(c.len(), n - 1, "a tree of single contacts");
}

#[test]
fn rg_prescribed_and_df_recovered_for_three_fractal_dimensions() {
    let sizes = [50, 90, 160, 300, 550, 1000];
    let kf = 1.3;
    for df in [1.8, 2.1, 2.5] {
        let (mut lx, mut ly) = (Vec::new(), Vec::new());
        for (k, &n) in sizes.iter().enumerate() {
            let s = spec(n, df, kf, 100 + k as u64);
            let p = generate(&s).unwrap_or_else(|e| panic!("N = {n}, d_f = {df}: {e}"));
            check_structure(&p, &s);
            let rg = radius_of_gyration(&p);
            let want = prescribed_rg(n, &s);
            assert!(((rg - want) / want).abs() < 0.01, "d_f = {df}, N = {n}: Rg = {rg}, prescribed {want}");
            lx.push((rg / s.radius).ln());
            ly.push((n as f64).ln());
        }
        let (slope, intercept) = fit(&lx, &ly);
        println!("d_f = {df}: fitted d_f = {slope:.4}, k_f = {:.4}", intercept.exp());
        assert!((slope - df).abs() <= 0.05, "d_f = {df}: fitted {slope}");
    }
}

#[test]
fn same_seed_gives_identical_file() {
    let dir = std::env::temp_dir().join(format!("agglo-synth-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let m = Material::default();
    let write = |name: &str, seed: u64| {
        let s = spec(328, 2.12, 1.3, seed);
        let p = generate(&s).unwrap();
        let path = dir.join(name);
        let prov = Provenance { tool: "test".into(), version: "0".into(), config: "{}".into(), sim_time: 0.0 };
        turb_agglom::export::write_at_rest(&path, &p, &contacts(&p, s.radius), &m, prov).unwrap();
        std::fs::read(&path).unwrap()
    };
    let a = write("a.h5", 7);
    let b = write("b.h5", 7);
    let c = write("c.h5", 8);
    assert_eq!(a, b, "same seed, same bytes");
    assert_ne!(a, c, "another seed, another agglomerate");
    // And the file is a valid agglomerate file with N − 1 live contacts.
    let f = AgglomerateFile::read(&dir.join("a.h5")).unwrap();
    assert_eq!(f.len(), 328);
    assert_eq!(f.contacts.len(), 327);
}

#[test]
fn impossible_requests_fail_with_the_limit_named() {
    // Far too compact: fails (does not hang) and says which way to go.
    let e = generate(&spec(577, 3.0, 3.0, 1)).unwrap_err();
    assert!(matches!(e, SynthError::NoPlacement { .. } | SynthError::TooCompact { .. }), "{e}");
    assert!(e.to_string().contains("lower"), "{e}");
    // Far too loose: Γ beyond what one contact reaches.
    let e = generate(&spec(500, 1.2, 0.3, 1)).unwrap_err();
    assert!(matches!(e, SynthError::TooLoose { .. }), "{e}");
    assert!(e.to_string().contains("raise k_f or d_f"), "{e}");
    // Bad parameters.
    assert!(matches!(generate(&spec(1, 2.0, 1.0, 1)), Err(SynthError::Parameter(_))));
    assert!(matches!(generate(&spec(100, 3.5, 1.0, 1)), Err(SynthError::Parameter(_))));
    assert!(matches!(generate(&spec(100, 2.0, -1.0, 1)), Err(SynthError::Parameter(_))));
}

#[test]
fn the_studys_three_agglomerates_can_be_built() {
    // cases.json: G1 (328, Rg0/d = 4.81), G2 (269, 4.40), G3 (577, 6.17); d_f from their sizes.
    let m = Material::default();
    let df = ((577.0f64 / 328.0).ln() / (6.17f64 / 4.81).ln() + (328.0f64 / 269.0).ln() / (4.81f64 / 4.40).ln()) / 2.0;
    for (n, rg_d) in [(328usize, 4.81), (269, 4.40), (577, 6.17)] {
        let kf = n as f64 * (m.radius() / (rg_d * m.diameter)).powf(df);
        let s = spec(n, df, kf, 1);
        let p = generate(&s).unwrap_or_else(|e| panic!("N = {n}: {e}"));
        check_structure(&p, &s);
        let got = radius_of_gyration(&p) / m.diameter;
        assert!((got - rg_d).abs() < 1e-3 * rg_d, "N = {n}: Rg/d = {got}");
    }
}
