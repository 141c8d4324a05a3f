//! Outcome classification and captured particles (docs/methods.md §5).
//!
//! Rules, applied to the last particle snapshot of a run:
//! - an **agglomerate** is a connected group of ≥ 2 touching particles; a
//!   particle touching nothing is *lone* and is not an agglomerate;
//! - pair runs: **merger** = 1 agglomerate, **bounce** = 2 agglomerates
//!   and at most [`SATELLITE_LIMIT`] lone particles (the study: "bouncing
//!   cases if only a single 'satellite' particle is separated from the two
//!   main agglomerates"), **fragmentation** otherwise: ≥ 3 agglomerates (so
//!   a satellite of ≥ 2 touching particles is a fragment), 2 with more lone
//!   particles than the limit, or 0 (everything dispersed). The lone count
//!   is reported with every outcome;
//! - single runs: the fragments are the agglomerates; lone particles are
//!   reported separately.
//!
//! **Captured particles.** Each agglomerate's *home* origin is the origin
//! holding the majority of its particles (none on a tie). A particle of
//! origin `o` is captured by origin `h` when it sits in an agglomerate whose
//! home is `h ≠ o`. After a merger there is one agglomerate and "captured"
//! has no meaning (everything is shared); it is reported as not applicable.
use serde::Serialize;
use std::collections::BTreeMap;

/// Lone particles a bounce may shed (docs/methods.md §5: the study allows one
/// "satellite" particle); more make the collision a fragmentation.
pub const SATELLITE_LIMIT: usize = 1;

/// Outcome of a pair collision.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum Outcome {
    Merger,
    Bounce,
    Fragmentation,
}

impl Outcome {
    pub fn as_str(self) -> &'static str {
        match self {
            Outcome::Merger => "merger",
            Outcome::Bounce => "bounce",
            Outcome::Fragmentation => "fragmentation",
        }
    }
}

/// One agglomerate of the final state.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Group {
    pub size: usize,
    /// Particles of each origin in it (origin → count).
    pub by_origin: BTreeMap<u32, usize>,
    /// The majority origin (None on a tie).
    pub home: Option<u32>,
}

/// Captured particles of one origin.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Captured {
    /// Origin of the captured particles.
    pub origin: u32,
    /// Number of them held by agglomerates of another home origin.
    pub count: usize,
}

/// Classification of one particle state.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Classification {
    /// None for single-agglomerate runs.
    pub outcome: Option<Outcome>,
    /// Agglomerates, largest first.
    pub groups: Vec<Group>,
    /// Lone particles.
    pub lone: usize,
    /// Per origin; None when not applicable (single runs, mergers).
    pub captured: Option<Vec<Captured>>,
}

impl Classification {
    /// Sizes of the agglomerates, largest first.
    pub fn sizes(&self) -> Vec<usize> {
        self.groups.iter().map(|g| g.size).collect()
    }

    /// Particles of `origin` captured by the other agglomerate (None when not applicable).
    pub fn captured_from(&self, origin: u32) -> Option<usize> {
        self.captured.as_ref().and_then(|v| v.iter().find(|x| x.origin == origin)).map(|x| x.count)
    }
}

/// Particle indices of each agglomerate label (labels < 0, lone particles, left out).
pub fn members_by_label(labels: &[i64]) -> BTreeMap<i64, Vec<usize>> {
    let mut members: BTreeMap<i64, Vec<usize>> = BTreeMap::new();
    for (i, &l) in labels.iter().enumerate() {
        if l >= 0 {
            members.entry(l).or_default().push(i);
        }
    }
    members
}

/// Particles of each origin among `members`, and the majority origin (None on a tie).
pub fn composition(origin: &[u32], members: &[usize]) -> (BTreeMap<u32, usize>, Option<u32>) {
    let mut by_origin = BTreeMap::new();
    for &i in members {
        *by_origin.entry(origin[i]).or_insert(0usize) += 1;
    }
    let max = by_origin.values().copied().max().unwrap_or(0);
    let mut top = by_origin.iter().filter(|(_, &c)| c == max).map(|(&o, _)| o);
    let home = match (top.next(), top.next()) {
        (Some(o), None) => Some(o),
        _ => None,
    };
    (by_origin, home)
}

