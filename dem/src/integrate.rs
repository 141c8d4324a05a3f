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
//! ([`free_flight`]: the same relaxation and the sum of the same drifts,
//! equal to round-off) or, when it may move skin/2 meanwhile, sub-step by
//! sub-step on its own ([`DemSystem::free_particles`]); the others' state
//! is gathered side by side for the stretch ([`BusySet`]).
//!
//! The momentum the fluid gave each particle over the particle step,
//! `J = m Δv − Σ F_c h`, is returned so that the stage can spread `−J/Δt_p`
//! back to the grid: the exchange conserves momentum exactly.
use crate::contact::{ContactModel, PairForce, PairKinematics, Wall};
use crate::domain::Domain;
use crate::fluid_force::{FluidForceModel, FluidSample};
use crate::history::PairState;
use crate::neighbors::PairList;
use crate::particles::Particles;
use crate::Vec3;
use rayon::prelude::*;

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

/// `m` collision sub-steps of a particle without contact force in closed
/// form: the velocity relaxes as in each sub-step, `v_m = u* + (v − u*)
/// e^(−m β h/m_in)`, the position moves by the sub-steps' drifts summed,
/// `h Σ_{k=1..m} v_k = h (m u* + (v − u*) e^(−a)(1 − e^(−m a))/(1 − e^(−a)))`
/// with `a = β h/m_in` (the same sum [`sub_step`] adds term by term, equal
/// to round-off), and the spin relaxes to ω/2; without drag the held force
/// accelerates it uniformly. Returns position (wrapped), velocity, spin.
#[inline]
fn free_flight(x: &Vec3, v: &Vec3, w: &Vec3, hd: &Held, h: f64, m: usize, domain: &Domain) -> (Vec3, Vec3, Vec3) {
    let mf = m as f64;
    let (v_m, drift) = if hd.beta > 0.0 {
        let slip = v - hd.u_star;
        // Σ_{k=1..m} e^(−k a) = e^(−a) expm1(−m a) / expm1(−a).
        let sum = hd.decay * (-mf * hd.rate).exp_m1() / (-hd.rate).exp_m1();
        (hd.u_star + slip * (-mf * hd.rate).exp(), (hd.u_star * mf + slip * sum) * h)
    } else {
        let dv = hd.f_held * (h / hd.m_in);
        (v + dv * mf, (v * mf + dv * (0.5 * mf * (mf + 1.0))) * h)
    };
    let w_m = if hd.beta_r > 0.0 { hd.half_vort + (w - hd.half_vort) * (-mf * hd.rate_r).exp() } else { *w };
    (domain.wrap(x + drift), v_m, w_m)
}

/// A bound on the speed of a particle without contact force over `m`
/// sub-steps: with drag its velocity moves on the segment from `v` to u*,
/// without it by the held force's `h/m_in` per sub-step.
#[inline]
fn flight_speed_bound(v: &Vec3, hd: &Held, h: f64, m: usize) -> f64 {
    if hd.beta > 0.0 {
        v.norm().max(hd.u_star.norm())
    } else {
        v.norm() + m as f64 * hd.f_held.norm() * h / hd.m_in
    }
}

/// One particle's part of a collision sub-step before the forces: `kicks`
/// half kicks with the contact force `f` and torque `t` of the last
/// evaluation (two when the previous sub-step's closing kick is fused in),
/// the exact drag and torque relaxation over `h` and the drift. The one
/// formula of [`DemSystem::kick_drift`] and of the free path.
#[inline(always)]
#[allow(clippy::too_many_arguments)]
fn sub_step(x: &mut Vec3, v: &mut Vec3, w: &mut Vec3, j: &mut Vec3, f: &Vec3, t: &Vec3, hd: &Held, h: f64, kicks: usize, domain: &Domain) {
    let half = 0.5 * h;
    for _ in 0..kicks {
        *v += f * hd.kick;
        *w += t * hd.kick_r;
        *j += f * half;
    }
    if hd.beta > 0.0 {
        *v = hd.u_star + (*v - hd.u_star) * hd.decay;
    } else {
        *v += hd.f_held * (h / hd.m_in);
    }
    if hd.beta_r > 0.0 {
        *w = hd.half_vort + (*w - hd.half_vort) * hd.decay_r;
    }
    *x = domain.wrap(*x + *v * h);
}

/// Every listed pair's force at the given state: pair `k` joins entries
/// `idx[k]` of `pos`, `vel`, `omega` (the particle arrays or the busy
/// slots), its history advanced by `dt`.
#[allow(clippy::too_many_arguments)]
fn evaluate_pairs(model: &ContactModel, domain: &Domain, out: &mut Vec<PairForce>, state: &mut [PairState], consts: &[crate::contact::PairConstants], idx: &[[u32; 2]], [pos, vel, omega]: [&[Vec3]; 3], par: bool, dt: f64) {
    out.resize(idx.len(), PairForce::default());
    let body = |((out, st), (prs, pcs)): ((&mut [PairForce], &mut [PairState]), (&[[u32; 2]], &[crate::contact::PairConstants]))| {
        for k in 0..out.len() {
            let [i, j] = prs[k];
            let (i, j) = (i as usize, j as usize);
            let kin = PairKinematics { dx: domain.minimal_image(pos[j] - pos[i]), v_i: vel[i], v_j: vel[j], w_i: omega[i], w_j: omega[j] };
            out[k] = model.interact(&pcs[k], &mut st[k], &kin, dt);
        }
    };
    if par {
        out.par_chunks_mut(CHUNK).zip(state.par_chunks_mut(CHUNK)).zip(idx.par_chunks(CHUNK).zip(consts.par_chunks(CHUNK))).for_each(body);
    } else {
        out.chunks_mut(CHUNK).zip(state.chunks_mut(CHUNK)).zip(idx.chunks(CHUNK).zip(consts.chunks(CHUNK))).for_each(body);
    }
}

