//! Synthetic fractal agglomerates with prescribed N, d_f and k_f: tunable
//! hierarchical aggregation in the manner of Filippov et al. (2000) and
//! FracVAL (Morán et al. 2019).
//!
//! # Method
//! The N monomers (radius r, neighbours at the JKR equilibrium distance
//! `2r − δ0` of the material) are first grown into small sub-clusters by
//! particle–cluster aggregation (PCA), which are then joined pairwise,
//! level by level, by cluster–cluster aggregation (CCA) until one remains.
//! Each join of clusters of N1 and N2 particles places their centres of
//! mass at the distance Γ of
//! `N²Rg² = N (N1 Rg1² + N2 Rg2²) + Γ² N1 N2`, `N = N1 + N2`,
//! with `Rg = r (N/k_f)^(1/d_f)` the prescribed radius of gyration of the
//! result and `Rg1`, `Rg2` those of the two parts as built. This is the
//! parallel-axis theorem, so every join — in particular the last —
//! produces exactly the prescribed `Rg`, whatever small deviations the
//! earliest PCA steps had (two touching spheres cannot have an arbitrary
//! Rg; those steps clamp Γ to what a single contact allows).
//!
//! A join needs one particle i of the first cluster and one particle j of
//! the second to touch while the centres are Γ apart. With `a = |x_i − c1|`,
//! `b = |x_j − c2|` and contact distance `δ`, that is possible iff the
//! ranges `[|Γ − a|, Γ + a]` and `[|b − δ|, b + δ]` of `|x_i − c2|` overlap.
//! For a feasible (i, j) the positions are drawn at random on the circles
//! the constraints leave, the clusters are rotated rigidly into place with
//! random spins about the contact directions, and the candidate is kept if
//! no other pair overlaps. Every step has a bounded number of attempts, so
//! an impossible request fails with a message instead of hanging.
//!
//! # Closed loops: a prescribed mean coordination
//! With `coordination = C > 2` the same hierarchy closes loops, so that the
//! result has `round(C N / 2)` contacts instead of N − 1 (docs/methods.md §2: the
//! study's grown agglomerates have C = 3.9):
//! - a PCA step may place its monomer touching k = 1, 2 or 3 particles of
//!   the cluster. For k = 2 the monomer lies on the circle of points at the
//!   contact distance from both particles, and on the sphere |x| = Γ: one of
//!   at most two points, so Rg stays exactly as prescribed. For k = 3 it is
//!   one of the two points at the contact distance from three particles
//!   (trilateration); Γ is then only approached (the candidate closest to
//!   it is taken), and the next exact step — the last step of a cluster and
//!   every join are exact — restores the prescribed Rg. Where no pair's
//!   circle meets the sphere, the overlap-free circle point nearest to it is
//!   taken the same way; where a single contact cannot be placed without
//!   overlap (a compact k_f), the monomer is nested against two or three.
//! - a CCA join, once a single-contact placement without overlaps is found,
//!   closes up to two more contacts between the clusters: the nearest
//!   non-touching pairs of the placement are brought to the contact
//!   distance by a minimum-norm Newton iteration on the rigid motion of the
//!   second cluster (6 degrees of freedom) under the constraints |c2 − c1| =
//!   Γ and |x_i − x_j| = δ for each contact, and the result is kept if no
//!   other pair overlaps. Joins aim at `round(C − 1)` contacts (1 to 3).
//! - how many contacts each monomer makes is chosen step by step, by error
//!   diffusion, from the contacts still wanted over the steps still to come
//!   (joins counted at what they are expected to close); when the joins
//!   close fewer than expected the construction is repeated, from the same
//!   seed, expecting what they closed; when nested monomers made more
//!   contacts than wanted, it is repeated with joins aiming at fewer.
//!
//! The result has C within 0.05 of the request or fails with
//! `SynthError::Coordination`, naming what was reached. The hierarchy and
//! the Γ rule are those of Filippov et al. (2000) and FracVAL; placing a
//! monomer or a cluster at several contacts is this code's extension of
//! them (neither paper closes loops), in the spirit of the multiple-contact
//! deposition of restructured aggregates: a particle that arrives touching
//! two or three others instead of one.
//!
//! The result is one connected component with exactly N particles, N − 1
//! contacts (a tree, `coordination ≤ 2`) or `round(C N / 2)` (within 0.05 N
//! of it) otherwise, all at the equilibrium overlap, and no other overlaps.
use dem::agglomerate::centroid;
use dem::rng::Rng;
use dem::Vec3;
use nalgebra::{Rotation3, Unit, UnitQuaternion, Vector3};
use std::collections::HashMap;
use std::fmt;

