//! Stopping a long run cleanly on SIGTERM or SIGINT (what Slurm sends at a
//! job's time limit, and Ctrl-C).
//!
//! [`install`] once at the start of a binary. The first signal only sets a
//! flag: the time loops poll [`requested`] after every step, and on a
//! request finish the step, write the checkpoint and the run file (both
//! atomically), and return an "interrupted" error; the binary then exits
//! with [`INTERRUPTED`] and says how to resume. A second signal, while the
//! first is being handled, exits at once with the shell's status for that
//! signal (128 + its number: 130 for SIGINT, 143 for SIGTERM); the last
//! checkpoint stays intact because every write goes to a temporary name
//! first ([`data_schema::atomic`]).
//!
//! Exit statuses of the agglo binaries: 0 done, 1 failed, 2 bad input,
//! [`INTERRUPTED`] (75) stopped by a signal with a checkpoint to resume
//! from, 130 / 143 stopped at once by a second signal.
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};
use std::sync::{Arc, OnceLock};

/// Exit status of a run stopped by a signal after writing its checkpoint
/// (`EX_TEMPFAIL` of sysexits.h: rerunning the same command continues).
pub const INTERRUPTED: u8 = 75;

/// The signals handled: SIGTERM (Slurm's time limit, `kill`) and SIGINT (Ctrl-C).
pub const SIGNALS: [i32; 2] = [signal_hook::consts::SIGTERM, signal_hook::consts::SIGINT];

/// Set by the first signal (read by the immediate-exit handler of the second).
fn flag() -> &'static Arc<AtomicBool> {
    static FLAG: OnceLock<Arc<AtomicBool>> = OnceLock::new();
    FLAG.get_or_init(|| Arc::new(AtomicBool::new(false)))
}

/// The number of the first signal received (0: none).
fn which() -> &'static Arc<AtomicUsize> {
    static WHICH: OnceLock<Arc<AtomicUsize>> = OnceLock::new();
    WHICH.get_or_init(|| Arc::new(AtomicUsize::new(0)))
}

/// Install the handlers (once per process; later calls do nothing).
pub fn install() -> std::io::Result<()> {
    static DONE: OnceLock<Result<(), String>> = OnceLock::new();
    let r = DONE.get_or_init(|| {
        let go = || -> std::io::Result<()> {
            for sig in SIGNALS {
                // Order matters: the exit handler runs first and sees the
                // flag only when an earlier signal set it.
                signal_hook::flag::register_conditional_shutdown(sig, 128 + sig, Arc::clone(flag()))?;
                // The first signal's number, kept by the next one only if none was set.
                let w = Arc::clone(which());
                // SAFETY: the action only does an atomic compare-exchange (async-signal-safe).
                unsafe {
                    signal_hook::low_level::register(sig, move || {
                        let _ = w.compare_exchange(0, sig as usize, Ordering::SeqCst, Ordering::SeqCst);
                    })?;
                }
                signal_hook::flag::register(sig, Arc::clone(flag()))?;
            }
            Ok(())
        };
        go().map_err(|e| e.to_string())
    });
    r.clone().map_err(std::io::Error::other)
}

/// SIGPIPE to its default action, as in other command-line tools: output
/// piped into a reader that quits early (`pipeline list | head`) ends the
/// process quietly instead of panicking on the failed write (Rust ignores
/// SIGPIPE by default). Every agglo binary calls this first.
pub fn default_sigpipe() {
    // SAFETY: setting a signal's disposition to SIG_DFL before any threads start.
    unsafe {
        libc::signal(libc::SIGPIPE, libc::SIG_DFL);
    }
}

/// The signal that asked the run to stop, if one did.
pub fn requested() -> Option<Signal> {
    flag().load(Ordering::SeqCst).then(|| Signal(which().load(Ordering::SeqCst) as i32))
}

/// The command line that continues this process's run: its own arguments
/// without `--force`, with `flag` (e.g. `--resume`) added when given and
/// absent; shell-quoted where needed.
pub fn resume_command(flag: Option<&str>) -> String {
    let mut args: Vec<String> = std::env::args().filter(|a| a != "--force").collect();
    if let Some(f) = flag {
        if !args.iter().any(|a| a == f) {
            args.push(f.to_string());
        }
    }
    args.iter().map(|a| shell_quote(a)).collect::<Vec<_>>().join(" ")
}

/// `a` as one shell word.
fn shell_quote(a: &str) -> String {
    if !a.is_empty() && a.chars().all(|c| c.is_ascii_alphanumeric() || "-_./=:,+@%".contains(c)) {
        a.to_string()
    } else {
        format!("'{}'", a.replace('\'', "'\\''"))
    }
}

/// A received signal.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Signal(pub i32);

impl std::fmt::Display for Signal {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self.0 {
            signal_hook::consts::SIGTERM => write!(f, "SIGTERM"),
            signal_hook::consts::SIGINT => write!(f, "SIGINT"),
            0 => write!(f, "a stop request"),
            n => write!(f, "signal {n}"),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names_and_codes() {
        assert_eq!(Signal(signal_hook::consts::SIGTERM).to_string(), "SIGTERM");
        assert_eq!(Signal(signal_hook::consts::SIGINT).to_string(), "SIGINT");
        assert_eq!(128 + signal_hook::consts::SIGTERM, 143);
        assert_eq!(128 + signal_hook::consts::SIGINT, 130);
        assert_eq!(shell_quote("configs/a.json"), "configs/a.json");
        assert_eq!(shell_quote("my dir/x"), "'my dir/x'");
        assert_eq!(shell_quote("it's"), "'it'\\''s'");
        // Whole-process behaviour (first signal: clean stop, second: at
        // once) is tested through the binaries, where a signal cannot
        // disturb other tests: shear-collide/tests/signals.rs.
    }
}
