//! The coupled system: one coupled step, the callbacks and what they
//! record, and the time loop.
use crate::flow::FlowSolver;
use crate::operators::{vorticity, ShearGrid};
use rayon::prelude::*;
use data_schema::xdmf::{write_grid_fields, Attribute, GridGeometry, Values};
use data_schema::{AgglomerateRow, ContactRow, GlobalRow, PairRow, ParticleSnapshot, RunFile};
use dem::agglomerate::agglomerates;
use dem::coupling::{Exchange, BLOW_UP_SPEED};
use run_control::schedule::Schedule;
use dem::fluid_force::FluidForceModel;
use dem::{DemSystem, Vec3};
use super::{cross_pairs, BallisticPass, InitialStateReport, Kind, RunConfig, RunError};

/// The coupled system.
pub struct Simulation {
    pub cfg: RunConfig,
    pub flow: FlowSolver,
    pub dem: DemSystem,
    pub fluid_model: FluidForceModel,
    pub rg0: f64,
    pub x0: f64,
    /// Pair runs: the copies' first pass in ballistic motion ([`ballistic_pass`]), to say up front whether they
    /// would touch.
    pub ballistic: Option<BallisticPass>,
    pub gamma: f64,
    pub exchange: Exchange,
    pub(super) vort: [Vec<f64>; 3],
    /// The velocity of the previous step (for `∂u/∂t` in `Du/Dt`).
    pub(super) u_prev: [Vec<f64>; 3],
    /// `Du/Dt` on the grid (when a secondary force needs it), formed on
    /// the x slabs the particles reach.
    pub(super) accel: [Vec<f64>; 3],
    /// Which x slabs those are.
    pub(super) accel_slabs: Vec<bool>,
    pub record: RunFile,
    /// The time loop's callbacks and their schedules.
    pub callbacks: Callbacks,
    /// The live contacts at the last diagnostics row (for the contacts
    /// broken and formed since; kept in the checkpoint).
    pub(super) contacts_at_last_row: Option<Vec<[u32; 2]>>,
    /// Wall seconds spent in the fluid's own step (`FlowSolver::advance`)
    /// since the run started; the rest of [`Simulation::step`] is the
    /// particles' part (vorticity and Du/Dt at the particles, the exchange).
    /// For benchmarks: `make bench` splits the step with it.
    pub fluid_seconds: f64,
    /// The step the time loop ends at (set when it begins).
    pub(super) end_step: u64,
}

/// The callbacks of a run's time loop, each on its schedule
/// ([`run_control::schedule`]); [`Simulation::callbacks`] runs the due ones.
#[derive(Clone, Debug, PartialEq)]
pub struct Callbacks {
    /// Fluid speeds at most [`BLOW_UP_SPEED`] (and finite): every step (the
    /// particles are checked against the same bound by the exchange, in the step).
    pub blow_up_check: Schedule,
    /// A row per agglomerate, the pair contacts and the global row: every `diag_every`.
    pub diagnostics: Schedule,
    /// A particle snapshot: every `snapshot_every`.
    pub snapshots: Schedule,
    /// Field files (HDF5 + XDMF) at the listed `field_times`.
    pub fields: Schedule,
    /// The checkpoint and the run file so far: every `checkpoint_every` steps.
    pub checkpoints: Schedule,
}

impl Callbacks {
    /// The schedules of a run configuration (checkpoints: set by [`Simulation::run`]).
    pub fn new(cfg: &RunConfig) -> Self {
        let dt = cfg.flow.dt;
        let tol = 1e-9 * dt;
        Self {
            blow_up_check: Schedule::EveryStep,
            diagnostics: Schedule::every_time(cfg.diag_every, 0.0, tol),
            snapshots: Schedule::every_time(cfg.snapshot_every, 0.0, tol),
            fields: Schedule::at_times(&cfg.field_times, 0.5 * dt),
            checkpoints: Schedule::every_steps(0),
        }
    }
}

impl Simulation {
    /// `Du/Dt` on the grid as the particles saw it at the last step, on the
    /// x slabs their stencils reached (None when no secondary force needs it).
    pub fn acceleration(&self) -> Option<&[Vec<f64>; 3]> {
        self.fluid_model.forces.need_acceleration().then_some(&self.accel)
    }

    /// What the relaxation before t = 0 did (None: not relaxed).
    pub fn relaxation(&self) -> Option<dem::relax::RelaxReport> {
        self.record.info.relaxation.as_deref().and_then(|j| serde_json::from_str(j).ok())
    }

    /// How the contacts were prepared before t = 0 (None in runs resumed
    /// from files written before it was recorded).
    pub fn initial_state(&self) -> Option<InitialStateReport> {
        self.record.info.initial_state.as_deref().and_then(|j| serde_json::from_str(j).ok())
    }

