//! `shear-collide`: stage 2 of agglo — one agglomerate (`single`) or two
//! colliding copies (`pair`) in the wall-bounded shear flow, four-way
//! coupled (docs/methods.md §3, §4).
//!
//! Exit status: 0 success, 1 failure during the run (blow-up, I/O),
//! 2 bad arguments or input files, 75 stopped by SIGTERM/SIGINT after
//! writing the checkpoint (rerun with `--resume`), 130/143 stopped at once
//! by a second signal ([`data_schema::stop`]).
use clap::{Args, Parser, Subcommand};
use indicatif::{ProgressBar, ProgressStyle};
use shear_collide::flow::FlowParams;
use shear_collide::run::{defaults, ensure_dir, Kind, RunConfig, RunError, Simulation};
use std::io::IsTerminal;
use std::path::PathBuf;
use std::process::ExitCode;
use std::time::Instant;

#[derive(Parser)]
#[command(name = "shear-collide", version, about = "Stage 2: agglomerates in a wall-bounded shear flow, four-way coupled CFD-DEM (single agglomerate or colliding pair)")]
struct Cli {
    #[command(subcommand)]
    cmd: Cmd,
}

#[derive(Subcommand)]
enum Cmd {
    /// A case of the study by its id (A.1–A.12 single, B.1–B.30 pair) from configs/cases.json.
    Case {
        /// Case id, e.g. A.4 or B.7.
        #[arg(long)]
        id: String,
        /// The study's case table.
        #[arg(long, default_value = "configs/cases.json")]
        cases: PathBuf,
        /// Folder holding the agglomerate files G1.h5, G2.h5, G3.h5.
        #[arg(long)]
        agglomerates: PathBuf,
        #[command(flatten)]
        common: Common,
    },
    /// One agglomerate centred in the shear flow.
    Single(Common),
    /// Two copies at (−X0, +D_a) and (+X0, −D_a), carried into each other by the shear.
    Pair {
        #[command(flatten)]
        common: Common,
        /// Vertical offset D_a/Rg0 of each copy from the centre plane.
        #[arg(long)]
        da_over_rg0: f64,
        /// Half-distance X0 of the copies along x (default: the copies at --x0-offset would first touch at t = 5 moving ballistically).
        #[arg(long)]
        x0: Option<f64>,
        /// D_a/Rg0 at which the default X0 is computed (default: --da-over-rg0; `case` uses the middle offset of the agglomerate's cases, docs/methods.md §4).
        #[arg(long)]
        x0_offset: Option<f64>,
    },
    /// The void fraction ε = 1 − c at the particles of an agglomerate centred in the grid, per blob radius: to choose --blob-radius (the default keeps ε > 0.9, docs/methods.md §3).
    VoidFraction {
        /// Agglomerate file.
        #[arg(long)]
        agglomerate: PathBuf,
        /// Grid nodes per direction.
        #[arg(long, default_value_t = defaults::grid())]
        grid: usize,
        /// Blob radii in units of Δx (comma-separated).
        #[arg(long, value_delimiter = ',', default_values_t = [1.0, 1.5, 2.0])]
        blob_radius: Vec<f64>,
    },
}

