//! `shear-collide`: stage 2 of agglo — one agglomerate (`single`) or two
//! colliding copies (`pair`) in the wall-bounded shear flow, four-way
//! coupled (docs/methods.md §3, §4).
//!
//! Exit status: 0 success, 1 failure during the run (blow-up, I/O),
//! 2 bad arguments or input files, 75 stopped by SIGTERM/SIGINT after
//! writing the checkpoint (rerun with `--resume`), 130/143 stopped at once
//! by a second signal ([`run_control::stop`]).
mod cli;

use clap::Parser;
use cli::{Cli, Control, Job};
use run_control::progress::Progress;
use shear_collide::case::{run_case, CaseRun, Monitor};
use shear_collide::run::{ensure_dir, RunConfig, RunError, Simulation};
use std::process::ExitCode;

fn main() -> ExitCode {
    run_control::stop::default_sigpipe();
    dem::cpu::require("shear-collide");
    let cli = Cli::parse();
    if let Err(e) = run_control::stop::install() {
        eprintln!("shear-collide: cannot install the SIGTERM/SIGINT handlers ({e})");
        return ExitCode::from(1);
    }
    match cli.job() {
        Ok(Job::VoidFraction { agglomerate, grid, blob_radius }) => match shear_collide::run::void_fraction_of(&agglomerate, grid, &blob_radius) {
            Ok(rows) => {
                println!("{}: ε = 1 − c at the particles, grid {grid}³", agglomerate.display());
                println!("blob_radius/Δx  eps_min  eps_mean");
                for (r, e) in rows {
                    println!("{r:>14}  {:.4}   {:.4}", e.min, e.mean);
                }
                ExitCode::SUCCESS
            }
            Err(e) => {
                eprintln!("shear-collide: {e}");
                ExitCode::from(2)
            }
        },
        Ok(Job::Run(cfg, control)) => run(cfg, control),
        Err(e) => {
            eprintln!("shear-collide: {e}");
            ExitCode::from(2)
        }
    }
}

/// One run in its output folder, which this process holds (refused, naming
/// the holder, exit 2), refusing to overwrite an earlier run without
/// `--resume` or `--force`.
fn run(cfg: RunConfig, control: Control) -> ExitCode {
    if let Err(e) = ensure_dir(&cfg.out) {
        eprintln!("shear-collide: {e}");
        return ExitCode::from(1);
    }
    let _lock = match run_control::lock::FolderLock::acquire(&cfg.out, &format!("shear-collide {} {}", cfg.kind, cfg.case)) {
        Ok(l) => {
            if let Some(n) = &l.note {
                eprintln!("shear-collide: {n}");
            }
            l
        }
        Err(e) => {
            eprintln!("shear-collide: {e}");
            return ExitCode::from(2);
        }
    };
    if !control.resume && !control.force && (cfg.out.join("run.h5").exists() || cfg.out.join("checkpoint.h5").exists()) {
        eprintln!("shear-collide: {} already holds a run; use --resume to continue it or --force to start over", cfg.out.display());
        return ExitCode::from(2);
    }
    let mut monitor = Terminal::default();
    let run = match run_case(cfg, control.resume, control.checkpoint_every, &mut monitor) {
        Ok(r) => r,
        Err(e) => {
            eprintln!("shear-collide: {e}");
            return ExitCode::from(2);
        }
    };
    let seconds = monitor.progress.as_ref().map_or(run.seconds, |p| p.elapsed());
    match run {
        CaseRun { result: Ok(()), written: Ok(p), last_step, .. } => {
            eprintln!("wrote {} ({last_step} steps in {seconds:.1} s)", p.display());
            ExitCode::SUCCESS
        }
        CaseRun { result: Err(e @ RunError::Interrupted { .. }), checkpoint, .. } => {
            eprintln!("shear-collide: {e} ({seconds:.1} s after the start)");
            let at = checkpoint.map(|p| p.display().to_string()).unwrap_or_default();
            eprintln!("shear-collide: checkpoint {at}; continue with:\n  {}", run_control::stop::resume_command(Some("--resume")));
            ExitCode::from(e.exit_code())
        }
        CaseRun { result: Err(e), written, checkpoint, .. } => {
            eprintln!("shear-collide: {e}");
            if let Ok(p) = written {
                eprintln!("shear-collide: the diagnostics up to the failure are in {} (finished = 0)", p.display());
            }
            if let (false, Some(c)) = (matches!(e, RunError::Input(_)), checkpoint) {
                eprintln!("shear-collide: the last good checkpoint is {}; rerun with --resume after fixing the cause", c.display());
            }
            ExitCode::from(1)
        }
        CaseRun { result: Ok(()), written: Err(e), .. } => {
            eprintln!("shear-collide: {e}");
            ExitCode::from(1)
        }
    }
}

/// The run's set-up on stderr, then a progress bar on a terminal, else a
/// line every 10 s ([`run_control::progress`]).
#[derive(Default)]
struct Terminal {
    progress: Option<Progress>,
    step0: u64,
}

impl Monitor for Terminal {
    fn started(&mut self, sim: &Simulation) {
        let d = sim.dem.model.material.diameter;
        if let Some(r) = sim.initial_state() {
            eprintln!("shear-collide: {}", r.describe(d));
        }
        eprintln!(
            "shear-collide {}: {} particles, Rg0/d = {:.3}, γ = {:.5} (Ad {:.1} on its own Rg0){}, grid {}³, blob radius {:.3} Δx, {} collision sub-steps per fluid step; secondary forces: {}",
            sim.record.info.kind,
            sim.dem.len(),
            sim.rg0 / d,
            sim.gamma,
            sim.ad_own(),
            // Pair runs, and only they, have a ballistic pass.
            sim.ballistic.map(|b| format!(", X0 = {:.3} ({})", sim.x0, b.describe(d))).unwrap_or_default(),
            sim.cfg.grid,
            sim.cfg.blob_radius_dx(),
            sim.n_sub(),
            sim.cfg.forces.describe()
        );
        self.step0 = sim.flow.step;
        let p = Progress::start(((sim.cfg.t_end / sim.cfg.flow.dt).round()) as u64, "{bar:40} t = {msg} [{elapsed_precise} < {eta_precise}, {per_sec}]");
        if let Some(b) = p.bar() {
            // A resumed run starts where it stopped (rate and ETA from this process's steps).
            b.set_position(sim.flow.step);
            b.reset_eta();
        }
        self.progress = Some(p);
    }

    fn step(&mut self, s: &Simulation) {
        let Some(p) = &mut self.progress else { return };
        let (t, t_end) = (s.flow.time, s.cfg.t_end);
        if let Some(b) = p.bar() {
            b.set_position(s.flow.step);
            b.set_message(format!("{t:.3}/{t_end}"));
        } else if p.line_due() {
            // Steps of this process (a resumed run starts past 0).
            let rate = (s.flow.step - self.step0) as f64 / p.elapsed();
            let eta = (t_end - t) / s.cfg.flow.dt / rate.max(1e-12);
            eprintln!("  t = {t:.3}/{t_end}  step {}  {rate:.2} steps/s  ETA {eta:.0} s", s.flow.step);
        }
    }

    fn finished(&mut self, _: &Simulation) {
        if let Some(p) = &self.progress {
            p.finish();
        }
    }
}
