//! Coupled runs on reduced grids.
use data_schema::{InitialState, Material, Provenance, RunFile};
use shear_collide::flow::FlowParams;
use shear_collide::run::{ballistic_pass, cross_pairs, default_x0, orientation_rotations, Kind, RunConfig, Simulation};
use std::path::PathBuf;

fn tmp(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("agglo-runs-{}-{name}", std::process::id()));
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// A loose random-attachment cluster of `n` particles written as an agglomerate file.
fn small_agglomerate(dir: &PathBuf, n: usize) -> PathBuf {
    agglomerate_file(dir, n, "small.h5", Material::default())
}

/// The same, of material `m`, as `dir/name`.
fn agglomerate_file(dir: &PathBuf, n: usize, name: &str, m: Material) -> PathBuf {
    let path = dir.join(name);
    let prov = Provenance { tool: "test".into(), version: "0".into(), config: "{}".into(), sim_time: 0.0 };
    let c = dem::cluster::random_attachment(n, &m, 5);
    let edges = contacts(&c.pos, m.radius());
    let mut sys = dem::DemSystem::new(c, dem::ContactModel::new(m), dem::Domain::open(), 0.004);
    sys.pairs.rebuild(&sys.particles, &sys.domain, &sys.model);
    let hist: Vec<([u32; 2], dem::history::PairState)> = edges.iter().map(|&e| (e, dem::history::PairState { alive: true, ..Default::default() })).collect();
    sys.pairs.import_history(&hist).unwrap();
    dem::io::system_to_file(&sys, prov).write(&path).unwrap();
    path
}

fn contacts(p: &[dem::Vec3], r: f64) -> Vec<[u32; 2]> {
    let mut out = Vec::new();
    for i in 0..p.len() {
        for j in i + 1..p.len() {
            if (p[i] - p[j]).norm() < 2.0 * r {
                out.push([i as u32, j as u32]);
            }
        }
    }
    out
}

fn config(kind: Kind, agg: PathBuf, out: PathBuf, t_end: f64) -> RunConfig {
    RunConfig {
        case: "test".into(),
        kind,
        agglomerate: agg,
        agglomerate_b: None,
        orientation: None,
        ad: 500.0,
        da_over_rg0: 0.3,
        x0: None,
        x0_offset: None,
        grid: 32,
        flow: FlowParams::study(),
        t_end,
        diag_every: 0.25,
        snapshot_every: 1.0,
        field_times: vec![],
        out,
        young: None,
        theta_crit: None,
        friction: None,
        sliding_stiffness: Default::default(),
        sampling: Default::default(),
        blob_radius: None,
        forces: Default::default(),
        // The old default, which these tests were written for; the
        // initial-state tests below cover the others.
        initial_state: InitialState::RelaxedAtCase,
        rg0_over_d: None,
    }
}

#[test]
fn a_32_cubed_pair_run_reaches_contact() {
    let dir = tmp("pair");
    let agg = small_agglomerate(&dir, 40);
    let mut sim = Simulation::new(config(Kind::Pair, agg, dir.clone(), 10.0)).unwrap();
    assert_eq!(cross_pairs(&sim.dem).0, 0, "apart at t = 0");
    let mut t_contact = None;
    while sim.flow.time < 10.0 {
        sim.step().unwrap();
        if cross_pairs(&sim.dem).0 > 0 {
            t_contact = Some(sim.flow.time);
            break;
        }
    }
    let t = t_contact.expect("the copies touched before t = 10");
    println!("first cross-origin contact at t = {t:.3} (X0 = {:.3})", sim.x0);
    // The default X0 aims at ballistic first contact at t = 5 (here at the
    // run's own offset 0.3); this loose 40-particle tree, aligned with its
    // principal axes and with every secondary force on, touched at
    // t = 5.94 (measured; before the alignment, at t = 2.49). Not at t = 0,
    // and not never.
    assert!(t > 1.0 && t < 10.0, "first contact at t = {t}");
}

/// A particle thrown at a wall bounces off it (elastic, damped contact)
/// and the run goes on.
#[test]
fn a_particle_reaching_a_wall_bounces_and_the_run_goes_on() {
    let dir = tmp("wall");
    let agg = small_agglomerate(&dir, 20);
    let mut sim = Simulation::new(config(Kind::Single, agg, dir.clone(), 1.0)).unwrap();
    let r = sim.dem.particles.radius[0];
    sim.dem.particles.pos[0] = dem::Vec3::new(0.0, 2.0 - r - 0.002, 0.0);
    sim.dem.particles.vel[0] = dem::Vec3::new(0.0, 1.0, 0.0);
    // Taken out of the agglomerate by hand: its bonds are gone too (a live
    // contact whose particles are suddenly far apart is a state the contact
    // history refuses).
    let pairs = &mut sim.dem.pairs;
    for (k, pr) in pairs.pairs.iter().enumerate() {
        if pr.contains(&0) {
            pairs.state[k] = dem::history::PairState::default();
        }
    }
    sim.dem.forces_current = false;
    let mut deepest = f64::MIN;
    for _ in 0..40 {
        sim.step().expect("a wall contact does not stop the run");
        deepest = deepest.max(sim.dem.particles.pos[0].y + r - 2.0);
    }
    assert!(deepest > 0.0, "the particle reached the wall");
    assert!(deepest < 0.1 * r, "and did not go through it (overlap {deepest:.2e})");
    assert!(sim.dem.particles.pos[0].y + r < 2.0 && sim.dem.particles.vel[0].y <= 0.0, "it came off the wall");
}

