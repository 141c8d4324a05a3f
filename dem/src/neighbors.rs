//! Neighbour search by cell lists and the pair list that owns contact
//! history (docs/methods.md §1.5).
//!
//! The list holds every pair closer than `r_i + r_j + δ_c + skin`, sorted by
//! `(i, j)` with `i < j`. It is rebuilt when some particle has moved more
//! than `skin/2` since the last build, so no pair can come into contact, or
//! leave the necking range, unseen in between. On a rebuild the history of
//! every surviving pair is carried over by a merge of the two sorted lists:
//! history is keyed by the pair, not by its slot.
use crate::contact::{ContactModel, PairConstants};
use crate::domain::Domain;
use crate::history::PairState;
use crate::particles::Particles;
use crate::Vec3;
use rayon::prelude::*;

/// Below this many particles the neighbour-list check runs serially.
pub const PAR_MIN_PARTICLES: usize = 4096;

/// The pair list with per-pair constants and history.
#[derive(Clone, Debug, Default)]
pub struct PairList {
    pub pairs: Vec<[u32; 2]>,
    pub state: Vec<PairState>,
    pub consts: Vec<PairConstants>,
    /// Extra search distance beyond the contact + necking range.
    pub skin: f64,
    /// Number of rebuilds so far (diagnostics).
    pub rebuilds: usize,
    ref_pos: Vec<Vec3>,
    /// CSR adjacency: for particle p, `adj[adj_start[p]..adj_start[p+1]]`
    /// holds `2·k + side` for each pair k of p (side 0: p is i; 1: p is j),
    /// in increasing pair order.
    adj_start: Vec<u32>,
    adj: Vec<u32>,
    /// Buffers a rebuild reuses, so it allocates nothing once the sizes settle.
    scratch: Scratch,
}

/// The buffers of [`PairList::rebuild`] and [`find_pairs`], kept between
/// rebuilds (a rebuild happens inside a particle step: "no allocation in
/// time steps").
#[derive(Clone, Debug, Default)]
struct Scratch {
    /// Per particle, its cell's coordinates.
    coords: Vec<[u32; 3]>,
    /// Cell `c` holds `items[start[c]..start[c + 1]]`.
    start: Vec<u32>,
    fill: Vec<u32>,
    items: Vec<u32>,
    /// Per chunk of [`SEARCH_CHUNK`] particles, the pairs it found, in order.
    found: Vec<Vec<[u32; 2]>>,
    /// The list before the last rebuild (its pairs and history), for the
    /// merge of the next one.
    pairs: Vec<[u32; 2]>,
    state: Vec<PairState>,
}

/// Particles per task of the neighbour search (fixed: the list does not
/// depend on the thread count; it is sorted anyway).
const SEARCH_CHUNK: usize = 512;

impl PairList {
    pub fn new(skin: f64) -> Self {
        Self { skin, ..Default::default() }
    }

