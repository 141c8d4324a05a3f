//! The study runner: config errors stop before any work (status 2, file,
//! field and problem named); finished cases are skipped and interrupted
//! ones resume to the same results; the Slurm scripts are valid, size the
//! array to the case count, and run locally give what `pipeline run` gives.
use data_schema::{AgglomerateFile, RunFile};
use std::path::{Path, PathBuf};
use std::process::{Command, Output};
use std::time::{Duration, Instant};

fn scratch(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("agglo-pipeline-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

fn cases_json() -> String {
    std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/../configs/cases.json")).unwrap()
}

/// A tiny study: one single and one pair case on small agglomerates, 16³.
fn tiny(t_end: f64, ckpt: u64) -> serde_json::Value {
    serde_json::json!({
        "name": "tiny",
        "cases": "cases.json",
        "select": ["A.1", "B.2"],
        "stage1": { "mode": "synthetic", "df": 2.27, "seed": 1,
                    "sizes": { "G1": { "N0": 30, "Rg0_over_d": 2.0 } } },
        "stage2": { "grid": 16, "t_end": t_end, "diag_every": 0.25, "snapshot_every": 0.5, "checkpoint_every": ckpt }
    })
}

fn write_config(dir: &Path, v: &serde_json::Value) -> PathBuf {
    std::fs::write(dir.join("cases.json"), cases_json()).unwrap();
    let p = dir.join("study.json");
    std::fs::write(&p, serde_json::to_string_pretty(v).unwrap()).unwrap();
    p
}

fn pipeline(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_pipeline")).args(args).env("HDF5_USE_FILE_LOCKING", "FALSE").output().unwrap()
}

fn text(o: &Output) -> String {
    format!("{}{}", String::from_utf8_lossy(&o.stdout), String::from_utf8_lossy(&o.stderr))
}

fn remove(v: &mut serde_json::Value, path: &[&str]) {
    let mut x = v;
    for p in &path[..path.len() - 1] {
        x = x.get_mut(*p).unwrap();
    }
    x.as_object_mut().unwrap().remove(path[path.len() - 1]).unwrap();
}

#[test]
fn config_errors_exit_2_before_any_work_and_name_the_field() {
    let d = scratch("config");
    let out = d.join("out");
    let o = out.to_str().unwrap();
    for field in [&["name"][..], &["cases"], &["stage1"], &["stage2"], &["stage1", "mode"], &["stage1", "df"], &["stage1", "seed"], &["stage2", "grid"], &["stage2", "t_end"]] {
        let mut v = tiny(1.0, 100);
        remove(&mut v, field);
        let cfg = write_config(&d, &v);
        let r = pipeline(&["run", "--config", cfg.to_str().unwrap(), "--out", o]);
        let t = text(&r);
        let last = field[field.len() - 1];
        assert_eq!(r.status.code(), Some(2), "{field:?}: {t}");
        assert!(t.contains(&format!("missing field `{last}`")) && t.contains("study.json"), "{field:?}: {t}");
        assert!(!out.exists(), "work started despite a bad config");
    }
    let bad: Vec<(&str, serde_json::Value, &str)> = vec![
        ("wrong type", serde_json::json!({"stage2": {"grid": "32"}}), "invalid type: string \"32\""),
        ("unknown field", serde_json::json!({"stage2": {"gird": 32}}), "unknown field `gird`"),
        ("unknown top-level field", serde_json::json!({"stage3": {}}), "unknown field `stage3`"),
        ("odd grid", serde_json::json!({"stage2": {"grid": 17}}), "stage2.grid: expected an even number"),
        ("bad select", serde_json::json!({"select": ["Z.9"]}), "select: \"Z.9\" matches no case"),
        ("mode", serde_json::json!({"stage1": {"mode": "magic"}}), "stage1.mode: expected \"synthetic\", \"turbulence\" or \"files\""),
        ("missing reference", serde_json::json!({"reference": "nowhere.json"}), "reference: "),
        ("forces", serde_json::json!({"stage2": {"forces": {"lift": true}}}), "unknown field `lift`"),
        ("coordination", serde_json::json!({"stage1": {"coordination": 6.5}}), "stage1.coordination: expected 0 < C < 6"),
        ("young", serde_json::json!({"stage2": {"young": -5e4}}), "stage2.young: expected a positive number, found -50000"),
        ("theta_crit", serde_json::json!({"stage2": {"theta_crit": 2.0}}), "stage2.theta_crit: expected an angle in (0, π/2) rad, found 2"),
        ("friction", serde_json::json!({"stage2": {"friction": -0.1}}), "stage2.friction: expected a number ≥ 0, found -0.1"),
        ("sliding_stiffness", serde_json::json!({"stage2": {"sliding_stiffness": "8Gb"}}), "unknown variant `8Gb`"),
        ("sampling", serde_json::json!({"stage2": {"sampling": "nearest"}}), "unknown variant `nearest`"),
    ];
    for (what, patch, expect) in bad {
        let mut v = tiny(1.0, 100);
        for (k, val) in patch.as_object().unwrap() {
            match (v.get_mut(k), val.as_object()) {
                (Some(target), Some(obj)) if target.is_object() => {
                    for (kk, vv) in obj {
                        target[kk] = vv.clone();
                    }
                }
                _ => v[k] = val.clone(),
            }
        }
        let cfg = write_config(&d, &v);
        let r = pipeline(&["run", "--config", cfg.to_str().unwrap(), "--out", o]);
        let t = text(&r);
        assert_eq!(r.status.code(), Some(2), "{what}: {t}");
        assert!(t.contains(expect) && t.contains("study.json"), "{what}: expected \"{expect}\" in: {t}");
        assert!(!out.exists(), "{what}: work started despite a bad config");
    }
}

/// Wait (polling) until `ready`, at most two minutes.
fn wait_until(ready: impl Fn() -> bool) {
    let t0 = Instant::now();
    while !ready() {
        assert!(t0.elapsed() < Duration::from_secs(120), "waited two minutes in vain");
        std::thread::sleep(Duration::from_millis(5));
    }
}

/// Send `sig` to a child process.
fn send(child: &std::process::Child, sig: i32) {
    // SAFETY: kill(2) on our own child's pid.
    assert_eq!(unsafe { libc::kill(child.id() as i32, sig) }, 0);
}

/// A case's run file; the recorded config names the output folder, so it is blanked for comparisons.
fn read_run(dir: &Path, case: &str) -> RunFile {
    let mut r = RunFile::read(&dir.join("cases").join(case).join("run.h5")).unwrap();
    r.info.config.clear();
    r
}

#[test]
fn finished_cases_are_skipped_and_an_interrupted_run_resumes_to_the_same_result() {
    let d = scratch("resume");
    let cfg = write_config(&d, &tiny(2.0, 40));
    let c = cfg.to_str().unwrap();
    // Reference: uninterrupted.
    let a = d.join("a");
    let r = pipeline(&["run", "--config", c, "--out", a.to_str().unwrap()]);
    assert_eq!(r.status.code(), Some(0), "{}", text(&r));
    assert!(a.join("report.html").exists() && a.join("report.md").exists());
    // Rerun: everything is recognised as done.
    let r = pipeline(&["run", "--config", c, "--out", a.to_str().unwrap()]);
    let t = text(&r);
    assert_eq!(r.status.code(), Some(0), "{t}");
    assert!(t.contains("case A.1: finished earlier, skipped") && t.contains("case B.2: finished earlier, skipped"), "{t}");
    // The case summaries as a campaign folder: every case current; a summary
    // of another configuration is stale, a deleted one missing (exit 1).
    let results = a.join("results/summaries");
    let camp = |r: &Path| pipeline(&["campaign", "--config", c, "--results", r.to_str().unwrap()]);
    let o = camp(&results);
    assert_eq!(o.status.code(), Some(0), "{}", text(&o));
    assert!(text(&o).contains("2 cases: 0 missing, 0 stale, 0 by another build, 2 current"), "{}", text(&o));
    let edited = d.join("edited");
    std::fs::create_dir_all(&edited).unwrap();
    let mut b2: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(results.join("B.2.json")).unwrap()).unwrap();
    b2["config"]["grid"] = 24.into();
    std::fs::write(edited.join("B.2.json"), b2.to_string()).unwrap();
    let o = camp(&edited);
    let t = text(&o);
    assert_eq!(o.status.code(), Some(1), "{t}");
    assert!(t.contains("A.1    missing") && t.contains("B.2    stale: ran with grid 24 (now 16)") && t.contains("1 missing, 1 stale"), "{t}");
    // Interrupted: kill the runner once the pair case has written a checkpoint.
    let b = d.join("b");
    let mut child = Command::new(env!("CARGO_BIN_EXE_pipeline")).args(["run", "--config", c, "--out", b.to_str().unwrap()]).env("HDF5_USE_FILE_LOCKING", "FALSE").stderr(std::process::Stdio::null()).spawn().unwrap();
    let ckpt = b.join("cases").join("B.2").join("checkpoint.h5");
    wait_until(|| ckpt.exists());
    child.kill().unwrap();
    child.wait().unwrap();
    assert!(ckpt.exists(), "no checkpoint appeared");
    assert!(!RunFile::read(&b.join("cases/B.2/run.h5")).is_ok_and(|r| r.finished), "the pair case finished before the interruption: the test needs a later kill");
    let r = pipeline(&["run", "--config", c, "--out", b.to_str().unwrap()]);
    let t = text(&r);
    assert_eq!(r.status.code(), Some(0), "{t}");
    assert!(t.contains("case B.2 (pair, G1, Ad = 666, D_a/Rg0 = 0.52): resuming"), "{t}");
    for case in ["A.1", "B.2"] {
        assert!(read_run(&a, case) == read_run(&b, case), "{case}: resumed run differs from the uninterrupted one");
    }
    assert_eq!(std::fs::read_to_string(a.join("results/pair_runs.csv")).unwrap(), std::fs::read_to_string(b.join("results/pair_runs.csv")).unwrap());
    // SIGTERM (#20 item 1), two cases side by side: the running cases write
    // their checkpoints, nothing else starts, exit 75 with the command that
    // continues; rerunning it gives the uninterrupted results.
    let c3 = d.join("c");
    let child = Command::new(env!("CARGO_BIN_EXE_pipeline")).args(["run", "-j", "2", "--config", c, "--out", c3.to_str().unwrap()]).env("HDF5_USE_FILE_LOCKING", "FALSE").stderr(std::process::Stdio::piped()).spawn().unwrap();
    let ckpt = c3.join("cases").join("B.2").join("checkpoint.h5");
    wait_until(|| ckpt.exists());
    send(&child, libc::SIGTERM);
    let o = child.wait_with_output().unwrap();
    let t = text(&o);
    assert_eq!(o.status.code(), Some(75), "{t}");
    assert!(t.contains("case B.2: stopped by SIGTERM after") && t.contains("pipeline: stopped by SIGTERM") && t.contains("continue with:") && t.contains(" run -j 2 --config "), "{t}");
    assert!(!c3.join("report.md").exists(), "no report from an interrupted study");
    assert!(!RunFile::read(&c3.join("cases/B.2/run.h5")).unwrap().finished);
    // `pipeline list` says how far it got (and that nobody runs it now).
    let l = pipeline(&["list", "--config", c, "--out", c3.to_str().unwrap()]);
    let lt = text(&l);
    let b2 = lt.lines().find(|l| l.contains("B.2")).unwrap();
    assert!(b2.contains("Interrupted at t = ") && b2.ends_with("of 2") && !b2.contains("running"), "{lt}");
    let r = pipeline(&["run", "-j", "2", "--config", c, "--out", c3.to_str().unwrap()]);
    assert_eq!(r.status.code(), Some(0), "{}", text(&r));
    for case in ["A.1", "B.2"] {
        assert!(read_run(&a, case) == read_run(&c3, case), "{case}: the run resumed after SIGTERM differs from the uninterrupted one");
    }
    // The wall time adds up over the two processes: all 400 steps counted.
    let timing: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(c3.join("cases/B.2/timing.json")).unwrap()).unwrap();
    assert!(timing["resumed"].as_bool().unwrap() && timing["total_steps"].as_f64() == Some(400.0) && timing["steps"].as_f64().unwrap() < 400.0, "{timing}");
    assert!(timing["total_wall_seconds"].as_f64().unwrap() > timing["wall_seconds"].as_f64().unwrap(), "{timing}");
}

