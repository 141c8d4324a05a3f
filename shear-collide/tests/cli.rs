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
    let cases = concat!(env!("CARGO_MANIFEST_DIR"), "/../configs/cases.json");
    let (code, text) = run(&["case", "--id", "B.99", "--cases", cases, "--agglomerates", out, "--out", out]);
    assert_eq!(code, 2);
    assert!(text.contains("no case \"B.99\""), "{text}");
    let (code, text) = run(&["single", "--ad", "300", "--agglomerate", "x.h5", "--grid", "15", "--out", out]);
    assert_eq!(code, 2, "{text}");
}
