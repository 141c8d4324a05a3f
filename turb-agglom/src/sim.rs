//! The stage-1 run (docs/methods.md §2): spin-up of forced turbulence without
//! particles, then growth of agglomerates from seeded particles, with
//! statistics, checkpoints, the fractal fit and the export.
//!
//! Output folder:
//! ```text
//! spinup_stats.csv       t, E, ε, u', λ, Re_λ, η, τ_η, u_η, k_max η, L, T_L, skewness, Δt
//! spectrum.csv           k, E(k) averaged over the statistics window, E(k) at the end
//! turbulence.json        window means and standard deviations of the statistics
//! turbulence.h5          the spun-up field (Fourier coefficients; checkpoint format)
//! turbulence_u.h5/.xmf   its physical velocity (ParaView)
//! grow_stats.csv         fluid statistics and agglomerate counts over the growth
//! sizes.csv              t, N, number of agglomerates of N particles
//! fractal_stats.csv      the fractal fits (N ≥ fit_min_size, N ≥ 20) and mean coordinations over the growth
//! fractal.csv            N, Rg_over_r, coordination, coordination_moment (μ, docs/methods.md §5) of every agglomerate with N ≥ fit_min_size at the end
//! fractal_fit.json       N = k_f (Rg/r)^d_f, least squares in log–log, at the end
//! agglomerates/NAME.h5   exported agglomerates (agglomerate files)
//! checkpoint.h5          the latest state (spin-up or growth); --resume continues
//! ```
use crate::config::TurbConfig;
use crate::particles::{seed_particles, ParticleCoupling};
use crate::spectral::stats::{self, TurbStats};
use crate::spectral::{NsParams, SpectralNs, Viscous, BOX, C64};
use data_schema::{Checkpoint, Material};
use dem::coupling::BLOW_UP_SPEED;
use run_control::schedule::Schedule;
use std::path::{Path, PathBuf};

/// Which part of the run the state belongs to.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Phase {
    Spinup,
    Grow,
}

data_schema::series_row!(
    /// One row of sizes.csv (and of the checkpoint's `size_rows`): how many
    /// agglomerates of one size at one time.
    SizeRow {
        t => "t",
        /// Agglomerate size (particles).
        n => "N",
        /// Agglomerates of that size.
        count => "count",
    }
);

data_schema::series_row!(
    /// One row of grow_stats.csv (and of the checkpoint's `grow_rows`).
    GrowRow {
        t => "t",
        /// Kinetic energy of the fluid.
        energy => "E",
        dissipation => "epsilon",
        re_lambda => "Re_lambda",
        kmax_eta => "kmax_eta",
        dt => "dt",
        /// Collision sub-steps of the last step.
        n_sub => "n_sub",
        agglomerates => "agglomerates",
        /// Particles in no agglomerate.
        lone => "lone",
        in_agglomerates => "in_agglomerates",
        mean_size => "mean_size",
        /// The five largest agglomerates' sizes.
        largest1 => "largest1",
        largest2 => "largest2",
        largest3 => "largest3",
        largest4 => "largest4",
        largest5 => "largest5",
        /// Mean |v − u| at the start of the last step.
        mean_slip => "mean_slip",
        fluid_momentum_x => "fluid_momentum_x",
        particle_momentum_x => "particle_momentum_x",
        /// Void fraction ε = 1 − c at the particles in the last step: smallest and mean (docs/methods.md §3; NaN before the first step).
        eps_min => "eps_min",
        eps_mean => "eps_mean",
    }
);

