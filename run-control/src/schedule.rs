//! Schedules: when something that happens "every so often" in a time loop
//! is due — diagnostics, particle and field snapshots, checkpoints, the
//! blow-up check (the Oceananigans habit of ARCHITECTURE.md: a simulation's
//! outputs are callbacks on schedules, so its time loop stays a few lines).
//!
//! Both stages drive their callbacks with these; a schedule's state (the
//! next due time) is part of a checkpoint ([`Schedule::next_time`],
//! [`Schedule::resume_at`]) so that a resumed run is due at the same steps.

/// When a callback is due.
#[derive(Clone, Debug, PartialEq)]
pub enum Schedule {
    /// Every `every` of simulated time from `next` on: due at the first
    /// step with `t + tol ≥ next`; `next` then advances by `every` (and
    /// keeps advancing past `t`, so a step longer than `every` fires once,
    /// not once per missed interval).
    TimeInterval { every: f64, next: f64, tol: f64 },
    /// Every `every` steps (steps `every`, `2 every`, …; never at step 0).
    /// `every = 0`: never.
    StepInterval { every: u64 },
    /// At the listed times: due at a step whose time is within `half_window`
    /// of one of them (typically Δt/2 for a fixed Δt).
    Times { times: Vec<f64>, half_window: f64 },
    /// At every step.
    EveryStep,
}

impl Schedule {
    /// A time interval starting at `start`, due when `t` is within `tol` of
    /// (or past) the next time.
    pub fn every_time(every: f64, start: f64, tol: f64) -> Self {
        assert!(every > 0.0 && every.is_finite(), "time interval must be positive");
        Schedule::TimeInterval { every, next: start, tol }
    }

    /// Every `every` steps (0: never).
    pub fn every_steps(every: u64) -> Self {
        Schedule::StepInterval { every }
    }

    /// At the listed times, each matched within `half_window`.
    pub fn at_times(times: &[f64], half_window: f64) -> Self {
        Schedule::Times { times: times.to_vec(), half_window }
    }

    /// Whether the callback is due at this time and step; a due time
    /// interval advances to its next time (past `time`).
    pub fn due(&mut self, time: f64, step: u64) -> bool {
        match self {
            Schedule::TimeInterval { every, next, tol } => {
                if time + *tol < *next {
                    return false;
                }
                *next += *every;
                while *next <= time {
                    *next += *every;
                }
                true
            }
            Schedule::StepInterval { every } => *every > 0 && step > 0 && step % *every == 0,
            Schedule::Times { times, half_window } => times.iter().any(|t| (time - t).abs() < *half_window),
            Schedule::EveryStep => true,
        }
    }

    /// The listed times matched at `time` (a [`Schedule::Times`] may match
    /// more than one; other schedules match none).
    pub fn matched_times(&self, time: f64) -> Vec<f64> {
        match self {
            Schedule::Times { times, half_window } => times.iter().copied().filter(|t| (time - t).abs() < *half_window).collect(),
            _ => Vec::new(),
        }
    }

    /// The next due time of a time interval (what a checkpoint stores).
    pub fn next_time(&self) -> Option<f64> {
        match self {
            Schedule::TimeInterval { next, .. } => Some(*next),
            _ => None,
        }
    }

    /// Continue a time interval from a checkpointed next time.
    pub fn resume_at(&mut self, t: f64) {
        if let Schedule::TimeInterval { next, .. } = self {
            *next = t;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_time_interval_fires_once_per_interval_at_a_fixed_step() {
        let dt = 0.005;
        let mut s = Schedule::every_time(0.25, 0.0, 1e-9 * dt);
        let fired: Vec<u64> = (0..=200u64).filter(|&k| s.due(k as f64 * dt, k)).collect();
        assert_eq!(fired, vec![0, 50, 100, 150, 200]);
        assert_eq!(s.next_time(), Some(1.25));
    }

    #[test]
    fn a_time_interval_catches_up_after_a_long_step_and_resumes() {
        let mut s = Schedule::every_time(0.1, 1.0, 1e-9);
        assert!(!s.due(0.95, 1));
        assert!(s.due(1.0, 2));
        assert!(!s.due(1.05, 3));
        // One step over three intervals: due once, next after it.
        assert!(s.due(1.37, 4));
        assert!((s.next_time().unwrap() - 1.4).abs() < 1e-12);
        let mut r = Schedule::every_time(0.1, 0.0, 1e-9);
        r.resume_at(s.next_time().unwrap());
        assert_eq!(r, s);
    }

    #[test]
    fn step_intervals_and_listed_times() {
        let mut s = Schedule::every_steps(3);
        let fired: Vec<u64> = (0..10).filter(|&k| s.due(0.0, k)).collect();
        assert_eq!(fired, vec![3, 6, 9]);
        let mut never = Schedule::every_steps(0);
        assert!((0..10).all(|k| !never.due(0.0, k)));
        let dt = 0.005;
        let mut f = Schedule::at_times(&[0.0, 6.0, 6.0], 0.5 * dt);
        let fired: Vec<u64> = (0..=1300u64).filter(|&k| f.due(k as f64 * dt, k)).collect();
        assert_eq!(fired, vec![0, 1200]);
        assert_eq!(f.matched_times(1200.0 * dt), vec![6.0, 6.0]);
        assert!(Schedule::EveryStep.due(1.0, 7));
    }
}
