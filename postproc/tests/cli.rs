//! Every postproc subcommand on small run files made here: a pair run that
//! bounced with one exchanged particle, and three single runs at different
//! Ad; every figure subcommand must write a PNG.
use data_schema::xdmf::{write_grid_fields, Attribute, GridGeometry, Values};
use data_schema::{AgglomerateFile, AgglomerateRow, GlobalRow, Material, PairRow, ParticleSnapshot, Provenance, RunFile, RunInfo};
use std::path::{Path, PathBuf};
use std::process::Command;

fn scratch(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("agglo-postproc-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

const R: f64 = 0.02;
const S: f64 = 0.5;

/// A cube of k³ particles centred at `c`, rotating rigidly at −S/2 about z.
fn block(c: [f64; 3], k: usize) -> (Vec<[f64; 3]>, Vec<[f64; 3]>) {
    let mut p = Vec::new();
    let mut v = Vec::new();
    for i in 0..k {
        for j in 0..k {
            for l in 0..k {
                let x = [c[0] + 2.0 * R * (i as f64 - 0.5 * (k - 1) as f64), c[1] + 2.0 * R * (j as f64 - 0.5 * (k - 1) as f64), c[2] + 2.0 * R * (l as f64 - 0.5 * (k - 1) as f64)];
                let (rx, ry) = (x[0] - c[0], x[1] - c[1]);
                // Ω = −S/2 e_z: v = Ω × r = (S/2 ry, −S/2 rx, 0), plus the ambient S y at the centre.
                v.push([0.5 * S * ry + S * c[1], -0.5 * S * rx, 0.0]);
                p.push(x);
            }
        }
    }
    (p, v)
}

fn snapshot(time: f64, parts: &[(Vec<[f64; 3]>, Vec<[f64; 3]>, u32, i64)]) -> ParticleSnapshot {
    let mut s = ParticleSnapshot { time, ..Default::default() };
    for (p, v, origin, label) in parts {
        for (x, u) in p.iter().zip(v) {
            s.position.push(*x);
            s.velocity.push(*u);
            s.origin.push(*origin);
            s.agglomerate.push(*label);
            s.compressive_force.push(x[0].abs());
            s.slip.push([0.01 * x[1], 0.0, 0.0]);
            s.angular_velocity.push([0.0, 0.0, -0.25]);
            s.coordination.push(if *label >= 0 { 3 } else { 0 });
            s.radius.push(R);
        }
    }
    s
}

fn info(case: &str, kind: &str, ad: f64, da: f64) -> RunInfo {
    RunInfo { case: case.into(), kind: kind.parse().unwrap(), ad, da_over_rg0: da, shear_rate: S, nu: 0.0003, dt: 0.005, t_end: 2.0, grid: 12, particle_radius: Some(R), ..Default::default() }
}

/// The per-agglomerate time series from snapshots (as shear-collide records it).
fn series(snaps: &[ParticleSnapshot]) -> Vec<AgglomerateRow> {
    let mut rows = Vec::new();
    for s in snaps {
        let mut labels: Vec<i64> = s.agglomerate.iter().cloned().filter(|l| *l >= 0).collect();
        labels.sort();
        labels.dedup();
        for l in labels {
            let m: Vec<[f64; 3]> = s.agglomerate.iter().zip(&s.position).filter(|(a, _)| **a == l).map(|(_, p)| *p).collect();
            let c = postproc::diag::centroid(&m);
            rows.push(AgglomerateRow::from_array([s.time, l as f64, m.len() as f64, c[0], c[1], c[2], postproc::diag::radius_of_gyration(&m), 3.0, 0.1 * s.time, 0.01]));
        }
    }
    rows
}

fn write_pair(dir: &Path) -> PathBuf {
    std::fs::create_dir_all(dir).unwrap();
    let (a, va) = block([-0.3, 0.1, 0.0], 3);
    let (b, vb) = block([0.3, -0.1, 0.0], 3);
    let s0 = snapshot(0.0, &[(a.clone(), va.clone(), 0, 0), (b.clone(), vb.clone(), 1, 1)]);
    // Final: origin-0 particle 0 sits in agglomerate 1, origin-1 particle 26 is lone.
    let mut s1 = snapshot(2.0, &[(a, va, 0, 0), (b, vb, 1, 1)]);
    s1.agglomerate[0] = 1;
    s1.agglomerate[53] = -1;
    let snaps = vec![s0, s1];
    let pair: Vec<PairRow> = (0..=8).map(|k| PairRow::from_array([0.25 * k as f64, k as f64, 0.1 * k as f64])).collect();
    let global = vec![GlobalRow::from_array([0.0, 2.0, 0.0, 1.0, 0.95, 0.97]), GlobalRow::from_array([2.0, 2.0, 1e-7, 1.0, 0.95, 0.97])];
    // A small field file on a 12³ grid over (−2, 2)³.
    let n = 12;
    let (hx, hy) = (4.0 / n as f64, 4.0 / (n - 1) as f64);
    let geom = GridGeometry { n: [n, n, n], origin: [-2.0; 3], spacing: [hx, hy, hx] };
    let mut u = Vec::new();
    let mut ur = Vec::new();
    for _ix in 0..n {
        for iy in 0..n {
            for _iz in 0..n {
                let y = -2.0 + hy * iy as f64;
                let bump = 0.05 * (-(y * y)).exp();
                u.push([S * y + bump, 0.0, 0.0]);
                ur.push([bump, 0.0, 0.0]);
            }
        }
    }
    let wr = vec![[0.0, 0.0, 0.1]; n * n * n];
    let wm = vec![0.1; n * n * n];
    let c = vec![0.0; n * n * n];
    write_grid_fields(
        &dir.join("fields_t0002.000.h5"),
        &dir.join("fields_t0002.000.xmf"),
        &geom,
        &[
            Attribute { name: "u", values: Values::Vector(&u) },
            Attribute { name: "u_rel", values: Values::Vector(&ur) },
            Attribute { name: "omega_rel", values: Values::Vector(&wr) },
            Attribute { name: "omega_rel_mag", values: Values::Scalar(&wm) },
            Attribute { name: "c", values: Values::Scalar(&c) },
        ],
        Some(2.0),
    )
    .unwrap();
    let r = RunFile {
        info: info("B.1", "pair", 666.0, 0.52),
        finished: true,
        agglomerates: series(&snaps),
        pair,
        global,
        contacts: vec![],
        snapshots: snaps,
        field_files: vec!["fields_t0002.000.xmf".into()],
    };
    let path = dir.join("run.h5");
    r.write(&path).unwrap();
    path
}

fn write_single(dir: &Path, case: &str, ad: f64, pieces: usize, finished: bool) -> PathBuf {
    std::fs::create_dir_all(dir).unwrap();
    let (a, va) = block([0.0, 0.0, 0.0], 4);
    let s0 = snapshot(0.0, &[(a.clone(), va.clone(), 0, 0)]);
    // Final: `pieces` fragments (labels by x layer).
    let mut s1 = snapshot(2.0, &[(a, va, 0, 0)]);
    for (i, l) in s1.agglomerate.iter_mut().enumerate() {
        *l = ((i / 16) % pieces) as i64;
    }
    let snaps = vec![s0, s1];
    let r = RunFile { info: info(case, "single", ad, 0.0), finished, agglomerates: series(&snaps), pair: vec![], global: vec![], contacts: vec![], snapshots: snaps, field_files: vec![] };
    let path = dir.join("run.h5");
    r.write(&path).unwrap();
    path
}

fn postproc(args: &[&str]) -> (i32, String, String) {
    // The two tests run in parallel threads of one process: a child spawned
    // by one inherits (HDF5 opens files without close-on-exec) the locked
    // descriptor of a file the other is writing at that moment, and holds its
    // lock. The children therefore skip HDF5's advisory locking.
    let o = Command::new(env!("CARGO_BIN_EXE_postproc")).args(args).env("HDF5_USE_FILE_LOCKING", "FALSE").output().unwrap();
    (o.status.code().unwrap_or(-1), String::from_utf8_lossy(&o.stdout).into_owned(), String::from_utf8_lossy(&o.stderr).into_owned())
}

fn is_png(p: &Path) -> bool {
    std::fs::read(p).map(|b| b.len() > 1000 && b.starts_with(b"\x89PNG\r\n\x1a\n")).unwrap_or(false)
}

#[test]
fn classify_table_diagnostics_fields_and_every_figure() {
    let root = scratch("all");
    let pair = write_pair(&root.join("pair"));
    for (k, (ad, pieces)) in [(100.0, 4), (300.0, 2), (1000.0, 1)].iter().enumerate() {
        write_single(&root.join(format!("single{k}")), &format!("A.{}", k + 1), *ad, *pieces, true);
    }
    let out = root.join("out");
    let o = out.to_str().unwrap();
    let pr = pair.to_str().unwrap();
    let r = root.to_str().unwrap();

    let (code, stdout, stderr) = postproc(&["classify", pr, "--out", o]);
    assert_eq!(code, 0, "{stderr}");
    assert!(stdout.contains("bounce") && stdout.contains("[27, 26]") && stdout.contains("lone 1"), "{stdout}");
    assert!(stdout.contains("1 of origin 0, 0 of origin 1"), "{stdout}");
    let csv = std::fs::read_to_string(out.join("classify.csv")).unwrap();
    assert!(csv.lines().nth(1).unwrap().starts_with("B.1,pair,666,0.52,2,bounce,2,27 26,1,1,0,true"), "{csv}");
    let js: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(out.join("classify.json")).unwrap()).unwrap();
    assert_eq!(js[0]["outcome"], "bounce");

    let (code, stdout, stderr) = postproc(&["table", r, "--out", o]);
    assert_eq!(code, 0, "{stderr}");
    let single = std::fs::read_to_string(out.join("single_runs.csv")).unwrap();
    let lines: Vec<&str> = single.lines().collect();
    assert_eq!(lines.len(), 4, "{single}");
    assert!(lines[1].starts_with("A.1,100,64,") && lines[1].contains(",4,0,16 16 16 16,true"), "{single}");
    assert!(lines[3].starts_with("A.3,1000,64,") && lines[3].contains(",1,0,64,true"), "{single}");
    let pairs = std::fs::read_to_string(out.join("pair_runs.csv")).unwrap();
    assert!(pairs.lines().nth(1).unwrap().starts_with("B.1,666,27,"), "{pairs}");
    assert!(pairs.contains(",0.52,bounce,27,26,,,,0,1,1,0,true"), "{pairs}");
    assert!(stdout.contains("## Colliding pairs"));

    let (code, stdout, stderr) = postproc(&["diagnostics", pr, "--out", o, "--from", "0", "--to", "0"]);
    assert_eq!(code, 0, "{stderr}");
    // The blocks rotate rigidly at −S/2: the estimate must say so.
    let rot: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(out.join("B.1_rotation.json")).unwrap()).unwrap();
    let fit = &rot["rigid_body_fit"];
    assert!((fit["omega_z"].as_f64().unwrap() + 0.25).abs() < 1e-12, "{rot} {stdout}");
    assert!((fit["ratio"].as_f64().unwrap() - 1.0).abs() < 1e-10);
    assert!(rot.get("labelled_particles").is_some(), "{rot}");
    let d = std::fs::read_to_string(out.join("B.1_diagnostics.csv")).unwrap();
    assert_eq!(d.lines().count(), 1 + 2 + 2, "{d}");

    let (code, stdout, stderr) = postproc(&["fields", pr, "--time", "2", "--out", o]);
    assert_eq!(code, 0, "{stderr}");
    for f in ["fields_t0002.000.xmf", "fields_t0002.000.h5", "particles_t0002.000.xmf", "particles_t0002.000.h5"] {
        assert!(out.join(f).exists(), "{f}: {stdout}");
    }
    let xml = std::fs::read_to_string(out.join("fields_t0002.000.xmf")).unwrap();
    for a in ["\"u\"", "\"u_rel\"", "\"omega\"", "\"omega_rel\"", "\"omega_rel_mag\"", "\"c\""] {
        assert!(xml.contains(&format!("Name={a}")), "{a}");
    }
    let (_, _, data) = data_schema::xdmf::read_grid_field(&out.join("fields_t0002.000.h5"), "omega").unwrap();
    match data {
        data_schema::xdmf::GridData::Vector(v) => assert!((v[0][2] - (0.1 - S)).abs() < 1e-15),
        _ => panic!("omega is a vector"),
    }

    // An agglomerate file for the fractal figure, and a CSV table.
    let (p, _) = block([0.0; 3], 3);
    let agg = AgglomerateFile {
        velocity: vec![[0.0; 3]; p.len()],
        angular_velocity: vec![[0.0; 3]; p.len()],
        radius: vec![R; p.len()],
        origin: vec![0; p.len()],
        contacts: vec![],
        material: Material::default(),
        provenance: Provenance { tool: "test".into(), version: "0".into(), config: "{}".into(), sim_time: 0.0 },
        position: p,
    };
    agg.write(&root.join("agg.h5")).unwrap();
    std::fs::write(root.join("table.csv"), "N,Rg_over_r\n10,3.1\n30,5.9\n100,10.5\n").unwrap();

    let png = |name: &str| out.join(format!("{name}.png"));
    let figs: Vec<(&str, Vec<String>)> = vec![
        ("fractal", vec![root.join("agg.h5").display().to_string(), root.join("table.csv").display().to_string()]),
        ("rg", vec![pr.into()]),
        ("velocities", vec![pr.into()]),
        ("moments", vec![pr.into()]),
        ("contacts", vec![pr.into()]),
        ("flow", vec![pr.into(), "--time".into(), "2".into()]),
        ("scatter", vec![pr.into(), "--time".into(), "2".into(), "--color".into(), "origin".into()]),
        ("fragments", vec![r.into()]),
        ("regime", vec![r.into()]),
        ("captured", vec![r.into()]),
    ];
    for (name, args) in &figs {
        let target = png(name);
        let mut a: Vec<&str> = vec!["figure", name];
        a.extend(args.iter().map(|s| s.as_str()));
        a.extend(["--out", target.to_str().unwrap()]);
        let (code, stdout, stderr) = postproc(&a);
        assert_eq!(code, 0, "figure {name}: {stderr}");
        assert!(is_png(&target), "figure {name} wrote no PNG: {stdout}");
        if *name == "fragments" {
            // 4, 2, 1 fragments at Ad 100, 300, 1000: a power law of slope log(4)/log(10) ≈ −0.6.
            assert!(stdout.contains("fragments ∝ Ad^-0.6"), "{stdout}");
        }
    }
    for color in ["slip", "force"] {
        let target = png(&format!("scatter_{color}"));
        let (code, _, stderr) = postproc(&["figure", "scatter", pr, "--time", "2", "--color", color, "--out", target.to_str().unwrap()]);
        assert_eq!(code, 0, "{stderr}");
        assert!(is_png(&target));
    }
}

