//! Single and pair agglomerate runs in the shear flow, four-way coupled
//! (docs/methods.md §3, §4).
//!
//! Per fluid step Δt, the shared exchange [`dem::coupling::Exchange`] on the
//! walled grid (no shift): blob stencils, concentration (ε = 1 − c), u, ω
//! and ε at each particle, the DEM over Δt in collision sub-steps with the
//! fluid forces held, and the reaction `F_p = −J/(Δt ρf)` per unit mass
//! spread back (conservative); then the fluid step.
//!
//! Initial state (§4): fluid `u = S y`; the agglomerate centred at the
//! origin (single), or two copies at (−X0, +D_a, 0) rotated +45° about z
//! and (+X0, −D_a, 0) rotated −45° (pair); particles in rigid rotation at
//! `Ω = −S/2 e_z` about their agglomerate's centroid plus the ambient
//! velocity at the centroid; the agglomerate's principal axes are aligned
//! with x, y, z (longest along x) before the ±45° turns, which turn its
//! contact springs too. The default X0 is one value per agglomerate: the
//! copies at the middle offset of its cases (`x0_offset`) first touch near
//! t ≈ 5 in ballistic motion ([`pair_x0`]). Surface energy from
//! `Ad = γ/(μ S Rg0)` with the study's Rg0 when the config gives it
//! (`rg0_over_d`), and the contacts prepared as `initial_state` says
//! ([`prepare_contacts`]; docs/methods.md).
//!
//! Walls (§4): a particle reaching `y = ±2` has an elastic, damped,
//! non-adhesive contact with it ([`dem::contact::Wall`], the particles'
//! material); no run stops because a particle touched a wall.
use crate::flow::{FlowParams, FlowSolver};
use crate::operators::{vorticity, ShearGrid};
use rayon::prelude::*;
use data_schema::xdmf::{write_grid_fields, Attribute, GridGeometry, Values};
use data_schema::{AgglomerateFile, AgglomerateRow, Checkpoint, ContactRow, GlobalRow, PairRow, ParticleSnapshot, RunConfigRecord, RunFile, RunInfo};
use dem::agglomerate::{agglomerates, radius_of_gyration};
use dem::coupling::{Exchange, BLOW_UP_SPEED};
use dem::history::PairState;
use dem::schedule::Schedule;
use dem::fluid_force::{FluidForceModel, SecondaryForces};
use dem::{ContactModel, DemSystem, Domain, Particles, Vec3};
use std::path::{Path, PathBuf};

/// Single agglomerate or colliding pair (the run file's `@kind`).
pub use data_schema::RunKind as Kind;

/// Defaults of a run, the study's values (docs/methods.md §4); the command line and
/// the pipeline take theirs from here.
pub mod defaults {
    /// Grid nodes per direction.
    pub fn grid() -> usize {
        128
    }
    /// End time.
    pub fn t_end() -> f64 {
        30.0
    }
    /// Time step.
    pub fn dt() -> f64 {
        crate::flow::STUDY_DT
    }
    /// Kinematic viscosity.
    pub fn nu() -> f64 {
        crate::flow::STUDY_NU
    }
    /// Time between diagnostics records.
    pub fn diag_every() -> f64 {
        0.1
    }
    /// Time between particle snapshots.
    pub fn snapshot_every() -> f64 {
        1.0
    }
    /// Steps between checkpoints.
    pub fn checkpoint_every() -> u64 {
        200
    }
    /// Case name recorded in the run file.
    pub fn case() -> String {
        "custom".into()
    }
    /// The default blob radius of the coupling (docs/methods.md §3) as a length:
    /// 6 Δx of the study's 128³ grid, the smallest multiple of Δx at which
    /// ε = 1 − c stays above 0.9 at every particle of the study's three
    /// agglomerates (measured with `void-fraction`: minimum 0.935, 0.942,
    /// 0.913 for G1–G3 at 128³; 5 Δx leaves G3 at 0.885; docs/blob-radius.md).
    pub const BLOB_RADIUS: f64 = 6.0 * 4.0 / 128.0;

    /// The initial contact state (docs/methods.md, "Initial contact state"):
    /// relaxed at rest at the growth's own adhesion, then given the case's.
    pub fn initial_state() -> data_schema::InitialState {
        data_schema::InitialState::RelaxedAtGrowth
    }

    /// The default blob radius in units of Δx of a `grid`³ run: the same
    /// length [`BLOB_RADIUS`] on every grid (6 at 128³, 3 at 64³, 1.5 at 32³).
    pub fn blob_radius(grid: usize) -> f64 {
        BLOB_RADIUS * grid as f64 / (2.0 * crate::operators::ShearGrid::HALF)
    }
}

/// The void fraction `ε = 1 − c` at the particles of the agglomerate in
/// `path`, centred at the origin of the stage-2 grid of `grid`³ nodes, for
/// each blob radius in `radii` (units of Δx): what `--blob-radius` gives
/// (the default keeps ε > 0.9 at the particles, docs/methods.md §3).
pub fn void_fraction_of(path: &Path, grid: usize, radii: &[f64]) -> Result<Vec<(f64, dem::coupling::VoidFraction)>, RunError> {
    let g = ShearGrid::cube(grid).map_err(RunError::Input)?;
    let file = AgglomerateFile::read(path).map_err(|e| RunError::Input(e.to_string()))?;
    let (one, _) = dem::io::particles_from_file(&file);
    let (pos, _) = centred_on_principal_axes(&one.pos);
    radii
        .iter()
        .map(|&r| {
            check_blob_radius(&g, r)?;
            let mut ex = Exchange::new(g.uniform_grid(), r * g.hx, pos.len(), 1.0);
            Ok((r, ex.void_fraction_at(&pos, &one.radius)))
        })
        .collect()
}

/// An agglomerate's positions about its centroid in its principal-axes
/// frame (longest along x; [`dem::agglomerate::principal_axes`]), and the
/// rotation that took them there.
fn centred_on_principal_axes(pos: &[Vec3]) -> (Vec<Vec3>, nalgebra::Matrix3<f64>) {
    let c0 = dem::agglomerate::centroid(pos);
    let axes = dem::agglomerate::principal_axes(pos);
    (pos.iter().map(|x| axes * (x - c0)).collect(), axes)
}

/// A blob radius (units of Δx) whose support fits the periodic axes.
fn check_blob_radius(g: &ShearGrid, r: f64) -> Result<(), RunError> {
    dem::coupling::BlobSpreader::check(&g.uniform_grid(), r * g.hx, dem::coupling::BLOB_CUTOFF).map_err(|e| RunError::Input(format!("blob radius {r} Δx at {}³: {e}", g.nx)))
}

