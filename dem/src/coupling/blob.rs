//! Conservative Gaussian blob coupling between particles and a
//! [`UniformGrid`] (docs/methods.md §3).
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
//! weight rows, and so is the normalisation; each row comes from a
//! recurrence with two exponentials (`WeightRatios`).
//!
//! **Blob radius.** The caller chooses `R`; agglo's stages take it from
//! their config in units of Δx (`blob_radius`, default 1: `R = Δx`), with
//! `cutoff = 3` (the truncated tail is below e⁻⁹ ≈ 1.2e-4 of the peak).
//! The void fraction it gives at an agglomerate's particles, and why the
//! default is not yet the ε > 0.9 of §3: `docs/blob-radius.md`.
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
use crate::mem::SendPtr;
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
///
/// The stencils are stored in *slots*, in the order the grid passes visit
/// them: by the x base node (one bin per x node), then by the (y, z) base
/// node, then by particle index. `order[j]` is the particle of slot `j`.
/// Each pass then reads the stencil data front to back, and neighbouring
/// stencils share grid rows in cache.
#[derive(Clone, Debug)]
pub struct BlobSpreader {
    pub grid: UniformGrid,
    /// Blob radius R.
    pub radius: f64,
    /// Support half-width in units of R.
    pub cutoff: f64,
    half: [i64; 3],
    stride: usize,
    // Scratch, resized on demand only.
    /// Per particle, the node nearest to it.
    base: Vec<[i64; 3]>,
    /// Per slot, the three 1-D weight rows: `stride` values.
    weights: Vec<f64>,
    /// Per slot, the grid node of each weight (wrapped on periodic axes; 0
    /// where the weight is clipped off a bounded axis): `stride` values.
    nodes: Vec<u32>,
    /// Per slot and axis, the range `lo..hi` of weight indices whose nodes
    /// are on the grid (the whole row on a periodic axis).
    span: Vec<[[u8; 2]; 3]>,
    /// Per slot, 1 / Σ_support f_w (0 when the support is empty).
    inv_norm: Vec<f64>,
    /// Slots `bin_start[k]..bin_start[k + 1]` have x base bin k.
    bin_start: Vec<usize>,
    /// The particle of each slot. Particles whose x base node is so far
    /// off a bounded axis that their support misses the grid have none.
    order: Vec<u32>,
    bin_fill: Vec<usize>,
    /// Running sums of [`BlobSpreader::interpolate_many`], per slot.
    sums: Vec<[f64; LANES]>,
    /// Per y band of [`BlobSpreader::interpolate_many`], its gathered rows.
    band_bufs: Vec<Vec<f64>>,
    /// Per slot, the sort key of [`BlobSpreader::prepare`] ((y, z) base node, particle).
    sort_keys: Vec<(u64, u32)>,
    /// Per thread, a plane of sums ([`BlobSpreader::spread_many`],
    /// [`BlobSpreader::plane_rows`]).
    row_planes: Vec<RowPlane>,
    /// Per axis, the constant factors of the weight recurrence.
    ratios: [WeightRatios; 3],
}

/// The 1-D Gaussian weights `f_k = exp(−(δ + (k − h) Δ)²/R²)` of a
/// stencil row (`k = 0..2h`, `δ` the particle's offset from its base node,
/// `Δ` the node spacing) by a recurrence, two exponentials and a division
/// a row instead of `2h + 1` exponentials: `f_{k±1} = f_k q^{±1} c_k^±`
/// with `q = exp(−2δΔ/R²)` and the constants `c_k^± = exp(−(1 ± 2(k − h))
/// Δ²/R²)`. A weight `e^(−x)` `|d|` nodes from the base node is within
/// `(4 + 8|d| + 4x)` units in the last place of its exponential (rounding
/// `x` costs about `x` of them either way), which only changes round-off
/// (docs/methods.md §3's blob is unchanged; the stencils' exponentials were about
/// 70 % of their time); for blobs narrower than Δ/4 (where `q` could
/// overflow) every weight is its own exponential.
#[derive(Clone, Debug, Default)]
struct WeightRatios {
    /// `c_k^+` for the step from k to k + 1.
    up: Vec<f64>,
    /// `c_k^−` for the step from k to k − 1.
    down: Vec<f64>,
    /// Δ/R² · 2 (the exponent of q per unit of δ).
    two_spacing: f64,
    /// Whether the recurrence is used (Δ²/R² ≤ 16).
    on: bool,
}

impl WeightRatios {
    fn new(spacing: f64, radius: f64, half: i64) -> Self {
        let (r2, s2) = (radius * radius, spacing * spacing);
        let up = (-half..=half).map(|d| (-(1.0 + 2.0 * d as f64) * s2 / r2).exp()).collect();
        let down = (-half..=half).map(|d| (-(1.0 - 2.0 * d as f64) * s2 / r2).exp()).collect();
        Self { up, down, two_spacing: 2.0 * spacing / r2, on: s2 / r2 <= 16.0 }
    }

    /// The row's weights into `f` (length `2h + 1`): `delta` the offset of
    /// the base node from the particle, `dist(d)` that of node `d` (for the
    /// direct exponentials).
    #[inline]
    fn weights(&self, delta: f64, r2: f64, f: &mut [f64], dist: impl Fn(i64) -> f64) {
        let h = f.len() / 2;
        if !self.on {
            for (k, v) in f.iter_mut().enumerate() {
                let d = dist(k as i64 - h as i64);
                *v = (-d * d / r2).exp();
            }
            return;
        }
        let q = (-delta * self.two_spacing).exp();
        let qi = 1.0 / q;
        f[h] = (-delta * delta / r2).exp();
        for k in h + 1..f.len() {
            f[k] = f[k - 1] * q * self.up[k - 1];
        }
        for k in (0..h).rev() {
            f[k] = f[k + 1] * qi * self.down[k + 1];
        }
    }
}

/// One thread's plane of sums: the x plane [`PlaneRows`] holds in it (`usize::MAX`: none).
#[derive(Clone, Debug)]
struct RowPlane {
    ix: usize,
    acc: Vec<[f64; 4]>,
}

