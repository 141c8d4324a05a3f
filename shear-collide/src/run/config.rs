//! The configuration of a stage-2 run, its defaults and its errors.
use crate::flow::FlowParams;
use crate::operators::ShearGrid;
use dem::fluid_force::SecondaryForces;
use std::path::PathBuf;
use super::Kind;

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

/// A blob radius (units of Δx) whose support fits the periodic axes.
pub(super) fn check_blob_radius(g: &ShearGrid, r: f64) -> Result<(), RunError> {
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
    /// Pairs: the second agglomerate's file (None: a copy of `agglomerate`,
    /// as the study). With two files D_a is relative to their mean Rg0
    /// (docs/methods.md §4, "Orientations and unequal pairs").
    #[serde(default)]
    pub agglomerate_b: Option<PathBuf>,
    /// A seeded random rotation of the agglomerate(s) before the ±45°
    /// turns (None: the principal axes, as the study).
    #[serde(default)]
    pub orientation: Option<data_schema::Orientation>,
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
    /// ([`run_control::stop`]); rerunning with resume continues.
    Interrupted { signal: run_control::stop::Signal, time: f64, step: u64 },
}

impl RunError {
    /// The process exit status for this error: 2 bad input, 1 failure,
    /// [`run_control::stop::INTERRUPTED`] for a clean stop on a signal.
    pub fn exit_code(&self) -> u8 {
        match self {
            RunError::Input(_) => 2,
            RunError::BlowUp(_) | RunError::Io(_) => 1,
            RunError::Interrupted { .. } => run_control::stop::INTERRUPTED,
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
