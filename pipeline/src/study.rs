//! Running the study: stage 1 (agglomerates), the stage-2 cases (skipping
//! finished ones, resuming interrupted ones, `-j N` side by side), and the
//! postprocessing and report.
use crate::config::{Case, Stage1Source, Study};
use data_schema::{AgglomerateFile, Material, Provenance, RunFile};
use indicatif::{MultiProgress, ProgressBar, ProgressDrawTarget, ProgressStyle};
use shear_collide::flow::FlowParams;
use shear_collide::run::{Kind, RunConfig, Simulation};
use std::io::IsTerminal;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::Mutex;
use std::time::Instant;

/// Seconds between the plain progress lines of a running case when stderr
/// is not a terminal (a log file, Slurm output), where the bars are hidden.
pub const PROGRESS_LINE_SECONDS: f64 = 60.0;

/// Messages to the user: through the progress display on a terminal, as
/// plain lines otherwise (logs, Slurm output).
pub struct Reporter {
    pub multi: MultiProgress,
    tty: bool,
}

impl Reporter {
    pub fn new() -> Self {
        let tty = std::io::stderr().is_terminal();
        let multi = MultiProgress::with_draw_target(if tty { ProgressDrawTarget::stderr() } else { ProgressDrawTarget::hidden() });
        Reporter { multi, tty }
    }

    /// Whether stderr is a terminal (bars) or not (plain lines).
    pub fn is_tty(&self) -> bool {
        self.tty
    }

    pub fn say(&self, msg: &str) {
        if self.tty {
            let _ = self.multi.println(msg);
        } else {
            eprintln!("{msg}");
        }
    }
}

impl Default for Reporter {
    fn default() -> Self {
        Self::new()
    }
}

/// Stage 1 with synthetic agglomerates: one file per agglomerate the cases
/// need; an existing file made by the same request (its provenance) is kept.
pub fn stage1(study: &Study, rep: &Reporter) -> Result<(), String> {
    let dir = study.agglomerate_dir();
    std::fs::create_dir_all(&dir).map_err(|e| format!("{}: cannot create ({e})", dir.display()))?;
    let (df, coordination, seed) = match &study.stage1 {
        Stage1Source::Turbulence(cfg) => return stage1_turbulence(study, cfg, rep),
        Stage1Source::Files(_) => return stage1_files(study, rep),
        &Stage1Source::Synthetic { df, coordination, seed } => (df, coordination, seed),
    };
    for (name, spec) in &study.agglomerates {
        let path = dir.join(format!("{name}.h5"));
        // Member k of a class (stage2.members) is the class's with seed + k − 1.
        let seed = seed.wrapping_add(crate::config::member_of(name).1 as u64 - 1);
        let request = serde_json::json!({ "pipeline": study.config.name, "agglomerate": name, "N0": spec.n0, "Rg0_over_d": spec.rg0_over_d, "df": df, "coordination": coordination, "seed": seed });
        if let Ok(f) = AgglomerateFile::read(&path) {
            // Compared as JSON values, not as text.
            if f.len() == spec.n0 && serde_json::from_str::<serde_json::Value>(&f.provenance.config).is_ok_and(|v| v == request) {
                rep.say(&format!("stage 1: {} exists (N = {}, same request), kept", path.display(), f.len()));
                continue;
            }
        }
        let material = Material::default();
        let t0 = Instant::now();
        let synth = turb_agglom::synth::SynthSpec::with_rg_over_d(spec.n0, df, spec.rg0_over_d, seed, &material).with_coordination(coordination);
        let pos = turb_agglom::synth::generate(&synth)
            .map_err(|e| format!("stage 1: {name} (N0 = {}, Rg0/d = {}, d_f = {}, coordination {}): {e}", spec.n0, spec.rg0_over_d, df, coordination))?;
        let contacts = turb_agglom::synth::contacts(&pos, material.radius());
        let prov = Provenance { tool: "pipeline (turb-agglom synth)".into(), version: turb_agglom::VERSION.into(), config: request.to_string(), sim_time: 0.0 };
        turb_agglom::export::write_at_rest(&path, &pos, &contacts, &material, prov).map_err(|e| e.to_string())?;
        rep.say(&format!(
            "stage 1: wrote {} ({}; prescribed Rg0/d = {}; {:.2} s)",
            path.display(),
            summary(&pos, &contacts, material.diameter),
            spec.rg0_over_d,
            t0.elapsed().as_secs_f64()
        ));
    }
    Ok(())
}

