//! One stage-2 run driven from its start, or from its checkpoint, to its
//! end: the run control the `shear-collide` binary and `pipeline` share.
//! What each does around it (folder locks, refusing or clearing earlier
//! results, what it prints and writes beside the run) stays with the caller;
//! it watches the run through a [`Monitor`].
use crate::run::{RunConfig, RunError, Simulation};
use std::path::PathBuf;
use std::time::Instant;

/// What a caller sees of a run while it goes.
pub trait Monitor {
    /// The run is set up (made new or resumed from its checkpoint).
    fn started(&mut self, _sim: &Simulation) {}
    /// After each step and its callbacks.
    fn step(&mut self, _sim: &Simulation) {}
    /// The time loop has ended (finished, failed or interrupted), before
    /// the run file is written.
    fn finished(&mut self, _sim: &Simulation) {}
}

/// How a run that was set up ended.
#[derive(Debug)]
pub struct CaseRun {
    /// Steps taken by this process (a resumed run starts past 0).
    pub steps: u64,
    /// The step it ended at.
    pub last_step: u64,
    /// Wall seconds of this process, set-up included.
    pub seconds: f64,
    /// The time loop's result (`Err(RunError::Interrupted)` after a stop
    /// request, with the checkpoint written).
    pub result: Result<(), RunError>,
    /// Writing the run file, always attempted (a failed run's file says
    /// `finished = 0`).
    pub written: Result<PathBuf, RunError>,
    /// The checkpoint, if there is one.
    pub checkpoint: Option<PathBuf>,
}

/// Set the run of `cfg` up (`resume`: from the checkpoint in its output
/// folder, which must have been written by the same configuration), run it
/// to `t_end` with a checkpoint every `checkpoint_every` steps (0: none)
/// and write its run file. `Err`: it could not be set up.
pub fn run_case(cfg: RunConfig, resume: bool, checkpoint_every: u64, monitor: &mut dyn Monitor) -> Result<CaseRun, RunError> {
    let start = Instant::now();
    let mut sim = run_control::stage::start(cfg, resume, Simulation::new)?;
    monitor.started(&sim);
    let first = sim.flow.step;
    let result = sim.run(checkpoint_every, |s| monitor.step(s));
    monitor.finished(&sim);
    let written = sim.write_run_file();
    let checkpoint = Some(sim.checkpoint_path()).filter(|p| p.exists());
    Ok(CaseRun { steps: sim.flow.step - first, last_step: sim.flow.step, seconds: start.elapsed().as_secs_f64(), result, written, checkpoint })
}