#[derive(Args)]
struct Common {
    /// Agglomerate file (from `turb-agglom synth` or stage 1); `case` takes it from --agglomerates.
    #[arg(long)]
    agglomerate: Option<PathBuf>,
    /// Adhesion number Ad = γ/(μ S Rg0); sets γ (`case` takes it from the table).
    #[arg(long)]
    ad: Option<f64>,
    /// Grid nodes per direction (even, ≥ 12; the study: 128).
    #[arg(long, default_value_t = defaults::grid())]
    grid: usize,
    /// End time (the study: 30).
    #[arg(long, default_value_t = defaults::t_end())]
    t_end: f64,
    /// Time step (the study: 0.005).
    #[arg(long, default_value_t = defaults::dt())]
    dt: f64,
    /// Kinematic viscosity (the study: 0.0003).
    #[arg(long, default_value_t = defaults::nu())]
    nu: f64,
    /// Young's modulus override (default: the agglomerate file's).
    #[arg(long)]
    young: Option<f64>,
    /// Critical rolling angle θ_crit in rad (docs/methods.md §1.3; default: the agglomerate file's, the material it was grown or built with).
    #[arg(long)]
    theta_crit: Option<f64>,
    /// Sliding friction coefficient μ_f (docs/methods.md §1.3; default: the agglomerate file's).
    #[arg(long)]
    friction: Option<f64>,
    /// Sliding spring stiffness: 8G*a (Marshall's effective shear modulus, the default) or 8Ga (the particles' own shear modulus, as the study prints it).
    #[arg(long, default_value = "8G*a", value_parser = parse_sliding_stiffness)]
    sliding_stiffness: data_schema::SlidingStiffness,
    /// How u, ω and Du/Dt are sampled at the particles (docs/methods.md §3): blob (the normalised blob weights, the default) or centroid (trilinear at the particle centre).
    #[arg(long, default_value = "blob", value_parser = parse_sampling)]
    sampling: data_schema::FluidSampling,
    /// Blob radius of the particle–fluid coupling, in units of Δx (docs/methods.md §3; default: 6 at 128³, the same length on other grids, so ε > 0.9 at the study's agglomerates).
    #[arg(long)]
    blob_radius: Option<f64>,
    /// Secondary fluid forces (docs/methods.md §1.4): all (the study), none, or a comma-separated list of added_mass, pressure_gradient, saffman, magnus.
    #[arg(long, default_value = "all", value_parser = data_schema::SecondaryForces::parse_list)]
    forces: data_schema::SecondaryForces,
    /// Initial contact state (docs/methods.md): relaxed_at_growth (relaxed at rest at the agglomerate file's own γ, then given the case's), relaxed_at_case, as_grown, or relaxed_at=GAMMA[:MAX_STEPS].
    #[arg(long, default_value = "relaxed_at_growth", value_parser = data_schema::InitialState::parse_arg)]
    initial_state: data_schema::InitialState,
    /// Rg0/d that sets γ = Ad μ S Rg0 (`case` takes the study's from the table; default: the agglomerate's own Rg0).
    #[arg(long)]
    rg0_over_d: Option<f64>,
    /// Time between diagnostics records.
    #[arg(long, default_value_t = defaults::diag_every())]
    diag_every: f64,
    /// Time between particle snapshots.
    #[arg(long, default_value_t = defaults::snapshot_every())]
    snapshot_every: f64,
    /// Times of field snapshots (comma-separated; default: the end time).
    #[arg(long, value_delimiter = ',')]
    field_times: Vec<f64>,
    /// Case name recorded in the run file.
    #[arg(long, default_value_t = defaults::case())]
    case: String,
    /// Output folder (run.h5, checkpoint.h5, fields_*.h5/.xmf).
    #[arg(long)]
    out: PathBuf,
    /// Steps between checkpoints (0: none).
    #[arg(long, default_value_t = defaults::checkpoint_every())]
    checkpoint_every: u64,
    /// Continue an interrupted run from the checkpoint in --out (bitwise as if uninterrupted).
    #[arg(long)]
    resume: bool,
    /// Overwrite existing results in --out.
    #[arg(long)]
    force: bool,
}

fn parse_sliding_stiffness(s: &str) -> Result<data_schema::SlidingStiffness, String> {
    serde_json::from_value(serde_json::Value::String(s.into())).map_err(|_| format!("expected 8G*a or 8Ga, found {s}"))
}

fn parse_sampling(s: &str) -> Result<data_schema::FluidSampling, String> {
    serde_json::from_value(serde_json::Value::String(s.into())).map_err(|_| format!("expected blob or centroid, found {s}"))
}

/// Run options that are not part of the physics configuration.
struct Control {
    checkpoint_every: u64,
    resume: bool,
    force: bool,
}