/// N, Rg/d, coordination and the weakly held pieces
/// ([`dem::weak_links`]: what one or two broken contacts would free) of an
/// agglomerate handed to stage 2, for the stage-1 log lines.
fn summary(pos: &[dem::Vec3], contacts: &[[u32; 2]], diameter: f64) -> String {
    let n = pos.len();
    let weak = dem::weak_links::describe(n, contacts);
    let rg = dem::agglomerate::radius_of_gyration(pos) / diameter;
    format!("N = {n}, Rg/d = {rg:.3}, coordination {:.2}, {weak}", 2.0 * contacts.len() as f64 / n.max(1) as f64)
}

/// [`summary`] of an agglomerate file (its live contacts).
fn file_summary(f: &AgglomerateFile) -> String {
    let pos: Vec<dem::Vec3> = f.position.iter().map(|p| dem::Vec3::from(*p)).collect();
    let contacts: Vec<[u32; 2]> = f.contacts.iter().filter(|c| c.alive).map(|c| [c.i, c.j]).collect();
    summary(&pos, &contacts, f.material.diameter)
}

/// Stage 1 from given files (mode "files"): each copied into
/// `OUT/agglomerates/NAME.h5` (kept when the copy there is identical), with
/// its [`file_summary`] beside the case table's N0 and Rg0/d.
fn stage1_files(study: &Study, rep: &Reporter) -> Result<(), String> {
    for (name, spec) in &study.agglomerates {
        let from = study.agglomerate_source(name).ok_or_else(|| format!("stage 1: stage1.files names no file for {name}"))?;
        let to = study.agglomerate_dir().join(format!("{name}.h5"));
        let bytes = std::fs::read(&from).map_err(|e| format!("stage 1: {}: cannot read ({e})", from.display()))?;
        let f = AgglomerateFile::read(&from).map_err(|e| format!("stage 1: {e}"))?;
        let what = format!("{} (the table: N0 = {}, Rg0/d = {})", file_summary(&f), spec.n0, spec.rg0_over_d);
        if std::fs::read(&to).is_ok_and(|b| b == bytes) {
            rep.say(&format!("stage 1: {} is {} already ({what}), kept", to.display(), from.display()));
            continue;
        }
        let tmp = data_schema::atomic::atomic_path(&to);
        std::fs::write(&tmp, &bytes).and_then(|_| data_schema::atomic::commit_atomic(&tmp, &to)).map_err(|e| format!("stage 1: {}: cannot write ({e})", to.display()))?;
        rep.say(&format!("stage 1: {name} = {} ({what}) → {}", from.display(), to.display()));
    }
    Ok(())
}

/// Stage 1 proper: spin-up and growth in `OUT/stage1/` (each skipped when
/// done for the same configuration, resumed from its checkpoint when
/// interrupted), then the grown agglomerates closest to the study's N0
/// copied to `OUT/agglomerates/NAME.h5`.
fn stage1_turbulence(study: &Study, turbulence: &turb_agglom::config::TurbConfig, rep: &Reporter) -> Result<(), String> {
    let mut cfg = turbulence.clone();
    // By joint closeness in (N0, Rg0/d) (docs/methods.md §2): the classes
    // first, then their members (stage2.members) in turn, so that member k
    // is the k-th nearest candidate not taken by a class.
    let mut targets: Vec<(&String, &crate::config::AgglomerateSpec)> = study.agglomerates.iter().collect();
    targets.sort_by_key(|(name, _)| crate::config::member_of(name).1);
    cfg.export = targets.into_iter().map(|(name, spec)| turb_agglom::config::ExportTarget::by_size_and_rg(name, spec.n0, spec.rg0_over_d)).collect();
    let out = study.stage1_dir();
    let mut mon = PipelineMonitor { rep, last: Instant::now() };
    let done = std::fs::read_to_string(out.join("grow.json")).ok().and_then(|t| serde_json::from_str::<serde_json::Value>(&t).ok()).is_some_and(|v| v["config"] == serde_json::to_value(&cfg).unwrap());
    if done {
        rep.say(&format!("stage 1: the growth in {} is done for this configuration, kept", out.display()));
    } else {
        turb_agglom::stage1::run_case(&cfg, &out, true, &mut mon).map_err(|e| format!("stage 1: {e}"))?;
    }
    for name in study.agglomerates.keys() {
        let from = out.join("agglomerates").join(format!("{name}.h5"));
        let to = study.agglomerate_dir().join(format!("{name}.h5"));
        let f = AgglomerateFile::read(&from).map_err(|e| format!("stage 1: {e} (the growth found no agglomerate for {name})"))?;
        f.write(&to).map_err(|e| e.to_string())?;
        rep.say(&format!("stage 1: {name} = grown agglomerate ({}) → {}", file_summary(&f), to.display()));
    }
    Ok(())
}

