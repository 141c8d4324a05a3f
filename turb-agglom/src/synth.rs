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
//! The result is one connected component with exactly N particles and N − 1
//! contacts (a tree), all at the equilibrium overlap, and no other overlaps.
use dem::rng::Rng;
use dem::Vec3;
use nalgebra::{Rotation3, Unit, UnitQuaternion};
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
        SynthSpec { n, df, kf, radius: material.radius(), contact_distance: dem::cluster::contact_distance(material), seed }
    }
}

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
    let SynthSpec { n, df, kf, radius, contact_distance, .. } = *spec;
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
    let mut rng = Rng::new(spec.seed);
    // PCA sub-clusters of nearly equal sizes summing to N.
    let m = (n / PCA_SIZE).max(1);
    let mut clusters: Vec<Vec<Vec3>> = (0..m).map(|k| n / m + usize::from(k < n % m)).map(|size| pca(size, spec, &mut rng)).collect::<Result<_, _>>()?;
    // CCA, level by level; an odd cluster out waits for the next level.
    while clusters.len() > 1 {
        let mut next = Vec::with_capacity(clusters.len() / 2 + 1);
        let mut it = clusters.into_iter();
        while let Some(a) = it.next() {
            match it.next() {
                Some(b) => next.push(match join(&a, &b, spec, &mut rng) {
                    Ok(c) => c,
                    // Compact clusters that cannot interpenetrate enough: grow
                    // the larger one by particle–cluster steps instead.
                    Err(SynthError::NoPlacement { .. }) => {
                        let (big, small) = if a.len() >= b.len() { (a, b) } else { (b, a) };
                        let target = big.len() + small.len();
                        grow(big, target, spec, &mut rng)?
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

fn centroid(p: &[Vec3]) -> Vec3 {
    p.iter().fold(Vec3::zeros(), |s, x| s + x) / p.len() as f64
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
    /// Whether `x` is closer than `min_dist` (≤ cell) to any member but `skip`.
    fn overlaps(&self, p: &[Vec3], x: &Vec3, min_dist: f64, skip: usize) -> bool {
        let (cx, cy, cz) = Self::key(x, self.cell);
        let d2 = min_dist * min_dist;
        for dx in -1..=1 {
            for dy in -1..=1 {
                for dz in -1..=1 {
                    if let Some(v) = self.map.get(&(cx + dx, cy + dy, cz + dz)) {
                        if v.iter().any(|&q| q != skip && (p[q] - x).norm_squared() < d2) {
                            return true;
                        }
                    }
                }
            }
        }
        false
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
fn pca(size: usize, spec: &SynthSpec, rng: &mut Rng) -> Result<Vec<Vec3>, SynthError> {
    grow(vec![Vec3::zeros()], size, spec, rng)
}

/// Grow a cluster to `size` particles by attaching monomers one at a time,
/// each at the distance Γ from the centre of mass that gives the prescribed
/// Rg of the grown cluster (clamped to what one contact allows: only the
/// first few steps of a fresh cluster need that).
fn grow(mut p: Vec<Vec3>, size: usize, spec: &SynthSpec, rng: &mut Rng) -> Result<Vec<Vec3>, SynthError> {
    let delta = spec.contact_distance;
    let min_dist = 2.0 * spec.radius;
    while p.len() < size {
        let n1 = p.len();
        recentre(&mut p);
        let g1 = rg2(&p);
        let want = gamma2(n1, g1, 1, 0.0, spec).max(0.0).sqrt();
        let dists: Vec<f64> = p.iter().map(|x| x.norm()).collect();
        // Feasible Γ for a monomer touching particle i: [|a − δ|, a + δ].
        let lo = dists.iter().map(|a| (a - delta).abs()).fold(f64::INFINITY, f64::min);
        let hi = dists.iter().map(|a| a + delta).fold(0.0, f64::max);
        // Early PCA steps may not reach the prescription; clamp (the CCA joins restore Rg).
        let gamma = want.clamp(lo, hi);
        let hash = Hash::new(&p, min_dist);
        let mut cands: Vec<usize> = (0..n1).filter(|&i| (dists[i] - delta).abs() <= gamma + 1e-12 && gamma <= dists[i] + delta + 1e-12).collect();
        shuffle(&mut cands, rng);
        let mut placed = None;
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
                if !hash.overlaps(&p, &x, min_dist, i) {
                    placed = Some(x);
                    break 'outer;
                }
            }
        }
        match placed {
            Some(x) => p.push(x),
            None => return Err(SynthError::NoPlacement { n1, n2: 1, gamma, attempts: cands.len().min(MAX_PAIRS) * TRIES_PER_PAIR }),
        }
    }
    recentre(&mut p);
    Ok(p)
}

fn shuffle<T>(v: &mut [T], rng: &mut Rng) {
    for k in (1..v.len()).rev() {
        v.swap(k, rng.below(k + 1));
    }
}

/// Cluster–cluster aggregation of two clusters (both centred on their centroids).
fn join(a: &[Vec3], b: &[Vec3], spec: &SynthSpec, rng: &mut Rng) -> Result<Vec<Vec3>, SynthError> {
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
                if hash.overlaps(a, &y, min_dist, if k == j { i } else { usize::MAX }) {
                    ok = false;
                    break;
                }
                moved_b[k] = y;
            }
            if ok {
                let mut out = Vec::with_capacity(n1 + n2);
                out.extend_from_slice(a);
                out.extend_from_slice(&moved_b);
                recentre(&mut out);
                return Ok(out);
            }
        }
    }
    Err(SynthError::NoPlacement { n1, n2, gamma, attempts: pairs * per_pair })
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
