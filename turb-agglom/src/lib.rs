//! Stage 1 of agglo (docs/methods.md §2): forced isotropic turbulence that grows
//! fractal agglomerates, and the synthetic-agglomerate generator.
//!
//! - [`spectral`]: the pseudo-spectral Navier–Stokes solver (FFTs,
//!   RK4 with integrating factor, dealiasing, forcing, statistics);
//! - [`particles`]: the particles, two-way coupled through the blob method;
//! - [`sim`]: spin-up, growth, checkpoints, tables; [`stage1`]: the phases
//!   as library calls; [`config`]: the configuration;
//! - [`export`]: agglomerate files from grown or generated agglomerates,
//!   the fractal fit;
//! - [`synth`]: fractal agglomerates with prescribed N, d_f, k_f.
pub mod config;
pub mod export;
pub mod particles;
pub mod sim;
pub mod spectral;
pub mod stage1;
pub mod synth;
pub mod turbulence;

/// The version written into every file's provenance: the workspace
/// version and the git revision of the build (`build-support/git_rev.rs`).
pub const VERSION: &str = concat!(env!("CARGO_PKG_VERSION"), " (git ", env!("AGGLO_GIT_REV"), ")");