/// Stage-1 progress as log lines every 30 s.
struct PipelineMonitor<'a> {
    rep: &'a Reporter,
    last: Instant,
}

impl turb_agglom::stage1::Monitor for PipelineMonitor<'_> {
    fn log(&mut self, line: &str) {
        self.rep.say(&format!("stage 1: {line}"));
    }
    fn progress(&mut self, s: &turb_agglom::sim::TurbSim) {
        if self.last.elapsed().as_secs_f64() > 30.0 {
            let extra = if s.phase == turb_agglom::sim::Phase::Grow { format!(", largest agglomerate {}", s.largest()) } else { String::new() };
            self.rep.say(&format!("stage 1: t = {:.3}/{}{extra}", s.ns.time, s.t_end()));
            self.last = Instant::now();
        }
    }
}

/// State of a case.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum CaseState {
    Finished,
    /// Finished, but not on this study's agglomerate or settings (why:
    /// [`stale_reason`]): neither skipped nor reported; `--force` reruns it.
    Stale(String),
    /// A checkpoint to resume from.
    Interrupted,
    Fresh,
}

pub fn case_state(study: &Study, c: &Case) -> CaseState {
    let dir = study.case_dir(c);
    match RunFile::read(&dir.join("run.h5")) {
        Ok(r) if r.finished => match stale_reason(study, c, &dir.join("run.h5"), &r) {
            Some(why) => CaseState::Stale(why),
            None => CaseState::Finished,
        },
        _ if dir.join("checkpoint.h5").exists() => CaseState::Interrupted,
        _ => CaseState::Fresh,
    }
}

/// Why the finished run `run` (at `path`) of case `c` is not this study's
/// result, if it is not: it ran on another agglomerate of the same name
/// (its recorded [`AgglomerateFile::digest`] differs from the file the
/// case would run on now, or it recorded none), or with another grid, end
/// time, Ad, D_a/Rg0, E, θ_crit, blob radius, set of fluid forces, initial
/// contact state or the Rg0 that set γ.
/// Before stage 1 has made the agglomerate file, only the settings count.
fn stale_reason(study: &Study, c: &Case, path: &Path, run: &RunFile) -> Option<String> {
    let rec = match data_schema::RunConfigRecord::parse(path, &run.info.config) {
        Ok(r) => r,
        Err(e) => return Some(e.to_string()),
    };
    let differ = record_differences(study, c, &rec);
    (!differ.is_empty()).then(|| format!("{} finished with {}", c.id, differ.join(", ")))
}

