//! Conservative Gaussian blob coupling between particles and a
//! [`UniformGrid`] (METHODS.md §3).
//!
//! A particle quantity `Q_n` (the reaction force `−F_f,n`, or the particle
//! volume for the concentration) is spread as
//! `q(g_j) = Q_n f_w(g_j − x_n) / (G_cell Σ_{k∈Q} f_w(g_k − x_n))` with
//! `f_w(x) = exp(−|x|²/R²)`, so `Σ_j q(g_j) G_cell = Σ_n Q_n` exactly (to
//! round-off), whatever the normalisation of `f_w`. The support `Q` is the
//! box of nodes within `cutoff·R` of the nearest node along each axis;
//! periodic axes wrap, bounded axes clip it to the domain and the
//! normalisation runs over the clipped support (still conservative).
//! Because the Gaussian factorises, the weights are products of three 1-D
//! weight rows, and so is the normalisation.
//!
//! **Blob radius.** The caller chooses `R`; agglo's stages use `R = Δx`
//! (the grid spacing), of the order of the grid spacing as §3 asks, with
//! `cutoff = 3` (the truncated tail is below e⁻⁹ ≈ 1.2e-4 of the peak).
//!
//! Interpolation to particles uses the same weights, normalised:
//! `u(x_n) = Σ_j f_w(g_j − x_n) u_j / Σ_j f_w(g_j − x_n)` (the adjoint of
//! spreading, so a uniform field is reproduced exactly).
//!
//! Spreading runs in parallel over x-planes of the grid; each plane adds
//! the contributions of the particles whose support reaches it in a fixed
//! order (by x offset, then particle index), so the result is bitwise
//! independent of the thread count.
use crate::grid::UniformGrid;
use crate::Vec3;
use rayon::prelude::*;
use std::ops::{AddAssign, Mul};

/// Values that can be spread and interpolated (f64 and Vec3).
pub trait GridValue: Copy + Send + Sync + AddAssign + Mul<f64, Output = Self> + 'static {
    fn zero() -> Self;
}
impl GridValue for f64 {
    fn zero() -> Self {
        0.0
    }
}
impl GridValue for Vec3 {
    fn zero() -> Self {
        Vec3::zeros()
    }
}

/// Blob stencils for a set of particle positions, reused across calls.
#[derive(Clone, Debug)]
pub struct BlobSpreader {
    pub grid: UniformGrid,
    /// Blob radius R.
    pub radius: f64,
    /// Support half-width in units of R.
    pub cutoff: f64,
    half: [i64; 3],
    stride: usize,
    // Per-particle stencils (scratch, resized on demand only).
    base: Vec<[i64; 3]>,
    weights: Vec<f64>,
    /// 1 / Σ_support f_w (0 when the support is empty: outside the grid).
    inv_norm: Vec<f64>,
    bin_start: Vec<usize>,
    bin_items: Vec<u32>,
    bin_fill: Vec<usize>,
}

impl BlobSpreader {
    pub fn new(grid: UniformGrid, radius: f64, cutoff: f64) -> Self {
        assert!(radius > 0.0 && cutoff > 0.0, "blob radius and cutoff must be positive");
        let half = [0, 1, 2].map(|a| ((cutoff * radius / grid.spacing[a]).ceil() as i64).max(1));
        assert!(half.iter().all(|h| (2 * h + 1) as usize <= MAX_WIDTH), "blob support wider than {MAX_WIDTH} nodes");
        for a in 0..3 {
            if grid.periodic[a] {
                assert!(2 * half[a] < grid.n[a] as i64, "blob support ({} nodes) wider than the periodic axis {a} ({} nodes)", 2 * half[a] + 1, grid.n[a]);
            }
        }
        let stride = (0..3).map(|a| 2 * half[a] as usize + 1).sum();
        Self { grid, radius, cutoff, half, stride, base: Vec::new(), weights: Vec::new(), inv_norm: Vec::new(), bin_start: Vec::new(), bin_items: Vec::new(), bin_fill: Vec::new() }
    }