data_schema::series_row!(
    /// One row of fractal_stats.csv (and of the checkpoint's
    /// `fractal_rows`): the population the calibration compares with the
    /// study's (docs/methods.md §2, [`crate::export::Population`]), at each
    /// statistics time of the growth, so a stop time can be chosen from one
    /// run. NaN where there is nothing to fit or average.
    FractalRow {
        t => "t",
        /// N = k_f (Rg/r)^d_f over N ≥ fit_min_size: d_f, k_f, agglomerates fitted.
        d_f => "d_f",
        k_f => "k_f",
        fitted => "fitted",
        /// The same over N ≥ 20.
        d_f_20 => "d_f_N20",
        k_f_20 => "k_f_N20",
        fitted_20 => "fitted_N20",
        /// Mean coordination over N ≥ 20 and N ≥ 100.
        coordination_20 => "coordination_N20",
        coordination_100 => "coordination_N100",
    }
);

pub struct TurbSim {
    pub cfg: TurbConfig,
    pub out: PathBuf,
    pub ns: SpectralNs,
    pub parts: Option<ParticleCoupling>,
    pub phase: Phase,
    /// Spin-up statistics rows.
    pub spin_rows: Vec<TurbStats>,
    pub grow_rows: Vec<GrowRow>,
    pub fractal_rows: Vec<FractalRow>,
    /// (t, N, count).
    pub size_rows: Vec<SizeRow>,
    /// Time-summed spectrum over the statistics window, and the number of samples.
    pub spectrum_sum: Vec<f64>,
    pub spectrum_samples: u64,
    /// Time the growth started.
    pub grow_t0: f64,
    /// The time loop's callbacks and their schedules.
    pub callbacks: Callbacks,
}

/// Why [`TurbSim::run`] stopped before the end of its phase.
#[derive(Clone, Debug, PartialEq)]
pub enum RunStop {
    /// A blow-up or an I/O error (the message names the last good checkpoint).
    Failed(String),
    /// A signal: the checkpoint and the tables were written at `time`, `step`.
    Interrupted { signal: run_control::stop::Signal, time: f64, step: u64 },
}

impl std::fmt::Display for RunStop {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            RunStop::Failed(s) => write!(f, "{s}"),
            RunStop::Interrupted { signal, time, step } => write!(f, "stopped by {signal} at t = {time:.4} (step {step}); the checkpoint and the tables were written"),
        }
    }
}

/// The callbacks of stage 1's time loop, each on its schedule ([`run_control::schedule`]).
#[derive(Clone, Debug, PartialEq)]
pub struct Callbacks {
    /// Largest fluid speed at most [`BLOW_UP_SPEED`] (finite): every step.
    pub blow_up_check: Schedule,
    /// Statistics rows (spin-up or growth): every `stats_every` from the phase's start.
    pub stats: Schedule,
    /// The checkpoint and the tables so far: every `checkpoint_every` steps.
    pub checkpoints: Schedule,
}

impl Callbacks {
    fn new(cfg: &TurbConfig, t0: f64) -> Self {
        Self { blow_up_check: Schedule::EveryStep, stats: Schedule::every_time(cfg.stats_every, t0, 1e-9), checkpoints: Schedule::every_steps(cfg.checkpoint_every) }
    }
}

fn err<E: std::fmt::Display>(e: E) -> String {
    e.to_string()
}

impl TurbSim {
    fn params(cfg: &TurbConfig) -> NsParams {
        NsParams {
            n: cfg.grid,
            nu: cfg.nu,
            dealias: cfg.dealias,
            viscous: Viscous::IntegratingFactor,
            power: cfg.power,
            k_force: cfg.k_force,
            cfl: cfg.cfl,
            dt_max: cfg.dt_max,
            dt_fixed: None,
            seed: cfg.seed,
        }
    }

    /// The spectral solver of a configuration; it keeps ∂u/∂t from the
    /// start (spin-up included, so growth's first step has it) when the
    /// secondary forces need `Du/Dt`.
    fn solver(cfg: &TurbConfig) -> SpectralNs {
        let mut ns = SpectralNs::new(Self::params(cfg));
        if cfg.forces.need_acceleration() {
            ns.track_acceleration();
        }
        ns
    }