/// What to build.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SynthSpec {
    pub n: usize,
    pub df: f64,
    pub kf: f64,
    /// Particle radius r.
    pub radius: f64,
    /// Centre distance of touching particles (2r − δ0).
    pub contact_distance: f64,
    pub seed: u64,
    /// Mean coordination number (2 × contacts / N); `≤ 2` builds the
    /// single-contact tree (N − 1 contacts).
    pub coordination: f64,
}

impl SynthSpec {
    /// The spec for N particles of `material` with d_f and a target Rg/d
    /// (k_f follows: N = k_f (Rg/r)^d_f).
    pub fn with_rg_over_d(n: usize, df: f64, rg_over_d: f64, seed: u64, material: &data_schema::Material) -> Self {
        let r = material.radius();
        let kf = n as f64 * (r / (rg_over_d * material.diameter)).powf(df);
        Self::with_kf(n, df, kf, seed, material)
    }

    /// The spec for N particles of `material` with d_f and k_f.
    pub fn with_kf(n: usize, df: f64, kf: f64, seed: u64, material: &data_schema::Material) -> Self {
        SynthSpec { n, df, kf, radius: material.radius(), contact_distance: dem::cluster::contact_distance(material), seed, coordination: 2.0 }
    }

    /// The same request with mean coordination `c` (`≤ 2`: a tree).
    pub fn with_coordination(self, c: f64) -> Self {
        SynthSpec { coordination: c, ..self }
    }

    /// Whether this request is the single-contact tree.
    pub fn is_tree(&self) -> bool {
        self.coordination <= 2.0
    }

    /// Contacts the result has: N − 1 for a tree, else `round(C N / 2)`
    /// (at least N − 1).
    pub fn target_contacts(&self) -> usize {
        if self.is_tree() {
            self.n - 1
        } else {
            ((self.coordination * self.n as f64 / 2.0).round() as usize).max(self.n - 1)
        }
    }
}

/// How far the reached mean coordination may lie from the request.
pub const COORDINATION_TOLERANCE: f64 = 0.05;
/// Most contacts a monomer or a join makes.
const MAX_CONTACTS: usize = 3;

/// Why a request cannot be built.
#[derive(Clone, Debug, PartialEq)]
pub enum SynthError {
    /// A parameter is outside its admissible range.
    Parameter(String),
    /// The prescribed Rg of a join is smaller than its parts allow (k_f or d_f too large).
    TooCompact { n1: usize, n2: usize, detail: String },
    /// Γ exceeds the reach of any touching configuration (k_f too small / d_f too low).
    TooLoose { n1: usize, n2: usize, gamma: f64, reach: f64 },
    /// Every placement attempt overlapped.
    NoPlacement { n1: usize, n2: usize, gamma: f64, attempts: usize },
    /// The construction could not close enough loops (or closed too many).
    Coordination { wanted: f64, reached: f64, detail: String },
}

impl fmt::Display for SynthError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            SynthError::Parameter(s) => write!(f, "{s}"),
            SynthError::TooCompact { n1, n2, detail } => write!(
                f,
                "cannot join clusters of {n1} and {n2} particles: the prescribed Rg is below what they allow ({detail}); lower k_f or raise d_f"
            ),
            SynthError::TooLoose { n1, n2, gamma, reach } => write!(
                f,
                "cannot join clusters of {n1} and {n2} particles: the centres must be Γ = {gamma:.4} apart but a single contact reaches at most {reach:.4}; raise k_f or d_f"
            ),
            SynthError::NoPlacement { n1, n2, gamma, attempts } => write!(
                f,
                "cannot join clusters of {n1} and {n2} particles at Γ = {gamma:.4} without overlaps after {attempts} attempts: the structure is too compact for this (N, d_f, k_f); lower d_f or k_f"
            ),
            SynthError::Coordination { wanted, reached, detail } if reached > wanted => write!(
                f,
                "mean coordination {wanted} not reached: the construction reached {reached:.3} ({detail}); the prescribed Rg is so compact that monomers must nest against several particles — raise the coordination, or lower k_f or d_f"
            ),
            SynthError::Coordination { wanted, reached, detail } => write!(
                f,
                "mean coordination {wanted} not reached: the construction reached {reached:.3} ({detail}); the limit is set by how many placements at several contacts the prescribed Γ leaves free of overlaps — lower the coordination, or raise d_f or k_f for more compact, more touching structures"
            ),
        }
    }
}

