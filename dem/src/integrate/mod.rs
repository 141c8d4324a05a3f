//! The multi-time-step integrator (docs/methods.md §1.5).
//!
//! Three nested steps: the fluid step Δt (owned by the stage), the particle
//! step Δt_p, over which the fluid forces are held (drag coefficient β,
//! lifts, pressure gradient evaluated once from the fluid sample at the
//! particle), and the collision sub-step h = Δt_p / n_sub, over which the
//! contacts are integrated. One sub-step is a velocity-Verlet step for the
//! contact forces with the held fluid forces integrated exactly:
//! ```text
//! v ← v + F_c h/(2m);  Ω ← Ω + M_c h/(2I)                   (half kick)
//! v ← u* + (v − u*) e^(−βh/m),  u* = u + F_held/β            (exact drag)
//! Ω ← ω/2 + (Ω − ω/2) e^(−β_R h/I)                            (exact torque)
//! x ← x + v h;  contacts at the new positions (springs advance with v h)
//! v ← v + F_c h/(2m);  Ω ← Ω + M_c h/(2I)                   (half kick)
//! ```
//! Without fluid it is plain velocity Verlet (energy-conserving for
//! conservative contacts); without contacts a lone particle relaxes exactly
//! as `v − u ∝ exp(−t/τ_p)`, `τ_p = m/(3πμdf)`.
//!
//! Only particles in or near contact need the sub-steps (§1.5): a particle
//! with no listed pair, no contact force and no wall within reach takes
//! the sub-steps up to the next list rebuild at once, in closed form
//! (`kernels::free_flight`: the same relaxation and the sum of the same drifts,
//! equal to round-off) or, when it may move skin/2 meanwhile, sub-step by
//! sub-step on its own ([`DemSystem::free_particles`]); the others' state
//! is gathered side by side for the stretch ([`BusySet`]).
//!
//! The momentum the fluid gave each particle over the particle step,
//! `J = m Δv − Σ F_c h`, is returned so that the stage can spread `−J/Δt_p`
//! back to the grid: the exchange conserves momentum exactly.
//!
//! The files: the system and its particle step here; the sub-step kernels
//! (the sub-step, free flight, pair forces and their sums) in `kernels`;
//! the particles that fly free through a stretch of sub-steps in `free`;
//! the queries of the contact state and the renumbering in `queries`.
use crate::contact::{ContactModel, PairForce, Wall};
use crate::domain::Domain;
use crate::fluid_force::{FluidForceModel, FluidSample};
use crate::neighbors::PairList;
use crate::particles::Particles;
use crate::Vec3;
use rayon::prelude::*;

mod free;
mod kernels;
mod queries;

use kernels::{contact_sum, evaluate_pairs, sub_step};

/// Particles, their contacts and the contact model.
#[derive(Clone, Debug)]
pub struct DemSystem {
    pub particles: Particles,
    pub pairs: PairList,
    pub model: ContactModel,
    pub domain: Domain,
    /// Simulated time.
    pub time: f64,
    /// Contact force and torque on each particle at the current state
    /// (part of the state: checkpoint them for a bitwise resume).
    pub contact_force: Vec<Vec3>,
    pub contact_torque: Vec<Vec3>,
    /// Whether `contact_force`/`contact_torque` belong to the current state.
    pub forces_current: bool,
    /// Below this much work (particles + listed pairs) the loops run on the
    /// calling thread: a collision sub-step of a few hundred particles takes
    /// microseconds, less than handing work to the thread pool costs. The
    /// chunking is the same either way, so the results are identical.
    pub par_min_work: usize,
    /// Plane walls the particles bounce off (docs/methods.md §4; none by default).
    pub walls: Vec<Wall>,
    /// Whether [`DemSystem::advance`] moves free particles (no listed
    /// pair, no wall within reach) through their sub-steps at once
    /// (default true; the results are those of sub-stepping every particle
    /// together to round-off, so this is only a switch for the test that
    /// says so).
    pub free_path: bool,
    pair_force: Vec<PairForce>,
    // Scratch of the particle step (no allocation inside steps).
    held: Vec<Held>,
    v_start: Vec<Vec3>,
    contact_impulse: Vec<Vec3>,
    /// Per particle, whether it takes the free path in the current
    /// stretch of sub-steps between two rebuilds of the list.
    free: Vec<bool>,
    /// Position, velocity, spin and contact impulse at the start of that
    /// stretch of the free particles stepped on their own (the pending ones
    /// keep theirs in the particle arrays until their closed-form move).
    seg_start: Vec<[Vec3; 4]>,
    /// Per particle, whether it is free and its closed-form move to the end
    /// of the stretch is still to be made ([`DemSystem::finish_free`]);
    /// `free_pending`: whether any is.
    pending: Vec<bool>,
    free_pending: bool,
    /// The other particles of that stretch, their state gathered side by side.
    busy: BusySet,
}

