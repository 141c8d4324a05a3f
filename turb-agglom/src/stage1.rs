//! The stage-1 phases as library calls (the CLI and the pipeline use these):
//! spin-up → turbulence.h5; growth from it → tables, fractal fit, exported
//! agglomerate files. Each phase resumes from `checkpoint.h5` and is
//! skipped when its result exists for the same configuration.
use crate::config::TurbConfig;
use crate::export::{grown, pick, target_distance, write_grown, Population};
use crate::sim::{write_text, Phase, RunStop, TurbSim};
use data_schema::{Checkpoint, Provenance};
use std::path::{Path, PathBuf};

/// How a phase failed: bad input (exit 2), a failed run / I/O (exit 1), or
/// a clean stop on a signal with the checkpoint written (exit
/// [`run_control::stop::INTERRUPTED`]).
#[derive(Debug)]
pub enum Stage1Error {
    Input(String),
    Run(String),
    Interrupted(String),
}

impl From<RunStop> for Stage1Error {
    fn from(s: RunStop) -> Self {
        match s {
            RunStop::Failed(m) => Stage1Error::Run(m),
            i @ RunStop::Interrupted { .. } => Stage1Error::Interrupted(i.to_string()),
        }
    }
}

impl std::fmt::Display for Stage1Error {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Stage1Error::Input(s) | Stage1Error::Run(s) | Stage1Error::Interrupted(s) => write!(f, "{s}"),
        }
    }
}

impl Stage1Error {
    pub fn exit_code(&self) -> u8 {
        match self {
            Stage1Error::Input(_) => 2,
            Stage1Error::Run(_) => 1,
            Stage1Error::Interrupted(_) => run_control::stop::INTERRUPTED,
        }
    }
}

fn checkpoint_phase(out: &Path) -> Option<Phase> {
    let c = Checkpoint::read(&out.join("checkpoint.h5")).ok()?;
    (c.tool == "turb-agglom").then(|| if c.scalars.get("phase") == Some(&1.0) { Phase::Grow } else { Phase::Spinup })
}

/// Progress callback and log sink.
pub trait Monitor {
    fn log(&mut self, line: &str);
    fn progress(&mut self, sim: &TurbSim);
    fn phase_start(&mut self, _sim: &TurbSim, _what: &str) {}
    fn phase_end(&mut self) {}
}

/// The spun-up field of `out` if it matches the configuration.
pub fn field_path(out: &Path) -> PathBuf {
    out.join("turbulence.h5")
}

fn field_matches(path: &Path, cfg: &TurbConfig) -> bool {
    let Ok(c) = Checkpoint::read(path) else { return false };
    let same = |k: &str, v: f64| c.scalars.get(k) == Some(&v);
    cfg.field_params().iter().all(|&(k, v)| same(k, v)) && same("seed", cfg.seed as f64) && c.scalars.get("time").is_some_and(|t| (t - cfg.spinup_time).abs() < 1e-6 * cfg.spinup_time.max(1.0) + 0.05)
}