impl std::error::Error for SynthError {}

/// Prescribed radius of gyration `r (N/k_f)^(1/d_f)`.
pub fn prescribed_rg(n: usize, spec: &SynthSpec) -> f64 {
    spec.radius * (n as f64 / spec.kf).powf(1.0 / spec.df)
}

/// Sub-cluster size of the PCA stage.
const PCA_SIZE: usize = 12;
/// Random configurations tried per candidate pair (i, j).
const TRIES_PER_PAIR: usize = 24;
/// Candidate pairs tried per PCA step.
const MAX_PAIRS: usize = 400;
/// Work budget of one CCA join, in particle overlap checks: small joins
/// (the hard, compact ones) get many attempts, large joins fewer.
const JOIN_BUDGET: usize = 20_000_000;

/// Build the agglomerate: particle positions centred on their centroid.
pub fn generate(spec: &SynthSpec) -> Result<Vec<Vec3>, SynthError> {
    let SynthSpec { n, df, kf, radius, contact_distance, coordination, .. } = *spec;
    if n < 2 {
        return Err(SynthError::Parameter(format!("N must be at least 2, found {n}")));
    }
    if !(df > 1.0 && df <= 3.0) {
        return Err(SynthError::Parameter(format!("d_f must lie in (1, 3], found {df}")));
    }
    if !(kf > 0.0 && kf.is_finite()) {
        return Err(SynthError::Parameter(format!("k_f must be > 0, found {kf}")));
    }
    if !(radius > 0.0 && contact_distance > 0.0 && contact_distance <= 2.0 * radius) {
        return Err(SynthError::Parameter(format!("need r > 0 and 0 < contact distance ≤ 2r, found r = {radius}, {contact_distance}")));
    }
    let c_max = 2.0 * MAX_CONTACTS as f64;
    if !(coordination > 0.0 && coordination < c_max) {
        return Err(SynthError::Parameter(format!(
            "the mean coordination must lie in (0, {c_max}) (≤ 2 builds a tree; each particle is placed touching at most {MAX_CONTACTS}), found {coordination}"
        )));
    }
    if spec.is_tree() {
        return build(spec, 1, 1.0).map(|c| c.p);
    }
    // Joins are first expected to close what they aim at; when they close
    // fewer, build again expecting what they closed, so that the monomer
    // steps make up for it. When a compact structure forces more contacts
    // than wanted (monomers nested against several particles), build again
    // with joins aiming at fewer.
    let wanted = spec.target_contacts();
    // Within tolerance: |2 contacts/N − 2 wanted/N| ≤ COORDINATION_TOLERANCE.
    let close_enough = |contacts: usize| 2.0 * contacts.abs_diff(wanted) as f64 / n as f64 <= COORDINATION_TOLERANCE;
    let mut target = join_target(spec);
    let mut expected = target as f64;
    let mut best: Option<Cluster> = None;
    for _ in 0..5 {
        let c = build(spec, target, expected)?;
        let done = close_enough(c.contacts);
        let over = c.contacts > wanted;
        let per_join = (c.joins > 0).then(|| c.join_contacts as f64 / c.joins as f64);
        if best.as_ref().is_none_or(|b| c.contacts.abs_diff(wanted) < b.contacts.abs_diff(wanted)) {
            best = Some(c);
        }
        if done {
            break;
        }
        match per_join {
            _ if over && target > 1 => {
                target -= 1;
                expected = target as f64;
            }
            Some(pj) if (pj - expected).abs() > 1e-9 => expected = pj,
            _ => break,
        }
    }
    let best = best.expect("built once");
    if close_enough(best.contacts) {
        Ok(best.p)
    } else {
        Err(SynthError::Coordination {
            wanted: coordination,
            reached: 2.0 * best.contacts as f64 / n as f64,
            detail: format!("{} of {wanted} contacts; {} joins closed {} contacts", best.contacts, best.joins, best.join_contacts),
        })
    }
}

/// Contacts a join aims at: `round(C − 1)` within 1..=3 (1 for a tree).
fn join_target(spec: &SynthSpec) -> usize {
    if spec.is_tree() {
        1
    } else {
        ((spec.coordination - 1.0).round() as usize).clamp(1, MAX_CONTACTS)
    }
}

