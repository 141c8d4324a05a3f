//! 3-D real-to-complex FFTs of an N³ periodic field (docs/methods.md §2).
//!
//! Physical fields use the layout `(ix, iy, iz)` with z fastest; spectra
//! the layout `(kz, ky, kx)` with kx fastest and `kz = 0..N/2` (the
//! Hermitian half, `N/2 + 1` planes). Between the x pass and the y–z
//! passes the data sit in the x-slab layout `(x, kz, k_y or y)`, one
//! contiguous slab per x, so that every pass reads contiguous rows:
//!
//! - forward, per x slab (in parallel): r2c of every z line, written
//!   straight into the slab's `(kz, iy)` rows of a work array, then the y
//!   transforms in place; per kz plane (in parallel): the plane is gathered
//!   from the slabs' rows (eight rows at a time) and the x transforms run
//!   on it;
//! - inverse, the same backwards: per kz plane, the x transforms of tiles
//!   of `TILE` (64) lines, the non-zero ones stored transposed into the
//!   x-slab layout (runs of up to TILE values); per x slab, the y
//!   transforms into per-task scratch (the x-passed array is only read,
//!   so it is never written back) and c2r of every z line straight into
//!   the physical array.
//!
//! The solver uses the passes separately: [`Fft3::inverse_x_with`] forms
//! each x line of several spectra just before its transform (no separate
//! pass to build the shifted û); [`Fft3::inverse_forward_slabs`] runs,
//! slab by slab while the slab is in cache, the forming of the rows to be
//! y-transformed (ω̂ from the x-passed û), the inverse y–z passes, the
//! caller's product (u × ω) and the forward z–y passes, so no grid field
//! is stored; [`Fft3::forward_planes`] hands each finished kz plane to the
//! caller (projection and RK update while the plane is in cache). Lines a
//! dealiased solver never uses are not transformed: zero lines of the
//! inverse, unwanted lines of the forward.
//!
//! Plans are made once; every buffer (work array, per-task scratch) is
//! allocated at construction, so a transform allocates nothing. The forward
//! transform is unnormalised; the inverse is the exact inverse times N³
//! (the solver folds the 1/N³ into its own passes). Results do not
//! depend on the thread count: each line is transformed by the same plan
//! whatever thread runs it.
use rayon::prelude::*;
use realfft::{ComplexToReal, RealFftPlanner, RealToComplex};
use rustfft::num_complex::Complex;
use rustfft::{Fft, FftPlanner};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;

pub type C64 = Complex<f64>;

/// Lines per run in the slab (re)ordering: runs of G complex values
/// (G·16 bytes, two cache lines) instead of single values.
const G: usize = 8;

/// Most fields one [`Fft3::inverse_x_with`] call takes.
const MAX_LINES: usize = 8;

/// x lines per tile of the inverse x pass, stored transposed in runs of
/// TILE values (at 128³ on this machine 64 was fastest of 8–128).
const TILE: usize = 64;

/// Per-task scratch.
struct Scratch {
    /// G real lines per field and G complex lines (z transforms G lines at
    /// a time, so that the slab is written and read in runs of G).
    line_r: Vec<f64>,
    line_c: Vec<C64>,
    fft: Vec<C64>,
    /// Up to [`MAX_LINES`] fields' G physical z lines (fused slab pass).
    zlines: Vec<f64>,
    /// Up to [`MAX_LINES`] y-transformed slabs `(kz, iy)` (inverse y–z).
    yslab: Vec<C64>,
    /// Up to [`MAX_LINES`] x-passed rows of a slab (fused slab pass).
    rows: Vec<C64>,
    /// One forward slab `(kz, iy)` per field, finished here and then
    /// copied row by row into the work arrays.
    fslab: Vec<C64>,
    /// One `(ky, kx)` plane per field (forward x pass).
    plane: Vec<C64>,
    /// Up to [`MAX_LINES`] fields' tiles of TILE x lines (inverse x pass).
    xtile: Vec<C64>,
}

/// A pointer shared by parallel tasks that touch disjoint ranges.
#[derive(Clone, Copy)]
struct Shared(*mut C64);
// SAFETY: only used to hand disjoint ranges (or read-only views while no
// task writes) to the tasks of one parallel loop.
unsafe impl Send for Shared {}
unsafe impl Sync for Shared {}
impl Shared {
    /// SAFETY: ranges in use at the same time must not overlap unless all
    /// of them are only read.
    #[allow(clippy::mut_from_ref)]
    unsafe fn slice<'a>(self, off: usize, len: usize) -> &'a mut [C64] {
        std::slice::from_raw_parts_mut(self.0.add(off), len)
    }
}

#[inline]
fn is_zero(line: &[C64]) -> bool {
    line.iter().all(|v| v.re == 0.0 && v.im == 0.0)
}

pub struct Fft3 {
    pub n: usize,
    /// N/2 + 1.
    pub nzc: usize,
    r2c: Arc<dyn RealToComplex<f64>>,
    c2r: Arc<dyn ComplexToReal<f64>>,
    fwd: Arc<dyn Fft<f64>>,
    inv: Arc<dyn Fft<f64>>,
    /// Fields one [`Fft3::forward_with`] call may transform together.
    fields: usize,
    /// Work arrays `(ix, kz, iy)` of the forward transform, one per field;
    /// the first is also the x-passed array of [`Fft3::inverse`].
    work: Vec<Vec<C64>>,
    /// Whether a kz plane needs its y transforms (forward).
    need_plane: Vec<bool>,
    /// Whether x line `(kz, ky)` was non-zero in the last inverse x pass
    /// (written by its tasks), a copy, and per kz plane whether any was.
    nonzero: Vec<AtomicBool>,
    nz_line: Vec<bool>,
    nz_plane: Vec<bool>,
    /// x slabs per task (phase A).
    block: usize,
    /// kz planes per task (phase B).
    planes: usize,
    pool: Vec<Scratch>,
}