/// Spin up the turbulence (or keep an existing matching field).
pub fn spinup(cfg: &TurbConfig, out: &Path, resume: bool, mon: &mut dyn Monitor) -> Result<PathBuf, Stage1Error> {
    std::fs::create_dir_all(out).map_err(|e| Stage1Error::Run(format!("cannot create {}: {e}", out.display())))?;
    let field = field_path(out);
    if field_matches(&field, cfg) {
        mon.log(&format!("spin-up: {} exists for this configuration, kept", field.display()));
        return Ok(field);
    }
    let mut sim = if resume && checkpoint_phase(out) == Some(Phase::Spinup) {
        let s = TurbSim::resume(cfg.clone(), out).map_err(Stage1Error::Input)?;
        mon.log(&format!("spin-up: resuming from {} at t = {:.4}", s.checkpoint_path().display(), s.ns.time));
        s
    } else {
        TurbSim::new_spinup(cfg.clone(), out)
    };
    mon.log(&format!(
        "spin-up: {}³ modes, ν = {}, P = {}, forcing |k| ≤ {}, {:?} dealiasing (k_max = {:.2}), CFL {}, to t = {}",
        cfg.grid,
        cfg.nu,
        cfg.power,
        cfg.k_force,
        cfg.dealias,
        sim.ns.k_max(),
        cfg.cfl,
        cfg.spinup_time
    ));
    mon.phase_start(&sim, "spin-up");
    let r = sim.run(|s| mon.progress(s));
    mon.phase_end();
    r?;
    sim.write_checkpoint().map_err(Stage1Error::Run)?;
    let summary = sim.finish_spinup().map_err(Stage1Error::Run)?;
    let g = |k: &str| summary[k]["mean"].as_f64().unwrap_or(f64::NAN);
    let sd = |k: &str| summary[k]["std"].as_f64().unwrap_or(f64::NAN);
    mon.log(&format!(
        "spin-up done at t = {:.3} ({} steps): over the last {} time units Re_λ = {:.1} ± {:.1}, ε = {:.3}, u' = {:.3}, η = {:.4}, k_max η = {:.3}, T_L = {:.3}, skewness = {:.3}; wrote {}",
        sim.ns.time,
        sim.ns.step,
        cfg.stats_window,
        g("Re_lambda"),
        sd("Re_lambda"),
        g("epsilon"),
        g("u_rms"),
        g("eta"),
        g("kmax_eta"),
        g("T_L"),
        g("skewness"),
        field.display()
    ));
    Ok(field)
}

/// What the growth produced.
#[derive(Clone, Debug, serde::Serialize)]
pub struct GrowSummary {
    /// The configuration that grew them.
    pub config: TurbConfig,
    pub time: f64,
    pub steps: u64,
    pub agglomerates: usize,
    pub largest: Vec<usize>,
    pub d_f: Option<f64>,
    pub k_f: Option<f64>,
    pub fit_count: usize,
    pub exported: Vec<Exported>,
}

/// One exported agglomerate.
#[derive(Clone, Debug, serde::Serialize, serde::Deserialize)]
pub struct Exported {
    pub name: String,
    pub n: usize,
    pub rg_over_d: f64,
    /// Mean coordination, 2 × contacts / N.
    pub coordination: f64,
    /// Second moment of the coordination (docs/methods.md §5; None in
    /// the records of builds before it was kept).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub coordination_moment: Option<f64>,
    /// Distance to its size target ([`crate::export::target_distance`]; None for rank targets).
    pub distance: Option<f64>,
    pub path: PathBuf,
}

impl Exported {
    /// One line: N, Rg/d, coordination and distance to the target.
    pub fn describe(&self, target: Option<&crate::config::ExportTarget>) -> String {
        let to = match (target, self.distance) {
            (Some(t), Some(d)) => format!(
                ", distance {d:.3} to the target (N = {}{}{})",
                t.size.unwrap_or(0),
                t.rg_over_d.map(|g| format!(", Rg/d = {g}")).unwrap_or_default(),
                t.coordination_moment.map(|m| format!(", μ(coordination) = {m}")).unwrap_or_default()
            ),
            _ => String::new(),
        };
        let moment = self.coordination_moment.map(|m| format!(" (second moment {m:.3})")).unwrap_or_default();
        format!("exported {}: N = {}, Rg/d = {:.3}, coordination {:.2}{moment}{to} → {}", self.name, self.n, self.rg_over_d, self.coordination, self.path.display())
    }
}

/// The whole of stage 1 in `out`: the spin-up (kept when its field matches
/// the configuration), then the growth, the fractal fit and the export;
/// `resume` continues an interrupted phase from its checkpoint. The run
/// control the `turb-agglom run` binary and `pipeline` share; `mon` watches
/// it.
pub fn run_case(cfg: &TurbConfig, out: &Path, resume: bool, mon: &mut dyn Monitor) -> Result<GrowSummary, Stage1Error> {
    let field = spinup(cfg, out, resume, mon)?;
    grow(cfg, out, &field, resume, mon)
}

