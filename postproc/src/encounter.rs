//! The first encounter of a pair run: the outcome of the collision the
//! study describes, before the copies can meet each other's periodic image.
//!
//! docs/methods.md §5 classifies the state at `t_end` ([`crate::outcome`]); that
//! stays the run's outcome. But the shear box is periodic in x (docs/methods.md
//! §4): two copies that part drift apart at about `2 S D_a` and, after
//! about `L / (2 S D_a)`, meet the other's periodic image — at
//! `D_a/Rg0 ≈ 1` that is 20 time units, inside the run (docs/validation.md,
//! session 17: the E/4 runs' B.9 and B.11 "mergers" are such second
//! encounters). This module reports, beside the `t_end` outcome, the state
//! at the end of the first encounter:
//!
//! - the separation `Δx = x̄₁ − x̄₀` of the two origins' centroids (each
//!   origin's particles, whichever agglomerate they are in) is followed from
//!   snapshot to snapshot without jumps (each step folded to the nearest
//!   image of the previous one), starting from its minimum image at the
//!   first snapshot;
//! - the first encounter **ends** at the first snapshot where the copies
//!   have passed each other (`Δx` has the opposite sign of its start) and
//!   are half the box apart (`|Δx| ≥ L/2`): from there on each copy is
//!   nearer the other's next image than the one it met. Its outcome is the
//!   docs/methods.md §5 classification of that snapshot;
//! - copies that never get half a box apart (a merger, or a doublet still
//!   together) have their `t_end` state as the first encounter's;
//! - copies that had not touched by then (no cross-origin contact in
//!   `/timeseries/pair` up to that time) **missed** each other on the first
//!   pass: no outcome.
use crate::diag::{centroid, nearest_image, unwrap, SHEAR_BOX};
use crate::outcome::{classify, Classification, Outcome, SATELLITE_LIMIT};
use data_schema::{PairRow, ParticleSnapshot};
use serde::Serialize;

/// The first encounter of a pair run.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct FirstEncounter {
    /// Time of the state classified.
    pub time: f64,
    /// True: `time` is where the copies were half the box apart after
    /// passing each other (later contacts are with a periodic image);
    /// false: they never were, and `time` is the last snapshot.
    pub parted: bool,
    /// First time the two origins touched (None: not by `time`).
    pub first_touch: Option<f64>,
    /// The docs/methods.md §5 classification of the state at `time` (None when the
    /// copies missed each other: they had not touched by then).
    pub classification: Option<Classification>,
}

impl FirstEncounter {
    /// The outcome (None when the copies missed each other).
    pub fn outcome(&self) -> Option<Outcome> {
        self.classification.as_ref().and_then(|c| c.outcome)
    }

    /// In words, for the tables: `bounce at t = 18.0`, `merger at t_end`,
    /// `missed (no contact by t = 14.0)`.
    pub fn text(&self) -> String {
        match (self.outcome(), self.parted) {
            (None, _) => format!("missed (no contact by t = {:.1})", self.time),
            (Some(o), true) => format!("{} at t = {:.1}", o.as_str(), self.time),
            (Some(o), false) => format!("{} at t_end", o.as_str()),
        }
    }
}

/// x of the centroid of the particles of `origin` (unwrapped across the
/// periodic sides; None when the origin has no particle).
fn origin_x(s: &ParticleSnapshot, origin: u32) -> Option<f64> {
    let pos: Vec<[f64; 3]> = s.position.iter().zip(&s.origin).filter(|(_, &o)| o == origin).map(|(p, _)| *p).collect();
    (!pos.is_empty()).then(|| centroid(&unwrap(&pos))[0])
}

