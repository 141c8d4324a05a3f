//! `shear-collide`: Stage 2: four-way coupled wall-bounded shear flow, single and pair agglomerate runs (METHODS.md §4).
//!
//! PLACEHOLDER: this stage is not implemented yet (issue 4). The binary exists so
//! the workspace layout of ARCHITECTURE.md is in place; it does no work.
use clap::Parser;

/// Stage 2: four-way coupled wall-bounded shear flow, single and pair agglomerate runs (METHODS.md §4).
///
/// NOT IMPLEMENTED YET (issue 4): this binary is a placeholder and exits with status 3.
#[derive(Parser)]
#[command(name = "shear-collide", version, about, long_about = None)]
struct Cli {}

fn main() {
    let _cli = Cli::parse();
    eprintln!("shear-collide: not implemented yet (issue 4); see README.md for what works today");
    std::process::exit(3);
}
