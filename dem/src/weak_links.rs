//! Weakly held pieces of an agglomerate: the particle sets that come off
//! when one contact breaks (behind a *bridge* of the contact graph) or when
//! two contacts break together (behind a *minimal two-contact cut*).
//!
//! A diagnostic of the agglomerates handed to stage 2 (docs/methods.md §1.6,
//! §2), not part of the specified physics: the study's fragmentations shed
//! pieces of 3 to 69 particles (`configs/study_reference.json`, §7), and an
//! agglomerate in which every small piece is held by three or more contacts
//! can shed one only by breaking three contacts at once. Stage 1 prints
//! this beside N, Rg and the coordination of every agglomerate it hands on.
//!
//! A piece is the smaller side of the cut (on a tie, the side without
//! particle 0); pieces are counted once however many cuts free them (a
//! chain of two particles held by two contacts is one piece, not two).
//! Cost: one depth-first search per contact, O(E (N + E)), meant for
//! agglomerates of up to a few thousand particles (`pipeline stage1` of the
//! three shipped ones, 275–514 particles, files read and copied included,
//! took 0.83 s wall on the 2-core machine while it ran two simulations).
use std::collections::HashSet;

/// The weakly held pieces of one connected agglomerate (module docs).
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct WeakLinks {
    /// Sizes of the distinct pieces held by one contact, ascending.
    pub by_one: Vec<usize>,
    /// Sizes of the distinct pieces held by exactly two contacts (neither
    /// of which alone frees anything), ascending.
    pub by_two: Vec<usize>,
}

const NONE: u32 = u32::MAX;

/// Depth-first search state, reused over the searches.
struct Search {
    /// CSR adjacency: neighbours of `v` are `nbr[start[v]..start[v + 1]]`
    /// as (particle, contact index).
    start: Vec<usize>,
    nbr: Vec<(u32, u32)>,
    /// Preorder number, low link, subtree size, contact to the parent.
    pre: Vec<u32>,
    low: Vec<u32>,
    sub: Vec<u32>,
    parent_edge: Vec<u32>,
    /// Particles in preorder, and the prefix sums of their hashes in it.
    order: Vec<u32>,
    prefix: Vec<u64>,
    stack: Vec<(u32, usize)>,
    /// A random 64-bit tag per particle: a piece is known by (size, sum of
    /// its tags), so that pieces freed by different cuts count once.
    tag: Vec<u64>,
}

impl Search {
    fn new(n: usize, edges: &[[u32; 2]]) -> Self {
        let (start, nbr) = crate::agglomerate::adjacency(n, edges);
        let mut rng = crate::rng::Rng::new(0x5EED_0F_B41D6E5);
        Search {
            start,
            nbr,
            pre: vec![NONE; n],
            low: vec![0; n],
            sub: vec![0; n],
            parent_edge: vec![NONE; n],
            order: vec![0; n],
            prefix: vec![0; n + 1],
            stack: Vec::with_capacity(n),
            tag: (0..n).map(|_| rng.next_u64()).collect(),
        }
    }

    /// One search from particle 0 with contact `skip` removed; calls
    /// `bridge(contact, child)` for every bridge of that graph (the child's
    /// subtree is the side without particle 0). Returns whether the graph
    /// without `skip` is connected.
    fn run(&mut self, skip: u32, mut bridge: impl FnMut(&Self, u32, u32)) -> bool {
        let n = self.pre.len();
        self.pre.fill(NONE);
        let mut t = 0u32;
        let visit = |s: &mut Self, v: u32, e: u32, t: &mut u32| {
            let vi = v as usize;
            s.pre[vi] = *t;
            s.low[vi] = *t;
            s.sub[vi] = 1;
            s.parent_edge[vi] = e;
            s.order[*t as usize] = v;
            *t += 1;
            s.stack.push((v, s.start[vi]));
        };
        visit(self, 0, NONE, &mut t);
        let mut found: Vec<(u32, u32)> = Vec::new();
        while let Some(&(v, it)) = self.stack.last() {
            let vi = v as usize;
            if it < self.start[vi + 1] {
                self.stack.last_mut().expect("non-empty").1 += 1;
                let (w, e) = self.nbr[it];
                if e == skip || e == self.parent_edge[vi] {
                    continue;
                }
                if self.pre[w as usize] == NONE {
                    visit(self, w, e, &mut t);
                } else {
                    self.low[vi] = self.low[vi].min(self.pre[w as usize]);
                }
            } else {
                self.stack.pop();
                if let Some(&(p, _)) = self.stack.last() {
                    let pi = p as usize;
                    self.low[pi] = self.low[pi].min(self.low[vi]);
                    self.sub[pi] += self.sub[vi];
                    if self.low[vi] > self.pre[pi] {
                        found.push((self.parent_edge[vi], v));
                    }
                }
            }
        }
        if t as usize != n {
            return false;
        }
        for k in 0..n {
            self.prefix[k + 1] = self.prefix[k].wrapping_add(self.tag[self.order[k] as usize]);
        }
        for (e, c) in found {
            bridge(self, e, c);
        }
        true
    }

