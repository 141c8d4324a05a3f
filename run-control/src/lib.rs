//! What drives any agglo run, apart from its physics:
//!
//! - [`schedule`]: when the time loops' callbacks (diagnostics, snapshots,
//!   field files, checkpoints, the blow-up check) are due, shared by both
//!   stages;
//! - [`stop`]: stopping a long run cleanly on SIGTERM or SIGINT, and the
//!   exit statuses of the agglo binaries;
//! - [`lock`]: one process per output folder;
//! - [`progress`]: a run's progress on stderr, a bar on a terminal and log
//!   lines otherwise;
//! - [`stage`]: the time loop, written once over the [`stage::Stage`] trait
//!   (step, callbacks, checkpoint on a stop request, restore from it).
//!
//! It sits between the file formats (`data-schema`, whose atomic writes a
//! lock uses to clear a dead holder's temporaries) and the particles and
//! stages that use it.
pub mod lock;
pub mod progress;
pub mod schedule;
pub mod stage;
pub mod stop;