impl Fft3 {
    /// Transforms of one field at a time.
    pub fn new(n: usize) -> Self {
        Self::with_fields(n, 1)
    }

    /// Transforms that can also run `fields` fields together
    /// ([`Fft3::forward_with`]); the buffers are sized for them here.
    pub fn with_fields(n: usize, fields: usize) -> Self {
        assert!(n >= 4 && n % 2 == 0, "FFT size must be even and ≥ 4, found {n}");
        let fields = fields.max(1);
        let mut rp = RealFftPlanner::<f64>::new();
        let mut cp = FftPlanner::<f64>::new();
        let nzc = n / 2 + 1;
        let r2c = rp.plan_fft_forward(n);
        let c2r = rp.plan_fft_inverse(n);
        let fwd = cp.plan_fft_forward(n);
        let inv = cp.plan_fft_inverse(n);
        let block = (n / 16).max(1);
        let planes = (n / 32).max(1);
        let tasks = n.div_ceil(block).max(nzc.div_ceil(planes));
        let fft_len = [r2c.get_scratch_len(), c2r.get_scratch_len(), fwd.get_inplace_scratch_len(), inv.get_inplace_scratch_len()].into_iter().max().unwrap();
        let pool = (0..tasks)
            .map(|_| Scratch {
                line_r: vec![0.0; fields * G * n],
                line_c: vec![C64::default(); G * nzc],
                fft: vec![C64::default(); fft_len],
                zlines: vec![0.0; MAX_LINES * G * n],
                yslab: vec![C64::default(); MAX_LINES * nzc * n],
                rows: vec![C64::default(); MAX_LINES * n],
                fslab: vec![C64::default(); fields * nzc * n],
                plane: vec![C64::default(); fields * n * n],
                xtile: vec![C64::default(); MAX_LINES * TILE.min(n) * n],
            })
            .collect();
        let work = (0..fields).map(|_| dem::mem::field_vec(n * nzc * n, C64::default())).collect();
        Self { n, nzc, r2c, c2r, fwd, inv, fields, work, need_plane: vec![true; nzc], nonzero: (0..nzc * n).map(|_| AtomicBool::new(false)).collect(), nz_line: vec![false; nzc * n], nz_plane: vec![false; nzc], block, planes, pool }
    }

    /// Number of real values of a physical field (N³).
    pub fn physical_len(&self) -> usize {
        self.n * self.n * self.n
    }

    /// Number of complex values of a spectrum (N² (N/2 + 1)).
    pub fn spectral_len(&self) -> usize {
        self.nzc * self.n * self.n
    }

    /// Physical → spectral (unnormalised). `phys` is left unchanged.
    pub fn forward(&mut self, phys: &[f64], spec: &mut [C64]) {
        let n = self.n;
        assert_eq!(phys.len(), self.physical_len());
        assert_eq!(spec.len(), self.spectral_len());
        let out = Shared(spec.as_mut_ptr());
        self.forward_with::<1>(
            None,
            |ix, iy0, [line]| {
                let o = (ix * n + iy0) * n;
                line.copy_from_slice(&phys[o..o + line.len()]);
            },
            // SAFETY: each call writes only its own kz plane.
            |kz, [plane]| unsafe { out.slice(kz * n * n, n * n) }.copy_from_slice(plane),
        );
    }

    /// Forward transforms of K fields together, fused with the passes
    /// before and after them ([`Fft3::forward_slabs`], then
    /// [`Fft3::forward_planes`]):
    ///
    /// - `src(ix, iy0, lines)` writes, for each field, the z lines
    ///   `iy0 .. iy0 + g` of x slab `ix` (`g·N` values, `g` = `lines[k].len() / N`);
    /// - `finish(kz, planes)` receives each field's finished kz plane in
    ///   the `(ky, kx)` layout (unnormalised), once per plane, in parallel
    ///   over planes;
    /// - `need[kz·N + ky]` (if given) says which x lines `(kz, ky)` are
    ///   wanted: the others are neither transformed nor gathered and hand
    ///   `finish` zeros, and kz planes without any wanted line skip their
    ///   y transforms (a dealiased solver needs about two thirds of them).
    pub fn forward_with<const K: usize>(
        &mut self,
        need: Option<&[bool]>,
        src: impl Fn(usize, usize, [&mut [f64]; K]) + Sync,
        finish: impl Fn(usize, [&[C64]; K]) + Sync,
    ) {
        self.forward_slabs::<K>(need, src);
        self.forward_planes::<K>(need, finish);
    }

    /// Which kz planes hold a wanted x line.
    fn set_need(&mut self, need: Option<&[bool]>) {
        let n = self.n;
        if let Some(nd) = need {
            assert_eq!(nd.len(), self.nzc * n, "need: one flag per (kz, ky) line");
        }
        for kz in 0..self.nzc {
            self.need_plane[kz] = (0..n).any(|ky| need.map_or(true, |nd| nd[kz * n + ky]));
        }
    }

