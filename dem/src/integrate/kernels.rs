//! The kernels of a collision sub-step: the velocity-Verlet sub-step with
//! the held fluid forces, a free particle's closed-form flight and its speed
//! bound, the pair forces, and one particle's sum of contact forces.
use crate::contact::{ContactModel, PairForce, PairKinematics, Wall};
use crate::domain::Domain;
use crate::history::PairState;
use crate::neighbors::PairList;
use crate::Vec3;
use rayon::prelude::*;
use super::{Held, CHUNK};

/// `m` collision sub-steps of a particle without contact force in closed
/// form: the velocity relaxes as in each sub-step, `v_m = u* + (v − u*)
/// e^(−m β h/m_in)`, the position moves by the sub-steps' drifts summed,
/// `h Σ_{k=1..m} v_k = h (m u* + (v − u*) e^(−a)(1 − e^(−m a))/(1 − e^(−a)))`
/// with `a = β h/m_in` (the same sum [`sub_step`] adds term by term, equal
/// to round-off), and the spin relaxes to ω/2; without drag the held force
/// accelerates it uniformly. Returns position (wrapped), velocity, spin.
#[inline]
pub(super) fn free_flight(x: &Vec3, v: &Vec3, w: &Vec3, hd: &Held, h: f64, m: usize, domain: &Domain) -> (Vec3, Vec3, Vec3) {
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
pub(super) fn flight_speed_bound(v: &Vec3, hd: &Held, h: f64, m: usize) -> f64 {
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
pub(super) fn sub_step(x: &mut Vec3, v: &mut Vec3, w: &mut Vec3, j: &mut Vec3, f: &Vec3, t: &Vec3, hd: &Held, h: f64, kicks: usize, domain: &Domain) {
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
pub(super) fn evaluate_pairs(model: &ContactModel, domain: &Domain, out: &mut Vec<PairForce>, state: &mut [PairState], consts: &[crate::contact::PairConstants], idx: &[[u32; 2]], [pos, vel, omega]: [&[Vec3]; 3], par: bool, dt: f64) {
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
pub(super) fn contact_sum(pl: &PairList, pf: &[PairForce], walls: &[Wall], i: usize, x: &Vec3, v: &Vec3, r: f64, m: f64) -> (Vec3, Vec3) {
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
