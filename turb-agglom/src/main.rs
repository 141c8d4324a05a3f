//! `turb-agglom`: Stage 1: forced isotropic turbulence that grows and exports fractal agglomerates (METHODS.md §2).
//!
//! PLACEHOLDER: this stage is not implemented yet (issue 5). The binary exists so
//! the workspace layout of ARCHITECTURE.md is in place; it does no work.
use clap::Parser;

/// Stage 1: forced isotropic turbulence that grows and exports fractal agglomerates (METHODS.md §2).
///
/// NOT IMPLEMENTED YET (issue 5): this binary is a placeholder and exits with status 3.
#[derive(Parser)]
#[command(name = "turb-agglom", version, about, long_about = None)]
struct Cli {}

fn main() {
    let _cli = Cli::parse();
    eprintln!("turb-agglom: not implemented yet (issue 5); see README.md for what works today");
    std::process::exit(3);
}