#[test]
fn slurm_scripts_are_valid_and_their_tasks_reproduce_pipeline_run() {
    let d = scratch("slurm");
    let cfg = write_config(&d, &tiny(1.0, 100));
    let c = cfg.to_str().unwrap();
    let (local, cluster, scripts) = (d.join("local"), d.join("cluster"), d.join("scripts"));
    let r = pipeline(&["slurm", "--config", c, "--out", cluster.to_str().unwrap(), "--scripts", scripts.to_str().unwrap()]);
    assert_eq!(r.status.code(), Some(0), "{}", text(&r));
    for s in ["stage1.sbatch", "cases.sbatch", "postproc.sbatch", "submit.sh"] {
        let st = Command::new("bash").args(["-n", scripts.join(s).to_str().unwrap()]).status().unwrap();
        assert!(st.success(), "{s} does not parse");
    }
    let cases = std::fs::read_to_string(scripts.join("cases.sbatch")).unwrap();
    assert!(cases.contains("#SBATCH --array=0-1\n"), "{cases}");
    assert!(cases.contains("#   0: A.1\n#   1: B.2\n"), "{cases}");
    assert!(cases.contains("case --config") && cases.contains("--index \"$SLURM_ARRAY_TASK_ID\""), "{cases}");
    let submit = std::fs::read_to_string(scripts.join("submit.sh")).unwrap();
    assert!(submit.contains("--dependency=afterok:$s1 cases.sbatch") && submit.contains("--dependency=afterok:$arr postproc.sbatch"), "{submit}");
    // `pipeline list` numbers the cases as the array does.
    let l = pipeline(&["list", "--config", c]);
    let lt = String::from_utf8_lossy(&l.stdout).into_owned();
    assert!(lt.lines().next().unwrap().trim_start().starts_with("0 A.1") && lt.lines().nth(1).unwrap().trim_start().starts_with("1 B.2"), "{lt}");
    // Run the generated scripts locally, as Slurm would: stage 1, each array task, postproc.
    let run = |script: &str, task: Option<usize>| {
        let mut cmd = Command::new("bash");
        cmd.arg(scripts.join(script)).env("HDF5_USE_FILE_LOCKING", "FALSE");
        if let Some(k) = task {
            cmd.env("SLURM_ARRAY_TASK_ID", k.to_string());
        }
        let o = cmd.output().unwrap();
        assert!(o.status.success(), "{script} {task:?}: {}", text(&o));
    };
    run("stage1.sbatch", None);
    run("cases.sbatch", Some(0));
    run("cases.sbatch", Some(1));
    run("postproc.sbatch", None);
    let r = pipeline(&["run", "--config", c, "--out", local.to_str().unwrap()]);
    assert_eq!(r.status.code(), Some(0), "{}", text(&r));
    for f in ["results/single_runs.csv", "results/pair_runs.csv"] {
        assert_eq!(std::fs::read_to_string(local.join(f)).unwrap(), std::fs::read_to_string(cluster.join(f)).unwrap(), "{f}");
    }
    for case in ["A.1", "B.2"] {
        assert!(read_run(&local, case) == read_run(&cluster, case), "{case}: the Slurm task's run differs from pipeline run's");
    }
    // Task k ran case k: the run file of array task 1 is case B.2.
    assert_eq!(read_run(&cluster, "B.2").info.case, "B.2");
    assert_eq!(read_run(&cluster, "B.2").info.kind, data_schema::RunKind::Pair);
}

