//! Issue #20 item 1: SIGTERM and SIGINT stop a run cleanly — the step ends,
//! the checkpoint and the run file are written, the exit status is 75 and
//! the message says how to resume — and the resumed run equals an
//! uninterrupted one. A second signal stops at once (status 128 + signal)
//! and the last checkpoint stays good: resuming from it also gives the
//! uninterrupted run.
mod common;
use common::{agglomerate, shear_collide, tmp};
use data_schema::{Checkpoint, RunFile};
use std::path::Path;
use std::process::{Child, Stdio};
use std::time::{Duration, Instant};

/// A pair run of the test agglomerate on `grid`³ to t = 1.5 (300 steps),
/// a checkpoint every 20 steps.
fn args<'a>(agg: &'a Path, out: &'a Path, grid: &'a str) -> Vec<&'a str> {
    vec!["pair", "--agglomerate", agg.to_str().unwrap(), "--ad", "300", "--da-over-rg0", "0.5", "--grid", grid, "--t-end", "1.5", "--checkpoint-every", "20", "--out", out.to_str().unwrap()]
}

/// The run file with its recorded configuration blanked (it names the output folder).
fn run_file(out: &Path) -> RunFile {
    let mut r = RunFile::read(&out.join("run.h5")).unwrap();
    r.info.config.clear();
    r
}

fn reference(agg: &Path, dir: &Path, grid: &str) -> RunFile {
    let out = dir.join("reference");
    let o = shear_collide().args(args(agg, &out, grid)).output().unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    run_file(&out)
}

/// Start the run and wait until it has written its first checkpoint.
fn start(agg: &Path, out: &Path, grid: &str) -> Child {
    let mut child = shear_collide().args(args(agg, out, grid)).stderr(Stdio::piped()).spawn().unwrap();
    let t0 = Instant::now();
    while !out.join("checkpoint.h5").exists() {
        assert!(t0.elapsed() < Duration::from_secs(120), "no checkpoint appeared");
        assert!(child.try_wait().unwrap().is_none(), "the run ended before its first checkpoint");
        std::thread::sleep(Duration::from_millis(2));
    }
    child
}

fn send(child: &Child, sig: i32) {
    // SAFETY: kill(2) on our own child's pid.
    assert_eq!(unsafe { libc::kill(child.id() as i32, sig) }, 0);
}

fn finish(child: Child) -> (Option<i32>, String) {
    let o = child.wait_with_output().unwrap();
    (o.status.code(), String::from_utf8_lossy(&o.stderr).into_owned())
}

fn resume(agg: &Path, out: &Path, grid: &str) {
    let o = shear_collide().args(args(agg, out, grid)).arg("--resume").output().unwrap();
    assert!(o.status.success(), "resume: {}", String::from_utf8_lossy(&o.stderr));
}

#[test]
fn a_signal_stops_the_run_at_a_checkpoint_and_the_resumed_run_equals_an_uninterrupted_one() {
    let dir = tmp("signals", "one");
    let agg = agglomerate(&dir);
    let reference = reference(&agg, &dir, "24");
    assert!(reference.finished);
    for (sig, name) in [(libc::SIGTERM, "SIGTERM"), (libc::SIGINT, "SIGINT")] {
        let out = dir.join(name);
        let child = start(&agg, &out, "24");
        let t0 = Instant::now();
        send(&child, sig);
        let (code, err) = finish(child);
        println!("{name} at 24³: exit {code:?} {:.1} ms after the signal", 1e3 * t0.elapsed().as_secs_f64());
        assert_eq!(code, Some(75), "{name}: {err}");
        assert!(err.contains(&format!("stopped by {name} at t = ")) && err.contains("continue with:") && err.contains("--resume"), "{name}: {err}");
        // Stopped where it was, not at a scheduled checkpoint: the run file
        // and the checkpoint hold the same, unfinished state.
        let partial = RunFile::read(&out.join("run.h5")).unwrap();
        assert!(!partial.finished, "{name}: the run finished before the signal; the test needs a longer run");
        let c = Checkpoint::read(&out.join("checkpoint.h5")).unwrap();
        let step = c.scalars["step"];
        assert!(step >= 20.0 && step < 300.0, "{name}: checkpoint at step {step}");
        assert!(!out.join(run_control::lock::LOCK_FILE).exists(), "{name}: the lock was not released");
        resume(&agg, &out, "24");
        assert!(run_file(&out) == reference, "{name}: the resumed run differs from the uninterrupted one");
    }
}

#[test]
fn a_second_signal_stops_at_once_and_the_last_checkpoint_stays_good() {
    let dir = tmp("signals", "two");
    let agg = agglomerate(&dir);
    let reference = reference(&agg, &dir, "32");
    let out = dir.join("twice");
    let child = start(&agg, &out, "32");
    // SIGTERM, then SIGINT while the first is handled (a step at 32³ takes
    // about 10 ms; two signals of one kind could merge into one).
    let t0 = Instant::now();
    send(&child, libc::SIGTERM);
    std::thread::sleep(Duration::from_millis(1));
    send(&child, libc::SIGINT);
    let (code, err) = finish(child);
    println!("SIGTERM + SIGINT at 32³: exit {code:?} {:.1} ms after the first signal", 1e3 * t0.elapsed().as_secs_f64());
    assert_eq!(code, Some(130), "{err}");
    assert!(!err.contains("continue with"), "the second signal must not wait for the clean stop: {err}");
    // The last complete checkpoint (a scheduled one, or the clean stop's if
    // it was done) reads, and resuming from it gives the uninterrupted run.
    let c = Checkpoint::read(&out.join("checkpoint.h5")).unwrap();
    assert!(c.scalars["step"] >= 20.0);
    resume(&agg, &out, "32");
    assert!(run_file(&out) == reference, "the run resumed after an immediate stop differs from the uninterrupted one");
    // A write the second signal cut off left a temporary at most; the resumed run removed it.
    let left: Vec<_> = std::fs::read_dir(&out).unwrap().flatten().map(|e| e.file_name().to_string_lossy().into_owned()).filter(|n| n.contains(".tmp-")).collect();
    assert!(left.is_empty(), "temporaries left: {left:?}");
}