    /// The pairs of particle `p` as `(pair index, p is j)`.
    #[inline]
    pub fn pairs_of(&self, p: usize) -> impl Iterator<Item = (usize, bool)> + '_ {
        let (s, e) = (self.adj_start[p] as usize, self.adj_start[p + 1] as usize);
        self.adj[s..e].iter().map(|&v| ((v >> 1) as usize, v & 1 == 1))
    }

    /// Whether a rebuild is due (first use, particle count changed, or a
    /// displacement above skin/2).
    pub fn needs_rebuild(&self, p: &Particles, domain: &Domain) -> bool {
        if !self.built_for(p.len()) {
            return true;
        }
        let moved = |(i, x): (usize, &Vec3)| self.moved_too_far(i, x, domain);
        if p.len() >= PAR_MIN_PARTICLES {
            p.pos.par_iter().enumerate().any(moved)
        } else {
            p.pos.iter().enumerate().any(moved)
        }
    }

    /// Whether the list was built for `n` particles (else it must be rebuilt).
    #[inline]
    pub fn built_for(&self, n: usize) -> bool {
        self.ref_pos.len() == n && self.adj_start.len() == n + 1
    }

    /// Where particle `i` was at the last build (call only when
    /// [`PairList::built_for`] holds).
    #[inline]
    pub fn reference_position(&self, i: usize) -> Vec3 {
        self.ref_pos[i]
    }

    /// Whether particle `i` has no listed pair.
    #[inline]
    pub fn is_alone(&self, i: usize) -> bool {
        self.adj_start[i] == self.adj_start[i + 1]
    }

    /// Whether particle `i`, now at `x`, moved more than skin/2 since the
    /// last build (call only when [`PairList::built_for`] holds).
    #[inline]
    pub fn moved_too_far(&self, i: usize, x: &Vec3, domain: &Domain) -> bool {
        self.displaced_too_far(&self.ref_pos[i], x, domain)
    }

    /// Whether a particle built into the list at `reference`, now at `x`,
    /// moved more than skin/2.
    #[inline]
    pub fn displaced_too_far(&self, reference: &Vec3, x: &Vec3, domain: &Domain) -> bool {
        domain.minimal_image(x - reference).norm_squared() > 0.25 * self.skin * self.skin
    }

    /// Rebuild from scratch, carrying history over by pair key.
    pub fn rebuild(&mut self, p: &Particles, domain: &Domain, model: &ContactModel) {
        let n = p.len();
        let r_max = p.max_radius();
        let reach = model.max_necking(r_max) + self.skin;
        let mut new_pairs = std::mem::take(&mut self.scratch.pairs);
        find_pairs(p, domain, 2.0 * r_max + reach, reach, &mut self.scratch, &mut new_pairs);

        // Merge history from the old sorted list into the new one.
        let mut state = std::mem::take(&mut self.scratch.state);
        state.clear();
        state.resize(new_pairs.len(), PairState::default());
        let mut k_old = 0;
        for (k, pr) in new_pairs.iter().enumerate() {
            while k_old < self.pairs.len() && self.pairs[k_old] < *pr {
                debug_assert!(!self.state[k_old].alive, "a live contact {:?} left the pair list", self.pairs[k_old]);
                k_old += 1;
            }
            if k_old < self.pairs.len() && self.pairs[k_old] == *pr {
                state[k] = self.state[k_old];
                k_old += 1;
            }
        }
        // Per-pair constants; monodisperse systems reuse one value.
        let mut memo: Option<(f64, f64, f64, f64, PairConstants)> = None;
        self.consts.clear();
        self.consts.extend(new_pairs.iter().map(|&[i, j]| {
            let (i, j) = (i as usize, j as usize);
            let key = (p.radius[i], p.radius[j], p.mass[i], p.mass[j]);
            match memo {
                Some((a, b, c, d, pc)) if (a, b, c, d) == key => pc,
                _ => {
                    let pc = model.pair_constants(key.0, key.1, key.2, key.3);
                    memo = Some((key.0, key.1, key.2, key.3, pc));
                    pc
                }
            }
        }));

        // CSR adjacency in increasing pair order.
        let count = &mut self.adj_start;
        count.clear();
        count.resize(n + 1, 0);
        for &[i, j] in &new_pairs {
            count[i as usize + 1] += 1;
            count[j as usize + 1] += 1;
        }
        for q in 0..n {
            count[q + 1] += count[q];
        }
        let fill = &mut self.scratch.fill;
        fill.clear();
        fill.extend_from_slice(count);
        self.adj.clear();
        self.adj.resize(2 * new_pairs.len(), 0);
        for (k, &[i, j]) in new_pairs.iter().enumerate() {
            self.adj[fill[i as usize] as usize] = (k as u32) << 1;
            fill[i as usize] += 1;
            self.adj[fill[j as usize] as usize] = ((k as u32) << 1) | 1;
            fill[j as usize] += 1;
        }

        // The old list's buffers become the next rebuild's scratch.
        self.scratch.pairs = std::mem::replace(&mut self.pairs, new_pairs);
        self.scratch.state = std::mem::replace(&mut self.state, state);
        self.ref_pos.clear();
        self.ref_pos.extend_from_slice(&p.pos);
        self.rebuilds += 1;
    }

    /// Number of pairs currently in contact.
    pub fn alive_count(&self) -> usize {
        self.state.iter().filter(|s| s.alive).count()
    }

    /// Rebuild from the positions with exactly `contacts` live: the list's
    /// own history is forgotten first (its live contacts may belong to
    /// other positions or another numbering and could leave the rebuilt
    /// list), then the stored contacts are set. Returns the first stored
    /// pair that is not a neighbour pair.
    pub fn rebuild_with_history(&mut self, p: &Particles, domain: &Domain, model: &ContactModel, contacts: &[([u32; 2], PairState)]) -> Result<(), [u32; 2]> {
        for st in self.state.iter_mut() {
            *st = PairState::default();
        }
        self.rebuild(p, domain, model);
        self.import_history(contacts)
    }

    /// Set history from stored contacts (e.g. read from an agglomerate
    /// file). Pairs must be in the list (call [`PairList::rebuild`] first);
    /// returns the first pair that is not.
    pub fn import_history(&mut self, contacts: &[([u32; 2], PairState)]) -> Result<(), [u32; 2]> {
        for (pr, st) in contacts {
            match self.pairs.binary_search(pr) {
                Ok(k) => self.state[k] = *st,
                Err(_) => return Err(*pr),
            }
        }
        Ok(())
    }
}