/// Issue #20 item 2: a task warned before its time limit (Slurm's USR1 to
/// the batch shell) stops its run at a checkpoint and requeues its own job;
/// the requeued task finishes with the run an uninterrupted task gives.
/// Slurm is not here: `scontrol` is a stand-in that records its arguments,
/// and the script is run by bash with the variables Slurm would set.
#[test]
fn a_warned_slurm_task_checkpoints_requeues_itself_and_finishes_as_if_uninterrupted() {
    let d = scratch("requeue");
    let cfg = write_config(&d, &tiny(2.0, 40));
    let c = cfg.to_str().unwrap();
    let (local, cluster, scripts, bin) = (d.join("local"), d.join("cluster"), d.join("scripts"), d.join("bin"));
    let r = pipeline(&["slurm", "--config", c, "--out", cluster.to_str().unwrap(), "--scripts", scripts.to_str().unwrap(), "--warn-seconds", "120", "--max-requeues", "3"]);
    assert_eq!(r.status.code(), Some(0), "{}", text(&r));
    for s in ["stage1.sbatch", "cases.sbatch", "postproc.sbatch"] {
        let t = std::fs::read_to_string(scripts.join(s)).unwrap();
        assert!(t.contains("#SBATCH --signal=B:USR1@120\n#SBATCH --requeue\n#SBATCH --open-mode=append\n") && t.contains("\nagglo_run "), "{s}: {t}");
    }
    std::fs::create_dir_all(&bin).unwrap();
    let log = d.join("scontrol.log");
    std::fs::write(bin.join("scontrol"), format!("#!/bin/sh\necho \"$@\" >> '{}'\n", log.display())).unwrap();
    std::process::Command::new("chmod").arg("+x").arg(bin.join("scontrol")).status().unwrap();
    let path = format!("{}:{}", bin.display(), std::env::var("PATH").unwrap());
    let st = Command::new("bash").arg(scripts.join("stage1.sbatch")).env("HDF5_USE_FILE_LOCKING", "FALSE").output().unwrap();
    assert!(st.status.success(), "{}", text(&st));
    let task = |restarts: u32| {
        Command::new("bash")
            .arg(scripts.join("cases.sbatch"))
            .env("HDF5_USE_FILE_LOCKING", "FALSE")
            .env("PATH", &path)
            .env("SLURM_ARRAY_TASK_ID", "1")
            .env("SLURM_JOB_ID", "4242")
            .env("SLURM_RESTART_COUNT", restarts.to_string())
            .stdout(std::process::Stdio::piped())
            .stderr(std::process::Stdio::piped())
            .spawn()
            .unwrap()
    };
    let ckpt = cluster.join("cases/B.2/checkpoint.h5");
    let modified = || std::fs::metadata(&ckpt).and_then(|m| m.modified()).ok();
    // Warn the task once its run has written a checkpoint of its own.
    let warn = |restarts: u32| {
        let before = modified();
        let child = task(restarts);
        wait_until(|| modified() != before);
        let t1 = Instant::now();
        send(&child, libc::SIGUSR1);
        let o = child.wait_with_output().unwrap();
        println!("warned task (restart {restarts}): exit {:?} {:.1} ms after USR1", o.status.code(), 1e3 * t1.elapsed().as_secs_f64());
        assert!(!RunFile::read(&cluster.join("cases/B.2/run.h5")).unwrap().finished, "the case finished before the warning: the test needs a longer run");
        o
    };
    // Out of requeues (3 of 3): the checkpoint is written, the job is not requeued, exit 75.
    let o = warn(3);
    let t = text(&o);
    assert_eq!(o.status.code(), Some(75), "{t}");
    assert!(t.contains("agglo: time limit near") && t.contains("case B.2: stopped by SIGTERM") && t.contains("not requeued"), "{t}");
    assert!(!log.exists(), "requeued beyond --max-requeues");
    // Within the limit: the resumed run is warned again, and requeues its job.
    let o = warn(0);
    let t = text(&o);
    assert_eq!(o.status.code(), Some(0), "{t}");
    assert!(t.contains("case B.2 (pair, G1, Ad = 666, D_a/Rg0 = 0.52): resuming") && t.contains("job 4242 requeued"), "{t}");
    assert_eq!(std::fs::read_to_string(&log).unwrap(), "requeue 4242\n");
    // The requeued job runs the script again and finishes the case.
    let o = task(1).wait_with_output().unwrap();
    assert!(o.status.success() && text(&o).contains("(resumed)"), "{}", text(&o));
    // An uninterrupted task gives the same run (the case named by its id
    // instead of its index: the same case).
    let r = pipeline(&["case", "--config", c, "--out", local.to_str().unwrap(), "--id", "Z.9"]);
    assert_eq!(r.status.code(), Some(2), "{}", text(&r));
    assert!(text(&r).contains("--id Z.9: not one of the config's selected cases (A.1, B.2)"), "{}", text(&r));
    for args in [&["stage1", "--config", c, "--out", local.to_str().unwrap()][..], &["case", "--config", c, "--out", local.to_str().unwrap(), "--id", "B.2"]] {
        let r = pipeline(args);
        assert_eq!(r.status.code(), Some(0), "{}", text(&r));
    }
    assert!(read_run(&local, "B.2") == read_run(&cluster, "B.2"), "the twice-interrupted, requeued task's run differs from an uninterrupted one");
}

