//! Field-sized arrays on transparent huge pages.
//!
//! The solvers' transposes and gathers read and write their N³ arrays with
//! strides of kilobytes to hundreds of kilobytes: with 4 kB pages nearly
//! every access of such a pass is a TLB miss. [`field_vec`] asks Linux for
//! 2 MB pages on the array (`madvise(MADV_HUGEPAGE)`, honoured when
//! `/sys/kernel/mm/transparent_hugepage/enabled` is `always` or `madvise`)
//! before its memory is first touched. Where the kernel declines, or on
//! other systems, the array is an ordinary one: only speed depends on it.
//! `AGGLO_HUGEPAGES=0` in the environment switches the advice off (to
//! measure what it buys).

/// A pointer into an array that parallel tasks write at distinct indices
/// or disjoint parts of (the blob passes' outputs, the DEM's busy particles).
pub(crate) struct SendPtr<T>(pub(crate) *mut T);
impl<T> Clone for SendPtr<T> {
    fn clone(&self) -> Self {
        *self
    }
}
impl<T> Copy for SendPtr<T> {}
impl<T> SendPtr<T> {
    /// The pointer (a method, so closures capture the whole `SendPtr`).
    pub(crate) fn get(self) -> *mut T {
        self.0
    }
}
unsafe impl<T> Send for SendPtr<T> {}
unsafe impl<T> Sync for SendPtr<T> {}

/// Huge page size assumed for the advice (x86-64 and most aarch64 kernels).
const HUGE: usize = 2 << 20;

/// `vec![value; len]`, with the memory advised for huge pages first when
/// the array spans at least two of them.
pub fn field_vec<T: Clone>(len: usize, value: T) -> Vec<T> {
    fresh_large_allocations();
    let mut v: Vec<T> = Vec::with_capacity(len);
    advise_huge(v.as_mut_ptr().cast(), len * std::mem::size_of::<T>());
    v.resize(len, value);
    v
}

/// Make glibc serve every allocation of 4 MB or more with a fresh `mmap`
/// (once per process). By default its threshold rises to the size of the
/// last large block freed (up to 32 MB), after which field arrays come from
/// recycled heap memory whose small pages are already mapped, and the
/// advice below has no effect (seen: a second solver in one process got no
/// huge pages at all).
fn fresh_large_allocations() {
    #[cfg(all(target_os = "linux", target_env = "gnu"))]
    {
        static ONCE: std::sync::Once = std::sync::Once::new();
        // SAFETY: mallopt only changes the allocator's policy.
        ONCE.call_once(|| unsafe {
            libc::mallopt(libc::M_MMAP_THRESHOLD, 4 << 20);
        });
    }
}

/// Advise the whole huge pages inside `[p, p + bytes)`; failures are ignored.
#[cfg(target_os = "linux")]
fn advise_huge(p: *mut u8, bytes: usize) {
    if bytes < 2 * HUGE || std::env::var_os("AGGLO_HUGEPAGES").is_some_and(|v| v == "0") {
        return;
    }
    let start = (p as usize).div_ceil(HUGE) * HUGE;
    let end = (p as usize + bytes) / HUGE * HUGE;
    if end > start {
        // SAFETY: [start, end) lies inside the allocation; MADV_HUGEPAGE
        // changes how the kernel backs the pages, not their contents.
        unsafe {
            libc::madvise(start as *mut libc::c_void, end - start, libc::MADV_HUGEPAGE);
        }
    }
}

#[cfg(not(target_os = "linux"))]
fn advise_huge(_: *mut u8, _: usize) {}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn field_vec_is_vec_macro_for_small_and_large_arrays() {
        for len in [0, 1, 1000, 3 * HUGE / 8 + 5] {
            let v = field_vec(len, 1.5f64);
            assert_eq!(v.len(), len);
            assert!(v.iter().all(|&x| x == 1.5));
        }
    }
}