    /// A fresh spin-up from the random initial field.
    pub fn new_spinup(cfg: TurbConfig, out: &Path) -> Self {
        let mut ns = Self::solver(&cfg);
        crate::turbulence::random_field(&mut ns, cfg.initial_u_rms, cfg.initial_k_peak, cfg.seed);
        Self { out: out.to_path_buf(), ns, parts: None, phase: Phase::Spinup, spin_rows: vec![], grow_rows: vec![], fractal_rows: vec![], size_rows: vec![], spectrum_sum: vec![], spectrum_samples: 0, grow_t0: 0.0, callbacks: Callbacks::new(&cfg, 0.0), cfg }
    }

    /// Start the growth from a spun-up field: seed the particles, moving with
    /// the fluid at their centres (Ω = 0: the viscous torque relaxes it in
    /// 0.3 τ_p).
    pub fn new_grow(cfg: TurbConfig, out: &Path, field: &Path) -> Result<Self, String> {
        let mut ns = Self::solver(&cfg);
        let c = Checkpoint::read(field).map_err(err)?;
        load_field(&mut ns, &c, field, &cfg)?;
        let t0 = ns.time;
        let material = cfg.material();
        material.validate().map_err(|(f, p)| format!("material {f}: {p}"))?;
        let p = seed_particles(cfg.particles, &material, cfg.seed.wrapping_add(17))?;
        let mut parts = ParticleCoupling::new(p, material, cfg.grid, cfg.nu, cfg.two_way, cfg.blob_radius, cfg.forces);
        let mut u: [Vec<f64>; 3] = std::array::from_fn(|_| vec![0.0; ns.fft.physical_len()]);
        ns.velocity(&mut u);
        let up = parts.velocity_at([&u[0], &u[1], &u[2]]);
        parts.dem.particles.vel.copy_from_slice(&up);
        Ok(Self {
            out: out.to_path_buf(),
            ns,
            parts: Some(parts),
            phase: Phase::Grow,
            spin_rows: vec![],
            grow_rows: vec![],
            fractal_rows: vec![],
            size_rows: vec![],
            spectrum_sum: vec![],
            spectrum_samples: 0,
            grow_t0: t0,
            callbacks: Callbacks::new(&cfg, t0),
            cfg,
        })
    }

    /// End time of the current phase.
    pub fn t_end(&self) -> f64 {
        match self.phase {
            Phase::Spinup => self.cfg.spinup_time,
            Phase::Grow => self.grow_t0 + self.cfg.grow_time,
        }
    }

    /// One time step (with the particles in the growth phase), its CFL Δt
    /// capped at `dt_cap`.
    pub fn step(&mut self, dt_cap: f64) -> Result<(), String> {
        let r = match self.parts.as_mut() {
            Some(p) => self.ns.advance_capped(dt_cap, Some(p)),
            None => self.ns.advance_capped(dt_cap, None),
        };
        r.map_err(|e| format!("the run blew up at step {}, t = {:.5}: {e}", self.ns.step, self.ns.time))
    }

    /// The blow-up check on the fluid (the particles are checked by the
    /// exchange in every step): max |u_i| on the grid at most [`BLOW_UP_SPEED`].
    fn check(&self) -> Result<(), String> {
        let m = self.ns.max_speed.iter().cloned().fold(0.0, f64::max);
        if !(m <= BLOW_UP_SPEED) {
            return Err(format!("the run blew up at step {}, t = {:.5}: max |u_i| = {m} on the grid", self.ns.step, self.ns.time));
        }
        Ok(())
    }

    /// Run the callbacks due at the current time and step: the blow-up
    /// check, the statistics, the checkpoint.
    pub fn callbacks(&mut self) -> Result<(), String> {
        let (t, step) = (self.ns.time, self.ns.step);
        if self.callbacks.blow_up_check.due(t, step) {
            self.check()?;
        }
        if self.callbacks.stats.due(t, step) {
            self.observe();
        }
        if self.callbacks.checkpoints.due(t, step) {
            self.write_checkpoint()?;
        }
        Ok(())
    }