#[test]
fn turbulence_mode_grows_the_agglomerates_then_runs_the_cases() {
    // Stage 1 proper at 16³ with a few particles: the grown agglomerate
    // closest to N0 becomes G1, and the single case runs on it.
    let d = scratch("turbulence");
    let mut v = tiny(0.5, 100);
    v["select"] = serde_json::json!(["A.1"]);
    v["stage1"] = serde_json::json!({ "mode": "turbulence", "df": 2.27, "seed": 1,
        "sizes": { "G1": { "N0": 3, "Rg0_over_d": 1.0 } },
        "turbulence": { "grid": 16, "nu": 0.05, "spinup_time": 0.5, "stats_window": 0.5, "stats_every": 0.25,
                        "particles": 2000, "grow_time": 1.5, "checkpoint_every": 50, "fit_min_size": 2 } });
    let cfg = write_config(&d, &v);
    let out = d.join("out");
    let r = pipeline(&["run", "--config", cfg.to_str().unwrap(), "--out", out.to_str().unwrap()]);
    let t = text(&r);
    assert!(r.status.success(), "{t}");
    assert!(t.contains("stage 1: spin-up done") && t.contains("stage 1: G1 = grown agglomerate"), "{t}");
    let g1 = data_schema::AgglomerateFile::read(&out.join("agglomerates/G1.h5")).unwrap();
    assert_eq!(g1.provenance.tool, "turb-agglom");
    assert!(g1.len() >= 2);
    assert!(RunFile::read(&out.join("cases/A.1/run.h5")).unwrap().finished);
    for f in ["stage1/turbulence.json", "stage1/fractal.csv", "stage1/grow_stats.csv", "results/fractal.png"] {
        assert!(out.join(f).exists(), "{f}");
    }
    // Again: stage 1 is kept.
    let r = pipeline(&["run", "--config", cfg.to_str().unwrap(), "--out", out.to_str().unwrap()]);
    assert!(r.status.success() && text(&r).contains("is done for this configuration, kept"), "{}", text(&r));
    // Members of the class (stage2.members): the next-nearest grown
    // candidate, exported from the finished growth without growing again.
    v["stage2"]["members"] = serde_json::json!({ "count": 2 });
    let cfg = write_config(&d, &v);
    let r = pipeline(&["run", "--config", cfg.to_str().unwrap(), "--out", out.to_str().unwrap()]);
    let t = text(&r);
    assert!(r.status.success(), "{t}");
    assert!(t.contains("stage 1: G1-m2 = grown agglomerate") && t.contains("turbulence.h5 exists for this configuration, kept") && t.contains("growth: resuming"), "{t}");
    let m2 = data_schema::AgglomerateFile::read(&out.join("agglomerates/G1-m2.h5")).unwrap();
    assert_ne!(m2.digest(), g1.digest());
    assert!(RunFile::read(&out.join("cases/A.1-m2/run.h5")).unwrap().finished);
    v["stage2"]["members"] = serde_json::Value::Null;
    // A bad turbulence field is refused before any work.
    v["stage1"]["turbulence"]["grid"] = serde_json::json!(15);
    let cfg = write_config(&d, &v);
    let r = pipeline(&["run", "--config", cfg.to_str().unwrap(), "--out", d.join("bad").to_str().unwrap()]);
    assert_eq!(r.status.code(), Some(2));
    assert!(text(&r).contains("stage1.turbulence.grid"), "{}", text(&r));
}

