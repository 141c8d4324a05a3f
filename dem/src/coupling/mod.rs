//! Particle–fluid coupling on a [`UniformGrid`](crate::grid::UniformGrid)
//! (docs/methods.md §3): the conservative Gaussian blob spreading and
//! interpolation ([`blob`]), trilinear interpolation at particle centres
//! ([`trilinear`], the `centroid` sampling option), and the per-fluid-step exchange built on it
//! ([`exchange`]), which both stages use unchanged, and the convective part
//! of the fluid acceleration the secondary forces need ([`accel`]).
pub mod accel;
pub mod blob;
pub mod exchange;
pub mod trilinear;

pub use blob::{BlobSpreader, GridValue, PlaneRows, MAX_WIDTH as MAX_STENCIL_WIDTH};
pub use exchange::{Exchange, ExchangeError, VoidFraction, BLOB_CUTOFF, BLOW_UP_SPEED, MIN_VOID_FRACTION, SUBSTEPS_PER_CONTACT};
