//! Stage 2 of agglo: the wall-bounded shear-flow solver (docs/methods.md §4).
//!
//! The flow solver: grid and operators ([`operators`]), FFTs in x and z
//! ([`fft`]), the exact projection and Helmholtz solvers ([`solvers`]), the
//! RK3 + Crank–Nicolson fractional step with the 10th-order convection and
//! filter ([`flow`]); and the four-way coupled single and pair runs with
//! their run files, checkpoints and callbacks ([`run`]), driven from start or
//! checkpoint to the end by [`case::run_case`].
pub mod case;
pub mod fft;
pub mod flow;
pub mod operators;
pub mod run;
pub mod solvers;

/// The version written into the run file's provenance: the workspace
/// version and the git revision of the build (`build-support/git_rev.rs`).
pub const VERSION: &str = concat!(env!("CARGO_PKG_VERSION"), " (git ", env!("AGGLO_GIT_REV"), ")");
