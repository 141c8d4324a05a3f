//! Progress of a long run on stderr: a bar when stderr is a terminal, else
//! a line every so often (a log file or a batch job's output gets lines,
//! never a bar's control characters). The stage says what a line holds.
use indicatif::{ProgressBar, ProgressStyle};
use std::io::IsTerminal;
use std::time::Instant;

/// Seconds between log lines when stderr is not a terminal.
pub const LOG_INTERVAL: f64 = 10.0;

/// One phase of a run's progress.
pub struct Progress {
    bar: Option<ProgressBar>,
    start: Instant,
    last_line: Instant,
}

impl Progress {
    /// A phase of `len` units: a bar in the `indicatif` `template` when
    /// stderr is a terminal, else nothing until [`Progress::line_due`].
    pub fn start(len: u64, template: &str) -> Self {
        let bar = std::io::stderr().is_terminal().then(|| {
            let b = ProgressBar::new(len);
            b.set_style(ProgressStyle::with_template(template).unwrap_or_else(|_| ProgressStyle::default_bar()));
            b
        });
        Self { bar, start: Instant::now(), last_line: Instant::now() }
    }

    /// The bar, when stderr is a terminal.
    pub fn bar(&self) -> Option<&ProgressBar> {
        self.bar.as_ref()
    }

    /// Seconds since the phase started.
    pub fn elapsed(&self) -> f64 {
        self.start.elapsed().as_secs_f64()
    }

    /// Without a bar: whether a log line is due ([`LOG_INTERVAL`] since the
    /// last); if so, the next one is counted from now.
    pub fn line_due(&mut self) -> bool {
        if self.bar.is_some() || self.last_line.elapsed().as_secs_f64() <= LOG_INTERVAL {
            return false;
        }
        self.last_line = Instant::now();
        true
    }

    /// Print a line above the bar (or on stderr without one).
    pub fn println(&self, line: &str) {
        match &self.bar {
            Some(b) => b.println(line),
            None => eprintln!("{line}"),
        }
    }

    /// Clear the bar.
    pub fn finish(&self) {
        if let Some(b) = &self.bar {
            b.finish_and_clear();
        }
    }
}