/// The spread of K values handed out row by row ([`BlobSpreader::plane_rows`]).
pub struct PlaneRows<'a, const K: usize> {
    spreader: &'a BlobSpreader,
    values: [&'a [f64]; K],
    /// One [`RowPlane`] per thread of the pool, each used by its thread only.
    planes: SendPtr<RowPlane>,
    threads: usize,
}

impl<const K: usize> PlaneRows<'_, K> {
    /// The spread values of the rows `iy0..iy0 + out[k].len() / n_z` of x
    /// plane `ix` into `out` (one array per value, z fastest). The calling
    /// thread spreads the plane when it does not hold it already, so a
    /// pass should ask for a plane's rows in a row from one thread (any
    /// order is correct; others spread the plane again).
    pub fn rows(&self, ix: usize, iy0: usize, out: [&mut [f64]; K]) {
        let sp = self.spreader;
        let nz = sp.grid.n[2];
        let o = iy0 * nz;
        let copy = |acc: &[[f64; 4]], out: [&mut [f64]; K]| {
            for (k, line) in out.into_iter().enumerate() {
                let len = line.len();
                for (v, a) in line.iter_mut().zip(&acc[o..o + len]) {
                    *v = a[k];
                }
            }
        };
        match rayon::current_thread_index().filter(|&t| t < self.threads) {
            Some(t) => {
                // SAFETY: plane t is used by pool thread t alone, and a call
                // does not reach the pool (no other task runs on this thread
                // in the middle of it).
                let plane = unsafe { &mut *self.planes.get().add(t) };
                if plane.ix != ix {
                    sp.spread_plane(self.values, ix, &mut plane.acc);
                    plane.ix = ix;
                }
                copy(&plane.acc, out);
            }
            None => {
                // Not on a thread of the pool the rows were made for: a plane of its own.
                let mut acc = vec![[0.0; 4]; sp.grid.n[1] * nz];
                sp.spread_plane(self.values, ix, &mut acc);
                copy(&acc, out);
            }
        }
    }
}

/// One particle's stencil: weight rows, node rows and valid ranges per axis.
#[derive(Clone, Copy)]
struct Stencil<'a> {
    w: [&'a [f64]; 3],
    node: [&'a [u32]; 3],
    span: [[u8; 2]; 3],
}

impl Stencil<'_> {
    /// The weights and nodes of axis `a` that lie on the grid.
    #[inline]
    fn row(&self, a: usize) -> (&[f64], &[u32]) {
        let [lo, hi] = self.span[a];
        let r = lo as usize..hi as usize;
        (&self.w[a][r.clone()], &self.node[a][r])
    }

    /// The first z node when the stencil's z nodes are one run of a grid
    /// row (they do not wrap); None when they wrap or are empty.
    #[inline]
    fn z_run(&self) -> Option<usize> {
        let (_, zn) = self.row(2);
        let z0 = *zn.first()? as usize;
        (*zn.last()? as usize == z0 + zn.len() - 1).then_some(z0)
    }

    /// (weight index, node) pairs of axis `a` that lie on the grid, in order.
    #[inline]
    fn axis(&self, a: usize) -> impl Iterator<Item = (usize, usize)> + '_ {
        let [lo, hi] = self.span[a];
        (lo as usize..hi as usize).map(move |k| (k, self.node[a][k] as usize))
    }
}

impl BlobSpreader {
    /// The support's half-width in nodes along each axis.
    fn half_widths(grid: &UniformGrid, radius: f64, cutoff: f64) -> [i64; 3] {
        [0, 1, 2].map(|a| ((cutoff * radius / grid.spacing[a]).ceil() as i64).max(1))
    }

    /// Whether a blob of `radius` (support `cutoff` radii each side) fits
    /// `grid`: positive, at most [`MAX_WIDTH`] nodes wide along every axis,
    /// and no wider than a periodic axis. The one check of the blob
    /// radius for both stages' configs; the error says which limit.
    pub fn check(grid: &UniformGrid, radius: f64, cutoff: f64) -> Result<(), String> {
        if !(radius > 0.0 && radius.is_finite() && cutoff > 0.0) {
            return Err(format!("the blob radius must be a positive number, found {radius}"));
        }
        if grid.n.iter().any(|&n| n > u32::MAX as usize) {
            return Err("grid axes of at most 2³² nodes".into());
        }
        let half = Self::half_widths(grid, radius, cutoff);
        for a in 0..3 {
            let width = 2 * half[a] + 1;
            if width as usize > MAX_WIDTH {
                return Err(format!("its support ({cutoff} radii each side) is {width} nodes wide along axis {a}, more than the {MAX_WIDTH} a stencil holds"));
            }
            if grid.periodic[a] && width > grid.n[a] as i64 {
                return Err(format!("its support ({cutoff} radii each side) is {width} nodes wide along axis {a}, wider than that periodic axis ({} nodes)", grid.n[a]));
            }
        }
        Ok(())
    }

    pub fn new(grid: UniformGrid, radius: f64, cutoff: f64) -> Self {
        if let Err(e) = Self::check(&grid, radius, cutoff) {
            panic!("{e}");
        }
        let half = Self::half_widths(&grid, radius, cutoff);
        let stride = (0..3).map(|a| 2 * half[a] as usize + 1).sum();
        Self {
            grid,
            radius,
            cutoff,
            half,
            stride,
            base: Vec::new(),
            weights: Vec::new(),
            nodes: Vec::new(),
            span: Vec::new(),
            inv_norm: Vec::new(),
            bin_start: Vec::new(),
            order: Vec::new(),
            bin_fill: Vec::new(),
            sums: Vec::new(),
            band_bufs: Vec::new(),
            sort_keys: Vec::new(),
            row_planes: Vec::new(),
            ratios: [0, 1, 2].map(|a| WeightRatios::new(grid.spacing[a], radius, half[a])),
        }
    }