    /// Compute the stencils of the given positions. Returns how many
    /// particles have an empty support (entirely outside a bounded axis);
    /// those contribute nothing and interpolate to zero.
    pub fn prepare(&mut self, pos: &[Vec3]) -> usize {
        let n = pos.len();
        let g = self.grid;
        let (half, stride, r2) = (self.half, self.stride, self.radius * self.radius);
        self.base.resize(n, [0; 3]);
        self.weights.resize(n * stride, 0.0);
        self.inv_norm.resize(n, 0.0);
        self.base
            .par_iter_mut()
            .zip(self.weights.par_chunks_mut(stride))
            .zip(self.inv_norm.par_iter_mut())
            .zip(pos.par_iter())
            .for_each(|(((b, w), inv), x)| {
                let mut norm = 1.0;
                let mut off = 0;
                for a in 0..3 {
                    let c = ((x[a] - g.origin[a]) / g.spacing[a]).round() as i64;
                    b[a] = c;
                    let mut sum = 0.0;
                    for (k, d) in (-half[a]..=half[a]).enumerate() {
                        let i = c + d;
                        let v = if g.resolve(a, i).is_some() {
                            let dist = g.coord(a, i) - x[a];
                            (-dist * dist / r2).exp()
                        } else {
                            0.0
                        };
                        w[off + k] = v;
                        sum += v;
                    }
                    norm *= sum;
                    off += 2 * half[a] as usize + 1;
                }
                *inv = if norm > 0.0 { 1.0 / norm } else { 0.0 };
            });
        // Bin particles by their x base node.
        let (nx, hx) = (g.n[0] as i64, half[0]);
        let nbins = if g.periodic[0] { nx } else { nx + 2 * hx } as usize;
        let bin_of = |b: i64| -> Option<usize> {
            if g.periodic[0] {
                Some(b.rem_euclid(nx) as usize)
            } else if (-hx..nx + hx).contains(&b) {
                Some((b + hx) as usize)
            } else {
                None
            }
        };
        self.bin_start.clear();
        self.bin_start.resize(nbins + 1, 0);
        for b in &self.base {
            if let Some(k) = bin_of(b[0]) {
                self.bin_start[k + 1] += 1;
            }
        }
        for k in 0..nbins {
            self.bin_start[k + 1] += self.bin_start[k];
        }
        self.bin_items.resize(self.bin_start[nbins], 0);
        self.bin_fill.clear();
        self.bin_fill.extend_from_slice(&self.bin_start);
        for (i, b) in self.base.iter().enumerate() {
            if let Some(k) = bin_of(b[0]) {
                self.bin_items[self.bin_fill[k]] = i as u32;
                self.bin_fill[k] += 1;
            }
        }
        // Within a bin, order by the (y, z) base node: consecutive stencils
        // then share grid rows in cache (interpolation runs in this order,
        // spreading visits each bin in it).
        let base = &self.base;
        for k in 0..nbins {
            self.bin_items[self.bin_start[k]..self.bin_start[k + 1]].sort_unstable_by_key(|&p| (base[p as usize][1], base[p as usize][2], p));
        }
        self.inv_norm.iter().filter(|&&v| v == 0.0).count()
    }

    fn rows(&self, i: usize) -> (&[f64], &[f64], &[f64]) {
        let w = &self.weights[i * self.stride..(i + 1) * self.stride];
        let lx = 2 * self.half[0] as usize + 1;
        let ly = 2 * self.half[1] as usize + 1;
        (&w[..lx], &w[lx..lx + ly], &w[lx + ly..])
    }

    /// Spread one value per particle onto the grid: `out` is overwritten
    /// with the density `q` such that `Σ_j q_j G_cell = Σ_n values_n`.
    /// Call [`BlobSpreader::prepare`] with the current positions first.
    pub fn spread<T: GridValue>(&self, values: &[T], out: &mut [T]) {
        let g = self.grid;
        assert_eq!(values.len(), self.base.len(), "one value per prepared particle");
        assert_eq!(out.len(), g.len(), "output field size");
        let plane = g.n[1] * g.n[2];
        let inv_cell = 1.0 / g.cell_volume();
        let (hx, hy) = (self.half[0], self.half[1]);
        let nx = g.n[0] as i64;
        out.par_chunks_mut(plane).enumerate().for_each(|(ix, slab)| {
            slab.iter_mut().for_each(|v| *v = T::zero());
            for d in -hx..=hx {
                // Particles whose base node is ix − d reach plane ix with x-weight index d + hx.
                let b = ix as i64 - d;
                let bin = if g.periodic[0] {
                    b.rem_euclid(nx) as usize
                } else if (-hx..nx + hx).contains(&b) {
                    (b + hx) as usize
                } else {
                    continue;
                };
                for &p in &self.bin_items[self.bin_start[bin]..self.bin_start[bin + 1]] {
                    let p = p as usize;
                    let (wx, wy, wz) = self.rows(p);
                    let amp = values[p] * (wx[(d + hx) as usize] * self.inv_norm[p] * inv_cell);
                    let base = self.base[p];
                    let (zi, nzw) = self.z_nodes(base[2]);
                    for (ky, dy) in (-hy..=hy).enumerate() {
                        let Some(iy) = g.resolve(1, base[1] + dy) else { continue };
                        let ay = amp * wy[ky];
                        let row = &mut slab[iy * g.n[2]..(iy + 1) * g.n[2]];
                        for kz in 0..nzw {
                            let (k, iz) = zi[kz];
                            row[iz] += ay * wz[k];
                        }
                    }
                }
            }
        });
    }