#[test]
fn synthetic_agglomerates_have_the_studys_coordination_and_follow_the_config() {
    let d = scratch("coordination");
    let out = d.join("out");
    let o = out.to_str().unwrap();
    let coordination = |p: &Path| {
        let f = data_schema::AgglomerateFile::read(p).unwrap();
        2.0 * f.contacts.len() as f64 / f.len() as f64
    };
    let g1 = out.join("agglomerates").join("G1.h5");
    // Default: docs/methods.md §2's 3.9.
    let cfg = write_config(&d, &tiny(1.0, 100));
    let r = pipeline(&["stage1", "--config", cfg.to_str().unwrap(), "--out", o]);
    assert!(r.status.success(), "{}", text(&r));
    assert!((coordination(&g1) - 3.9).abs() <= turb_agglom::synth::COORDINATION_TOLERANCE, "{}", coordination(&g1));
    // The same request keeps the file; another coordination rebuilds it.
    let r = pipeline(&["stage1", "--config", cfg.to_str().unwrap(), "--out", o]);
    assert!(text(&r).contains("same request), kept"), "{}", text(&r));
    let mut v = tiny(1.0, 100);
    v["stage1"]["coordination"] = serde_json::json!(2.0);
    let cfg = write_config(&d, &v);
    let r = pipeline(&["stage1", "--config", cfg.to_str().unwrap(), "--out", o]);
    assert!(text(&r).contains("stage 1: wrote") && text(&r).contains("G1.h5"), "{}", text(&r));
    assert!((coordination(&g1) - 2.0 * 29.0 / 30.0).abs() < 1e-12, "a tree of N0 = 30: {}", coordination(&g1));
    // A tree's every contact is a bridge: nothing is held by exactly two.
    assert!(text(&r).contains("pieces held by one contact: 1 ×") && text(&r).contains("; by two: none"), "{}", text(&r));
}

#[test]
fn a_case_held_by_another_process_is_refused_and_the_others_run() {
    let d = scratch("lock");
    let out = d.join("out");
    let cfg = write_config(&d, &tiny(0.5, 100));
    let case = out.join("cases").join("A.1");
    std::fs::create_dir_all(&case).unwrap();
    let mut holder = Command::new("sleep").arg("60").spawn().unwrap();
    let h = run_control::lock::Holder { pid: holder.id(), host: run_control::lock::host_name(), started: "2026-12-18 11:00 UTC".into(), what: "pipeline case A.1".into() };
    std::fs::write(case.join(run_control::lock::LOCK_FILE), serde_json::to_string(&h).unwrap()).unwrap();
    let r = pipeline(&["run", "--config", cfg.to_str().unwrap(), "--out", out.to_str().unwrap()]);
    let t = text(&r);
    // `pipeline list` names who runs it.
    let l = text(&pipeline(&["list", "--config", cfg.to_str().unwrap(), "--out", out.to_str().unwrap()]));
    holder.kill().unwrap();
    holder.wait().unwrap();
    assert!(l.lines().any(|x| x.contains("A.1") && x.contains(&format!("running: pipeline case A.1 (pid {}", holder.id()))), "{l}");
    assert_eq!(r.status.code(), Some(1), "{t}");
    assert!(t.contains("case A.1: FAILED") && t.contains(&format!("in use by pipeline case A.1 (pid {}", holder.id())), "{t}");
    assert!(t.contains("case B.2: done"), "the other case ran: {t}");
    assert!(!case.join("run.h5").exists(), "nothing written into the held case");
    // The holder gone, the next run takes the stale lock over and runs the case.
    let r = pipeline(&["run", "--config", cfg.to_str().unwrap(), "--out", out.to_str().unwrap()]);
    assert!(r.status.success(), "{}", text(&r));
    assert!(text(&r).contains("took over the lock") && case.join("run.h5").exists(), "{}", text(&r));
}