    /// Compute the stencils of the given positions. Returns how many
    /// particles have an empty support (entirely outside a bounded axis);
    /// those contribute nothing and interpolate to zero.
    pub fn prepare(&mut self, pos: &[Vec3]) -> usize {
        let n = pos.len();
        let g = self.grid;
        let (half, stride, r2) = (self.half, self.stride, self.radius * self.radius);
        self.base.resize(n, [0; 3]);
        self.base.par_iter_mut().zip(pos.par_iter()).for_each(|(b, x)| {
            *b = [0, 1, 2].map(|a| ((x[a] - g.origin[a]) / g.spacing[a]).round() as i64);
        });
        // Bin particles by their x base node, then order each bin by the
        // (y, z) base node.
        let (nx, hx) = (g.n[0] as i64, half[0]);
        let nbins = if g.periodic[0] { nx } else { nx + 2 * hx } as usize;
        let bin_of = |b: i64| x_bin(&g, hx, b);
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
        let slots = self.bin_start[nbins];
        self.order.resize(slots, 0);
        self.bin_fill.clear();
        self.bin_fill.extend_from_slice(&self.bin_start);
        for (i, b) in self.base.iter().enumerate() {
            if let Some(k) = bin_of(b[0]) {
                self.order[self.bin_fill[k]] = i as u32;
                self.bin_fill[k] += 1;
            }
        }
        let base = &self.base;
        let starts = &self.bin_start;
        // Sort keys side by side (no lookup of the base node per comparison):
        // the (y, z) base node packed into one integer in the same order.
        self.sort_keys.resize(slots, (0, 0));
        let items = SendPtr(self.order.as_mut_ptr());
        let keys = SendPtr(self.sort_keys.as_mut_ptr());
        (0..nbins).into_par_iter().for_each(|k| {
            // SAFETY: the bins are disjoint ranges of `order` and `sort_keys`, one task each.
            let (bin, key) = unsafe { (std::slice::from_raw_parts_mut(items.get().add(starts[k]), starts[k + 1] - starts[k]), std::slice::from_raw_parts_mut(keys.get().add(starts[k]), starts[k + 1] - starts[k])) };
            for (kk, &p) in key.iter_mut().zip(bin.iter()) {
                let [_, y, z] = base[p as usize];
                *kk = (yz_key(y, z), p);
            }
            key.sort_unstable();
            for (p, kk) in bin.iter_mut().zip(key.iter()) {
                *p = kk.1;
            }
        });
        // The stencils, slot by slot.
        let ratios = &self.ratios;
        self.weights.resize(slots * stride, 0.0);
        self.nodes.resize(slots * stride, 0);
        self.span.resize(slots, [[0; 2]; 3]);
        self.inv_norm.resize(slots, 0.0);
        self.weights
            .par_chunks_mut(stride)
            .zip(self.nodes.par_chunks_mut(stride))
            .zip(self.span.par_iter_mut())
            .zip(self.inv_norm.par_iter_mut())
            .zip(self.order.par_iter())
            .for_each(|((((w, nd), sp), inv), &p)| {
                let (x, b) = (pos[p as usize], base[p as usize]);
                let mut norm = 1.0;
                let mut off = 0;
                let mut f = [0.0; MAX_WIDTH];
                for a in 0..3 {
                    let c = b[a];
                    let na = g.n[a] as i64;
                    let width = 2 * half[a] as usize + 1;
                    ratios[a].weights(g.coord(a, c) - x[a], r2, &mut f[..width], |d| g.coord(a, c + d) - x[a]);
                    // The first node of the row, wrapped once; the rest follow it.
                    let mut i = if g.periodic[a] { (c - half[a]).rem_euclid(na) } else { c - half[a] };
                    let (mut lo, mut hi) = (usize::MAX, 0);
                    let mut sum = 0.0;
                    for k in 0..width {
                        let v = if (0..na).contains(&i) {
                            nd[off + k] = i as u32;
                            lo = lo.min(k);
                            hi = k + 1;
                            f[k]
                        } else {
                            nd[off + k] = 0;
                            0.0
                        };
                        w[off + k] = v;
                        sum += v;
                        i += 1;
                        if g.periodic[a] && i == na {
                            i = 0;
                        }
                    }
                    sp[a] = if hi == 0 { [0, 0] } else { [lo as u8, hi as u8] };
                    norm *= sum;
                    off += width;
                }
                *inv = if norm > 0.0 { 1.0 / norm } else { 0.0 };
            });
        (n - slots) + self.inv_norm.iter().filter(|&&v| v == 0.0).count()
    }