    /// Spread K scalar values per particle onto K grids in one pass over
    /// the stencils: the same result as K calls of [`BlobSpreader::spread`].
    pub fn spread_many<const K: usize>(&self, values: [&[f64]; K], out: [&mut [f64]; K]) {
        let g = self.grid;
        for k in 0..K {
            assert_eq!(values[k].len(), self.base.len(), "one value per prepared particle");
            assert_eq!(out[k].len(), g.len(), "output field size");
        }
        let plane = g.n[1] * g.n[2];
        let inv_cell = 1.0 / g.cell_volume();
        let (hx, hy) = (self.half[0], self.half[1]);
        let nx = g.n[0] as i64;
        let ptrs: [SendPtr; K] = std::array::from_fn(|k| SendPtr(out[k].as_ptr() as *mut f64));
        (0..g.n[0]).into_par_iter().for_each(|ix| {
            // SAFETY: each task writes only its own x plane of every output.
            let slabs: [&mut [f64]; K] = std::array::from_fn(|k| unsafe { std::slice::from_raw_parts_mut(ptrs[k].0.add(ix * plane), plane) });
            let mut slabs = slabs;
            for sl in slabs.iter_mut() {
                sl.iter_mut().for_each(|v| *v = 0.0);
            }
            for d in -hx..=hx {
                let b = ix as i64 - d;
                let bin = if g.periodic[0] {
                    b.rem_euclid(nx) as usize
                } else if (-hx..nx + hx).contains(&b) {
                    (b + hx) as usize
                } else {
                    continue;
                };
                for &p in &self.bin_items[self.bin_start[bin]..self.bin_start[bin + 1]] {
                    let p = p as usize;
                    let (wx, wy, wz) = self.rows(p);
                    let scale = wx[(d + hx) as usize] * self.inv_norm[p] * inv_cell;
                    let amp: [f64; K] = std::array::from_fn(|k| values[k][p] * scale);
                    let base = self.base[p];
                    let (zi, nzw) = self.z_nodes(base[2]);
                    for (ky, dy) in (-hy..=hy).enumerate() {
                        let Some(iy) = g.resolve(1, base[1] + dy) else { continue };
                        let row0 = iy * g.n[2];
                        // The operation order of `spread`, so the results are bitwise equal.
                        let ay: [f64; K] = std::array::from_fn(|k| amp[k] * wy[ky]);
                        for &(kz, iz) in &zi[..nzw] {
                            for k in 0..K {
                                slabs[k][row0 + iz] += ay[k] * wz[kz];
                            }
                        }
                    }
                }
            }
        });
    }

    /// Interpolate a grid field to the prepared particles with the
    /// normalised blob weights.
    pub fn interpolate<T: GridValue>(&self, field: &[T], out: &mut [T]) {
        let g = self.grid;
        assert_eq!(field.len(), g.len(), "field size");
        assert_eq!(out.len(), self.base.len(), "one output per prepared particle");
        let (hx, hy) = (self.half[0], self.half[1]);
        out.par_iter_mut().enumerate().for_each(|(p, o)| {
            let mut acc = T::zero();
            let (wx, wy, wz) = self.rows(p);
            let base = self.base[p];
            let (zi, nzw) = self.z_nodes(base[2]);
            for (kx, dx) in (-hx..=hx).enumerate() {
                let Some(ix) = g.resolve(0, base[0] + dx) else { continue };
                for (ky, dy) in (-hy..=hy).enumerate() {
                    let Some(iy) = g.resolve(1, base[1] + dy) else { continue };
                    let wxy = wx[kx] * wy[ky];
                    let row = g.index(ix, iy, 0);
                    for &(k, iz) in &zi[..nzw] {
                        acc += field[row + iz] * (wxy * wz[k]);
                    }
                }
            }
            *o = acc * self.inv_norm[p];
        });
    }

