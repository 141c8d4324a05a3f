//! Stage 1 end to end on reduced grids: two-way momentum exchange, a 32³
//! run that forms and exports agglomerates, bitwise resume, config errors.
use data_schema::AgglomerateFile;
use dem::Vec3;
use std::path::{Path, PathBuf};
use std::process::Command;
use turb_agglom::config::{ExportTarget, TurbConfig};
use turb_agglom::particles::{seed_particles, ParticleCoupling};
use turb_agglom::sim::TurbSim;
use turb_agglom::spectral::{Dealias, NsParams, SpectralNs, Viscous, BOX};

fn tmp(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("turb-agglom-test-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

fn bin() -> PathBuf {
    PathBuf::from(env!("CARGO_BIN_EXE_turb-agglom"))
}

#[test]
fn two_way_coupling_conserves_total_momentum() {
    // Unforced (P = 0) turbulence with moving particles: the fluid's mean
    // momentum changes only by the particles' reaction, so fluid + particle
    // momentum stays constant.
    for dealias in [Dealias::TwoThirds, Dealias::PhaseShift] {
        let p = NsParams { n: 16, nu: 0.05, dealias, viscous: Viscous::IntegratingFactor, power: 0.0, k_force: 2.5, cfl: 0.5, dt_max: 0.02, dt_fixed: None, seed: 3 };
        let mut ns = SpectralNs::new(p);
        turb_agglom::turbulence::random_field(&mut ns, 0.5, 2.0, 9);
        let material = data_schema::Material::default();
        let mut parts_p = seed_particles(800, &material, 4).unwrap();
        let mut rng = dem::rng::Rng::new(8);
        for v in parts_p.vel.iter_mut() {
            *v = Vec3::new(1.0, 0.0, 0.0) + rng.vec(0.5);
        }
        // Every secondary force on, Du/Dt included.
        ns.track_acceleration();
        let mut parts = ParticleCoupling::new(parts_p, material, 16, 0.05, true, 1.0, data_schema::SecondaryForces::ALL);
        let rho_f = material.density_fluid;
        let total = |ns: &SpectralNs, parts: &ParticleCoupling| -> Vec3 { Vec3::from(ns.mean_velocity()) * (rho_f * BOX.powi(3)) + parts.dem.particles.momentum() };
        let scale: f64 = parts.dem.particles.vel.iter().zip(&parts.dem.particles.mass).map(|(v, m)| m * v.norm()).sum();
        let m0 = total(&ns, &parts);
        let p0 = parts.dem.particles.momentum();
        for _ in 0..20 {
            ns.advance(Some(&mut parts)).unwrap();
        }
        let m1 = total(&ns, &parts);
        let exchanged = (parts.dem.particles.momentum() - p0).norm();
        let drift = (m1 - m0).norm() / scale;
        println!("{dealias:?}: momentum exchanged {exchanged:.4e}, drift of the total {drift:.3e} (relative to Σ m|v| = {scale:.3e})");
        assert!(exchanged > 1e-3 * scale, "the particles must actually exchange momentum");
        assert!(drift < 1e-10, "{dealias:?}: total momentum drifted by {drift:e}");
    }
}

fn small_config() -> TurbConfig {
    TurbConfig {
        grid: 32,
        nu: 0.03,
        spinup_time: 1.5,
        stats_window: 1.0,
        stats_every: 0.25,
        particles: 4000,
        grow_time: 3.0,
        checkpoint_every: 40,
        fit_min_size: 2,
        export: vec![ExportTarget::by_size("big", 50), ExportTarget::by_size("pair", 2), ExportTarget::by_rank("second", 2)],
        ..TurbConfig::default()
    }
}

/// [`small_config`] at 16³ with 1500 particles, spun up for `spinup_time`.
fn tiny_config(spinup_time: f64) -> TurbConfig {
    TurbConfig { grid: 16, particles: 1500, spinup_time, stats_window: 0.5, ..small_config() }
}

fn write_config(dir: &Path, c: &TurbConfig) -> PathBuf {
    let p = dir.join("config.json");
    std::fs::write(&p, serde_json::to_string_pretty(c).unwrap()).unwrap();
    p
}

#[test]
fn a_32_cubed_run_forms_and_exports_agglomerates() {
    let dir = tmp("run32");
    let cfg = write_config(&dir, &small_config());
    let out = dir.join("out");
    let o = Command::new(bin()).args(["run", "--config"]).arg(&cfg).arg("--out").arg(&out).output().unwrap();
    let log = String::from_utf8_lossy(&o.stderr);
    println!("{log}");
    assert!(o.status.success(), "{log}");
    for f in ["spinup_stats.csv", "spectrum.csv", "turbulence.json", "turbulence.h5", "turbulence_u.xmf", "grow_stats.csv", "sizes.csv", "fractal_stats.csv", "fractal.csv", "fractal_fit.json", "grow.json", "final_state.h5"] {
        assert!(out.join(f).exists(), "{f} missing");
    }
    // The population over the growth: one row per statistics row, fits once agglomerates of two sizes exist.
    let fs = std::fs::read_to_string(out.join("fractal_stats.csv")).unwrap();
    assert!(fs.starts_with("t,d_f,k_f,fitted,d_f_N20,k_f_N20,fitted_N20,coordination_N20,coordination_N100\n"), "{fs}");
    assert_eq!(fs.lines().count(), std::fs::read_to_string(out.join("grow_stats.csv")).unwrap().lines().count());
    // Its last row is the final state's: the same fit as fractal_fit.json.
    let last: Vec<f64> = fs.lines().last().unwrap().split(',').map(|x| x.parse().unwrap()).collect();
    let fit: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(out.join("fractal_fit.json")).unwrap()).unwrap();
    assert_eq!(last[0], fit["time"].as_f64().unwrap(), "{fs}");
    assert_eq!((last[1], last[2], last[3]), (fit["d_f"].as_f64().unwrap(), fit["k_f"].as_f64().unwrap(), fit["agglomerates"].as_f64().unwrap()), "{fs} {fit}");
    let summary: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(out.join("grow.json")).unwrap()).unwrap();
    let largest = summary["largest"][0].as_u64().unwrap();
    assert!(summary["agglomerates"].as_u64().unwrap() > 10 && largest >= 3, "{summary}");
    // The exported agglomerates are valid agglomerate files: connected, recentred.
    let second = summary["largest"][1].as_u64().unwrap();
    for (name, target) in [("big", largest), ("pair", 2), ("second", second)] {
        let f = AgglomerateFile::read(&out.join("agglomerates").join(format!("{name}.h5"))).unwrap();
        assert_eq!(f.len() as u64, target, "{name}");
        assert!(f.contacts.len() + 1 >= f.len(), "{name}: a connected agglomerate has ≥ N − 1 contacts");
        let c: Vec3 = f.position.iter().map(|x| Vec3::from(*x)).sum::<Vec3>() / f.len() as f64;
        assert!(c.norm() < 1e-12, "{name}: recentred");
        let cfg: serde_json::Value = serde_json::from_str(&f.provenance.config).unwrap();
        assert!(cfg["Rg_over_d"].as_f64().unwrap() > 0.0);
        // Provenance: the stage-1 config and the build's version and git revision.
        assert_eq!(cfg["stage1"]["particles"].as_u64(), Some(4000), "{name}");
        assert!(f.provenance.version == turb_agglom::VERSION && f.provenance.version.contains(" (git "), "{name}: {}", f.provenance.version);
        let (_, contacts) = dem::io::particles_from_file(&f);
        assert!(contacts.iter().all(|(_, s)| s.alive));
    }
    // The fractal table has the columns postproc reads.
    let table = std::fs::read_to_string(out.join("fractal.csv")).unwrap();
    assert!(table.starts_with("N,Rg_over_r,coordination,coordination_moment\n") && table.lines().count() > 2, "{table}");
    // Every agglomerate is connected: coordination ≥ 2 (N − 1)/N; pairs
    // and triangles have μ(coordination) = 1 (each member alike), and a
    // connected agglomerate's μ is positive.
    for l in table.lines().skip(1) {
        let v: Vec<f64> = l.split(',').map(|x| x.parse().unwrap()).collect();
        assert!(v[2] >= 2.0 * (v[0] - 1.0) / v[0] - 1e-12, "{l}");
        assert!(v[3] > 0.0 && v[3].is_finite(), "{l}");
        if v[0] == 2.0 {
            assert!((v[3] - 1.0).abs() < 1e-12, "{l}");
        }
    }
    // A second run keeps the spun-up field.
    let o = Command::new(bin()).args(["spinup", "--config"]).arg(&cfg).arg("--out").arg(&out).output().unwrap();
    assert!(o.status.success() && String::from_utf8_lossy(&o.stderr).contains("kept"));
    // Export again from the saved state, with other targets.
    let o = Command::new(bin()).args(["export", "--config"]).arg(&cfg).arg("--state").arg(out.join("final_state.h5")).args(["--targets", "x=3,y=4:1.0"]).arg("--out").arg(dir.join("again")).output().unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(o.status.success(), "{err}");
    assert_eq!(AgglomerateFile::read(&dir.join("again/agglomerates/x.h5")).unwrap().len(), 3);
    // Each export printed with N, Rg/d, coordination and its distance to the target.
    assert!(err.lines().any(|l| l.starts_with("exported y: N = ") && l.contains("coordination") && l.contains("to the target (N = 4, Rg/d = 1)")), "{err}");
    let grow: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(dir.join("again/grow.json")).unwrap()).unwrap();
    assert!(grow["exported"][1]["distance"].as_f64().unwrap() >= 0.0 && grow["exported"][1]["coordination"].as_f64().unwrap() >= 1.0, "{grow}");
    // A target of the second moment of coordination too: its value and
    // the agglomerate's are printed, recorded and in the file's provenance.
    let o = Command::new(bin()).args(["export", "--config"]).arg(&cfg).arg("--state").arg(out.join("final_state.h5")).args(["--targets", "z=4:1.0:0.9"]).arg("--out").arg(dir.join("moment")).output().unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(o.status.success(), "{err}");
    assert!(err.lines().any(|l| l.starts_with("exported z: N = ") && l.contains("second moment") && l.contains("μ(coordination) = 0.9)")), "{err}");
    let grow: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(dir.join("moment/grow.json")).unwrap()).unwrap();
    let mu = grow["exported"][0]["coordination_moment"].as_f64().unwrap();
    let prov: serde_json::Value = serde_json::from_str(&AgglomerateFile::read(&dir.join("moment/agglomerates/z.h5")).unwrap().provenance.config).unwrap();
    assert_eq!((prov["target_coordination_moment"].as_f64(), prov["coordination_moment"].as_f64()), (Some(0.9), Some(mu)), "{prov}");
    // A malformed or non-positive moment is refused with exit code 2, naming it.
    for bad in ["z=4:1.0:x", "z=4:1.0:-1"] {
        let o = Command::new(bin()).args(["export", "--config"]).arg(&cfg).arg("--state").arg(out.join("final_state.h5")).args(["--targets", bad]).arg("--out").arg(dir.join("bad")).output().unwrap();
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(2), "{bad}: {err}");
        assert!(err.contains("second moment of coordination") || err.contains("coordination_moment"), "{bad}: {err}");
    }
}