/// Classify a state from each particle's origin and agglomerate label
/// (label < 0: lone; a label held by a single particle also counts as lone).
/// A pair run with two agglomerates is a bounce when at most
/// `satellite_limit` particles are lone ([`SATELLITE_LIMIT`] in the study).
pub fn classify(origin: &[u32], labels: &[i64], pair: bool, satellite_limit: usize) -> Classification {
    assert_eq!(origin.len(), labels.len(), "origin and label arrays differ in length");
    let mut lone = labels.iter().filter(|&&l| l < 0).count();
    let mut groups = Vec::new();
    for m in members_by_label(labels).values() {
        if m.len() < 2 {
            lone += m.len();
            continue;
        }
        let (by_origin, home) = composition(origin, m);
        groups.push(Group { size: m.len(), by_origin, home });
    }
    // Largest first; ties by composition so the order is deterministic.
    groups.sort_by(|a, b| b.size.cmp(&a.size).then_with(|| a.by_origin.cmp(&b.by_origin)));
    let outcome = pair.then(|| match groups.len() {
        1 => Outcome::Merger,
        2 if lone <= satellite_limit => Outcome::Bounce,
        _ => Outcome::Fragmentation,
    });
    let captured = match outcome {
        Some(Outcome::Bounce) | Some(Outcome::Fragmentation) => {
            let mut origins: Vec<u32> = origin.to_vec();
            origins.sort_unstable();
            origins.dedup();
            Some(
                origins
                    .into_iter()
                    .map(|o| {
                        let count = groups.iter().filter(|g| g.home.is_some_and(|h| h != o)).map(|g| g.by_origin.get(&o).copied().unwrap_or(0)).sum();
                        Captured { origin: o, count }
                    })
                    .collect(),
            )
        }
        _ => None,
    };
    Classification { outcome, groups, lone, captured }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Origins 0 and 1, 10 particles each.
    fn origins() -> Vec<u32> {
        (0..20).map(|i| (i >= 10) as u32).collect()
    }

    #[test]
    fn merger_is_one_agglomerate_and_has_no_capture() {
        let c = classify(&origins(), &[0; 20], true, SATELLITE_LIMIT);
        assert_eq!(c.outcome, Some(Outcome::Merger));
        assert_eq!(c.sizes(), vec![20]);
        assert_eq!(c.captured, None);
    }

    #[test]
    fn bounce_with_exchange_counts_captured_particles() {
        // Agglomerate 0: origin-0 particles 0..8 plus origin-1 particles 10, 11;
        // agglomerate 1: origin-1 particles 12..20 plus origin-0 particle 8.
        // Particle 9 is lone.
        let mut l = vec![0i64; 20];
        for (i, v) in l.iter_mut().enumerate() {
            *v = match i {
                0..=7 | 10 | 11 => 0,
                8 | 12..=19 => 1,
                _ => -1,
            };
        }
        let c = classify(&origins(), &l, true, SATELLITE_LIMIT);
        assert_eq!(c.outcome, Some(Outcome::Bounce));
        assert_eq!(c.sizes(), vec![10, 9]);
        assert_eq!(c.lone, 1);
        assert_eq!(c.captured, Some(vec![Captured { origin: 0, count: 1 }, Captured { origin: 1, count: 2 }]));
    }

    /// Two agglomerates of 10 and 10 − k particles, with k lone particles of origin 1.
    fn two_agglomerates_and_lone(k: usize) -> Vec<i64> {
        let mut l: Vec<i64> = origins().iter().map(|&o| o as i64).collect();
        for v in l.iter_mut().rev().take(k) {
            *v = -1;
        }
        l
    }

    #[test]
    fn two_agglomerates_bounce_with_no_or_one_lone_particle_and_fragment_with_two() {
        for (k, expect) in [(0, Outcome::Bounce), (1, Outcome::Bounce), (2, Outcome::Fragmentation), (3, Outcome::Fragmentation)] {
            let c = classify(&origins(), &two_agglomerates_and_lone(k), true, SATELLITE_LIMIT);
            assert_eq!(c.outcome, Some(expect), "{k} lone particles");
            assert_eq!(c.lone, k);
            assert_eq!(c.sizes(), vec![10, 10 - k]);
        }
        // The limit is a parameter: with 2 allowed, two lone particles bounce.
        assert_eq!(classify(&origins(), &two_agglomerates_and_lone(2), true, 2).outcome, Some(Outcome::Bounce));
    }

    #[test]
    fn a_single_particle_label_counts_as_lone() {
        let mut l: Vec<i64> = origins().iter().map(|&o| o as i64).collect();
        l[19] = 7; // a label held by one particle only: lone
        let c = classify(&origins(), &l, true, SATELLITE_LIMIT);
        assert_eq!(c.outcome, Some(Outcome::Bounce));
        assert_eq!(c.lone, 1);
        assert_eq!(c.sizes(), vec![10, 9]);
        assert_eq!(c.captured, Some(vec![Captured { origin: 0, count: 0 }, Captured { origin: 1, count: 0 }]));
        l[18] = -1;
        assert_eq!(classify(&origins(), &l, true, SATELLITE_LIMIT).outcome, Some(Outcome::Fragmentation));
    }

    #[test]
    fn a_two_particle_satellite_makes_fragmentation() {
        let mut l: Vec<i64> = origins().iter().map(|&o| o as i64).collect();
        l[18] = 5;
        l[19] = 5;
        let c = classify(&origins(), &l, true, SATELLITE_LIMIT);
        assert_eq!(c.outcome, Some(Outcome::Fragmentation));
        assert_eq!(c.sizes(), vec![10, 8, 2]);
        // The satellite is made of origin 1 and its home is 1: nothing captured.
        assert_eq!(c.captured.unwrap().iter().map(|c| c.count).sum::<usize>(), 0);
    }

    #[test]
    fn single_runs_report_fragments_without_outcome() {
        let l: Vec<i64> = (0..10).map(|i| if i < 6 { 0 } else if i < 9 { 1 } else { -1 }).collect();
        let c = classify(&[0; 10], &l, false, SATELLITE_LIMIT);
        assert_eq!(c.outcome, None);
        assert_eq!(c.sizes(), vec![6, 3]);
        assert_eq!(c.lone, 1);
        assert_eq!(c.captured, None);
    }

    #[test]
    fn tie_has_no_home_and_captures_nothing() {
        let o = vec![0, 0, 1, 1, 0, 0, 0, 1, 1, 1];
        let l = vec![0, 0, 0, 0, 1, 1, 1, 2, 2, 2];
        let c = classify(&o, &l, true, SATELLITE_LIMIT);
        assert_eq!(c.outcome, Some(Outcome::Fragmentation));
        let tie = c.groups.iter().find(|g| g.size == 4).unwrap();
        assert_eq!(tie.home, None);
        assert_eq!(c.captured.unwrap().iter().map(|c| c.count).sum::<usize>(), 0);
    }
}