fn config(c: Common, kind: Kind, da: f64, x0: Option<f64>, x0_offset: Option<f64>) -> Result<(RunConfig, Control), String> {
    if !(c.t_end > 0.0 && c.dt > 0.0 && c.nu > 0.0 && c.diag_every > 0.0 && c.snapshot_every > 0.0) {
        return Err("--t-end, --dt, --nu, --diag-every and --snapshot-every must be > 0".into());
    }
    if kind == Kind::Pair && !(da > 0.0) {
        return Err(format!("--da-over-rg0 must be > 0, found {da}"));
    }
    if let Some(t) = c.theta_crit.filter(|t| !data_schema::Material::theta_crit_override_ok(*t)) {
        return Err(format!("--theta-crit must be in (0, π/2) rad, found {t}"));
    }
    if let Some(mu) = c.friction.filter(|mu| !data_schema::Material::friction_override_ok(*mu)) {
        return Err(format!("--friction must be a number ≥ 0, found {mu}"));
    }
    let field_times = if c.field_times.is_empty() { vec![c.t_end] } else { c.field_times };
    let control = Control { checkpoint_every: c.checkpoint_every, resume: c.resume, force: c.force };
    Ok((RunConfig {
        case: c.case,
        kind,
        agglomerate: c.agglomerate.ok_or("--agglomerate is required")?,
        ad: c.ad.ok_or("--ad is required")?,
        da_over_rg0: da,
        x0,
        x0_offset,
        grid: c.grid,
        flow: FlowParams { nu: c.nu, dt: c.dt, ..FlowParams::study() },
        t_end: c.t_end,
        diag_every: c.diag_every,
        snapshot_every: c.snapshot_every,
        field_times,
        out: c.out,
        young: c.young,
        theta_crit: c.theta_crit,
        friction: c.friction,
        sliding_stiffness: c.sliding_stiffness,
        sampling: c.sampling,
        blob_radius: c.blob_radius,
        forces: c.forces,
        initial_state: c.initial_state,
        rg0_over_d: c.rg0_over_d,
    }, control))
}

/// Case `id` of the study's table and the study's Rg0/d of its agglomerate.
fn lookup_case(path: &std::path::Path, id: &str) -> Result<(data_schema::Case, f64), String> {
    let table = data_schema::CaseTable::read(path)?;
    let c = table.case(id).ok_or_else(|| format!("{}: no case \"{id}\" (cases are A.1–A.12 and B.1–B.30)", path.display()))?;
    let rg0 = table.agglomerates[&c.agglomerate].rg0_over_d;
    Ok((c, rg0))
}

