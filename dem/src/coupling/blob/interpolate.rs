//! Interpolating grid fields to the particles with the normalised blob
//! weights: one field at a time, or K fields in one sweep of the grid.
use super::{BlobSpreader, GridValue, Stencil, FIXED_WIDEST, LANES, MAX_WIDTH, Y_BAND};
use crate::mem::SendPtr;
use rayon::prelude::*;

impl BlobSpreader {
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
    /// its running sums (in parallel over bands of at most `Y_BAND` (16) y base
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
        // The y base nodes in bands (bins are sorted by y base).
        let (y_min, y_max) = this.base.iter().fold((i64::MAX, i64::MIN), |(lo, hi), b| (lo.min(b[1]), hi.max(b[1])));
        // Bands of at most Y_BAND base nodes, fewer where the particles
        // span few: at least four bands per thread, so that the threads
        // share the work evenly (a pair of agglomerates may span only two
        // or three bands of 16). The bands only say which task sums which
        // particles, not in what order, so the sums are the same bitwise.
        let y_span = if y_min > y_max { 0 } else { (y_max - y_min) as usize + 1 };
        let y_band = y_span.div_ceil(4 * rayon::current_num_threads()).clamp(1, Y_BAND);
        let y_bands = y_span.div_ceil(y_band);
        // Each band's gathered rows: its base nodes' y_band rows and the
        // stencils' half-width each side (all rows at most, periodic y).
        let (ny, nz, hy) = (g.n[1], g.n[2], this.half[1]);
        let band_rows = BandRows { start: 0, rows: if g.periodic[1] { (y_band + 2 * hy as usize).min(ny) } else { y_band + 2 * hy as usize }, ny: ny as i64, periodic: g.periodic[1] };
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
            let (y_lo, y_hi) = (y_min + (band * y_band) as i64, y_min + ((band + 1) * y_band) as i64);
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
                    let mut j = lo;
                    while j < hi {
                        let st = this.stencil(j);
                        // SAFETY: each slot is in one bin and one band, and each band is one task.
                        let acc = unsafe { &mut *sums.get().add(j) };
                        let mut a: [f64; K] = std::array::from_fn(|k| acc[k]);
                        // Two particles at once where their rows have the
                        // same shape: two independent chains of additions.
                        if j + 1 < hi {
                            let sb = this.stencil(j + 1);
                            if let Some((za, zb)) = pair_runs(&st, &sb) {
                                // SAFETY: as above; slot j + 1 is not slot j.
                                let acc_b = unsafe { &mut *sums.get().add(j + 1) };
                                let mut b: [f64; K] = std::array::from_fn(|k| acc_b[k]);
                                plane_terms_pair(&mut a, &mut b, buf, &rows, [st.w[0][kx], sb.w[0][kx]], [&st, &sb], nz, [za, zb]);
                                acc[..K].copy_from_slice(&a);
                                acc_b[..K].copy_from_slice(&b);
                                j += 2;
                                continue;
                            }
                        }
                        plane_terms(&mut a, buf, &rows, st.w[0][kx], &st, nz);
                        acc[..K].copy_from_slice(&a);
                        j += 1;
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
pub(super) struct BandRows {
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
pub(super) fn plane_terms<const K: usize>(a: &mut [f64; K], buf: &[f64], rows: &BandRows, wx: f64, st: &Stencil, nz: usize) {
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
        // The widths up to FIXED_WIDEST.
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
pub(super) fn plane_terms_fixed<const K: usize, const W: usize>(a: &mut [f64; K], buf: &[f64], rows: &BandRows, wx: f64, st: &Stencil, nz: usize, z0: usize, wz: &[f64; W]) {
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

/// The first z nodes of two stencils whose z nodes are each one run of a
/// grid row, of the same width, wider than the fixed-width kernels take
/// (narrower rows run faster one particle at a time, unrolled), and which
/// have as many y rows on the grid (None otherwise): the shape
/// [`plane_terms_pair`] takes.
#[inline(always)]
fn pair_runs(a: &Stencil, b: &Stencil) -> Option<(usize, usize)> {
    let w = a.row(2).0.len();
    if w <= FIXED_WIDEST || w != b.row(2).0.len() || a.row(1).0.len() != b.row(1).0.len() {
        return None;
    }
    Some((a.z_run()?, b.z_run()?))
}

/// [`plane_terms`] for two particles at once (stencils `st`, x weights
/// `wx`, first z nodes `z0`, of the shape [`pair_runs`] checks): each
/// particle's sums receive the same additions in the same order as from
/// `plane_terms`, and the two chains of additions, being independent,
/// overlap in the processor.
#[inline(always)]
#[allow(clippy::too_many_arguments)]
fn plane_terms_pair<const K: usize>(a: &mut [f64; K], b: &mut [f64; K], buf: &[f64], rows: &BandRows, wx: [f64; 2], st: [&Stencil; 2], nz: usize, z0: [usize; 2]) {
    let ((wya, yna), (wyb, ynb)) = (st[0].row(1), st[1].row(1));
    let (wza, wzb) = (st[0].row(2).0, st[1].row(2).0);
    let w = wza.len();
    let (mut sa, mut sb) = (*a, *b);
    for r in 0..wya.len() {
        let (wxya, wxyb) = (wx[0] * wya[r], wx[1] * wyb[r]);
        let ra = (rows.row(yna[r]) * nz + z0[0]) * K;
        let rb = (rows.row(ynb[r]) * nz + z0[1]) * K;
        let (row_a, row_b) = (&buf[ra..ra + w * K], &buf[rb..rb + w * K]);
        for (((na, nb), &za), &zb) in row_a.chunks_exact(K).zip(row_b.chunks_exact(K)).zip(wza).zip(wzb) {
            let (wa, wb) = (wxya * za, wxyb * zb);
            let (na, nb): (&[f64; K], &[f64; K]) = (na.try_into().expect("K values per node"), nb.try_into().expect("K values per node"));
            for k in 0..K {
                sa[k] += na[k] * wa;
            }
            for k in 0..K {
                sb[k] += nb[k] * wb;
            }
        }
    }
    *a = sa;
    *b = sb;
}