#[test]
fn a_single_run_writes_a_readable_run_file() {
    let dir = tmp("single");
    let agg = small_agglomerate(&dir, 30);
    let mut cfg = config(Kind::Single, agg, dir.clone(), 0.5);
    cfg.field_times = vec![0.5];
    let mut sim = Simulation::new(cfg).unwrap();
    sim.run(0, |_| {}).unwrap();
    let path = sim.write_run_file().unwrap();
    let r = RunFile::read(&path).unwrap();
    assert!(r.finished);
    assert_eq!(r.info.kind, Kind::Single);
    // Ad = γ/(μ S Rg0).
    let mu = 0.0003;
    assert!((r.info.gamma / (mu * 0.5 * sim.rg0) - 500.0).abs() < 1e-9);
    assert_eq!(r.global.len(), 3, "diagnostics at t = 0, 0.25, 0.5");
    assert!(r.agglomerates.iter().all(|a| a.n == 30.0), "still one agglomerate of 30");
    // The snapshot at t = 0 and, although 0.5 is not a multiple of the
    // snapshot interval, the final state (classification reads it).
    assert_eq!(r.snapshots.len(), 2);
    assert!((r.snapshots[1].time - 0.5).abs() < 1e-12);
    assert_eq!(r.snapshots[1].slip.len(), 30);
    assert_eq!(r.info.particle_radius, Some(0.02));
    let relax: dem::relax::RelaxReport = serde_json::from_str(r.info.relaxation.as_deref().expect("the relaxation is recorded")).unwrap();
    assert!(relax.converged && relax.steps > 0, "{relax:?}");
    assert_eq!(r.field_files, vec!["fields_t0000.500.xmf".to_string()]);
    assert!(dir.join("fields_t0000.500.h5").exists());
    // ε = 1 − c at the particles, recorded with every diagnostics row: at
    // t = 0 the value `void-fraction` gives for the agglomerate as in its
    // file (so here unrelaxed), and it is below 1 (the particles' own
    // volume) and above the floor.
    let at_start = shear_collide::run::void_fraction_of(&dir.join("small.h5"), 32, &[1.5]).unwrap()[0].1;
    let mut unrelaxed = Simulation::new(RunConfig { initial_state: InitialState::AsGrown, t_end: 0.005, ..config(Kind::Single, dir.join("small.h5"), dir.join("unrelaxed"), 0.005) }).unwrap();
    unrelaxed.run(0, |_| {}).unwrap();
    let g0 = &unrelaxed.record.global[0];
    assert!((g0.eps_min - at_start.min).abs() < 1e-12 && (g0.eps_mean - at_start.mean).abs() < 1e-12, "{g0:?} vs {at_start:?}");
    for g in &r.global {
        assert!(g.eps_min > 0.05 && g.eps_min <= g.eps_mean && g.eps_mean < 1.0, "{g:?}");
    }
    // The default blob radius: 6 Δx of 128³, 1.5 Δx at 32³.
    assert_eq!(data_schema::RunConfigRecord::parse(&path, &r.info.config).unwrap().blob_radius, 1.5);
    // The agglomerate starts in rigid rotation at −S/2 and keeps rotating with the flow.
    let s = &r.snapshots[0];
    assert_eq!(s.position.len(), 30);
}

