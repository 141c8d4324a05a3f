//! Particle–cluster aggregation: the small clusters grown monomer by
//! monomer, each touching one, two or three particles of the cluster.
use dem::rng::Rng;
use dem::Vec3;
use super::geometry::{on_cone, perpendicular, shuffle, trilaterate, Hash};
use super::{gamma2, recentre, rg2, Cluster, Plan, SynthError, SynthSpec, MAX_CONTACTS, MAX_PAIRS, TRIES_PER_PAIR};

/// Particle–cluster aggregation of `size` monomers.
pub(super) fn pca(size: usize, spec: &SynthSpec, plan: &mut Plan, rng: &mut Rng) -> Result<Cluster, SynthError> {
    grow(Cluster { p: vec![Vec3::zeros()], contacts: 0, joins: 0, join_contacts: 0 }, size, spec, plan, rng)
}

/// Grow a cluster to `size` particles by attaching monomers one at a time,
/// each at the distance Γ from the centre of mass that gives the prescribed
/// Rg of the grown cluster (clamped to what one contact allows: only the
/// first few steps of a fresh cluster need that), touching as many
/// particles as the plan asks (falling back to fewer where none fits).
pub(super) fn grow(mut c: Cluster, size: usize, spec: &SynthSpec, plan: &mut Plan, rng: &mut Rng) -> Result<Cluster, SynthError> {
    let delta = spec.contact_distance;
    let min_dist = 2.0 * spec.radius;
    while c.p.len() < size {
        let p = &mut c.p;
        let n1 = p.len();
        recentre(p);
        let g1 = rg2(p);
        let want = gamma2(n1, g1, 1, 0.0, spec).max(0.0).sqrt();
        let hash = Hash::new(p, min_dist);
        // Several contacts need that many particles; the last step is exact in Γ.
        let last = p.len() + 1 == size;
        let kmax = n1.min(if last { 2 } else { MAX_CONTACTS });
        let k = plan.next_k(kmax);
        let mut placed = None;
        if k == 3 {
            placed = place_three(p, &hash, want, spec, rng).map(|x| (x, 3));
        }
        if placed.is_none() && k >= 2 {
            placed = place_two(p, &hash, want, !last, spec, rng).map(|x| (x, 2));
        }
        if placed.is_none() {
            let dists: Vec<f64> = p.iter().map(|x| x.norm()).collect();
            // Feasible Γ for a monomer touching particle i: [|a − δ|, a + δ].
            let lo = dists.iter().map(|a| (a - delta).abs()).fold(f64::INFINITY, f64::min);
            let hi = dists.iter().map(|a| a + delta).fold(0.0, f64::max);
            // Early PCA steps may not reach the prescription; clamp (the CCA joins restore Rg).
            let gamma = want.clamp(lo, hi);
            let mut cands: Vec<usize> = (0..n1).filter(|&i| (dists[i] - delta).abs() <= gamma + 1e-12 && gamma <= dists[i] + delta + 1e-12).collect();
            shuffle(&mut cands, rng);
            'outer: for &i in cands.iter().take(MAX_PAIRS) {
                let a = dists[i];
                for _ in 0..TRIES_PER_PAIR {
                    let x = if a == 0.0 {
                        rng.unit_vector() * delta
                    } else {
                        // |x| = Γ, |x − p_i| = δ.
                        let e = p[i] / a;
                        let cos_t = (gamma * gamma + a * a - delta * delta) / (2.0 * gamma * a);
                        on_cone(&e, cos_t, rng) * gamma
                    };
                    if !hash.overlaps(p, &x, min_dist, &[i]) {
                        placed = Some((x, 1));
                        break 'outer;
                    }
                }
            }
            // Too compact for one contact: with loops wanted, a monomer
            // nested against two or three particles may still fit.
            if placed.is_none() && !spec.is_tree() && !last && n1 >= 2 {
                placed = place_two(p, &hash, want, true, spec, rng).map(|x| (x, 2));
                if placed.is_none() && n1 >= 3 {
                    placed = place_three(p, &hash, want, spec, rng).map(|x| (x, 3));
                }
            }
            if placed.is_none() {
                return Err(SynthError::NoPlacement { n1, n2: 1, gamma, attempts: cands.len().min(MAX_PAIRS) * TRIES_PER_PAIR });
            }
        }
        let (x, made) = placed.expect("placed");
        p.push(x);
        c.contacts += made;
        plan.made += made;
        plan.monomers_left -= 1;
    }
    recentre(&mut c.p);
    Ok(c)
}

