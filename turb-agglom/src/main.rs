//! `turb-agglom`: stage 1 of agglo (docs/methods.md §2) and the synthetic
//! fractal-agglomerate generator.
//!
//! Exit status: 0 success, 1 failure (a run that blew up, a request that
//! cannot be built, I/O), 2 bad arguments, configs or input files, 75
//! stopped by SIGTERM/SIGINT after writing the checkpoint (rerun with
//! `--resume`), 130/143 stopped at once by a second signal
//! ([`run_control::stop`]).
use clap::{Args, Parser, Subcommand};
use data_schema::{Material, Provenance};
use run_control::progress::Progress;
use std::path::PathBuf;
use turb_agglom::config::{ExportTarget, TurbConfig};
use turb_agglom::sim::{Phase, TurbSim};
use turb_agglom::stage1::{self, Monitor};
use std::process::ExitCode;
use std::time::Instant;
use turb_agglom::synth::{contacts, generate, prescribed_rg, SynthSpec};

#[derive(Parser)]
#[command(name = "turb-agglom", version, about = "Stage 1: fractal agglomerates grown in forced isotropic turbulence (spinup, grow, run, export), or synthetic ones (synth)")]
struct Cli {
    #[command(subcommand)]
    cmd: Cmd,
}

#[derive(Subcommand)]
enum Cmd {
    /// Generate a fractal agglomerate with prescribed N, d_f and k_f (or Rg/d)
    /// by tunable particle–cluster + cluster–cluster aggregation.
    Synth(SynthArgs),
    /// Spin up forced isotropic turbulence (no particles) → OUT/turbulence.h5.
    Spinup(TurbArgs),
    /// Seed the particles into a spun-up field and grow agglomerates; fit and export.
    Grow(GrowArgs),
    /// Spin-up (kept if OUT/turbulence.h5 matches the config) then growth.
    Run(TurbArgs),
    /// Export agglomerates (and the fractal table) again from a saved growth state.
    Export(ExportArgs),
    /// Print the default configuration (JSON).
    DefaultConfig,
}

#[derive(Args)]
struct TurbArgs {
    /// Configuration (JSON, every field optional; see `default-config`).
    #[arg(long)]
    config: Option<PathBuf>,
    /// Output folder.
    #[arg(long, default_value = "turb-out")]
    out: PathBuf,
    /// Override the grid (N³ modes).
    #[arg(long)]
    grid: Option<usize>,
    /// Override the number of particles.
    #[arg(long)]
    particles: Option<usize>,
    /// Override the spin-up time.
    #[arg(long)]
    spinup_time: Option<f64>,
    /// Override the growth time.
    #[arg(long)]
    grow_time: Option<f64>,
    /// Continue from OUT/checkpoint.h5.
    #[arg(long)]
    resume: bool,
}

#[derive(Args)]
struct GrowArgs {
    #[command(flatten)]
    common: TurbArgs,
    /// Spun-up field (default OUT/turbulence.h5).
    #[arg(long)]
    field: Option<PathBuf>,
}

#[derive(Args)]
struct ExportArgs {
    /// The configuration the state was grown with.
    #[arg(long)]
    config: Option<PathBuf>,
    /// Growth state (final_state.h5 or checkpoint.h5 of a growth).
    #[arg(long)]
    state: PathBuf,
    /// Targets NAME=SIZE, NAME=SIZE:RG_OVER_D (closest jointly in N and
    /// Rg/d), NAME=SIZE:RG_OVER_D:MU (and in the second moment of
    /// coordination) or NAME=#RANK (replaces the config's export list),
    /// e.g. G1=328:4.81,G3=577:6.17, G1=328:4.81:0.9 or largest=#1.
    #[arg(long, value_delimiter = ',')]
    targets: Vec<String>,
    /// Output folder for the table, the fit and agglomerates/.
    #[arg(long)]
    out: PathBuf,
}

fn load_config(path: Option<&PathBuf>) -> Result<TurbConfig, (u8, String)> {
    match path {
        Some(p) => TurbConfig::load(p).map_err(|e| (2, e)),
        None => Ok(TurbConfig::default()),
    }
}

fn config_for(a: &TurbArgs) -> Result<TurbConfig, (u8, String)> {
    let mut c = load_config(a.config.as_ref())?;
    if let Some(g) = a.grid {
        c.grid = g;
    }
    if let Some(p) = a.particles {
        c.particles = p;
    }
    if let Some(t) = a.spinup_time {
        c.spinup_time = t;
        c.stats_window = c.stats_window.min(t);
    }
    if let Some(t) = a.grow_time {
        c.grow_time = t;
    }
    c.validate().map_err(|(f, p)| (2, format!("{f}: {p}")))?;
    Ok(c)
}

/// Progress bar on a terminal, log lines every 10 s otherwise
/// ([`run_control::progress`]).
struct Console {
    progress: Option<Progress>,
    t0: f64,
    step0: u64,
}

impl Console {
    fn new() -> Self {
        Self { progress: None, t0: 0.0, step0: 0 }
    }
}