    /// The first half of [`Fft3::forward_with`], per x slab in parallel:
    /// r2c of the z lines `src` writes, into the slab's `(kz, iy)` rows of
    /// the work arrays, then the y transforms of the wanted kz planes.
    /// Finish with [`Fft3::forward_planes`] (same `need`).
    pub fn forward_slabs<const K: usize>(&mut self, need: Option<&[bool]>, src: impl Fn(usize, usize, [&mut [f64]; K]) + Sync) {
        let (n, nzc, b) = (self.n, self.nzc, self.block);
        assert!(K <= self.fields, "Fft3 was built for {} fields, {K} asked", self.fields);
        self.set_need(need);
        let g = run_len(n);
        let sl = nzc * n;
        let works: [Shared; K] = std::array::from_fn(|k| Shared(self.work[k].as_mut_ptr()));
        let (r2c, fwd, need_plane) = (&*self.r2c, &*self.fwd, &self.need_plane[..]);
        self.pool[..n.div_ceil(b)].par_iter_mut().enumerate().for_each(|(c, s)| {
            let Scratch { line_r, line_c, fft, fslab, .. } = s;
            for ix in c * b..((c + 1) * b).min(n) {
                for iy0 in (0..n).step_by(g) {
                    {
                        let mut parts = line_r[..K * g * n].chunks_mut(g * n);
                        src(ix, iy0, std::array::from_fn(|_| parts.next().unwrap()));
                    }
                    for (k, slab) in fslab.chunks_mut(sl).take(K).enumerate() {
                        r2c_into_slab(r2c, &mut line_r[k * g * n..(k + 1) * g * n], line_c, fft, slab, iy0);
                    }
                }
                for (w, slab) in works.iter().zip(fslab.chunks_mut(sl)) {
                    y_forward(fwd, slab, n, need_plane, fft);
                    // SAFETY: this task alone writes slab ix of each work array.
                    store_rows(slab, unsafe { w.slice(ix * sl, sl) }, n, need_plane);
                }
            }
        });
    }

    /// The second half of [`Fft3::forward_with`], per kz plane in
    /// parallel: the plane is gathered from the work arrays' slabs (wanted
    /// lines only), x-transformed and handed to `finish`.
    pub fn forward_planes<const K: usize>(&mut self, need: Option<&[bool]>, finish: impl Fn(usize, [&[C64]; K]) + Sync) {
        let (n, nzc, pb) = (self.n, self.nzc, self.planes);
        assert!(K <= self.fields, "Fft3 was built for {} fields, {K} asked", self.fields);
        if let Some(nd) = need {
            assert_eq!(nd.len(), nzc * n, "need: one flag per (kz, ky) line");
        }
        let wanted = |kz: usize, ky: usize| need.map_or(true, |nd| nd[kz * n + ky]);
        let works: [&[C64]; K] = std::array::from_fn(|k| &self.work[k][..]);
        let fwd = &*self.fwd;
        self.pool[..nzc.div_ceil(pb)].par_iter_mut().enumerate().for_each(|(c, s)| {
            let Scratch { plane, fft, .. } = s;
            for kz in c * pb..((c + 1) * pb).min(nzc) {
                forward_plane(kz, &works, wanted, plane, fwd, fft);
                let mut parts = plane[..K * n * n].chunks(n * n);
                finish(kz, std::array::from_fn(|_| parts.next().unwrap()));
            }
        });
    }

    /// The inverse y–z passes after [`Fft3::inverse_x_with`] and the
    /// forward z–y passes of KO fields built from them, slab by slab while
    /// the slab is in cache, with no physical arrays. Per x slab and kz
    /// row, `form(kz, rows_in, rows)` builds the KI rows to be
    /// y-transformed (ky fastest) from the KX x-passed rows (`xpassed`, the
    /// zero lines read as zeros), so fields that differ only by factors of
    /// ky and kz need no x pass of their own; then per group of z lines the
    /// c2r of the KI fields, `combine(ix, iy0, inputs, outputs)` (their
    /// lines `iy0 .. iy0 + g` on the grid, times N³, into the KO fields'
    /// lines) and their r2c, and the forward y transforms. Finish with
    /// [`Fft3::forward_planes`] (same `need`). With `form` the identity,
    /// bitwise the same as [`Fft3::inverse_yz`] of each input and then
    /// [`Fft3::forward_slabs`] with `combine` as its `src`; with KO = 0,
    /// `combine` only receives the grid lines (to store them, say).
    pub fn inverse_forward_slabs<const KX: usize, const KI: usize, const KO: usize>(
        &mut self,
        xpassed: [&[C64]; KX],
        need: Option<&[bool]>,
        form: impl Fn(usize, [&[C64]; KX], [&mut [C64]; KI]) + Sync,
        combine: impl Fn(usize, usize, [&[f64]; KI], [&mut [f64]; KO]) + Sync,
    ) {
        let (n, nzc, b) = (self.n, self.nzc, self.block);
        assert!(KO <= self.fields, "Fft3 was built for {} fields, {KO} asked", self.fields);
        assert!(KI <= MAX_LINES && KX <= MAX_LINES, "at most {MAX_LINES} fields in, {KX} → {KI} asked");
        for x in &xpassed {
            assert_eq!(x.len(), self.spectral_len());
        }
        self.set_need(need);
        let g = run_len(n);
        let sl = nzc * n;
        let ins = xpassed;
        let works: [Shared; KO] = std::array::from_fn(|k| Shared(self.work[k].as_mut_ptr()));
        let (r2c, c2r, fwd, inv, need_plane) = (&*self.r2c, &*self.c2r, &*self.fwd, &*self.inv, &self.need_plane[..]);
        let (nz_line, nz_plane) = (&self.nz_line[..], &self.nz_plane[..]);
        self.pool[..n.div_ceil(b)].par_iter_mut().enumerate().for_each(|(c, s)| {
            let Scratch { line_r, line_c, fft, zlines, yslab, rows, fslab, .. } = s;
            for ix in c * b..((c + 1) * b).min(n) {
                let ys = &mut yslab[..KI * sl];
                let slabs_in: [&[C64]; KX] = std::array::from_fn(|k| &ins[k][ix * sl..(ix + 1) * sl]);
                y_inverse(inv, slabs_in, ys, rows, nz_line, nz_plane, &form, fft);
                for iy0 in (0..n).step_by(g) {
                    for (k, x) in ys.chunks(sl).enumerate() {
                        c2r_from_slab(c2r, x, iy0, line_c, &mut zlines[k * g * n..(k + 1) * g * n], fft);
                    }
                    {
                        let mut inp = zlines[..KI * g * n].chunks(g * n);
                        let mut out = line_r[..KO * g * n].chunks_mut(g * n);
                        combine(ix, iy0, std::array::from_fn(|_| inp.next().unwrap()), std::array::from_fn(|_| out.next().unwrap()));
                    }
                    for (k, slab) in fslab.chunks_mut(sl).take(KO).enumerate() {
                        r2c_into_slab(r2c, &mut line_r[k * g * n..(k + 1) * g * n], line_c, fft, slab, iy0);
                    }
                }
                for (w, slab) in works.iter().zip(fslab.chunks_mut(sl)) {
                    y_forward(fwd, slab, n, need_plane, fft);
                    // SAFETY: this task alone writes slab ix of each work array.
                    store_rows(slab, unsafe { w.slice(ix * sl, sl) }, n, need_plane);
                }
            }
        });
    }

