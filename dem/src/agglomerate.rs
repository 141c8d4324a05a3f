//! Agglomerates: connected components of the touching graph (docs/methods.md
//! §1.6) and their geometry (§2, §5).
//!
//! An agglomerate is a component with at least two particles; lone particles
//! are not agglomerates and get the label [`LONE`]. Labels are numbered in
//! the order of each component's smallest particle index, so they are
//! deterministic. Geometry unwraps periodic images along the contact graph
//! before computing centroid and `Rg = [(1/N) Σ |x_i − x̄|²]^(1/2)`.
use crate::domain::Domain;
use crate::Vec3;

/// Label of a particle that belongs to no agglomerate.
pub const LONE: i64 = -1;

/// Union–find with path halving and union by size.
#[derive(Clone, Debug)]
pub struct UnionFind {
    parent: Vec<u32>,
    size: Vec<u32>,
}

impl UnionFind {
    pub fn new(n: usize) -> Self {
        Self { parent: (0..n as u32).collect(), size: vec![1; n] }
    }

    pub fn find(&mut self, mut x: usize) -> usize {
        while self.parent[x] as usize != x {
            let gp = self.parent[self.parent[x] as usize];
            self.parent[x] = gp;
            x = gp as usize;
        }
        x
    }

    pub fn union(&mut self, a: usize, b: usize) {
        let (mut ra, mut rb) = (self.find(a), self.find(b));
        if ra == rb {
            return;
        }
        if self.size[ra] < self.size[rb] {
            std::mem::swap(&mut ra, &mut rb);
        }
        self.parent[rb] = ra as u32;
        self.size[ra] += self.size[rb];
    }
}

/// Agglomerate label of every particle (`LONE` for isolated ones) and the
/// number of agglomerates.
pub fn label(n: usize, edges: &[[u32; 2]]) -> (Vec<i64>, usize) {
    let mut uf = UnionFind::new(n);
    for &[a, b] in edges {
        uf.union(a as usize, b as usize);
    }
    let mut root_label = vec![LONE; n];
    let mut labels = vec![LONE; n];
    let mut count = 0usize;
    let mut sizes = vec![0u32; n];
    for i in 0..n {
        sizes[uf.find(i)] += 1;
    }
    for i in 0..n {
        let r = uf.find(i);
        if sizes[r] < 2 {
            continue;
        }
        if root_label[r] == LONE {
            root_label[r] = count as i64;
            count += 1;
        }
        labels[i] = root_label[r];
    }
    (labels, count)
}

/// Geometry of one agglomerate.
#[derive(Clone, Debug, PartialEq)]
pub struct AgglomerateStats {
    pub label: i64,
    /// Number of particles N.
    pub n: usize,
    /// Centroid (of the unwrapped agglomerate, wrapped back into the domain).
    pub centroid: Vec3,
    /// Radius of gyration.
    pub rg: f64,
    /// Coordination number: mean number of live contacts per particle.
    pub coordination: f64,
    /// Second moment of the coordination, [`second_moment`] of each
    /// member's contact count: below 1 when the rim is less coordinated
    /// than the core (docs/methods.md §5).
    pub coordination_moment: f64,
    /// Member particles, ascending.
    pub members: Vec<usize>,
    /// Unwrapped member positions (same order as `members`).
    pub unwrapped: Vec<Vec3>,
}

/// Second-moment measure of a per-particle quantity `f` over (unwrapped)
/// positions (docs/methods.md §5):
/// `μ(f) = N Σ |x_j − x̄|² f_j / (Σ |x_j − x̄|² · Σ f_j)`. 1 for a uniform
/// `f`; above 1 when `f` is concentrated at the periphery, below when at
/// the core. NaN when Σf = 0 or every position is the centroid.
pub fn second_moment(pos: &[Vec3], f: &[f64]) -> f64 {
    assert_eq!(pos.len(), f.len(), "one value per position");
    let c = centroid(pos);
    let r2: Vec<f64> = pos.iter().map(|x| (x - c).norm_squared()).collect();
    let num: f64 = r2.iter().zip(f).map(|(r, f)| r * f).sum();
    let (sr, sf): (f64, f64) = (r2.iter().sum(), f.iter().sum());
    pos.len() as f64 * num / (sr * sf)
}