    #[inline]
    fn stencil(&self, slot: usize) -> Stencil<'_> {
        let w = &self.weights[slot * self.stride..(slot + 1) * self.stride];
        let nd = &self.nodes[slot * self.stride..(slot + 1) * self.stride];
        let lx = 2 * self.half[0] as usize + 1;
        let ly = 2 * self.half[1] as usize + 1;
        Stencil { w: [&w[..lx], &w[lx..lx + ly], &w[lx + ly..]], node: [&nd[..lx], &nd[lx..lx + ly], &nd[lx + ly..]], span: self.span[slot] }
    }

    /// The slots of the particles whose x base node is `b` (None: no such bin).
    #[inline]
    fn bin(&self, b: i64) -> Option<std::ops::Range<usize>> {
        let k = x_bin(&self.grid, self.half[0], b)?;
        Some(self.bin_start[k]..self.bin_start[k + 1])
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
        let hx = self.half[0];
        out.par_chunks_mut(plane).enumerate().for_each(|(ix, slab)| {
            slab.iter_mut().for_each(|v| *v = T::zero());
            for d in -hx..=hx {
                // Particles whose base node is ix − d reach plane ix with x-weight index d + hx.
                let Some(bin) = self.bin(ix as i64 - d) else { continue };
                for j in bin {
                    let st = self.stencil(j);
                    let amp = values[self.order[j] as usize] * (st.w[0][(d + hx) as usize] * self.inv_norm[j] * inv_cell);
                    let (wz, zn) = st.row(2);
                    let z0 = st.z_run();
                    for (ky, iy) in st.axis(1) {
                        let ay = amp * st.w[1][ky];
                        let row = &mut slab[iy * g.n[2]..(iy + 1) * g.n[2]];
                        if let Some(z0) = z0 {
                            for (r, &wzv) in row[z0..z0 + wz.len()].iter_mut().zip(wz) {
                                *r += ay * wzv;
                            }
                        } else {
                            for (&wzv, &iz) in wz.iter().zip(zn) {
                                row[iz as usize] += ay * wzv;
                            }
                        }
                    }
                }
            }
        });
    }

    /// Spread K ≤ 4 scalar values per particle onto K grids in one pass
    /// over the stencils: the same result as K calls of
    /// [`BlobSpreader::spread`]. Each thread accumulates its x planes in a
    /// plane of 4-vectors ([`BlobSpreader::spread_plane`]), then copies the
    /// plane out; every node receives its additions in the order of
    /// `spread`, so the results are bitwise equal.
    pub fn spread_many<const K: usize>(&mut self, values: [&[f64]; K], out: [&mut [f64]; K]) {
        let g = self.grid;
        self.check_values(&values);
        for o in &out {
            assert_eq!(o.len(), g.len(), "output field size");
        }
        let plane = g.n[1] * g.n[2];
        let threads = self.thread_planes().min(g.n[0]);
        let ptrs: [SendPtr<f64>; K] = std::array::from_fn(|k| SendPtr(out[k].as_ptr() as *mut f64));
        let mut sums = std::mem::take(&mut self.row_planes);
        let this = &*self;
        sums[..threads].par_iter_mut().enumerate().for_each(|(t, rp)| {
            let acc = &mut rp.acc;
            for ix in (t..g.n[0]).step_by(threads) {
                this.spread_plane(values, ix, acc);
                for k in 0..K {
                    // SAFETY: each x plane belongs to one thread's share.
                    let slab = unsafe { std::slice::from_raw_parts_mut(ptrs[k].get().add(ix * plane), plane) };
                    for (o, a) in slab.iter_mut().zip(acc.iter()) {
                        *o = a[k];
                    }
                }
            }
        });
        self.row_planes = sums;
    }

    /// One plane of sums per thread of the current pool (for
    /// [`BlobSpreader::spread_many`] and [`BlobSpreader::plane_rows`]),
    /// none holding a plane yet; returns the thread count.
    fn thread_planes(&mut self) -> usize {
        let plane = self.grid.n[1] * self.grid.n[2];
        let threads = rayon::current_num_threads();
        if self.row_planes.len() != threads || self.row_planes.first().is_some_and(|p| p.acc.len() != plane) {
            self.row_planes = (0..threads).map(|_| RowPlane { ix: usize::MAX, acc: vec![[0.0; 4]; plane] }).collect();
        }
        for p in &mut self.row_planes {
            p.ix = usize::MAX;
        }
        threads
    }

    /// The K ≤ 4 per-particle value arrays of a spread: one value per prepared particle.
    fn check_values<const K: usize>(&self, values: &[&[f64]; K]) {
        assert!(K <= 4, "at most 4 values per particle at once");
        for v in values {
            assert_eq!(v.len(), self.base.len(), "one value per prepared particle");
        }
    }

    /// The spread of K ≤ 4 values onto x plane `ix` into `acc` (the
    /// plane's nodes in (y, z) order, the K values of a node side by side,
    /// one vector addition per node; rows 3 to 25 nodes wide with a fixed
    /// width, unrolled). Every node receives its additions in the order of
    /// [`BlobSpreader::spread`] (by x offset, then slot).
    fn spread_plane<const K: usize>(&self, values: [&[f64]; K], ix: usize, acc: &mut [[f64; 4]]) {
        let g = self.grid;
        let inv_cell = 1.0 / g.cell_volume();
        let hx = self.half[0];
        acc.iter_mut().for_each(|v| *v = [0.0; 4]);
        for d in -hx..=hx {
            let Some(bin) = self.bin(ix as i64 - d) else { continue };
            for j in bin {
                let st = self.stencil(j);
                let p = self.order[j] as usize;
                let scale = st.w[0][(d + hx) as usize] * self.inv_norm[j] * inv_cell;
                let mut amp = [0.0; 4];
                for k in 0..K {
                    amp[k] = values[k][p] * scale;
                }
                let (wz, zn) = st.row(2);
                let z0 = st.z_run();
                for (ky, iy) in st.axis(1) {
                    let row = &mut acc[iy * g.n[2]..(iy + 1) * g.n[2]];
                    // The operation order of `spread`, so the results are bitwise equal.
                    let ay: [f64; 4] = std::array::from_fn(|k| amp[k] * st.w[1][ky]);
                    let add = |node: &mut [f64; 4], wzv: f64| {
                        for k in 0..4 {
                            node[k] += ay[k] * wzv;
                        }
                    };
                    if let Some(z0) = z0 {
                        // Rows 3 to 25 nodes wide with a fixed width (unrolled, no bounds checks).
                        macro_rules! fixed {
                            ($($w:literal)*) => {
                                match wz.len() {
                                    $($w => {
                                        let wz: &[f64; $w] = wz.try_into().expect("row width");
                                        let nodes: &mut [[f64; 4]; $w] = (&mut row[z0..z0 + $w]).try_into().expect("row width");
                                        for q in 0..$w {
                                            add(&mut nodes[q], wz[q]);
                                        }
                                    })*
                                    _ => {
                                        for (node, &wzv) in row[z0..z0 + wz.len()].iter_mut().zip(wz) {
                                            add(node, wzv);
                                        }
                                    }
                                }
                            };
                        }
                        fixed!(3 5 7 9 11 13 15 17 19 21 23 25);
                    } else {
                        for (&wzv, &iz) in wz.iter().zip(zn) {
                            add(&mut row[iz as usize], wzv);
                        }
                    }
                }
            }
        }
    }

    /// The spread of K ≤ 4 values as a source of grid rows
    /// ([`PlaneRows::rows`]) for a pass that visits the grid x plane by x
    /// plane on the threads of the current pool (the forward transforms of
    /// stage 1's body force): each thread spreads a plane once
    /// ([`BlobSpreader::spread_plane`]) into its own plane of sums and hands
    /// out its rows, so the field is never stored — the same values, bitwise,
    /// as [`BlobSpreader::spread_many`] writes.
    pub fn plane_rows<'a, const K: usize>(&'a mut self, values: [&'a [f64]; K]) -> PlaneRows<'a, K> {
        self.check_values(&values);
        let threads = self.thread_planes();
        let planes = SendPtr(self.row_planes.as_mut_ptr());
        PlaneRows { spreader: &*self, values, planes, threads }
    }

    /// Interpolate a grid field to the prepared particles with the
    /// normalised blob weights.
    pub fn interpolate<T: GridValue>(&self, field: &[T], out: &mut [T]) {
        let g = self.grid;
        assert_eq!(field.len(), g.len(), "field size");
        assert_eq!(out.len(), self.base.len(), "one output per prepared particle");
        if self.order.len() < out.len() {
            out.iter_mut().for_each(|v| *v = T::zero());
        }
        let ptr = SendPtr(out.as_mut_ptr());
        (0..self.order.len()).into_par_iter().for_each(|j| {
            let mut acc = T::zero();
            let st = self.stencil(j);
            for (kx, ix) in st.axis(0) {
                for (ky, iy) in st.axis(1) {
                    let wxy = st.w[0][kx] * st.w[1][ky];
                    let row = &field[g.index(ix, iy, 0)..][..g.n[2]];
                    for (kz, iz) in st.axis(2) {
                        acc += row[iz] * (wxy * st.w[2][kz]);
                    }
                }
            }
            // SAFETY: each particle has at most one slot.
            unsafe { *ptr.get().add(self.order[j] as usize) = acc * self.inv_norm[j] };
        });
    }

    /// Interpolate K scalar fields at once: the same result, bitwise, as K
    /// calls of [`BlobSpreader::interpolate`].
    ///
    /// The grid is swept x-plane by x-plane, like spreading: at each plane
    /// every particle whose support reaches it adds that plane's terms to
    /// its running sums (in parallel over bands of `Y_BAND` (16) y base
    /// nodes, each band through all the bins reaching the plane, reading
    /// the rows its stencils reach from a buffer it gathers first, the K
    /// values of a node side by side: a node's K terms are then two or
    /// three 4-wide vector operations instead of K scalar ones, and the
    /// band's rows stay in cache). A particle meets its
    /// planes in increasing x-weight index and sums each plane's terms in
    /// (y, z) order, so its sums are added in the stencil order of
    /// `interpolate`. One plane of the K fields is the working set, where
    /// visiting each particle's whole support in turn would stream every
    /// node from memory once per particle reaching it.
    pub fn interpolate_many<const K: usize>(&mut self, fields: [&[f64]; K], out: [&mut [f64]; K]) {
        let g = self.grid;
        let n = self.base.len();
        for k in 0..K {
            assert_eq!(fields[k].len(), g.len(), "field size");
            assert_eq!(out[k].len(), n, "one output per prepared particle");
        }
        assert!(K <= LANES, "at most {LANES} fields at once");
        self.sums.resize(self.order.len(), [0.0; LANES]);
        self.sums.par_iter_mut().with_min_len(4096).for_each(|a| *a = [0.0; LANES]);
        let sums = SendPtr(self.sums.as_mut_ptr());
        let this = &*self;
        let (nx, hx) = (g.n[0] as i64, this.half[0]);
        let plane = g.n[1] * g.n[2];
        // The y base nodes in bands of Y_BAND (bins are sorted by y base).
        let (y_min, y_max) = this.base.iter().fold((i64::MAX, i64::MIN), |(lo, hi), b| (lo.min(b[1]), hi.max(b[1])));
        let y_bands = if y_min > y_max { 0 } else { ((y_max - y_min) as usize) / Y_BAND + 1 };
        // Each band's gathered rows: its base nodes' Y_BAND rows and the
        // stencils' half-width each side (all rows at most, periodic y).
        let (ny, nz, hy) = (g.n[1], g.n[2], this.half[1]);
        let band_rows = BandRows { start: 0, rows: if g.periodic[1] { (Y_BAND + 2 * hy as usize).min(ny) } else { Y_BAND + 2 * hy as usize }, ny: ny as i64, periodic: g.periodic[1] };
        let mut bufs = std::mem::take(&mut self.band_bufs);
        bufs.resize_with(y_bands, Vec::new);
        for b in &mut bufs {
            b.resize(band_rows.rows * nz * K, 0.0);
        }
        let this = &*self;
        // Sweep positions s; the plane of s is s wrapped (periodic x) or s.
        // A particle of base node b reaches s with x-weight index s − b + hx.
        let (sweep, bases) = if g.periodic[0] { (-hx..nx + hx, 0..nx) } else { (0..nx, -hx..nx + hx) };
        // Bands of y base nodes in parallel, each sweeping every plane in
        // turn (its particles meet their planes in increasing x-weight
        // index): at each plane a band first gathers the plane's rows its
        // stencils reach into its own buffer, the K values of a node side by
        // side (so a node's K terms are a few vector operations, and the
        // rows stay in cache while the band's bins are visited). One
        // parallel pass: no hand-off per plane, and a band never waits for
        // the others.
        bufs.par_iter_mut().enumerate().for_each(|(band, buf)| {
            let (y_lo, y_hi) = (y_min + (band * Y_BAND) as i64, y_min + ((band + 1) * Y_BAND) as i64);
            let y_of = |p: &u32| this.base[*p as usize][1];
            let rows = band_rows.at(y_lo - hy);
            for s in sweep.clone() {
                let ix = s.rem_euclid(nx) as usize;
                // The bins reaching plane s and the band's slots in each.
                let mut ranges = [(0usize, 0usize, 0usize); MAX_WIDTH];
                let (mut nb, mut any) = (0, false);
                for kx in 0..=2 * hx {
                    let b = s - kx + hx;
                    if bases.contains(&b) {
                        let r = this.bin(b).expect("bins cover the swept bases");
                        let bin = &this.order[r.clone()];
                        ranges[nb] = (kx as usize, r.start + bin.partition_point(|p| y_of(p) < y_lo), r.start + bin.partition_point(|p| y_of(p) < y_hi));
                        any |= ranges[nb].1 < ranges[nb].2;
                        nb += 1;
                    }
                }
                if !any {
                    continue;
                }
                let planes: [&[f64]; K] = std::array::from_fn(|k| &fields[k][ix * plane..(ix + 1) * plane]);
                rows.gather(&planes, nz, buf);
                for &(kx, lo, hi) in &ranges[..nb] {
                    for j in lo..hi {
                        let st = this.stencil(j);
                        // SAFETY: each slot is in one bin and one band, and each band is one task.
                        let acc = unsafe { &mut *sums.get().add(j) };
                        let mut a: [f64; K] = std::array::from_fn(|k| acc[k]);
                        plane_terms(&mut a, buf, &rows, st.w[0][kx], &st, nz);
                        acc[..K].copy_from_slice(&a);
                    }
                }
            }
        });
        self.band_bufs = bufs;
        let this = &*self;
        for (k, o) in out.into_iter().enumerate() {
            if this.order.len() < n {
                o.iter_mut().for_each(|v| *v = 0.0);
            }
            let ptr = SendPtr(o.as_mut_ptr());
            (0..this.order.len()).into_par_iter().for_each(|j| {
                // SAFETY: each particle has at most one slot.
                unsafe { *ptr.get().add(this.order[j] as usize) = this.sums[j][k] * this.inv_norm[j] };
            });
        }
    }
}