impl Monitor for Console {
    fn log(&mut self, line: &str) {
        match &self.progress {
            Some(p) => p.println(line),
            None => eprintln!("{line}"),
        }
    }
    fn phase_start(&mut self, sim: &TurbSim, _what: &str) {
        self.t0 = sim.ns.time;
        self.step0 = sim.ns.step;
        self.progress = Some(Progress::start(1000, "{bar:40} {msg} [{elapsed_precise} < {eta_precise}]"));
    }
    fn progress(&mut self, s: &TurbSim) {
        let Some(p) = &mut self.progress else { return };
        let (t, t_end) = (s.ns.time, s.t_end());
        let frac = ((t - self.t0) / (t_end - self.t0).max(1e-12)).clamp(0.0, 1.0);
        let secs = p.elapsed();
        let extra = match s.phase {
            Phase::Grow => format!(", largest agglomerate {}", s.largest()),
            Phase::Spinup => s.spin_rows.last().map(|r| format!(", Re_λ {:.1}", r.re_lambda)).unwrap_or_default(),
        };
        let msg = format!("t = {t:.3}/{t_end}  Δt {:.2e}  {:.2} steps/s{extra}", s.ns.dt, (s.ns.step - self.step0) as f64 / secs.max(1e-9));
        if let Some(b) = p.bar() {
            b.set_position((frac * 1000.0) as u64);
            b.set_message(msg);
        } else if p.line_due() {
            let eta = secs / frac.max(1e-9) * (1.0 - frac);
            eprintln!("  {msg}  ETA {eta:.0} s");
        }
    }
    fn phase_end(&mut self) {
        if let Some(p) = self.progress.take() {
            p.finish();
        }
    }
}

/// One process per output folder (refused, naming the holder, exit 2).
fn lock(out: &std::path::Path, what: &str) -> Result<run_control::lock::FolderLock, (u8, String)> {
    std::fs::create_dir_all(out).map_err(|e| (1, format!("cannot create {}: {e}", out.display())))?;
    let l = run_control::lock::FolderLock::acquire(out, what).map_err(|e| (2, e))?;
    if let Some(n) = &l.note {
        eprintln!("turb-agglom: {n}");
    }
    Ok(l)
}

fn stage1_cmd(cmd: &Cmd) -> Result<(), (u8, String)> {
    let mut con = Console::new();
    let code = |e: turb_agglom::stage1::Stage1Error| (e.exit_code(), e.to_string());
    let t0 = Instant::now();
    match cmd {
        Cmd::Spinup(a) => {
            let c = config_for(a)?;
            let _lock = lock(&a.out, "turb-agglom spinup")?;
            stage1::spinup(&c, &a.out, a.resume, &mut con).map_err(code)?;
        }
        Cmd::Grow(g) => {
            let c = config_for(&g.common)?;
            let field = g.field.clone().unwrap_or_else(|| stage1::field_path(&g.common.out));
            if !field.exists() {
                return Err((2, format!("{}: no spun-up field; run `turb-agglom spinup` first or pass --field", field.display())));
            }
            let _lock = lock(&g.common.out, "turb-agglom grow")?;
            stage1::grow(&c, &g.common.out, &field, g.common.resume, &mut con).map_err(code)?;
        }
        Cmd::Run(a) => {
            let c = config_for(a)?;
            let _lock = lock(&a.out, "turb-agglom run")?;
            stage1::run_case(&c, &a.out, a.resume, &mut con).map_err(code)?;
        }
        Cmd::Export(e) => {
            let mut c = load_config(e.config.as_ref())?;
            if !e.targets.is_empty() {
                c.export = e
                    .targets
                    .iter()
                    .map(|t| {
                        let (name, size) = t.split_once('=').ok_or((2, format!("--targets: expected NAME=SIZE, found {t:?}")))?;
                        let num = |v: &str| v.parse::<usize>().map_err(|_| (2, format!("--targets: {t:?}: expected a whole number")));
                        Ok(match (size.strip_prefix('#'), size.split_once(':')) {
                            (Some(r), _) => ExportTarget::by_rank(name, num(r)?),
                            (None, Some((n, rest))) => {
                                let real = |v: &str, what: &str| v.parse::<f64>().map_err(|_| (2, format!("--targets: {t:?}: expected {what} as a number, found {v:?}")));
                                match rest.split_once(':') {
                                    Some((g, m)) => ExportTarget::by_size_and_rg(name, num(n)?, real(g, "Rg/d")?).with_coordination_moment(real(m, "the second moment of coordination")?),
                                    None => ExportTarget::by_size_and_rg(name, num(n)?, real(rest, "Rg/d")?),
                                }
                            }
                            (None, None) => ExportTarget::by_size(name, num(size)?),
                        })
                    })
                    .collect::<Result<_, (u8, String)>>()?;
                c.validate().map_err(|(f, p)| (2, format!("{f}: {p}")))?;
            }
            let s = stage1::export_from_state(&c, &e.out, &e.state).map_err(code)?;
            for x in &s.exported {
                eprintln!("{}", x.describe(c.export.iter().find(|t| t.name == x.name)));
            }
        }
        _ => unreachable!(),
    }
    eprintln!("turb-agglom: done in {:.1} s", t0.elapsed().as_secs_f64());
    Ok(())
}

