//! Synthetic fractal agglomerates (issues 3 and 18): prescribed Rg,
//! recovered d_f, one component, no overlap beyond the equilibrium contact,
//! prescribed mean coordination (trees and closed loops), determinism.
use data_schema::{AgglomerateFile, Material, Provenance};
use dem::agglomerate::{label, radius_of_gyration, LONE};
use dem::Vec3;
use turb_agglom::synth::{contacts, generate, prescribed_rg, SynthError, SynthSpec, COORDINATION_TOLERANCE};

fn spec(n: usize, df: f64, kf: f64, seed: u64) -> SynthSpec {
    SynthSpec::with_kf(n, df, kf, seed, &Material::default())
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

/// N, connectivity, contacts at the equilibrium distance, no other overlaps,
/// and the contact count: N − 1 for a tree, else the mean coordination
/// within `COORDINATION_TOLERANCE` of the request.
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
    // No pair closer than 2r that is not a contact: `contacts` lists every
    // pair closer than 2r, so check its complement by brute force.
    let close = (0..n).flat_map(|i| (i + 1..n).map(move |j| (i, j))).filter(|&(i, j)| (p[i] - p[j]).norm() < 2.0 * s.radius).count();
    assert_eq!(close, c.len());
    if s.is_tree() {
        assert_eq!(c.len(), n - 1, "a tree of single contacts");
    } else {
        let got = 2.0 * c.len() as f64 / n as f64;
        assert!((got - s.coordination).abs() <= COORDINATION_TOLERANCE, "N = {n}, d_f = {}: coordination {got}, asked {}", s.df, s.coordination);
    }
}

#[test]
fn prescribed_coordination_rg_and_structure_over_n_df_and_c() {
    // The grid: N ∈ {50, 328, 1000}, d_f ∈ {1.8, 2.1, 2.5},
    // C ∈ {2 (a tree), 3, 3.9}, all at k_f = 1.3.
    for n in [50, 328, 1000] {
        for df in [1.8, 2.1, 2.5] {
            for c in [2.0, 3.0, 3.9] {
                let s = spec(n, df, 1.3, 11).with_coordination(c);
                let t0 = std::time::Instant::now();
                let p = generate(&s).unwrap_or_else(|e| panic!("N = {n}, d_f = {df}, C = {c}: {e}"));
                check_structure(&p, &s);
                // The last join is exact in Γ: Rg as prescribed to round-off.
                let (rg, want) = (radius_of_gyration(&p), prescribed_rg(n, &s));
                assert!(((rg - want) / want).abs() < 1e-9, "N = {n}, d_f = {df}, C = {c}: Rg = {rg}, prescribed {want}");
                println!("N = {n}, d_f = {df}, C = {c}: coordination {:.3}, {:.2} s", 2.0 * contacts(&p, s.radius).len() as f64 / n as f64, t0.elapsed().as_secs_f64());
            }
        }
    }
}

#[test]
fn ensemble_with_loops_recovers_df_and_kf() {
    let sizes = [50, 90, 160, 300, 550, 1000];
    let kf = 1.3;
    for df in [1.8, 2.1, 2.5] {
        let (mut lx, mut ly) = (Vec::new(), Vec::new());
        for (k, &n) in sizes.iter().enumerate() {
            let s = spec(n, df, kf, 200 + k as u64).with_coordination(3.9);
            let p = generate(&s).unwrap_or_else(|e| panic!("N = {n}, d_f = {df}: {e}"));
            check_structure(&p, &s);
            lx.push((radius_of_gyration(&p) / s.radius).ln());
            ly.push((n as f64).ln());
        }
        let (slope, intercept) = fit(&lx, &ly);
        println!("C = 3.9, d_f = {df}: fitted d_f = {slope:.4}, k_f = {:.4}", intercept.exp());
        assert!((slope - df).abs() <= 0.05, "d_f = {df}: fitted {slope}");
        assert!((intercept.exp() - kf).abs() <= 0.05 * kf, "d_f = {df}: fitted k_f {}", intercept.exp());
    }
}

#[test]
fn unreachable_coordination_fails_naming_the_limit() {
    // Loose structures leave too few overlap-free places touching 3 particles.
    let e = generate(&spec(328, 1.8, 1.3, 1).with_coordination(5.5)).unwrap_err();
    assert!(matches!(e, SynthError::Coordination { reached, .. } if reached < 5.5 - COORDINATION_TOLERANCE), "{e}");
    assert!(e.to_string().contains("lower the coordination"), "{e}");
    // The study's compact k_f = 2.7 forces nested monomers: too many contacts for C = 3.
    let e = generate(&spec(328, 2.12, 2.7011, 1).with_coordination(3.0)).unwrap_err();
    assert!(matches!(e, SynthError::Coordination { reached, .. } if reached > 3.0 + COORDINATION_TOLERANCE), "{e}");
    assert!(e.to_string().contains("raise the coordination"), "{e}");
    // Outside what one particle touching at most three allows, or not a number.
    for c in [6.0, -1.0, f64::NAN] {
        assert!(matches!(generate(&spec(100, 2.0, 1.3, 1).with_coordination(c)), Err(SynthError::Parameter(_))), "C = {c}");
    }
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
    let write = |name: &str, seed: u64, c: f64| {
        let s = spec(328, 2.12, 1.3, seed).with_coordination(c);
        let p = generate(&s).unwrap();
        let path = dir.join(name);
        let prov = Provenance { tool: "test".into(), version: "0".into(), config: "{}".into(), sim_time: 0.0 };
        turb_agglom::export::write_at_rest(&path, &p, &contacts(&p, s.radius), &m, prov).unwrap();
        std::fs::read(&path).unwrap()
    };
    let a = write("a.h5", 7, 2.0);
    let b = write("b.h5", 7, 2.0);
    let c = write("c.h5", 8, 2.0);
    assert_eq!(a, b, "same seed, same bytes");
    assert_ne!(a, c, "another seed, another agglomerate");
    let l1 = write("l1.h5", 7, 3.9);
    let l2 = write("l2.h5", 7, 3.9);
    assert_eq!(l1, l2, "same seed, same bytes, with loops");
    assert_ne!(l1, write("l3.h5", 8, 3.9));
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
fn the_studys_three_agglomerates_with_its_df_and_coordination() {
    // docs/methods.md §2: d_f = 2.12 (its Figure 1), coordination 3.9, (N0, Rg0/d) of
    // G1–G3; k_f ≈ 2.7 follows, too compact for a tree of single contacts.
    let m = Material::default();
    for (n, rg_d) in [(328usize, 4.81), (269, 4.40), (577, 6.17)] {
        let s = SynthSpec::with_rg_over_d(n, 2.12, rg_d, 1, &m).with_coordination(3.9);
        let p = generate(&s).unwrap_or_else(|e| panic!("N = {n}: {e}"));
        check_structure(&p, &s);
        let got = radius_of_gyration(&p) / m.diameter;
        assert!((got - rg_d).abs() < 1e-9 * rg_d, "N = {n}: Rg/d = {got}");
    }
    let e = generate(&SynthSpec::with_rg_over_d(328, 2.12, 4.81, 1, &m)).unwrap_err();
    assert!(matches!(e, SynthError::NoPlacement { .. }), "the tree: {e}");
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