/// A cluster under construction and its number of contacts.
struct Cluster {
    p: Vec<Vec3>,
    contacts: usize,
    /// Joins made into it and the contacts they closed.
    joins: usize,
    join_contacts: usize,
}

/// The contact budget: how many contacts each coming monomer step makes.
struct Plan {
    wanted: usize,
    made: usize,
    monomers_left: usize,
    joins_left: usize,
    /// Contacts a join is expected to close.
    per_join: f64,
    carry: f64,
}

impl Plan {
    /// Contacts the next monomer aims at (1..=kmax), by error diffusion of
    /// the contacts still wanted over the steps to come. A tree always gets 1.
    fn next_k(&mut self, kmax: usize) -> usize {
        let need = self.wanted as f64 - self.made as f64 - self.joins_left as f64 * self.per_join;
        let x = (need / self.monomers_left.max(1) as f64).clamp(1.0, kmax as f64);
        let mut k = x.floor();
        self.carry += x - k;
        if self.carry >= 1.0 - 1e-9 {
            k += 1.0;
            self.carry -= 1.0;
        }
        (k as usize).min(kmax)
    }
}

/// One construction: PCA sub-clusters, then CCA joins aiming at `target`
/// contacts and expected to close `per_join`.
fn build(spec: &SynthSpec, target: usize, per_join: f64) -> Result<Cluster, SynthError> {
    let n = spec.n;
    let mut rng = Rng::new(spec.seed);
    // PCA sub-clusters of nearly equal sizes summing to N.
    let m = (n / PCA_SIZE).max(1);
    let mut plan = Plan { wanted: spec.target_contacts(), made: 0, monomers_left: n - m, joins_left: m - 1, per_join, carry: 0.0 };
    let mut clusters: Vec<Cluster> = (0..m).map(|k| n / m + usize::from(k < n % m)).map(|size| pca(size, spec, &mut plan, &mut rng)).collect::<Result<_, _>>()?;
    // CCA, level by level; an odd cluster out waits for the next level.
    while clusters.len() > 1 {
        let mut next = Vec::with_capacity(clusters.len() / 2 + 1);
        let mut it = clusters.into_iter();
        while let Some(a) = it.next() {
            match it.next() {
                Some(b) => next.push(match join(&a.p, &b.p, target, spec, &mut rng) {
                    Ok((p, closed)) => {
                        plan.made += closed;
                        plan.joins_left -= 1;
                        Cluster { p, contacts: a.contacts + b.contacts + closed, joins: a.joins + b.joins + 1, join_contacts: a.join_contacts + b.join_contacts + closed }
                    }
                    // Compact clusters that cannot interpenetrate enough: grow
                    // the larger one by particle–cluster steps instead.
                    Err(SynthError::NoPlacement { .. }) => {
                        let (big, small) = if a.p.len() >= b.p.len() { (a, b) } else { (b, a) };
                        let size = big.p.len() + small.p.len();
                        plan.joins_left -= 1;
                        plan.made -= small.contacts;
                        plan.monomers_left += small.p.len();
                        grow(big, size, spec, &mut plan, &mut rng)?
                    }
                    Err(e) => return Err(e),
                }),
                None => next.push(a),
            }
        }
        clusters = next;
    }
    Ok(clusters.pop().expect("one cluster"))
}

fn rg2(p: &[Vec3]) -> f64 {
    let c = centroid(p);
    p.iter().map(|x| (x - c).norm_squared()).sum::<f64>() / p.len() as f64
}

fn recentre(p: &mut [Vec3]) {
    let c = centroid(p);
    for x in p.iter_mut() {
        *x -= c;
    }
}

/// Γ² for joining parts of sizes n1, n2 with squared gyration radii g1, g2.
fn gamma2(n1: usize, g1: f64, n2: usize, g2: f64, spec: &SynthSpec) -> f64 {
    let nt = (n1 + n2) as f64;
    let rg = prescribed_rg(n1 + n2, spec);
    (nt * nt * rg * rg - nt * (n1 as f64 * g1 + n2 as f64 * g2)) / (n1 as f64 * n2 as f64)
}

/// A spatial hash of one cluster for overlap checks.
struct Hash {
    cell: f64,
    map: HashMap<(i64, i64, i64), Vec<usize>>,
}