    /// The piece a bridge to `child` frees: (size, tag sum) of the smaller
    /// side (module docs).
    fn piece(&self, child: u32) -> (usize, u64) {
        let n = self.pre.len();
        let (p, s) = (self.pre[child as usize] as usize, self.sub[child as usize] as usize);
        let inside = self.prefix[p + s].wrapping_sub(self.prefix[p]);
        if 2 * s <= n {
            (s, inside)
        } else {
            (n - s, self.prefix[n].wrapping_sub(inside))
        }
    }
}

/// The weakly held pieces of the agglomerate of `n` particles with the
/// given contacts (particle indices `< n`); `None` when they are not one
/// connected agglomerate of at least two particles.
pub fn weak_links(n: usize, edges: &[[u32; 2]]) -> Option<WeakLinks> {
    if n < 2 || edges.iter().any(|&[a, b]| a as usize >= n || b as usize >= n) {
        return None;
    }
    let mut s = Search::new(n, edges);
    let mut one: HashSet<(usize, u64)> = HashSet::new();
    let mut bridges = vec![false; edges.len()];
    if !s.run(NONE, |s, e, c| {
        bridges[e as usize] = true;
        one.insert(s.piece(c));
    }) {
        return None;
    }
    let mut two: HashSet<(usize, u64)> = HashSet::new();
    for e in 0..edges.len() {
        if bridges[e] {
            continue;
        }
        // Without contact e everything stays connected (e is no bridge);
        // a bridge f of what is left that was no bridge before makes the
        // minimal cut {e, f}.
        s.run(e as u32, |s, f, c| {
            if !bridges[f as usize] {
                two.insert(s.piece(c));
            }
        });
    }
    let sorted = |set: HashSet<(usize, u64)>| {
        let mut v: Vec<usize> = set.into_iter().map(|(size, _)| size).collect();
        v.sort_unstable();
        v
    };
    Some(WeakLinks { by_one: sorted(one), by_two: sorted(two) })
}

/// [`WeakLinks::describe`] of the agglomerate, or `not one connected
/// agglomerate` when [`weak_links`] refuses it: the line stage 1 and
/// `turb-agglom synth` print.
pub fn describe(n: usize, edges: &[[u32; 2]]) -> String {
    weak_links(n, edges).map_or_else(|| "not one connected agglomerate".to_string(), |w| w.describe())
}