    /// Spectral → physical, times N³ (the inverse of [`Fft3::forward`]
    /// times N³). `spec` is left unchanged. The imaginary parts of the
    /// kz = 0 and kz = N/2 planes' real lines are ignored.
    pub fn inverse(&mut self, spec: &[C64], phys: &mut [f64]) {
        assert_eq!(spec.len(), self.spectral_len());
        let n = self.n;
        let mut work = std::mem::take(&mut self.work[0]);
        self.inverse_x_with::<1>([&mut work], |kz, ky, [line]| {
            let o = (kz * n + ky) * n;
            line.copy_from_slice(&spec[o..o + n]);
            !is_zero(line)
        });
        self.inverse_yz(&work, phys);
        self.work[0] = work;
    }

    /// The first pass of the inverse of K spectra, fused with the pass that
    /// fills them: per x line `(kz, ky)`, in parallel over kz planes,
    /// `fill(kz, ky, lines)` writes each field's whole line (kx fastest)
    /// into scratch and returns true, or returns false if all of them are
    /// zero (it need not write them then: zero lines are neither
    /// transformed nor stored, and the y–z passes read them as zeros). The
    /// transformed lines of `TILE` (64) consecutive ky are stored transposed
    /// into `outs`, in the x-slab layout `(x, kz, ky)` that
    /// [`Fft3::inverse_yz`] and [`Fft3::inverse_forward_slabs`] read (runs
    /// of up to TILE values, no gather in the y–z passes); which lines were
    /// zero is kept for them until the next call.
    pub fn inverse_x_with<const K: usize>(&mut self, outs: [&mut [C64]; K], fill: impl Fn(usize, usize, &mut [&mut [C64]; K]) -> bool + Sync) {
        let (nzc, pb) = (self.nzc, self.planes);
        assert!(K <= MAX_LINES, "at most {MAX_LINES} fields per inverse_x_with, {K} asked");
        for o in &outs {
            assert_eq!(o.len(), self.spectral_len());
        }
        let mut outs = outs;
        let ptr: [Shared; K] = std::array::from_fn(|k| Shared(outs[k].as_mut_ptr()));
        let (inv, nonzero) = (&*self.inv, &self.nonzero[..]);
        self.pool[..nzc.div_ceil(pb)].par_iter_mut().enumerate().for_each(|(c, s)| {
            let Scratch { xtile, fft, .. } = s;
            for kz in c * pb..((c + 1) * pb).min(nzc) {
                // SAFETY: the tasks store disjoint runs of `outs` (their own kz planes); `outs` is borrowed mutably for the call.
                unsafe { x_pass_plane(kz, nzc, inv, xtile, fft, nonzero, &ptr, |ky, lines: &mut [&mut [C64]; K]| fill(kz, ky, lines)) };
            }
        });
        self.snapshot_nonzero();
    }

    /// Copy the x pass's zero-line flags for the y–z passes.
    fn snapshot_nonzero(&mut self) {
        let n = self.n;
        for (f, a) in self.nz_line.iter_mut().zip(&self.nonzero) {
            *f = a.load(Ordering::Relaxed);
        }
        for kz in 0..self.nzc {
            self.nz_plane[kz] = self.nz_line[kz * n..(kz + 1) * n].iter().any(|&v| v);
        }
    }