/// The grid rows a y band of [`BlobSpreader::interpolate_many`] gathers:
/// buffer row `r` holds grid row `start + r` (wrapped on a periodic y
/// axis; rows off a bounded axis are left out, no stencil reads them).
#[derive(Clone, Copy)]
struct BandRows {
    start: i64,
    rows: usize,
    ny: i64,
    periodic: bool,
}

impl BandRows {
    fn at(self, start: i64) -> Self {
        Self { start, ..self }
    }

    /// The buffer row of grid row `iy` (one of the band's rows).
    #[inline(always)]
    fn row(&self, iy: u32) -> usize {
        let mut r = iy as i64 - self.start;
        // start lies in [−ny, ny] and iy in [0, ny): one wrap at most.
        if self.periodic {
            if r < 0 {
                r += self.ny;
            } else if r >= self.ny {
                r -= self.ny;
            }
        }
        r as usize
    }

    /// The band's rows of the K planes into `buf`, node by node with the
    /// K values side by side.
    fn gather<const K: usize>(&self, planes: &[&[f64]; K], nz: usize, buf: &mut [f64]) {
        for r in 0..self.rows {
            let mut iy = self.start + r as i64;
            if self.periodic {
                iy = iy.rem_euclid(self.ny);
            } else if !(0..self.ny).contains(&iy) {
                continue;
            }
            let src = iy as usize * nz;
            let dst = &mut buf[r * nz * K..(r + 1) * nz * K];
            for (z, node) in dst.chunks_exact_mut(K).enumerate() {
                for k in 0..K {
                    node[k] = planes[k][src + z];
                }
            }
        }
    }
}