/// Grow agglomerates from the spun-up field, then fit and export.
pub fn grow(cfg: &TurbConfig, out: &Path, field: &Path, resume: bool, mon: &mut dyn Monitor) -> Result<GrowSummary, Stage1Error> {
    let mut sim = if resume && checkpoint_phase(out) == Some(Phase::Grow) {
        let s = TurbSim::resume(cfg.clone(), out).map_err(Stage1Error::Input)?;
        mon.log(&format!("growth: resuming from {} at t = {:.4}", s.checkpoint_path().display(), s.ns.time));
        s
    } else {
        TurbSim::new_grow(cfg.clone(), out, field).map_err(Stage1Error::Input)?
    };
    let m = cfg.material();
    let spec = sim.ns.spectrum();
    let st = crate::spectral::stats::from_spectrum(&spec, cfg.nu, sim.ns.k_max());
    let mu = cfg.nu * m.density_fluid;
    let tau_p = m.density_particle * m.diameter * m.diameter / (18.0 * mu);
    let parts = sim.parts.as_ref().expect("growth has particles");
    mon.log(&format!(
        "growth: {} particles, d = {}, ρp/ρf = {}, γ = {}, E = {:.3e}, μ_f = {}, θ_crit = {}, α = {}; τ_p = {:.4}, St_K = τ_p/τ_η = {:.3}, d/η = {:.3}, Ad = γ/(ρp u_η² r) = {:.3}; {}-way coupling; collision sub-step {:.3e}; from t = {:.3} for {}{}",
        parts.dem.len(),
        m.diameter,
        m.density_particle / m.density_fluid,
        m.surface_energy,
        m.young,
        m.friction,
        m.theta_crit,
        m.damping,
        tau_p,
        tau_p / st.kolmogorov_time,
        m.diameter / st.kolmogorov_length,
        m.surface_energy / (m.density_particle * st.kolmogorov_velocity.powi(2) * m.radius()),
        if cfg.two_way { "two" } else { "one" },
        parts.collision_dt(),
        sim.grow_t0,
        cfg.grow_time,
        cfg.stop_at_size.map(|s| format!(" or until an agglomerate of {s}")).unwrap_or_default()
    ));
    mon.phase_start(&sim, "growth");
    let r = sim.run(|s| mon.progress(s));
    mon.phase_end();
    if let Err(e) = r {
        let _ = sim.write_tables();
        return Err(e.into());
    }
    sim.write_checkpoint().map_err(Stage1Error::Run)?;
    std::fs::copy(sim.checkpoint_path(), out.join("final_state.h5")).map_err(|e| Stage1Error::Run(format!("cannot copy the final state: {e}")))?;
    let summary = finish(cfg, &sim, out).map_err(Stage1Error::Run)?;
    mon.log(&format!(
        "growth done at t = {:.3} ({} steps): {} agglomerates, largest {:?}; fractal fit over N ≥ {} ({} agglomerates): d_f = {}, k_f = {}",
        summary.time,
        summary.steps,
        summary.agglomerates,
        summary.largest,
        cfg.fit_min_size,
        summary.fit_count,
        summary.d_f.map(|v| format!("{v:.3}")).unwrap_or("n/a".into()),
        summary.k_f.map(|v| format!("{v:.3}")).unwrap_or("n/a".into())
    ));
    for e in &summary.exported {
        mon.log(&format!("  {}", e.describe(cfg.export.iter().find(|t| t.name == e.name))));
    }
    Ok(summary)
}