    /// The adhesion number on the agglomerate's own Rg0, `γ/(μ S Rg0)`
    /// (the configured Ad when γ is set from the agglomerate's own Rg0).
    pub fn ad_own(&self) -> f64 {
        self.gamma / (self.fluid_model.viscosity * self.cfg.flow.shear_rate() * self.rg0)
    }

    /// The x slabs on which [`Simulation::acceleration`] was formed.
    pub fn acceleration_slabs(&self) -> &[bool] {
        &self.accel_slabs
    }

    /// Collision sub-steps per fluid step.
    pub fn n_sub(&self) -> usize {
        self.exchange.substeps(self.cfg.flow.dt)
    }

    /// One coupled fluid step: the fluid at `tⁿ` seen by the particles
    /// (u, ω and, for the pressure-gradient and added-mass forces,
    /// `Du/Dt = (uⁿ − uⁿ⁻¹)/Δt + (uⁿ·∇)uⁿ`, the time derivative backward
    /// and first order, the convective term second-order centred,
    /// [`dem::coupling::accel`]), the particles' step and their reaction,
    /// then the fluid step.
    pub fn step(&mut self) -> Result<(), RunError> {
        vorticity(&self.flow.g, &self.flow.u, &mut self.vort);
        let dt = self.cfg.flow.dt;
        if self.fluid_model.forces.need_acceleration() {
            // Du/Dt on the x slabs the particles' stencils reach (the
            // support plus two nodes), and uⁿ kept as the next step's uⁿ⁻¹
            // everywhere, in one pass.
            let grid = self.flow.g.uniform_grid();
            let reach = (dem::coupling::BLOB_CUTOFF * self.cfg.blob_radius_dx() + 2.0) * grid.spacing[0];
            self.accel_slabs.resize(grid.n[0], false);
            dem::coupling::accel::slabs_reached(&grid, self.dem.particles.pos.iter().map(|x| x.x), reach, &mut self.accel_slabs);
            let [a0, a1, a2] = &mut self.accel;
            let [p0, p1, p2] = &mut self.u_prev;
            let [u0, u1, u2] = &self.flow.u;
            dem::coupling::accel::backward_acceleration(&grid, [u0, u1, u2], [p0, p1, p2], 1.0 / dt, Some(&self.accel_slabs), [a0, a1, a2]);
        }
        let ([u0, u1, u2], [w0, w1, w2]) = (&self.flow.u, &self.vort);
        let accel = if self.fluid_model.forces.need_acceleration() {
            let [a0, a1, a2] = &self.accel;
            Some([a0.as_slice(), a1, a2])
        } else {
            None
        };
        let (step, time) = (self.flow.step, self.flow.time);
        self.exchange
            .advance_particles(&mut self.dem, &self.fluid_model, Vec3::zeros(), [u0, u1, u2], [w0, w1, w2], accel, dt)
            .map_err(|e| RunError::BlowUp(format!("step {step}, t = {time:.4}: {e}")))?;
        let [f0, f1, f2] = &mut self.flow.body_force;
        self.exchange.spread_reaction(self.fluid_model.density, [f0, f1, f2]);
        let t0 = std::time::Instant::now();
        self.flow.advance();
        self.fluid_seconds += t0.elapsed().as_secs_f64();
        Ok(())
    }

    /// The blow-up check on the fluid: every velocity component at most
    /// [`BLOW_UP_SPEED`] in magnitude (a NaN fails it), else the node is named.
    pub fn check(&self) -> Result<(), RunError> {
        let g = self.flow.g;
        for (c, name) in ["u", "v", "w"].iter().enumerate() {
            // `!(|v| ≤ 100)` also catches NaN; scan in parallel, locate only on failure.
            let bad = |v: &f64| !(v.abs() <= BLOW_UP_SPEED);
            if !self.flow.u[c].par_chunks(4096).any(|ch| ch.iter().any(bad)) {
                continue;
            }
            if let Some(k) = self.flow.u[c].iter().position(bad) {
                let (ix, iy, iz) = (k / (g.ny * g.nz), (k / g.nz) % g.ny, k % g.nz);
                return Err(RunError::BlowUp(format!(
                    "step {}, t = {:.4}: fluid {name} = {} at node ({ix}, {iy}, {iz}) = ({:.3}, {:.3}, {:.3})",
                    self.flow.step,
                    self.flow.time,
                    self.flow.u[c][k],
                    g.x(ix),
                    g.y(iy),
                    g.z(iz)
                )));
            }
        }
        Ok(())
    }