/// The busy particles of a stretch of sub-steps (those not free: listed
/// pairs, a contact force or a wall within reach), their state gathered
/// side by side while the free ones take the stretch at once: the busy
/// sub-steps then stream through a few arrays of the busy particles only
/// instead of picking them out of the particle arrays (bitwise the same
/// arithmetic). [`DemSystem::free_particles`] gathers it, a list rebuild
/// and the end of the particle step put it back ([`DemSystem::scatter_busy`]).
#[derive(Clone, Debug, Default)]
struct BusySet {
    /// The particle of each slot, in increasing order.
    index: Vec<u32>,
    /// Per listed pair, the slots of its two particles (a listed pair's
    /// particles are busy).
    pairs: Vec<[u32; 2]>,
    pos: Vec<Vec3>,
    vel: Vec<Vec3>,
    omega: Vec<Vec3>,
    impulse: Vec<Vec3>,
    force: Vec<Vec3>,
    torque: Vec<Vec3>,
    held: Vec<Held>,
    /// Where the particle was when the list was built.
    reference: Vec<Vec3>,
    radius: Vec<f64>,
    mass: Vec<f64>,
    /// Per particle, its slot (scratch for `pairs`).
    slot: Vec<u32>,
    /// Whether the slots hold the particles' current state (else the
    /// particle arrays do).
    live: bool,
}

/// Fluid coefficients held over a particle step.
#[derive(Clone, Copy, Debug, Default)]
struct Held {
    /// Translational inertia (m, or m + C_A m_f).
    m_in: f64,
    /// Drag coefficient β (0 without fluid).
    beta: f64,
    /// Steady velocity under drag plus held forces, u + F_held/β.
    u_star: Vec3,
    /// Held non-drag force when β = 0.
    f_held: Vec3,
    beta_r: f64,
    half_vort: Vec3,
    /// The drag relaxation over one collision sub-step h, `exp(−β h / m_in)`,
    /// and its exponent `β h / m_in`.
    decay: f64,
    rate: f64,
    /// The rotational relaxation over h, `exp(−β_R h / I)`, and its exponent.
    decay_r: f64,
    rate_r: f64,
    /// The half-kick factors `(h/2) / m_in` and `(h/2) / I`.
    kick: f64,
    kick_r: f64,
}

/// How many particles a rayon task handles (fixed, so results never depend
/// on the thread count; the work per item is independent anyway).
const CHUNK: usize = 256;
/// Default of [`DemSystem::par_min_work`]. At 4096 the busy particles of
/// the stage-1 bench's seeded state (about 5,000 particles and 2,650 pairs
/// among 46,656) run their sub-steps and pair forces on both threads: at
/// 8192 they ran on one (0.0078 and 0.0049 s per particle step at 2
/// threads, no faster than at 1; 0.0037 and 0.0027 s at 4096). A
/// sub-step of that set takes about 0.15 ms on one thread, well above a
/// thread-pool hand-off; stage 2's agglomerates (hundreds of particles)
/// stay below it.
pub const PAR_MIN_WORK: usize = 4096;