/// Everything a run needs, as plain data (serde, unknown fields refused);
/// the defaults sit beside the fields, in [`defaults`].
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RunConfig {
    #[serde(default = "defaults::case")]
    pub case: String,
    pub kind: Kind,
    pub agglomerate: PathBuf,
    /// Adhesion number Ad = γ/(μ S Rg0).
    pub ad: f64,
    /// D_a/Rg0 (pairs).
    #[serde(default)]
    pub da_over_rg0: f64,
    /// Half-distance of the copies along x; None: the default of
    /// [`pair_x0`] (an explicit value wins).
    #[serde(default)]
    pub x0: Option<f64>,
    /// The D_a/Rg0 at which the default X0 is computed (docs/methods.md §4: the
    /// middle offset of the agglomerate's cases, set by `case` and the
    /// pipeline from the case table); None: this run's `da_over_rg0`.
    #[serde(default)]
    pub x0_offset: Option<f64>,
    #[serde(default = "defaults::grid")]
    pub grid: usize,
    #[serde(default)]
    pub flow: FlowParams,
    #[serde(default = "defaults::t_end")]
    pub t_end: f64,
    /// Time between recorded diagnostics.
    #[serde(default = "defaults::diag_every")]
    pub diag_every: f64,
    /// Time between particle snapshots.
    #[serde(default = "defaults::snapshot_every")]
    pub snapshot_every: f64,
    /// Times at which to write field snapshots.
    #[serde(default)]
    pub field_times: Vec<f64>,
    pub out: PathBuf,
    /// Young's modulus override (None: the agglomerate file's).
    #[serde(default)]
    pub young: Option<f64>,
    /// Critical rolling angle θ_crit override (docs/methods.md §1.3; None: the
    /// agglomerate file's, i.e. the material it was grown or built with).
    #[serde(default)]
    pub theta_crit: Option<f64>,
    /// Sliding friction μ_f override (None: the agglomerate file's).
    #[serde(default)]
    pub friction: Option<f64>,
    /// The sliding spring's stiffness, `8G*a` (default) or the study's
    /// printed `8Ga` (docs/methods.md, "Sliding").
    #[serde(default)]
    pub sliding_stiffness: data_schema::SlidingStiffness,
    /// How u, ω and Du/Dt are sampled at the particles: the blob weights
    /// (default) or trilinear at the centre (docs/methods.md §3, "Sampling
    /// the fluid at a particle").
    #[serde(default)]
    pub sampling: data_schema::FluidSampling,
    /// Blob radius of the coupling in units of Δx (docs/methods.md §3); None:
    /// [`defaults::blob_radius`] of the grid ([`RunConfig::blob_radius_dx`]).
    #[serde(default)]
    pub blob_radius: Option<f64>,
    /// The secondary fluid forces (docs/methods.md §1.4; default: all, as the study).
    #[serde(default)]
    pub forces: SecondaryForces,
    /// How the agglomerate's contacts are prepared before t = 0
    /// ([`prepare_contacts`]; default [`defaults::initial_state`]).
    #[serde(default = "defaults::initial_state")]
    pub initial_state: data_schema::InitialState,
    /// Rg0/d of the study's agglomerate, which sets γ = Ad μ S Rg0 (the
    /// case table's `Rg0_over_d`, so every agglomerate sees the study's
    /// surface energies); None: the agglomerate's own Rg0.
    #[serde(default)]
    pub rg0_over_d: Option<f64>,
}

impl RunConfig {
    /// The blob radius in units of Δx: the configured one, or the default
    /// length of [`defaults::BLOB_RADIUS`] on this grid.
    pub fn blob_radius_dx(&self) -> f64 {
        self.blob_radius.unwrap_or_else(|| defaults::blob_radius(self.grid))
    }
}

/// What went wrong in a run.
#[derive(Debug)]
pub enum RunError {
    Input(String),
    BlowUp(String),
    Io(String),
    /// Stopped by a signal after writing the checkpoint and the run file
    /// ([`data_schema::stop`]); rerunning with resume continues.
    Interrupted { signal: data_schema::stop::Signal, time: f64, step: u64 },
}

impl RunError {
    /// The process exit status for this error: 2 bad input, 1 failure,
    /// [`data_schema::stop::INTERRUPTED`] for a clean stop on a signal.
    pub fn exit_code(&self) -> u8 {
        match self {
            RunError::Input(_) => 2,
            RunError::BlowUp(_) | RunError::Io(_) => 1,
            RunError::Interrupted { .. } => data_schema::stop::INTERRUPTED,
        }
    }
}

impl std::fmt::Display for RunError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            RunError::Input(s) => write!(f, "{s}"),
            RunError::BlowUp(s) => write!(f, "the run blew up: {s}"),
            RunError::Io(s) => write!(f, "{s}"),
            RunError::Interrupted { signal, time, step } => write!(f, "stopped by {signal} at t = {time:.4} (step {step}); the checkpoint and the run file were written"),
        }
    }
}

/// How an agglomerate's contacts were prepared before t = 0 (the run
/// file's `/run@initial_state`, JSON).
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct InitialStateReport {
    pub state: data_schema::InitialState,
    /// The surface energy it was relaxed at (None: not relaxed).
    pub relax_gamma: Option<f64>,
    /// The case's surface energy, acting from t = 0.
    pub case_gamma: f64,
    /// What the relaxation did (None: not relaxed).
    pub relaxation: Option<dem::relax::RelaxReport>,
    /// The contacts as the file holds them, judged at the case's material.
    pub as_read: dem::relax::ContactState,
    /// The contacts at t = 0, judged at the case's material.
    pub at_start: dem::relax::ContactState,
}

impl InitialStateReport {
    /// One line for the log (lengths in units of the particle diameter `d`).
    pub fn describe(&self, d: f64) -> String {
        let prep = match (&self.relaxation, self.relax_gamma) {
            (Some(r), Some(g)) => format!(
                "relaxed at γ = {g:.4}{} in {} DEM steps (Rg/d {:.4} → {:.4}, coordination {:.3} → {:.3}, largest displacement {:.2e} d)",
                if r.converged { "" } else { ", NOT converged: step limit reached" },
                r.steps,
                r.rg_before / d,
                r.rg_after / d,
                r.coordination_before,
                r.coordination_after,
                r.max_displacement / d
            ),
            _ => "contacts as grown (not relaxed)".into(),
        };
        let s = &self.at_start;
        format!(
            "initial state {}: {prep}; at t = 0 under the case's γ = {:.5}: {} contacts, {:.1} % at their rolling and {:.1} % at their sliding yield, |δ − δ0|/δ_c up to {:.3} (median {:.3})",
            self.state.label(),
            self.case_gamma,
            s.contacts,
            100.0 * s.at_rolling_yield,
            100.0 * s.at_sliding_yield,
            s.max_overlap_offset,
            s.median_overlap_offset
        )
    }
}

