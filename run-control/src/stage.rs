//! The time loop both stages run through, written once over the [`Stage`]
//! trait: a stage says how to take one step, which callbacks are due after
//! it (diagnostics, outputs, the scheduled checkpoint), how to write its
//! checkpoint now and how to continue from it; [`run`] drives it to its
//! end, shows progress after every step, and on a stop request
//! ([`crate::stop`]: SIGTERM, SIGINT) writes the checkpoint and returns the
//! stage's "interrupted" error.
//!
//! ```text
//! begin                       (e.g. the callbacks at t = 0 of a fresh run)
//! while !done:
//!     advance                 one time step
//!     after_step              the due callbacks, the scheduled checkpoint among them
//!     progress(stage)
//!     stop requested?  →  write_checkpoint, Err(interrupted(signal))
//! end                         (e.g. the last state recorded)
//! ```
//!
//! A run is started new or from its checkpoint by [`start`], which calls
//! the stage's [`Stage::restore`] on `resume`.
use crate::stop::Signal;

/// A time-stepping stage driven by [`run`].
pub trait Stage: Sized {
    /// What [`Stage::restore`] needs to continue a run from its checkpoint.
    type Config;
    /// A failed step, callback or write; also how a stop request ends a run.
    type Error;

    /// Whether the loop ends before another step (the end time reached, or a
    /// stop rule of the stage fired).
    fn done(&self) -> bool;
    /// One time step.
    fn advance(&mut self) -> Result<(), Self::Error>;
    /// The callbacks due at the current time and step, in the stage's fixed
    /// order (the scheduled checkpoint among them).
    fn after_step(&mut self) -> Result<(), Self::Error>;
    /// Write the checkpoint now (atomically), with what the stage writes
    /// beside it.
    fn write_checkpoint(&mut self) -> Result<(), Self::Error>;
    /// The error a stop request by `signal` ends the run with, after the
    /// checkpoint was written.
    fn interrupted(&self, signal: Signal) -> Self::Error;
    /// Continue a run from its checkpoint, written by the same configuration.
    fn restore(cfg: Self::Config) -> Result<Self, Self::Error>;
    /// Before the first step of this process (default: nothing).
    fn begin(&mut self) -> Result<(), Self::Error> {
        Ok(())
    }
    /// After the last step, when the loop ended at [`Stage::done`] (default:
    /// nothing).
    fn end(&mut self) -> Result<(), Self::Error> {
        Ok(())
    }
}

/// A stage set up new by `fresh`, or on `resume` from its checkpoint
/// ([`Stage::restore`]).
pub fn start<S: Stage>(cfg: S::Config, resume: bool, fresh: impl FnOnce(S::Config) -> Result<S, S::Error>) -> Result<S, S::Error> {
    if resume {
        S::restore(cfg)
    } else {
        fresh(cfg)
    }
}

/// Run `stage` to its end: [`Stage::begin`], then step, callbacks and
/// `progress` until [`Stage::done`], then [`Stage::end`]. After each step a
/// stop request ([`crate::stop::requested`]) writes the checkpoint and
/// returns [`Stage::interrupted`]. The first error ends the run.
pub fn run<S: Stage>(stage: &mut S, progress: impl FnMut(&S)) -> Result<(), S::Error> {
    run_with_stop(stage, progress, crate::stop::requested)
}