impl DemSystem {
    pub fn new(particles: Particles, model: ContactModel, domain: Domain, skin: f64) -> Self {
        let n = particles.len();
        Self {
            particles,
            pairs: PairList::new(skin),
            model,
            domain,
            time: 0.0,
            contact_force: vec![Vec3::zeros(); n],
            contact_torque: vec![Vec3::zeros(); n],
            forces_current: false,
            par_min_work: PAR_MIN_WORK,
            walls: Vec::new(),
            free_path: true,
            pair_force: Vec::new(),
            held: vec![Held::default(); n],
            v_start: vec![Vec3::zeros(); n],
            contact_impulse: vec![Vec3::zeros(); n],
            free: vec![false; n],
            seg_start: vec![[Vec3::zeros(); 4]; n],
            pending: vec![false; n],
            free_pending: false,
            busy: BusySet::default(),
        }
    }

    /// Number of particles.
    pub fn len(&self) -> usize {
        self.particles.len()
    }

    pub fn is_empty(&self) -> bool {
        self.particles.is_empty()
    }

    fn ensure_scratch(&mut self) {
        let n = self.particles.len();
        if self.held.len() != n {
            self.contact_force.resize(n, Vec3::zeros());
            self.contact_torque.resize(n, Vec3::zeros());
            self.held.resize(n, Held::default());
            self.v_start.resize(n, Vec3::zeros());
            self.contact_impulse.resize(n, Vec3::zeros());
            self.free.resize(n, false);
            self.seg_start.resize(n, [Vec3::zeros(); 4]);
            self.pending.resize(n, false);
            self.forces_current = false;
        }
    }

    /// Evaluate all contacts at the current positions, advancing the springs
    /// by `dt` (0 to evaluate without advancing history).
    pub fn compute_contact_forces(&mut self, dt: f64) {
        self.ensure_scratch();
        let rebuild = self.pairs.needs_rebuild(&self.particles, &self.domain);
        self.contact_forces(dt, rebuild, false);
    }

    /// [`DemSystem::compute_contact_forces`] with the rebuild decision made
    /// by the caller (the drift pass of a sub-step checks the displacements).
    /// With `busy_only`, pairs and sums run on the busy particles' gathered
    /// state ([`BusySet`]): the free ones have no listed pair and keep
    /// their zero force.
    fn contact_forces(&mut self, dt: f64, rebuild: bool, busy_only: bool) {
        if rebuild {
            self.pairs.rebuild(&self.particles, &self.domain, &self.model);
        }
        if busy_only {
            // The busy particles' gathered state (free ones have no listed
            // pair and keep their zero force).
            self.busy_forces(dt, false);
            return;
        }
        let par = self.particles.len() + self.pairs.pairs.len() >= self.par_min_work;
        let pl = &mut self.pairs;
        let p = &self.particles;
        evaluate_pairs(&self.model, &self.domain, &mut self.pair_force, &mut pl.state, &pl.consts, &pl.pairs, [&p.pos, &p.vel, &p.omega], par, dt);
        let (pl, pf, walls) = (&self.pairs, &self.pair_force, &self.walls);
        let body = |(c, (fs, ts)): (usize, (&mut [Vec3], &mut [Vec3]))| {
            for q in 0..fs.len() {
                let i = c * CHUNK + q;
                (fs[q], ts[q]) = contact_sum(pl, pf, walls, i, &p.pos[i], &p.vel[i], p.radius[i], p.mass[i]);
            }
        };
        if par {
            self.contact_force.par_chunks_mut(CHUNK).zip(self.contact_torque.par_chunks_mut(CHUNK)).enumerate().for_each(body);
        } else {
            self.contact_force.chunks_mut(CHUNK).zip(self.contact_torque.chunks_mut(CHUNK)).enumerate().for_each(body);
        }
        self.forces_current = true;
    }