/// One x plane's terms of a particle's interpolation sums: for each y row
/// of its stencil and each node of the row in z order, `a[k] += f_k(node)
/// · (w_x w_y · w_z)` for the K fields side by side, read from the band's
/// gathered rows `buf` (node-major, K values per node). Rows that do not
/// wrap and are not clipped, 3 to 25 nodes wide, run a kernel of fixed
/// width, so the compiler unrolls the row and drops the bounds checks;
/// every sum receives the same additions in the same order either way.
#[inline(always)]
fn plane_terms<const K: usize>(a: &mut [f64; K], buf: &[f64], rows: &BandRows, wx: f64, st: &Stencil, nz: usize) {
    let (wz, zn) = st.row(2);
    let z_run = st.z_run();
    if let Some(z0) = z_run {
        macro_rules! fixed {
            ($($w:literal)*) => {
                match wz.len() {
                    $($w => return plane_terms_fixed::<K, $w>(a, buf, rows, wx, st, nz, z0, wz.try_into().expect("row width")),)*
                    _ => {}
                }
            };
        }
        fixed!(3 5 7 9 11 13 15 17 19 21 23 25);
    }
    let (wy, yn) = st.row(1);
    for (&wyv, &iy) in wy.iter().zip(yn) {
        let wxy = wx * wyv;
        let r0 = rows.row(iy) * nz;
        for (&wzv, &iz) in wz.iter().zip(zn) {
            let w = wxy * wzv;
            let iz = iz as usize;
            let node: &[f64; K] = buf[(r0 + iz) * K..(r0 + iz + 1) * K].try_into().expect("K values per node");
            for k in 0..K {
                a[k] += node[k] * w;
            }
        }
    }
}

/// [`plane_terms`] for a z row of `W` consecutive nodes from `z0`.
#[inline(always)]
#[allow(clippy::too_many_arguments)]
fn plane_terms_fixed<const K: usize, const W: usize>(a: &mut [f64; K], buf: &[f64], rows: &BandRows, wx: f64, st: &Stencil, nz: usize, z0: usize, wz: &[f64; W]) {
    let (wy, yn) = st.row(1);
    for (&wyv, &iy) in wy.iter().zip(yn) {
        let wxy = wx * wyv;
        let r0 = (rows.row(iy) * nz + z0) * K;
        let row = &buf[r0..r0 + W * K];
        for q in 0..W {
            let w = wxy * wz[q];
            let node: &[f64; K] = row[q * K..(q + 1) * K].try_into().expect("K values per node");
            for k in 0..K {
                a[k] += node[k] * w;
            }
        }
    }
}

/// The (y, z) base node as one integer ordered as the pair (y first),
/// each offset into 32 bits. A base node more than 2³⁰ nodes off the grid
/// (a particle far outside a bounded axis, whose support is empty and
/// adds nothing) is clamped there.
#[inline]
fn yz_key(y: i64, z: i64) -> u64 {
    const OFF: i64 = 1 << 30;
    let f = |v: i64| (v.clamp(-OFF, OFF - 1) + OFF) as u64;
    (f(y) << 32) | f(z)
}