impl WeakLinks {
    /// One line for logs, sizes grouped: `pieces held by one contact: 1;
    /// by two: 1 ×10, 72` (at most 8 sizes each, then the count left).
    pub fn describe(&self) -> String {
        fn sizes(v: &[usize]) -> String {
            if v.is_empty() {
                return "none".into();
            }
            let mut groups: Vec<(usize, usize)> = Vec::new();
            for &s in v {
                match groups.last_mut() {
                    Some((size, count)) if *size == s => *count += 1,
                    _ => groups.push((s, 1)),
                }
            }
            let mut parts: Vec<String> = groups.iter().take(8).map(|&(s, c)| if c == 1 { s.to_string() } else { format!("{s} ×{c}") }).collect();
            if groups.len() > 8 {
                let rest: usize = groups[8..].iter().map(|g| g.1).sum();
                parts.push(format!("{rest} more up to {}", groups.last().expect("non-empty").0));
            }
            parts.join(", ")
        }
        format!("pieces held by one contact: {}; by two: {}", sizes(&self.by_one), sizes(&self.by_two))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::rng::Rng;
    use std::collections::BTreeSet;

    /// Components of the graph without the contacts in `cut`, by search.
    fn components(n: usize, edges: &[[u32; 2]], cut: &[usize]) -> Vec<Vec<usize>> {
        let mut seen = vec![false; n];
        let mut comps = Vec::new();
        for s in 0..n {
            if seen[s] {
                continue;
            }
            seen[s] = true;
            let mut comp = vec![s];
            let mut k = 0;
            while k < comp.len() {
                let a = comp[k];
                for (e, &[x, y]) in edges.iter().enumerate() {
                    let (x, y) = (x as usize, y as usize);
                    let b = if x == a { y } else if y == a { x } else { continue };
                    if !cut.contains(&e) && !seen[b] {
                        seen[b] = true;
                        comp.push(b);
                    }
                }
                k += 1;
            }
            comp.sort_unstable();
            comps.push(comp);
        }
        comps
    }

    /// The smaller side of a two-component split (tie: without particle 0).
    fn smaller(c: &[Vec<usize>]) -> Vec<usize> {
        let (a, b) = (&c[0], &c[1]);
        if a.len() < b.len() || (a.len() == b.len() && !a.contains(&0)) {
            a.clone()
        } else {
            b.clone()
        }
    }

    /// Every single contact and every pair of contacts removed in turn.
    fn brute(n: usize, edges: &[[u32; 2]]) -> WeakLinks {
        let m = edges.len();
        let splits = |cut: &[usize]| components(n, edges, cut).len() > 1;
        let mut one = BTreeSet::new();
        let mut two = BTreeSet::new();
        for e in 0..m {
            let c = components(n, edges, &[e]);
            if c.len() == 2 {
                one.insert(smaller(&c));
            }
        }
        for e in 0..m {
            for f in e + 1..m {
                if splits(&[e]) || splits(&[f]) {
                    continue;
                }
                let c = components(n, edges, &[e, f]);
                if c.len() == 2 {
                    two.insert(smaller(&c));
                }
            }
        }
        let sizes = |s: BTreeSet<Vec<usize>>| {
            let mut v: Vec<usize> = s.into_iter().map(|p| p.len()).collect();
            v.sort_unstable();
            v
        };
        WeakLinks { by_one: sizes(one), by_two: sizes(two) }
    }

    #[test]
    fn a_chain_is_all_bridges() {
        // A chain of 6: the five bridges free 1, 2, 3, 2, 1 particles; no
        // contact is in a loop, so no minimal two-contact cut.
        let edges: Vec<[u32; 2]> = (0..5).map(|i| [i, i + 1]).collect();
        assert_eq!(weak_links(6, &edges), Some(WeakLinks { by_one: vec![1, 1, 2, 2, 3], by_two: vec![] }));
    }

    #[test]
    fn a_ring_frees_every_arc_by_two_contacts() {
        // A ring of 6: no bridge; each of the 15 pairs of contacts frees an
        // arc — 6 of one particle, 6 of two, 3 of three.
        let edges: Vec<[u32; 2]> = (0..6).map(|i| [i, (i + 1) % 6]).collect();
        let w = weak_links(6, &edges).unwrap();
        assert!(w.by_one.is_empty());
        assert_eq!(w.by_two, [vec![1; 6], vec![2; 6], vec![3; 3]].concat());
    }

    #[test]
    fn a_dumbbell_of_two_triangles() {
        // Triangles {0,1,2} and {3,4,5} joined by the contact 2–3: the bridge
        // frees a triangle; in each triangle two contacts free either far
        // corner alone, or both far corners together (the near corner stays
        // held across the bridge).
        let edges = [[0, 1], [1, 2], [2, 0], [2, 3], [3, 4], [4, 5], [5, 3]];
        let w = weak_links(6, &edges).unwrap();
        assert_eq!(w, WeakLinks { by_one: vec![3], by_two: vec![1, 1, 1, 1, 2, 2] });
        assert_eq!(w.describe(), "pieces held by one contact: 3; by two: 1 ×4, 2 ×2");
    }

    #[test]
    fn a_double_contact_is_not_a_bridge() {
        // Two contacts between the same particles are two contacts: the pair
        // 0–1 held twice is freed by two, the pendant 2 by one.
        let edges = [[0, 1], [1, 0], [1, 2]];
        assert_eq!(weak_links(3, &edges), Some(WeakLinks { by_one: vec![1], by_two: vec![1] }));
    }

    #[test]
    fn matches_removing_every_contact_and_pair_of_contacts() {
        let mut rng = Rng::new(17);
        for trial in 0..60 {
            let n = 4 + trial % 11;
            // A random tree plus a few loops (coordination 2 to about 4).
            let mut edges: Vec<[u32; 2]> = (1..n).map(|i| [rng.below(i) as u32, i as u32]).collect();
            for _ in 0..(trial % 4) * n / 3 {
                let (a, b) = (rng.below(n) as u32, rng.below(n) as u32);
                if a != b {
                    edges.push([a, b]);
                }
            }
            assert_eq!(weak_links(n, &edges).unwrap(), brute(n, &edges), "n = {n}, contacts {edges:?}");
        }
    }

    #[test]
    fn not_one_agglomerate_is_refused() {
        assert_eq!(weak_links(4, &[[0, 1], [2, 3]]), None);
        assert_eq!(weak_links(1, &[]), None);
        assert_eq!(weak_links(2, &[[0, 2]]), None);
        assert_eq!(describe(4, &[[0, 1], [2, 3]]), "not one connected agglomerate");
    }
}