    /// Advance by one particle step `dt_p` in `n_sub` collision sub-steps.
    ///
    /// `fluid` gives the fluid model and one sample per particle; without it
    /// the particles move in vacuum. Returns nothing; the fluid impulse per
    /// particle of this step is in `impulse_out` when given (length N).
    pub fn advance(&mut self, dt_p: f64, n_sub: usize, fluid: Option<(&FluidForceModel, &[FluidSample])>, impulse_out: Option<&mut [Vec3]>) {
        assert!(n_sub >= 1, "at least one collision sub-step");
        self.ensure_scratch();
        if !self.forces_current {
            self.compute_contact_forces(0.0);
        }
        let h = dt_p / n_sub as f64;
        let half = 0.5 * h;
        let p = &self.particles;
        // Hold the fluid coefficients over the particle step.
        self.held.par_chunks_mut(CHUNK).enumerate().for_each(|(c, hs)| {
            for (q, hd) in hs.iter_mut().enumerate() {
                let i = c * CHUNK + q;
                let m = p.mass[i];
                let held = match fluid {
                    None => Held { m_in: m, ..Held::default() },
                    Some((fm, samples)) => {
                        let s = &samples[i];
                        let d = 2.0 * p.radius[i];
                        let slip = (p.vel[i] - s.u).norm();
                        let beta = fm.drag_coefficient(d, slip, s.void_fraction);
                        let f_held = fm.held_force(d, &p.vel[i], &p.omega[i], s);
                        let u_star = if beta > 0.0 { s.u + f_held / beta } else { s.u };
                        let (m_in, beta_r) = (fm.inertia_mass(m, d), fm.torque_coefficient(d));
                        // The relaxation exponents over one sub-step (decay = e^(−rate)).
                        let (rate, rate_r) = (beta * h / m_in, beta_r * h / p.inertia[i]);
                        Held {
                            m_in,
                            beta,
                            u_star,
                            f_held,
                            beta_r,
                            half_vort: s.vorticity * 0.5,
                            decay: (-rate).exp(),
                            rate,
                            decay_r: (-rate_r).exp(),
                            rate_r,
                            ..Held::default()
                        }
                    }
                };
                *hd = Held { kick: half / held.m_in, kick_r: half / p.inertia[i], ..held };
            }
        });
        self.v_start.copy_from_slice(&self.particles.vel);
        self.contact_impulse.iter_mut().for_each(|j| *j = Vec3::zeros());
        // Free particles first, all sub-steps at once; `first_move` is the
        // first sub-step at which one of them moved too far for the list.
        let (mut seg, mut free_on, mut first_move) = (0, false, n_sub);
        if self.free_path {
            (free_on, first_move) = self.free_particles(h, 0, n_sub);
        }
        // Velocity Verlet per sub-step: half kick, drag, drift, forces, half
        // kick. The closing half kick of a sub-step and the opening one of
        // the next use the same forces, so they run in one pass (applied one
        // after the other, bitwise as in separate passes).
        // The busy particles' force sums and the next sub-step's kick and
        // drift in one pass (`moved_next`: whether one of them moved too far).
        let mut moved_next = None;
        for s in 0..n_sub {
            let mut rebuild = match moved_next.take() {
                Some(moved) => moved,
                None => self.kick_drift(h, s > 0, free_on),
            };
            if free_on && (rebuild || s == first_move) {
                // The list is rebuilt at this sub-step: the busy particles
                // go back to the particle arrays and the free ones take
                // their place at it first.
                self.scatter_busy();
                self.replay_free(h, seg, s + 1);
                rebuild = true;
            }
            if free_on && !rebuild && s + 1 < n_sub {
                moved_next = Some(self.busy_forces(h, true));
            } else {
                self.contact_forces(h, rebuild, free_on && !rebuild);
            }
            if rebuild && self.free_path && s + 1 < n_sub {
                // A new list: the particles free in it take the rest of the step at once.
                seg = s + 1;
                (free_on, first_move) = self.free_particles(h, seg, n_sub);
            }
        }
        self.scatter_busy();
        self.finish_free(h, seg, n_sub);
        self.closing_kick(h);
        self.time += dt_p;
        if let Some(out) = impulse_out {
            let p = &self.particles;
            for i in 0..p.len() {
                out[i] = (p.vel[i] - self.v_start[i]) * p.mass[i] - self.contact_impulse[i];
            }
        }
    }