/// The fractal table and fit, and the export, from the final state.
fn finish(cfg: &TurbConfig, sim: &TurbSim, out: &Path) -> Result<GrowSummary, String> {
    let parts = sim.parts.as_ref().expect("growth has particles");
    let sys = &parts.dem;
    let r = sys.model.material.radius();
    let aggs = grown(sys);
    let mut table = "N,Rg_over_r,coordination,coordination_moment\n".to_string();
    for a in aggs.iter().filter(|a| a.n >= cfg.fit_min_size) {
        table += &format!("{},{},{},{}\n", a.n, a.rg / r, a.coordination, a.coordination_moment);
    }
    write_text(&out.join("fractal.csv"), &table)?;
    let count = aggs.iter().filter(|a| a.n >= cfg.fit_min_size).count();
    // The fit over N ≥ 20 is reported as well (docs/methods.md §2), and the calibration
    // (#17) for the mean coordination of the large agglomerates.
    let pop = Population::of(&aggs, r, cfg.fit_min_size);
    let (fit, fit20) = (pop.fit, pop.fit_20);
    let mean_coordination = |(count, mean): (usize, f64), min: usize| serde_json::json!({ "min_size": min, "agglomerates": count, "mean": mean.is_finite().then_some(mean) });
    write_text(
        &out.join("fractal_fit.json"),
        &serde_json::to_string_pretty(&serde_json::json!({
            "law": "N = k_f (Rg/r)^d_f, least squares in log-log",
            "time": sim.ns.time, "min_size": cfg.fit_min_size, "agglomerates": count,
            "d_f": fit.map(|f| f.0), "k_f": fit.map(|f| f.1),
            "n_ge_20": { "agglomerates": fit20.map_or(0, |f| f.2), "d_f": fit20.map(|f| f.0), "k_f": fit20.map(|f| f.1) },
            "coordination": [mean_coordination(pop.coordination_20, 20), mean_coordination(pop.coordination_100, 100)]
        }))
        .unwrap(),
    )?;
    let dir = out.join("agglomerates");
    std::fs::create_dir_all(&dir).map_err(|e| format!("cannot create {}: {e}", dir.display()))?;
    let mut exported = Vec::new();
    let d = sys.model.material.diameter;
    for (e, chosen) in cfg.export.iter().zip(pick(&aggs, &cfg.export, d)) {
        let Some(k) = chosen else { continue };
        let a = &aggs[k];
        let path = dir.join(format!("{}.h5", e.name));
        let distance = target_distance(a, d, e);
        let config = serde_json::json!({ "stage1": cfg, "target_size": e.size, "target_rg_over_d": e.rg_over_d, "target_coordination_moment": e.coordination_moment, "target_rank": e.rank, "Rg_over_d": a.rg / d, "coordination_moment": a.coordination_moment, "distance": distance, "time": sim.ns.time }).to_string();
        let prov = Provenance { tool: "turb-agglom".into(), version: crate::VERSION.into(), config, sim_time: sim.ns.time };
        let contacts = write_grown(&path, sys, a, prov).map_err(|e| e.to_string())?;
        exported.push(Exported { name: e.name.clone(), n: a.n, rg_over_d: a.rg / d, coordination: 2.0 * contacts as f64 / a.n as f64, coordination_moment: a.coordination_moment.is_finite().then_some(a.coordination_moment), distance, path });
    }
    let summary = GrowSummary {
        config: cfg.clone(),
        time: sim.ns.time,
        steps: sim.ns.step,
        agglomerates: aggs.len(),
        largest: aggs.iter().take(5).map(|a| a.n).collect(),
        d_f: fit.map(|f| f.0),
        k_f: fit.map(|f| f.1),
        fit_count: count,
        exported,
    };
    write_text(&out.join("grow.json"), &serde_json::to_string_pretty(&summary).unwrap())?;
    Ok(summary)
}

/// Export again (other targets) from a saved growth state (`final_state.h5`
/// or `checkpoint.h5` of the growth).
pub fn export_from_state(cfg: &TurbConfig, out: &Path, state: &Path) -> Result<GrowSummary, Stage1Error> {
    let dir = state.parent().unwrap_or(Path::new("."));
    let tmp = std::env::temp_dir().join(format!("turb-agglom-export-{}", std::process::id()));
    std::fs::create_dir_all(&tmp).map_err(|e| Stage1Error::Run(e.to_string()))?;
    // resume() reads <dir>/checkpoint.h5: point it at the state file.
    let link = tmp.join("checkpoint.h5");
    std::fs::copy(state, &link).map_err(|e| Stage1Error::Input(format!("{}: cannot read ({e})", state.display())))?;
    let sim = TurbSim::resume(cfg.clone(), &tmp).map_err(|e| Stage1Error::Input(e.replace(&link.display().to_string(), &state.display().to_string())))?;
    let _ = std::fs::remove_dir_all(&tmp);
    let _ = dir;
    if sim.phase != Phase::Grow {
        return Err(Stage1Error::Input(format!("{}: a spin-up state has no particles to export", state.display())));
    }
    std::fs::create_dir_all(out).map_err(|e| Stage1Error::Run(format!("cannot create {}: {e}", out.display())))?;
    finish(cfg, &sim, out).map_err(Stage1Error::Run)
}