    /// Interpolate K scalar fields at once (one pass over the stencils):
    /// the same result as K calls of [`BlobSpreader::interpolate`].
    pub fn interpolate_many<const K: usize>(&self, fields: [&[f64]; K], out: [&mut [f64]; K]) {
        let g = self.grid;
        let n = self.base.len();
        for k in 0..K {
            assert_eq!(fields[k].len(), g.len(), "field size");
            assert_eq!(out[k].len(), n, "one output per prepared particle");
        }
        let (hx, hy) = (self.half[0], self.half[1]);
        const CH: usize = 256;
        let ptrs: [SendPtr; K] = std::array::from_fn(|k| SendPtr(out[k].as_ptr() as *mut f64));
        // Particles in the x-binned order of `prepare` (neighbouring
        // stencils share grid planes in cache); unbinned ones (outside a
        // bounded axis) have zero weights and interpolate to zero.
        let binned = self.bin_items.len();
        for k in 0..K {
            if binned < n {
                out[k].iter_mut().for_each(|v| *v = 0.0);
            }
        }
        let order = &self.bin_items;
        (0..binned.div_ceil(CH)).into_par_iter().for_each(|c| {
            for &p in &order[c * CH..((c + 1) * CH).min(binned)] {
                let p = p as usize;
                let mut acc = [0.0; K];
                let (wx, wy, wz) = self.rows(p);
                let base = self.base[p];
                let (zi, nzw) = self.z_nodes(base[2]);
                for (kx, dx) in (-hx..=hx).enumerate() {
                    let Some(ix) = g.resolve(0, base[0] + dx) else { continue };
                    for (ky, dy) in (-hy..=hy).enumerate() {
                        let Some(iy) = g.resolve(1, base[1] + dy) else { continue };
                        let wxy = wx[kx] * wy[ky];
                        let row = g.index(ix, iy, 0);
                        for &(kz, iz) in &zi[..nzw] {
                            let w = wxy * wz[kz];
                            for k in 0..K {
                                acc[k] += fields[k][row + iz] * w;
                            }
                        }
                    }
                }
                for k in 0..K {
                    // SAFETY: each particle is in exactly one bin, so each p is written by one task.
                    unsafe { *ptrs[k].0.add(p) = acc[k] * self.inv_norm[p] };
                }
            }
        });
    }

    /// The z nodes of a stencil with base node `b`: (weight index, node)
    /// pairs, resolved once per particle (wrapped, or clipped at bounds).
    #[inline]
    fn z_nodes(&self, b: i64) -> ([(usize, usize); MAX_WIDTH], usize) {
        let hz = self.half[2];
        let mut out = [(0usize, 0usize); MAX_WIDTH];
        let mut m = 0;
        for (k, dz) in (-hz..=hz).enumerate() {
            if let Some(iz) = self.grid.resolve(2, b + dz) {
                out[m] = (k, iz);
                m += 1;
            }
        }
        (out, m)
    }
}

/// Widest stencil along an axis (2·half + 1).
const MAX_WIDTH: usize = 32;

