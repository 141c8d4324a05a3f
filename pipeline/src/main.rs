//! `pipeline`: the whole study from one config (docs/methods.md §0).
//!
//! Exit status: 0 success; 2 bad config or arguments (before any work);
//! 1 a stage failed (the others still ran; rerunning resumes); 75 stopped
//! by SIGTERM/SIGINT: the running cases wrote their checkpoints, no other
//! case started, and rerunning the same command continues; 130/143
//! stopped at once by a second signal ([`run_control::stop`]).
use clap::{Parser, Subcommand};
use pipeline::config::Study;
use pipeline::study::{self, CaseResult, Reporter};
use pipeline::{report, slurm};
use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::time::Instant;

#[derive(Parser)]
#[command(name = "pipeline", version, about = "The agglo study runner: stage 1 -> shear-flow cases -> postproc -> report, locally or on Slurm")]
struct Cli {
    #[command(subcommand)]
    cmd: Cmd,
}

#[derive(clap::Args)]
struct Target {
    /// Study config (JSON), e.g. configs/paper.json.
    #[arg(long)]
    config: PathBuf,
    /// Output folder (default: the config's "out").
    #[arg(long)]
    out: Option<PathBuf>,
}

#[derive(Subcommand)]
enum Cmd {
    /// The whole study: stage 1, every case (finished ones skipped, interrupted ones resumed), postproc, report
    Run {
        #[command(flatten)]
        target: Target,
        /// Cases run side by side.
        #[arg(short = 'j', long, default_value_t = 1)]
        jobs: usize,
        /// Rerun finished cases too (their results are replaced).
        #[arg(long)]
        force: bool,
    },
    /// The config reference: the JSON Schema of the study config (--schema) or the Markdown page docs/config.md is generated from (--markdown)
    Config {
        /// Print the JSON Schema.
        #[arg(long, conflicts_with = "markdown")]
        schema: bool,
        /// Print the Markdown reference.
        #[arg(long)]
        markdown: bool,
    },
    /// The embedded demo (synthetic G1, one pair collision, one single agglomerate at 32³)
    Demo {
        /// Output folder.
        #[arg(long, default_value = "demo-out")]
        out: PathBuf,
        /// Cases run side by side (default: one per available core; the demo has two).
        #[arg(short = 'j', long)]
        jobs: Option<usize>,
    },
    /// Stage 1 alone: the agglomerate files
    Stage1 {
        #[command(flatten)]
        target: Target,
    },
    /// One case by its index in `pipeline list` (what a Slurm array task runs) or by its id
    Case {
        #[command(flatten)]
        target: Target,
        /// Index of the case in `pipeline list` (the Slurm array index)
        #[arg(long, required_unless_present = "id", conflicts_with = "id")]
        index: Option<usize>,
        /// The case's id instead, e.g. B.10 (one of the config's selected cases)
        #[arg(long)]
        id: Option<String>,
        #[arg(long)]
        force: bool,
    },
    /// Postprocessing and report from the finished cases
    Postproc {
        #[command(flatten)]
        target: Target,
    },
    /// The selected cases with their indices and states
    List {
        #[command(flatten)]
        target: Target,
    },
    /// Which cases of the study have a current summary in a campaign's results folder (e.g. results/calibration64): missing, stale (another configuration), made by another build, or current. Exit 0 when none is missing or stale, 1 otherwise
    Campaign {
        #[command(flatten)]
        target: Target,
        /// The campaign's folder of committed summaries.
        #[arg(long)]
        results: PathBuf,
    },
    /// Expected wall time of the study on this machine, from a measured step rate
    Estimate {
        #[command(flatten)]
        target: Target,
        /// Steps of the probe run.
        #[arg(long, default_value_t = 6)]
        steps: u64,
        /// Cases side by side, as `pipeline run -j J` runs them: the probes run J at a time on the same threads, so each is timed under the others' load
        #[arg(short = 'j', long, default_value_t = 1)]
        jobs: usize,
    },
    /// Write sbatch scripts: stage 1, a job array over the cases, postproc; and submit.sh
    Slurm {
        #[command(flatten)]
        target: Target,
        /// Folder for the scripts and the job logs.
        #[arg(long)]
        scripts: PathBuf,
        #[arg(long)]
        partition: Option<String>,
        /// Time limit per job.
        #[arg(long, default_value = "04:00:00")]
        time: String,
        #[arg(long, default_value_t = 2)]
        cpus: u32,
        #[arg(long, default_value = "8G")]
        mem: String,
        /// Seconds before the time limit at which a run checkpoints and its job is requeued.
        #[arg(long, default_value_t = 300)]
        warn_seconds: u32,
        /// Requeues per job before giving up (a job that makes no progress stops).
        #[arg(long, default_value_t = 10)]
        max_requeues: u32,
    },
}