/// Mode "files": the given agglomerate files are checked before any work
/// (a missing entry or a bad file exits 2 naming the field), copied into
/// the output folder, kept when identical, and the cases run on them.
#[test]
fn files_mode_uses_the_given_agglomerate_files() {
    let d = scratch("files");
    // An agglomerate made by the synthetic mode, used as "the user's file".
    let made = d.join("made");
    let cfg = write_config(&d, &tiny(0.5, 100));
    let r = pipeline(&["stage1", "--config", cfg.to_str().unwrap(), "--out", made.to_str().unwrap()]);
    assert_eq!(r.status.code(), Some(0), "{}", text(&r));
    std::fs::copy(made.join("agglomerates/G1.h5"), d.join("mine.h5")).unwrap();
    let files = |f: serde_json::Value| {
        let mut v = tiny(0.5, 100);
        v["stage1"] = serde_json::json!({ "mode": "files", "files": f });
        write_config(&d, &v)
    };
    let out = d.join("out");
    let o = out.to_str().unwrap();
    // Refused before any work: no entry for G1, a missing file, a file that is not an agglomerate.
    std::fs::write(d.join("junk.h5"), b"not hdf5").unwrap();
    for (f, expect) in [
        (serde_json::json!({}), "stage1.files: no file for G1"),
        (serde_json::json!({ "G1": "nowhere.h5" }), "stage1.files.G1: "),
        (serde_json::json!({ "G1": "junk.h5" }), "junk.h5"),
    ] {
        let r = pipeline(&["run", "--config", files(f).to_str().unwrap(), "--out", o]);
        let t = text(&r);
        assert_eq!(r.status.code(), Some(2), "{t}");
        assert!(t.contains(expect) && t.contains("study.json"), "expected \"{expect}\" in: {t}");
        assert!(!out.exists(), "work started despite a bad config");
    }
    let mut v = tiny(0.5, 100);
    v["stage1"]["files"] = serde_json::json!({ "G1": "mine.h5" });
    let r = pipeline(&["run", "--config", write_config(&d, &v).to_str().unwrap(), "--out", o]);
    assert_eq!(r.status.code(), Some(2));
    assert!(text(&r).contains("stage1.files: only used by mode \"files\""), "{}", text(&r));
    // The run: copied, then the cases on it; a second stage 1 keeps the copy.
    let cfg = files(serde_json::json!({ "G1": "mine.h5" }));
    let r = pipeline(&["run", "--config", cfg.to_str().unwrap(), "--out", o]);
    let t = text(&r);
    assert_eq!(r.status.code(), Some(0), "{t}");
    assert!(t.contains("stage 1: G1 = ") && t.contains("mine.h5 (N = 30, Rg/d = 2.000, coordination") && t.contains("(the table: N0 = 328, Rg0/d = 4.81)"), "{t}");
    assert_eq!(std::fs::read(out.join("agglomerates/G1.h5")).unwrap(), std::fs::read(d.join("mine.h5")).unwrap());
    assert!(RunFile::read(&out.join("cases/B.2/run.h5")).unwrap().finished);
    let r = pipeline(&["stage1", "--config", cfg.to_str().unwrap(), "--out", o]);
    assert!(text(&r).contains("already") && text(&r).contains("kept"), "{}", text(&r));
    // Another G1 under the same name: the finished cases are not this
    // study's results any more — not skipped, not reported, kept until
    // --force reruns them.
    let mut other = tiny(0.5, 100);
    other["stage1"]["seed"] = serde_json::json!(2);
    let r = pipeline(&["stage1", "--config", write_config(&d, &other).to_str().unwrap(), "--out", d.join("made2").to_str().unwrap()]);
    assert_eq!(r.status.code(), Some(0), "{}", text(&r));
    std::fs::copy(d.join("made2/agglomerates/G1.h5"), d.join("mine.h5")).unwrap();
    let cfg = files(serde_json::json!({ "G1": "mine.h5" }));
    let before = std::fs::read(out.join("cases/A.1/run.h5")).unwrap();
    let r = pipeline(&["list", "--config", cfg.to_str().unwrap(), "--out", o]);
    let t = text(&r);
    assert!(t.contains("Stale: A.1 finished with another G1 (digest ") && t.contains("Stale: B.2 finished with another G1"), "{t}");
    let r = pipeline(&["run", "--config", cfg.to_str().unwrap(), "--out", o]);
    let t = text(&r);
    assert_eq!(r.status.code(), Some(1), "{t}");
    assert!(t.contains("case A.1: FAILED: A.1 finished with another G1") && t.contains("rerun it with --force"), "{t}");
    assert_eq!(std::fs::read(out.join("cases/A.1/run.h5")).unwrap(), before, "a stale run is kept as it was");
    // So are other settings: the end time.
    let mut longer = tiny(0.75, 100);
    longer["stage1"] = serde_json::json!({ "mode": "files", "files": { "G1": "mine.h5" } });
    let r = pipeline(&["list", "--config", write_config(&d, &longer).to_str().unwrap(), "--out", o]);
    assert!(text(&r).contains("t_end 0.5 (now 0.75)"), "{}", text(&r));
    let r = pipeline(&["run", "--config", cfg.to_str().unwrap(), "--out", o, "--force"]);
    assert_eq!(r.status.code(), Some(0), "{}", text(&r));
    let r = pipeline(&["list", "--config", cfg.to_str().unwrap(), "--out", o]);
    assert!(text(&r).contains("Finished") && !text(&r).contains("Stale"), "{}", text(&r));
}

/// Output into a pipe its reader has closed (`pipeline list | head -0`)
/// ends the process by SIGPIPE, as other tools, not with a panic message.
#[test]
fn a_closed_output_pipe_ends_the_process_quietly() {
    use std::os::unix::process::ExitStatusExt;
    let d = scratch("sigpipe");
    let cfg = write_config(&d, &tiny(1.0, 100));
    let mut child = Command::new(env!("CARGO_BIN_EXE_pipeline")).args(["list", "--config", cfg.to_str().unwrap()]).stdout(std::process::Stdio::piped()).stderr(std::process::Stdio::piped()).spawn().unwrap();
    drop(child.stdout.take());
    let o = child.wait_with_output().unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(!err.contains("panicked"), "{err}");
    assert_eq!(o.status.signal(), Some(libc::SIGPIPE), "{:?} {err}", o.status);
}

