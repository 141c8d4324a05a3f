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
//! their config in units of Δx (`blob_radius`: stage 1 `R = Δx`, stage 2
//! 6 Δx at 128³, docs/methods.md §3), with `cutoff = 3` (the truncated
//! tail is below e⁻⁹ ≈ 1.2e-4 of the peak). The void fraction it gives at
//! an agglomerate's particles: `docs/blob-radius.md`.
//!
//! Interpolation to particles uses the same weights, normalised:
//! `u(x_n) = Σ_j f_w(g_j − x_n) u_j / Σ_j f_w(g_j − x_n)` (the adjoint of
//! spreading, so a uniform field is reproduced exactly).
//!
//! Spreading runs in parallel over x-planes of the grid; each plane adds
//! the contributions of the particles whose support reaches it in a fixed
//! order (by x offset, then particle index), so the result is bitwise
//! independent of the thread count. Every way of spreading or
//! interpolating several values at once (the planes of 4-vectors for
//! narrow rows, a plane per value for wide ones, two particles' sums at a
//! time) adds the same terms in the same order as the one-value
//! `spread` and `interpolate`, and the tests hold them to it bitwise.
use crate::grid::UniformGrid;
use crate::mem::SendPtr;
use crate::Vec3;
use rayon::prelude::*;
use std::ops::{AddAssign, Mul};

mod interpolate;
mod spread;
mod weights;

pub use spread::PlaneRows;
use spread::RowPlane;
use weights::WeightRatios;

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

/// y base nodes per band of [`BlobSpreader::interpolate_many`]'s sweep, at
/// most (at 128³, R = Δx, 46,656 particles: 16 and 32 about 10 % faster
/// than 8, 16 keeps more bands for two threads on small grids); fewer when
/// the particles span too few bands for four per thread.
const Y_BAND: usize = 16;

/// Fields interpolated at once, at most.
const LANES: usize = 10;

/// The widest z row the fixed-width kernels of spreading and
/// interpolation take (3 to 25 nodes, unrolled); wider rows, as stage 2's
/// default blob at 128³ gives (37), take the kernels for wide rows.
const FIXED_WIDEST: usize = 25;

/// Widest stencil along an axis (2·half + 1).
pub const MAX_WIDTH: usize = 64;

#[cfg(test)]
mod tests;
