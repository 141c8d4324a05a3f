//! `dem`: the particle physics shared by both stages of agglo.
//!
//! Soft-sphere adhesive DEM after docs/methods.md §1 and the conservative blob
//! coupling of §3. One module a concept (ARCHITECTURE.md):
//! - [`contact`]: JKR normal force ([`contact::jkr`]), Tsuji damping,
//!   Mindlin sliding with the Thornton cap, Dominik–Tielens rolling, composed
//!   by [`contact::ContactModel`];
//! - [`fluid_force`]: drag with Schiller–Naumann × Di Felice, viscous torque,
//!   switchable added mass, pressure gradient, Saffman and Magnus lifts;
//! - [`history`]: per-pair springs and the alive flag;
//! - [`neighbors`]: cell-list pair search, pair-keyed history that survives
//!   rebuilds;
//! - [`integrate`]: the particle/collision multi-time-step integrator;
//! - [`agglomerate`]: union-find labelling, N, centroid, Rg, coordination;
//! - [`relax`]: an agglomerate brought to rest at a case's material before
//!   `t = 0` (docs/methods.md §4);
//! - [`grid`] and [`coupling`]: blob spreading and interpolation on a
//!   [`grid::UniformGrid`] with periodic and wall-clipped axes, and the
//!   particle–fluid exchange of one fluid step that both stages use
//!   ([`coupling::Exchange`]);
//! - [`mem`]: field-sized arrays on transparent huge pages (both solvers);
//! - [`cpu`]: the start-up check that this CPU has what the build uses.
//!
//! Particles are a structure of arrays ([`particles::Particles`]). Parallel
//! loops use rayon with fixed chunking and per-particle gathers, so results
//! are bitwise independent of the thread count.

pub mod agglomerate;
pub mod cluster;
pub mod contact;
pub mod cpu;
pub mod coupling;
pub mod domain;
pub mod fluid_force;
pub mod grid;
pub mod history;
pub mod integrate;
pub mod io;
pub mod mem;
pub mod neighbors;
pub mod particles;
pub mod relax;
pub mod rng;
pub mod weak_links;

/// The 3-vector used throughout.
pub type Vec3 = nalgebra::Vector3<f64>;

pub use contact::ContactModel;
pub use domain::Domain;
pub use fluid_force::FluidSample;
pub use integrate::DemSystem;
pub use particles::Particles;