impl Hash {
    fn new(p: &[Vec3], cell: f64) -> Self {
        let mut map: HashMap<(i64, i64, i64), Vec<usize>> = HashMap::new();
        for (i, x) in p.iter().enumerate() {
            map.entry(Self::key(x, cell)).or_default().push(i);
        }
        Self { cell, map }
    }
    fn key(x: &Vec3, cell: f64) -> (i64, i64, i64) {
        ((x.x / cell).floor() as i64, (x.y / cell).floor() as i64, (x.z / cell).floor() as i64)
    }
    /// Whether `x` is closer than `min_dist` (≤ cell) to any member not in `skip`.
    fn overlaps(&self, p: &[Vec3], x: &Vec3, min_dist: f64, skip: &[usize]) -> bool {
        let (cx, cy, cz) = Self::key(x, self.cell);
        let d2 = min_dist * min_dist;
        for dx in -1..=1 {
            for dy in -1..=1 {
                for dz in -1..=1 {
                    if let Some(v) = self.map.get(&(cx + dx, cy + dy, cz + dz)) {
                        if v.iter().any(|&q| !skip.contains(&q) && (p[q] - x).norm_squared() < d2) {
                            return true;
                        }
                    }
                }
            }
        }
        false
    }

    /// Members closer than `dist` to `x`, with their distances, in index order.
    fn within(&self, p: &[Vec3], x: &Vec3, dist: f64) -> Vec<(usize, f64)> {
        let (cx, cy, cz) = Self::key(x, self.cell);
        let r = (dist / self.cell).ceil() as i64;
        let mut out = Vec::new();
        for dx in -r..=r {
            for dy in -r..=r {
                for dz in -r..=r {
                    if let Some(v) = self.map.get(&(cx + dx, cy + dy, cz + dz)) {
                        out.extend(v.iter().map(|&q| (q, (p[q] - x).norm())).filter(|&(_, d)| d < dist));
                    }
                }
            }
        }
        out.sort_unstable_by_key(|&(q, _)| q);
        out
    }
}

/// A unit vector perpendicular to `e`.
fn perpendicular(e: &Vec3) -> Vec3 {
    let t = if e.x.abs() < 0.9 { Vec3::x() } else { Vec3::y() };
    e.cross(&t).normalize()
}

/// A point at angle `cos_t` from the unit axis `e` (random azimuth), unit length.
fn on_cone(e: &Vec3, cos_t: f64, rng: &mut Rng) -> Vec3 {
    let c = cos_t.clamp(-1.0, 1.0);
    let s = (1.0 - c * c).max(0.0).sqrt();
    let u1 = perpendicular(e);
    let u2 = e.cross(&u1);
    let phi = 2.0 * std::f64::consts::PI * rng.uniform();
    e * c + (u1 * phi.cos() + u2 * phi.sin()) * s
}

/// The rotation taking unit `from` to unit `to`, followed by a random spin about `to`.
fn align(from: &Vec3, to: &Vec3, rng: &mut Rng) -> Rotation3<f64> {
    let base = Rotation3::rotation_between(from, to).unwrap_or_else(|| {
        // Antiparallel: half a turn about any perpendicular axis.
        Rotation3::from_axis_angle(&Unit::new_normalize(perpendicular(from)), std::f64::consts::PI)
    });
    let spin = Rotation3::from_axis_angle(&Unit::new_normalize(*to), 2.0 * std::f64::consts::PI * rng.uniform());
    spin * base
}

fn random_rotation(rng: &mut Rng) -> Rotation3<f64> {
    // Shoemake's uniform random quaternion.
    let (u1, u2, u3) = (rng.uniform(), rng.uniform(), rng.uniform());
    let tau = 2.0 * std::f64::consts::PI;
    let q = nalgebra::Quaternion::new((u1).sqrt() * (tau * u3).cos(), (1.0 - u1).sqrt() * (tau * u2).sin(), (1.0 - u1).sqrt() * (tau * u2).cos(), (u1).sqrt() * (tau * u3).sin());
    UnitQuaternion::from_quaternion(q).to_rotation_matrix()
}

/// Particle–cluster aggregation of `size` monomers.
fn pca(size: usize, spec: &SynthSpec, plan: &mut Plan, rng: &mut Rng) -> Result<Cluster, SynthError> {
    grow(Cluster { p: vec![Vec3::zeros()], contacts: 0, joins: 0, join_contacts: 0 }, size, spec, plan, rng)
}

