//! `pipeline`: The study runner: config -> stage runs, locally or as a Slurm array (METHODS.md §0).
//!
//! PLACEHOLDER: this stage is not implemented yet (issue 7). The binary exists so
//! the workspace layout of ARCHITECTURE.md is in place; it does no work.
use clap::Parser;

/// The study runner: config -> stage runs, locally or as a Slurm array (METHODS.md §0).
///
/// NOT IMPLEMENTED YET (issue 7): this binary is a placeholder and exits with status 3.
#[derive(Parser)]
#[command(name = "pipeline", version, about, long_about = None)]
struct Cli {}

fn main() {
    let _cli = Cli::parse();
    eprintln!("pipeline: not implemented yet (issue 7); see README.md for what works today");
    std::process::exit(3);
}
