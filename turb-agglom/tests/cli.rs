//! `turb-agglom` command line: help texts, and exit codes for bad arguments
//! (2) and impossible requests (1).
use std::process::Command;

fn run(args: &[&str]) -> (i32, String) {
    let out = Command::new(env!("CARGO_BIN_EXE_turb-agglom")).args(args).output().unwrap();
    (out.status.code().unwrap_or(-1), String::from_utf8_lossy(&out.stderr).into_owned() + &String::from_utf8_lossy(&out.stdout))
}

#[test]
fn help_and_exit_codes() {
    for sub in [vec!["--help"], vec!["synth", "--help"], vec!["run", "--help"], vec!["spinup", "--help"], vec!["grow", "--help"], vec!["export", "--help"], vec!["default-config"]] {
        assert_eq!(run(&sub).0, 0, "{sub:?}");
    }
    let out = std::env::temp_dir().join(format!("agglo-synth-cli-{}.h5", std::process::id()));
    let o = out.to_str().unwrap();
    assert_eq!(run(&["synth", "--n", "1", "--df", "2", "--kf", "1", "--out", o]).0, 2);
    assert_eq!(run(&["synth", "--n", "100", "--df", "2", "--out", o]).0, 2, "needs --kf or --rg-over-d");
    let (code, text) = run(&["synth", "--n", "500", "--df", "1.2", "--kf", "0.3", "--out", o]);
    assert_eq!(code, 1);
    assert!(text.contains("raise k_f or d_f"), "{text}");
    let (code, text) = run(&["synth", "--n", "40", "--df", "2", "--kf", "1.3", "--out", o]);
    assert_eq!(code, 0, "{text}");
    assert!(data_schema::AgglomerateFile::read(&out).is_ok());
    // The default is a tree: every contact a bridge, nothing held by exactly two.
    assert!(text.contains("pieces held by one contact: 1 ×") && text.contains("; by two: none"), "{text}");
    // Closed loops: the coordination asked for, or exit 1 naming the limit, or 2 for a bad value.
    let (code, text) = run(&["synth", "--n", "328", "--df", "2.12", "--rg-over-d", "4.81", "--coordination", "3.9", "--out", o]);
    assert_eq!(code, 0, "{text}");
    assert_eq!(data_schema::AgglomerateFile::read(&out).unwrap().contacts.len(), 640, "round(3.9 × 328 / 2) contacts: {text}");
    let (code, text) = run(&["synth", "--n", "328", "--df", "1.8", "--kf", "1.3", "--coordination", "5.5", "--out", o]);
    assert_eq!(code, 1, "{text}");
    assert!(text.contains("lower the coordination"), "{text}");
    assert_eq!(run(&["synth", "--n", "328", "--df", "1.8", "--kf", "1.3", "--coordination", "7", "--out", o]).0, 2);
    // Stage 1: bad overrides are refused before any work (status 2).
    let dir = std::env::temp_dir().join(format!("agglo-turb-cli-{}", std::process::id()));
    let d = dir.to_str().unwrap();
    let (code, text) = run(&["run", "--grid", "15", "--out", d]);
    assert_eq!(code, 2, "{text}");
    assert!(text.contains("grid: expected an even number"), "{text}");
    assert!(!dir.exists(), "nothing written");
}

#[test]
fn a_stage1_folder_in_use_is_refused_with_the_holder_named() {
    let dir = std::env::temp_dir().join(format!("agglo-turb-lock-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    let mut holder = Command::new("sleep").arg("30").spawn().unwrap();
    let h = run_control::lock::Holder { pid: holder.id(), host: run_control::lock::host_name(), started: "2026-12-18 11:00 UTC".into(), what: "turb-agglom run".into() };
    std::fs::write(dir.join(run_control::lock::LOCK_FILE), serde_json::to_string(&h).unwrap()).unwrap();
    let (code, text) = run(&["run", "--grid", "16", "--out", dir.to_str().unwrap()]);
    holder.kill().unwrap();
    holder.wait().unwrap();
    assert_eq!(code, 2, "{text}");
    assert!(text.contains(&format!("in use by turb-agglom run (pid {}", holder.id())), "{text}");
    assert_eq!(std::fs::read_dir(&dir).unwrap().count(), 1, "nothing written beside the lock");
}
