//! Issue #20 item 4: damaged input files — seeded random byte flips and
//! truncations of valid agglomerate, run and checkpoint files — never crash
//! `shear-collide`: it either reads what is still a valid file (a flipped
//! byte in unused space or in a value) or exits with status 2 naming the
//! file, and writes nothing beside what it was given.
mod common;
use common::{agglomerate, shear_collide};
use std::path::{Path, PathBuf};

fn tmp(name: &str) -> PathBuf {
    common::tmp("corrupt", name)
}

/// Tally of the outcomes.
#[derive(Default, Debug)]
struct Tally {
    read: usize,
    refused: usize,
}

fn check(out: &std::process::Output, file: &Path, what: &str, ok_codes: &[i32], t: &mut Tally) {
    let err = String::from_utf8_lossy(&out.stderr);
    match out.status.code() {
        Some(2) => {
            assert!(err.contains(file.to_str().unwrap()), "{what}: exit 2 without the file named: {err}");
            t.refused += 1;
        }
        Some(c) if ok_codes.contains(&c) => t.read += 1,
        other => panic!("{what}: status {other:?} (a crash or a panic): {err}"),
    }
}

#[test]
fn damaged_agglomerate_files_are_read_or_refused_naming_the_file() {
    let dir = tmp("agg");
    let good = agglomerate(&dir);
    let bytes = std::fs::read(&good).unwrap();
    let bad = dir.join("bad.h5");
    let mut t = Tally::default();
    for k in 0..120 {
        std::fs::write(&bad, dem::rng::damage(&bytes, k)).unwrap();
        let out = shear_collide().args(["void-fraction", "--agglomerate", bad.to_str().unwrap(), "--grid", "16", "--blob-radius", "1"]).output().unwrap();
        check(&out, &bad, &format!("damage {k}"), &[0], &mut t);
    }
    println!("agglomerate file: 120 damaged copies ({} bytes): {} still valid, {} refused with status 2", bytes.len(), t.read, t.refused);
    assert!(t.refused >= 60, "every truncation at least is refused: {t:?}");
    assert_eq!(std::fs::read_dir(&dir).unwrap().count(), 2, "nothing written");
}

#[test]
fn damaged_run_files_and_checkpoints_are_refused_on_resume_naming_the_file() {
    let dir = tmp("ckpt");
    let agg = agglomerate(&dir);
    let run_dir = dir.join("run");
    let args = |out: &Path| -> Vec<String> {
        ["single", "--ad", "500", "--grid", "16", "--t-end", "0.1", "--diag-every", "0.05", "--snapshot-every", "0.05", "--checkpoint-every", "10", "--agglomerate", agg.to_str().unwrap(), "--out", out.to_str().unwrap()].iter().map(|s| s.to_string()).collect()
    };
    // A run and its last checkpoint; resuming reads both (and, undamaged,
    // succeeds: the control).
    let o = shear_collide().args(args(&run_dir)).output().unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let (ckpt, run) = (std::fs::read(run_dir.join("checkpoint.h5")).unwrap(), std::fs::read(run_dir.join("run.h5")).unwrap());
    let o = shear_collide().args(args(&run_dir)).arg("--resume").output().unwrap();
    assert!(o.status.success(), "undamaged resume: {}", String::from_utf8_lossy(&o.stderr));
    let mut tallies = Vec::new();
    for (name, bytes) in [("checkpoint.h5", &ckpt), ("run.h5", &run)] {
        let mut t = Tally::default();
        for k in 0..40 {
            let d = dir.join(format!("{name}-{k}"));
            std::fs::create_dir_all(&d).unwrap();
            std::fs::write(d.join("checkpoint.h5"), &ckpt).unwrap();
            std::fs::write(d.join("run.h5"), &run).unwrap();
            let bad = d.join(name);
            std::fs::write(&bad, dem::rng::damage(bytes, k)).unwrap();
            let out = shear_collide().args(args(&d)).arg("--resume").output().unwrap();
            // Read: the run continues to its end (0), or a value it could not
            // check made it blow up (1, with the blow-up diagnostic).
            check(&out, &bad, &format!("{name}, damage {k}"), &[0, 1], &mut t);
            if out.status.code() == Some(2) {
                let left: Vec<_> = std::fs::read_dir(&d).unwrap().map(|e| e.unwrap().file_name().into_string().unwrap()).collect();
                assert!(left.len() == 2, "{name}, damage {k}: refused but wrote {left:?}");
            }
        }
        println!("{name}: 40 damaged copies ({} bytes) resumed: {} read, {} refused with status 2", bytes.len(), t.read, t.refused);
        assert!(t.refused >= 20, "{name}: every truncation at least is refused: {t:?}");
        tallies.push(t);
    }
}
