//! `turb-agglom`: stage 1 of agglo (METHODS.md §2) and the synthetic
//! fractal-agglomerate generator.
//!
//! Exit status: 0 success, 1 failure (the request cannot be built, or I/O),
//! 2 bad arguments, 3 not implemented yet.
use clap::{Args, Parser, Subcommand};
use data_schema::{Material, Provenance};
use std::path::PathBuf;
use std::process::ExitCode;
use std::time::Instant;
use turb_agglom::synth::{contacts, generate, prescribed_rg, SynthSpec};

#[derive(Parser)]
#[command(name = "turb-agglom", version, about = "Stage 1: fractal agglomerates — synthetic (synth) or grown in forced isotropic turbulence (run, not implemented yet)")]
struct Cli {
    #[command(subcommand)]
    cmd: Cmd,
}

#[derive(Subcommand)]
enum Cmd {
    /// Generate a fractal agglomerate with prescribed N, d_f and k_f (or Rg/d)
    /// by tunable particle–cluster + cluster–cluster aggregation.
    Synth(SynthArgs),
    /// Forced-turbulence agglomeration (NOT IMPLEMENTED YET: issue 5; exits with status 3).
    Run,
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
    };
    let kf = spec.kf;
    let t0 = Instant::now();
    let pos = generate(&spec).map_err(|e| {
        let code = if matches!(e, turb_agglom::synth::SynthError::Parameter(_)) { 2 } else { 1 };
        (code, format!("N = {}, d_f = {}, k_f = {kf:.4}: {e}", a.n, a.df))
    })?;
    let secs = t0.elapsed().as_secs_f64();
    let cts = contacts(&pos, r);
    let rg = dem::agglomerate::radius_of_gyration(&pos);
    let config = serde_json::json!({ "command": "synth", "args": a, "kf": kf }).to_string();
    let prov = Provenance { tool: "turb-agglom synth".into(), version: env!("CARGO_PKG_VERSION").into(), config, sim_time: 0.0 };
    if let Some(dir) = a.out.parent().filter(|d| !d.as_os_str().is_empty()) {
        std::fs::create_dir_all(dir).map_err(|e| (1, format!("cannot create {}: {e}", dir.display())))?;
    }
    turb_agglom::export::write_at_rest(&a.out, &pos, &cts, &material, prov).map_err(|e| (1, e.to_string()))?;
    println!(
        "wrote {}: N = {}, d_f = {}, k_f = {kf:.4}, Rg/d = {:.4} (prescribed {:.4}), contacts = {}, coordination = {:.3}, {secs:.2} s",
        a.out.display(),
        pos.len(),
        a.df,
        rg / material.diameter,
        prescribed_rg(a.n, &spec) / material.diameter,
        cts.len(),
        2.0 * cts.len() as f64 / pos.len() as f64
    );
    Ok(())
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    match cli.cmd {
        Cmd::Synth(a) => match synth(&a) {
            Ok(()) => ExitCode::SUCCESS,
            Err((code, msg)) => {
                eprintln!("turb-agglom synth: {msg}");
                ExitCode::from(code)
            }
        },
        Cmd::Run => {
            eprintln!("turb-agglom run: not implemented yet (issue 5); use `turb-agglom synth` for agglomerates");
            ExitCode::from(3)
        }
    }
}