/// How the recorded configuration `rec` of a run of case `c` differs from
/// what the study would run now (empty: it is this study's result).
pub fn record_differences(study: &Study, c: &Case, rec: &data_schema::RunConfigRecord) -> Vec<String> {
    let cfg = run_config(study, c);
    let agglomerate = study.agglomerate_source(&c.agglomerate).unwrap_or(cfg.agglomerate.clone());
    let file = AgglomerateFile::read(&agglomerate).ok();
    let young = cfg.young.or(file.as_ref().map(|f| f.material.young));
    let mut differ = Vec::new();
    let mut check = |what: &str, ran: String, now: String| {
        if ran != now {
            differ.push(format!("{what} {ran} (now {now})"));
        }
    };
    check("grid", rec.grid.to_string(), cfg.grid.to_string());
    check("t_end", rec.t_end.to_string(), cfg.t_end.to_string());
    check("Ad", rec.ad.to_string(), cfg.ad.to_string());
    if c.kind == Kind::Pair {
        check("D_a/Rg0", rec.da_over_rg0.to_string(), cfg.da_over_rg0.to_string());
    }
    if let Some(y) = young {
        check("E", rec.young.to_string(), y.to_string());
    }
    // Runs written before θ_crit or μ_f was recorded ran at the file's.
    let material = file.as_ref().map(|f| f.material);
    for (what, now, ran, of_file) in [("θ_crit", cfg.theta_crit, rec.theta_crit, material.map(|m| m.theta_crit)), ("μ_f", cfg.friction, rec.friction, material.map(|m| m.friction))] {
        if let Some(v) = now.or(of_file) {
            check(what, ran.or(of_file).map_or("the agglomerate file's".into(), |r| r.to_string()), v.to_string());
        }
    }
    check("sliding stiffness", rec.sliding_stiffness.label().into(), cfg.sliding_stiffness.label().into());
    check("fluid sampling", rec.sampling.label().into(), cfg.sampling.label().into());
    check("blob radius", rec.blob_radius.to_string(), cfg.blob_radius_dx().to_string());
    check("fluid forces", format!("{:?}", rec.secondary_forces), format!("{:?}", cfg.forces));
    check("initial state", rec.initial_state().label(), cfg.initial_state.label());
    check("Rg0/d setting γ", format!("{:?}", rec.rg0_over_d), format!("{:?}", cfg.rg0_over_d));
    check("orientation", format!("{:?}", rec.orientation), format!("{:?}", cfg.orientation));
    let name_b = |p: &Option<String>| p.as_deref().and_then(|p| Path::new(p).file_stem()).map(|s| s.to_string_lossy().into_owned());
    check("second agglomerate", format!("{:?}", name_b(&rec.agglomerate_b)), format!("{:?}", c.agglomerate_b));
    if let Some(b) = &c.agglomerate_b {
        let path = study.agglomerate_source(b).or_else(|| cfg.agglomerate_b.clone()).expect("run_config names the second agglomerate's file");
        let now = AgglomerateFile::read(&path).ok().map(|f| f.digest());
        if now.is_some() && rec.agglomerate_b_digest != now {
            differ.push(format!("another {b} (digest {:?}; now {:?})", rec.agglomerate_b_digest, now));
        }
    }
    match (&rec.agglomerate_digest, &file) {
        (None, _) => differ.push(format!("no record of which {} it ran on (written before runs recorded it)", c.agglomerate)),
        (Some(d), Some(f)) if *d != f.digest() => differ.push(format!("another {} (digest {d}; {} is {})", c.agglomerate, agglomerate.display(), f.digest())),
        _ => {}
    }
    differ
}

/// The state of a case's committed summary in a campaign folder.
#[derive(Clone, Debug, PartialEq)]
pub enum SummaryState {
    /// No summary.
    Missing,
    /// Another configuration than the study's now (the differences).
    Stale(String),
    /// This configuration, made by another build (its revision).
    OtherBuild(String),
    /// This configuration, made by this build.
    Current,
}

/// The state of case `c`'s summary in `dir` (`<dir>/<id>.json`).
pub fn summary_state(study: &Study, c: &Case, dir: &Path) -> Result<SummaryState, String> {
    let path = dir.join(format!("{}.json", c.id));
    if !path.exists() {
        return Ok(SummaryState::Missing);
    }
    let s = postproc::summary::CaseSummary::read(&path).map_err(|e| e.to_string())?;
    let rec: data_schema::RunConfigRecord = serde_json::from_value(s.config.clone()).map_err(|e| format!("{}: config: not a stage-2 run configuration ({e})", path.display()))?;
    let differ = record_differences(study, c, &rec);
    Ok(if !differ.is_empty() {
        SummaryState::Stale(differ.join(", "))
    } else if s.revision != shear_collide::VERSION {
        SummaryState::OtherBuild(s.revision)
    } else {
        SummaryState::Current
    })
}

/// How far an interrupted case got: the time of its last diagnostics row
/// (what its run file holds; the checkpoint may be a little later).
pub fn case_progress(study: &Study, c: &Case) -> Option<f64> {
    RunFile::read(&study.case_dir(c).join("run.h5")).ok()?.global.last().map(|r| r.time)
}

