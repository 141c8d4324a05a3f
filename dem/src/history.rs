//! Per-pair contact history (docs/methods.md §1.2, §1.5): the sliding spring ξ_s,
//! the rolling spring ξ_R and the "in contact" flag that implements the JKR
//! necking hysteresis. Keyed by the particle pair (i < j) in
//! [`crate::neighbors::PairList`], which carries it across list rebuilds.
use crate::Vec3;

#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct PairState {
    /// Sliding spring ξ_s (from i's side: force on i is −k_T ξ_s).
    pub xi_s: Vec3,
    /// Rolling spring ξ_R.
    pub xi_r: Vec3,
    /// Whether the pair is in contact (formed at δ ≥ 0, kept while δ > −δ_c).
    pub alive: bool,
    /// Warm start of the JKR contact-radius solve (the branch offset of the
    /// last evaluation; 0 = none). A cache, not physics: it changes results
    /// only at round-off, but checkpoints that promise a bitwise resume
    /// store it.
    pub jkr_cache: f64,
}