/// All pairs `i < j` with `|x_j − x_i| < r_i + r_j + reach`, sorted, into
/// `out`, via a cell list with cells no smaller than `cut` (≥ the largest
/// such distance). Each particle looks through its own and the 26
/// neighbouring cells (fewer, without repeats, on an axis of fewer than 3
/// cells) and keeps its partners `j > i` in increasing order; chunks of
/// particles search in parallel and their pairs are joined in particle
/// order, so the list is the same for any thread count.
fn find_pairs(p: &Particles, domain: &Domain, cut: f64, reach: f64, s: &mut Scratch, out: &mut Vec<[u32; 2]>) {
    out.clear();
    let n = p.len();
    if n < 2 {
        return;
    }
    // Cell geometry per axis.
    let mut lo = [0.0; 3];
    let mut nc = [1usize; 3];
    let mut width = [cut; 3];
    for a in 0..3 {
        if domain.periodic[a] {
            lo[a] = domain.lo[a];
            let l = domain.length(a);
            nc[a] = ((l / cut).floor() as usize).max(1);
            width[a] = l / nc[a] as f64;
        } else {
            let (mn, mx) = p.pos.iter().fold((f64::INFINITY, f64::NEG_INFINITY), |(mn, mx), x| (mn.min(x[a]), mx.max(x[a])));
            lo[a] = mn;
            nc[a] = (((mx - mn) / cut).floor() as usize).max(1);
            width[a] = ((mx - mn) / nc[a] as f64).max(cut);
        }
    }
    // Keep the cell count proportional to N for sparse, spread-out sets.
    let cap = (4 * n).max(27);
    while nc[0] * nc[1] * nc[2] > cap {
        for a in 0..3 {
            if !domain.periodic[a] || nc[a] > 3 {
                nc[a] = (nc[a] / 2).max(1);
                width[a] = if domain.periodic[a] { domain.length(a) / nc[a] as f64 } else { width[a] * 2.0 };
            }
        }
    }
    let cell_coord = |x: &Vec3| -> [u32; 3] {
        let mut c = [0u32; 3];
        for a in 0..3 {
            let v = ((x[a] - lo[a]) / width[a]).floor();
            c[a] = if domain.periodic[a] { (v as i64).rem_euclid(nc[a] as i64) as u32 } else { (v.max(0.0) as usize).min(nc[a] - 1) as u32 };
        }
        c
    };
    let flat = |c: [usize; 3]| (c[0] * nc[1] + c[1]) * nc[2] + c[2];
    let ncell = nc[0] * nc[1] * nc[2];
    s.coords.resize(n, [0; 3]);
    s.coords.par_iter_mut().zip(p.pos.par_iter()).for_each(|(c, x)| *c = cell_coord(x));
    let (coords, start, fill, items) = (&s.coords, &mut s.start, &mut s.fill, &mut s.items);
    start.clear();
    start.resize(ncell + 1, 0);
    let flat_of = |c: &[u32; 3]| flat([c[0] as usize, c[1] as usize, c[2] as usize]);
    for c in coords {
        start[flat_of(c) + 1] += 1;
    }
    for q in 0..ncell {
        start[q + 1] += start[q];
    }
    fill.clear();
    fill.extend_from_slice(start);
    items.resize(n, 0);
    for (i, c) in coords.iter().enumerate() {
        let f = flat_of(c);
        items[fill[f] as usize] = i as u32;
        fill[f] += 1;
    }
    // With 3 or more cells on every axis the 27 cells around a cell are distinct.
    let distinct = nc.iter().all(|&m| m >= 3);
    let (start, items) = (&*start, &*items);
    let chunks = n.div_ceil(SEARCH_CHUNK);
    s.found.resize_with(chunks, Vec::new);
    s.found.par_iter_mut().enumerate().for_each(|(ch, found)| {
        found.clear();
        for i in ch * SEARCH_CHUNK..((ch + 1) * SEARCH_CHUNK).min(n) {
            let c = coords[i];
            // The neighbouring cell coordinates per axis (wrapped on a
            // periodic axis, None off a bounded one).
            let near: [[Option<usize>; 3]; 3] = std::array::from_fn(|a| {
                let (v, m) = (c[a] as usize, nc[a]);
                if domain.periodic[a] {
                    [Some(if v == 0 { m - 1 } else { v - 1 }), Some(v), Some(if v + 1 == m { 0 } else { v + 1 })]
                } else {
                    [v.checked_sub(1), Some(v), (v + 1 < m).then_some(v + 1)]
                }
            });
            let first = found.len();
            let mut seen_cells = [usize::MAX; 27];
            let mut ns = 0;
            for qx in near[0].iter().flatten() {
                for qy in near[1].iter().flatten() {
                    for qz in near[2].iter().flatten() {
                        let f = flat([*qx, *qy, *qz]);
                        if !distinct {
                            if seen_cells[..ns].contains(&f) {
                                continue;
                            }
                            seen_cells[ns] = f;
                            ns += 1;
                        }
                        for &j in &items[start[f] as usize..start[f + 1] as usize] {
                            let j_us = j as usize;
                            if j_us <= i {
                                continue;
                            }
                            let d = domain.minimal_image(p.pos[j_us] - p.pos[i]);
                            let lim = p.radius[i] + p.radius[j_us] + reach;
                            if d.norm_squared() < lim * lim {
                                found.push([i as u32, j]);
                            }
                        }
                    }
                }
            }
            found[first..].sort_unstable_by_key(|pr| pr[1]);
        }
    });
    for f in &s.found {
        out.extend_from_slice(f);
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use data_schema::Material;

    fn brute(p: &Particles, domain: &Domain, reach: f64) -> Vec<[u32; 2]> {
        let mut out = Vec::new();
        for i in 0..p.len() {
            for j in i + 1..p.len() {
                let d = domain.minimal_image(p.pos[j] - p.pos[i]).norm();
                if d < p.radius[i] + p.radius[j] + reach {
                    out.push([i as u32, j as u32]);
                }
            }
        }
        out
    }

    fn cloud(n: usize, l: f64, seed: u64) -> Particles {
        let mut rng = crate::rng::Rng::new(seed);
        let mut p = Particles::default();
        let m = Material::default();
        for _ in 0..n {
            p.push(Vec3::new(rng.uniform() * l, rng.uniform() * l, rng.uniform() * l), 0.02 * (0.8 + 0.4 * rng.uniform()), &m, 0);
        }
        p
    }

    #[test]
    fn cell_list_matches_brute_force_periodic_open_and_mixed() {
        let model = ContactModel::new(Material::default());
        for (domain, seed) in [
            (Domain::periodic_cube(0.5), 1u64),
            (Domain::open(), 2),
            (Domain { lo: [0.0; 3], hi: [0.5, 0.0, 0.5], periodic: [true, false, true] }, 3),
            (Domain::periodic_cube(0.12), 4), // fewer than 3 cells per axis
        ] {
            let p = cloud(600, if domain.hi[0] > 0.2 || !domain.periodic[0] { 0.5 } else { 0.12 }, seed);
            let mut list = PairList::new(0.01);
            list.rebuild(&p, &domain, &model);
            let reach = model.max_necking(p.max_radius()) + 0.01;
            assert_eq!(list.pairs, brute(&p, &domain, reach), "domain {domain:?}");
        }
    }

    #[test]
    fn history_survives_rebuilds() {
        let model = ContactModel::new(Material::default());
        let domain = Domain::periodic_cube(0.5);
        let mut p = cloud(400, 0.5, 9);
        let mut list = PairList::new(0.01);
        list.rebuild(&p, &domain, &model);
        // Mark every third pair with a distinct history.
        for (k, st) in list.state.iter_mut().enumerate() {
            if k % 3 == 0 {
                *st = PairState { xi_s: Vec3::new(k as f64, 0.0, 0.0), xi_r: Vec3::new(0.0, k as f64, 0.0), alive: true, jkr_cache: 0.0 };
            }
        }
        let keyed: Vec<([u32; 2], PairState)> = list.pairs.iter().cloned().zip(list.state.iter().cloned()).filter(|(_, s)| s.alive).collect();
        // Reorder particles' neighbours by a tiny move and rebuild: every kept pair keeps its state.
        for x in p.pos.iter_mut() {
            x.x += 1e-4;
        }
        list.rebuild(&p, &domain, &model);
        for (pr, st) in keyed {
            let k = list.pairs.binary_search(&pr).expect("pair still listed");
            assert_eq!(list.state[k], st);
        }
    }
}