fn main() -> ExitCode {
    data_schema::stop::default_sigpipe();
    dem::cpu::require("shear-collide");
    let cli = Cli::parse();
    if let Err(e) = data_schema::stop::install() {
        eprintln!("shear-collide: cannot install the SIGTERM/SIGINT handlers ({e})");
        return ExitCode::from(1);
    }
    let cfg = match cli.cmd {
        Cmd::VoidFraction { agglomerate, grid, blob_radius } => {
            return match shear_collide::run::void_fraction_of(&agglomerate, grid, &blob_radius) {
                Ok(rows) => {
                    println!("{}: ε = 1 − c at the particles, grid {grid}³", agglomerate.display());
                    println!("blob_radius/Δx  eps_min  eps_mean");
                    for (r, e) in rows {
                        println!("{r:>14}  {:.4}   {:.4}", e.min, e.mean);
                    }
                    ExitCode::SUCCESS
                }
                Err(e) => {
                    eprintln!("shear-collide: {e}");
                    ExitCode::from(2)
                }
            };
        }
        Cmd::Single(c) => config(c, Kind::Single, 0.0, None, None),
        Cmd::Pair { common, da_over_rg0, x0, x0_offset } => config(common, Kind::Pair, da_over_rg0, x0, x0_offset),
        Cmd::Case { id, cases, agglomerates, mut common } => match lookup_case(&cases, &id) {
            Ok((c, rg0_over_d)) => {
                common.agglomerate = Some(agglomerates.join(format!("{}.h5", c.agglomerate)));
                common.ad = Some(c.ad);
                common.rg0_over_d = common.rg0_over_d.or(Some(rg0_over_d));
                common.case = id;
                config(common, c.kind, c.da_over_rg0, None, Some(c.x0_offset).filter(|_| c.kind == Kind::Pair))
            }
            Err(e) => Err(e),
        },
    };
    let (cfg, control) = match cfg {
        Ok(c) => c,
        Err(e) => {
            eprintln!("shear-collide: {e}");
            return ExitCode::from(2);
        }
    };
    // One process per output folder (refused, naming the holder, exit 2).
    if let Err(e) = ensure_dir(&cfg.out) {
        eprintln!("shear-collide: {e}");
        return ExitCode::from(1);
    }
    let _lock = match data_schema::lock::FolderLock::acquire(&cfg.out, &format!("shear-collide {} {}", cfg.kind, cfg.case)) {
        Ok(l) => {
            if let Some(n) = &l.note {
                eprintln!("shear-collide: {n}");
            }
            l
        }
        Err(e) => {
            eprintln!("shear-collide: {e}");
            return ExitCode::from(2);
        }
    };
    let existing = cfg.out.join("run.h5");
    if !control.resume && !control.force && (existing.exists() || cfg.out.join("checkpoint.h5").exists()) {
        eprintln!(
            "shear-collide: {} already holds a run; use --resume to continue it or --force to start over",
            cfg.out.display()
        );
        return ExitCode::from(2);
    }
    let checkpoint_every = control.checkpoint_every;
    let made = if control.resume { Simulation::resume(cfg) } else { Simulation::new(cfg) };
    let mut sim = match made {
        Ok(s) => s,
        Err(e) => {
            eprintln!("shear-collide: {e}");
            return ExitCode::from(2);
        }
    };
    if let Some(r) = sim.initial_state() {
        eprintln!("shear-collide: {}", r.describe(sim.dem.model.material.diameter));
    }
    eprintln!(
        "shear-collide {}: {} particles, Rg0/d = {:.3}, γ = {:.5} (Ad {:.1} on its own Rg0){}, grid {}³, blob radius {:.3} Δx, {} collision sub-steps per fluid step; secondary forces: {}",
        sim.record.info.kind,
        sim.dem.len(),
        sim.rg0 / sim.dem.model.material.diameter,
        sim.gamma,
        sim.ad_own(),
        // Pair runs, and only they, have a ballistic pass.
        sim.ballistic.map(|b| format!(", X0 = {:.3} ({})", sim.x0, b.describe(sim.dem.model.material.diameter))).unwrap_or_default(),
        sim.cfg.grid,
        sim.cfg.blob_radius_dx(),
        sim.n_sub(),
        sim.cfg.forces.describe()
    );
    let t_end = sim.cfg.t_end;
    let start = Instant::now();
    let bar = if std::io::stderr().is_terminal() {
        let b = ProgressBar::new(((t_end / sim.cfg.flow.dt).round()) as u64);
        b.set_style(ProgressStyle::with_template("{bar:40} t = {msg} [{elapsed_precise} < {eta_precise}, {per_sec}]").unwrap());
        // A resumed run starts where it stopped (rate and ETA from this process's steps).
        b.set_position(sim.flow.step);
        b.reset_eta();
        Some(b)
    } else {
        None
    };
    let mut last_log = Instant::now();
    let step0 = sim.flow.step;
    let result = sim.run(checkpoint_every, |s| {
        let t = s.flow.time;
        if let Some(b) = &bar {
            b.set_position(s.flow.step);
            b.set_message(format!("{t:.3}/{t_end}"));
        } else if last_log.elapsed().as_secs_f64() > 10.0 {
            // Steps of this process (a resumed run starts past 0).
            let rate = (s.flow.step - step0) as f64 / start.elapsed().as_secs_f64();
            let eta = (t_end - t) / s.cfg.flow.dt / rate.max(1e-12);
            eprintln!("  t = {t:.3}/{t_end}  step {}  {rate:.2} steps/s  ETA {eta:.0} s", s.flow.step);
            last_log = Instant::now();
        }
    });
    if let Some(b) = &bar {
        b.finish_and_clear();
    }
    // Always write what there is: a failed run's file says finished = 0.
    let written = sim.write_run_file();
    match (&result, written) {
        (Ok(()), Ok(p)) => {
            eprintln!("wrote {} ({} steps in {:.1} s)", p.display(), sim.flow.step, start.elapsed().as_secs_f64());
            ExitCode::SUCCESS
        }
        (Err(e @ RunError::Interrupted { .. }), _) => {
            eprintln!("shear-collide: {e} ({:.1} s after the start)", start.elapsed().as_secs_f64());
            eprintln!("shear-collide: checkpoint {}; continue with:\n  {}", sim.checkpoint_path().display(), data_schema::stop::resume_command(Some("--resume")));
            ExitCode::from(e.exit_code())
        }
        (Err(e), w) => {
            eprintln!("shear-collide: {e}");
            if let Ok(p) = w {
                eprintln!("shear-collide: the diagnostics up to the failure are in {} (finished = 0)", p.display());
            }
            if !matches!(e, RunError::Input(_)) && sim.checkpoint_path().exists() {
                eprintln!("shear-collide: the last good checkpoint is {}; rerun with --resume after fixing the cause", sim.checkpoint_path().display());
            }
            ExitCode::from(1)
        }
        (Ok(()), Err(e)) => {
            eprintln!("shear-collide: {e}");
            ExitCode::from(1)
        }
    }
}
