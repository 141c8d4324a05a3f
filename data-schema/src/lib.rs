//! File formats of agglo: the agglomerate file, material parameters, XDMF
//! companions for ParaView, and the small I/O helpers every stage shares.
//!
//! Only this crate knows the byte layout of agglo's files (ARCHITECTURE.md).
//! Every reader validates what it reads and reports problems as a
//! [`SchemaError`] naming the file, the dataset or attribute, and what is
//! wrong, so a user can find the broken piece without a hex editor.

pub mod agglomerate;
pub mod atomic;
pub mod cases;
pub mod checkpoint;
pub mod digest;
pub mod error;
pub mod forces;
pub mod h5util;
pub mod initial_state;
pub mod material;
pub mod orientation;
pub mod run;
pub mod sampling;
pub mod xdmf;

pub use agglomerate::{AgglomerateFile, ContactRecord, Provenance, AGGLOMERATE_SCHEMA, AGGLOMERATE_SCHEMA_VERSION};
pub use atomic::{atomic_path, commit_atomic};
pub use cases::{AgglomerateSpec, Case, CaseTable};
pub use checkpoint::Checkpoint;
pub use error::SchemaError;
pub use forces::SecondaryForces;
pub use initial_state::InitialState;
pub use material::{Material, SlidingStiffness};
pub use orientation::Orientation;
pub use sampling::FluidSampling;
pub use run::{AgglomerateRow, ContactRow, GlobalRow, PairRow, ParticleSnapshot, RunConfigRecord, RunFile, RunInfo, RunKind};
