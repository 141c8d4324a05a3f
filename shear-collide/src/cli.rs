//! The command line of `shear-collide`: its subcommands and options, and the
//! run configuration they give.
use clap::{Args, Parser, Subcommand};
use shear_collide::flow::FlowParams;
use shear_collide::run::{defaults, Kind, RunConfig};
use std::path::PathBuf;

#[derive(Parser)]
#[command(name = "shear-collide", version, about = "Stage 2: agglomerates in a wall-bounded shear flow, four-way coupled CFD-DEM (single agglomerate or colliding pair)")]
pub struct Cli {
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
        /// The second agglomerate's file, for a pair of two different agglomerates (default: a copy of --agglomerate); D_a is then relative to their mean Rg0.
        #[arg(long)]
        agglomerate_b: Option<PathBuf>,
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
    /// Turn the agglomerate(s) by a uniformly random rotation drawn from this seed before the ±45° turns (default: the principal axes, as the study).
    #[arg(long)]
    orientation_seed: Option<u64>,
    /// With --orientation-seed: a pair's second agglomerate draws its own rotation instead of sharing the first one's.
    #[arg(long, requires = "orientation_seed")]
    orientation_independent: bool,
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

/// A value by the name configs give it (its serde name); `expected` lists the names.
fn named<T: serde::de::DeserializeOwned>(s: &str, expected: &str) -> Result<T, String> {
    serde_json::from_value(serde_json::Value::String(s.into())).map_err(|_| format!("expected {expected}, found {s}"))
}

fn parse_sliding_stiffness(s: &str) -> Result<data_schema::SlidingStiffness, String> {
    named(s, "8G*a or 8Ga")
}

fn parse_sampling(s: &str) -> Result<data_schema::FluidSampling, String> {
    named(s, "blob or centroid")
}

/// Run options that are not part of the physics configuration.
pub struct Control {
    pub checkpoint_every: u64,
    pub resume: bool,
    pub force: bool,
}

fn config(c: Common, kind: Kind, da: f64, x0: Option<f64>, x0_offset: Option<f64>, agglomerate_b: Option<PathBuf>) -> Result<(RunConfig, Control), String> {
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
        agglomerate_b,
        orientation: c.orientation_seed.map(|seed| data_schema::Orientation { seed, independent: c.orientation_independent }),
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

/// What the command line asks for.
pub enum Job {
    /// The void fraction at an agglomerate's particles per blob radius.
    VoidFraction { agglomerate: PathBuf, grid: usize, blob_radius: Vec<f64> },
    /// A run and how to drive it.
    Run(RunConfig, Control),
}

impl Cli {
    /// The job of the parsed command line (`case` looks its case up in the table).
    pub fn job(self) -> Result<Job, String> {
        let (cfg, control) = match self.cmd {
            Cmd::VoidFraction { agglomerate, grid, blob_radius } => return Ok(Job::VoidFraction { agglomerate, grid, blob_radius }),
            Cmd::Single(c) => config(c, Kind::Single, 0.0, None, None, None)?,
            Cmd::Pair { common, da_over_rg0, x0, x0_offset, agglomerate_b } => config(common, Kind::Pair, da_over_rg0, x0, x0_offset, agglomerate_b)?,
            Cmd::Case { id, cases, agglomerates, mut common } => {
                let (c, rg0_over_d) = lookup_case(&cases, &id)?;
                common.agglomerate = Some(agglomerates.join(format!("{}.h5", c.agglomerate)));
                common.ad = Some(c.ad);
                common.rg0_over_d = common.rg0_over_d.or(Some(rg0_over_d));
                common.case = id;
                config(common, c.kind, c.da_over_rg0, None, Some(c.x0_offset).filter(|_| c.kind == Kind::Pair), None)?
            }
        };
        Ok(Job::Run(cfg, control))
    }
}
