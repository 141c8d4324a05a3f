//! Cluster–cluster aggregation: two clusters joined at the prescribed
//! distance of their centres, with up to two more contacts closed by a
//! Newton iteration on the second cluster's rigid motion.
use dem::rng::Rng;
use dem::Vec3;
use nalgebra::{Rotation3, Vector3};
use super::geometry::{align, on_cone, random_rotation, shuffle, Hash};
use super::{gamma2, recentre, rg2, SynthError, SynthSpec, JOIN_BUDGET, TRIES_PER_PAIR};

/// Overlap-free single-contact placements a join examines for closing
/// more contacts before it settles for the best it found.
pub(super) const CLOSURE_PLACEMENTS: usize = 40;

/// Cluster–cluster aggregation of two clusters (both centred on their
/// centroids) at `target` contacts or as close to it as found (at least
/// one): the joined positions and the contacts made between the two.
pub(super) fn join(a: &[Vec3], b: &[Vec3], target: usize, spec: &SynthSpec, rng: &mut Rng) -> Result<(Vec<Vec3>, usize), SynthError> {
    let (n1, n2) = (a.len(), b.len());
    let (g1, g2) = (rg2(a), rg2(b));
    let gg = gamma2(n1, g1, n2, g2, spec);
    let delta = spec.contact_distance;
    let min_dist = 2.0 * spec.radius;
    let da: Vec<f64> = a.iter().map(|x| x.norm()).collect();
    let db: Vec<f64> = b.iter().map(|x| x.norm()).collect();
    let reach = da.iter().cloned().fold(0.0, f64::max) + db.iter().cloned().fold(0.0, f64::max) + delta;
    if gg <= 0.0 {
        return Err(SynthError::TooCompact { n1, n2, detail: format!("Γ² = {gg:.3e} < 0 with Rg1 = {:.4}, Rg2 = {:.4}", g1.sqrt(), g2.sqrt()) });
    }
    let gamma = gg.sqrt();
    if gamma > reach {
        return Err(SynthError::TooLoose { n1, n2, gamma, reach });
    }
    // Feasible pairs: [|Γ − a|, Γ + a] ∩ [|b − δ|, b + δ] non-empty.
    let mut cands = Vec::new();
    for (i, &ai) in da.iter().enumerate() {
        for (j, &bj) in db.iter().enumerate() {
            let lo = (gamma - ai).abs().max((bj - delta).abs());
            let hi = (gamma + ai).min(bj + delta);
            if lo <= hi {
                cands.push((i, j, lo, hi));
            }
        }
    }
    if cands.is_empty() {
        return Err(SynthError::TooCompact { n1, n2, detail: format!("no particle pair can touch with the centres Γ = {gamma:.4} apart") });
    }
    let hash = Hash::new(a, min_dist);
    let mut moved_b = vec![Vec3::zeros(); n2];
    let max_attempts = (JOIN_BUDGET / n2).max(2000);
    let per_pair = (max_attempts / cands.len()).clamp(TRIES_PER_PAIR, 50 * TRIES_PER_PAIR);
    let pairs = cands.len().min(max_attempts / per_pair).max(1);
    // Two passes over the candidates: first in random order (most joins of
    // loose clusters succeed at once), then the compact case's best bets
    // first: pairs whose reach a + b + δ barely exceeds Γ, where the two
    // particles face each other along the line of centres and the bodies
    // of the clusters interpenetrate least.
    shuffle(&mut cands, rng);
    let mut by_slack = cands.clone();
    by_slack.sort_by(|x, y| (da[x.0] + db[x.1] - gamma).total_cmp(&(da[y.0] + db[y.1] - gamma)));
    let first = pairs / 4;
    let order = cands.iter().take(first).chain(by_slack.iter().take(pairs - first));
    let joined = |moved: &[Vec3]| {
        let mut out = Vec::with_capacity(n1 + n2);
        out.extend_from_slice(a);
        out.extend_from_slice(moved);
        recentre(&mut out);
        out
    };
    // The placement with the most contacts found so far (short of the
    // target), and how many overlap-free placements were examined for closure.
    let mut best: Option<(Vec<Vec3>, usize)> = None;
    let mut examined = 0;
    for &(i, j, lo, hi) in order {
        let (ai, bj) = (da[i], db[j]);
        for _ in 0..per_pair {
            let e = rng.unit_vector();
            let cb = e * gamma;
            // Point P of particle i: |P| = a, |P − c_B| = ρ.
            let rho = lo + (hi - lo) * rng.uniform();
            let pp = if ai == 0.0 { Vec3::zeros() } else { on_cone(&e, (ai * ai + gamma * gamma - rho * rho) / (2.0 * ai * gamma), rng) * ai };
            let w = pp - cb;
            let wn = w.norm();
            // Point Q of particle j: |Q − c_B| = b, |Q − P| = δ.
            let qq = if bj == 0.0 {
                cb
            } else if wn == 0.0 {
                cb + rng.unit_vector() * bj
            } else {
                cb + on_cone(&(w / wn), (bj * bj + wn * wn - delta * delta) / (2.0 * bj * wn), rng) * bj
            };
            let ra = if ai == 0.0 { random_rotation(rng) } else { align(&(a[i] / ai), &(pp / ai), rng) };
            let rb = if bj == 0.0 { random_rotation(rng) } else { align(&(b[j] / bj), &((qq - cb) / bj), rng) };
            // Work in A's frame rotated back: rotate B by ra⁻¹ instead of rotating A.
            let inv = ra.inverse();
            let mut ok = true;
            for (k, x) in b.iter().enumerate() {
                let y = inv * (cb + rb * x);
                if hash.overlaps(a, &y, min_dist, if k == j { std::slice::from_ref(&i) } else { &[] }) {
                    ok = false;
                    break;
                }
                moved_b[k] = y;
            }
            if !ok {
                continue;
            }
            if target == 1 {
                return Ok((joined(&moved_b), 1));
            }
            let (rot, centre) = (inv * rb, inv * cb);
            if let Some((moved, made)) = close_contacts(a, &hash, b, &moved_b, (i, j), rot, centre, gamma, target, spec) {
                if made == target {
                    return Ok((joined(&moved), made));
                }
                if best.as_ref().is_none_or(|(_, m)| made > *m) {
                    best = Some((moved, made));
                }
            } else if best.is_none() {
                best = Some((moved_b.clone(), 1));
            }
            examined += 1;
            if examined >= CLOSURE_PLACEMENTS {
                break;
            }
        }
        if examined >= CLOSURE_PLACEMENTS {
            break;
        }
    }
    match best {
        Some((moved, made)) => Ok((joined(&moved), made)),
        None => Err(SynthError::NoPlacement { n1, n2, gamma, attempts: pairs * per_pair }),
    }
}