/// The first encounter from a pair run's snapshots (time order) and its
/// `/timeseries/pair` rows; None without snapshots or without both origins.
pub fn first_encounter(snapshots: &[ParticleSnapshot], pair: &[PairRow]) -> Option<FirstEncounter> {
    let mut dx: Option<f64> = None;
    let mut start = 0.0;
    let mut end: Option<&ParticleSnapshot> = None;
    for s in snapshots {
        let raw = origin_x(s, 1)? - origin_x(s, 0)?;
        let d = match dx {
            None => {
                start = nearest_image(raw, 0.0);
                start
            }
            Some(prev) => nearest_image(raw, prev),
        };
        dx = Some(d);
        if d * start < 0.0 && d.abs() >= SHEAR_BOX / 2.0 {
            end = Some(s);
            break;
        }
    }
    let parted = end.is_some();
    let s = end.or(snapshots.last())?;
    let first_touch = pair.iter().find(|r| r.cross_pairs > 0.0 && r.time <= s.time + 1e-9).map(|r| r.time);
    let classification = first_touch.map(|_| classify(&s.origin, &s.agglomerate, true, SATELLITE_LIMIT));
    Some(FirstEncounter { time: s.time, parted, first_touch, classification })
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A snapshot of two 3-particle copies with centroids at x0 and x1 (y, z
    /// fixed), wrapped into the box (−2, 2); `labels` per particle.
    fn snap(t: f64, x0: f64, x1: f64, labels: [i64; 6]) -> ParticleSnapshot {
        let wrap = |x: f64| x - SHEAR_BOX * ((x + 2.0) / SHEAR_BOX).floor();
        let mut position = Vec::new();
        for (c, y) in [(x0, 0.2), (x1, -0.2)] {
            for k in [-0.125, 0.0, 0.125] {
                position.push([wrap(c + k), y, 0.0]);
            }
        }
        ParticleSnapshot { time: t, position, origin: vec![0, 0, 0, 1, 1, 1], agglomerate: labels.to_vec(), ..Default::default() }
    }

    fn pair_rows(touch: &[(f64, f64)]) -> Vec<PairRow> {
        touch.iter().map(|&(time, cross_pairs)| PairRow { time, cross_pairs, compressive_force: 0.0 }).collect()
    }

    const APART: [i64; 6] = [0, 0, 0, 1, 1, 1];
    const ONE: [i64; 6] = [0, 0, 0, 0, 0, 0];

    /// Copies moving at ±v from ∓x0: passing at t = x0/v, half the box apart
    /// at t = (x0 + 1)/v, meeting the image at t = (x0 + 2)/v.
    fn drifting(v: f64, x0: f64, t_end: usize, labels: impl Fn(f64) -> [i64; 6]) -> Vec<ParticleSnapshot> {
        (0..=t_end).map(|k| k as f64).map(|t| snap(t, -x0 + v * t, x0 - v * t, labels(t))).collect()
    }

    #[test]
    fn a_bounce_that_meets_the_image_later_is_a_bounce_at_half_the_box() {
        // v = 1/8, x0 = 1/2 (binary fractions: exact centroids): pass at
        // t = 4, half the box apart at t = 12, the image met at t = 20 and
        // merged from then on.
        let snaps = drifting(0.125, 0.5, 30, |t| if (4.0..7.0).contains(&t) || t >= 20.0 { ONE } else { APART });
        let pair = pair_rows(&[(0.0, 0.0), (4.0, 12.0), (7.0, 0.0), (20.0, 9.0)]);
        let e = first_encounter(&snaps, &pair).unwrap();
        assert_eq!((e.time, e.parted, e.first_touch), (12.0, true, Some(4.0)));
        assert_eq!(e.outcome(), Some(Outcome::Bounce));
        assert_eq!(e.text(), "bounce at t = 12.0");
        // The docs/methods.md §5 outcome at t_end is the merger with the image.
        let last = snaps.last().unwrap();
        assert_eq!(classify(&last.origin, &last.agglomerate, true, SATELLITE_LIMIT).outcome, Some(Outcome::Merger));
    }

    #[test]
    fn a_merger_stays_together_and_is_classified_at_t_end() {
        // The merged pair moves together (centroids 1/8 apart, drifting as one).
        let snaps: Vec<ParticleSnapshot> = (0..=30).map(|k| k as f64).map(|t| snap(t, -0.5 + 0.0625 * t, -0.375 + 0.0625 * t, if t >= 5.0 { ONE } else { APART })).collect();
        let e = first_encounter(&snaps, &pair_rows(&[(0.0, 0.0), (5.0, 20.0)])).unwrap();
        assert_eq!((e.time, e.parted, e.first_touch), (30.0, false, Some(5.0)));
        assert_eq!(e.outcome(), Some(Outcome::Merger));
        assert_eq!(e.text(), "merger at t_end");
    }

    #[test]
    fn copies_that_never_touched_on_the_first_pass_missed() {
        // They pass at t = 4 without contact and touch the image at t = 20.
        let snaps = drifting(0.125, 0.5, 30, |t| if t >= 20.0 { ONE } else { APART });
        let e = first_encounter(&snaps, &pair_rows(&[(0.0, 0.0), (20.0, 4.0)])).unwrap();
        assert_eq!((e.time, e.parted, e.first_touch, e.outcome()), (12.0, true, None, None));
        assert_eq!(e.text(), "missed (no contact by t = 12.0)");
    }

    #[test]
    fn the_separation_is_followed_across_the_periodic_side() {
        // Start near the side: copy 0 at x = 1.875 and copy 1 at its right,
        // across the side (x = 2.375 → −1.625 wrapped); the minimum image of
        // the start is +0.5, so they pass when copy 1 is left of copy 0 and
        // are half the box apart at Δx = −2: t = (0.5 + 2) / 0.25 = 10,
        // with both copies wrapping across the side on the way.
        let snaps: Vec<ParticleSnapshot> = (0..=20).map(|k| k as f64).map(|t| snap(t, 1.875 + 0.125 * t, 2.375 - 0.125 * t, APART)).collect();
        let e = first_encounter(&snaps, &pair_rows(&[(2.0, 3.0)])).unwrap();
        assert_eq!((e.time, e.parted), (10.0, true));
        assert_eq!(e.outcome(), Some(Outcome::Bounce));
    }

    #[test]
    fn no_snapshot_or_one_origin_gives_none() {
        assert_eq!(first_encounter(&[], &[]), None);
        let mut s = snap(0.0, 0.0, 1.0, APART);
        s.origin = vec![0; 6];
        assert_eq!(first_encounter(&[s], &[]), None);
    }
}