    /// The rest of the inverse after [`Fft3::inverse_x_with`] (`xpassed` is
    /// one of its outputs; only the lines that pass found non-zero are
    /// read, so call this before the next `inverse_x_with`): y transforms
    /// into scratch and c2r of every z line into `phys` (times N³ overall).
    /// Zero y lines are not transformed.
    pub fn inverse_yz(&mut self, xpassed: &[C64], phys: &mut [f64]) {
        let (n, nzc, b) = (self.n, self.nzc, self.block);
        assert_eq!(phys.len(), self.physical_len());
        assert_eq!(xpassed.len(), self.spectral_len());
        let (c2r, inv) = (&*self.c2r, &*self.inv);
        let (nz_line, nz_plane) = (&self.nz_line[..], &self.nz_plane[..]);
        let g = run_len(n);
        let sl = nzc * n;
        let copy = |_: usize, [r]: [&[C64]; 1], [d]: [&mut [C64]; 1]| d.copy_from_slice(r);
        phys.par_chunks_mut(b * n * n).zip(xpassed.par_chunks(b * sl)).zip(self.pool.par_iter_mut()).for_each(|((ph, xs), s)| {
            let Scratch { yslab, rows, line_c, fft, .. } = s;
            let ys = &mut yslab[..sl];
            for (slab, p) in xs.chunks(sl).zip(ph.chunks_mut(n * n)) {
                y_inverse(inv, [slab], ys, rows, nz_line, nz_plane, &copy, fft);
                for iy0 in (0..n).step_by(g) {
                    c2r_from_slab(c2r, ys, iy0, line_c, &mut p[iy0 * n..(iy0 + g) * n], fft);
                }
            }
        });
    }
}

/// One kz plane of the inverse x pass: per tile of TILE lines, `fill(ky,
/// lines)` and the x transforms in `xtile`, then the non-zero lines stored
/// transposed into the x-slab layout of `outs`.
///
/// SAFETY: no other task may touch the runs `(x, kz, ·)` of `outs` meanwhile.
#[allow(clippy::too_many_arguments)]
unsafe fn x_pass_plane<const K: usize>(
    kz: usize,
    nzc: usize,
    inv: &dyn Fft<f64>,
    xtile: &mut [C64],
    fft: &mut [C64],
    nonzero: &[AtomicBool],
    outs: &[Shared; K],
    fill: impl Fn(usize, &mut [&mut [C64]; K]) -> bool,
) {
    let n = inv.len();
    let tile = TILE.min(n);
    let sl = nzc * n;
    for ky0 in (0..n).step_by(tile) {
        let t = tile.min(n - ky0);
        // xtile: (k, j, x) for ky = ky0 + j.
        for j in 0..t {
            let mut lines: [&mut [C64]; K] = {
                let mut parts = xtile.chunks_mut(tile * n).map(|f| &mut f[j * n..(j + 1) * n]);
                std::array::from_fn(|_| parts.next().unwrap())
            };
            let nz = fill(ky0 + j, &mut lines);
            nonzero[kz * n + ky0 + j].store(nz, Ordering::Relaxed);
            if nz {
                for line in lines.iter_mut() {
                    inv.process_with_scratch(line, fft);
                }
            }
        }
        // Runs [j0, j1) of non-zero lines: the zero lines are not stored.
        let nz = |j: usize| nonzero[kz * n + ky0 + j].load(Ordering::Relaxed);
        let mut runs = [(0, 0); TILE];
        let mut nr = 0;
        let mut j = 0;
        while j < t {
            if nz(j) {
                let j0 = j;
                while j < t && nz(j) {
                    j += 1;
                }
                runs[nr] = (j0, j);
                nr += 1;
            } else {
                j += 1;
            }
        }
        for (k, p) in outs.iter().enumerate() {
            let tk = &xtile[k * tile * n..(k + 1) * tile * n];
            let out = p.slice(0, n * sl);
            // Four x at a time: each cache line of the tile is read once.
            for x0 in (0..n).step_by(4) {
                let w = 4.min(n - x0);
                for &(j0, j1) in &runs[..nr] {
                    for j in j0..j1 {
                        for q in 0..w {
                            out[(x0 + q) * sl + kz * n + ky0 + j] = tk[j * n + x0 + q];
                        }
                    }
                }
            }
        }
    }
}

/// Gather kz plane `(ky, x)` of K work arrays `(x, kz, ky)` into `plane`
/// (eight x at a time) and x-transform the wanted lines; the others are
/// zeros.
fn forward_plane<const K: usize>(kz: usize, works: &[&[C64]; K], wanted: impl Fn(usize, usize) -> bool, plane: &mut [C64], fwd: &dyn Fft<f64>, fft: &mut [C64]) {
    let n = fwd.len();
    let sl = (n / 2 + 1) * n;
    let g = run_len(n);
    for (k, work) in works.iter().enumerate() {
        let pk = &mut plane[k * n * n..(k + 1) * n * n];
        for ix0 in (0..n).step_by(g) {
            for ky in (0..n).filter(|&ky| wanted(kz, ky)) {
                for (t, v) in pk[ky * n + ix0..ky * n + ix0 + g].iter_mut().enumerate() {
                    *v = work[(ix0 + t) * sl + kz * n + ky];
                }
            }
        }
        for (ky, line) in pk.chunks_mut(n).enumerate() {
            if wanted(kz, ky) {
                fwd.process_with_scratch(line, fft);
            } else {
                line.fill(C64::default());
            }
        }
    }
}