/// Radius of gyration of a set of (unwrapped) positions.
pub fn radius_of_gyration(pos: &[Vec3]) -> f64 {
    let c = centroid(pos);
    (pos.iter().map(|x| (x - c).norm_squared()).sum::<f64>() / pos.len() as f64).sqrt()
}

/// Arithmetic mean of positions.
pub fn centroid(pos: &[Vec3]) -> Vec3 {
    pos.iter().fold(Vec3::zeros(), |a, x| a + x) / pos.len() as f64
}

/// The rotation that aligns a set of positions with its principal axes
/// (docs/methods.md §4): the rows are the eigenvectors of the gyration tensor
/// `(1/N) Σ (x − x̄)(x − x̄)ᵀ` in descending eigenvalue order (longest axis
/// first, so `Q (x − x̄)` has its largest extent along x), each signed so
/// that the third moment `Σ ((x − x̄)·e)³` along it is not negative, and the
/// third row `e₁ × e₂` so that `Q` is a proper rotation. The result does not
/// depend on the frame the positions are given in (up to the ties of
/// degenerate axes or vanishing third moments).
pub fn principal_axes(pos: &[Vec3]) -> nalgebra::Matrix3<f64> {
    let c = centroid(pos);
    let mut g = nalgebra::Matrix3::<f64>::zeros();
    for x in pos {
        let d = x - c;
        g += d * d.transpose();
    }
    g /= pos.len().max(1) as f64;
    let eig = nalgebra::SymmetricEigen::new(g);
    let mut order = [0usize, 1, 2];
    order.sort_by(|&a, &b| eig.eigenvalues[b].total_cmp(&eig.eigenvalues[a]));
    let axis = |k: usize| -> Vec3 {
        let e: Vec3 = eig.eigenvectors.column(order[k]).into_owned();
        let skew: f64 = pos.iter().map(|x| (x - c).dot(&e).powi(3)).sum();
        if skew < 0.0 {
            -e
        } else {
            e
        }
    };
    let (e1, e2) = (axis(0), axis(1));
    let e3 = e1.cross(&e2);
    nalgebra::Matrix3::from_rows(&[e1.transpose(), e2.transpose(), e3.transpose()])
}

/// The contact graph as CSR adjacency: the neighbours of particle `i` are
/// `adj[start[i]..start[i + 1]]`, each as (particle, index of the contact
/// in `edges`), in the order of `edges`.
pub(crate) fn adjacency(n: usize, edges: &[[u32; 2]]) -> (Vec<usize>, Vec<(u32, u32)>) {
    let mut start = vec![0usize; n + 1];
    for &[a, b] in edges {
        start[a as usize + 1] += 1;
        start[b as usize + 1] += 1;
    }
    for i in 0..n {
        start[i + 1] += start[i];
    }
    let mut fill = start.clone();
    let mut adj = vec![(0u32, 0u32); 2 * edges.len()];
    for (e, &[a, b]) in edges.iter().enumerate() {
        adj[fill[a as usize]] = (b, e as u32);
        fill[a as usize] += 1;
        adj[fill[b as usize]] = (a, e as u32);
        fill[b as usize] += 1;
    }
    (start, adj)
}

/// Statistics of every agglomerate, in label order.
pub fn agglomerates(pos: &[Vec3], edges: &[[u32; 2]], domain: &Domain) -> (Vec<i64>, Vec<AgglomerateStats>) {
    let n = pos.len();
    let (labels, count) = label(n, edges);
    let (start, adj) = adjacency(n, edges);
    let mut members: Vec<Vec<usize>> = vec![Vec::new(); count];
    for (i, &l) in labels.iter().enumerate() {
        if l != LONE {
            members[l as usize].push(i);
        }
    }
    // Unwrap each agglomerate by a breadth-first walk from its first member.
    let mut unwrapped = vec![Vec3::zeros(); n];
    let mut visited = vec![false; n];
    let mut queue = std::collections::VecDeque::new();
    let stats = members
        .into_iter()
        .enumerate()
        .map(|(l, mem)| {
            let s = mem[0];
            unwrapped[s] = pos[s];
            visited[s] = true;
            queue.push_back(s);
            while let Some(a) = queue.pop_front() {
                for &(b, _) in &adj[start[a]..start[a + 1]] {
                    let b = b as usize;
                    if !visited[b] {
                        visited[b] = true;
                        unwrapped[b] = unwrapped[a] + domain.minimal_image(pos[b] - pos[a]);
                        queue.push_back(b);
                    }
                }
            }
            let up: Vec<Vec3> = mem.iter().map(|&i| unwrapped[i]).collect();
            let degree: Vec<f64> = mem.iter().map(|&i| (start[i + 1] - start[i]) as f64).collect();
            let contacts: f64 = degree.iter().sum();
            AgglomerateStats {
                label: l as i64,
                n: mem.len(),
                centroid: domain.wrap(centroid(&up)),
                rg: radius_of_gyration(&up),
                coordination: contacts / mem.len() as f64,
                coordination_moment: second_moment(&up, &degree),
                members: mem,
                unwrapped: up,
            }
        })
        .collect();
    (labels, stats)
}

