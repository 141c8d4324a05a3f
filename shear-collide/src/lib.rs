//! Stage 2 of agglo: the wall-bounded shear-flow solver (docs/methods.md §4).
//!
//! Implemented so far: the flow solver — grid and operators
//! ([`operators`]), FFTs in x and z ([`fft`]), exact projection and
//! Helmholtz solvers ([`solvers`]), and the RK3 + Crank–Nicolson fractional
//! step with the 10th-order convection and filter ([`flow`]).
//! Not yet: four-way coupling with `dem`, single/pair runs, run files,
//! checkpoints (issue 4).
pub mod fft;
pub mod flow;
pub mod operators;
pub mod run;
pub mod solvers;

/// The version written into the run file's provenance: the workspace
/// version and the git revision of the build (`build-support/git_rev.rs`).
pub const VERSION: &str = concat!(env!("CARGO_PKG_VERSION"), " (git ", env!("AGGLO_GIT_REV"), ")");