    /// Run the callbacks that are due at the current time and step, in a
    /// fixed order: the blow-up check, diagnostics and particle snapshot
    /// (one fluid interpolation and labelling for both), field snapshots,
    /// the checkpoint.
    pub fn callbacks(&mut self) -> Result<(), RunError> {
        let (t, step) = (self.flow.time, self.flow.step);
        if self.callbacks.blow_up_check.due(t, step) {
            self.check()?;
        }
        let diagnostics = self.callbacks.diagnostics.due(t, step);
        let snapshot = self.callbacks.snapshots.due(t, step);
        self.record(diagnostics, snapshot);
        for ft in self.callbacks.fields.matched_times(t) {
            let name = self.write_fields(ft)?;
            self.record.field_files.push(name);
        }
        if self.callbacks.checkpoints.due(t, step) {
            self.write_checkpoint()?;
        }
        Ok(())
    }

    /// Fluid velocity interpolated at the particles' current positions (the
    /// samples of the last step were taken before the particles moved, and
    /// at t = 0 there are none).
    fn fluid_velocity_at_particles(&mut self) -> Vec<Vec3> {
        let [u0, u1, u2] = &self.flow.u;
        self.exchange.velocity_at(&self.dem.particles.pos, [u0, u1, u2])
    }

    /// Record the diagnostics and/or a particle snapshot of the current
    /// state; the fluid velocity at the particles and the agglomerate
    /// labelling are computed once for both.
    fn record(&mut self, diagnostics: bool, snapshot: bool) {
        if !diagnostics && !snapshot {
            return;
        }
        let t = self.flow.time;
        let eps = if diagnostics { self.exchange.void_fraction_at(&self.dem.particles.pos, &self.dem.particles.radius) } else { Default::default() };
        let u_p = self.fluid_velocity_at_particles();
        let live = self.dem.live_contacts();
        let edges: Vec<[u32; 2]> = live.iter().map(|(pair, _)| *pair).collect();
        let p = &self.dem.particles;
        let (labels, stats) = agglomerates(&p.pos, &edges, &self.dem.domain);
        if diagnostics {
            for s in &stats {
                let mean_v = s.members.iter().map(|&i| p.vel[i].norm()).sum::<f64>() / s.n as f64;
                let mean_w = s.members.iter().map(|&i| (p.vel[i] - u_p[i]).norm()).sum::<f64>() / s.n as f64;
                self.record.agglomerates.push(AgglomerateRow { time: t, label: s.label as f64, n: s.n as f64, cx: s.centroid.x, cy: s.centroid.y, cz: s.centroid.z, rg: s.rg, coordination: s.coordination, mean_v, mean_w });
            }
            if self.cfg.kind == Kind::Pair {
                let (cross, force) = cross_pairs(&self.dem);
                self.record.pair.push(PairRow { time: t, cross_pairs: cross as f64, compressive_force: force });
            }
            let (broken, formed) = self.contacts_at_last_row.as_deref().map_or((0, 0), |before| dem::relax::contact_changes(before, &edges));
            let state = dem::relax::contact_state(p, &live, &self.dem.model);
            let yielded = |f: f64| (f * state.contacts as f64).round();
            self.record.contacts.push(ContactRow { time: t, contacts: state.contacts as f64, broken: broken as f64, formed: formed as f64, sliding: yielded(state.at_sliding_yield), rolling: yielded(state.at_rolling_yield) });
            self.contacts_at_last_row = Some(edges.clone());
            let flow_div = if self.flow.step > 0 { self.flow.max_divergence() } else { 0.0 };
            self.record.global.push(GlobalRow { time: t, agglomerates: stats.len() as f64, max_div: flow_div, kinetic_energy: p.kinetic_energy(), eps_min: eps.min, eps_mean: eps.mean });
        }
        if snapshot {
            let v3 = |v: &[Vec3]| -> Vec<[f64; 3]> { v.iter().map(|x| [x.x, x.y, x.z]).collect() };
            let mut coordination = vec![0u32; p.len()];
            for [i, j] in &edges {
                coordination[*i as usize] += 1;
                coordination[*j as usize] += 1;
            }
            let slip = p.vel.iter().zip(&u_p).map(|(v, u)| [v.x - u.x, v.y - u.y, v.z - u.z]).collect();
            self.record.snapshots.push(ParticleSnapshot {
                time: t,
                position: v3(&p.pos),
                velocity: v3(&p.vel),
                origin: p.origin.clone(),
                agglomerate: labels,
                compressive_force: self.dem.compressive_force(),
                slip,
                angular_velocity: v3(&p.omega),
                coordination,
                radius: p.radius.clone(),
            });
        }
    }

