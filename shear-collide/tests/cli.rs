//! The command line: every subcommand has a help text (clap's debug checks
//! run in this build), and bad arguments exit with status 2 before any work.
use std::process::Command;

fn run(args: &[&str]) -> (i32, String) {
    let out = Command::new(env!("CARGO_BIN_EXE_shear-collide")).args(args).output().unwrap();
    (out.status.code().unwrap_or(-1), String::from_utf8_lossy(&out.stderr).into_owned() + &String::from_utf8_lossy(&out.stdout))
}

#[test]
fn help_for_every_subcommand() {
    for sub in [vec!["--help"], vec!["single", "--help"], vec!["pair", "--help"], vec!["case", "--help"]] {
        let (code, text) = run(&sub);
        assert_eq!(code, 0, "{sub:?}: {text}");
        assert!(text.contains("Usage"), "{sub:?}: {text}");
    }
}

#[test]
fn bad_arguments_exit_with_status_2_and_say_why() {
    let dir = std::env::temp_dir().join(format!("agglo-cli-{}", std::process::id()));
    let out = dir.to_str().unwrap();
    let (code, text) = run(&["single", "--out", out]);
    assert_eq!(code, 2);
    assert!(text.contains("--agglomerate is required"), "{text}");
    let (code, text) = run(&["single", "--agglomerate", "x.h5", "--out", out]);
    assert_eq!(code, 2);
    assert!(text.contains("--ad is required"), "{text}");
    let (code, text) = run(&["single", "--ad", "300", "--agglomerate", "/nonexistent.h5", "--out", out]);
    assert_eq!(code, 2);
    assert!(text.contains("/nonexistent.h5: /: file does not exist"), "{text}");
    let (code, text) = run(&["pair", "--ad", "300", "--agglomerate", "x.h5", "--da-over-rg0=-1", "--out", out]);
    assert_eq!(code, 2);
    assert!(text.contains("--da-over-rg0 must be > 0"), "{text}");
    let (code, text) = run(&["single", "--ad", "300", "--agglomerate", "x.h5", "--theta-crit", "0", "--out", out]);
    assert_eq!(code, 2);
    assert!(text.contains("--theta-crit must be in (0, π/2) rad, found 0"), "{text}");
    let cases = concat!(env!("CARGO_MANIFEST_DIR"), "/../configs/cases.json");
    let (code, text) = run(&["case", "--id", "B.99", "--cases", cases, "--agglomerates", out, "--out", out]);
    assert_eq!(code, 2);
    assert!(text.contains("no case \"B.99\""), "{text}");
    let (code, text) = run(&["single", "--ad", "300", "--agglomerate", "x.h5", "--grid", "15", "--out", out]);
    assert_eq!(code, 2, "{text}");
}

#[test]
fn a_second_process_on_the_same_output_folder_is_refused_with_the_holder_named() {
    let dir = std::env::temp_dir().join(format!("agglo-cli-lock-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    // A live holder on this host.
    let mut holder = Command::new("sleep").arg("30").spawn().unwrap();
    let h = run_control::lock::Holder { pid: holder.id(), host: run_control::lock::host_name(), started: "2026-12-18 11:00 UTC".into(), what: "shear-collide single A.4".into() };
    std::fs::write(dir.join(run_control::lock::LOCK_FILE), serde_json::to_string(&h).unwrap()).unwrap();
    let out = dir.to_str().unwrap();
    let (code, text) = run(&["single", "--ad", "300", "--agglomerate", "/nonexistent.h5", "--grid", "16", "--out", out]);
    assert_eq!(code, 2, "{text}");
    assert!(text.contains(&format!("pid {}", holder.id())) && text.contains("started 2026-12-18 11:00 UTC") && text.contains("in use by shear-collide single A.4"), "{text}");
    assert_eq!(std::fs::read_dir(&dir).unwrap().count(), 1, "nothing written beside the lock");
    // The holder dies: its lock is stale, taken over with a message (the run then fails on the missing file, status 2).
    holder.kill().unwrap();
    holder.wait().unwrap();
    let (code, text) = run(&["single", "--ad", "300", "--agglomerate", "/nonexistent.h5", "--grid", "16", "--out", out]);
    assert_eq!(code, 2, "{text}");
    assert!(text.contains("took over the lock of shear-collide single A.4") && text.contains("file does not exist"), "{text}");
    assert!(!dir.join(run_control::lock::LOCK_FILE).exists(), "released at exit");
}
