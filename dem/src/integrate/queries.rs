//! What the contact state is (pair forces, compressive force per particle,
//! live contacts and their edges) and renumbering the particles in space order.
use crate::contact::PairForce;
use crate::history::PairState;
use crate::Vec3;
use super::DemSystem;

impl DemSystem {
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