/// Prepare the contacts of agglomerate `p` for a run at `case` (the
/// stage-2 material with the case's γ) as `state` says (docs/methods.md,
/// "Initial contact state"): relax it at rest, without fluid, at `case`'s
/// material with the surface energy of the variant (the growth's
/// `growth_gamma`, the case's, or a given one), or leave it as grown.
/// `wall_speed` sets the collision step of the relaxation.
pub fn prepare_contacts(p: &mut Particles, contacts: &mut Vec<([u32; 2], PairState)>, case: &ContactModel, growth_gamma: f64, state: data_schema::InitialState, wall_speed: f64) -> Result<InitialStateReport, String> {
    state.check()?;
    let as_read = dem::relax::contact_state(p, contacts, case);
    let relax_gamma = state.relax_gamma(growth_gamma, case.material.surface_energy);
    let relaxation = match relax_gamma {
        Some(g) => {
            let model = ContactModel::new(data_schema::Material { surface_energy: g, ..case.material });
            let dt = Exchange::collision_dt(&model, 2.0 * wall_speed);
            let mut opts = dem::relax::RelaxOptions::default();
            if let Some(n) = state.max_steps() {
                opts.max_steps = n;
            }
            Some(dem::relax::relax(p, contacts, &model, dt, &opts)?)
        }
        None => None,
    };
    Ok(InitialStateReport { state, relax_gamma, case_gamma: case.material.surface_energy, relaxation, as_read, at_start: dem::relax::contact_state(p, contacts, case) })
}

/// The coupled system.
pub struct Simulation {
    pub cfg: RunConfig,
    pub flow: FlowSolver,
    pub dem: DemSystem,
    pub fluid_model: FluidForceModel,
    pub rg0: f64,
    pub x0: f64,
    /// Pair runs: the copies' first pass in ballistic motion ([`ballistic_pass`]), to say up front whether they
    /// would touch.
    pub ballistic: Option<BallisticPass>,
    pub gamma: f64,
    pub exchange: Exchange,
    vort: [Vec<f64>; 3],
    /// The velocity of the previous step (for `∂u/∂t` in `Du/Dt`).
    u_prev: [Vec<f64>; 3],
    /// `Du/Dt` on the grid (when a secondary force needs it), formed on
    /// the x slabs the particles reach.
    accel: [Vec<f64>; 3],
    /// Which x slabs those are.
    accel_slabs: Vec<bool>,
    pub record: RunFile,
    /// The time loop's callbacks and their schedules.
    pub callbacks: Callbacks,
    /// The live contacts at the last diagnostics row (for the contacts
    /// broken and formed since; kept in the checkpoint).
    contacts_at_last_row: Option<Vec<[u32; 2]>>,
    /// Wall seconds spent in the fluid's own step (`FlowSolver::advance`)
    /// since the run started; the rest of [`Simulation::step`] is the
    /// particles' part (vorticity and Du/Dt at the particles, the exchange).
    /// For benchmarks: `make bench` splits the step with it.
    pub fluid_seconds: f64,
}

/// The callbacks of a run's time loop, each on its schedule
/// ([`dem::schedule`]); [`Simulation::callbacks`] runs the due ones.
#[derive(Clone, Debug, PartialEq)]
pub struct Callbacks {
    /// Fluid speeds at most [`BLOW_UP_SPEED`] (and finite): every step (the
    /// particles are checked against the same bound by the exchange, in the step).
    pub blow_up_check: Schedule,
    /// A row per agglomerate, the pair contacts and the global row: every `diag_every`.
    pub diagnostics: Schedule,
    /// A particle snapshot: every `snapshot_every`.
    pub snapshots: Schedule,
    /// Field files (HDF5 + XDMF) at the listed `field_times`.
    pub fields: Schedule,
    /// The checkpoint and the run file so far: every `checkpoint_every` steps.
    pub checkpoints: Schedule,
}

impl Callbacks {
    /// The schedules of a run configuration (checkpoints: set by [`Simulation::run`]).
    pub fn new(cfg: &RunConfig) -> Self {
        let dt = cfg.flow.dt;
        let tol = 1e-9 * dt;
        Self {
            blow_up_check: Schedule::EveryStep,
            diagnostics: Schedule::every_time(cfg.diag_every, 0.0, tol),
            snapshots: Schedule::every_time(cfg.snapshot_every, 0.0, tol),
            fields: Schedule::at_times(&cfg.field_times, 0.5 * dt),
            checkpoints: Schedule::every_steps(0),
        }
    }
}

fn rotate_z(v: Vec3, angle: f64) -> Vec3 {
    let (s, c) = angle.sin_cos();
    Vec3::new(c * v.x - s * v.y, s * v.x + c * v.y, v.z)
}

/// The matrix of [`rotate_z`].
fn rotation_z(angle: f64) -> nalgebra::Matrix3<f64> {
    let (s, c) = angle.sin_cos();
    nalgebra::Matrix3::new(c, -s, 0.0, s, c, 0.0, 0.0, 0.0, 1.0)
}