/// The stage-2 configuration of a case.
pub fn run_config(study: &Study, c: &Case) -> RunConfig {
    let s2 = &study.config.stage2;
    RunConfig {
        case: c.id.clone(),
        kind: c.kind,
        agglomerate: study.agglomerate_dir().join(format!("{}.h5", c.agglomerate)),
        agglomerate_b: c.agglomerate_b.as_ref().map(|b| study.agglomerate_dir().join(format!("{b}.h5"))),
        orientation: c.orientation,
        ad: c.ad,
        da_over_rg0: c.da_over_rg0,
        x0: None,
        x0_offset: Some(c.x0_offset),
        grid: s2.grid,
        flow: FlowParams { nu: s2.nu, dt: s2.dt, ..FlowParams::study() },
        t_end: s2.t_end,
        diag_every: s2.diag_every,
        snapshot_every: s2.snapshot_every,
        field_times: if s2.field_times.is_empty() { vec![s2.t_end] } else { s2.field_times.clone() },
        out: study.case_dir(c),
        young: s2.young,
        theta_crit: s2.theta_crit,
        friction: s2.friction,
        sliding_stiffness: s2.sliding_stiffness,
        sampling: s2.sampling,
        blob_radius: s2.blob_radius,
        forces: s2.forces,
        initial_state: s2.initial_state,
        rg0_over_d: match s2.ad_rg0 {
            // Two agglomerates: their mean, as D_a's Rg0.
            crate::config::AdRg0::Study => match &c.agglomerate_b {
                None => study.agglomerates.get(&c.agglomerate).map(|a| a.rg0_over_d),
                Some(b) => study.agglomerates.get(&c.agglomerate).zip(study.agglomerates.get(b)).map(|(a, b)| 0.5 * (a.rg0_over_d + b.rg0_over_d)),
            },
            crate::config::AdRg0::Agglomerate => None,
        },
    }
}

/// What happened to a case.
#[derive(Clone, Debug)]
pub enum CaseResult {
    Skipped,
    Done { seconds: f64, steps: u64, resumed: bool },
    Failed(String),
    /// Stopped by a signal with its checkpoint written (rerunning resumes).
    Interrupted(String),
    /// Not started: a stop was requested before its turn.
    NotStarted,
}