/// The contact force and torque on particle `i` (at `x`, velocity `v`,
/// radius `r`, mass `m`): its listed pairs' forces and the walls it touches.
#[inline]
#[allow(clippy::too_many_arguments)]
fn contact_sum(pl: &PairList, pf: &[PairForce], walls: &[Wall], i: usize, x: &Vec3, v: &Vec3, r: f64, m: f64) -> (Vec3, Vec3) {
    let mut f = Vec3::zeros();
    let mut t = Vec3::zeros();
    for (k, is_j) in pl.pairs_of(i) {
        let pk = &pf[k];
        if is_j {
            f -= pk.f_i;
            t += pk.t_j;
        } else {
            f += pk.f_i;
            t += pk.t_i;
        }
    }
    // Only touching walls add (an added zero could flip a −0 and change round-off).
    for w in walls.iter().filter(|w| w.overlap(x, r) > 0.0) {
        f += w.force(x, v, r, m);
    }
    (f, t)
}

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

    /// Marks the particles free under the current list and moves them
    /// through sub-steps `from..n_sub` of the particle step: in closed
    /// form ([`free_flight`]) when it cannot move skin/2 from where the
    /// list was built in them — made when the stretch ends, so only once
    /// per stretch ([`DemSystem::replay_free`] at a rebuild,
    /// [`DemSystem::finish_free`] at the end of the particle step) —
    /// otherwise sub-step by sub-step in one pass
    /// over its own data (the sub-step of [`DemSystem::kick_drift`] with
    /// its zero contact force, bitwise what stepping it with the others
    /// gives, watching for the sub-step where it moves too far). Free: the
    /// list is built, the particle has no listed pair and no contact force
    /// or torque, and no wall is within reach of it while it stays within
    /// skin/2 of where the list was built. Until
    /// some particle moves farther than that, no pair can form with it and
    /// its contact force stays zero. Returns whether any particle is free
    /// and the first sub-step at which a free particle moved too far
    /// (`n_sub` if none did); such a particle is left where it started
    /// (the list is rebuilt at that sub-step at the latest, and
    /// [`DemSystem::replay_free`] first puts every free particle where it
    /// is then). The saving: a free particle costs four exponentials per
    /// stretch instead of `n_sub` sub-steps of all particles' data. Then
    /// gathers the busy particles ([`BusySet`]).
    fn free_particles(&mut self, h: f64, from: usize, n_sub: usize) -> (bool, usize) {
        let n = self.particles.len();
        if !self.pairs.built_for(n) {
            return (false, n_sub);
        }
        let p = &self.particles;
        let (pairs, walls, fc, tc) = (&self.pairs, &self.walls, &self.contact_force, &self.contact_torque);
        let par = n + pairs.pairs.len() >= self.par_min_work;
        let mark = |(c, fs): (usize, &mut [bool])| {
            let mut any = false;
            for (q, f) in fs.iter_mut().enumerate() {
                let i = c * CHUNK + q;
                // A wall is out of reach when a particle grown by the whole
                // skin (twice the displacement allowed) does not touch it.
                *f = pairs.is_alone(i) && fc[i] == Vec3::zeros() && tc[i] == Vec3::zeros() && walls.iter().all(|w| w.overlap(&pairs.reference_position(i), p.radius[i] + pairs.skin) < 0.0);
                any |= *f;
            }
            any
        };
        let any = if par { self.free.par_chunks_mut(CHUNK).enumerate().map(mark).reduce(|| false, |a, b| a || b) } else { self.free.chunks_mut(CHUNK).enumerate().map(mark).fold(false, |a, b| a || b) };
        if !any {
            return (false, n_sub);
        }
        self.busy.index.clear();
        self.busy.index.extend((0..n as u32).filter(|&i| !self.free[i as usize]));
        let domain = self.domain;
        let p = &mut self.particles;
        let (held, free, pairs) = (&self.held, &self.free, &self.pairs);
        let (fc, tc) = (&self.contact_force, &self.contact_torque);
        let m = n_sub - from;
        let body = |(c, (((((xs, vs), ws), js), st), pend)): (usize, (((((&mut [Vec3], &mut [Vec3]), &mut [Vec3]), &mut [Vec3]), &mut [[Vec3; 4]]), &mut [bool]))| {
            let mut first = n_sub;
            for q in 0..xs.len() {
                let i = c * CHUNK + q;
                pend[q] = false;
                if !free[i] {
                    continue;
                }
                let [mut x, mut v, mut w, mut j] = [xs[q], vs[q], ws[q], js[q]];
                let reach = domain.minimal_image(x - pairs.reference_position(i)).norm() + m as f64 * h * flight_speed_bound(&v, &held[i], h, m);
                if reach * (1.0 + 1e-9) < 0.5 * pairs.skin {
                    // It cannot move skin/2 in this stretch: its sub-steps in
                    // closed form, made when the stretch ends (at a rebuild,
                    // replay_free; at the end of the step, finish_free) from
                    // its state now, which stays in the particle arrays until then.
                    pend[q] = true;
                    continue;
                }
                st[q] = [x, v, w, j];
                let mut done = true;
                for s in from..n_sub {
                    sub_step(&mut x, &mut v, &mut w, &mut j, &fc[i], &tc[i], &held[i], h, if s > 0 { 2 } else { 1 }, &domain);
                    if pairs.moved_too_far(i, &x, &domain) {
                        first = first.min(s);
                        done = false;
                        break;
                    }
                }
                if done {
                    [xs[q], vs[q], ws[q], js[q]] = [x, v, w, j];
                }
            }
            first
        };
        let first = if par {
            p.pos.par_chunks_mut(CHUNK).zip(p.vel.par_chunks_mut(CHUNK)).zip(p.omega.par_chunks_mut(CHUNK)).zip(self.contact_impulse.par_chunks_mut(CHUNK)).zip(self.seg_start.par_chunks_mut(CHUNK)).zip(self.pending.par_chunks_mut(CHUNK)).enumerate().map(body).min().unwrap_or(n_sub)
        } else {
            p.pos.chunks_mut(CHUNK).zip(p.vel.chunks_mut(CHUNK)).zip(p.omega.chunks_mut(CHUNK)).zip(self.contact_impulse.chunks_mut(CHUNK)).zip(self.seg_start.chunks_mut(CHUNK)).zip(self.pending.chunks_mut(CHUNK)).enumerate().map(body).min().unwrap_or(n_sub)
        };
        self.free_pending = true;
        self.gather_busy();
        (true, first)
    }

    /// The pending closed-form moves of the free particles to sub-step
    /// `to` of a stretch that began at sub-step `from` (the end of the
    /// particle step; a rebuild inside it replays every free particle
    /// instead, [`DemSystem::replay_free`]).
    fn finish_free(&mut self, h: f64, from: usize, to: usize) {
        if !std::mem::take(&mut self.free_pending) {
            return;
        }
        let domain = self.domain;
        let p = &mut self.particles;
        let par = p.len() + self.pairs.pairs.len() >= self.par_min_work;
        let (held, pending) = (&self.held, &self.pending);
        let body = |(c, ((xs, vs), ws)): (usize, ((&mut [Vec3], &mut [Vec3]), &mut [Vec3]))| {
            for q in 0..xs.len() {
                let i = c * CHUNK + q;
                if pending[i] {
                    (xs[q], vs[q], ws[q]) = free_flight(&xs[q], &vs[q], &ws[q], &held[i], h, to - from, &domain);
                }
            }
        };
        if par {
            p.pos.par_chunks_mut(CHUNK).zip(p.vel.par_chunks_mut(CHUNK)).zip(p.omega.par_chunks_mut(CHUNK)).enumerate().for_each(body);
        } else {
            p.pos.chunks_mut(CHUNK).zip(p.vel.chunks_mut(CHUNK)).zip(p.omega.chunks_mut(CHUNK)).enumerate().for_each(body);
        }
    }

    /// Gathers the busy particles' state into their slots (their listed
    /// pairs too, as slot pairs) for the stretch's sub-steps.
    fn gather_busy(&mut self) {
        let (p, pairs) = (&self.particles, &self.pairs);
        let bs = &mut self.busy;
        let nb = bs.index.len();
        bs.slot.resize(p.len(), u32::MAX);
        macro_rules! take {
            ($dst:expr, $src:expr) => {{
                $dst.clear();
                $dst.extend(bs.index.iter().map(|&i| $src[i as usize]));
            }};
        }
        take!(bs.pos, p.pos);
        take!(bs.vel, p.vel);
        take!(bs.omega, p.omega);
        take!(bs.impulse, self.contact_impulse);
        take!(bs.force, self.contact_force);
        take!(bs.torque, self.contact_torque);
        take!(bs.held, self.held);
        take!(bs.radius, p.radius);
        take!(bs.mass, p.mass);
        bs.reference.clear();
        bs.reference.extend(bs.index.iter().map(|&i| pairs.reference_position(i as usize)));
        for (b, &i) in bs.index.iter().enumerate() {
            bs.slot[i as usize] = b as u32;
        }
        bs.pairs.clear();
        bs.pairs.extend(pairs.pairs.iter().map(|&[i, j]| [bs.slot[i as usize], bs.slot[j as usize]]));
        debug_assert!(bs.pairs.iter().all(|&[a, b]| (a as usize) < nb && (b as usize) < nb), "a listed pair's particles are busy");
        bs.live = true;
    }

    /// Puts the busy particles' state back into the particle arrays (no-op
    /// when it is there already).
    fn scatter_busy(&mut self) {
        let bs = &mut self.busy;
        if !bs.live {
            return;
        }
        let p = &mut self.particles;
        for (b, &i) in bs.index.iter().enumerate() {
            let i = i as usize;
            p.pos[i] = bs.pos[b];
            p.vel[i] = bs.vel[b];
            p.omega[i] = bs.omega[b];
            self.contact_impulse[i] = bs.impulse[b];
            self.contact_force[i] = bs.force[b];
            self.contact_torque[i] = bs.torque[b];
        }
        bs.live = false;
    }

    /// Puts every free particle where it is after sub-steps `from..to` of
    /// this particle step, in closed form from where it was at sub-step
    /// `from` (the list is about to be rebuilt with it there).
    fn replay_free(&mut self, h: f64, from: usize, to: usize) {
        self.free_pending = false;
        let domain = self.domain;
        let p = &mut self.particles;
        let par = p.len() + self.pairs.pairs.len() >= self.par_min_work;
        let (held, free, pending, start) = (&self.held, &self.free, &self.pending, &self.seg_start);
        let body = |(c, (((xs, vs), ws), js)): (usize, (((&mut [Vec3], &mut [Vec3]), &mut [Vec3]), &mut [Vec3]))| {
            for q in 0..xs.len() {
                let i = c * CHUNK + q;
                if !free[i] {
                    continue;
                }
                // A pending particle is still at the stretch's start; the
                // others were stepped on their own and kept their start.
                let [x, v, w, j] = if pending[i] { [xs[q], vs[q], ws[q], js[q]] } else { start[i] };
                (xs[q], vs[q], ws[q]) = free_flight(&x, &v, &w, &held[i], h, to - from, &domain);
                js[q] = j;
            }
        };
        if par {
            p.pos.par_chunks_mut(CHUNK).zip(p.vel.par_chunks_mut(CHUNK)).zip(p.omega.par_chunks_mut(CHUNK)).zip(self.contact_impulse.par_chunks_mut(CHUNK)).enumerate().for_each(body);
        } else {
            p.pos.chunks_mut(CHUNK).zip(p.vel.chunks_mut(CHUNK)).zip(p.omega.chunks_mut(CHUNK)).zip(self.contact_impulse.chunks_mut(CHUNK)).enumerate().for_each(body);
        }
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

    /// Pair forces of the last evaluation, one per listed pair.
    pub fn pair_forces(&self) -> &[PairForce] {
        &self.pair_force
    }

    /// Per-particle total compressive normal force: the sum of the positive
    /// (repulsive) `F_ne` over the particle's live contacts.
    pub fn compressive_force(&self) -> Vec<f64> {
        let mut out = vec![0.0; self.len()];
        for (k, &[i, j]) in self.pairs.pairs.iter().enumerate() {
            if let Some(pf) = self.pair_force.get(k) {
                if self.pairs.state[k].alive && pf.f_ne > 0.0 {
                    out[i as usize] += pf.f_ne;
                    out[j as usize] += pf.f_ne;
                }
            }
        }
        out
    }

    /// The live contacts with their history, sorted by pair.
    pub fn live_contacts(&self) -> Vec<([u32; 2], PairState)> {
        self.pairs.pairs.iter().zip(&self.pairs.state).filter(|(_, s)| s.alive).map(|(p, s)| (*p, *s)).collect()
    }

    /// The live contact graph as edges.
    pub fn contact_edges(&self) -> Vec<[u32; 2]> {
        self.live_contacts().into_iter().map(|(p, _)| p).collect()
    }

    /// The particles in space order: sorted by the cell of side `cell`
    /// they lie in (x, then y, then z), then by index — the order
    /// [`DemSystem::reorder`] takes to keep contacts local in memory.
    pub fn space_order(&self, cell: f64) -> Vec<u32> {
        assert!(cell > 0.0, "cell side must be positive");
        let pos = &self.particles.pos;
        let lo = pos.iter().fold(Vec3::repeat(f64::INFINITY), |m, x| m.inf(x));
        let key = |i: usize| {
            let c = (pos[i] - lo) / cell;
            (c.x.floor() as i64, c.y.floor() as i64, c.z.floor() as i64, i)
        };
        let mut keys: Vec<_> = (0..pos.len()).map(key).collect();
        keys.sort_unstable();
        keys.into_iter().map(|k| k.3 as u32).collect()
    }

    /// Renumber the particles: new particle `q` is old particle `order[q]`
    /// (a permutation of `0..len`). Between particle steps only (the
    /// step's scratch is not carried). Every per-particle array moves
    /// with its particle; the live contacts keep their springs under the
    /// new numbering — a pair whose new numbers come in the other order is
    /// the same contact seen from the other particle: `n` and the
    /// relative velocity change sign, so the sliding spring does too,
    /// while the rolling spring (`v_L = −R (Ωi − Ωj) × n`) does not — and
    /// the neighbour list is rebuilt, as after a restore. The motion is
    /// the same; only the order in which a particle's contact forces are
    /// summed changes, so trajectories agree to round-off.
    ///
    /// Why: grown agglomerates join particles seeded far apart, so a
    /// contact's two particles sit far apart in memory; numbering them in
    /// space order keeps the pair loop in cache (stage 1 reorders by cell).
    /// It allocates, like a neighbour-list rebuild: call it every so many
    /// steps, not every sub-step.
    pub fn reorder(&mut self, order: &[u32]) {
        let n = self.len();
        assert_eq!(order.len(), n, "one entry per particle");
        let mut new_of_old = vec![u32::MAX; n];
        for (q, &o) in order.iter().enumerate() {
            assert!((o as usize) < n && new_of_old[o as usize] == u32::MAX, "not a permutation of 0..{n}");
            new_of_old[o as usize] = q as u32;
        }
        fn gather<T: Copy>(v: &mut Vec<T>, order: &[u32]) {
            if v.len() == order.len() {
                *v = order.iter().map(|&o| v[o as usize]).collect();
            }
        }
        let p = &mut self.particles;
        gather(&mut p.pos, order);
        gather(&mut p.vel, order);
        gather(&mut p.omega, order);
        gather(&mut p.radius, order);
        gather(&mut p.mass, order);
        gather(&mut p.inertia, order);
        gather(&mut p.origin, order);
        gather(&mut self.contact_force, order);
        gather(&mut self.contact_torque, order);
        let hist: Vec<([u32; 2], PairState)> = self
            .live_contacts()
            .into_iter()
            .map(|([i, j], st)| {
                let (a, b) = (new_of_old[i as usize], new_of_old[j as usize]);
                if a < b {
                    ([a, b], st)
                } else {
                    ([b, a], PairState { xi_s: -st.xi_s, ..st })
                }
            })
            .collect();
        self.pairs.rebuild_with_history(&self.particles, &self.domain, &self.model, &hist).expect("a live contact is a neighbour pair under any numbering");
        self.pair_force.clear();
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use data_schema::Material;

    /// A loaded loose cluster (random velocities and spins), and a random
    /// permutation of its particles.
    fn loaded_cluster(n: usize) -> (DemSystem, Vec<u32>, f64) {
        let m = Material { young: 1e6, surface_energy: 0.03, ..Material::default() };
        let mut p = crate::cluster::random_attachment(n, &m, 9);
        let mut rng = crate::rng::Rng::new(4);
        for (v, w) in p.vel.iter_mut().zip(p.omega.iter_mut()) {
            *v = rng.vec(0.02);
            *w = rng.vec(1.0);
        }
        let model = ContactModel::new(m);
        let h = model.collision_time_step(m.radius(), m.particle_mass(), 0.05, 30.0);
        let sys = DemSystem::new(p, model, Domain::periodic_cube(4.0), 0.1 * m.radius());
        let mut order: Vec<u32> = (0..n as u32).collect();
        for i in (1..n).rev() {
            order.swap(i, ((rng.uniform() * (i + 1) as f64) as usize).min(i));
        }
        (sys, order, h)
    }

    #[test]
    fn renumbered_particles_move_as_before_to_round_off() {
        let (mut a, order, h) = loaded_cluster(400);
        for _ in 0..50 {
            a.advance(h, 1, None, None);
        }
        let mut b = a.clone();
        b.reorder(&order);
        assert_eq!(b.live_contacts().len(), a.live_contacts().len(), "every live contact kept");
        // The same contacts with the same springs (the sliding one flipped where the pair flips).
        let mut new_of_old = vec![0u32; order.len()];
        for (q, &o) in order.iter().enumerate() {
            new_of_old[o as usize] = q as u32;
        }
        let springs: std::collections::HashMap<[u32; 2], PairState> = b.live_contacts().into_iter().collect();
        for ([i, j], st) in a.live_contacts() {
            let (x, y) = (new_of_old[i as usize], new_of_old[j as usize]);
            let got = springs[&[x.min(y), x.max(y)]];
            let sign = if x < y { 1.0 } else { -1.0 };
            assert_eq!(got.xi_s, st.xi_s * sign);
            assert_eq!(got.xi_r, st.xi_r);
        }
        for _ in 0..400 {
            a.advance(h, 1, None, None);
            b.advance(h, 1, None, None);
        }
        let d = a.model.material.diameter;
        let mut worst = 0.0f64;
        for (q, &o) in order.iter().enumerate() {
            worst = worst.max((b.particles.pos[q] - a.particles.pos[o as usize]).norm() / d);
            assert_eq!(b.particles.radius[q], a.particles.radius[o as usize]);
        }
        println!("400 sub-steps after a renumbering: largest position difference {worst:.2e} d");
        assert!(worst > 0.0 || a.live_contacts().is_empty(), "the force sums run in another order");
        assert!(worst < 1e-12, "round-off only: {worst:e} d");
        assert_eq!(b.live_contacts().len(), a.live_contacts().len());
    }

    #[test]
    fn renumbering_in_the_same_order_changes_nothing() {
        let (mut a, _, h) = loaded_cluster(200);
        for _ in 0..20 {
            a.advance(h, 1, None, None);
        }
        let mut b = a.clone();
        b.reorder(&(0..200).collect::<Vec<u32>>());
        for _ in 0..100 {
            a.advance(h, 1, None, None);
            b.advance(h, 1, None, None);
        }
        assert_eq!(a.particles.pos, b.particles.pos);
        assert_eq!(a.particles.omega, b.particles.omega);
    }

    fn two_particles(material: &Material, v_rel: f64, gap: f64) -> Particles {
        let r = material.radius();
        let mut p = Particles::default();
        p.push(Vec3::new(-r - 0.5 * gap, 0.0, 0.0), r, material, 0);
        p.push(Vec3::new(r + 0.5 * gap, 0.0, 0.0), r, material, 1);
        p.vel[0] = Vec3::new(0.5 * v_rel, 0.0, 0.0);
        p.vel[1] = Vec3::new(-0.5 * v_rel, 0.0, 0.0);
        p
    }

    /// Run a head-on collision; returns (final relative normal velocity
    /// (positive = separating), contact alive at the end).
    fn collide(model: ContactModel, v_rel: f64) -> (f64, bool) {
        let m = model.material;
        let mass = m.particle_mass();
        let h = model.collision_time_step(m.radius(), mass, v_rel, 50.0);
        let gap = 4.0 * v_rel * h;
        let mut sys = DemSystem::new(two_particles(&m, v_rel, gap), model, Domain::open(), 0.1 * m.radius());
        let contact_time = 2.0 * model.collision_time_step(m.radius(), mass, v_rel, 1.0);
        let steps = ((20.0 * contact_time) / h) as usize + 100;
        for _ in 0..steps {
            sys.advance(h, 1, None, None);
        }
        let v = sys.particles.vel[1].x - sys.particles.vel[0].x;
        (v, sys.pairs.alive_count() > 0)
    }

    #[test]
    fn restitution_of_head_on_collision_with_default_damping() {
        // The study's material at the weakest and strongest adhesion, and
        // without adhesion, over a range of impact speeds.
        println!("gamma     v_rel   e        stuck");
        for gamma in [0.0, 0.00385, 0.0577] {
            for v in [0.01, 0.1, 1.0] {
                let model = ContactModel::new(Material { surface_energy: gamma, ..Material::default() });
                let (v_out, stuck) = collide(model, v);
                let e = v_out.max(0.0) / v;
                println!("{gamma:<9} {v:<7} {e:<8.5} {stuck}");
                assert!(stuck || e < 0.05, "γ = {gamma}, v = {v}: e = {e}");
            }
        }
    }

    #[test]
    fn energy_conserved_without_damping_and_adhesion() {
        let m = Material::default();
        let model = ContactModel { normal: crate::contact::Normal::Hertz, damping: crate::contact::Damping::Off, ..ContactModel::new(m) };
        let mass = m.particle_mass();
        let v_rel = 0.2;
        let h = model.collision_time_step(m.radius(), mass, v_rel, 2000.0);
        let gap = 10.0 * v_rel * h;
        let mut sys = DemSystem::new(two_particles(&m, v_rel, gap), model, Domain::open(), 0.1 * m.radius());
        let e0 = sys.particles.kinetic_energy();
        let mut touched = false;
        for _ in 0..6000 {
            sys.advance(h, 1, None, None);
            touched |= sys.pairs.alive_count() > 0;
        }
        assert!(touched, "the particles collided");
        assert_eq!(sys.pairs.alive_count(), 0, "and separated");
        let e1 = sys.particles.kinetic_energy();
        let rel = ((e1 - e0) / e0).abs();
        println!("relative energy change: {rel:e}");
        assert!(rel < 1e-6, "relative energy change {rel}");
        // Elastic rebound: restitution 1.
        let v = sys.particles.vel[1].x - sys.particles.vel[0].x;
        assert!(((v - v_rel) / v_rel).abs() < 1e-3);
    }

    #[test]
    fn lone_particle_relaxes_with_stokes_time_constant() {
        let m = Material::default();
        let mut p = Particles::default();
        p.push(Vec3::zeros(), m.radius(), &m, 0);
        let mu = 0.0003;
        let fm = FluidForceModel { crowding: false, ..FluidForceModel::drag_only(mu, 1.0) };
        let u = Vec3::new(1e-6, -2e-6, 0.5e-6); // small slip: Re_p ~ 1e-4, so f − 1 ~ 3e-4
        let samples = [FluidSample { u, ..FluidSample::default() }];
        let mut sys = DemSystem::new(p, ContactModel::new(m), Domain::open(), 0.001);
        let mass = m.particle_mass();
        let dt = 0.01;
        let mut t = 0.0;
        for _ in 0..300 {
            // Hold f at the start of each particle step, as the integrator does.
            let slip = (sys.particles.vel[0] - u).norm();
            let f = fm.drag_factor(m.diameter, slip, 1.0);
            let tau = mass / (3.0 * std::f64::consts::PI * mu * m.diameter * f);
            let v0 = sys.particles.vel[0];
            sys.advance(dt, 4, Some((&fm, &samples)), None);
            t += dt;
            let expect = u + (v0 - u) * (-dt / tau).exp();
            assert!((sys.particles.vel[0] - expect).norm() <= 1e-13 * u.norm(), "t = {t}");
        }
        // Overall: with f → 1 as the slip decays, v − u decays at 1/τ_p, τ_p = m/(3πμd).
        let tau0 = mass / (3.0 * std::f64::consts::PI * mu * m.diameter);
        let ratio = (sys.particles.vel[0] - u).norm() / u.norm();
        let expect = (-t / tau0).exp();
        assert!(((ratio - expect) / expect).abs() < 2e-3, "{ratio} vs {expect}");
    }

    /// With every secondary force on, a particle in quiescent fluid (no
    /// acceleration, no vorticity, no spin) relaxes with the added-mass time
    /// `τ = (m + m_f/2)/(3π μ d f)`; the fluid impulse is still `m Δv`.
    #[test]
    fn added_mass_lengthens_the_relaxation_time_in_quiescent_fluid() {
        let m = Material::default();
        let mut p = Particles::default();
        p.push(Vec3::zeros(), m.radius(), &m, 0);
        let v0 = Vec3::new(2e-6, 1e-6, -1e-6);
        p.vel[0] = v0;
        let mu = 0.0003;
        let fm = FluidForceModel { crowding: false, ..FluidForceModel::new(mu, m.density_fluid) };
        assert_eq!(fm.forces, crate::fluid_force::SecondaryForces::ALL);
        let samples = [FluidSample::default()];
        let mut sys = DemSystem::new(p, ContactModel::new(m), Domain::open(), 0.001);
        let (mass, d) = (m.particle_mass(), m.diameter);
        let m_f = fm.displaced_mass(d);
        assert!(m_f > 0.05 * mass, "the added mass matters ({m_f} vs {mass})");
        let dt = 0.01;
        let mut j = [Vec3::zeros()];
        for k in 0..200 {
            let v = sys.particles.vel[0];
            let f = fm.drag_factor(d, v.norm(), 1.0);
            let tau = (mass + 0.5 * m_f) / (3.0 * std::f64::consts::PI * mu * d * f);
            sys.advance(dt, 4, Some((&fm, &samples)), Some(&mut j));
            let expect = v * (-dt / tau).exp();
            assert!((sys.particles.vel[0] - expect).norm() <= 1e-13 * v0.norm(), "step {k}");
            assert!((j[0] - (sys.particles.vel[0] - v) * mass).norm() <= 1e-15 * v0.norm() * mass);
        }
        // Without added mass the same particle relaxes faster, at τ_p = m/(3πμd f).
        let mut sys2 = DemSystem::new(sys.particles.clone(), ContactModel::new(m), Domain::open(), 0.001);
        sys2.particles.vel[0] = v0;
        let plain = FluidForceModel { forces: crate::fluid_force::SecondaryForces { added_mass: false, ..fm.forces }, ..fm };
        for _ in 0..200 {
            sys2.advance(dt, 4, Some((&plain, &samples)), None);
        }
        let (with, without) = (sys.particles.vel[0].norm() / v0.norm(), sys2.particles.vel[0].norm() / v0.norm());
        let tau_p = mass / (3.0 * std::f64::consts::PI * mu * d);
        let t = 200.0 * dt;
        assert!(((with.ln() / -t) * (mass + 0.5 * m_f) / mass * tau_p - 1.0).abs() < 1e-3, "rate {with}");
        assert!(((without.ln() / -t) * tau_p - 1.0).abs() < 1e-3, "rate {without}");
    }

    #[test]
    fn fluid_impulse_accounts_for_all_momentum_change() {
        // Two touching particles in a moving fluid: m Δv = J_fluid + contact
        // impulses, and contact impulses cancel pairwise.
        let m = Material::default();
        let mut p = two_particles(&m, 0.05, 0.0);
        p.omega[0] = Vec3::new(0.0, 0.0, 3.0);
        let fm = FluidForceModel::new(0.0003, 1.0);
        let samples = vec![FluidSample { u: Vec3::new(0.1, 0.02, 0.0), void_fraction: 0.95, ..FluidSample::default() }; 2];
        let mut sys = DemSystem::new(p, ContactModel::new(m), Domain::open(), 0.002);
        let mut j = vec![Vec3::zeros(); 2];
        for _ in 0..50 {
            let p0 = sys.particles.momentum();
            sys.advance(0.005, 20, Some((&fm, &samples)), Some(&mut j));
            let dp = sys.particles.momentum() - p0;
            let jt = j[0] + j[1];
            assert!((dp - jt).norm() <= 1e-15 + 1e-12 * dp.norm(), "{dp:?} vs {jt:?}");
        }
    }

    /// The free path moves particles as sub-stepping them with the others
    /// does, to round-off: a walled box with an agglomerate, a gas of free
    /// particles (some thrown at the walls) and every fluid force on
    /// (random samples); each particle step is taken both ways from the
    /// same state, so that the list is rebuilt inside some particle steps
    /// (free particles then rejoin the others mid-step) and not in others,
    /// and particles meet, stick and bounce off the walls. The differences
    /// are the round-off of the closed-form sums against the sub-steps'
    /// term-by-term ones, grown by the contacts over one particle step
    /// (measured: at most 5e-13 relative, in the spin); the bound 1e-11
    /// is far below any physical change.
    #[test]
    fn free_particles_move_as_when_every_particle_is_sub_stepped() {
        let m = Material::default();
        let d = m.diameter;
        let mut rng = crate::rng::Rng::new(21);
        let mut p = crate::cluster::random_attachment(40, &m, 3);
        let centre = p.pos.iter().sum::<Vec3>() / p.len() as f64;
        for x in p.pos.iter_mut() {
            *x -= centre;
        }
        let (half_y, half) = (0.5, 1.0);
        let free_of = |p: &Particles, x: &Vec3| p.pos.iter().all(|y| (y - x).norm() > 1.2 * d);
        while p.len() < 500 {
            let near_wall = p.len() % 25 == 0;
            let y = if near_wall { (half_y - 0.6 * d) * if rng.uniform() < 0.5 { 1.0 } else { -1.0 } } else { (2.0 * rng.uniform() - 1.0) * (half_y - d) };
            let x = Vec3::new((2.0 * rng.uniform() - 1.0) * half, y, (2.0 * rng.uniform() - 1.0) * half);
            if free_of(&p, &x) {
                p.push(x, m.radius(), &m, 1);
                let mut v = rng.vec(0.1);
                if near_wall {
                    v.y = 0.2 * y.signum();
                }
                *p.vel.last_mut().unwrap() = v;
            }
        }
        let domain = Domain { lo: [-half, -half_y, -half], hi: [half, half_y, half], periodic: [true, false, true] };
        let model = ContactModel::new(m);
        let fm = FluidForceModel::with(0.0003, 1.0, data_schema::SecondaryForces::ALL);
        let samples: Vec<FluidSample> = (0..p.len()).map(|_| FluidSample { u: rng.vec(0.1), vorticity: rng.vec(1.0), void_fraction: 0.95, accel: rng.vec(0.5) }).collect();
        let dt = 0.004;
        let n_sub = (dt / model.collision_time_step(m.radius(), m.particle_mass(), 0.3, 30.0)).ceil() as usize;
        let mut reference = DemSystem::new(p.clone(), model, domain, 0.1 * d);
        reference.walls = vec![Wall::new(1, -half_y, 1.0, &m), Wall::new(1, half_y, -1.0, &m)];
        reference.free_path = false;
        reference.par_min_work = 0;
        let (mut j_ref, mut j_free) = (vec![Vec3::zeros(); p.len()], vec![Vec3::zeros(); p.len()]);
        let (mut free_steps, mut wall_hits, mut worst) = (0, 0, [0.0f64; 4]);
        let rebuilds0 = reference.pairs.rebuilds;
        for _ in 0..60 {
            let mut free = reference.clone();
            free.free_path = true;
            free.advance(dt, n_sub, Some((&fm, &samples)), Some(&mut j_free));
            reference.advance(dt, n_sub, Some((&fm, &samples)), Some(&mut j_ref));
            assert_eq!((free.pairs.rebuilds, &free.pairs.pairs), (reference.pairs.rebuilds, &reference.pairs.pairs), "the list is rebuilt at the same sub-steps");
            let (a, b) = (&free.particles, &reference.particles);
            for i in 0..p.len() {
                let diff = [domain.minimal_image(a.pos[i] - b.pos[i]).norm(), (a.vel[i] - b.vel[i]).norm(), (a.omega[i] - b.omega[i]).norm(), (j_free[i] - j_ref[i]).norm()];
                // The impulse against the particle's momentum (it can be a small difference of two).
                let scale = [d, b.vel[i].norm(), b.omega[i].norm(), b.mass[i] * b.vel[i].norm()];
                for k in 0..4 {
                    worst[k] = worst[k].max(diff[k] / scale[k].max(1e-300));
                }
            }
            free_steps += free.free.iter().any(|&f| f) as usize;
            wall_hits += b.pos.iter().filter(|x| half_y - x.y.abs() < m.radius()).count();
        }
        assert!(worst.iter().all(|&w| w < 1e-11), "largest relative differences (position/d, velocity, spin, impulse): {worst:?}");
        assert_eq!(free_steps, 60, "the free path ran in every step");
        let rebuilds = reference.pairs.rebuilds - rebuilds0;
        assert!((5..60).contains(&rebuilds), "rebuilds inside some steps and not in others: {rebuilds}");
        assert!(wall_hits > 0, "particles touched the walls");
    }

    #[test]
    fn results_do_not_depend_on_thread_count() {
        let m = Material { surface_energy: 0.03, ..Material::default() };
        let mut rng = crate::rng::Rng::new(5);
        let mut p = Particles::default();
        // A dense random cluster with many contacts.
        while p.len() < 1500 {
            let x = rng.vec(0.3);
            if p.pos.iter().all(|y| (y - x).norm() > 0.0395) {
                p.push(x, m.radius(), &m, 0);
                let v = rng.vec(0.05);
                *p.vel.last_mut().unwrap() = v;
            }
        }
        let run = |threads: usize| {
            let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build().unwrap();
            pool.install(|| {
                let mut sys = DemSystem::new(p.clone(), ContactModel::new(m), Domain::open(), 0.004);
                sys.par_min_work = 0; // exercise the parallel path
                for _ in 0..200 {
                    sys.advance(2e-4, 2, None, None);
                }
                sys.particles
            })
        };
        let a = run(1);
        let b = run(3);
        assert_eq!(a, b, "bitwise identical");
    }
}