impl Simulation {
    pub fn new(cfg: RunConfig) -> Result<Self, RunError> {
        let g = ShearGrid::cube(cfg.grid).map_err(RunError::Input)?;
        let file = AgglomerateFile::read(&cfg.agglomerate).map_err(|e| RunError::Input(e.to_string()))?;
        let s_rate = cfg.flow.shear_rate();
        let (mut one, mut contacts) = dem::io::particles_from_file(&file);
        // The agglomerate's own Rg0 (D_a/Rg0 and X0 scale with it); γ from
        // Ad = γ/(μ S Rg0) with the study's Rg0 when given.
        let rg0 = radius_of_gyration(&one.pos);
        let mu = cfg.flow.nu * file.material.density_fluid;
        if !(cfg.ad > 0.0 && cfg.ad.is_finite()) {
            return Err(RunError::Input(format!("Ad must be a positive number, found {}", cfg.ad)));
        }
        if let Some(r) = cfg.rg0_over_d.filter(|r| !(*r > 0.0 && r.is_finite())) {
            return Err(RunError::Input(format!("rg0_over_d must be a positive number, found {r}")));
        }
        let gamma = cfg.ad * mu * s_rate * cfg.rg0_over_d.map_or(rg0, |r| r * file.material.diameter);
        if let Some(t) = cfg.theta_crit.filter(|t| !data_schema::Material::theta_crit_override_ok(*t)) {
            return Err(RunError::Input(format!("θ_crit must be in (0, π/2) rad, found {t}")));
        }
        if let Some(mu) = cfg.friction.filter(|mu| !data_schema::Material::friction_override_ok(*mu)) {
            return Err(RunError::Input(format!("μ_f must be a number ≥ 0, found {mu}")));
        }
        let material = data_schema::Material {
            surface_energy: gamma,
            young: cfg.young.unwrap_or(file.material.young),
            theta_crit: cfg.theta_crit.unwrap_or(file.material.theta_crit),
            friction: cfg.friction.unwrap_or(file.material.friction),
            ..file.material
        };
        let model = ContactModel { sliding_stiffness: cfg.sliding_stiffness, ..ContactModel::new(material) };
        let collision_dt = Exchange::collision_dt(&model, 2.0 * cfg.flow.wall_speed);
        // The principal axes along x, y, z (docs/methods.md §4), so the set-up does
        // not depend on the file's frame; the springs turn with the positions.
        let (rel, axes) = centred_on_principal_axes(&one.pos);
        one.pos = rel;
        for (_, st) in contacts.iter_mut() {
            (st.xi_s, st.xi_r) = (axes * st.xi_s, axes * st.xi_r);
        }
        // The initial contact state, in that frame.
        let prepared = prepare_contacts(&mut one, &mut contacts, &model, file.material.surface_energy, cfg.initial_state, cfg.flow.wall_speed).map_err(|e| RunError::Input(format!("{}: {e}", cfg.agglomerate.display())))?;
        let rel = one.pos.clone();
        let da = cfg.da_over_rg0 * rg0;
        let x0 = match cfg.x0 {
            Some(x0) => x0,
            None => pair_x0(&rel, one.radius[0], da, cfg.x0_offset.unwrap_or(cfg.da_over_rg0) * rg0, s_rate),
        };
        let placements: Vec<(Vec3, f64, u32)> = match cfg.kind {
            Kind::Single => vec![(Vec3::zeros(), 0.0, 0)],
            Kind::Pair => vec![(Vec3::new(-x0, da, 0.0), std::f64::consts::FRAC_PI_4, 0), (Vec3::new(x0, -da, 0.0), -std::f64::consts::FRAC_PI_4, 1)],
        };
        let omega = Vec3::new(0.0, 0.0, -0.5 * s_rate);
        let mut p = Particles::default();
        let mut history = Vec::new();
        for (k, (centre, angle, origin)) in placements.iter().enumerate() {
            let off = (k * one.len()) as u32;
            for (x, r) in rel.iter().zip(&one.radius) {
                let d = rotate_z(*x, *angle);
                p.push(centre + d, *r, &material, *origin);
                *p.vel.last_mut().unwrap() = Vec3::new(s_rate * centre.y, 0.0, 0.0) + omega.cross(&d);
                *p.omega.last_mut().unwrap() = omega;
            }
            // The springs turn with the agglomerate.
            let turn = rotation_z(*angle);
            history.extend(contacts.iter().map(|([i, j], st)| ([i + off, j + off], PairState { xi_s: turn * st.xi_s, xi_r: turn * st.xi_r, ..*st })));
        }
        let wall_gap = ShearGrid::HALF - p.pos.iter().zip(&p.radius).map(|(x, r)| x.y.abs() + r).fold(0.0, f64::max);
        if wall_gap <= 0.0 {
            return Err(RunError::Input(format!("the agglomerate(s) reach a wall (gap {wall_gap:.3}); reduce D_a/Rg0 or the agglomerate size")));
        }
        if p.pos.iter().any(|x| x.x.abs() >= ShearGrid::HALF || x.z.abs() >= ShearGrid::HALF) {
            return Err(RunError::Input(format!("X0 = {x0:.3} places particles outside the periodic box (−2, 2); choose a smaller --x0")));
        }
        let domain = Domain { lo: [-ShearGrid::HALF; 3], hi: [ShearGrid::HALF; 3], periodic: [true, false, true] };
        let mut dem = DemSystem::new(p, model, domain, 0.1 * material.radius());
        dem.walls = dem::contact::Wall::channel(1, ShearGrid::HALF, &material).to_vec();
        dem.pairs.rebuild(&dem.particles, &dem.domain, &dem.model);
        dem.pairs.import_history(&history).map_err(|pr| RunError::Input(format!("{}: stored contact {pr:?} is not a neighbour pair", cfg.agglomerate.display())))?;
        if cfg.kind == Kind::Pair {
            dem.compute_contact_forces(0.0);
            let cross = cross_pairs(&dem).0;
            if cross > 0 {
                return Err(RunError::Input(format!("the two copies touch at t = 0 ({cross} contacts): choose a larger --x0")));
            }
        }
        let blob_radius = cfg.blob_radius_dx();
        check_blob_radius(&g, blob_radius)?;
        let exchange = Exchange::new(g.uniform_grid(), blob_radius * g.hx, dem.len(), collision_dt).with_sampling(cfg.sampling);
        let mut flow = FlowSolver::new(g, cfg.flow);
        flow.set_couette();
        let info = RunInfo {
            case: cfg.case.clone(),
            kind: cfg.kind,
            config: RunConfigRecord {
                agglomerate: cfg.agglomerate.display().to_string(),
                ad: cfg.ad,
                da_over_rg0: cfg.da_over_rg0,
                x0,
                grid: cfg.grid as u32,
                t_end: cfg.t_end,
                young: material.young,
                theta_crit: Some(material.theta_crit),
                friction: Some(material.friction),
                sliding_stiffness: cfg.sliding_stiffness,
                sampling: cfg.sampling,
                blob_radius,
                secondary_forces: cfg.forces,
                relaxed: cfg.initial_state == data_schema::InitialState::RelaxedAtCase,
                initial_state_recorded: Some(cfg.initial_state),
                rg0_over_d: cfg.rg0_over_d,
                agglomerate_digest: Some(file.digest()),
            }
            .to_json(),
            tool: "shear-collide".into(),
            version: crate::VERSION.into(),
            ad: cfg.ad,
            gamma,
            da_over_rg0: cfg.da_over_rg0,
            x0,
            nu: cfg.flow.nu,
            dt: cfg.flow.dt,
            t_end: cfg.t_end,
            shear_rate: s_rate,
            grid: cfg.grid as u32,
            particle_radius: Some(material.radius()),
            relaxation: prepared.relaxation.map(|r| serde_json::to_string(&r).expect("a report serialises")),
            initial_state: Some(serde_json::to_string(&prepared).expect("a report serialises")),
        };
        let len = g.len();
        let ballistic = (cfg.kind == Kind::Pair).then(|| ballistic_pass(&rel, one.radius[0], da, x0, s_rate));
        Ok(Self {
            fluid_model: FluidForceModel::with(mu, material.density_fluid, cfg.forces),
            rg0,
            x0,
            ballistic,
            gamma,
            exchange,
            vort: std::array::from_fn(|_| dem::mem::field_vec(len, 0.0)),
            // The initial Couette flow is steady: ∂u/∂t = 0 at the first step.
            u_prev: if cfg.forces.need_acceleration() { flow.u.clone() } else { Default::default() },
            accel: std::array::from_fn(|_| if cfg.forces.need_acceleration() { dem::mem::field_vec(len, 0.0) } else { Vec::new() }),
            accel_slabs: Vec::new(),
            record: RunFile { info, ..RunFile::default() },
            callbacks: Callbacks::new(&cfg),
            contacts_at_last_row: None,
            fluid_seconds: 0.0,
            cfg,
            flow,
            dem,
        })
    }