/// Run one case to its end: skip it when finished (unless `force`), resume
/// it from its checkpoint when interrupted. `progress(t, t_end)` is called
/// after each step; `say` prints a line beside the progress (the set-up warning).
pub fn run_case(study: &Study, c: &Case, force: bool, say: impl Fn(&str), mut progress: impl FnMut(f64, f64)) -> CaseResult {
    let dir = study.case_dir(c);
    if let Err(e) = std::fs::create_dir_all(&dir) {
        return CaseResult::Failed(format!("{}: cannot create ({e})", dir.display()));
    }
    // One process per case folder: another pipeline (or array task) on the
    // same case is refused with the holder named.
    let lock = match run_control::lock::FolderLock::acquire(&dir, &format!("pipeline case {}", c.id)) {
        Ok(l) => l,
        Err(e) => return CaseResult::Failed(e),
    };
    if let Some(n) = &lock.note {
        eprintln!("pipeline: {n}");
    }
    let state = case_state(study, c);
    if state == CaseState::Finished && !force {
        return CaseResult::Skipped;
    }
    if let (CaseState::Stale(why), false) = (&state, force) {
        return CaseResult::Failed(format!("{why}: not this study's result, kept; rerun it with --force (its results are replaced) or run the study into another --out"));
    }
    if force {
        // Clear everything but the lock.
        let cleared = std::fs::read_dir(&dir).and_then(|entries| {
            for e in entries {
                let p = e?.path();
                if p != lock.path() {
                    if p.is_dir() {
                        std::fs::remove_dir_all(&p)?;
                    } else {
                        std::fs::remove_file(&p)?;
                    }
                }
            }
            Ok(())
        });
        if let Err(e) = cleared {
            return CaseResult::Failed(format!("{}: cannot clear ({e})", dir.display()));
        }
    }
    let cfg = run_config(study, c);
    let resumed = !force && state == CaseState::Interrupted;
    let mut monitor = CaseMonitor { id: &c.id, ad: c.ad, dir: &dir, say: &say, progress: &mut progress };
    let run = match shear_collide::case::run_case(cfg, resumed, study.config.stage2.checkpoint_every, &mut monitor) {
        Ok(r) => r,
        Err(e) => return CaseResult::Failed(format!("{}: {e}", c.id)),
    };
    let (seconds, steps) = (run.seconds, run.steps);
    // Across interruptions: the earlier processes' totals (those that
    // stopped cleanly wrote theirs) plus this one's.
    let timing_path = dir.join("timing.json");
    let earlier = if resumed { std::fs::read_to_string(&timing_path).ok().and_then(|t| serde_json::from_str::<serde_json::Value>(&t).ok()) } else { None };
    let prior = |total: &str, single: &str| earlier.as_ref().and_then(|v| v.get(total).or_else(|| v.get(single))).and_then(|x| x.as_f64()).unwrap_or(0.0);
    let (total_seconds, total_steps) = (prior("total_wall_seconds", "wall_seconds") + seconds, prior("total_steps", "steps") + steps as f64);
    let timing = serde_json::json!({ "case": c.id, "wall_seconds": seconds, "steps": steps, "resumed": resumed, "seconds_per_step": seconds / steps.max(1) as f64, "total_wall_seconds": total_seconds, "total_steps": total_steps });
    let _ = data_schema::atomic::write_text_atomic(&timing_path, &(timing.to_string() + "\n"));
    match (run.result, run.written) {
        (Ok(()), Ok(_)) => CaseResult::Done { seconds, steps, resumed },
        (Err(shear_collide::run::RunError::Interrupted { signal, time, step }), _) => CaseResult::Interrupted(format!("stopped by {signal} after {seconds:.1} s, checkpoint at t = {time:.4} (step {step})")),
        (Err(e), _) => CaseResult::Failed(format!("{}: {e} (rerun resumes from the last checkpoint)", c.id)),
        (Ok(()), Err(e)) => CaseResult::Failed(format!("{}: {e}", c.id)),
    }
}

/// What the pipeline does as a case runs: the set-up of every case into
/// its `setup.json` (the material and γ it ran at, the initial contact
/// state, and for pairs X0 and the copies' ballistic first pass,
/// `shear_collide::run::ballistic_pass`), a warning at once when the
/// copies' first pass has no contact (the outcome will be of a late
/// periodic encounter), and the progress after each step.
struct CaseMonitor<'a, S: Fn(&str), P: FnMut(f64, f64)> {
    id: &'a str,
    ad: f64,
    dir: &'a Path,
    say: &'a S,
    progress: &'a mut P,
}

impl<S: Fn(&str), P: FnMut(f64, f64)> shear_collide::case::Monitor for CaseMonitor<'_, S, P> {
    fn started(&mut self, sim: &Simulation) {
        let setup = serde_json::json!({
            "case": self.id,
            "rg0": sim.rg0,
            "gamma": sim.gamma,
            "ad": self.ad,
            "ad_own_rg0": sim.ad_own(),
            "material": sim.dem.model.material,
            "initial_state": sim.initial_state(),
            "x0": sim.ballistic.map(|_| sim.x0),
            "ballistic_pass": sim.ballistic,
        });
        let _ = data_schema::atomic::write_text_atomic(&self.dir.join("setup.json"), &(serde_json::to_string_pretty(&setup).unwrap_or_default() + "\n"));
        if let Some(b) = sim.ballistic.filter(|b| b.contact_time.is_none()) {
            (self.say)(&format!("case {}: warning: {}", self.id, b.describe(sim.dem.model.material.diameter)));
        }
    }

    fn step(&mut self, sim: &Simulation) {
        (self.progress)(sim.flow.time, sim.cfg.t_end);
    }
}