fn load(t: &Target) -> Result<Study, ExitCode> {
    Study::load(&t.config, t.out.as_deref()).map_err(|e| {
        eprintln!("pipeline: {e}");
        ExitCode::from(2)
    })
}

fn fail(msg: impl std::fmt::Display) -> ExitCode {
    eprintln!("pipeline: {msg}");
    ExitCode::from(1)
}

/// A stop on a signal: what was kept, how to continue, exit 75.
fn interrupted(rep: &Reporter, what: &str, t0: Instant) -> ExitCode {
    let signal = run_control::stop::requested().map(|s| s.to_string()).unwrap_or_else(|| "a signal".into());
    rep.say(&format!(
        "pipeline: stopped by {signal} after {:.1} s ({what}); continue with:\n  {}",
        t0.elapsed().as_secs_f64(),
        run_control::stop::resume_command(None)
    ));
    ExitCode::from(run_control::stop::INTERRUPTED)
}

fn whole(study: &Study, jobs: usize, force: bool) -> ExitCode {
    let rep = Reporter::new();
    let t0 = Instant::now();
    rep.say(&format!("study \"{}\": {} case(s), {} steps each at {}³, output {}", study.config.name, study.cases.len(), study.steps_per_case(), study.config.stage2.grid, study.out.display()));
    if let Err(e) = study::stage1(study, &rep) {
        if run_control::stop::requested().is_some() {
            return interrupted(&rep, &e, t0);
        }
        return fail(e);
    }
    let all: Vec<usize> = (0..study.cases.len()).collect();
    let results = study::run_cases(study, &all, jobs, force, &rep);
    if run_control::stop::requested().is_some() {
        let stopped: Vec<&str> = results.iter().filter(|(_, r)| matches!(r, CaseResult::Interrupted(_))).map(|(i, _)| study.cases[*i].id.as_str()).collect();
        let waiting = results.iter().filter(|(_, r)| matches!(r, CaseResult::NotStarted)).count();
        let what = format!("checkpoints written for {}; {waiting} case(s) not started; no report", if stopped.is_empty() { "none".to_string() } else { stopped.join(", ") });
        return interrupted(&rep, &what, t0);
    }
    let failed: Vec<String> = results.iter().filter_map(|(i, r)| matches!(r, CaseResult::Failed(_)).then(|| study.cases[*i].id.clone())).collect();
    match report::postprocess(study, &rep, Some(t0.elapsed().as_secs_f64())) {
        Ok(p) => println!("report: {} (also report.md); results in {}", p.display(), study.results_dir().display()),
        Err(e) => return fail(e),
    }
    if !failed.is_empty() {
        return fail(format!("{} case(s) failed: {}; rerun to resume them", failed.len(), failed.join(", ")));
    }
    println!("study done in {:.1} s", t0.elapsed().as_secs_f64());
    ExitCode::SUCCESS
}