/// The y transforms (inverse) of one x slab into `ys` (KI slabs of
/// scratch): per kz row, the KX x-passed rows are read with the lines the
/// x pass found zero (`nz_line`) as zeros, `form(kz, rows_in, rows)`
/// builds the KI rows, and those that are not all zero are transformed;
/// kz rows without a non-zero line are zeros.
#[allow(clippy::too_many_arguments)]
fn y_inverse<const KX: usize, const KI: usize>(
    inv: &dyn Fft<f64>,
    slabs: [&[C64]; KX],
    ys: &mut [C64],
    rows: &mut [C64],
    nz_line: &[bool],
    nz_plane: &[bool],
    form: &impl Fn(usize, [&[C64]; KX], [&mut [C64]; KI]),
    fft: &mut [C64],
) {
    let n = inv.len();
    let sl = ys.len() / KI;
    for kz in 0..sl / n {
        if !nz_plane[kz] {
            ys.chunks_mut(sl).for_each(|y| y[kz * n..(kz + 1) * n].fill(C64::default()));
            continue;
        }
        let keep = &nz_line[kz * n..(kz + 1) * n];
        for (r, slab) in rows.chunks_mut(n).zip(slabs) {
            for ((d, v), &kp) in r.iter_mut().zip(&slab[kz * n..(kz + 1) * n]).zip(keep) {
                *d = if kp { *v } else { C64::default() };
            }
        }
        {
            let mut r = rows.chunks(n);
            let mut out = ys.chunks_mut(sl).map(|y| &mut y[kz * n..(kz + 1) * n]);
            form(kz, std::array::from_fn(|_| r.next().unwrap()), std::array::from_fn(|_| out.next().unwrap()));
        }
        for y in ys.chunks_mut(sl) {
            let r = &mut y[kz * n..(kz + 1) * n];
            if !is_zero(r) {
                inv.process_with_scratch(r, fft);
            }
        }
    }
}

/// The y transforms (forward) of a slab's wanted kz rows, in place.
fn y_forward(fwd: &dyn Fft<f64>, slab: &mut [C64], n: usize, need_plane: &[bool], fft: &mut [C64]) {
    for (kz, line) in slab.chunks_mut(n).enumerate() {
        if need_plane[kz] {
            fwd.process_with_scratch(line, fft);
        }
    }
}

/// c2r of the z lines `iy0 .. iy0 + g` of a y-transformed slab `(kz, iy)`
/// into `out` (`g·N` values); `g = out.len() / N`.
fn c2r_from_slab(c2r: &dyn ComplexToReal<f64>, slab: &[C64], iy0: usize, line_c: &mut [C64], out: &mut [f64], fft: &mut [C64]) {
    let n = c2r.len();
    let (nzc, g) = (n / 2 + 1, out.len() / n);
    for kz in 0..nzc {
        for (t, v) in slab[kz * n + iy0..kz * n + iy0 + g].iter().enumerate() {
            line_c[t * nzc + kz] = *v;
        }
    }
    for t in 0..g {
        let line = &mut line_c[t * nzc..(t + 1) * nzc];
        line[0].im = 0.0;
        line[nzc - 1].im = 0.0;
        c2r.process_with_scratch(line, &mut out[t * n..(t + 1) * n], fft).expect("c2r lengths are planned");
    }
}

/// r2c of `g` z lines (`lines`, `g·N` values) into the slab rows
/// `(kz, iy0 .. iy0 + g)`.
fn r2c_into_slab(r2c: &dyn RealToComplex<f64>, lines: &mut [f64], line_c: &mut [C64], fft: &mut [C64], slab: &mut [C64], iy0: usize) {
    let n = r2c.len();
    let (nzc, g) = (n / 2 + 1, lines.len() / n);
    for q in 0..g {
        r2c.process_with_scratch(&mut lines[q * n..(q + 1) * n], &mut line_c[q * nzc..(q + 1) * nzc], fft).expect("r2c lengths are planned");
    }
    for kz in 0..nzc {
        for (q, v) in slab[kz * n + iy0..kz * n + iy0 + g].iter_mut().enumerate() {
            *v = line_c[q * nzc + kz];
        }
    }
}

/// Copy the wanted kz rows of a finished slab (scratch) into its work
/// array slab: whole contiguous rows, the others are never read.
fn store_rows(slab: &[C64], out: &mut [C64], n: usize, need_plane: &[bool]) {
    for ((src, dst), &need) in slab.chunks(n).zip(out.chunks_mut(n)).zip(need_plane) {
        if need {
            dst.copy_from_slice(src);
        }
    }
}

/// The run length: the largest divisor of n not above G.
fn run_len(n: usize) -> usize {
    (1..=G.min(n)).rev().find(|d| n % d == 0).unwrap_or(1)
}