#[test]
fn resume_continues_bitwise() {
    let dir = tmp("resume");
    let c = tiny_config(0.5);
    let spin = dir.join("spin");
    let mut s = TurbSim::new_spinup(c.clone(), &spin);
    s.run(|_| {}).unwrap();
    s.finish_spinup().unwrap();
    let field = spin.join("turbulence.h5");
    let (a_dir, b_dir) = (dir.join("a"), dir.join("b"));
    let mut a = TurbSim::new_grow(c.clone(), &a_dir, &field).unwrap();
    a.callbacks().unwrap();
    for _ in 0..30 {
        a.step(f64::INFINITY).unwrap();
        a.callbacks().unwrap();
    }
    let mut b = TurbSim::new_grow(c.clone(), &b_dir, &field).unwrap();
    b.callbacks().unwrap();
    for _ in 0..13 {
        b.step(f64::INFINITY).unwrap();
        b.callbacks().unwrap();
    }
    b.write_checkpoint().unwrap();
    drop(b);
    let mut b = TurbSim::resume(c.clone(), &b_dir).unwrap();
    for _ in 13..30 {
        b.step(f64::INFINITY).unwrap();
        b.callbacks().unwrap();
    }
    assert_eq!(a.ns.time.to_bits(), b.ns.time.to_bits());
    for k in 0..3 {
        assert!(a.ns.u_hat[k].iter().zip(&b.ns.u_hat[k]).all(|(x, y)| x.re.to_bits() == y.re.to_bits() && x.im.to_bits() == y.im.to_bits()), "û_{k}");
    }
    let (pa, pb) = (&a.parts.as_ref().unwrap().dem, &b.parts.as_ref().unwrap().dem);
    assert_eq!(pa.particles.pos, pb.particles.pos);
    assert_eq!(pa.particles.vel, pb.particles.vel);
    assert_eq!(pa.particles.omega, pb.particles.omega);
    let (la, lb) = (pa.live_contacts(), pb.live_contacts());
    assert!(!la.is_empty(), "the test should cover contacts");
    assert_eq!(la.len(), lb.len());
    for ((ka, sa), (kb, sb)) in la.iter().zip(&lb) {
        assert_eq!(ka, kb);
        assert_eq!((sa.xi_s, sa.xi_r, sa.jkr_cache.to_bits()), (sb.xi_s, sb.xi_r, sb.jkr_cache.to_bits()));
    }
    assert_eq!(a.fractal_rows.len(), a.grow_rows.len());
    assert!(a.fractal_rows.iter().zip(&b.fractal_rows).all(|(x, y)| x.to_array().map(f64::to_bits) == y.to_array().map(f64::to_bits)) && a.fractal_rows.len() == b.fractal_rows.len());
    assert_eq!(a.grow_rows.len(), b.grow_rows.len());
    for (ra, rb) in a.grow_rows.iter().zip(&b.grow_rows) {
        assert_eq!(ra.to_array()[..16], rb.to_array()[..16]);
    }
}