/// Grow a cluster to `size` particles by attaching monomers one at a time,
/// each at the distance Γ from the centre of mass that gives the prescribed
/// Rg of the grown cluster (clamped to what one contact allows: only the
/// first few steps of a fresh cluster need that), touching as many
/// particles as the plan asks (falling back to fewer where none fits).
fn grow(mut c: Cluster, size: usize, spec: &SynthSpec, plan: &mut Plan, rng: &mut Rng) -> Result<Cluster, SynthError> {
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
fn close_pairs(p: &[Vec3], hash: &Hash, delta: f64, rng: &mut Rng) -> Vec<(usize, usize)> {
    let mut pairs: Vec<(usize, usize)> = (0..p.len()).flat_map(|i| hash.within(p, &p[i], 2.0 * delta).into_iter().filter(move |&(j, d)| j > i && d > 0.0).map(move |(j, _)| (i, j))).collect();
    shuffle(&mut pairs, rng);
    pairs
}

/// A monomer touching two cluster particles at exactly |x| = Γ, free of
/// overlaps: on the circle of points δ from both, where it meets the sphere
/// of radius Γ (at most two points per pair). Where no pair's circle meets
/// that sphere and `relax`, the overlap-free point of a circle nearest to it
/// (the next exact step restores Rg).
fn place_two(p: &[Vec3], hash: &Hash, gamma: f64, relax: bool, spec: &SynthSpec, rng: &mut Rng) -> Option<Vec3> {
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
fn place_three(p: &[Vec3], hash: &Hash, gamma: f64, spec: &SynthSpec, rng: &mut Rng) -> Option<Vec3> {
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

/// The two points at distance δ from each of three centres (None where they do not exist).
fn trilaterate(p1: &Vec3, p2: &Vec3, p3: &Vec3, delta: f64) -> [Option<Vec3>; 2] {
    let d = (p2 - p1).norm();
    let ex = (p2 - p1) / d;
    let w = p3 - p1;
    let i = ex.dot(&w);
    let ey = w - ex * i;
    let j = ey.norm();
    if j < 1e-9 * d {
        return [None, None];
    }
    let ey = ey / j;
    let ez = ex.cross(&ey);
    let x = 0.5 * d;
    let y = (i * i + j * j) / (2.0 * j) - i * x / j;
    let z2 = delta * delta - x * x - y * y;
    if z2 < 0.0 {
        return [None, None];
    }
    let base = p1 + ex * x + ey * y;
    let z = z2.sqrt();
    [Some(base + ez * z), Some(base - ez * z)]
}

fn shuffle<T>(v: &mut [T], rng: &mut Rng) {
    for k in (1..v.len()).rev() {
        v.swap(k, rng.below(k + 1));
    }
}

/// Overlap-free single-contact placements a join examines for closing
/// more contacts before it settles for the best it found.
const CLOSURE_PLACEMENTS: usize = 40;

/// Cluster–cluster aggregation of two clusters (both centred on their
/// centroids) at `target` contacts or as close to it as found (at least
/// one): the joined positions and the contacts made between the two.
fn join(a: &[Vec3], b: &[Vec3], target: usize, spec: &SynthSpec, rng: &mut Rng) -> Result<(Vec<Vec3>, usize), SynthError> {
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
fn close_contacts(a: &[Vec3], hash: &Hash, b: &[Vec3], moved: &[Vec3], first: (usize, usize), rot: Rotation3<f64>, centre: Vec3, gamma: f64, target: usize, spec: &SynthSpec) -> Option<(Vec<Vec3>, usize)> {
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
fn newton_contacts(a: &[Vec3], b: &[Vec3], pairs: &[(usize, usize)], mut rot: Rotation3<f64>, mut centre: Vec3, gamma: f64, delta: f64) -> Option<(Rotation3<f64>, Vec3)> {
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

/// All pairs closer than 2r (the designed contacts), sorted.
pub fn contacts(p: &[Vec3], radius: f64) -> Vec<[u32; 2]> {
    let cell = 2.0 * radius;
    let hash = Hash::new(p, cell);
    let mut out = Vec::new();
    for (i, x) in p.iter().enumerate() {
        let (cx, cy, cz) = Hash::key(x, cell);
        for dx in -1..=1 {
            for dy in -1..=1 {
                for dz in -1..=1 {
                    if let Some(v) = hash.map.get(&(cx + dx, cy + dy, cz + dz)) {
                        for &j in v {
                            if j > i && (p[j] - x).norm() < cell {
                                out.push([i as u32, j as u32]);
                            }
                        }
                    }
                }
            }
        }
    }
    out.sort_unstable();
    out
}