#[test]
fn unfinished_and_unreadable_runs_are_refused_with_status_2() {
    let root = scratch("bad");
    let run = write_single(&root.join("s"), "A.9", 100.0, 2, false);
    let (code, _, stderr) = postproc(&["classify", run.to_str().unwrap(), "--out", root.join("o").to_str().unwrap()]);
    assert_eq!(code, 2);
    assert!(stderr.contains("did not finish") && stderr.contains("--allow-unfinished"), "{stderr}");
    let (code, stdout, stderr) = postproc(&["classify", run.to_str().unwrap(), "--allow-unfinished", "--out", root.join("o").to_str().unwrap()]);
    assert_eq!(code, 0, "{stderr}");
    assert!(stdout.contains("UNFINISHED"), "{stdout}");
    std::fs::write(root.join("junk.h5"), b"not hdf5").unwrap();
    let (code, _, stderr) = postproc(&["classify", root.join("junk.h5").to_str().unwrap()]);
    assert_eq!(code, 2);
    assert!(stderr.contains("junk.h5") && stderr.contains("not a readable HDF5 file"), "{stderr}");
    let (code, _, stderr) = postproc(&["figure", "contacts", run.to_str().unwrap(), "--allow-unfinished", "--out", root.join("c.png").to_str().unwrap()]);
    assert_eq!(code, 2);
    assert!(stderr.contains("not a pair run"), "{stderr}");
    let (code, _, stderr) = postproc(&["fields", run.to_str().unwrap(), "--time", "1", "--allow-unfinished"]);
    assert_eq!(code, 2);
    assert!(stderr.contains("no field snapshots"), "{stderr}");
}