    /// Record a statistics row of the current phase.
    fn observe(&mut self) {
        let t = self.ns.time;
        match self.phase {
            Phase::Spinup => {
                self.spin_rows.push(stats::measure(&mut self.ns));
                if t >= self.cfg.spinup_time - self.cfg.stats_window - 1e-9 {
                    let spec = self.ns.spectrum();
                    if self.spectrum_sum.len() < spec.len() {
                        self.spectrum_sum.resize(spec.len(), 0.0);
                    }
                    for (a, b) in self.spectrum_sum.iter_mut().zip(&spec) {
                        *a += b;
                    }
                    self.spectrum_samples += 1;
                }
            }
            Phase::Grow => self.observe_growth(),
        }
    }

    fn observe_growth(&mut self) {
        let t = self.ns.time;
        let spec = self.ns.spectrum();
        let s = stats::from_spectrum(&spec, self.ns.p.nu, self.ns.k_max());
        let fluid_px = self.ns.mean_velocity()[0] * BOX.powi(3) * Material::default().density_fluid;
        let parts = self.parts.as_mut().expect("growth has particles");
        // The agglomerates as the export sees them (largest first), so the
        // last row's sums are fractal_fit.json's, bit for bit.
        let aggs = crate::export::grown(&parts.dem);
        let p = &parts.dem.particles;
        let pop = crate::export::Population::of(&aggs, parts.dem.model.material.radius(), self.cfg.fit_min_size);
        let fit = |f: Option<(f64, f64, usize)>| f.map_or([f64::NAN; 3], |(d, k, n)| [d, k, n as f64]);
        let ([d_f, k_f, fitted], [d_f_20, k_f_20, fitted_20]) = (fit(pop.fit), fit(pop.fit_20));
        self.fractal_rows.push(FractalRow { t, d_f, k_f, fitted, d_f_20, k_f_20, fitted_20, coordination_20: pop.coordination_20.1, coordination_100: pop.coordination_100.1 });
        let sizes: Vec<usize> = aggs.iter().map(|a| a.n).collect();
        let in_agg: usize = sizes.iter().sum();
        let mean = if sizes.is_empty() { 0.0 } else { in_agg as f64 / sizes.len() as f64 };
        let largest = |k: usize| sizes.get(k).copied().unwrap_or(0) as f64;
        let slip = parts.exchange.mean_slip;
        let eps = parts.exchange.void_fraction();
        let particle_px = p.momentum().x;
        self.grow_rows.push(GrowRow {
            t,
            energy: s.energy,
            dissipation: s.dissipation,
            re_lambda: s.re_lambda,
            kmax_eta: s.kmax_eta,
            dt: self.ns.dt,
            n_sub: parts.exchange.n_sub as f64,
            agglomerates: sizes.len() as f64,
            lone: (p.len() - in_agg) as f64,
            in_agglomerates: in_agg as f64,
            mean_size: mean,
            largest1: largest(0),
            largest2: largest(1),
            largest3: largest(2),
            largest4: largest(3),
            largest5: largest(4),
            mean_slip: slip,
            fluid_momentum_x: fluid_px,
            particle_momentum_x: particle_px,
            eps_min: eps.min,
            eps_mean: eps.mean,
        });
        let mut count = std::collections::BTreeMap::new();
        for s in &sizes {
            *count.entry(*s).or_insert(0usize) += 1;
        }
        for (nn, c) in count {
            self.size_rows.push(SizeRow { t, n: nn as f64, count: c as f64 });
        }
    }

    /// Largest agglomerate now (growth phase).
    pub fn largest(&self) -> usize {
        self.grow_rows.last().map(|r| r.largest1 as usize).unwrap_or(0)
    }