/// `stage2.young` and `stage2.theta_crit` set E and θ_crit in every case
/// (docs/methods.md §1.3's E/4 and 4E runs; the stage-2 contact material), the run
/// file records both, and a finished run at another θ_crit is stale.
#[test]
fn stage2_young_and_theta_crit_set_every_cases_material() {
    let d = scratch("young");
    let mut v = tiny(0.1, 100);
    v["select"] = serde_json::json!(["A.1"]);
    v["stage2"]["young"] = serde_json::json!(5e4);
    v["stage2"]["theta_crit"] = serde_json::json!(0.03);
    let cfg = write_config(&d, &v);
    let out = d.join("out");
    let r = pipeline(&["run", "--config", cfg.to_str().unwrap(), "--out", out.to_str().unwrap()]);
    assert_eq!(r.status.code(), Some(0), "{}", text(&r));
    let path = out.join("cases/A.1/run.h5");
    let run = RunFile::read(&path).unwrap();
    let rec = data_schema::RunConfigRecord::parse(&path, &run.info.config).unwrap();
    assert_eq!((rec.young, rec.theta_crit), (5e4, Some(0.03)));
    v["stage2"]["theta_crit"] = serde_json::json!(0.02);
    let cfg = write_config(&d, &v);
    let r = pipeline(&["list", "--config", cfg.to_str().unwrap(), "--out", out.to_str().unwrap()]);
    let t = text(&r);
    assert!(t.contains("θ_crit 0.03 (now 0.02)"), "{t}");
}

/// `pipeline estimate` probes each kind of case (single or pair, per
/// agglomerate) and sums the cases' expected wall time.
#[test]
fn estimate_probes_each_kind_of_case() {
    let d = scratch("estimate");
    let cfg = write_config(&d, &tiny(1.0, 100));
    let r = pipeline(&["estimate", "--config", cfg.to_str().unwrap(), "--out", d.join("out").to_str().unwrap(), "--steps", "3"]);
    let t = text(&r);
    assert_eq!(r.status.code(), Some(0), "{t}");
    let rate = |l: &str| l.split(": ").nth(1).and_then(|x| x.split(' ').next()).and_then(|x| x.parse::<f64>().ok());
    let single = t.lines().find(|l| l.trim_start().starts_with("single G1: ")).unwrap_or_else(|| panic!("{t}"));
    let pair = t.lines().find(|l| l.trim_start().starts_with("pair   G1: ")).unwrap_or_else(|| panic!("{t}"));
    assert!(single.contains("1 case(s) × 200 steps") && pair.contains("1 case(s) × 200 steps"), "{t}");
    assert!(rate(single).unwrap() > 0.0 && rate(pair).unwrap() > 0.0, "{t}");
    assert!(single.contains("set-up ") && pair.contains("set-up "), "the set-up (relaxation) is part of the estimate: {t}");
    assert!(t.contains("2 cases ≈ ") && t.contains("one case at a time on these"), "{t}");
}

/// `pipeline estimate -j 2` times the probes two at a time (as `run -j 2`
/// runs cases) and divides the cases' summed time by the cases side by side.
#[test]
fn estimate_side_by_side_times_the_probes_together() {
    let d = scratch("estimate-j");
    let cfg = write_config(&d, &tiny(1.0, 100));
    let r = pipeline(&["estimate", "--config", cfg.to_str().unwrap(), "--out", d.join("out").to_str().unwrap(), "--steps", "3", "-j", "2"]);
    let t = text(&r);
    assert_eq!(r.status.code(), Some(0), "{t}");
    assert!(t.contains("2 probes at a time"), "{t}");
    for kind in ["single G1: ", "pair   G1: "] {
        let line = t.lines().find(|l| l.trim_start().starts_with(kind)).unwrap_or_else(|| panic!("no {kind:?} line: {t}"));
        assert!(line.contains("1 case(s) × 200 steps"), "{t}");
    }
    assert!(t.contains("2 cases ≈ ") && t.contains("with 2 side by side") && t.contains("`pipeline run -j 2`"), "{t}");
}

