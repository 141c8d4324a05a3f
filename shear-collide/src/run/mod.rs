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
//!
//! The files: `config` (the run configuration, its defaults and errors),
//! `setup` (placing the agglomerates, the initial contact state, the
//! ballistic first pass, building a [`Simulation`]), `simulation` (the
//! coupled step, the callbacks and what they record, the time loop) and
//! `checkpoint` (checkpoints, resume and the run file).

mod checkpoint;
mod config;
mod setup;
mod simulation;

/// Single agglomerate or colliding pair (the run file's `@kind`).
pub use data_schema::RunKind as Kind;
pub use config::{defaults, RunConfig, RunError};
pub use setup::{ballistic_pass, contact_half_separation, cross_pairs, default_x0, ensure_dir, orientation_rotations, pair_x0, prepare_contacts, void_fraction_of, BallisticPass, InitialStateReport, DEFAULT_CONTACT_TIME};
pub use simulation::{Callbacks, Simulation};