#[test]
fn resume_after_an_interruption_is_bitwise_identical() {
    let dir_a = tmp("resume-a");
    let dir_b = tmp("resume-b");
    let agg = small_agglomerate(&dir_a, 30);
    let mut cfg = config(Kind::Pair, agg.clone(), dir_a.clone(), 0.3);
    cfg.da_over_rg0 = 0.3;
    cfg.x0 = Some(0.16); // close, so contacts form and break during the test
    cfg.diag_every = 0.05;
    // Uninterrupted.
    let mut a = Simulation::new(cfg.clone()).unwrap();
    a.run(0, |_| {}).unwrap();
    // Interrupted after 25 steps (a checkpoint every 25), then resumed in a new process state.
    let mut cfg_b = cfg.clone();
    cfg_b.out = dir_b.clone();
    let mut b = Simulation::new(cfg_b.clone()).unwrap();
    b.callbacks().unwrap();
    for _ in 0..25 {
        b.step().unwrap();
        b.callbacks().unwrap();
    }
    b.write_checkpoint().unwrap();
    drop(b);
    // The same checkpoint as written by a build that recorded neither θ_crit
    // nor μ_f nor the sliding stiffness nor the fluid sampling (a copy
    // whose run file's record lacks them): it rolled and slid at the
    // file's, with 8G*a, and sampled with the blob, so it resumes without
    // an override and not with one.
    let dir_c = tmp("resume-c");
    for f in ["run.h5", "checkpoint.h5"] {
        std::fs::copy(dir_b.join(f), dir_c.join(f)).unwrap();
    }
    let run_c = dir_c.join("run.h5");
    let mut old = data_schema::RunFile::read(&run_c).unwrap();
    let mut rec = data_schema::RunConfigRecord::parse(&run_c, &old.info.config).unwrap();
    assert_eq!(rec.theta_crit, Some(Material::default().theta_crit), "the file's θ_crit is recorded");
    assert_eq!(rec.friction, Some(Material::default().friction), "the file's μ_f is recorded");
    rec.theta_crit = None;
    rec.friction = None;
    old.info.config = rec.to_json().replace(",\"theta_crit\":null", "").replace(",\"friction\":null", "").replace(",\"sliding_stiffness\":\"8G*a\"", "").replace(",\"sampling\":\"blob\"", "");
    assert!(!old.info.config.contains("theta_crit") && !old.info.config.contains("friction") && !old.info.config.contains("sliding") && !old.info.config.contains("sampling"), "{}", old.info.config);
    old.write(&run_c).unwrap();
    let cfg_c = RunConfig { out: dir_c.clone(), ..cfg_b.clone() };
    assert!(Simulation::resume(RunConfig { theta_crit: Some(0.02), ..cfg_c.clone() }).is_err(), "another θ_crit refuses");
    assert!(Simulation::resume(RunConfig { friction: Some(0.1), ..cfg_c.clone() }).is_err(), "another μ_f refuses");
    assert!(Simulation::resume(RunConfig { sliding_stiffness: data_schema::SlidingStiffness::ShearModulus, ..cfg_c.clone() }).is_err(), "another sliding stiffness refuses");
    assert!(Simulation::resume(RunConfig { sampling: data_schema::FluidSampling::Centroid, ..cfg_c.clone() }).is_err(), "another fluid sampling refuses");
    let mut c = Simulation::resume(cfg_c).unwrap();
    c.run(0, |_| {}).unwrap();
    let mut b = Simulation::resume(cfg_b).unwrap();
    b.run(0, |_| {}).unwrap();
    for r in [&b, &c] {
        assert_eq!(a.flow.step, r.flow.step);
        for k in 0..3 {
            assert!(a.flow.u[k].iter().zip(&r.flow.u[k]).all(|(x, y)| x.to_bits() == y.to_bits()), "fluid component {k}");
        }
        assert!(a.flow.p.iter().zip(&r.flow.p).all(|(x, y)| x.to_bits() == y.to_bits()), "pressure");
        assert_eq!(a.dem.particles.pos, r.dem.particles.pos);
        assert_eq!(a.dem.particles.vel, r.dem.particles.vel);
        assert_eq!(a.dem.live_contacts(), r.dem.live_contacts());
        assert_eq!(a.record.global, r.record.global, "diagnostics continue seamlessly");
    }
    // A different configuration refuses to resume from this checkpoint.
    let mut other = config(Kind::Pair, agg, dir_b.clone(), 0.3);
    other.ad = 700.0;
    assert!(Simulation::resume(other).is_err());
}