    /// `Du/Dt` on the grid as the particles saw it at the last step, on the
    /// x slabs their stencils reached (None when no secondary force needs it).
    pub fn acceleration(&self) -> Option<&[Vec<f64>; 3]> {
        self.fluid_model.forces.need_acceleration().then_some(&self.accel)
    }

    /// What the relaxation before t = 0 did (None: not relaxed).
    pub fn relaxation(&self) -> Option<dem::relax::RelaxReport> {
        self.record.info.relaxation.as_deref().and_then(|j| serde_json::from_str(j).ok())
    }

    /// How the contacts were prepared before t = 0 (None in runs resumed
    /// from files written before it was recorded).
    pub fn initial_state(&self) -> Option<InitialStateReport> {
        self.record.info.initial_state.as_deref().and_then(|j| serde_json::from_str(j).ok())
    }

    /// The adhesion number on the agglomerate's own Rg0, `γ/(μ S Rg0)`
    /// (the configured Ad when γ is set from the agglomerate's own Rg0).
    pub fn ad_own(&self) -> f64 {
        self.gamma / (self.fluid_model.viscosity * self.cfg.flow.shear_rate() * self.rg0)
    }

    /// The x slabs on which [`Simulation::acceleration`] was formed.
    pub fn acceleration_slabs(&self) -> &[bool] {
        &self.accel_slabs
    }

    /// Collision sub-steps per fluid step.
    pub fn n_sub(&self) -> usize {
        self.exchange.substeps(self.cfg.flow.dt)
    }

    /// One coupled fluid step: the fluid at `tⁿ` seen by the particles
    /// (u, ω and, for the pressure-gradient and added-mass forces,
    /// `Du/Dt = (uⁿ − uⁿ⁻¹)/Δt + (uⁿ·∇)uⁿ`, the time derivative backward
    /// and first order, the convective term second-order centred,
    /// [`dem::coupling::accel`]), the particles' step and their reaction,
    /// then the fluid step.
    pub fn step(&mut self) -> Result<(), RunError> {
        vorticity(&self.flow.g, &self.flow.u, &mut self.vort);
        let dt = self.cfg.flow.dt;
        if self.fluid_model.forces.need_acceleration() {
            // Du/Dt on the x slabs the particles' stencils reach (the
            // support plus two nodes), and uⁿ kept as the next step's uⁿ⁻¹
            // everywhere, in one pass.
            let grid = self.flow.g.uniform_grid();
            let reach = (dem::coupling::BLOB_CUTOFF * self.cfg.blob_radius_dx() + 2.0) * grid.spacing[0];
            self.accel_slabs.resize(grid.n[0], false);
            dem::coupling::accel::slabs_reached(&grid, self.dem.particles.pos.iter().map(|x| x.x), reach, &mut self.accel_slabs);
            let [a0, a1, a2] = &mut self.accel;
            let [p0, p1, p2] = &mut self.u_prev;
            let [u0, u1, u2] = &self.flow.u;
            dem::coupling::accel::backward_acceleration(&grid, [u0, u1, u2], [p0, p1, p2], 1.0 / dt, Some(&self.accel_slabs), [a0, a1, a2]);
        }
        let ([u0, u1, u2], [w0, w1, w2]) = (&self.flow.u, &self.vort);
        let accel = if self.fluid_model.forces.need_acceleration() {
            let [a0, a1, a2] = &self.accel;
            Some([a0.as_slice(), a1, a2])
        } else {
            None
        };
        let (step, time) = (self.flow.step, self.flow.time);
        self.exchange
            .advance_particles(&mut self.dem, &self.fluid_model, Vec3::zeros(), [u0, u1, u2], [w0, w1, w2], accel, dt)
            .map_err(|e| RunError::BlowUp(format!("step {step}, t = {time:.4}: {e}")))?;
        let [f0, f1, f2] = &mut self.flow.body_force;
        self.exchange.spread_reaction(self.fluid_model.density, [f0, f1, f2]);
        let t0 = std::time::Instant::now();
        self.flow.advance();
        self.fluid_seconds += t0.elapsed().as_secs_f64();
        Ok(())
    }

    /// The blow-up check on the fluid: every velocity component at most
    /// [`BLOW_UP_SPEED`] in magnitude (a NaN fails it), else the node is named.
    pub fn check(&self) -> Result<(), RunError> {
        let g = self.flow.g;
        for (c, name) in ["u", "v", "w"].iter().enumerate() {
            // `!(|v| ≤ 100)` also catches NaN; scan in parallel, locate only on failure.
            let bad = |v: &f64| !(v.abs() <= BLOW_UP_SPEED);
            if !self.flow.u[c].par_chunks(4096).any(|ch| ch.iter().any(bad)) {
                continue;
            }
            if let Some(k) = self.flow.u[c].iter().position(bad) {
                let (ix, iy, iz) = (k / (g.ny * g.nz), (k / g.nz) % g.ny, k % g.nz);
                return Err(RunError::BlowUp(format!(
                    "step {}, t = {:.4}: fluid {name} = {} at node ({ix}, {iy}, {iz}) = ({:.3}, {:.3}, {:.3})",
                    self.flow.step,
                    self.flow.time,
                    self.flow.u[c][k],
                    g.x(ix),
                    g.y(iy),
                    g.z(iz)
                )));
            }
        }
        Ok(())
    }

    /// Run the callbacks that are due at the current time and step, in a
    /// fixed order: the blow-up check, diagnostics and particle snapshot
    /// (one fluid interpolation and labelling for both), field snapshots,
    /// the checkpoint.
    pub fn callbacks(&mut self) -> Result<(), RunError> {
        let (t, step) = (self.flow.time, self.flow.step);
        if self.callbacks.blow_up_check.due(t, step) {
            self.check()?;
        }
        let diagnostics = self.callbacks.diagnostics.due(t, step);
        let snapshot = self.callbacks.snapshots.due(t, step);
        self.record(diagnostics, snapshot);
        for ft in self.callbacks.fields.matched_times(t) {
            let name = self.write_fields(ft)?;
            self.record.field_files.push(name);
        }
        if self.callbacks.checkpoints.due(t, step) {
            self.write_checkpoint()?;
        }
        Ok(())
    }