    /// The busy particles' contact forces on their gathered state
    /// ([`BusySet`]; the pairs' history advanced by `h`) and, with `drift`,
    /// particle by particle in the same pass once its force is summed, the
    /// next sub-step's closing and opening half kicks and drift
    /// ([`DemSystem::kick_drift`] with `skip_free`): the same operations on
    /// each particle in the same order, one pass over the gathered state
    /// instead of two. Returns whether a busy particle moved too far for
    /// the list (false without `drift`).
    fn busy_forces(&mut self, h: f64, drift: bool) -> bool {
        let domain = self.domain;
        let par = self.particles.len() + self.pairs.pairs.len() >= self.par_min_work;
        let bs = &mut self.busy;
        debug_assert!(bs.live, "busy particles gathered");
        let pl = &mut self.pairs;
        evaluate_pairs(&self.model, &self.domain, &mut self.pair_force, &mut pl.state, &pl.consts, &bs.pairs, [&bs.pos, &bs.vel, &bs.omega], par, h);
        let (pl, pf, walls) = (&self.pairs, &self.pair_force, &self.walls);
        let (index, radius, mass, held, reference) = (&bs.index, &bs.radius, &bs.mass, &bs.held, &bs.reference);
        let body = |(c, (((((fs, ts), xs), vs), ws), js)): (usize, (((((&mut [Vec3], &mut [Vec3]), &mut [Vec3]), &mut [Vec3]), &mut [Vec3]), &mut [Vec3]))| {
            let mut moved = false;
            for q in 0..fs.len() {
                let b = c * CHUNK + q;
                (fs[q], ts[q]) = contact_sum(pl, pf, walls, index[b] as usize, &xs[q], &vs[q], radius[b], mass[b]);
                if drift {
                    sub_step(&mut xs[q], &mut vs[q], &mut ws[q], &mut js[q], &fs[q], &ts[q], &held[b], h, 2, &domain);
                    moved = moved || pl.displaced_too_far(&reference[b], &xs[q], &domain);
                }
            }
            moved
        };
        let moved = if index.len() + pl.pairs.len() >= self.par_min_work {
            bs.force.par_chunks_mut(CHUNK).zip(bs.torque.par_chunks_mut(CHUNK)).zip(bs.pos.par_chunks_mut(CHUNK)).zip(bs.vel.par_chunks_mut(CHUNK)).zip(bs.omega.par_chunks_mut(CHUNK)).zip(bs.impulse.par_chunks_mut(CHUNK)).enumerate().map(body).reduce(|| false, |a, b| a || b)
        } else {
            bs.force.chunks_mut(CHUNK).zip(bs.torque.chunks_mut(CHUNK)).zip(bs.pos.chunks_mut(CHUNK)).zip(bs.vel.chunks_mut(CHUNK)).zip(bs.omega.chunks_mut(CHUNK)).zip(bs.impulse.chunks_mut(CHUNK)).enumerate().map(body).fold(false, |a, b| a || b)
        };
        self.forces_current = true;
        moved
    }