#[test]
fn a_run_config_in_json_takes_the_studys_defaults_and_refuses_unknown_fields() {
    let c: RunConfig = serde_json::from_str(r#"{"kind": "pair", "agglomerate": "g1.h5", "ad": 333, "da_over_rg0": 0.52, "out": "o"}"#).unwrap();
    assert_eq!((c.grid, c.t_end, c.diag_every, c.snapshot_every), (128, 30.0, 0.1, 1.0));
    assert_eq!(c.flow, FlowParams::study());
    assert_eq!((c.kind, c.case.as_str(), c.x0, c.young), (Kind::Pair, "custom", None, None));
    let e = serde_json::from_str::<RunConfig>(r#"{"kind": "pair", "agglomerate": "g1.h5", "ad": 333, "out": "o", "gird": 64}"#).unwrap_err();
    assert!(e.to_string().contains("unknown field `gird`"), "{e}");
    let e = serde_json::from_str::<RunConfig>(r#"{"kind": "triple", "agglomerate": "g1.h5", "ad": 333, "out": "o"}"#).unwrap_err();
    assert!(e.to_string().contains("unknown variant `triple`"), "{e}");
}

/// docs/methods.md §4: the pair set-up aligns the agglomerate's principal axes
/// before the ±45° turns, so an agglomerate file in another frame gives the
/// same initial particles, springs included.
#[test]
fn the_pair_set_up_does_not_depend_on_the_files_frame() {
    let dir = tmp("frame");
    let path = small_agglomerate(&dir, 30);
    let mut file = data_schema::AgglomerateFile::read(&path).unwrap();
    // Springs that are not zero, so that turning them shows.
    for (k, c) in file.contacts.iter_mut().enumerate() {
        let k = k as f64;
        c.tangential = [1e-4 * (0.3 * k).sin(), 2e-4 * (0.7 * k).cos(), 5e-5];
        c.rolling = [3e-5, -1e-4 * (1.1 * k).sin(), 1e-4 * (0.2 * k).cos()];
    }
    file.write(&path).unwrap();
    let rot = nalgebra::Rotation3::from_euler_angles(0.9, -0.4, 2.0);
    let shift = dem::Vec3::new(0.3, -0.1, 0.2);
    let turned_path = dir.join("turned.h5");
    let mut turned = file.clone();
    let turn = |a: [f64; 3]| -> [f64; 3] { (rot * dem::Vec3::from(a)).into() };
    for x in turned.position.iter_mut() {
        *x = (rot * dem::Vec3::from(*x) + shift).into();
    }
    for c in turned.contacts.iter_mut() {
        (c.tangential, c.rolling) = (turn(c.tangential), turn(c.rolling));
    }
    turned.write(&turned_path).unwrap();
    // The set-up itself, to round-off (without the relaxation, whose
    // minimiser amplifies round-off: see below).
    let unrelaxed = |p: &PathBuf, out: &str| Simulation::new(RunConfig { initial_state: InitialState::AsGrown, ..config(Kind::Pair, p.clone(), dir.join(out), 1.0) }).unwrap();
    let a = unrelaxed(&path, "a");
    let b = unrelaxed(&turned_path, "b");
    assert!((a.x0 - b.x0).abs() < 1e-12, "X0 {} vs {}", a.x0, b.x0);
    for (x, y) in a.dem.particles.pos.iter().zip(&b.dem.particles.pos) {
        assert!((x - y).norm() < 1e-12, "{x:?} vs {y:?}");
    }
    for (x, y) in a.dem.particles.vel.iter().zip(&b.dem.particles.vel) {
        assert!((x - y).norm() < 1e-12);
    }
    assert_eq!(a.dem.pairs.pairs, b.dem.pairs.pairs);
    let alive = a.dem.pairs.state.iter().filter(|s| s.alive).count();
    assert_eq!(alive, 2 * file.contacts.len());
    for (s, t) in a.dem.pairs.state.iter().zip(&b.dem.pairs.state) {
        assert_eq!(s.alive, t.alive);
        assert!((s.xi_s - t.xi_s).norm() < 1e-15 && (s.xi_r - t.xi_r).norm() < 1e-15, "{:?} vs {:?}", s, t);
    }
    // (Had the springs not turned with the positions, the two set-ups would
    // differ by `rot` in them.)
    // Relaxed in the principal-axes frame: the same agglomerate up to what
    // the minimiser makes of round-off differences in its input (its
    // velocity resets branch on the sign of F·v), far below the
    // relaxation's own displacement.
    let a = Simulation::new(config(Kind::Pair, path, dir.join("ra"), 1.0)).unwrap();
    let b = Simulation::new(config(Kind::Pair, turned_path, dir.join("rb"), 1.0)).unwrap();
    let moved = a.relaxation().unwrap().max_displacement;
    let diff = a.dem.particles.pos.iter().zip(&b.dem.particles.pos).map(|(x, y)| (x - y).norm()).fold(0.0, f64::max);
    println!("relaxed set-ups differ by {diff:.2e} (relaxation moved {moved:.2e})");
    assert!(diff < 1e-3 * moved, "relaxed set-ups differ by {diff}, relaxation moved {moved}");
}

/// docs/methods.md §4: the default X0 is computed at the agglomerate's middle
/// offset (`x0_offset`); a larger reference offset gives a larger X0, an
/// explicit X0 wins, and the copies never touch at t = 0, even at an offset
/// above the reference one.
#[test]
fn the_default_x0_is_one_value_per_agglomerate() {
    let dir = tmp("x0");
    let agg = small_agglomerate(&dir, 30);
    let x0 = |da: f64, x0_offset: Option<f64>, x0: Option<f64>| {
        let cfg = RunConfig { da_over_rg0: da, x0_offset, x0, ..config(Kind::Pair, agg.clone(), dir.clone(), 1.0) };
        let sim = Simulation::new(cfg).unwrap();
        assert_eq!(cross_pairs(&sim.dem).0, 0, "no contact at t = 0 (D_a/Rg0 = {da})");
        sim.x0
    };
    let (low, mid, high) = (x0(0.5, Some(0.5), None), x0(0.5, Some(0.8), None), x0(0.5, Some(1.1), None));
    println!("X0 at reference offsets 0.5, 0.8, 1.1: {low:.4} {mid:.4} {high:.4}");
    assert!(low < mid && mid < high);
    // One value for every offset of the agglomerate's cases ...
    assert_eq!(x0(0.3, Some(0.8), None), mid);
    // ... unless a higher offset would start in contact: then one diameter apart.
    let far = x0(2.0, Some(0.8), None);
    assert!(far >= mid);
    // Without a reference offset, the run's own.
    assert_eq!(x0(0.8, None, None), mid);
    assert_eq!(x0(0.5, Some(0.8), Some(0.9)), 0.9);
}

/// The copies' ballistic first pass against closed forms: copies of one
/// sphere (radius r) at ±D_a in y, moving at ±S D_a from ∓X0, are
/// `√((2h)² + (2 D_a)²)` apart at half-separation `h = X0 − S D_a t`. With
/// `D_a < r` they touch at `h = √(r² − D_a²)`; with `D_a > r` they pass
/// with the smallest surface gap `2 D_a − 2 r` at `h = 0`. The samples are
/// `0.1 r / (S D_a)` apart, so the contact is found within one sample after
/// the exact time. And for a chain placed at the default X0 (built so that
/// it first touches at t = 5 in the same motion, turning included) the
/// first contact comes by t = 5.
#[test]
fn the_ballistic_pass_touches_or_misses_as_the_closed_form_says() {
    let (r, s, x0): (f64, f64, f64) = (0.02, 0.5, 0.5);
    let da: f64 = 0.015;
    let one = [dem::Vec3::zeros()];
    let dt = 0.1 * r / (s * da);
    let exact = (x0 - (r * r - da * da).sqrt()) / (s * da);
    let b = ballistic_pass(&one, &one, r, da, x0, s);
    let t = b.contact_time.expect("D_a < r: they touch");
    assert!(t >= exact && t <= exact + dt, "contact at {t}, exact {exact}, sample spacing {dt}");
    assert!(b.min_gap <= 0.0 && b.min_gap_time == t);
    let da = 0.03;
    let dt = 0.1 * r / (s * da);
    let b = ballistic_pass(&one, &one, r, da, x0, s);
    assert_eq!(b.contact_time, None, "D_a > r: they pass");
    // At the nearest sample |h| ≤ S D_a dt / 2 = 0.05 r, so the gap is
    // within (2h)²/(4 D_a) = (0.1 r)² / (4 D_a) of the exact one.
    let tol = (0.1 * r) * (0.1 * r) / (4.0 * da);
    assert!((b.min_gap - (2.0 * da - 2.0 * r)).abs() <= tol, "gap {} against {}", b.min_gap, 2.0 * da - 2.0 * r);
    assert!((b.min_gap_time - x0 / (s * da)).abs() <= dt, "closest at {} against {}", b.min_gap_time, x0 / (s * da));
    assert!(b.describe(2.0 * r).contains("without touching (closest surface gap 0.50 d"), "{}", b.describe(2.0 * r));
    // A chain of five along x (turned ±45° and turning at −S/2 with the
    // shear), at the default X0 of its offset.
    let chain: Vec<dem::Vec3> = (-2..=2).map(|k| dem::Vec3::new(2.0 * r * k as f64, 0.0, 0.0)).collect();
    let da = 0.06;
    let x0 = default_x0(&chain, &chain, r, da, s);
    let b = ballistic_pass(&chain, &chain, r, da, x0, s);
    let t = b.contact_time.expect("placed to touch");
    assert!(t > 0.0 && t <= 5.0 + 0.1 * r / (s * da), "first contact at {t}");
}

/// docs/methods.md §1.4: the fluid acceleration stage 2 gives the particles,
/// against a closed form. `u = S y + A sin(κ (y + 2)) e^{−ν κ² t}`, κ = π/2,
/// is an exact solution between the moving walls (no convective term, the
/// wave vanishes at y = ±2), with `Du/Dt = −ν κ² A sin(κ (y + 2)) e^{−ν κ² t}`.
/// At the second step the backward difference `(u¹ − u⁰)/Δt` plus the
/// convective term must give it, on the x slabs the particles reach (where
/// it is formed) but away from the (small) agglomerate, to the solver's
/// accuracy. Without the explicit filter that holds up to the
/// walls; with it (q = 0.05, linearly extrapolated ghosts) the five nodes
/// off each wall that the filter's ghosts reach change by more than the
/// wave's decay (measured: up to 5 % of Du/Dt there), and Du/Dt shows it.
/// With the secondary forces off nothing is formed.
#[test]
fn fluid_acceleration_of_a_decaying_wave_between_the_walls() {
    let dir = tmp("accel");
    let agg = small_agglomerate(&dir, 10);
    let (a, kappa) = (0.05, std::f64::consts::FRAC_PI_2);
    // Largest error (inside, and within the filter's reach of five nodes from a wall) and max |Du/Dt|.
    let run = |filter_q: f64, out: &str| {
        let mut cfg = config(Kind::Single, agg.clone(), dir.join(out), 1.0);
        cfg.flow.nu = 0.01;
        cfg.flow.filter_q = filter_q;
        let mut sim = Simulation::new(cfg.clone()).unwrap();
        let g = sim.flow.g;
        let s_rate = cfg.flow.shear_rate();
        let nu = cfg.flow.nu;
        let wave = |y: f64, t: f64| a * (kappa * (y + 2.0)).sin() * (-nu * kappa * kappa * t).exp();
        for ix in 0..g.nx {
            for iy in 0..g.ny {
                for iz in 0..g.nz {
                    sim.flow.u[0][(ix * g.ny + iy) * g.nz + iz] = s_rate * g.y(iy) + wave(g.y(iy), 0.0);
                }
            }
        }
        sim.step().unwrap();
        sim.step().unwrap();
        let acc = sim.acceleration().expect("on by default");
        let slabs = sim.acceleration_slabs().to_vec();
        assert!(slabs.iter().any(|&b| b) && !slabs.iter().all(|&b| b), "formed where the particles reach, not everywhere");
        // The backward difference approximates ∂u/∂t at t = Δt/2.
        let (mut inner, mut wall, mut scale) = (0.0f64, 0.0f64, 0.0f64);
        for ix in 0..g.nx {
            for iy in 0..g.ny {
                for iz in 0..g.nz {
                    if !slabs[ix] || (g.x(ix).abs() < 1.0 && g.z(iz).abs() < 1.0) {
                        continue; // not formed there, or near the agglomerate, whose reaction adds to the flow
                    }
                    let k = (ix * g.ny + iy) * g.nz + iz;
                    let want = -nu * kappa * kappa * wave(g.y(iy), 0.5 * cfg.flow.dt);
                    scale = scale.max(want.abs());
                    let e = (acc[0][k] - want).abs().max(acc[1][k].abs()).max(acc[2][k].abs());
                    if iy < 5 || iy + 5 >= g.ny {
                        wall = wall.max(e);
                    } else {
                        inner = inner.max(e);
                    }
                }
            }
        }
        (inner, wall, scale)
    };
    let (inner, wall, scale) = run(0.0, "a");
    println!("Du/Dt of the decaying wave at 32³, no filter: max error {inner:.3e} inside, {wall:.3e} within 5 nodes of the walls, of max |Du/Dt| {scale:.3e}");
    assert!(inner < 0.01 * scale && wall < 0.01 * scale, "{inner} {wall} against {scale}");
    let (inner, wall, scale) = run(shear_collide::flow::FlowParams::study().filter_q, "b");
    println!("with the study's filter: max error {inner:.3e} inside, {wall:.3e} within 5 nodes of the walls");
    assert!(inner < 0.01 * scale, "{inner} against {scale}");
    let off = Simulation::new(RunConfig { forces: data_schema::SecondaryForces::NONE, ..config(Kind::Single, agg.clone(), dir.join("c"), 1.0) }).unwrap();
    assert!(off.acceleration().is_none());
}

#[test]
fn the_agglomerate_is_relaxed_at_the_cases_material_and_the_run_file_says_so() {
    // The file's agglomerate sits at the default γ's equilibrium; the case's
    // Ad gives another γ, so relaxation moves it (docs/methods.md §4).
    let dir = tmp("relax");
    let agg = small_agglomerate(&dir, 40);
    let sim = Simulation::new(config(Kind::Single, agg.clone(), dir.join("on"), 1.0)).unwrap();
    let r = sim.relaxation().expect("relaxed by default");
    assert!(r.converged, "{r:?}");
    assert!(r.steps > 0 && r.max_displacement > 0.0, "{r:?}");
    assert!(sim.gamma != Material::default().surface_energy);
    assert!(((r.rg_after - r.rg_before) / r.rg_before).abs() < 0.01, "a small change in Rg: {r:?}");
    assert_eq!(r.coordination_before, r.coordination_after, "a tree keeps its contacts: {r:?}");
    // Every contact at the case's JKR equilibrium distance: the agglomerate is a tree, so
    // relaxed means each contact relaxed alone.
    let d_eq = dem::cluster::contact_distance(&sim.dem.model.material);
    let p = &sim.dem.particles;
    for ([i, j], _) in sim.dem.live_contacts() {
        let d = (p.pos[i as usize] - p.pos[j as usize]).norm();
        assert!(((d - d_eq) / d_eq).abs() < 1e-4, "contact ({i}, {j}) at {d}, equilibrium {d_eq}");
    }
    let cfg = serde_json::from_str::<serde_json::Value>(&sim.record.info.config).unwrap();
    assert_eq!(cfg["relaxed"], true);
    // Switched off: the file's positions, recorded as such.
    let off = Simulation::new(RunConfig { initial_state: InitialState::AsGrown, ..config(Kind::Single, agg, dir.join("off"), 1.0) }).unwrap();
    assert!(off.relaxation().is_none() && off.record.info.relaxation.is_none());
    assert_eq!(serde_json::from_str::<serde_json::Value>(&off.record.info.config).unwrap()["relaxed"], false);
    assert_eq!(serde_json::from_str::<serde_json::Value>(&off.record.info.config).unwrap()["initial_state"], "as_grown");
}

/// Issue #20 item 5: a whole run gives the same files on one and two
/// threads — the fluid solver's slabs, the exchange's particle chunks and
/// (with its serial threshold lowered to 0) the DEM's parallel path.
#[test]
fn a_whole_pair_run_gives_the_same_files_on_one_and_two_threads() {
    let dir = tmp("threads");
    let agg = small_agglomerate(&dir, 40);
    let files: Vec<Vec<Vec<u8>>> = [1, 2]
        .iter()
        .map(|&t| {
            let pool = rayon::ThreadPoolBuilder::new().num_threads(t).build().unwrap();
            let out = dir.join(format!("t{t}"));
            std::fs::create_dir_all(&out).unwrap();
            pool.install(|| {
                let mut cfg = config(Kind::Pair, agg.clone(), out.clone(), 0.5);
                cfg.grid = 24;
                cfg.field_times = vec![0.5];
                let mut sim = Simulation::new(cfg).unwrap();
                sim.dem.par_min_work = 0;
                sim.run(50, |_| {}).unwrap();
                sim.write_run_file().unwrap();
            });
            ["run.h5", "checkpoint.h5", "fields_t0000.500.h5", "fields_t0000.500.xmf"].iter().map(|f| std::fs::read(out.join(f)).unwrap()).collect()
        })
        .collect();
    for (k, name) in ["run.h5", "checkpoint.h5", "fields_t0000.500.h5", "fields_t0000.500.xmf"].iter().enumerate() {
        assert!(files[0][k] == files[1][k], "{name} differs between 1 and 2 threads");
    }
}

/// Points on a sphere of radius `rc` about the origin (a Fibonacci
/// lattice), `spacing` apart on average: a hollow ball of particles whose
/// envelope, with particles of radius r, is the sphere of radius rc + r.
fn shell(rc: f64, spacing: f64) -> Vec<dem::Vec3> {
    let n = (4.0 * std::f64::consts::PI * rc * rc / (spacing * spacing)).ceil() as usize;
    let golden = std::f64::consts::PI * (3.0 - 5f64.sqrt());
    (0..n)
        .map(|k| {
            let z = 1.0 - 2.0 * (k as f64 + 0.5) / n as f64;
            let (s, phi) = ((1.0 - z * z).sqrt(), golden * k as f64);
            dem::Vec3::new(s * phi.cos(), s * phi.sin(), z) * rc
        })
        .collect()
}

/// An unequal pair (docs/methods.md §4, "Orientations and unequal pairs"):
/// two balls of radii R_a ≠ R_b at ±D_a in y, carried at ±S D_a from ∓X0,
/// have centres √((2h)² + (2D_a)²) apart at half-separation h = X0 − S D_a t
/// and touch at 2h = √((R_a + R_b)² − (2D_a)²). Built of particles on
/// spheres of radii R − r, their envelopes lie inside the balls and reach
/// them at the particles, so the ballistic pass touches no earlier than the
/// closed form and no later than for balls smaller by the depth of the
/// envelope's dimples (below r/4 each at this spacing), plus one sample.
/// The turning at −S/2 does not matter for balls. Swapping the two gives
/// the same contact.
#[test]
fn an_unequal_pair_first_touches_where_the_closed_form_for_two_spheres_says() {
    let (r, s, x0): (f64, f64, f64) = (0.02, 0.5, 0.6);
    let (ra, rb) = (0.1, 0.18);
    let (a, b) = (shell(ra - r, 1.2 * r), shell(rb - r, 1.2 * r));
    for da in [0.0, 0.05, 0.1] {
        let t_of = |eps: f64| (x0 - 0.5 * ((ra + rb - eps).powi(2) - 4.0 * da * da).sqrt()) / (s * da.max(1e-300));
        let speed_dt = 0.1 * r / (s * da.max(1e-300));
        if da == 0.0 {
            // No shear velocity without an offset: they never move.
            assert_eq!(ballistic_pass(&a, &b, r, da, x0, s).contact_time, None);
            continue;
        }
        let t = ballistic_pass(&a, &b, r, da, x0, s).contact_time.expect("offset below (R_a + R_b)/2: they touch");
        let (early, late) = (t_of(0.0), t_of(0.5 * r) + speed_dt);
        println!("D_a = {da}: first contact at t = {t:.4}; closed form {early:.4}, latest allowed {late:.4}");
        assert!(t >= early && t <= late, "D_a = {da}: contact at {t}, closed form {early} (latest allowed {late})");
        assert_eq!(ballistic_pass(&b, &a, r, da, x0, s).contact_time, Some(t), "D_a = {da}: swapped");
    }
    // Above (R_a + R_b)/2 they pass.
    assert_eq!(ballistic_pass(&a, &b, r, 0.5 * (ra + rb) + r, x0, s).contact_time, None);
}

/// A pair of two different agglomerate files: the first is placed with
/// origin 0, the second with origin 1; D_a is relative to their mean Rg0;
/// the record names the second file; two files of different particles are
/// refused with the file named, and so is a second file for a single run.
#[test]
fn a_pair_of_two_different_agglomerates_is_set_up_from_both_files() {
    let dir = tmp("unequal");
    let (fa, fb) = (agglomerate_file(&dir, 20, "a.h5", Material::default()), agglomerate_file(&dir, 45, "b.h5", Material::default()));
    let rg = |p: &PathBuf| {
        let f = data_schema::AgglomerateFile::read(p).unwrap();
        dem::agglomerate::radius_of_gyration(&dem::io::particles_from_file(&f).0.pos)
    };
    let cfg = RunConfig { agglomerate_b: Some(fb.clone()), ..config(Kind::Pair, fa.clone(), dir.join("run"), 1.0) };
    let sim = Simulation::new(cfg.clone()).unwrap();
    let o = &sim.dem.particles.origin;
    assert_eq!((o.iter().filter(|&&k| k == 0).count(), o.iter().filter(|&&k| k == 1).count()), (20, 45));
    let mean = 0.5 * (rg(&fa) + rg(&fb));
    assert!((sim.rg0 - mean).abs() <= 1e-12 * mean, "Rg0 {} against the mean {mean}", sim.rg0);
    assert_eq!(cross_pairs(&sim.dem).0, 0, "apart at t = 0");
    // The copies sit at ±D_a = ±(D_a/Rg0)·mean Rg0 in y.
    let centroid = |k: u32| {
        let pts: Vec<dem::Vec3> = sim.dem.particles.pos.iter().zip(o).filter(|(_, &q)| q == k).map(|(x, _)| *x).collect();
        dem::agglomerate::centroid(&pts)
    };
    assert!((centroid(0).y - 0.3 * mean).abs() < 1e-12 && (centroid(1).y + 0.3 * mean).abs() < 1e-12);
    let rec = data_schema::RunConfigRecord::parse(&dir, &sim.record.info.config).unwrap();
    assert_eq!(rec.agglomerate_b.as_deref(), Some(fb.display().to_string().as_str()));
    assert!(rec.agglomerate_b_digest.is_some());
    // Other particles, or a single run with a second file: refused.
    let fc = agglomerate_file(&dir, 20, "c.h5", Material { diameter: 2.0 * Material::default().diameter, ..Material::default() });
    let err = Simulation::new(RunConfig { agglomerate_b: Some(fc), ..cfg.clone() }).err().expect("other particles refused").to_string();
    assert!(err.contains("c.h5") && err.contains("same particles"), "{err}");
    let err = Simulation::new(RunConfig { kind: Kind::Single, ..cfg }).err().expect("single with a second file refused").to_string();
    assert!(err.contains("pair runs only"), "{err}");
}

/// Orientations: the same seed gives the same set-up bit for bit; another
/// seed another; a shared orientation turns both copies alike (the second
/// copy is the first turned by −90° about z, about its centroid) and an
/// independent one does not; a rotation leaves Rg as it was.
#[test]
fn orientation_seeds_reproduce_bitwise_and_turn_the_copies() {
    let dir = tmp("orient");
    let agg = small_agglomerate(&dir, 25);
    let run = |o: Option<data_schema::Orientation>, name: &str| Simulation::new(RunConfig { orientation: o, x0: Some(0.5), ..config(Kind::Pair, agg.clone(), dir.join(name), 1.0) }).unwrap();
    let seeded = |seed, independent| Some(data_schema::Orientation { seed, independent });
    let bits = |s: &Simulation| s.dem.particles.pos.iter().flat_map(|x| x.iter().map(|v| v.to_bits()).collect::<Vec<_>>()).collect::<Vec<_>>();
    let (a, b, c) = (run(seeded(11, false), "a"), run(seeded(11, false), "b"), run(seeded(12, false), "c"));
    assert_eq!(bits(&a), bits(&b), "same seed, same set-up");
    assert_ne!(bits(&a), bits(&c), "another seed, another set-up");
    let plain = run(None, "plain");
    assert_ne!(bits(&a), bits(&plain));
    let copies = |s: &Simulation| {
        let n = s.dem.len() / 2;
        let p = &s.dem.particles.pos;
        let (c0, c1) = (dem::agglomerate::centroid(&p[..n]), dem::agglomerate::centroid(&p[n..]));
        (p[..n].iter().map(|x| x - c0).collect::<Vec<_>>(), p[n..].iter().map(|x| x - c1).collect::<Vec<_>>())
    };
    let turn = |v: &dem::Vec3| dem::Vec3::new(v.y, -v.x, v.z); // −90° about z
    let same_shape = |s: &Simulation| {
        let (p, q) = copies(s);
        p.iter().zip(&q).map(|(x, y)| (turn(x) - y).norm()).fold(0.0, f64::max)
    };
    assert!(same_shape(&a) < 1e-12, "shared orientation: copies differ by {}", same_shape(&a));
    let ind = run(seeded(11, true), "ind");
    assert!(same_shape(&ind) > 1e-3, "independent orientations: the copies are turned differently");
    // The first copy of the independent case turns as the shared one's.
    assert_eq!(bits(&ind)[..3 * 25], bits(&a)[..3 * 25]);
    // Rotations leave the shape's Rg.
    let rg = |s: &Simulation| dem::agglomerate::radius_of_gyration(&s.dem.particles.pos[..25]);
    assert!((rg(&a) - rg(&plain)).abs() < 1e-12 * rg(&plain));
    // The rotations are the seed's first two draws.
    let (ra, rb) = orientation_rotations(seeded(11, true));
    assert!((ra.determinant() - 1.0).abs() < 1e-14 && (rb.determinant() - 1.0).abs() < 1e-14 && (ra - rb).norm() > 1e-3);
    let rec = data_schema::RunConfigRecord::parse(&dir, &ind.record.info.config).unwrap();
    assert_eq!(rec.orientation, seeded(11, true));
}