/// From an overlap-free placement of cluster B (body positions `b`, placed
/// at `moved` = rot·b + centre) touching A at the pair `first`, close up to
/// `target − 1` more contacts: the nearest non-touching pairs (gap below r)
/// are brought to the contact distance δ by a minimum-norm Newton iteration
/// on B's rigid motion that keeps |centre| = Γ and the first contact.
/// Returns the placement with the most contacts (≥ 2) that is free of other
/// overlaps, or None.
#[allow(clippy::too_many_arguments)]
pub(super) fn close_contacts(a: &[Vec3], hash: &Hash, b: &[Vec3], moved: &[Vec3], first: (usize, usize), rot: Rotation3<f64>, centre: Vec3, gamma: f64, target: usize, spec: &SynthSpec) -> Option<(Vec<Vec3>, usize)> {
    let delta = spec.contact_distance;
    let min_dist = 2.0 * spec.radius;
    // Candidate pairs (i in A, j in B), nearest first.
    let mut near: Vec<(f64, usize, usize)> = Vec::new();
    for (j, y) in moved.iter().enumerate() {
        for (i, d) in hash.within(a, y, min_dist + spec.radius) {
            if (i, j) != first {
                near.push((d, i, j));
            }
        }
    }
    near.sort_by(|x, y| x.0.total_cmp(&y.0).then((x.1, x.2).cmp(&(y.1, y.2))));
    near.truncate(6);
    // Sets of extra contacts to try, largest first.
    let mut sets: Vec<Vec<(usize, usize)>> = Vec::new();
    if target >= 3 {
        for u in 0..near.len() {
            for v in u + 1..near.len() {
                sets.push(vec![(near[u].1, near[u].2), (near[v].1, near[v].2)]);
            }
        }
    }
    sets.extend(near.iter().map(|&(_, i, j)| vec![(i, j)]));
    for extra in sets {
        let mut pairs = vec![first];
        pairs.extend(extra);
        if let Some((r, c)) = newton_contacts(a, b, &pairs, rot, centre, gamma, delta) {
            let placed: Vec<Vec3> = b.iter().map(|x| r * x + c).collect();
            let free = placed.iter().enumerate().all(|(k, y)| {
                let skip: Vec<usize> = pairs.iter().filter(|&&(_, j)| j == k).map(|&(i, _)| i).collect();
                !hash.overlaps(a, y, min_dist, &skip)
            });
            if free {
                return Some((placed, pairs.len()));
            }
        }
    }
    None
}

/// Minimum-norm Newton iteration for B's rotation and centre so that
/// |centre| = Γ and |r·b_j + centre − a_i| = δ for every listed pair (i, j).
pub(super) fn newton_contacts(a: &[Vec3], b: &[Vec3], pairs: &[(usize, usize)], mut rot: Rotation3<f64>, mut centre: Vec3, gamma: f64, delta: f64) -> Option<(Rotation3<f64>, Vec3)> {
    let m = pairs.len() + 1;
    for _ in 0..40 {
        let mut jac = nalgebra::DMatrix::<f64>::zeros(m, 6);
        let mut g = nalgebra::DVector::<f64>::zeros(m);
        g[0] = 0.5 * (centre.norm_squared() - gamma * gamma);
        jac.fixed_view_mut::<1, 3>(0, 0).copy_from(&centre.transpose());
        let mut worst = (centre.norm() - gamma).abs() / gamma;
        for (row, &(i, j)) in pairs.iter().enumerate() {
            let rb = rot * b[j];
            let v = rb + centre - a[i];
            g[row + 1] = 0.5 * (v.norm_squared() - delta * delta);
            jac.fixed_view_mut::<1, 3>(row + 1, 0).copy_from(&v.transpose());
            jac.fixed_view_mut::<1, 3>(row + 1, 3).copy_from(&rb.cross(&v).transpose());
            worst = worst.max((v.norm() - delta).abs() / delta);
        }
        if worst < 1e-14 {
            return Some((rot, centre));
        }
        let jjt = &jac * jac.transpose();
        let y = jjt.lu().solve(&g)?;
        let mut step = -(jac.transpose() * y);
        // Keep each step a small rigid motion.
        let size = step.fixed_rows::<3>(0).norm() / delta + step.fixed_rows::<3>(3).norm();
        if size > 0.3 {
            step *= 0.3 / size;
        }
        centre += Vector3::new(step[0], step[1], step[2]);
        rot = Rotation3::new(Vector3::new(step[3], step[4], step[5])) * rot;
    }
    None
}