    /// The opening half kick (after the previous sub-step's closing one
    /// when `close`), drag relaxation and drift of one sub-step. Returns
    /// whether the neighbour list must be rebuilt before the forces.
    /// With `skip_free`, only the busy particles move, in their gathered
    /// state (the free ones took their sub-steps in
    /// [`DemSystem::free_particles`]).
    fn kick_drift(&mut self, h: f64, close: bool, skip_free: bool) -> bool {
        let domain = self.domain;
        let p = &mut self.particles;
        let held = &self.held;
        let fc = &self.contact_force;
        let tc = &self.contact_torque;
        let imp = &mut self.contact_impulse;
        let pairs = &self.pairs;
        let built = pairs.built_for(p.len());
        let par = p.len() + pairs.pairs.len() >= self.par_min_work;
        let kicks = if close { 2 } else { 1 };
        if skip_free {
            // The busy particles, from their gathered state.
            let bs = &mut self.busy;
            debug_assert!(bs.live, "busy particles gathered");
            let (held, fc, tc, reference) = (&bs.held, &bs.force, &bs.torque, &bs.reference);
            let body = |(c, (((xs, vs), ws), js)): (usize, (((&mut [Vec3], &mut [Vec3]), &mut [Vec3]), &mut [Vec3]))| {
                let mut moved = false;
                for q in 0..xs.len() {
                    let b = c * CHUNK + q;
                    sub_step(&mut xs[q], &mut vs[q], &mut ws[q], &mut js[q], &fc[b], &tc[b], &held[b], h, kicks, &domain);
                    moved = moved || pairs.displaced_too_far(&reference[b], &xs[q], &domain);
                }
                moved
            };
            let par = bs.index.len() + pairs.pairs.len() >= self.par_min_work;
            return if par {
                bs.pos.par_chunks_mut(CHUNK).zip(bs.vel.par_chunks_mut(CHUNK)).zip(bs.omega.par_chunks_mut(CHUNK)).zip(bs.impulse.par_chunks_mut(CHUNK)).enumerate().map(body).reduce(|| false, |a, b| a || b)
            } else {
                bs.pos.chunks_mut(CHUNK).zip(bs.vel.chunks_mut(CHUNK)).zip(bs.omega.chunks_mut(CHUNK)).zip(bs.impulse.chunks_mut(CHUNK)).enumerate().map(body).fold(false, |a, b| a || b)
            };
        }
        let body = |(c, (((xs, vs), ws), js)): (usize, (((&mut [Vec3], &mut [Vec3]), &mut [Vec3]), &mut [Vec3]))| {
            let mut moved = false;
            for q in 0..xs.len() {
                let i = c * CHUNK + q;
                sub_step(&mut xs[q], &mut vs[q], &mut ws[q], &mut js[q], &fc[i], &tc[i], &held[i], h, kicks, &domain);
                moved = moved || (built && pairs.moved_too_far(i, &xs[q], &domain));
            }
            moved
        };
        let moved = if par {
            p.pos.par_chunks_mut(CHUNK).zip(p.vel.par_chunks_mut(CHUNK)).zip(p.omega.par_chunks_mut(CHUNK)).zip(imp.par_chunks_mut(CHUNK)).enumerate().map(body).reduce(|| false, |a, b| a || b)
        } else {
            p.pos.chunks_mut(CHUNK).zip(p.vel.chunks_mut(CHUNK)).zip(p.omega.chunks_mut(CHUNK)).zip(imp.chunks_mut(CHUNK)).enumerate().map(body).fold(false, |a, b| a || b)
        };
        moved || !built
    }

    /// The closing half kick of the last sub-step.
    fn closing_kick(&mut self, h: f64) {
        let half = 0.5 * h;
        let p = &mut self.particles;
        let held = &self.held;
        let fc = &self.contact_force;
        let tc = &self.contact_torque;
        let par = p.len() + self.pairs.pairs.len() >= self.par_min_work;
        let body = |(c, ((vs, ws), js)): (usize, ((&mut [Vec3], &mut [Vec3]), &mut [Vec3]))| {
            for q in 0..vs.len() {
                let i = c * CHUNK + q;
                vs[q] += fc[i] * held[i].kick;
                ws[q] += tc[i] * held[i].kick_r;
                js[q] += fc[i] * half;
            }
        };
        if par {
            p.vel.par_chunks_mut(CHUNK).zip(p.omega.par_chunks_mut(CHUNK)).zip(self.contact_impulse.par_chunks_mut(CHUNK)).enumerate().for_each(body);
        } else {
            p.vel.chunks_mut(CHUNK).zip(p.omega.chunks_mut(CHUNK)).zip(self.contact_impulse.chunks_mut(CHUNK)).enumerate().for_each(body);
        }
    }

}

#[cfg(test)]
mod tests;