    /// Write u, u_rel, ω_rel and c at the current time; returns the XDMF name.
    pub fn write_fields(&mut self, label_time: f64) -> Result<String, RunError> {
        let g = self.flow.g;
        let s_rate = self.cfg.flow.shear_rate();
        vorticity(&g, &self.flow.u, &mut self.vort);
        let n = g.len();
        let mut u = vec![[0.0; 3]; n];
        let mut u_rel = vec![[0.0; 3]; n];
        let mut w_rel = vec![[0.0; 3]; n];
        let mut w_mag = vec![0.0; n];
        for ix in 0..g.nx {
            for iy in 0..g.ny {
                for iz in 0..g.nz {
                    let k = g.idx(ix, iy, iz);
                    u[k] = [self.flow.u[0][k], self.flow.u[1][k], self.flow.u[2][k]];
                    u_rel[k] = [u[k][0] - s_rate * g.y(iy), u[k][1], u[k][2]];
                    w_rel[k] = [self.vort[0][k], self.vort[1][k], self.vort[2][k] + s_rate];
                    w_mag[k] = (w_rel[k][0].powi(2) + w_rel[k][1].powi(2) + w_rel[k][2].powi(2)).sqrt();
                }
            }
        }
        let stem = format!("fields_t{:08.3}", label_time);
        let (h5, xmf) = (self.cfg.out.join(format!("{stem}.h5")), self.cfg.out.join(format!("{stem}.xmf")));
        let geom = GridGeometry { n: [g.nx, g.ny, g.nz], origin: [-ShearGrid::HALF; 3], spacing: [g.hx, g.hy, g.hz] };
        let attrs = [
            Attribute { name: "u", values: Values::Vector(&u) },
            Attribute { name: "u_rel", values: Values::Vector(&u_rel) },
            Attribute { name: "omega_rel", values: Values::Vector(&w_rel) },
            Attribute { name: "omega_rel_mag", values: Values::Scalar(&w_mag) },
            Attribute { name: "c", values: Values::Scalar(self.exchange.concentration()) },
        ];
        write_grid_fields(&h5, &xmf, &geom, &attrs, Some(self.flow.time)).map_err(|e| RunError::Io(e.to_string()))?;
        Ok(format!("{stem}.xmf"))
    }

    /// Run to the end time through [`run_control::stage::run`]: step, then
    /// the due callbacks, then `progress`; a checkpoint every
    /// `checkpoint_every` steps (0: never). A fresh run runs its callbacks
    /// at t = 0 first; a resumed one continues. After each step a stop
    /// request ([`run_control::stop`]: SIGTERM, SIGINT) writes the
    /// checkpoint and the run file and returns [`RunError::Interrupted`].
    pub fn run(&mut self, checkpoint_every: u64, progress: impl FnMut(&Simulation)) -> Result<(), RunError> {
        self.callbacks.checkpoints = Schedule::every_steps(checkpoint_every);
        run_control::stage::run(self, progress)
    }
}

/// Stage 2 in the time loop both stages share ([`run_control::stage`]).
impl run_control::stage::Stage for Simulation {
    type Config = RunConfig;
    type Error = RunError;

    fn done(&self) -> bool {
        self.flow.step >= self.end_step
    }

    fn advance(&mut self) -> Result<(), RunError> {
        self.step()
    }

    fn after_step(&mut self) -> Result<(), RunError> {
        self.callbacks()
    }

    fn write_checkpoint(&mut self) -> Result<(), RunError> {
        Simulation::write_checkpoint(self)
    }

    fn interrupted(&self, signal: run_control::stop::Signal) -> RunError {
        RunError::Interrupted { signal, time: self.flow.time, step: self.flow.step }
    }

    fn restore(cfg: RunConfig) -> Result<Self, RunError> {
        Simulation::resume(cfg)
    }

    /// A fresh run's callbacks at t = 0; the step the run ends at (the
    /// steps that reach `t_end`, the last one possibly past it).
    fn begin(&mut self) -> Result<(), RunError> {
        if self.flow.step == 0 {
            self.callbacks()?;
        }
        let steps = ((self.cfg.t_end - self.flow.time) / self.cfg.flow.dt - 1e-9).ceil().max(0.0) as u64;
        self.end_step = self.flow.step + steps;
        Ok(())
    }

    /// The last state is always recorded (classification reads it), even
    /// when t_end is not a multiple of the output intervals.
    fn end(&mut self) -> Result<(), RunError> {
        let t = self.flow.time;
        let eps = 1e-9 * self.cfg.flow.dt;
        let diagnostics = self.record.global.last().is_none_or(|r| r.time < t - eps);
        let snapshot = self.record.snapshots.last().is_none_or(|s| s.time < t - eps);
        self.record(diagnostics, snapshot);
        self.record.finished = true;
        Ok(())
    }
}
