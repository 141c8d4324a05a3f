//! The particles with no contact within reach over a stretch of sub-steps:
//! advanced on their own (in closed form or sub-step by sub-step), and the
//! busy ones gathered side by side and scattered back.
use crate::Vec3;
use super::kernels::{flight_speed_bound, free_flight, sub_step};
use super::{DemSystem, CHUNK};
use rayon::prelude::*;

impl DemSystem {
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
    pub(super) fn free_particles(&mut self, h: f64, from: usize, n_sub: usize) -> (bool, usize) {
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
    pub(super) fn finish_free(&mut self, h: f64, from: usize, to: usize) {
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
    pub(super) fn gather_busy(&mut self) {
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
    pub(super) fn scatter_busy(&mut self) {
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
    pub(super) fn replay_free(&mut self, h: f64, from: usize, to: usize) {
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
}
