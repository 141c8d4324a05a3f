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
//!
//! The files: the request, its errors and the hierarchy here; particle–
//! cluster growth in `pca`; cluster–cluster joins and their closed loops
//! in `cca`; the geometry both use (the overlap hash, cones, rotations,
//! trilateration) in `geometry`.
use dem::agglomerate::centroid;
use dem::rng::Rng;
use dem::Vec3;
use std::fmt;

mod cca;
mod geometry;
mod pca;

use cca::join;
use geometry::Hash;
use pca::{grow, pca};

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