    /// Fluid velocity interpolated at the particles' current positions (the
    /// samples of the last step were taken before the particles moved, and
    /// at t = 0 there are none).
    fn fluid_velocity_at_particles(&mut self) -> Vec<Vec3> {
        let [u0, u1, u2] = &self.flow.u;
        self.exchange.velocity_at(&self.dem.particles.pos, [u0, u1, u2])
    }

    /// Record the diagnostics and/or a particle snapshot of the current
    /// state; the fluid velocity at the particles and the agglomerate
    /// labelling are computed once for both.
    fn record(&mut self, diagnostics: bool, snapshot: bool) {
        if !diagnostics && !snapshot {
            return;
        }
        let t = self.flow.time;
        let eps = if diagnostics { self.exchange.void_fraction_at(&self.dem.particles.pos, &self.dem.particles.radius) } else { Default::default() };
        let u_p = self.fluid_velocity_at_particles();
        let live = self.dem.live_contacts();
        let edges: Vec<[u32; 2]> = live.iter().map(|(pair, _)| *pair).collect();
        let p = &self.dem.particles;
        let (labels, stats) = agglomerates(&p.pos, &edges, &self.dem.domain);
        if diagnostics {
            for s in &stats {
                let mean_v = s.members.iter().map(|&i| p.vel[i].norm()).sum::<f64>() / s.n as f64;
                let mean_w = s.members.iter().map(|&i| (p.vel[i] - u_p[i]).norm()).sum::<f64>() / s.n as f64;
                self.record.agglomerates.push(AgglomerateRow { time: t, label: s.label as f64, n: s.n as f64, cx: s.centroid.x, cy: s.centroid.y, cz: s.centroid.z, rg: s.rg, coordination: s.coordination, mean_v, mean_w });
            }
            if self.cfg.kind == Kind::Pair {
                let (cross, force) = cross_pairs(&self.dem);
                self.record.pair.push(PairRow { time: t, cross_pairs: cross as f64, compressive_force: force });
            }
            let (broken, formed) = self.contacts_at_last_row.as_deref().map_or((0, 0), |before| dem::relax::contact_changes(before, &edges));
            let state = dem::relax::contact_state(p, &live, &self.dem.model);
            let yielded = |f: f64| (f * state.contacts as f64).round();
            self.record.contacts.push(ContactRow { time: t, contacts: state.contacts as f64, broken: broken as f64, formed: formed as f64, sliding: yielded(state.at_sliding_yield), rolling: yielded(state.at_rolling_yield) });
            self.contacts_at_last_row = Some(edges.clone());
            let flow_div = if self.flow.step > 0 { self.flow.max_divergence() } else { 0.0 };
            self.record.global.push(GlobalRow { time: t, agglomerates: stats.len() as f64, max_div: flow_div, kinetic_energy: p.kinetic_energy(), eps_min: eps.min, eps_mean: eps.mean });
        }
        if snapshot {
            let v3 = |v: &[Vec3]| -> Vec<[f64; 3]> { v.iter().map(|x| [x.x, x.y, x.z]).collect() };
            let mut coordination = vec![0u32; p.len()];
            for [i, j] in &edges {
                coordination[*i as usize] += 1;
                coordination[*j as usize] += 1;
            }
            let slip = p.vel.iter().zip(&u_p).map(|(v, u)| [v.x - u.x, v.y - u.y, v.z - u.z]).collect();
            self.record.snapshots.push(ParticleSnapshot {
                time: t,
                position: v3(&p.pos),
                velocity: v3(&p.vel),
                origin: p.origin.clone(),
                agglomerate: labels,
                compressive_force: self.dem.compressive_force(),
                slip,
                angular_velocity: v3(&p.omega),
                coordination,
                radius: p.radius.clone(),
            });
        }
    }

    /// Write u, u_rel, ω_rel and c at the current time; returns the XDMF name.
    pub fn write_fields(&mut self, label_time: f64) -> Result<String, RunError> {
        let g = self.flow.g;
        let s_rate = self.cfg.flow.shear_rate();
        vorticity(&g, &self.flow.u, &mut self.vort);
        let n = g.len();
        let mut u = vec![[0.0; 3]; n];
        let mut u_rel = vec![[0.0; 3]; n];
        let mut w_rel = vec![[0.0; 3]; n];
        let mut w_mag = vec![0.0; n];
        for ix in 0..g.nx {
            for iy in 0..g.ny {
                for iz in 0..g.nz {
                    let k = g.idx(ix, iy, iz);
                    u[k] = [self.flow.u[0][k], self.flow.u[1][k], self.flow.u[2][k]];
                    u_rel[k] = [u[k][0] - s_rate * g.y(iy), u[k][1], u[k][2]];
                    w_rel[k] = [self.vort[0][k], self.vort[1][k], self.vort[2][k] + s_rate];
                    w_mag[k] = (w_rel[k][0].powi(2) + w_rel[k][1].powi(2) + w_rel[k][2].powi(2)).sqrt();
                }
            }
        }
        let stem = format!("fields_t{:08.3}", label_time);
        let (h5, xmf) = (self.cfg.out.join(format!("{stem}.h5")), self.cfg.out.join(format!("{stem}.xmf")));
        let geom = GridGeometry { n: [g.nx, g.ny, g.nz], origin: [-ShearGrid::HALF; 3], spacing: [g.hx, g.hy, g.hz] };
        let attrs = [
            Attribute { name: "u", values: Values::Vector(&u) },
            Attribute { name: "u_rel", values: Values::Vector(&u_rel) },
            Attribute { name: "omega_rel", values: Values::Vector(&w_rel) },
            Attribute { name: "omega_rel_mag", values: Values::Scalar(&w_mag) },
            Attribute { name: "c", values: Values::Scalar(self.exchange.concentration()) },
        ];
        write_grid_fields(&h5, &xmf, &geom, &attrs, Some(self.flow.time)).map_err(|e| RunError::Io(e.to_string()))?;
        Ok(format!("{stem}.xmf"))
    }