/// Run the selected cases (`indices` into `study.cases`) with `jobs` side
/// by side. After a stop request ([`run_control::stop`]) the running cases
/// write their checkpoints and stop, and no further case starts.
pub fn run_cases(study: &Study, indices: &[usize], jobs: usize, force: bool, rep: &Reporter) -> Vec<(usize, CaseResult)> {
    let todo: Vec<usize> = indices.to_vec();
    let overall = rep.multi.add(ProgressBar::new(todo.len() as u64));
    overall.set_style(ProgressStyle::with_template("study {bar:30} {pos}/{len} cases [{elapsed_precise} < {eta_precise}] {msg}").unwrap());
    let next = AtomicUsize::new(0);
    let results = Mutex::new(Vec::new());
    let start = Instant::now();
    std::thread::scope(|scope| {
        for _ in 0..jobs.max(1).min(todo.len().max(1)) {
            scope.spawn(|| loop {
                let k = next.fetch_add(1, Ordering::SeqCst);
                let Some(&i) = todo.get(k) else { break };
                if run_control::stop::requested().is_some() {
                    results.lock().unwrap().push((i, CaseResult::NotStarted));
                    continue;
                }
                let c = &study.cases[i];
                let bar = rep.multi.add(ProgressBar::new(1000));
                bar.set_style(ProgressStyle::with_template("  {prefix:8} {bar:30} {msg}").unwrap());
                bar.set_prefix(c.id.clone());
                let state = case_state(study, c);
                if !(matches!(state, CaseState::Finished | CaseState::Stale(_)) && !force) {
                    rep.say(&format!("case {} ({}, {}, Ad = {}{}): {}", c.id, c.kind, c.agglomerate, c.ad, if c.kind == Kind::Pair { format!(", D_a/Rg0 = {}", c.da_over_rg0) } else { String::new() }, if state == CaseState::Interrupted && !force { "resuming" } else { "starting" }));
                }
                let (mut last, case_start) = (Instant::now(), Instant::now());
                let mut t_first: Option<f64> = None;
                let r = run_case(study, c, force, |m| rep.say(m), |t, t_end| {
                    let t0 = *t_first.get_or_insert(t);
                    if rep.is_tty() {
                        if last.elapsed().as_millis() > 200 {
                            bar.set_position((1000.0 * t / t_end) as u64);
                            bar.set_message(format!("t = {t:.2}/{t_end}"));
                            last = Instant::now();
                        }
                    } else if last.elapsed().as_secs_f64() >= PROGRESS_LINE_SECONDS {
                        rep.say(&progress_line(&c.id, t, t0, t_end, case_start.elapsed().as_secs_f64()));
                        last = Instant::now();
                    }
                });
                bar.finish_and_clear();
                rep.multi.remove(&bar);
                match &r {
                    CaseResult::Skipped => rep.say(&format!("case {}: finished earlier, skipped", c.id)),
                    CaseResult::Done { seconds, steps, resumed } => rep.say(&format!("case {}: done, {steps} steps in {seconds:.1} s{}", c.id, if *resumed { " (resumed)" } else { "" })),
                    CaseResult::Failed(e) => rep.say(&format!("case {}: FAILED: {e}", c.id)),
                    CaseResult::Interrupted(e) => rep.say(&format!("case {}: {e}", c.id)),
                    CaseResult::NotStarted => {}
                }
                overall.inc(1);
                overall.set_message(format!("{:.0} s", start.elapsed().as_secs_f64()));
                results.lock().unwrap().push((i, r));
            });
        }
    });
    overall.finish_and_clear();
    let mut r = results.into_inner().unwrap();
    r.sort_by_key(|x| x.0);
    r
}

/// One plain progress line of a running case: simulated time, the share
/// done, the rate of this process (a resumed case started at `t0`) and the
/// time left at that rate.
pub fn progress_line(id: &str, t: f64, t0: f64, t_end: f64, wall: f64) -> String {
    let rate = if wall > 0.0 { (t - t0) / wall } else { 0.0 };
    let eta = if rate > 0.0 { format!("{:.0} s left", (t_end - t).max(0.0) / rate) } else { "time left unknown".to_string() };
    format!("case {id}: t = {t:.2}/{t_end} ({:.0} %), {:.1} time units per wall hour, {eta}", 100.0 * t / t_end, rate * 3600.0)
}