    /// Run the current phase to its end (or the stop size) through
    /// [`run_control::stage::run`]: step (Δt capped so as not to overshoot
    /// the end), the due callbacks, `progress`. After
    /// each step a stop request ([`run_control::stop`]: SIGTERM, SIGINT)
    /// writes the checkpoint and the tables and returns
    /// [`RunStop::Interrupted`].
    pub fn run(&mut self, progress: impl FnMut(&TurbSim)) -> Result<(), RunStop> {
        run_control::stage::run(self, progress)
    }

    /// Whether the growth's stop rule has fired (an agglomerate of `stop_at_size`).
    fn stop_rule(&self) -> bool {
        self.phase == Phase::Grow && self.cfg.stop_at_size.is_some_and(|s| self.largest() >= s)
    }

    /// A failed step or callback, with where to resume from.
    fn failed(&self, e: String) -> RunStop {
        RunStop::Failed(format!("{e}\nThe last good checkpoint is {}; resume with --resume once the cause is fixed (e.g. a smaller cfl).", self.checkpoint_path().display()))
    }

    pub fn checkpoint_path(&self) -> PathBuf {
        self.out.join("checkpoint.h5")
    }

    /// The complete state as a checkpoint.
    pub fn checkpoint(&self) -> Checkpoint {
        let mut c = Checkpoint::new("turb-agglom");
        field_into(&self.ns, &mut c, &self.cfg);
        c.scalars.insert("phase".into(), if self.phase == Phase::Grow { 1.0 } else { 0.0 });
        c.scalars.insert("grow_t0".into(), self.grow_t0);
        c.scalars.insert("next_stats".into(), self.callbacks.stats.next_time().expect("a time interval"));
        c.scalars.insert("spectrum_samples".into(), self.spectrum_samples as f64);
        c.f64s.insert("spectrum_sum".into(), self.spectrum_sum.clone());
        c.f64s.insert("spin_rows".into(), self.spin_rows.iter().flat_map(|r| r.to_array()).collect());
        c.f64s.insert("grow_rows".into(), self.grow_rows.iter().flat_map(|r| r.to_array()).collect());
        c.f64s.insert("size_rows".into(), self.size_rows.iter().flat_map(|r| r.to_array()).collect());
        c.f64s.insert("fractal_rows".into(), self.fractal_rows.iter().flat_map(|r| r.to_array()).collect());
        if let Some(p) = &self.parts {
            dem::io::save_state(&p.dem, &mut c);
            c.f64s.insert("impulse".into(), p.exchange.impulse.iter().flat_map(|x| [x.x, x.y, x.z]).collect());
            c.scalars.insert("n_sub".into(), p.exchange.n_sub as f64);
            c.scalars.insert("particle_steps".into(), p.steps as f64);
        }
        c
    }

    /// Write the checkpoint (atomically) and the tables so far.
    pub fn write_checkpoint(&self) -> Result<(), String> {
        std::fs::create_dir_all(&self.out).map_err(|e| format!("cannot create {}: {e}", self.out.display()))?;
        self.checkpoint().write(&self.checkpoint_path()).map_err(err)?;
        self.write_tables()
    }

