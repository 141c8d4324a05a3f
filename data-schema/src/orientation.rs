//! A case's random orientation (docs/methods.md §4, "Orientations and
//! unequal pairs"): the agglomerate, in its principal axes, is turned by a
//! uniformly distributed rotation drawn from a seed before the set-up's
//! ±45° turns. Ensembles of K orientations give outcome probabilities
//! instead of one outcome per (Ad, D_a/Rg0).
use serde::{Deserialize, Serialize};

/// The seed of a case's rotation and whether a pair's copies share it.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize, schemars::JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct Orientation {
    /// Seed of the rotation (SplitMix64, `dem::rng::Rng::rotation`): the
    /// same seed gives the same rotation, bitwise, on any machine and
    /// thread count.
    pub seed: u64,
    /// Pairs: the second agglomerate draws its own rotation from the same
    /// seed's stream (true), or turns as the first (false, the default).
    #[serde(default)]
    pub independent: bool,
}
