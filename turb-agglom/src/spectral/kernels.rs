//! Line kernels and shared pointers of the spectral solver's passes: u and
//! ω̂ from the x-passed coefficients, the cross product u × ω, NaN-aware
//! maxima, and raw pointers for the tasks of one parallel pass that each
//! write their own lines.
use super::fft3::{wavenumber, C64};

/// A grid field shared by the tasks of one parallel pass, each writing its
/// own lines.
#[derive(Clone, Copy)]
pub(super) struct PtrF(pub(super) *mut f64);
unsafe impl Send for PtrF {}
unsafe impl Sync for PtrF {}

#[derive(Clone, Copy)]
pub(super) struct Ptr(pub(super) *mut C64);
unsafe impl Send for Ptr {}
unsafe impl Sync for Ptr {}
impl Ptr {
    #[inline]
    pub(super) unsafe fn get(self, i: usize) -> C64 {
        *self.0.add(i)
    }
    #[inline]
    pub(super) unsafe fn set(self, i: usize, v: C64) {
        *self.0.add(i) = v
    }
}
pub(super) fn ptrs<const K: usize>(a: &mut [Vec<C64>; K]) -> [Ptr; K] {
    std::array::from_fn(|c| Ptr(a[c].as_mut_ptr()))
}

/// The larger of two values, NaN if either is NaN (`f64::max` drops NaN,
/// and a blown-up field must not pass the CFL check as a slow one).
#[inline]
pub(super) fn nan_max(a: f64, b: f64) -> f64 {
    if a.is_nan() || b.is_nan() {
        f64::NAN
    } else {
        a.max(b)
    }
}

/// One kz row of û and ω̂ = i k × û (over ky) from the x-passed û and
/// i kx û_z, i kx û_y: the ky and kz factors commute with the x transforms,
/// so ω̂ needs no x transforms of its own.
#[inline]
pub(super) fn form_u_omega(n: usize, kz: usize, [a, b, c, d, e]: [&[C64]; 5], [u0, u1, u2, o0, o1, o2]: [&mut [C64]; 6]) {
    let kz_f = kz as f64;
    let i = C64::new(0.0, 1.0);
    for ky in 0..n {
        let ky_f = wavenumber(ky, n);
        u0[ky] = a[ky];
        u1[ky] = b[ky];
        u2[ky] = c[ky];
        o0[ky] = i * (c[ky] * ky_f - b[ky] * kz_f);
        o1[ky] = i * (a[ky] * kz_f) - d[ky];
        o2[ky] = e[ky] - i * (a[ky] * ky_f);
    }
}

/// `(x, y, z) = u × ω` line by line.
#[allow(clippy::too_many_arguments)]
#[inline]
pub(super) fn cross(a0: &[f64], a1: &[f64], a2: &[f64], b0: &[f64], b1: &[f64], b2: &[f64], x: &mut [f64], y: &mut [f64], z: &mut [f64]) {
    for q in 0..x.len() {
        let (u, v, w) = (a0[q], a1[q], a2[q]);
        let (p, r, t) = (b0[q], b1[q], b2[q]);
        x[q] = v * t - w * r;
        y[q] = w * p - u * t;
        z[q] = u * r - v * p;
    }
}

/// max |v| over a run, NaN if any value is NaN. Four lanes of running
/// maxima (a select, which ignores NaN) and of sums of |v| (which a NaN
/// turns into NaN), so the loop vectorises; the maximum does not depend on
/// the order.
#[inline]
pub(super) fn max_abs(v: &[f64]) -> f64 {
    let (mut m, mut s) = ([0.0f64; 4], [0.0f64; 4]);
    let chunks = v.chunks_exact(4);
    let rest = chunks.remainder();
    for c in chunks {
        for k in 0..4 {
            let a = c[k].abs();
            m[k] = if a > m[k] { a } else { m[k] };
            s[k] += a;
        }
    }
    for w in rest {
        let a = w.abs();
        m[0] = if a > m[0] { a } else { m[0] };
        s[0] += a;
    }
    if s.iter().any(|x| x.is_nan()) {
        return f64::NAN;
    }
    m.iter().fold(0.0, |a, &b| nan_max(a, b))
}