#[derive(Clone, Copy)]
struct SendPtr(*mut f64);
unsafe impl Send for SendPtr {}
unsafe impl Sync for SendPtr {}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::rng::Rng;

    fn check_conservation(grid: UniformGrid, pos: Vec<Vec3>) {
        let mut rng = Rng::new(3);
        let forces: Vec<Vec3> = pos.iter().map(|_| rng.vec(1.0)).collect();
        let mut sp = BlobSpreader::new(grid, grid.spacing[0], 3.0);
        assert_eq!(sp.prepare(&pos), 0);
        let mut field = vec![Vec3::zeros(); grid.len()];
        sp.spread(&forces, &mut field);
        let total: Vec3 = field.iter().fold(Vec3::zeros(), |a, f| a + f) * grid.cell_volume();
        let expect: Vec3 = forces.iter().fold(Vec3::zeros(), |a, f| a + f);
        let scale: f64 = forces.iter().map(|f| f.norm()).sum();
        assert!((total - expect).norm() <= 1e-12 * scale, "{total:?} vs {expect:?}");
        // Per particle, too (the scheme is conservative particle by particle).
        for (k, f) in forces.iter().enumerate().take(5) {
            let mut one = vec![Vec3::zeros(); forces.len()];
            one[k] = *f;
            sp.spread(&one, &mut field);
            let t: Vec3 = field.iter().fold(Vec3::zeros(), |a, g| a + g) * grid.cell_volume();
            assert!((t - f).norm() <= 1e-13 * f.norm());
        }
    }

    #[test]
    fn spreading_conserves_force_in_a_periodic_box() {
        let l = 2.0 * std::f64::consts::PI;
        let grid = UniformGrid::periodic_cube(24, l);
        let mut rng = Rng::new(1);
        // Including particles right at the periodic boundary.
        let mut pos: Vec<Vec3> = (0..300).map(|_| Vec3::new(rng.uniform() * l, rng.uniform() * l, rng.uniform() * l)).collect();
        pos.push(Vec3::new(0.0, l - 1e-9, 1e-9));
        check_conservation(grid, pos);
    }

    #[test]
    fn spreading_conserves_force_next_to_a_wall() {
        // Walls at y = ±2 (nodes on the walls), periodic in x and z.
        let n = 20;
        let h = 4.0 / (n - 1) as f64;
        let grid = UniformGrid { n: [n, n, n], origin: [-2.0, -2.0, -2.0], spacing: [4.0 / n as f64, h, 4.0 / n as f64], periodic: [true, false, true] };
        let mut rng = Rng::new(2);
        let pos: Vec<Vec3> = (0..200)
            .map(|k| {
                // Half of them within one blob radius of a wall.
                let y = if k % 2 == 0 { 2.0 - rng.uniform() * h } else { -2.0 + 4.0 * rng.uniform() };
                Vec3::new(4.0 * rng.uniform() - 2.0, y, 4.0 * rng.uniform() - 2.0)
            })
            .collect();
        check_conservation(grid, pos);
    }

    #[test]
    fn interpolation_reproduces_uniform_and_is_thread_independent() {
        let grid = UniformGrid::periodic_cube(16, 1.0);
        let mut rng = Rng::new(8);
        let pos: Vec<Vec3> = (0..500).map(|_| Vec3::new(rng.uniform(), rng.uniform(), rng.uniform())).collect();
        let mut sp = BlobSpreader::new(grid, grid.spacing[0], 3.0);
        sp.prepare(&pos);
        let u = Vec3::new(0.3, -1.0, 2.0);
        let field = vec![u; grid.len()];
        let mut out = vec![Vec3::zeros(); pos.len()];
        sp.interpolate(&field, &mut out);
        for o in &out {
            assert!((o - u).norm() < 1e-14);
        }
        let vals: Vec<f64> = (0..pos.len()).map(|_| rng.uniform()).collect();
        let run = |t: usize| {
            let pool = rayon::ThreadPoolBuilder::new().num_threads(t).build().unwrap();
            let mut f = vec![0.0; grid.len()];
            pool.install(|| sp.spread(&vals, &mut f));
            f
        };
        assert_eq!(run(1), run(4));
    }

    #[test]
    fn interpolating_many_fields_at_once_matches_one_at_a_time() {
        for grid in [UniformGrid::periodic_cube(12, 1.0), UniformGrid { n: [10, 9, 12], origin: [0.0, -0.5, 0.0], spacing: [0.1; 3], periodic: [true, false, true] }] {
            let mut rng = Rng::new(5);
            let pos: Vec<Vec3> = (0..50).map(|_| Vec3::new(rng.uniform(), rng.uniform() * 0.8 - 0.45, rng.uniform() * 0.8)).collect();
            let mut sp = BlobSpreader::new(grid, grid.spacing[0], 3.0);
            sp.prepare(&pos);
            let f: Vec<Vec<f64>> = (0..3).map(|_| (0..grid.len()).map(|_| rng.uniform()).collect()).collect();
            let mut one = vec![vec![0.0; pos.len()]; 3];
            for k in 0..3 {
                sp.interpolate(&f[k], &mut one[k]);
            }
            let (mut a, mut b, mut c) = (vec![0.0; pos.len()], vec![0.0; pos.len()], vec![0.0; pos.len()]);
            sp.interpolate_many([&f[0], &f[1], &f[2]], [&mut a, &mut b, &mut c]);
            assert_eq!([a, b, c].to_vec(), one, "bitwise the same");
        }
    }

    #[test]
    fn spreading_many_values_at_once_matches_one_at_a_time() {
        let grid = UniformGrid { n: [10, 9, 12], origin: [0.0, -0.5, 0.0], spacing: [0.1; 3], periodic: [true, false, true] };
        let mut rng = Rng::new(6);
        let pos: Vec<Vec3> = (0..60).map(|_| Vec3::new(rng.uniform(), rng.uniform() * 0.8 - 0.45, rng.uniform() * 1.2)).collect();
        let mut sp = BlobSpreader::new(grid, grid.spacing[0], 3.0);
        sp.prepare(&pos);
        let v: Vec<Vec<f64>> = (0..2).map(|_| pos.iter().map(|_| rng.uniform() - 0.5).collect()).collect();
        let mut one = vec![vec![0.0; grid.len()]; 2];
        for k in 0..2 {
            sp.spread(&v[k], &mut one[k]);
        }
        let (mut a, mut b) = (vec![1.0; grid.len()], vec![1.0; grid.len()]);
        sp.spread_many([&v[0], &v[1]], [&mut a, &mut b]);
        assert_eq!([a, b].to_vec(), one, "bitwise the same");
    }
}
