//! Spreading particle values onto the grid with the blob weights: into
//! whole fields, or plane by plane as rows for a pass over the grid.
use super::{BlobSpreader, GridValue, FIXED_WIDEST};
use crate::mem::SendPtr;
use rayon::prelude::*;

/// One thread's plane of sums: the x plane [`PlaneRows`] holds in it (`usize::MAX`: none).
#[derive(Clone, Debug)]
pub(super) struct RowPlane {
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

impl BlobSpreader {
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

    /// Spread K ≤ 4 scalar values per particle onto K grids: the same
    /// result as K calls of [`BlobSpreader::spread`], bitwise. For rows
    /// of at most [`FIXED_WIDEST`] nodes in one pass over the stencils:
    /// each thread accumulates its x planes in a plane of 4-vectors
    /// ([`BlobSpreader::spread_plane`]), then copies the plane out, every
    /// node receiving its additions in the order of `spread`. Wider rows
    /// are spread value by value with `spread` itself.
    pub fn spread_many<const K: usize>(&mut self, values: [&[f64]; K], out: [&mut [f64]; K]) {
        let g = self.grid;
        self.check_values(&values);
        for o in &out {
            assert_eq!(o.len(), g.len(), "output field size");
        }
        let plane = g.n[1] * g.n[2];
        if 2 * self.half[2] as usize + 1 > FIXED_WIDEST {
            // Rows wider than the fixed-width kernels: one value at a time
            // (a row of W nodes is W/4 vector additions per value, where
            // the plane of 4-vectors takes W, not unrolled).
            for (v, o) in values.into_iter().zip(out) {
                self.spread(v, o);
            }
            return;
        }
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
}
