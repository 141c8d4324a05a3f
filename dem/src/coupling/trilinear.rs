//! Trilinear interpolation of grid fields at particle centres: the option
//! `"sampling": "centroid"` of docs/methods.md §3 ("Sampling the fluid at a
//! particle"), beside the blob-weighted sample of [`super::blob`].
//!
//! A point between nodes `i` and `i + 1` of an axis, at the fraction `t` of
//! the spacing past node `i`, takes the weights `1 − t` and `t` along that
//! axis; the eight node weights are their products, so any field linear in
//! each coordinate is reproduced exactly. Periodic axes wrap. On a bounded
//! axis a point beyond its outermost node takes that node's value (the
//! fluid's nodes include the walls, so this only matters for a particle
//! overlapping a wall).
use crate::grid::UniformGrid;
use crate::Vec3;
use rayon::prelude::*;

/// The eight nodes and weights of one point.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Trilinear {
    pub nodes: [usize; 8],
    pub weights: [f64; 8],
}

impl Trilinear {
    /// The stencil of the point `x` on `grid`.
    pub fn at(grid: &UniformGrid, x: &Vec3) -> Self {
        let mut idx = [[0usize; 2]; 3];
        let mut w = [[0.0f64; 2]; 3];
        for a in 0..3 {
            let s = (x[a] - grid.origin[a]) / grid.spacing[a];
            let i0 = s.floor();
            let t = s - i0;
            let (i0, n) = (i0 as i64, grid.n[a] as i64);
            if grid.periodic[a] {
                idx[a] = [i0.rem_euclid(n) as usize, (i0 + 1).rem_euclid(n) as usize];
                w[a] = [1.0 - t, t];
            } else if i0 < 0 {
                idx[a] = [0, 0];
                w[a] = [1.0, 0.0];
            } else if i0 >= n - 1 {
                idx[a] = [(n - 1) as usize; 2];
                w[a] = [1.0, 0.0];
            } else {
                idx[a] = [i0 as usize, i0 as usize + 1];
                w[a] = [1.0 - t, t];
            }
        }
        let mut st = Trilinear::default();
        for (k, (nodes, weights)) in st.nodes.iter_mut().zip(st.weights.iter_mut()).enumerate() {
            let (a, b, c) = (k >> 2, (k >> 1) & 1, k & 1);
            *nodes = grid.index(idx[0][a], idx[1][b], idx[2][c]);
            *weights = w[0][a] * w[1][b] * w[2][c];
        }
        st
    }

    /// The field's value at the point.
    #[inline]
    pub fn apply(&self, field: &[f64]) -> f64 {
        self.nodes.iter().zip(&self.weights).map(|(&j, &w)| field[j] * w).sum()
    }
}

/// Trilinear stencils for a set of points, reused across calls.
#[derive(Clone, Debug, Default)]
pub struct TrilinearSampler {
    stencils: Vec<Trilinear>,
}

impl TrilinearSampler {
    /// The stencils of `pos` on `grid`.
    pub fn prepare(&mut self, grid: &UniformGrid, pos: &[Vec3]) {
        self.stencils.resize(pos.len(), Trilinear::default());
        self.stencils.par_iter_mut().zip(pos.par_iter()).with_min_len(1024).for_each(|(s, x)| *s = Trilinear::at(grid, x));
    }

    /// Each field at the prepared points.
    pub fn interpolate_many<const K: usize>(&self, fields: [&[f64]; K], out: [&mut [f64]; K]) {
        for (f, o) in fields.into_iter().zip(out) {
            assert_eq!(o.len(), self.stencils.len(), "one output per prepared point");
            o.par_iter_mut().zip(self.stencils.par_iter()).with_min_len(1024).for_each(|(v, s)| *v = s.apply(f));
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn field(g: &UniformGrid, f: impl Fn(f64, f64, f64) -> f64) -> Vec<f64> {
        let mut v = vec![0.0; g.len()];
        for i in 0..g.n[0] {
            for j in 0..g.n[1] {
                for k in 0..g.n[2] {
                    v[g.index(i, j, k)] = f(g.coord(0, i as i64), g.coord(1, j as i64), g.coord(2, k as i64));
                }
            }
        }
        v
    }

    #[test]
    fn a_trilinear_field_is_reproduced_exactly_between_nodes() {
        let g = UniformGrid { n: [6, 7, 5], origin: [-1.0, -2.0, 0.5], spacing: [0.5, 0.4, 0.3], periodic: [false; 3] };
        let f = |x: f64, y: f64, z: f64| 1.5 + 2.0 * x - 3.0 * y + 0.5 * z + 0.7 * x * y - 1.1 * y * z + 0.3 * x * z + 0.9 * x * y * z;
        let v = field(&g, f);
        let pts = [Vec3::new(-0.77, -1.31, 0.93), Vec3::new(1.2, 0.3, 1.61), Vec3::new(0.0, -0.5, 0.5)];
        let mut s = TrilinearSampler::default();
        s.prepare(&g, &pts);
        let mut out = vec![0.0; pts.len()];
        s.interpolate_many([&v], [&mut out]);
        for (p, o) in pts.iter().zip(&out) {
            let exact = f(p.x, p.y, p.z);
            assert!((o - exact).abs() < 1e-12 * exact.abs().max(1.0), "at {p:?}: {o} against {exact}");
        }
    }

    #[test]
    fn the_weights_sum_to_one_and_a_node_is_its_own_value() {
        let g = UniformGrid { n: [4, 4, 4], origin: [0.0; 3], spacing: [0.25; 3], periodic: [true, false, true] };
        let v = field(&g, |x, y, z| (x * 7.0).sin() + y * y + z);
        let st = Trilinear::at(&g, &Vec3::new(0.5, 0.25, 0.75));
        assert!((st.apply(&v) - v[g.index(2, 1, 3)]).abs() < 1e-15);
        let st = Trilinear::at(&g, &Vec3::new(0.91, 0.33, 0.07));
        assert!((st.weights.iter().sum::<f64>() - 1.0).abs() < 1e-15);
    }

    #[test]
    fn periodic_axes_wrap_and_bounded_axes_clamp() {
        let g = UniformGrid { n: [4, 3, 4], origin: [0.0; 3], spacing: [1.0; 3], periodic: [true, false, true] };
        let v = field(&g, |x, y, z| x + 10.0 * y + 100.0 * z);
        // Between the last node (x = 3) and the first (x = 4 ≡ 0) of the periodic x axis.
        let st = Trilinear::at(&g, &Vec3::new(3.25, 1.0, 0.0));
        assert!((st.apply(&v) - (0.75 * 3.0 + 0.25 * 0.0 + 10.0)).abs() < 1e-12);
        // Below and above the bounded y axis: the wall nodes' values.
        assert!((Trilinear::at(&g, &Vec3::new(1.0, -0.3, 2.0)).apply(&v) - 201.0).abs() < 1e-12);
        assert!((Trilinear::at(&g, &Vec3::new(1.0, 2.4, 2.0)).apply(&v) - 221.0).abs() < 1e-12);
        // A negative periodic coordinate wraps.
        assert!((Trilinear::at(&g, &Vec3::new(1.0, 1.0, -0.5)).apply(&v) - (1.0 + 10.0 + 0.5 * 300.0)).abs() < 1e-12);
    }
}