/// Ensembles and unequal pairs through the pipeline (docs/methods.md §4,
/// "Orientations and unequal pairs"): `stage2.orientations` runs each
/// selected case K times as `<id>-o<k>` with seeds seed … seed + K − 1,
/// recorded in each run; a case-table pair with `agglomerate_b` places the
/// second agglomerate, and both are made by stage 1; `postproc ensemble`
/// then gives one row per (agglomerate, Ad, D_a/Rg0) over the K runs.
#[test]
fn orientation_ensembles_and_unequal_pairs_run_as_cases() {
    let d = scratch("ensemble");
    let mut table: serde_json::Value = serde_json::from_str(&cases_json()).unwrap();
    table["pair"].as_array_mut().unwrap().push(serde_json::json!({"case": "U.1", "agglomerate": "G1", "agglomerate_b": "G2", "Ad": 500, "Da_over_Rg0": 0.5}));
    let mut v = tiny(0.05, 100);
    v["select"] = serde_json::json!(["B.2", "U.1"]);
    v["stage1"]["sizes"]["G2"] = serde_json::json!({ "N0": 40, "Rg0_over_d": 2.3 });
    v["stage2"]["orientations"] = serde_json::json!({ "count": 2, "seed": 5 });
    let cfg = write_config(&d, &v);
    std::fs::write(d.join("cases.json"), serde_json::to_string_pretty(&table).unwrap()).unwrap();
    let out = d.join("out");
    let r = pipeline(&["list", "--config", cfg.to_str().unwrap(), "--out", out.to_str().unwrap()]);
    let t = text(&r);
    for id in ["B.2-o1", "B.2-o2", "U.1-o1", "U.1-o2"] {
        assert!(t.contains(id), "{id} listed: {t}");
    }
    let r = pipeline(&["run", "--config", cfg.to_str().unwrap(), "--out", out.to_str().unwrap()]);
    assert_eq!(r.status.code(), Some(0), "{}", text(&r));
    for (id, seed) in [("B.2-o1", 5), ("B.2-o2", 6), ("U.1-o1", 5), ("U.1-o2", 6)] {
        let path = out.join(format!("cases/{id}/run.h5"));
        let run = RunFile::read(&path).unwrap();
        let rec = data_schema::RunConfigRecord::parse(&path, &run.info.config).unwrap();
        assert_eq!(rec.orientation, Some(data_schema::Orientation { seed, independent: false }), "{id}");
        let o = &run.snapshots.last().expect("a snapshot").origin;
        let counts = (o.iter().filter(|&&k| k == 0).count(), o.iter().filter(|&&k| k == 1).count());
        assert_eq!(counts, if id.starts_with('U') { (30, 40) } else { (30, 30) }, "{id}");
        assert_eq!(rec.agglomerate_b.is_some(), id.starts_with('U'), "{id}");
    }
    // A finished ensemble is current; another seed makes it stale.
    v["stage2"]["orientations"]["seed"] = serde_json::json!(9);
    let cfg = write_config(&d, &v);
    std::fs::write(d.join("cases.json"), serde_json::to_string_pretty(&table).unwrap()).unwrap();
    let t = text(&pipeline(&["list", "--config", cfg.to_str().unwrap(), "--out", out.to_str().unwrap()]));
    assert!(t.contains("orientation Some(Orientation { seed: 5"), "{t}");
    // The ensemble table over the runs' summaries.
    let sums: Vec<postproc::summary::CaseSummary> = ["B.2-o1", "B.2-o2", "U.1-o1", "U.1-o2"]
        .iter()
        .map(|id| postproc::summary::CaseSummary::of(&postproc::runs::Run::load(&out.join(format!("cases/{id}/run.h5")), false).unwrap()).unwrap())
        .collect();
    let cells = postproc::ensemble::cells(&sums);
    assert_eq!(cells.iter().map(|c| c.runs()).collect::<Vec<_>>(), vec![2, 2], "two cells of two runs");
    let t = postproc::ensemble::table(&cells, None);
    assert!(t.contains("| G1 | 666 |") && t.contains("| G1+G2 | 500 |"), "{t}");
}

/// `stage2.members`: each selected case on K agglomerates of its class, as
/// `<id>-m1` (the class's own) … `<id>-m<K>`, made by stage 1 (here
/// synthetic, member k with seed + k − 1), before the orientations; the
/// runs of all members are one collision class for `postproc ensemble`.
#[test]
fn member_ensembles_run_each_case_on_several_agglomerates_of_its_class() {
    let d = scratch("members");
    let mut v = tiny(0.05, 100);
    v["select"] = serde_json::json!(["B.2"]);
    v["stage2"]["members"] = serde_json::json!({ "count": 2 });
    v["stage2"]["orientations"] = serde_json::json!({ "count": 2 });
    v["reference"] = serde_json::json!("study_reference.json");
    std::fs::copy(concat!(env!("CARGO_MANIFEST_DIR"), "/../configs/study_reference.json"), d.join("study_reference.json")).unwrap();
    let cfg = write_config(&d, &v);
    let out = d.join("out");
    let r = pipeline(&["list", "--config", cfg.to_str().unwrap(), "--out", out.to_str().unwrap()]);
    let t = text(&r);
    for id in ["B.2-m1-o1", "B.2-m1-o2", "B.2-m2-o1", "B.2-m2-o2"] {
        assert!(t.contains(id), "{id} listed: {t}");
    }
    let r = pipeline(&["run", "--config", cfg.to_str().unwrap(), "--out", out.to_str().unwrap()]);
    assert_eq!(r.status.code(), Some(0), "{}", text(&r));
    let (g1, g1m2) = (AgglomerateFile::read(&out.join("agglomerates/G1.h5")).unwrap(), AgglomerateFile::read(&out.join("agglomerates/G1-m2.h5")).unwrap());
    assert_eq!(g1.len(), g1m2.len(), "a member has its class's N0");
    assert_ne!(g1.digest(), g1m2.digest(), "another agglomerate of the class");
    let mut sums = Vec::new();
    for (id, file) in [("B.2-m1-o1", "G1.h5"), ("B.2-m1-o2", "G1.h5"), ("B.2-m2-o1", "G1-m2.h5"), ("B.2-m2-o2", "G1-m2.h5")] {
        let path = out.join(format!("cases/{id}/run.h5"));
        let run = RunFile::read(&path).unwrap();
        let rec = data_schema::RunConfigRecord::parse(&path, &run.info.config).unwrap();
        assert!(rec.agglomerate.ends_with(file), "{id}: {}", rec.agglomerate);
        sums.push(postproc::summary::CaseSummary::of(&postproc::runs::Run::load(&path, false).unwrap()).unwrap());
    }
    let cells = postproc::ensemble::cells(&sums);
    assert_eq!(cells.len(), 1, "one class");
    assert_eq!((cells[0].agglomerate.as_str(), cells[0].runs()), ("G1", 4));
    // The report: the class's probabilities beside the study's B.2, the
    // effective spheres calibrated on it, and both maps.
    let report = std::fs::read_to_string(out.join("report.md")).unwrap();
    assert!(report.contains("## Outcome probabilities") && report.contains("| G1 | 666 | 0.52 | 4 |") && report.contains("## The effective-sphere comparison"), "{report}");
    assert!(report.contains("Calibrated once on the study's published mergers and bounces of these summaries"), "{report}");
    for f in ["ensemble.png", "effective.png"] {
        assert!(out.join("results").join(f).exists(), "{f}");
    }
    // A count out of range is refused, naming the field.
    v["stage2"]["members"] = serde_json::json!({ "count": 0 });
    let cfg = write_config(&d, &v);
    let r = pipeline(&["list", "--config", cfg.to_str().unwrap()]);
    assert_eq!(r.status.code(), Some(2));
    assert!(text(&r).contains("stage2.members.count"), "{}", text(&r));
}