/// [`run`] with the stop request polled from `stop` (for tests).
pub fn run_with_stop<S: Stage>(stage: &mut S, mut progress: impl FnMut(&S), stop: impl Fn() -> Option<Signal>) -> Result<(), S::Error> {
    stage.begin()?;
    while !stage.done() {
        stage.advance()?;
        stage.after_step()?;
        progress(stage);
        if let Some(signal) = stop() {
            stage.write_checkpoint()?;
            return Err(stage.interrupted(signal));
        }
    }
    stage.end()
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::cell::Cell;

    /// A counter that steps to `end`, logging what the loop calls; its
    /// "checkpoint" is the step it was written at.
    #[derive(Debug, Default)]
    struct Counter {
        step: u64,
        end: u64,
        fail_at: Option<u64>,
        log: Vec<String>,
        checkpoint: Option<u64>,
    }

    impl Stage for Counter {
        type Config = (u64, u64);
        type Error = String;
        fn done(&self) -> bool {
            self.step >= self.end
        }
        fn advance(&mut self) -> Result<(), String> {
            if self.fail_at == Some(self.step + 1) {
                return Err(format!("blew up at step {}", self.step + 1));
            }
            self.step += 1;
            self.log.push(format!("step {}", self.step));
            Ok(())
        }
        fn after_step(&mut self) -> Result<(), String> {
            self.log.push(format!("callbacks {}", self.step));
            Ok(())
        }
        fn write_checkpoint(&mut self) -> Result<(), String> {
            self.checkpoint = Some(self.step);
            self.log.push(format!("checkpoint {}", self.step));
            Ok(())
        }
        fn interrupted(&self, signal: Signal) -> String {
            format!("stopped by {signal} at step {}", self.step)
        }
        fn restore((step, end): (u64, u64)) -> Result<Self, String> {
            Ok(Counter { step, end, log: vec![format!("restored at {step}")], ..Default::default() })
        }
        fn begin(&mut self) -> Result<(), String> {
            self.log.push(format!("begin {}", self.step));
            Ok(())
        }
        fn end(&mut self) -> Result<(), String> {
            self.log.push(format!("end {}", self.step));
            Ok(())
        }
    }

    fn fresh((step, end): (u64, u64)) -> Result<Counter, String> {
        Ok(Counter { step, end, ..Default::default() })
    }

    #[test]
    fn steps_to_the_end_in_order() {
        let mut c = start((0, 3), false, fresh).unwrap();
        let mut seen = vec![];
        run_with_stop(&mut c, |s| seen.push(s.step), || None).unwrap();
        assert_eq!(seen, [1, 2, 3]);
        assert_eq!(c.log, ["begin 0", "step 1", "callbacks 1", "step 2", "callbacks 2", "step 3", "callbacks 3", "end 3"]);
        assert_eq!(c.checkpoint, None);
    }

    #[test]
    fn a_stop_request_writes_the_checkpoint_and_ends_the_run() {
        let mut c = start((0, 10), false, fresh).unwrap();
        let polls = Cell::new(0);
        let stop = || {
            polls.set(polls.get() + 1);
            (polls.get() == 2).then_some(Signal(15))
        };
        let r = run_with_stop(&mut c, |_| {}, stop);
        assert_eq!(r, Err("stopped by SIGTERM at step 2".to_string()));
        assert_eq!(c.checkpoint, Some(2));
        // The stop is seen after the step's callbacks and progress; `end` is not called.
        assert_eq!(c.log.last().map(String::as_str), Some("checkpoint 2"));
        assert!(!c.log.iter().any(|l| l.starts_with("end")));
    }

    #[test]
    fn resume_continues_where_the_checkpoint_left() {
        let mut c = start((7, 9), true, fresh).unwrap();
        run_with_stop(&mut c, |_| {}, || None).unwrap();
        assert_eq!(c.log, ["restored at 7", "begin 7", "step 8", "callbacks 8", "step 9", "callbacks 9", "end 9"]);
    }

    #[test]
    fn the_first_error_ends_the_run() {
        let mut c = Counter { end: 5, fail_at: Some(3), ..Default::default() };
        let r = run_with_stop(&mut c, |_| {}, || None);
        assert_eq!(r, Err("blew up at step 3".to_string()));
        assert_eq!(c.step, 2);
        assert!(!c.log.iter().any(|l| l.starts_with("end")));
    }

    #[test]
    fn a_finished_run_takes_no_step() {
        let mut c = Counter { step: 4, end: 4, ..Default::default() };
        run_with_stop(&mut c, |_| panic!("no step, no progress"), || Some(Signal(2))).unwrap();
        assert_eq!(c.log, ["begin 4", "end 4"]);
    }
}