fn main() -> ExitCode {
    run_control::stop::default_sigpipe();
    dem::cpu::require("pipeline");
    let cli = Cli::parse();
    if let Err(e) = run_control::stop::install() {
        eprintln!("pipeline: cannot install the SIGTERM/SIGINT handlers ({e})");
        return ExitCode::from(1);
    }
    match cli.cmd {
        Cmd::Run { target, jobs, force } => match load(&target) {
            Ok(s) => whole(&s, jobs, force),
            Err(c) => c,
        },
        Cmd::Demo { out, jobs } => {
            // The embedded config, case table and reference are written next to the outputs.
            if let Err(e) = std::fs::create_dir_all(&out) {
                return fail(format!("{}: cannot create ({e})", out.display()));
            }
            let cfg = out.join("demo.json");
            let w = data_schema::atomic::write_text_atomic(&cfg, pipeline::DEMO_CONFIG)
                .and_then(|_| data_schema::atomic::write_text_atomic(&out.join("cases.json"), include_str!("../../configs/cases.json")))
                .and_then(|_| data_schema::atomic::write_text_atomic(&out.join("study_reference.json"), include_str!("../../configs/study_reference.json")));
            if let Err(e) = w {
                return fail(format!("{}: {e}", out.display()));
            }
            match Study::load(&cfg, Some(&out)) {
                Ok(s) => whole(&s, jobs.unwrap_or_else(|| std::thread::available_parallelism().map_or(1, |n| n.get())), false),
                Err(e) => {
                    eprintln!("pipeline: {e}");
                    ExitCode::from(2)
                }
            }
        }
        Cmd::Stage1 { target } => match load(&target) {
            Ok(s) => {
                let (rep, t0) = (Reporter::new(), Instant::now());
                match study::stage1(&s, &rep) {
                    Ok(()) => ExitCode::SUCCESS,
                    Err(e) if run_control::stop::requested().is_some() => interrupted(&rep, &e, t0),
                    Err(e) => fail(e),
                }
            }
            Err(c) => c,
        },
        Cmd::Case { target, index, id, force } => {
            let s = match load(&target) {
                Ok(s) => s,
                Err(c) => return c,
            };
            let index = match (index, id) {
                (Some(i), _) if i >= s.cases.len() => {
                    eprintln!("pipeline: --index {i}: the config selects {} case(s) (indices 0 to {})", s.cases.len(), s.cases.len().saturating_sub(1));
                    return ExitCode::from(2);
                }
                (Some(i), _) => i,
                (None, Some(id)) => match s.cases.iter().position(|c| c.id == id) {
                    Some(i) => i,
                    None => {
                        let ids: Vec<&str> = s.cases.iter().map(|c| c.id.as_str()).collect();
                        eprintln!("pipeline: --id {id}: not one of the config's selected cases ({})", ids.join(", "));
                        return ExitCode::from(2);
                    }
                },
                (None, None) => unreachable!("clap requires --index or --id"),
            };
            let missing: Vec<&String> = s.agglomerates.keys().filter(|g| !s.agglomerate_dir().join(format!("{g}.h5")).exists()).collect();
            if !missing.is_empty() {
                return fail(format!("agglomerate file(s) {missing:?} missing in {}: run `pipeline stage1` first", s.agglomerate_dir().display()));
            }
            let (rep, t0) = (Reporter::new(), Instant::now());
            match study::run_cases(&s, &[index], 1, force, &rep).pop() {
                Some((_, CaseResult::Failed(e))) => fail(e),
                Some((_, CaseResult::Interrupted(_))) => interrupted(&rep, &format!("case {} checkpointed", s.cases[index].id), t0),
                Some((_, CaseResult::NotStarted)) => interrupted(&rep, "before the case started", t0),
                _ => ExitCode::SUCCESS,
            }
        }
        Cmd::Postproc { target } => match load(&target) {
            Ok(s) => match report::postprocess(&s, &Reporter::new(), None) {
                Ok(p) => {
                    println!("report: {}", p.display());
                    ExitCode::SUCCESS
                }
                Err(e) => fail(e),
            },
            Err(c) => c,
        },
        Cmd::Config { schema, markdown } => {
            if markdown {
                print!("{}", pipeline::config_doc::markdown());
            } else if schema {
                println!("{}", serde_json::to_string_pretty(&pipeline::config_doc::study_schema()).expect("a schema serialises"));
            } else {
                eprintln!("pipeline config: give --schema (JSON Schema) or --markdown (the reference page)");
                return ExitCode::from(2);
            }
            ExitCode::SUCCESS
        }
        Cmd::List { target } => match load(&target) {
            Ok(s) => {
                for (k, c) in s.cases.iter().enumerate() {
                    let state = study::case_state(&s, c);
                    let running = run_control::lock::holder(&s.case_dir(c)).map(|h| format!(", running: {h}")).unwrap_or_default();
                    let (name, at) = match &state {
                        study::CaseState::Interrupted => ("Interrupted", study::case_progress(&s, c).map(|t| format!(" at t = {t:.2} of {}{running}", s.config.stage2.t_end)).unwrap_or(running)),
                        study::CaseState::Stale(why) => ("Stale", format!(": {why} (--force reruns it){running}")),
                        study::CaseState::Finished => ("Finished", running),
                        study::CaseState::Fresh => ("Fresh", running),
                    };
                    println!("{k:3} {:6} {:6} {} Ad = {:<6} D_a/Rg0 = {:<5} {name}{at}", c.id, c.kind, c.agglomerate, c.ad, c.da_over_rg0);
                }
                ExitCode::SUCCESS
            }
            Err(c) => c,
        },
        Cmd::Campaign { target, results } => match load(&target) {
            Ok(s) => {
                let mut counts = [0usize; 4];
                for c in &s.cases {
                    let state = match study::summary_state(&s, c, &results) {
                        Ok(st) => st,
                        Err(e) => return fail(e),
                    };
                    let (k, text) = match state {
                        study::SummaryState::Missing => (0, "missing".to_string()),
                        study::SummaryState::Stale(why) => (1, format!("stale: ran with {why}")),
                        study::SummaryState::OtherBuild(rev) => (2, format!("current settings, made by {rev}")),
                        study::SummaryState::Current => (3, "current".to_string()),
                    };
                    counts[k] += 1;
                    println!("{:6} {text}", c.id);
                }
                println!("{}: {} cases: {} missing, {} stale, {} by another build, {} current (this build: {})", results.display(), s.cases.len(), counts[0], counts[1], counts[2], counts[3], shear_collide::VERSION);
                if counts[0] + counts[1] > 0 {
                    ExitCode::from(1)
                } else {
                    ExitCode::SUCCESS
                }
            }
            Err(c) => c,
        },
        Cmd::Estimate { target, steps, jobs } => match load(&target) {
            Ok(s) => {
                if let Err(e) = study::stage1(&s, &Reporter::new()) {
                    return fail(e);
                }
                let jobs = jobs.max(1);
                match study::probe_step_times(&s, steps.max(2), jobs) {
                    Ok(kinds) => {
                        let per_case = s.steps_per_case() as f64;
                        let mut total = 0.0;
                        let threads = rayon::current_num_threads();
                        let side = if jobs > 1 { format!(", {jobs} probes at a time") } else { String::new() };
                        println!("measured at {}³ on {threads} thread(s) ({} probe steps each{side}, this machine now):", s.config.stage2.grid, steps.max(2));
                        for (kind, agg, n, (sps, setup)) in &kinds {
                            let h = (sps * per_case + setup) * *n as f64 / 3600.0;
                            total += h;
                            let kind = kind.to_string();
                            println!("  {kind:6} {agg}: {sps:.3} s per step, set-up {setup:.0} s, {n} case(s) × {} steps ≈ {h:.2} h of one case's time", s.steps_per_case());
                        }
                        if jobs == 1 {
                            println!(
                                "{} cases ≈ {total:.2} h, one case at a time on these {threads} thread(s) (`-j J` runs J side by side on the same threads: `pipeline estimate -j J` times that; on a cluster, an array task per case divides it by the tasks running at once)",
                                s.cases.len()
                            );
                        } else {
                            println!("{} cases ≈ {:.2} h with {jobs} side by side on these {threads} thread(s) (`pipeline run -j {jobs}`; the cases' own times sum to {total:.2} h)", s.cases.len(), total / jobs as f64);
                        }
                        ExitCode::SUCCESS
                    }
                    Err(e) => fail(e),
                }
            }
            Err(c) => c,
        },
        Cmd::Slurm { target, scripts, partition, time, cpus, mem, warn_seconds, max_requeues } => match load(&target) {
            Ok(s) => {
                let exe = std::env::current_exe().unwrap_or_else(|_| Path::new("pipeline").to_path_buf());
                match slurm::write_scripts(&s, &scripts, &exe, &slurm::SlurmOptions { partition, time, cpus, mem, warn_seconds, max_requeues }) {
                    Ok(files) => {
                        for f in files {
                            println!("wrote {}", f.display());
                        }
                        println!("submit with: bash {}", scripts.join("submit.sh").display());
                        ExitCode::SUCCESS
                    }
                    Err(e) => fail(e),
                }
            }
            Err(c) => c,
        },
    }
}
