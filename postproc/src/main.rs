//! `postproc`: Stage 3: outcome classification, diagnostics, figures and ParaView output (METHODS.md §5).
//!
//! PLACEHOLDER: this stage is not implemented yet (issue 6). The binary exists so
//! the workspace layout of ARCHITECTURE.md is in place; it does no work.
use clap::Parser;

/// Stage 3: outcome classification, diagnostics, figures and ParaView output (METHODS.md §5).
///
/// NOT IMPLEMENTED YET (issue 6): this binary is a placeholder and exits with status 3.
#[derive(Parser)]
#[command(name = "postproc", version, about, long_about = None)]
struct Cli {}

fn main() {
    let _cli = Cli::parse();
    eprintln!("postproc: not implemented yet (issue 6); see README.md for what works today");
    std::process::exit(3);
}
