//! The study runner of agglo: one config → stage 1 → the study's cases →
//! tables, figures, field files and a report (docs/methods.md §0), locally with
//! `-j N` or as a Slurm job chain.
pub mod config;
pub mod config_doc;
pub mod report;
pub mod slurm;
pub mod study;

/// The embedded demo study (`pipeline demo`, `make demo`).
pub const DEMO_CONFIG: &str = include_str!("../../configs/demo.json");