    /// Continue from a checkpoint (the configuration must be the one that wrote it).
    pub fn resume(cfg: TurbConfig, out: &Path) -> Result<Self, String> {
        let path = out.join("checkpoint.h5");
        if !path.exists() {
            return Err(format!("{}: no checkpoint to resume from", path.display()));
        }
        let c = Checkpoint::read(&path).map_err(err)?;
        if c.tool != "turb-agglom" {
            return Err(format!("{}: written by {:?}, not turb-agglom", path.display(), c.tool));
        }
        let bad = |e: data_schema::SchemaError| e.to_string();
        let phase = if c.scalar(&path, "phase").map_err(bad)? == 1.0 { Phase::Grow } else { Phase::Spinup };
        let mut sim = Self::new_spinup(cfg, out);
        load_field(&mut sim.ns, &c, &path, &sim.cfg)?;
        sim.phase = phase;
        sim.grow_t0 = c.scalar(&path, "grow_t0").map_err(bad)?;
        sim.callbacks.stats.resume_at(c.scalar(&path, "next_stats").map_err(bad)?);
        sim.spectrum_samples = c.scalar(&path, "spectrum_samples").map_err(bad)? as u64;
        sim.spectrum_sum = c.f64s(&path, "spectrum_sum", None).map_err(bad)?.to_vec();
        fn rows<const K: usize>(v: &[f64]) -> Vec<[f64; K]> {
            v.chunks_exact(K).map(|r| r.try_into().unwrap()).collect()
        }
        sim.spin_rows = rows(c.f64s(&path, "spin_rows", None).map_err(bad)?).into_iter().map(TurbStats::from_array).collect();
        sim.grow_rows = rows(c.f64s(&path, "grow_rows", None).map_err(bad)?).into_iter().map(GrowRow::from_array).collect();
        sim.size_rows = rows(c.f64s(&path, "size_rows", None).map_err(bad)?).into_iter().map(SizeRow::from_array).collect();
        // Absent from checkpoints of earlier builds: the series then starts at the resume.
        if let Some(v) = c.f64s.get("fractal_rows") {
            if v.len() % FractalRow::COLUMNS.len() != 0 {
                return Err(format!("{}: fractal_rows: {} values, not a whole number of {}-value rows", path.display(), v.len(), FractalRow::COLUMNS.len()));
            }
            sim.fractal_rows = rows(v).into_iter().map(FractalRow::from_array).collect();
        }
        if phase == Phase::Grow {
            let pos = dem::io::unflat(c.f64s(&path, "pos", None).map_err(bad)?);
            let n = pos.len();
            let material = sim.cfg.material();
            let mut p = dem::Particles::default();
            for x in &pos {
                p.push(*x, material.radius(), &material, 0);
            }
            let mut parts = ParticleCoupling::new(p, material, sim.cfg.grid, sim.cfg.nu, sim.cfg.two_way, sim.cfg.blob_radius, sim.cfg.forces);
            dem::io::restore_state(&mut parts.dem, &c, &path)?;
            parts.exchange.impulse = dem::io::unflat(c.f64s(&path, "impulse", Some(3 * n)).map_err(bad)?);
            parts.exchange.n_sub = c.scalar(&path, "n_sub").map_err(bad)? as usize;
            // Absent from checkpoints of earlier builds: count from the resume.
            parts.steps = c.scalars.get("particle_steps").map_or(0, |&s| s as u64);
            sim.parts = Some(parts);
        }
        Ok(sim)
    }

    /// Write the CSV tables of the current phase (atomically).
    pub fn write_tables(&self) -> Result<(), String> {
        std::fs::create_dir_all(&self.out).map_err(|e| format!("cannot create {}: {e}", self.out.display()))?;
        let w = |name: &str, text: String| write_text(&self.out.join(name), &text);
        if !self.spin_rows.is_empty() {
            let mut s = format!("{}\n", TurbStats::COLUMNS.join(","));
            for r in &self.spin_rows {
                s += &join(&r.to_array());
            }
            w("spinup_stats.csv", s)?;
        }
        if !self.grow_rows.is_empty() {
            let mut s = format!("{}\n", GrowRow::COLUMNS.join(","));
            for r in &self.grow_rows {
                s += &join(&r.to_array());
            }
            w("grow_stats.csv", s)?;
            let mut s = format!("{}\n", SizeRow::COLUMNS.join(","));
            for r in &self.size_rows {
                s += &join(&r.to_array());
            }
            w("sizes.csv", s)?;
            let mut s = format!("{}\n", FractalRow::COLUMNS.join(","));
            for r in &self.fractal_rows {
                s += &join(&r.to_array());
            }
            w("fractal_stats.csv", s)?;
        }
        Ok(())
    }

