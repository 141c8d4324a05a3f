//! Stage 1 of agglo (METHODS.md §2), and the synthetic-agglomerate
//! generator that stands in for it.
//!
//! - [`synth`]: fractal agglomerates with prescribed N, d_f, k_f (working).
//! - The turbulence solver is not implemented yet (issue 5).
pub mod export;
pub mod spectral;
pub mod synth;
pub mod turbulence;