/// Pairs of cluster particles closer than `2δ` (a monomer can touch both), shuffled.
pub(super) fn close_pairs(p: &[Vec3], hash: &Hash, delta: f64, rng: &mut Rng) -> Vec<(usize, usize)> {
    let mut pairs: Vec<(usize, usize)> = (0..p.len()).flat_map(|i| hash.within(p, &p[i], 2.0 * delta).into_iter().filter(move |&(j, d)| j > i && d > 0.0).map(move |(j, _)| (i, j))).collect();
    shuffle(&mut pairs, rng);
    pairs
}

/// A monomer touching two cluster particles at exactly |x| = Γ, free of
/// overlaps: on the circle of points δ from both, where it meets the sphere
/// of radius Γ (at most two points per pair). Where no pair's circle meets
/// that sphere and `relax`, the overlap-free point of a circle nearest to it
/// (the next exact step restores Rg).
pub(super) fn place_two(p: &[Vec3], hash: &Hash, gamma: f64, relax: bool, spec: &SynthSpec, rng: &mut Rng) -> Option<Vec3> {
    let delta = spec.contact_distance;
    let min_dist = 2.0 * spec.radius;
    let mut nearest: Option<(f64, Vec3)> = None;
    for (i, j) in close_pairs(p, hash, delta, rng).into_iter().take(MAX_PAIRS) {
        let d = (p[j] - p[i]).norm();
        let mid = (p[i] + p[j]) * 0.5;
        let u = (p[j] - p[i]) / d;
        let h = (delta * delta - 0.25 * d * d).sqrt();
        let e1 = perpendicular(&u);
        let e2 = u.cross(&e1);
        // |mid + h(cos φ e1 + sin φ e2)|² = Γ²  ⇔  A cos φ + B sin φ = s.
        let (a, b) = (mid.dot(&e1), mid.dot(&e2));
        let rr = a.hypot(b);
        let s = (gamma * gamma - mid.norm_squared() - h * h) / (2.0 * h);
        let phi0 = b.atan2(a);
        if rr < 1e-12 * delta || s.abs() > rr {
            // The circle's point farthest out (s > rr) or nearest in.
            // (A circle centred on the origin is all at one |x|: any point.)
            let phi = if rr < 1e-12 * delta {
                2.0 * std::f64::consts::PI * rng.uniform()
            } else if s > 0.0 {
                phi0
            } else {
                phi0 + std::f64::consts::PI
            };
            let x = mid + (e1 * phi.cos() + e2 * phi.sin()) * h;
            let off = (x.norm() - gamma).abs();
            if relax && nearest.is_none_or(|(o, _)| off < o) && !hash.overlaps(p, &x, min_dist, &[i, j]) {
                nearest = Some((off, x));
            }
            continue;
        }
        let dphi = (s / rr).acos();
        let sign = if rng.uniform() < 0.5 { 1.0 } else { -1.0 };
        for phi in [phi0 + sign * dphi, phi0 - sign * dphi] {
            let x = mid + (e1 * phi.cos() + e2 * phi.sin()) * h;
            if !hash.overlaps(p, &x, min_dist, &[i, j]) {
                return Some(x);
            }
        }
    }
    nearest.map(|(_, x)| x)
}

/// A monomer touching three cluster particles, free of overlaps: of the two
/// points δ from all three (trilateration), over a sample of triples, the one
/// with |x| closest to Γ.
pub(super) fn place_three(p: &[Vec3], hash: &Hash, gamma: f64, spec: &SynthSpec, rng: &mut Rng) -> Option<Vec3> {
    let delta = spec.contact_distance;
    let min_dist = 2.0 * spec.radius;
    let mut best: Option<(f64, Vec3)> = None;
    let mut tried = 0;
    for (i, j) in close_pairs(p, hash, delta, rng) {
        if tried >= MAX_PAIRS {
            break;
        }
        for (l, _) in hash.within(p, &p[i], 2.0 * delta) {
            if l <= j || (p[l] - p[j]).norm() >= 2.0 * delta {
                continue;
            }
            tried += 1;
            for x in trilaterate(&p[i], &p[j], &p[l], delta).into_iter().flatten() {
                let off = (x.norm() - gamma).abs();
                if best.is_none_or(|(b, _)| off < b) && !hash.overlaps(p, &x, min_dist, &[i, j, l]) {
                    best = Some((off, x));
                }
            }
        }
    }
    best.map(|(_, x)| x)
}