    /// After the spin-up: the field file, its physical velocity for
    /// ParaView, the spectrum and the window statistics. Returns the summary.
    pub fn finish_spinup(&mut self) -> Result<serde_json::Value, String> {
        self.write_tables()?;
        let mut c = Checkpoint::new("turb-agglom turbulence");
        field_into(&self.ns, &mut c, &self.cfg);
        c.write(&self.out.join("turbulence.h5")).map_err(err)?;
        let n = self.cfg.grid;
        let mut u: [Vec<f64>; 3] = std::array::from_fn(|_| vec![0.0; n * n * n]);
        self.ns.velocity(&mut u);
        let uv: Vec<[f64; 3]> = (0..n * n * n).map(|k| [u[0][k], u[1][k], u[2][k]]).collect();
        let h = BOX / n as f64;
        let geom = data_schema::xdmf::GridGeometry { n: [n; 3], origin: [0.0; 3], spacing: [h; 3] };
        data_schema::xdmf::write_grid_fields(&self.out.join("turbulence_u.h5"), &self.out.join("turbulence_u.xmf"), &geom, &[data_schema::xdmf::Attribute { name: "u", values: data_schema::xdmf::Values::Vector(&uv) }], Some(self.ns.time)).map_err(err)?;
        // Spectrum: window average and final.
        let fin = self.ns.spectrum();
        let ns_ = self.spectrum_samples.max(1) as f64;
        let mut s = "k,E_mean,E_final\n".to_string();
        for k in 0..fin.len().max(self.spectrum_sum.len()) {
            s += &format!("{k},{},{}\n", self.spectrum_sum.get(k).copied().unwrap_or(0.0) / ns_, fin.get(k).copied().unwrap_or(0.0));
        }
        write_text(&self.out.join("spectrum.csv"), &s)?;
        let from = self.cfg.spinup_time - self.cfg.stats_window - 1e-9;
        let window: Vec<[f64; TurbStats::WIDTH]> = self.spin_rows.iter().filter(|r| r.time >= from).map(|r| r.to_array()).collect();
        let names = TurbStats::COLUMNS;
        let mut summary = serde_json::Map::new();
        summary.insert("window".into(), serde_json::json!([from.max(0.0), self.cfg.spinup_time]));
        summary.insert("samples".into(), serde_json::json!(window.len()));
        for (k, name) in names.iter().enumerate().skip(1) {
            let v: Vec<f64> = window.iter().map(|r| r[k]).collect();
            let m = v.iter().sum::<f64>() / v.len().max(1) as f64;
            let sd = (v.iter().map(|x| (x - m).powi(2)).sum::<f64>() / (v.len().max(2) - 1) as f64).sqrt();
            summary.insert(name.to_string(), serde_json::json!({ "mean": m, "std": sd }));
        }
        let summary = serde_json::Value::Object(summary);
        write_text(&self.out.join("turbulence.json"), &serde_json::to_string_pretty(&summary).unwrap())?;
        Ok(summary)
    }
}

/// Stage 1 (either phase) in the time loop both stages share
/// ([`run_control::stage`]).
impl run_control::stage::Stage for TurbSim {
    type Config = (TurbConfig, PathBuf);
    type Error = RunStop;

    /// The phase's end time reached, or the growth's stop rule fired.
    fn done(&self) -> bool {
        !(self.ns.time < self.t_end() - 1e-9) || self.stop_rule()
    }

    /// One step, its CFL Δt capped so that the phase ends at its end time.
    fn advance(&mut self) -> Result<(), RunStop> {
        let left = self.t_end() - self.ns.time;
        self.step(left.max(1e-6)).map_err(|e| self.failed(e))
    }

    fn after_step(&mut self) -> Result<(), RunStop> {
        self.callbacks().map_err(|e| self.failed(e))
    }