/// Least-squares power law `y = k x^p` fitted in log–log space over the
/// points with x, y > 0. Returns (p, k, number of points used) or None
/// with fewer than 2 distinct x.
pub fn power_law_fit(x: &[f64], y: &[f64]) -> Option<(f64, f64, usize)> {
    let pts: Vec<(f64, f64)> = x.iter().zip(y).filter(|(a, b)| **a > 0.0 && **b > 0.0).map(|(a, b)| (a.ln(), b.ln())).collect();
    let n = pts.len() as f64;
    if pts.len() < 2 {
        return None;
    }
    let mx = pts.iter().map(|p| p.0).sum::<f64>() / n;
    let my = pts.iter().map(|p| p.1).sum::<f64>() / n;
    let sxx: f64 = pts.iter().map(|p| (p.0 - mx).powi(2)).sum();
    if sxx <= 1e-300 {
        return None;
    }
    let sxy: f64 = pts.iter().map(|p| (p.0 - mx) * (p.1 - my)).sum();
    let p = sxy / sxx;
    Some((p, (my - p * mx).exp(), pts.len()))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::rng::Rng;

    /// Components by repeated graph search over an adjacency matrix.
    fn brute_components(n: usize, edges: &[[u32; 2]]) -> Vec<Vec<usize>> {
        let mut m = vec![vec![false; n]; n];
        for &[a, b] in edges {
            m[a as usize][b as usize] = true;
            m[b as usize][a as usize] = true;
        }
        let mut seen = vec![false; n];
        let mut comps = Vec::new();
        for s in 0..n {
            if seen[s] {
                continue;
            }
            let mut comp = vec![s];
            seen[s] = true;
            let mut k = 0;
            while k < comp.len() {
                let a = comp[k];
                for b in 0..n {
                    if m[a][b] && !seen[b] {
                        seen[b] = true;
                        comp.push(b);
                    }
                }
                k += 1;
            }
            comp.sort();
            if comp.len() >= 2 {
                comps.push(comp);
            }
        }
        comps
    }

    #[test]
    fn union_find_matches_brute_force_on_random_graphs() {
        let mut rng = Rng::new(11);
        for trial in 0..50 {
            let n = 5 + rng.below(200);
            let m = rng.below(n + n / 2);
            let edges: Vec<[u32; 2]> = (0..m)
                .filter_map(|_| {
                    let (a, b) = (rng.below(n) as u32, rng.below(n) as u32);
                    (a != b).then(|| [a.min(b), a.max(b)])
                })
                .collect();
            let (labels, count) = label(n, &edges);
            let brute = brute_components(n, &edges);
            assert_eq!(count, brute.len(), "trial {trial}");
            for (l, comp) in brute.iter().enumerate() {
                // Brute components are found in order of their smallest member: same numbering.
                for &i in comp {
                    assert_eq!(labels[i], l as i64, "trial {trial}");
                }
            }
            let in_comp: usize = brute.iter().map(Vec::len).sum();
            assert_eq!(labels.iter().filter(|&&l| l == LONE).count(), n - in_comp);
        }
    }

    #[test]
    fn geometry_unwraps_across_periodic_boundaries() {
        // A chain of 5 touching particles straddling x = 0 of a periodic box.
        let l = 1.0;
        let domain = Domain::periodic_cube(l);
        let xs = [0.92, 0.96, 0.0, 0.04, 0.08];
        let pos: Vec<Vec3> = xs.iter().map(|&x| Vec3::new(x, 0.5, 0.5)).collect();
        let edges = [[0, 1], [1, 2], [2, 3], [3, 4]];
        let (_, st) = agglomerates(&pos, &edges, &domain);
        assert_eq!(st.len(), 1);
        let a = &st[0];
        assert_eq!(a.n, 5);
        assert!((a.centroid.x - 0.0).abs() < 1e-12 || (a.centroid.x - 1.0).abs() < 1e-12);
        // Spacing 0.04: Rg² = (1/5) Σ (k·0.04)², k = −2..2 → 0.04²·2.
        assert!((a.rg - 0.04 * 2f64.sqrt()).abs() < 1e-12);
        assert!((a.coordination - 8.0 / 5.0).abs() < 1e-15);
        // Contacts 1, 2, 2, 2, 1 at r² ∝ 4, 1, 0, 1, 4: the ends, least
        // coordinated, lie outermost, μ = 5 · 12 / (10 · 8) = 0.75.
        assert!((a.coordination_moment - 0.75).abs() < 1e-12, "{}", a.coordination_moment);
    }

    #[test]
    fn second_moment_of_uniform_and_hand_computed_sets() {
        // Centroid 0; r² = 1, 1, 4, 4 (sum 10); with f = 0, 0, 1, 1:
        // Σ r² f = 8, Σ f = 2 → μ = 4 · 8 / 20 = 1.6; f = 1, 1, 0, 0 → 0.4.
        let p = [Vec3::new(1.0, 0.0, 0.0), Vec3::new(-1.0, 0.0, 0.0), Vec3::new(0.0, 2.0, 0.0), Vec3::new(0.0, -2.0, 0.0)];
        assert!((second_moment(&p, &[2.5; 4]) - 1.0).abs() < 1e-15);
        assert!((second_moment(&p, &[0.0, 0.0, 1.0, 1.0]) - 1.6).abs() < 1e-15);
        assert!((second_moment(&p, &[1.0, 1.0, 0.0, 0.0]) - 0.4).abs() < 1e-15);
        assert!(second_moment(&p, &[0.0; 4]).is_nan());
    }

    #[test]
    fn principal_axes_do_not_depend_on_the_frame() {
        // An irregular cluster, and the same cluster rotated and shifted.
        let pts: Vec<Vec3> = (0..40).map(|k| {
            let t = k as f64;
            Vec3::new(3.0 * (0.7 * t).sin() + 0.1 * t, 1.5 * (1.3 * t).cos(), 0.6 * (2.1 * t).sin() + 0.02 * t * t)
        }).collect();
        let rot = nalgebra::Rotation3::from_euler_angles(0.4, -1.1, 2.3);
        let moved: Vec<Vec3> = pts.iter().map(|x| rot * x + Vec3::new(5.0, -2.0, 1.0)).collect();
        let aligned = |p: &[Vec3]| -> Vec<Vec3> {
            let q = principal_axes(p);
            let c = centroid(p);
            p.iter().map(|x| q * (x - c)).collect()
        };
        let (a, b) = (aligned(&pts), aligned(&moved));
        for (x, y) in a.iter().zip(&b) {
            assert!((x - y).norm() < 1e-12, "{x:?} vs {y:?}");
        }
        // A proper rotation, the gyration tensor diagonal and descending.
        let q = principal_axes(&pts);
        assert!((q.determinant() - 1.0).abs() < 1e-12 && (q * q.transpose() - nalgebra::Matrix3::identity()).norm() < 1e-12);
        let m = |i: usize, j: usize| a.iter().map(|x| x[i] * x[j]).sum::<f64>() / a.len() as f64;
        assert!(m(0, 0) > m(1, 1) && m(1, 1) > m(2, 2));
        assert!(m(0, 1).abs() < 1e-12 && m(0, 2).abs() < 1e-12 && m(1, 2).abs() < 1e-12);
        assert!(a.iter().map(|x| x.x.powi(3)).sum::<f64>() >= 0.0 && a.iter().map(|x| x.y.powi(3)).sum::<f64>() >= 0.0);
    }
}