/// The wall time of one step of case `c` on the current thread pool, and
/// of its set-up (reading the agglomerate and preparing its contacts, the
/// relaxation before t = 0 included), from a probe run of `steps` steps
/// (after one warm-up step), each with the run's blow-up check. With
/// `start`, the steps begin when every probe sharing it has set up (a
/// failed set-up still takes its turn), so probes run side by side are
/// timed together; `slot` tells their temporary folders apart.
pub fn probe_step_time(study: &Study, c: &Case, steps: u64, slot: usize, start: Option<&std::sync::Barrier>) -> Result<(f64, f64), String> {
    let tmp = std::env::temp_dir().join(format!("agglo-probe-{}-{}-{slot}", std::process::id(), c.id));
    let mut cfg = run_config(study, c);
    cfg.out = tmp.clone();
    cfg.t_end = steps as f64 * cfg.flow.dt;
    cfg.field_times = vec![];
    let t_setup = Instant::now();
    let sim = std::fs::create_dir_all(&tmp).map_err(|e| e.to_string()).and_then(|()| Simulation::new(cfg).map_err(|e| e.to_string()));
    let setup = t_setup.elapsed().as_secs_f64();
    if let Some(b) = start {
        b.wait();
    }
    let result = sim.and_then(|mut sim| {
        let step = |sim: &mut Simulation| sim.step().and_then(|()| sim.check()).map_err(|e| e.to_string());
        step(&mut sim)?; // warm-up
        let t0 = Instant::now();
        for _ in 1..steps {
            step(&mut sim)?;
        }
        Ok((t0.elapsed().as_secs_f64() / (steps - 1).max(1) as f64, setup))
    });
    let _ = std::fs::remove_dir_all(&tmp);
    result
}

/// The step and set-up times of each kind of case the study has: one probe
/// per (single or pair, agglomerate), with the number of cases of that
/// kind; in the order of the case table. The probes run `jobs` at a time on
/// the same threads (as `run -j` runs cases), so each is timed under the
/// load of the others.
pub fn probe_step_times(study: &Study, steps: u64, jobs: usize) -> Result<Vec<(Kind, String, usize, (f64, f64))>, String> {
    // The first case of each kind, and how many cases it stands for.
    let mut kinds: Vec<(&Case, usize)> = Vec::new();
    for c in &study.cases {
        match kinds.iter_mut().find(|(k, _)| k.kind == c.kind && k.agglomerate == c.agglomerate) {
            Some((_, n)) => *n += 1,
            None => kinds.push((c, 1)),
        }
    }
    let mut out = Vec::with_capacity(kinds.len());
    for batch in kinds.chunks(jobs.max(1)) {
        // With fewer kinds than jobs left, the last batch's probes are
        // joined by repeats of its first, so every probe has the others' load.
        let mut probes: Vec<&Case> = batch.iter().map(|(c, _)| *c).collect();
        while probes.len() < jobs.max(1) {
            probes.push(batch[0].0);
        }
        let start = std::sync::Barrier::new(probes.len());
        let start = (probes.len() > 1).then_some(&start);
        let times: Vec<Result<(f64, f64), String>> = std::thread::scope(|s| {
            let handles: Vec<_> = probes.iter().enumerate().map(|(k, c)| s.spawn(move || probe_step_time(study, c, steps, k, start))).collect();
            handles.into_iter().map(|h| h.join().unwrap_or_else(|_| Err("a probe panicked".into()))).collect()
        });
        for ((c, n), t) in batch.iter().zip(times) {
            out.push((c.kind, c.agglomerate.clone(), *n, t?));
        }
    }
    Ok(out)
}

/// Paths of the finished runs of the selected cases.
pub fn finished_runs(study: &Study) -> Vec<PathBuf> {
    study.cases.iter().filter(|c| case_state(study, c) == CaseState::Finished).map(|c| study.case_dir(c).join("run.h5")).collect()
}

pub fn rel(base: &Path, p: &Path) -> String {
    p.strip_prefix(base).unwrap_or(p).display().to_string()
}

#[cfg(test)]
mod tests {
    use super::progress_line;

    #[test]
    fn progress_line_gives_rate_and_time_left_of_this_process() {
        // Resumed at t = 4; 6 time units in 600 s: 0.01 per s, 20 left → 2000 s.
        assert_eq!(progress_line("B.1", 10.0, 4.0, 30.0, 600.0), "case B.1: t = 10.00/30 (33 %), 36.0 time units per wall hour, 2000 s left");
        assert_eq!(progress_line("A.4", 0.0, 0.0, 30.0, 0.0), "case A.4: t = 0.00/30 (0 %), 0.0 time units per wall hour, time left unknown");
    }
}