    fn write_checkpoint(&mut self) -> Result<(), RunStop> {
        TurbSim::write_checkpoint(self).map_err(RunStop::Failed)
    }

    fn interrupted(&self, signal: run_control::stop::Signal) -> RunStop {
        RunStop::Interrupted { signal, time: self.ns.time, step: self.ns.step }
    }

    fn restore((cfg, out): (TurbConfig, PathBuf)) -> Result<Self, RunStop> {
        TurbSim::resume(cfg, &out).map_err(RunStop::Failed)
    }

    /// The first statistics row of a phase that has none yet.
    fn begin(&mut self) -> Result<(), RunStop> {
        if (self.ns.step == 0 || (self.phase == Phase::Grow && self.grow_rows.is_empty())) && self.callbacks.stats.due(self.ns.time, self.ns.step) {
            self.observe();
        }
        Ok(())
    }
}

/// Write a text file atomically; the error names the file.
pub fn write_text(path: &Path, text: &str) -> Result<(), String> {
    data_schema::atomic::write_text_atomic(path, text).map_err(|e| format!("{}: cannot write ({e})", path.display()))
}

fn join(r: &[f64]) -> String {
    let mut s = r.iter().map(|v| format!("{v}")).collect::<Vec<_>>().join(",");
    s.push('\n');
    s
}

/// The spectral state and the parameters that must match on reading.
fn field_into(ns: &SpectralNs, c: &mut Checkpoint, cfg: &TurbConfig) {
    for k in 0..3 {
        c.f64s.insert(format!("u_hat{k}"), ns.u_hat[k].iter().flat_map(|v| [v.re, v.im]).collect());
    }
    for (k, v) in cfg.field_params().into_iter().chain([("time", ns.time), ("step", ns.step as f64), ("dt", ns.dt), ("seed", cfg.seed as f64)]) {
        c.scalars.insert(k.into(), v);
    }
    // The last step's start, for ∂u/∂t (when tracked).
    if let Some(d) = &ns.dudt {
        for k in 0..3 {
            c.f64s.insert(format!("u_hat_prev{k}"), d.prev[k].iter().flat_map(|v| [v.re, v.im]).collect());
        }
        c.scalars.insert("dt_prev".into(), d.dt_prev);
    }
}

fn load_field(ns: &mut SpectralNs, c: &Checkpoint, path: &Path, cfg: &TurbConfig) -> Result<(), String> {
    let bad = |e: data_schema::SchemaError| e.to_string();
    for (k, want) in cfg.field_params() {
        let found = c.scalar(path, k).map_err(bad)?;
        if found != want {
            return Err(format!("{}: /scalars@{k}: the field was made with {k} = {found}, this configuration has {want}", path.display()));
        }
    }
    let len = ns.fft.spectral_len();
    for k in 0..3 {
        let v = c.f64s(path, &format!("u_hat{k}"), Some(2 * len)).map_err(bad)?;
        for (m, z) in ns.u_hat[k].iter_mut().enumerate() {
            *z = C64::new(v[2 * m], v[2 * m + 1]);
        }
    }
    ns.time = c.scalar(path, "time").map_err(bad)?;
    ns.step = c.scalar(path, "step").map_err(bad)? as u64;
    ns.dt = c.scalar(path, "dt").map_err(bad)?;
    // ∂u/∂t's last step, when tracked and stored (a field spun up without
    // it starts with ∂u/∂t = 0).
    if let (Some(d), Some(dt_prev)) = (&mut ns.dudt, c.scalars.get("dt_prev")) {
        for k in 0..3 {
            let v = c.f64s(path, &format!("u_hat_prev{k}"), Some(2 * len)).map_err(bad)?;
            for (m, z) in d.prev[k].iter_mut().enumerate() {
                *z = C64::new(v[2 * m], v[2 * m + 1]);
            }
        }
        d.dt_prev = *dt_prev;
    }
    Ok(())
}