    /// Run to the end time: step, then the due callbacks, then `progress`;
    /// a checkpoint every `checkpoint_every` steps (0: never). A fresh run
    /// runs its callbacks at t = 0 first; a resumed one continues. After
    /// each step a stop request ([`data_schema::stop`]: SIGTERM, SIGINT)
    /// writes the checkpoint and the run file and returns
    /// [`RunError::Interrupted`].
    pub fn run(&mut self, checkpoint_every: u64, mut progress: impl FnMut(&Simulation)) -> Result<(), RunError> {
        self.callbacks.checkpoints = Schedule::every_steps(checkpoint_every);
        if self.flow.step == 0 {
            self.callbacks()?;
        }
        let steps = ((self.cfg.t_end - self.flow.time) / self.cfg.flow.dt - 1e-9).ceil().max(0.0) as u64;
        for _ in 0..steps {
            self.step()?;
            self.callbacks()?;
            progress(self);
            if let Some(signal) = data_schema::stop::requested() {
                self.write_checkpoint()?;
                return Err(RunError::Interrupted { signal, time: self.flow.time, step: self.flow.step });
            }
        }
        // The last state is always recorded (classification reads it), even
        // when t_end is not a multiple of the output intervals.
        let t = self.flow.time;
        let eps = 1e-9 * self.cfg.flow.dt;
        let diagnostics = self.record.global.last().is_none_or(|r| r.time < t - eps);
        let snapshot = self.record.snapshots.last().is_none_or(|s| s.time < t - eps);
        self.record(diagnostics, snapshot);
        self.record.finished = true;
        Ok(())
    }

    /// Path of the checkpoint in the output folder.
    pub fn checkpoint_path(&self) -> PathBuf {
        self.cfg.out.join("checkpoint.h5")
    }

    /// Write the complete state (and the run file so far, `finished = 0`).
    /// The previous checkpoint is replaced atomically.
    pub fn write_checkpoint(&self) -> Result<(), RunError> {
        let mut c = Checkpoint::new("shear-collide");
        for k in 0..3 {
            c.f64s.insert(format!("u{k}"), self.flow.u[k].clone());
        }
        c.f64s.insert("p".into(), self.flow.p.clone());
        if self.fluid_model.forces.need_acceleration() {
            for k in 0..3 {
                c.f64s.insert(format!("u_prev{k}"), self.u_prev[k].clone());
            }
        }
        dem::io::save_state(&self.dem, &mut c);
        if let Some(edges) = &self.contacts_at_last_row {
            c.u32s.insert("contacts_at_last_row".into(), edges.iter().flatten().copied().collect());
        }
        for (k, v) in [
            ("time", self.flow.time),
            ("step", self.flow.step as f64),
            ("next_diag", self.callbacks.diagnostics.next_time().expect("a time interval")),
            ("next_snapshot", self.callbacks.snapshots.next_time().expect("a time interval")),
        ] {
            c.scalars.insert(k.into(), v);
        }
        self.write_run_file()?;
        c.write(&self.checkpoint_path()).map_err(|e| RunError::Io(e.to_string()))
    }

    /// Continue from the checkpoint in the output folder. The configuration
    /// must be the one that wrote it.
    pub fn resume(cfg: RunConfig) -> Result<Self, RunError> {
        let mut sim = Self::new(cfg)?;
        let path = sim.checkpoint_path();
        if !path.exists() {
            return Err(RunError::Input(format!("{}: no checkpoint to resume from", path.display())));
        }
        let run = RunFile::read(&sim.cfg.out.join("run.h5")).map_err(|e| RunError::Input(e.to_string()))?;
        let run_path = sim.cfg.out.join("run.h5");
        let recorded = RunConfigRecord::parse(&run_path, &run.info.config).map_err(|e| RunError::Input(e.to_string()))?;
        let this = RunConfigRecord::parse(&run_path, &sim.record.info.config).expect("written by this build");
        // A checkpoint written before θ_crit or μ_f was recorded ran at the
        // agglomerate file's, which is this run's when it sets none.
        let of_file = |recorded: Option<f64>, set: Option<f64>, this: Option<f64>| recorded.or(this.filter(|_| set.is_none()));
        let recorded = RunConfigRecord {
            theta_crit: of_file(recorded.theta_crit, sim.cfg.theta_crit, this.theta_crit),
            friction: of_file(recorded.friction, sim.cfg.friction, this.friction),
            ..recorded
        };
        if recorded != this || run.info.case != sim.record.info.case || run.info.kind != sim.record.info.kind {
            return Err(RunError::Input(format!(
                "{}: the checkpoint was written by another configuration ({} {} {:?}) than this one ({} {} {:?})",
                path.display(),
                run.info.case,
                run.info.kind,
                recorded,
                sim.record.info.case,
                sim.record.info.kind,
                this
            )));
        }
        let c = Checkpoint::read(&path).map_err(|e| RunError::Input(e.to_string()))?;
        let bad = |e: data_schema::SchemaError| RunError::Input(e.to_string());
        let ng = sim.flow.g.len();
        for k in 0..3 {
            sim.flow.u[k].copy_from_slice(c.f64s(&path, &format!("u{k}"), Some(ng)).map_err(bad)?);
        }
        sim.flow.p.copy_from_slice(c.f64s(&path, "p", Some(ng)).map_err(bad)?);
        if sim.fluid_model.forces.need_acceleration() {
            for k in 0..3 {
                sim.u_prev[k].copy_from_slice(c.f64s(&path, &format!("u_prev{k}"), Some(ng)).map_err(bad)?);
            }
        }
        dem::io::restore_state(&mut sim.dem, &c, &path).map_err(RunError::Input)?;
        let sc = |k: &str| c.scalar(&path, k).map_err(bad);
        sim.flow.time = sc("time")?;
        sim.flow.step = sc("step")? as u64;
        sim.callbacks.diagnostics.resume_at(sc("next_diag")?);
        sim.callbacks.snapshots.resume_at(sc("next_snapshot")?);
        // Checkpoints of builds before it was kept: the contacts broken and
        // formed count from the restored state.
        sim.contacts_at_last_row = match c.u32s.get("contacts_at_last_row") {
            Some(flat) if flat.len() % 2 == 0 => Some(flat.chunks_exact(2).map(|p| [p[0], p[1]]).collect()),
            Some(_) => return Err(RunError::Input(format!("{}: /u32/contacts_at_last_row: an odd number of particle indices", path.display()))),
            None => Some(sim.dem.contact_edges()),
        };
        sim.record = RunFile { finished: false, ..run };
        Ok(sim)
    }

    /// Write the run file into the output folder.
    pub fn write_run_file(&self) -> Result<PathBuf, RunError> {
        let path = self.cfg.out.join("run.h5");
        self.record.write(&path).map_err(|e| RunError::Io(e.to_string()))?;
        Ok(path)
    }

}

/// Time of first contact the default X0 aims at (docs/methods.md §4).
pub const DEFAULT_CONTACT_TIME: f64 = 5.0;