/// The bin of x base node `b`: wrapped on a periodic x axis; on a bounded
/// one, offset by the support half-width `hx` (None beyond it: the
/// support misses the grid).
#[inline]
fn x_bin(g: &UniformGrid, hx: i64, b: i64) -> Option<usize> {
    let nx = g.n[0] as i64;
    if g.periodic[0] {
        Some(b.rem_euclid(nx) as usize)
    } else if (-hx..nx + hx).contains(&b) {
        Some((b + hx) as usize)
    } else {
        None
    }
}

/// y base nodes per band of [`BlobSpreader::interpolate_many`]'s sweep
/// (at 128³, R = Δx, 46,656 particles: 16 and 32 about 10 % faster than 8,
/// 16 keeps more bands for two threads on small grids).
const Y_BAND: usize = 16;

/// Fields interpolated at once, at most.
const LANES: usize = 10;

/// Widest stencil along an axis (2·half + 1).
pub const MAX_WIDTH: usize = 64;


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

    /// Each field interpolated on its own at the `n` prepared particles:
    /// what `interpolate_many` must give bitwise.
    fn each_interpolated(sp: &BlobSpreader, fields: &[Vec<f64>], n: usize) -> Vec<Vec<f64>> {
        fields
            .iter()
            .map(|f| {
                let mut out = vec![0.0; n];
                sp.interpolate(f, &mut out);
                out
            })
            .collect()
    }

    #[test]
    fn interpolating_many_fields_at_once_matches_one_at_a_time() {
        for grid in [UniformGrid::periodic_cube(12, 1.0), UniformGrid { n: [10, 9, 12], origin: [0.0, -0.5, 0.0], spacing: [0.1; 3], periodic: [true, false, true] }] {
            let mut rng = Rng::new(5);
            let pos: Vec<Vec3> = (0..50).map(|_| Vec3::new(rng.uniform(), rng.uniform() * 0.8 - 0.45, rng.uniform() * 0.8)).collect();
            let mut sp = BlobSpreader::new(grid, grid.spacing[0], 3.0);
            sp.prepare(&pos);
            let f: Vec<Vec<f64>> = (0..3).map(|_| (0..grid.len()).map(|_| rng.uniform()).collect()).collect();
            let one = each_interpolated(&sp, &f, pos.len());
            let (mut a, mut b, mut c) = (vec![0.0; pos.len()], vec![0.0; pos.len()], vec![0.0; pos.len()]);
            sp.interpolate_many([&f[0], &f[1], &f[2]], [&mut a, &mut b, &mut c]);
            assert_eq!([a, b, c].to_vec(), one, "bitwise the same");
        }
    }

    /// The production shape: ten fields (u, ω, c, Du/Dt) at once, a grid
    /// wide enough for several y bands per plane, and particles on both
    /// sides of the periodic seams (z rows that wrap take the general
    /// path, the others the fixed-width kernel).
    #[test]
    fn interpolating_ten_fields_over_many_y_bands_matches_one_at_a_time() {
        // Periodic, and walled in y with nodes on the walls (stage 2's
        // layout): the bands' gathered rows wrap in the one and are
        // clipped at the walls in the other.
        let walled = UniformGrid { n: [12, 40, 14], origin: [0.0, -0.5, 0.0], spacing: [1.0 / 12.0, 1.0 / 39.0, 1.0 / 14.0], periodic: [true, false, true] };
        for grid in [UniformGrid::periodic_cube(40, 1.0), walled] {
            let mut rng = Rng::new(11);
            let lo = grid.origin[1];
            let pos: Vec<Vec3> = (0..600).map(|_| Vec3::new(rng.uniform(), lo + rng.uniform() * 1.1 - 0.05, rng.uniform() * 1.1 - 0.05)).collect();
            let pos: Vec<Vec3> = if grid.periodic[1] { pos } else { pos.into_iter().map(|x| Vec3::new(x.x, x.y.clamp(lo, lo + 1.0), x.z)).collect() };
            let mut sp = BlobSpreader::new(grid, grid.spacing[0], 3.0);
            sp.prepare(&pos);
            let f: Vec<Vec<f64>> = (0..10).map(|_| (0..grid.len()).map(|_| rng.uniform()).collect()).collect();
            let one = each_interpolated(&sp, &f, pos.len());
            let mut many = vec![vec![0.0; pos.len()]; 10];
            {
                let [a, b, c, d, e, g, h, i, j, k] = &mut many[..] else { unreachable!() };
                sp.interpolate_many(std::array::from_fn(|q| f[q].as_slice()), [a, b, c, d, e, g, h, i, j, k]);
            }
            assert_eq!(many, one, "bitwise the same");
        }
    }

    #[test]
    fn spreading_many_values_at_once_matches_one_at_a_time() {
        // Walled in y; periodic, with stencils that wrap across the y
        // seam; a periodic grid hardly wider than a stencil; on 1 and 3
        // threads (the x planes dealt to the threads in turn).
        let walled = UniformGrid { n: [10, 9, 12], origin: [0.0, -0.5, 0.0], spacing: [0.1; 3], periodic: [true, false, true] };
        for grid in [walled, UniformGrid::periodic_cube(40, 1.2), UniformGrid::periodic_cube(12, 1.2)] {
            let mut rng = Rng::new(6);
            let pos: Vec<Vec3> = (0..300).map(|_| Vec3::new(rng.uniform(), rng.uniform() * 0.8 - 0.45, rng.uniform() * 1.2)).collect();
            let pos: Vec<Vec3> = if grid.periodic[1] { pos.into_iter().map(|x| Vec3::new(x.x, x.y * 1.5 + 0.6, x.z)).collect() } else { pos };
            let mut sp = BlobSpreader::new(grid, grid.spacing[0], 3.0);
            sp.prepare(&pos);
            let v: Vec<Vec<f64>> = (0..2).map(|_| pos.iter().map(|_| rng.uniform() - 0.5).collect()).collect();
            let mut one = vec![vec![0.0; grid.len()]; 2];
            for k in 0..2 {
                sp.spread(&v[k], &mut one[k]);
            }
            for threads in [1, 3] {
                let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build().unwrap();
                let (mut a, mut b) = (vec![1.0; grid.len()], vec![1.0; grid.len()]);
                pool.install(|| sp.spread_many([&v[0], &v[1]], [&mut a, &mut b]));
                assert_eq!([a, b].to_vec(), one, "bitwise the same on {threads} threads, grid {:?}", grid.n);
            }
        }
    }

    /// The spread handed out as rows equals the spread fields bitwise, when
    /// the planes' rows are asked for in chunks from the pool's threads (a
    /// plane per task, as the forward transforms do), in any order, and from
    /// a thread outside the pool.
    #[test]
    fn spread_rows_equal_the_spread_fields() {
        let grid = UniformGrid { n: [10, 9, 12], origin: [0.0, -0.5, 0.0], spacing: [0.1; 3], periodic: [true, false, true] };
        let mut rng = Rng::new(8);
        let pos: Vec<Vec3> = (0..300).map(|_| Vec3::new(rng.uniform(), rng.uniform() * 0.8 - 0.45, rng.uniform() * 1.2)).collect();
        let v: Vec<Vec<f64>> = (0..3).map(|_| pos.iter().map(|_| rng.uniform() - 0.5).collect()).collect();
        let mut sp = BlobSpreader::new(grid, grid.spacing[0], 3.0);
        sp.prepare(&pos);
        let mut fields = vec![vec![0.0; grid.len()]; 3];
        {
            let [a, b, c] = &mut fields[..] else { unreachable!() };
            sp.spread_many([&v[0], &v[1], &v[2]], [a, b, c]);
        }
        let (plane, nz) = (grid.n[1] * grid.n[2], grid.n[2]);
        for threads in [1, 3] {
            let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build().unwrap();
            let got: Vec<Vec<Vec<f64>>> = pool.install(|| {
                let rows = sp.plane_rows([&v[0], &v[1], &v[2]]);
                // Planes in reverse order, rows in chunks of 4 (the last one short).
                (0..grid.n[0]).into_par_iter().rev().map(|ix| {
                    let mut out = vec![vec![0.0; plane]; 3];
                    for iy0 in (0..grid.n[1]).step_by(4) {
                        let r = iy0 * nz..(iy0 + 4).min(grid.n[1]) * nz;
                        let [a, b, c] = &mut out[..] else { unreachable!() };
                        rows.rows(ix, iy0, [&mut a[r.clone()], &mut b[r.clone()], &mut c[r]]);
                    }
                    out
                }).collect::<Vec<_>>().into_iter().rev().collect()
            });
            for (ix, planes) in got.iter().enumerate() {
                for k in 0..3 {
                    assert_eq!(planes[k], fields[k][ix * plane..(ix + 1) * plane], "value {k}, plane {ix}, {threads} threads");
                }
            }
        }
        // From outside any pool the calling thread spreads a plane of its own.
        let rows = sp.plane_rows([&v[0], &v[1], &v[2]]);
        let mut out = vec![vec![0.0; plane]; 3];
        let [a, b, c] = &mut out[..] else { unreachable!() };
        std::thread::scope(|s| {
            s.spawn(|| rows.rows(4, 0, [a, b, c]));
        });
        for k in 0..3 {
            assert_eq!(out[k], fields[k][4 * plane..5 * plane]);
        }
    }

    /// The recurrence's weights are the Gaussian's exponentials to round-off,
    /// for the stages' radii (Δx, 3 Δx, 6 Δx) and a narrow one that takes
    /// the exponentials directly. The bound: rounding the exponent `x` of
    /// `e^(−x)` costs about `x` units in the last place in either way of
    /// computing a weight (the direct one included), and each of the `|d|`
    /// steps of the recurrence a few more.
    #[test]
    fn recurrence_weights_match_the_exponentials() {
        let spacing: f64 = 0.049;
        for (radius, cutoff) in [(spacing, 3.0f64), (3.0 * spacing, 3.0), (6.0 * spacing, 3.0), (0.2 * spacing, 3.0)] {
            let half = ((cutoff * radius / spacing).ceil() as i64).max(1);
            let r = WeightRatios::new(spacing, radius, half);
            assert_eq!(r.on, radius >= 0.25 * spacing);
            let width = 2 * half as usize + 1;
            for delta in [-0.5 * spacing, -0.31 * spacing, 0.0, 0.07 * spacing, 0.4999 * spacing] {
                let dist = |d: i64| delta + d as f64 * spacing;
                let mut f = vec![0.0; width];
                r.weights(delta, radius * radius, &mut f, dist);
                for (k, v) in f.iter().enumerate() {
                    let (steps, d) = ((k as i64 - half).abs() as f64, dist(k as i64 - half));
                    let x = d * d / (radius * radius);
                    let exact = (-x).exp();
                    let bound = (4.0 + 8.0 * steps + 4.0 * x) * f64::EPSILON * exact;
                    assert!((v - exact).abs() <= bound, "R = {radius}, δ = {delta}, node {k}: {v} vs {exact}");
                }
            }
        }
    }

    #[test]
    fn the_blob_check_names_each_limit() {
        let g = UniformGrid { n: [16, 8, 16], origin: [0.0; 3], spacing: [1.0; 3], periodic: [true, false, true] };
        assert!(BlobSpreader::check(&g, 1.0, 3.0).is_ok());
        assert!(BlobSpreader::check(&g, -1.0, 3.0).unwrap_err().contains("positive"));
        assert!(BlobSpreader::check(&g, f64::NAN, 3.0).unwrap_err().contains("positive"));
        // 2·⌈3·2.5⌉ + 1 = 17 nodes: wider than the periodic x axis of 16 (the bounded y axis of 8 clips).
        let e = BlobSpreader::check(&g, 2.5, 3.0).unwrap_err();
        assert!(e.contains("17 nodes") && e.contains("axis 0") && e.contains("periodic"), "{e}");
        // 2·⌈3·2.3⌉ + 1 = 15 nodes fit.
        assert!(BlobSpreader::check(&g, 2.3, 3.0).is_ok());
        let wide = UniformGrid { n: [256, 8, 256], ..g };
        let e = BlobSpreader::check(&wide, 11.0, 3.0).unwrap_err();
        assert!(e.contains("67 nodes") && e.contains(&format!("{MAX_WIDTH}")), "{e}");
    }

}