/// Signed wavenumber of FFT index `i` on an N-point axis.
#[inline]
pub fn wavenumber(i: usize, n: usize) -> f64 {
    if i <= n / 2 {
        i as f64
    } else {
        i as f64 - n as f64
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn field(n: usize, f: impl Fn(f64, f64, f64) -> f64) -> Vec<f64> {
        let h = 2.0 * std::f64::consts::PI / n as f64;
        let mut v = vec![0.0; n * n * n];
        for ix in 0..n {
            for iy in 0..n {
                for iz in 0..n {
                    v[(ix * n + iy) * n + iz] = f(ix as f64 * h, iy as f64 * h, iz as f64 * h);
                }
            }
        }
        v
    }

    /// Two smooth periodic fields with many modes.
    fn two_fields(n: usize) -> (Vec<f64>, Vec<f64>) {
        (field(n, |x, y, z| (x + 0.3).sin() * (2.0 * y).cos() + (3.0 * z - x).sin()), field(n, |x, y, z| (y * z).sin().exp() - (x - 2.0 * y).cos()))
    }

    #[test]
    fn a_single_mode_lands_on_its_wavenumber() {
        let n = 16;
        let mut t = Fft3::new(n);
        // cos(2x + 3y − 5z) = Re e^{i(2x+3y−5z)}: coefficient 1/2 at (2, 3, −5) and (−2, −3, 5).
        let u = field(n, |x, y, z| (2.0 * x + 3.0 * y - 5.0 * z).cos());
        let mut s = vec![C64::default(); t.spectral_len()];
        t.forward(&u, &mut s);
        let n3 = (n * n * n) as f64;
        // Stored half: kz = 5 holds (−2, −3, 5).
        let at = |kx: usize, ky: usize, kz: usize| s[(kz * n + ky) * n + kx] / n3;
        let c = at(n - 2, n - 3, 5);
        assert!((c.re - 0.5).abs() < 1e-14 && c.im.abs() < 1e-14, "{c}");
        let total: f64 = s.iter().map(|v| v.norm_sqr()).sum::<f64>() / (n3 * n3);
        assert!((total - 0.25).abs() < 1e-13, "only that mode: {total}");
    }

    #[test]
    fn inverse_undoes_forward() {
        for n in [8, 12, 32] {
            let mut t = Fft3::new(n);
            let u = field(n, |x, y, z| (x + 0.3).sin() * (2.0 * y).cos() + (3.0 * z - x).sin() + 0.7 * (y * z).sin().exp());
            let mut s = vec![C64::default(); t.spectral_len()];
            t.forward(&u, &mut s);
            let mut back = vec![0.0; u.len()];
            t.inverse(&s, &mut back);
            let n3 = (n * n * n) as f64;
            let err = u.iter().zip(&back).map(|(a, b)| (a - b / n3).abs()).fold(0.0, f64::max);
            assert!(err < 1e-13, "n = {n}: {err}");
        }
    }

    #[test]
    fn fused_forward_of_two_fields_equals_two_forwards_on_the_wanted_lines() {
        let n = 12;
        let mut t = Fft3::with_fields(n, 2);
        let (a, b) = two_fields(n);
        // Built from a and b inside the z pass: a + b and a·b.
        let (sum, prod): (Vec<f64>, Vec<f64>) = a.iter().zip(&b).map(|(p, q)| (p + q, p * q)).unzip();
        let mut want = [vec![C64::default(); t.spectral_len()], vec![C64::default(); t.spectral_len()]];
        t.forward(&sum, &mut want[0]);
        t.forward(&prod, &mut want[1]);
        // Wanted x lines: |ky| + kz ≤ 5, so some kz planes need no y transforms at all.
        let need: Vec<bool> = (0..t.nzc * n).map(|l| wavenumber(l % n, n).abs() + (l / n) as f64 <= 5.0).collect();
        let got: Vec<std::sync::Mutex<Vec<C64>>> = (0..2).map(|_| std::sync::Mutex::new(vec![C64::default(); t.spectral_len()])).collect();
        t.forward_with::<2>(
            Some(&need),
            |ix, iy0, [x, y]| {
                let o = (ix * n + iy0) * n;
                for q in 0..x.len() {
                    x[q] = a[o + q] + b[o + q];
                    y[q] = a[o + q] * b[o + q];
                }
            },
            |kz, planes| {
                for (k, p) in planes.iter().enumerate() {
                    got[k].lock().unwrap()[kz * n * n..(kz + 1) * n * n].copy_from_slice(p);
                }
            },
        );
        for k in 0..2 {
            let g = got[k].lock().unwrap();
            for (l, (gl, wl)) in g.chunks(n).zip(want[k].chunks(n)).enumerate() {
                if need[l] {
                    assert_eq!(gl, wl, "field {k}, line {l}: same arithmetic as the plain forward");
                } else {
                    assert!(is_zero(gl), "field {k}, line {l} not wanted: zeros");
                }
            }
        }
    }

    #[test]
    fn fused_inverse_equals_plain_inverses_and_skips_zero_lines() {
        let n = 8;
        let mut t = Fft3::new(n);
        let u = field(n, |x, y, z| (x + 2.0 * y).sin() * (3.0 * z).cos() + (y - z).cos());
        let mut s = vec![C64::default(); t.spectral_len()];
        t.forward(&u, &mut s);
        // Keep the lines with |ky| ≤ 2: the rest are zero, as a truncated spectrum's.
        for (l, line) in s.chunks_mut(n).enumerate() {
            if wavenumber(l % n, n).abs() > 2.0 {
                line.fill(C64::default());
            }
        }
        let (s1, mut s2) = (s.clone(), vec![C64::default(); s.len()]);
        let mut want = vec![0.0; u.len()];
        t.inverse(&s1, &mut want);
        // Fill the second array from s, and i·ky times it into a third.
        let mut s3 = vec![C64::default(); s.len()];
        t.inverse_x_with::<2>([&mut s2, &mut s3], |kz, ky, [x, y]| {
            let o = (kz * n + ky) * n;
            x.copy_from_slice(&s[o..o + n]);
            for (v, w) in y.iter_mut().zip(&s[o..o + n]) {
                *v = w * C64::new(0.0, wavenumber(ky, n));
            }
            !is_zero(x)
        });
        let (mut got, mut dy) = (vec![0.0; u.len()], vec![0.0; u.len()]);
        t.inverse_yz(&s2, &mut got);
        t.inverse_yz(&s3, &mut dy);
        assert_eq!(got, want, "bitwise the plain inverse");
        let n3 = (n * n * n) as f64;
        let h = 2.0 * std::f64::consts::PI / n as f64;
        let mut err: f64 = 0.0;
        for ix in 0..n {
            for iy in 0..n {
                for iz in 0..n {
                    let (x, y, z) = (ix as f64 * h, iy as f64 * h, iz as f64 * h);
                    let exact = 2.0 * (x + 2.0 * y).cos() * (3.0 * z).cos() - (y - z).sin();
                    err = err.max((dy[(ix * n + iy) * n + iz] / n3 - exact).abs());
                }
            }
        }
        assert!(err < 1e-13, "∂u/∂y from the fused pass: {err}");
    }

    #[test]
    fn slab_by_slab_inverse_then_forward_equals_the_passes_through_grid_fields() {
        let n = 12;
        let mut t = Fft3::with_fields(n, 2);
        let (a, b) = two_fields(n);
        let (mut sa, mut sb) = (vec![C64::default(); t.spectral_len()], vec![C64::default(); t.spectral_len()]);
        t.forward(&a, &mut sa);
        t.forward(&b, &mut sb);
        let need: Vec<bool> = (0..t.nzc * n).map(|l| wavenumber(l % n, n).abs() + (l / n) as f64 <= 5.0).collect();
        let x_pass = |t: &mut Fft3| {
            let (mut xa, mut xb) = (vec![C64::default(); t.spectral_len()], vec![C64::default(); t.spectral_len()]);
            t.inverse_x_with::<2>([&mut xa, &mut xb], |kz, ky, [p, q]| {
                let o = (kz * n + ky) * n;
                p.copy_from_slice(&sa[o..o + n]);
                q.copy_from_slice(&sb[o..o + n]);
                true
            });
            (xa, xb)
        };
        let collect = |t: &mut Fft3| {
            let got: Vec<std::sync::Mutex<Vec<C64>>> = (0..2).map(|_| std::sync::Mutex::new(vec![C64::default(); t.spectral_len()])).collect();
            t.forward_planes::<2>(Some(&need), |kz, planes| {
                for (k, p) in planes.iter().enumerate() {
                    got[k].lock().unwrap()[kz * n * n..(kz + 1) * n * n].copy_from_slice(p);
                }
            });
            got.into_iter().map(|m| m.into_inner().unwrap()).collect::<Vec<_>>()
        };
        // Through grid fields: sum and product of the two inverses.
        let (xa, xb) = x_pass(&mut t);
        let (mut ga, mut gb) = (vec![0.0; a.len()], vec![0.0; a.len()]);
        t.inverse_yz(&xa, &mut ga);
        t.inverse_yz(&xb, &mut gb);
        t.forward_slabs::<2>(Some(&need), |ix, iy0, [p, q]| {
            let o = (ix * n + iy0) * n;
            for i in 0..p.len() {
                p[i] = ga[o + i] + gb[o + i];
                q[i] = ga[o + i] * gb[o + i];
            }
        });
        let want = collect(&mut t);
        // Slab by slab.
        let (xa, xb) = x_pass(&mut t);
        let seen = std::sync::Mutex::new(vec![false; n * n]);
        let copy = |_: usize, [p, q]: [&[C64]; 2], [a, b]: [&mut [C64]; 2]| {
            a.copy_from_slice(p);
            b.copy_from_slice(q);
        };
        t.inverse_forward_slabs::<2, 2, 2>([&xa, &xb], Some(&need), copy, |ix, iy0, [u, v], [p, q]| {
            let o = (ix * n + iy0) * n;
            assert_eq!(u, &ga[o..o + u.len()], "slab {ix}, lines from {iy0}: the grid values");
            for i in 0..p.len() {
                p[i] = u[i] + v[i];
                q[i] = u[i] * v[i];
            }
            let mut s = seen.lock().unwrap();
            for iy in iy0..iy0 + u.len() / n {
                s[ix * n + iy] = true;
            }
        });
        assert!(seen.into_inner().unwrap().iter().all(|&v| v), "every z line combined once");
        let got = collect(&mut t);
        assert_eq!(got, want, "bitwise the passes through grid fields");
        // And the grid fields are the plain inverses.
        let mut back = vec![0.0; a.len()];
        t.inverse(&sa, &mut back);
        assert_eq!(back, ga);
    }

    #[test]
    fn derivative_by_ik_is_exact_for_resolved_modes() {
        let n = 16;
        let mut t = Fft3::new(n);
        let u = field(n, |x, y, z| (x + 2.0 * y).sin() * (3.0 * z).cos());
        let dudy = field(n, |x, y, z| 2.0 * (x + 2.0 * y).cos() * (3.0 * z).cos());
        let mut s = vec![C64::default(); t.spectral_len()];
        t.forward(&u, &mut s);
        for kz in 0..t.nzc {
            for ky in 0..n {
                for kx in 0..n {
                    s[(kz * n + ky) * n + kx] *= C64::new(0.0, wavenumber(ky, n));
                }
            }
        }
        let mut back = vec![0.0; u.len()];
        t.inverse(&s, &mut back);
        let n3 = (n * n * n) as f64;
        let err = dudy.iter().zip(&back).map(|(a, b)| (a - b / n3).abs()).fold(0.0, f64::max);
        assert!(err < 1e-12, "{err}");
    }
}