#[test]
fn bad_configs_are_refused_with_the_field_named() {
    let dir = tmp("bad");
    for (text, field) in [
        (r#"{"grid": 33}"#, "grid"),
        (r#"{"nu": -1}"#, "nu"),
        (r#"{"viscosity": 0.01}"#, "unknown field `viscosity`"),
        (r#"{"export": [{"name": "a/b", "size": 3}]}"#, "export[0].name"),
        (r#"{"export": [{"name": "a", "size": 3, "rank": 1}]}"#, "export[0]: expected either"),
        (r#"{"export": [{"name": "a", "rank": 1, "rg_over_d": 2.0}]}"#, "export[0].rg_over_d: needs \"size\""),
        (r#"{"export": [{"name": "a", "size": 3, "rg_over_d": -2.0}]}"#, "export[0].rg_over_d: expected a positive number"),
        (r#"{"dealias": "none"}"#, "unknown variant `none`, expected `two_thirds` or `phase_shift`"),
        (r#"{"theta_crit": -0.01}"#, "theta_crit: must be >= 0, found -0.01"),
        (r#"{"young": 0}"#, "young: must be > 0, found 0"),
    ] {
        let p = dir.join("c.json");
        std::fs::write(&p, text).unwrap();
        let o = Command::new(bin()).args(["spinup", "--config"]).arg(&p).arg("--out").arg(dir.join("o")).output().unwrap();
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(2), "{text}: {err}");
        assert!(err.contains(field) && err.contains("c.json"), "{text}: {err}");
        assert!(!dir.join("o").exists(), "nothing written for a bad config");
    }
    let o = Command::new(bin()).args(["grow", "--out"]).arg(dir.join("none")).output().unwrap();
    assert_eq!(o.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&o.stderr).contains("no spun-up field"));
}

/// Issue #20 item 5: a whole stage-1 run (spin-up, growth, export) writes
/// the same files on one and two threads; 9000 particles exceed the DEM's
/// serial threshold, so its parallel path runs too. grow.json names its
/// output folder, so it is compared with the folder names replaced.
#[test]
fn a_whole_run_writes_the_same_files_on_one_and_two_threads() {
    let dirs: Vec<PathBuf> = [1, 2]
        .iter()
        .map(|t| {
            let d = tmp(&format!("threads{t}"));
            let o = Command::new(bin())
                .args(["run", "--grid", "32", "--particles", "9000", "--spinup-time", "0.5", "--grow-time", "0.3", "--out"])
                .arg(&d)
                .env("RAYON_NUM_THREADS", t.to_string())
                .output()
                .unwrap();
            assert!(o.status.success(), "{t} threads: {}", String::from_utf8_lossy(&o.stderr));
            d
        })
        .collect();
    assert_same_files(&dirs[0], &dirs[1], "between 1 and 2 threads");
}

/// The files under `d`, relative to it, sorted.
fn files_under(d: &Path) -> Vec<PathBuf> {
    let mut v: Vec<PathBuf> = Vec::new();
    let mut stack = vec![d.to_path_buf()];
    while let Some(p) = stack.pop() {
        for e in std::fs::read_dir(&p).unwrap() {
            let e = e.unwrap().path();
            if e.is_dir() {
                stack.push(e);
            } else {
                v.push(e.strip_prefix(d).unwrap().to_path_buf());
            }
        }
    }
    v.sort();
    v
}

/// Two stage-1 output folders hold the same files, byte for byte (grow.json
/// names its folder, so it is compared with the folder names replaced).
fn assert_same_files(a_dir: &Path, b_dir: &Path, what: &str) {
    let names = files_under(a_dir);
    assert_eq!(names, files_under(b_dir), "{what}");
    assert!(names.len() > 10 && names.iter().any(|n| n.ends_with("final_state.h5")), "{names:?}");
    for n in &names {
        let (a, b) = (std::fs::read(a_dir.join(n)).unwrap(), std::fs::read(b_dir.join(n)).unwrap());
        if n.ends_with("grow.json") {
            let (a, b) = (String::from_utf8(a).unwrap(), String::from_utf8(b).unwrap());
            assert_eq!(a.replace(a_dir.to_str().unwrap(), "OUT"), b.replace(b_dir.to_str().unwrap(), "OUT"), "{n:?} {what}");
        } else {
            assert!(a == b, "{n:?} differs {what}");
        }
    }
}

/// Issue #20 item 1 for stage 1: SIGTERM in the spin-up and again in the
/// growth stops each at a checkpoint (exit 75, the command that continues
/// named); `run --resume` after each gives the files of an uninterrupted run.
#[test]
fn signals_in_the_spin_up_and_the_growth_stop_at_checkpoints_and_the_resumed_run_writes_the_same_files() {
    let dir = tmp("signals");
    let c = TurbConfig { grow_time: 1.5, checkpoint_every: 10, ..tiny_config(1.0) };
    let cfg = write_config(&dir, &c);
    let run = |out: &Path, resume: bool| {
        let mut cmd = Command::new(bin());
        cmd.args(["run", "--config"]).arg(&cfg).arg("--out").arg(out);
        if resume {
            cmd.arg("--resume");
        }
        cmd
    };
    let a = dir.join("a");
    let o = run(&a, false).output().unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let b = dir.join("b");
    let ckpt = b.join("checkpoint.h5");
    let modified = || std::fs::metadata(&ckpt).and_then(|m| m.modified()).ok();
    for (phase, resume) in [("spin-up", false), ("growth", true)] {
        // The spin-up's first checkpoint; in the growth, the first after the spun-up field.
        let field = || std::fs::metadata(b.join("turbulence.h5")).and_then(|m| m.modified()).ok();
        let ready = || match (modified(), phase) {
            (Some(_), "spin-up") => true,
            (Some(m), _) => field().is_some_and(|f| m > f),
            (None, _) => false,
        };
        let child = run(&b, resume).stderr(std::process::Stdio::piped()).spawn().unwrap();
        let t0 = std::time::Instant::now();
        while !ready() {
            assert!(t0.elapsed().as_secs() < 120, "{phase}: no checkpoint appeared");
            std::thread::sleep(std::time::Duration::from_millis(2));
        }
        // SAFETY: kill(2) on our own child's pid.
        assert_eq!(unsafe { libc::kill(child.id() as i32, libc::SIGTERM) }, 0);
        let o = child.wait_with_output().unwrap();
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(75), "{phase}: {err}");
        assert!(err.contains("stopped by SIGTERM at t = ") && err.contains("continue with:") && err.contains("--resume"), "{phase}: {err}");
        assert_eq!(b.join("turbulence.h5").exists(), phase == "growth", "{phase}: the signal arrived in the other phase");
        assert!(!b.join("grow.json").exists(), "{phase}: the growth finished before the signal");
    }
    let o = run(&b, true).output().unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert_same_files(&a, &b, "after two interruptions");
}
