//! The pseudo-spectral turbulence solver of stage 1 (docs/methods.md §2).
pub mod coupled;
pub mod fft3;
pub mod forcing;
mod kernels;
pub mod ns;
pub mod projection;
pub mod rk;
pub mod stats;

pub use fft3::{Fft3, C64};
pub use coupled::Coupling;
pub use ns::{Dealias, NsParams, SpectralNs, StageProfile, Viscous, BOX};