/// `compare` on constructed runs: the bounced pair B.1 against a reference
/// that has it as a bounce (match), a reference case without a run, single
/// runs with and without an entry; a bad reference is refused with status 2.
#[test]
fn compare_puts_runs_beside_the_reference() {
    let root = scratch("compare");
    let pair = write_pair(&root.join("pair"));
    write_single(&root.join("s1"), "A.1", 133.0, 2, true);
    write_single(&root.join("s2"), "A.2", 200.0, 1, true);
    let reference = root.join("ref.json");
    std::fs::write(&reference, r#"{"about": "test", "pair_outcomes": {"B.1": ["B", [27, 26]], "B.2": ["M", [656]]}, "single_runs": {"A.1": "breaks up"}}"#).unwrap();
    let out = root.join("out");
    let (code, stdout, stderr) = postproc(&["compare", "--reference", reference.to_str().unwrap(), root.to_str().unwrap(), "--out", out.to_str().unwrap()]);
    assert_eq!(code, 0, "{stderr}");
    assert!(stdout.contains("| B.1 |") && stdout.contains("| B.2 |"), "{stdout}");
    let csv = std::fs::read_to_string(out.join("compare_pairs.csv")).unwrap();
    let b1 = csv.lines().find(|l| l.starts_with("B.1,")).unwrap();
    assert!(b1.contains(",bounce,27 26,1,1,0,bounce,27 26,yes,"), "{b1}");
    let b2 = csv.lines().find(|l| l.starts_with("B.2,")).unwrap();
    assert!(b2.contains("no run") && b2.contains("merger,656"), "{b2}");
    let singles = std::fs::read_to_string(out.join("compare_singles.csv")).unwrap();
    assert!(singles.contains("A.1,133,2,0,32 32,breaks up") && singles.contains("A.2,200,1,0,64,no reference entry"), "{singles}");
    let js: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(out.join("compare.json")).unwrap()).unwrap();
    assert_eq!(js["counts"].as_array().unwrap().last().unwrap()["matching"], 1);
    assert!(out.join("compare.md").exists() && out.join("compare_counts.csv").exists() && out.join("compare_a4.csv").exists());
    // The regime map with the published outcomes as hollow markers.
    let png = root.join("regime.png");
    let (code, _, stderr) = postproc(&["figure", "regime", root.to_str().unwrap(), "--reference", reference.to_str().unwrap(), "--out", png.to_str().unwrap()]);
    assert_eq!(code, 0, "{stderr}");
    assert!(is_png(&png));
    // A bad reference: exit 2, the file and the field named, nothing written.
    std::fs::write(&reference, r#"{"pair_outcomes": {"B.1": ["Q", [1]]}}"#).unwrap();
    let out2 = root.join("out2");
    let (code, _, stderr) = postproc(&["compare", "--reference", reference.to_str().unwrap(), pair.to_str().unwrap(), "--out", out2.to_str().unwrap()]);
    assert_eq!(code, 2);
    assert!(stderr.contains("ref.json") && stderr.contains("pair_outcomes.B.1"), "{stderr}");
    assert!(!out2.exists());
}

/// Issue #20 item 4 for the grid-field reader: seeded truncations and byte
/// flips of a field file never crash `postproc fields`; it either reads a
/// file that is still valid (status 0) or exits 2 naming the file, and then
/// writes nothing.
#[test]
fn damaged_field_files_are_read_or_refused_naming_the_file() {
    let root = scratch("damaged-fields");
    let run = write_pair(&root.join("pair"));
    let field = root.join("pair/fields_t0002.000.h5");
    let good = std::fs::read(&field).unwrap();
    let (mut read, mut refused) = (0, 0);
    for k in 0..60u64 {
        let bad = dem::rng::damage(&good, k);
        std::fs::write(&field, &bad).unwrap();
        let out = root.join(format!("out{k}"));
        let (code, _, stderr) = postproc(&["fields", run.to_str().unwrap(), "--time", "2", "--out", out.to_str().unwrap()]);
        match code {
            0 => read += 1,
            2 => {
                assert!(stderr.contains(field.to_str().unwrap()), "damage {k}: exit 2 without the file named: {stderr}");
                assert!(!out.exists() || std::fs::read_dir(&out).unwrap().next().is_none(), "damage {k}: refused but wrote into {}", out.display());
                refused += 1;
            }
            c => panic!("damage {k}: status {c} (a crash or a panic): {stderr}"),
        }
    }
    println!("damaged field files: {read} read, {refused} refused");
    assert!(refused > 20, "most damage must be detected ({refused} of 60 refused)");
}

/// A case summary of a pair run as `postproc summarize` writes it, with an
/// effective-sphere prediction when `effective` names one.
fn pair_summary(case: &str, ad: f64, da: f64, outcome: &str, sizes: &[usize], effective: Option<(&str, Option<f64>)>) -> String {
    let mut s = serde_json::json!({
        "schema": "agglo-case-summary", "schema_version": 1, "case": case, "kind": "pair", "agglomerate": "G1",
        "ad": ad, "da_over_rg0": da, "gamma": 0.01, "grid": 64, "t_end": 30.0, "outcome": outcome,
        "sizes": sizes, "lone": 0, "captured": [1, 2], "first_encounter": null, "diagnostics": null,
        "revision": "test", "config": {}, "config_digest": "0", "agglomerate_digest": null, "initial_state": null
    });
    if let Some((prediction, e)) = effective {
        s["effective"] = serde_json::json!({"stokes": 40.7, "radius_over_rg0": 1.291, "impact_over_sticking": 10.0, "prediction": prediction, "restitution": e});
    }
    s.to_string()
}

/// Issue #40: the ensemble's probabilities beside the study's outcome, its
/// regime map by P(merger), and the effective-sphere comparison per class
/// (table and map) from case summaries; summaries without an
/// effective-sphere prediction are refused for its map with status 2.
#[test]
fn ensemble_maps_and_the_effective_comparison_come_from_summaries() {
    let root = scratch("ensemble");
    let dir = root.join("summaries");
    std::fs::create_dir_all(&dir).unwrap();
    let bounce = Some(("bounce", Some((1.0f64 - 1.0 / 100.0).sqrt())));
    for (case, ad, da, outcome, sizes) in [
        ("B.11-o1", 999.0, 1.04, "merger", vec![682]),
        ("B.11-o2", 999.0, 1.04, "bounce", vec![341, 341]),
        ("B.11-o3", 999.0, 1.04, "merger", vec![682]),
        ("B.11-o4", 999.0, 1.04, "fragmentation", vec![400, 200, 82]),
        ("B.1-o1", 333.0, 0.52, "merger", vec![682]),
    ] {
        std::fs::write(dir.join(format!("{case}.json")), pair_summary(case, ad, da, outcome, &sizes, bounce)).unwrap();
    }
    let reference = root.join("ref.json");
    std::fs::write(&reference, r#"{"pair_outcomes": {"B.11": ["B", [358, 298]], "B.1": ["F", [213, 392, 51]]}}"#).unwrap();
    let (d, r) = (dir.to_str().unwrap(), reference.to_str().unwrap());
    let (code, stdout, stderr) = postproc(&["ensemble", d, "--reference", r]);
    assert_eq!(code, 0, "{stderr}");
    assert!(stdout.contains("| G1 | 999 | 1.04 | 4 | 0.50 [0.15, 0.85] | 0.25 [0.05, 0.70] | 0.25 [0.05, 0.70] | 0 / 0 / 0 / 0 |") && stdout.contains(" B |\n"), "{stdout}");
    assert!(stdout.contains("| G1 | 333 | 0.52 | 1 | 1.00 [0.21, 1.00] |") && stdout.contains(" F |\n"), "{stdout}");
    // The effective spheres bounce in every run: right in B.11-o2 only.
    let (code, stdout, stderr) = postproc(&["ensemble", d, "--reference", r, "--effective"]);
    assert_eq!(code, 0, "{stderr}");
    assert!(stdout.contains("| G1 | 999 | 1.04 | 4 | 40.7 | 10.0 | bounce (e = 0.995) × 4 | 2 / 1 / 1 | 1 of 4 | B |"), "{stdout}");
    assert!(stdout.contains("agree with the CFD-DEM outcome in 1 of 5 pair runs, and with the study's published outcome of the case in 4 of 5"), "{stdout}");
    // Calibrated on the one published bounce among them (B.11; B.1 fragments): below its threshold.
    assert!(stdout.contains("γ_e = κ γ with κ = 12.1 (any κ below 15.8 matches as many), which predicts 1 of those 1"), "{stdout}");
    for fig in ["ensemble", "effective"] {
        let png = root.join(format!("{fig}.png"));
        let (code, _, stderr) = postproc(&["figure", fig, d, "--reference", r, "--out", png.to_str().unwrap()]);
        assert_eq!(code, 0, "{fig}: {stderr}");
        assert!(is_png(&png), "{fig}");
    }
    // The effective map calibrated on the same summaries.
    let png = root.join("effective-calibrated.png");
    let (code, _, stderr) = postproc(&["figure", "effective", d, "--reference", r, "--calibration", d, "--out", png.to_str().unwrap()]);
    assert_eq!(code, 0, "{stderr}");
    assert!(is_png(&png));
    // Without predictions (summaries of older builds) the effective map has nothing to draw.
    let old = root.join("old");
    std::fs::create_dir_all(&old).unwrap();
    std::fs::write(old.join("B.2.json"), pair_summary("B.2", 666.0, 0.52, "merger", &[682], None)).unwrap();
    let png = root.join("none.png");
    let (code, _, stderr) = postproc(&["figure", "effective", old.to_str().unwrap(), "--out", png.to_str().unwrap()]);
    assert_eq!(code, 2);
    assert!(stderr.contains("no pair summary with an effective-sphere prediction"), "{stderr}");
    assert!(!png.exists());
}