/// The default X0: in ballistic motion — the copies carried by the ambient
/// shear (±S D_a along x) and turning rigidly at −S/2 — they first touch
/// at t = [`DEFAULT_CONTACT_TIME`]. At time t the orientations are
/// ±45° − S t/2, and two so-oriented copies offset by 2D_a in y touch once
/// their half-separation along x falls to ξ(t), the largest over particle
/// pairs (i of the first, j of the second) closer than 2r across the x axis
/// of `(√(4r² − ρ²) − (d_j − d_i)·e_x)/2`. The copies are ξ(t) apart at t
/// when `X0 = ξ(t) + S D_a t`; the maximum of that over t ∈ [0, 5] (50
/// samples) keeps them apart before t = 5. Hydrodynamic interaction slows
/// the approach, so the coupled run touches somewhat later.
pub fn default_x0(rel: &[Vec3], r: f64, da: f64, s_rate: f64) -> f64 {
    let samples = 50;
    (0..=samples)
        .map(|k| {
            let t = DEFAULT_CONTACT_TIME * k as f64 / samples as f64;
            contact_half_separation(rel, r, da, -0.5 * s_rate * t) + s_rate * da * t
        })
        .fold(0.0, f64::max)
}

/// The two copies of `rel` as docs/methods.md §4 places them, turned by a further
/// `turn`: the first at (−h, +D_a) turned by +45°, the second at (+h, −D_a)
/// turned by −45°.
fn placed_copies(rel: &[Vec3], da: f64, h: f64, turn: f64) -> (Vec<Vec3>, Vec<Vec3>) {
    let place = |angle: f64, centre: Vec3| rel.iter().map(|d| rotate_z(*d, angle + turn) + centre).collect();
    (place(std::f64::consts::FRAC_PI_4, Vec3::new(-h, da, 0.0)), place(-std::f64::consts::FRAC_PI_4, Vec3::new(h, -da, 0.0)))
}

/// The half-separation along x at which the two copies (at ±D_a in y,
/// turned by ±45° + `turn`) first touch when brought together along x:
/// the largest over particle pairs (i of the first, j of the second)
/// closer than 2r across the x axis of `(√(4r² − ρ²) − (d_j − d_i)·e_x)/2`.
pub fn contact_half_separation(rel: &[Vec3], r: f64, da: f64, turn: f64) -> f64 {
    let (a, b) = placed_copies(rel, da, 0.0, turn);
    let mut xi: f64 = 0.0;
    for pa in &a {
        for pb in &b {
            let rho2 = (pa.y - pb.y).powi(2) + (pa.z - pb.z).powi(2);
            if rho2 < 4.0 * r * r {
                xi = xi.max(0.5 * ((4.0 * r * r - rho2).sqrt() - (pb.x - pa.x)));
            }
        }
    }
    xi
}

/// The pair set-up's X0 when none is given (docs/methods.md §4): one value per
/// agglomerate, [`default_x0`] at the offset `da_ref` (the middle offset of
/// the agglomerate's cases), so the middle case first touches at t ≈ 5 in
/// ballistic motion, the lower offsets later and the higher ones earlier;
/// but never closer than one particle diameter of contact at t = 0 at this
/// run's own offset `da` (a higher offset than the middle one could
/// otherwise start in contact).
pub fn pair_x0(rel: &[Vec3], r: f64, da: f64, da_ref: f64, s_rate: f64) -> f64 {
    default_x0(rel, r, da_ref, s_rate).max(contact_half_separation(rel, r, da, 0.0) + 2.0 * r)
}

/// The copies' first pass in the ballistic motion of [`default_x0`]
/// (carried by the ambient shear at ±S D_a along x, turning rigidly at
/// −S/2): when they would first touch, or, if they pass without touching,
/// how close they come. At `D_a/Rg0` above the middle offset a loose
/// agglomerate's copies can pass each other without a contact
/// (docs/validation.md: the G2 cases at 1.14); their only contact is then
/// with a periodic image, late in the run.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize)]
pub struct BallisticPass {
    /// Time of the first contact (None: they pass without touching).
    pub contact_time: Option<f64>,
    /// The smallest surface gap between particles of the two copies over
    /// the samples up to the first contact or the end of the pass (≤ 0 once
    /// they touch), and its time.
    pub min_gap: f64,
    pub min_gap_time: f64,
}

impl BallisticPass {
    /// In words (`d`: the particle diameter, the unit of the gap).
    pub fn describe(&self, d: f64) -> String {
        match self.contact_time {
            Some(t) => format!("in ballistic motion the copies first touch at t = {t:.2}"),
            None => format!(
                "in ballistic motion the copies pass each other without touching (closest surface gap {:.2} d at t = {:.2}): a contact, if any, comes from the flow's disturbance or from a periodic image late in the run",
                self.min_gap / d,
                self.min_gap_time
            ),
        }
    }
}

/// [`BallisticPass`] of copies of `rel` (particle radius `r`) at ±`da` in y
/// and ∓`x0` in x, sampled every `0.1 r / (S D_a)` (the copies close in
/// by 0.2 r per sample) from t = 0 until they touch or are past each other
/// (half-separation below −(max |rel| + r)).
pub fn ballistic_pass(rel: &[Vec3], r: f64, da: f64, x0: f64, s_rate: f64) -> BallisticPass {
    let reach = rel.iter().map(|d| d.norm()).fold(0.0, f64::max) + r;
    let speed = s_rate * da;
    let (dt, samples) = if speed > 0.0 {
        let dt = 0.1 * r / speed;
        (dt, ((x0 + reach) / speed / dt).ceil() as usize)
    } else {
        (0.0, 0)
    };
    let mut out = BallisticPass { contact_time: None, min_gap: f64::INFINITY, min_gap_time: 0.0 };
    for k in 0..=samples {
        let t = k as f64 * dt;
        let (h, turn) = (x0 - speed * t, -0.5 * s_rate * t);
        let (a, b) = placed_copies(rel, da, h, turn);
        let closest = a.iter().flat_map(|pa| b.iter().map(move |pb| (pb - pa).norm_squared())).fold(f64::INFINITY, f64::min);
        let gap = closest.sqrt() - 2.0 * r;
        if gap < out.min_gap {
            (out.min_gap, out.min_gap_time) = (gap, t);
        }
        if gap <= 0.0 {
            out.contact_time = Some(t);
            break;
        }
    }
    out
}

/// Live contacts between particles of different origin, and the total
/// compressive normal force between the two origins.
pub fn cross_pairs(dem: &DemSystem) -> (usize, f64) {
    let o = &dem.particles.origin;
    let pf = dem.pair_forces();
    let mut count = 0;
    let mut force = 0.0;
    for (k, &[i, j]) in dem.pairs.pairs.iter().enumerate() {
        if dem.pairs.state[k].alive && o[i as usize] != o[j as usize] {
            count += 1;
            if let Some(f) = pf.get(k) {
                force += f.f_ne.max(0.0);
            }
        }
    }
    (count, force)
}

/// The output folder exists or is created.
pub fn ensure_dir(p: &Path) -> Result<(), RunError> {
    std::fs::create_dir_all(p).map_err(|e| RunError::Io(format!("cannot create {}: {e}", p.display())))
}