#[derive(Args, serde::Serialize)]
struct SynthArgs {
    /// Number of particles.
    #[arg(long)]
    n: usize,
    /// Fractal dimension d_f.
    #[arg(long)]
    df: f64,
    /// Fractal prefactor k_f (N = k_f (Rg/r)^d_f).
    #[arg(long, conflicts_with = "rg_over_d", required_unless_present = "rg_over_d")]
    kf: Option<f64>,
    /// Target Rg/d instead of k_f (k_f then follows from N and d_f).
    #[arg(long)]
    rg_over_d: Option<f64>,
    /// Random seed (same seed, same file).
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// Mean coordination number (2 × contacts / N) to build with closed
    /// loops; 2 or less builds a single-contact tree. The study's grown
    /// agglomerates have 3.9.
    #[arg(long, default_value_t = 2.0)]
    coordination: f64,
    /// Surface energy γ of the material (sets the equilibrium contact overlap).
    #[arg(long, default_value_t = data_schema::material::defaults::surface_energy())]
    gamma: f64,
    /// Young's modulus E of the material.
    #[arg(long, default_value_t = data_schema::material::defaults::young())]
    young: f64,
    /// Output agglomerate file (.h5).
    #[arg(long)]
    out: PathBuf,
}

fn synth(a: &SynthArgs) -> Result<(), (u8, String)> {
    let material = Material { surface_energy: a.gamma, young: a.young, ..Material::default() };
    material.validate().map_err(|(f, p)| (2, format!("material {f}: {p}")))?;
    let r = material.radius();
    let spec = match (a.kf, a.rg_over_d) {
        (Some(kf), _) => SynthSpec::with_kf(a.n, a.df, kf, a.seed, &material),
        (None, Some(g)) if g > 0.0 => SynthSpec::with_rg_over_d(a.n, a.df, g, a.seed, &material),
        (None, Some(g)) => return Err((2, format!("--rg-over-d must be > 0, found {g}"))),
        (None, None) => unreachable!("clap requires one of --kf, --rg-over-d"),
    }
    .with_coordination(a.coordination);
    let kf = spec.kf;
    let t0 = Instant::now();
    let pos = generate(&spec).map_err(|e| {
        let code = if matches!(e, turb_agglom::synth::SynthError::Parameter(_)) { 2 } else { 1 };
        (code, format!("N = {}, d_f = {}, k_f = {kf:.4}, coordination {}: {e}", a.n, a.df, a.coordination))
    })?;
    let secs = t0.elapsed().as_secs_f64();
    let cts = contacts(&pos, r);
    let rg = dem::agglomerate::radius_of_gyration(&pos);
    let config = serde_json::json!({ "command": "synth", "args": a, "kf": kf }).to_string();
    let prov = Provenance { tool: "turb-agglom synth".into(), version: turb_agglom::VERSION.into(), config, sim_time: 0.0 };
    if let Some(dir) = a.out.parent().filter(|d| !d.as_os_str().is_empty()) {
        std::fs::create_dir_all(dir).map_err(|e| (1, format!("cannot create {}: {e}", dir.display())))?;
    }
    turb_agglom::export::write_at_rest(&a.out, &pos, &cts, &material, prov).map_err(|e| (1, e.to_string()))?;
    println!(
        "wrote {}: N = {}, d_f = {}, k_f = {kf:.4}, Rg/d = {:.4} (prescribed {:.4}), contacts = {}, coordination = {:.3}, {}, {secs:.2} s",
        a.out.display(),
        pos.len(),
        a.df,
        rg / material.diameter,
        prescribed_rg(a.n, &spec) / material.diameter,
        cts.len(),
        2.0 * cts.len() as f64 / pos.len() as f64,
        dem::weak_links::describe(pos.len(), &cts)
    );
    Ok(())
}

fn main() -> ExitCode {
    run_control::stop::default_sigpipe();
    dem::cpu::require("turb-agglom");
    let cli = Cli::parse();
    if let Err(e) = run_control::stop::install() {
        eprintln!("turb-agglom: cannot install the SIGTERM/SIGINT handlers ({e})");
        return ExitCode::from(1);
    }
    match cli.cmd {
        Cmd::Synth(a) => match synth(&a) {
            Ok(()) => ExitCode::SUCCESS,
            Err((code, msg)) => {
                eprintln!("turb-agglom synth: {msg}");
                ExitCode::from(code)
            }
        },
        Cmd::DefaultConfig => {
            println!("{}", serde_json::to_string_pretty(&TurbConfig::default()).unwrap());
            ExitCode::SUCCESS
        }
        other => match stage1_cmd(&other) {
            Ok(()) => ExitCode::SUCCESS,
            Err((code, msg)) => {
                eprintln!("turb-agglom: {msg}");
                if code == run_control::stop::INTERRUPTED {
                    eprintln!("turb-agglom: continue with:\n  {}", run_control::stop::resume_command(Some("--resume")));
                }
                ExitCode::from(code)
            }
        },
    }
}
