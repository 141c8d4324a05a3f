//! Outcome probabilities over many pair runs of the same collision class:
//! per (agglomerate, Ad, D_a/Rg0), the fractions of merger, bounce and
//! fragmentation with Wilson 95 % score intervals, the mean number of
//! particles exchanged, and the sizes of the pieces (docs/methods.md §5,
//! "Outcome probabilities"). Read from case summaries
//! ([`crate::summary::CaseSummary`]), so a campaign's committed results
//! give it directly; with one run per cell (the study's design) the
//! intervals say how little one run decides.
use crate::summary::CaseSummary;

/// The normal quantile of a two-sided 95 % interval.
pub const Z95: f64 = 1.959963984540054;

/// Wilson's score interval for a binomial proportion: `k` successes in `n`
/// trials at normal quantile `z` (Wilson 1927). Unlike the normal
/// approximation it stays inside [0, 1] and is not empty at k = 0 or
/// k = n. With no trials: [0, 1].
pub fn wilson(k: usize, n: usize, z: f64) -> (f64, f64) {
    if n == 0 {
        return (0.0, 1.0);
    }
    let (k, n) = (k as f64, n as f64);
    let p = k / n;
    let z2 = z * z;
    let denom = 1.0 + z2 / n;
    let centre = (p + z2 / (2.0 * n)) / denom;
    let half = z / denom * (p * (1.0 - p) / n + z2 / (4.0 * n * n)).sqrt();
    ((centre - half).max(0.0), (centre + half).min(1.0))
}

/// The published outcomes, in table order.
pub const OUTCOMES: [&str; 3] = ["merger", "bounce", "fragmentation"];

/// The pair runs of one collision class.
#[derive(Clone, Debug, PartialEq)]
pub struct Cell {
    pub agglomerate: String,
    pub ad: f64,
    pub da_over_rg0: f64,
    /// The runs' case names.
    pub cases: Vec<String>,
    /// Runs ending in merger, bounce, fragmentation (order of [`OUTCOMES`]).
    pub counts: [usize; 3],
    /// The same at the runs' first encounter (the copies' first parting or
    /// joining, docs/methods.md §5), and last the runs whose copies missed
    /// each other on their first pass; over the runs that recorded one.
    pub first_counts: [usize; 4],
    /// Mean particles captured by the other origin's agglomerate, summed
    /// over both origins, over the runs that recorded it (a merger records
    /// none: its copies no longer part).
    pub mean_captured: Option<f64>,
    /// Pieces of the fragmenting runs by size class: lone particles, 2–9,
    /// 10–99, ≥ 100 particles (the two largest pieces of each run included).
    pub fragment_classes: [usize; 4],
}

impl Cell {
    /// Runs in the cell.
    pub fn runs(&self) -> usize {
        self.counts.iter().sum()
    }

    /// Fraction of runs ending in `OUTCOMES[i]`, with its Wilson 95 % interval.
    pub fn fraction(&self, i: usize) -> (f64, (f64, f64)) {
        let n = self.runs();
        let p = if n == 0 { 0.0 } else { self.counts[i] as f64 / n as f64 };
        (p, wilson(self.counts[i], n, Z95))
    }
}

/// Two parameters the same to 6 significant digits (a case's Ad and
/// D_a/Rg0 come from the same table, so copies agree exactly; this only
/// forgives a printed round-off).
fn same(a: f64, b: f64) -> bool {
    (a - b).abs() <= 1e-6 * a.abs().max(b.abs())
}

/// The size class of a piece of `n` particles (see [`Cell::fragment_classes`]).
fn size_class(n: usize) -> usize {
    match n {
        0 | 1 => 0,
        2..=9 => 1,
        10..=99 => 2,
        _ => 3,
    }
}

/// The collision classes of the pair runs among `summaries` that have an
/// outcome, in order of agglomerate, Ad, D_a/Rg0.
pub fn cells(summaries: &[CaseSummary]) -> Vec<Cell> {
    let mut cells: Vec<Cell> = Vec::new();
    let mut captured: Vec<(f64, usize)> = Vec::new();
    for s in summaries {
        let Some(i) = s.outcome.as_deref().and_then(|o| OUTCOMES.iter().position(|x| *x == o)) else { continue };
        let class = class_of(&s.agglomerate);
        let at = match cells.iter().position(|c| c.agglomerate == class && same(c.ad, s.ad) && same(c.da_over_rg0, s.da_over_rg0)) {
            Some(at) => at,
            None => {
                cells.push(Cell { agglomerate: class, ad: s.ad, da_over_rg0: s.da_over_rg0, cases: vec![], counts: [0; 3], first_counts: [0; 4], mean_captured: None, fragment_classes: [0; 4] });
                captured.push((0.0, 0));
                cells.len() - 1
            }
        };
        let c = &mut cells[at];
        c.cases.push(s.case.clone());
        c.counts[i] += 1;
        if let Some(e) = &s.first_encounter {
            match e.outcome.as_deref().map(|o| OUTCOMES.iter().position(|x| *x == o)) {
                Some(Some(j)) => c.first_counts[j] += 1,
                Some(None) => {}
                None => c.first_counts[3] += 1,
            }
        }
        if !s.captured.is_empty() && s.captured.iter().all(Option::is_some) {
            captured[at].0 += s.captured.iter().flatten().sum::<usize>() as f64;
            captured[at].1 += 1;
        }
        if OUTCOMES[i] == "fragmentation" {
            for &n in &s.sizes {
                c.fragment_classes[size_class(n)] += 1;
            }
            c.fragment_classes[0] += s.lone;
        }
    }
    for (c, (sum, n)) in cells.iter_mut().zip(captured) {
        c.mean_captured = (n > 0).then(|| sum / n as f64);
    }
    cells.sort_by(|a, b| a.agglomerate.cmp(&b.agglomerate).then(a.ad.total_cmp(&b.ad)).then(a.da_over_rg0.total_cmp(&b.da_over_rg0)));
    cells
}

/// The study case an ensemble member was expanded from: `B.11-m2-o3` →
/// `B.11` (the pipeline appends `-m<k>` for a case's k-th agglomerate of
/// its class and then `-o<j>` for its j-th orientation); other names are
/// their own.
pub fn base_case(name: &str) -> &str {
    let mut s = name;
    for tag in ["-o", "-m"] {
        if let Some(at) = s.rfind(tag) {
            let k = &s[at + tag.len()..];
            if !k.is_empty() && k.chars().all(|c| c.is_ascii_digit()) {
                s = &s[..at];
            }
        }
    }
    s
}

/// The class and member number of an agglomerate name (the pipeline's
/// `stage2.members` names member k of class G1 `G1-m<k>`): `G1-m3` →
/// (G1, 3), `G1` → (G1, 1).
pub fn member_of(name: &str) -> (&str, u32) {
    if let Some((class, k)) = name.rsplit_once("-m") {
        if k.chars().all(|c| c.is_ascii_digit()) {
            if let Some(k) = k.parse::<u32>().ok().filter(|&k| k >= 2) {
                return (class, k);
            }
        }
    }
    (name, 1)
}

/// The collision class of a summary's agglomerate name: its members'
/// class, per agglomerate of an unequal pair (`G1-m2+G3` → `G1+G3`).
pub fn class_of(agglomerate: &str) -> String {
    agglomerate.split('+').map(|a| member_of(a).0).collect::<Vec<_>>().join("+")
}

/// The study's published outcome letters (M, B, F) of the cases a cell's
/// runs were expanded from, e.g. "B" or "–" when none is published.
pub fn published(cell: &Cell, reference: &crate::compare::Reference) -> String {
    let mut letters: Vec<&str> = cell.cases.iter().filter_map(|c| reference.pair_outcomes.get(base_case(c)).map(|(l, _)| l.as_str())).collect();
    letters.sort();
    letters.dedup();
    if letters.is_empty() {
        "–".into()
    } else {
        letters.join(", ")
    }
}

/// The Markdown table of [`cells`]: one row per collision class; with a
/// `reference`, the study's outcome of the case beside it (the study ran
/// one orientation of one agglomerate per case).
pub fn table(cells: &[Cell], reference: Option<&crate::compare::Reference>) -> String {
    let mut md = String::from("| agglomerate | Ad | D_a/Rg0 | runs | P(merger) [95 %] | P(bounce) [95 %] | P(fragmentation) [95 %] | first encounter M / B / F / missed | mean captured | fragment pieces: lone / 2–9 / 10–99 / ≥ 100 |");
    md += if reference.is_some() { " the study (one run) |\n|---|---|---|---|---|---|---|---|---|---|---|\n" } else { "\n|---|---|---|---|---|---|---|---|---|---|\n" };
    for c in cells {
        let p = |i: usize| {
            let (p, (lo, hi)) = c.fraction(i);
            format!("{p:.2} [{lo:.2}, {hi:.2}]")
        };
        let captured = c.mean_captured.map_or("–".to_string(), |m| format!("{m:.1}"));
        let pieces = if c.counts[2] == 0 { "–".to_string() } else { c.fragment_classes.map(|n| n.to_string()).join(" / ") };
        let [fm, fb, ff, fx] = c.first_counts;
        md += &format!("| {} | {} | {} | {} | {} | {} | {} | {fm} / {fb} / {ff} / {fx} | {captured} | {pieces} |", c.agglomerate, c.ad, c.da_over_rg0, c.runs(), p(0), p(1), p(2));
        if let Some(r) = reference {
            md += &format!(" {} |", published(c, r));
        }
        md += "\n";
    }
    md
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn wilson_intervals_match_the_published_values() {
        // Newcombe (1998), Table I, the Wilson score interval without
        // continuity correction: 0/10 → [0, 0.2775]; 5/10 →
        // [0.2366, 0.7634]; 81/263 → [0.2553, 0.3662]; 15/148 → [0.0624, 0.1605].
        let close = |(lo, hi): (f64, f64), (a, b): (f64, f64)| (lo - a).abs() < 5e-5 && (hi - b).abs() < 5e-5;
        for (k, n, want) in [(0, 10, (0.0, 0.2775)), (5, 10, (0.2366, 0.7634)), (81, 263, (0.2553, 0.3662)), (15, 148, (0.0624, 0.1605))] {
            let got = wilson(k, n, Z95);
            assert!(close(got, want), "{k}/{n}: {got:?}, published {want:?}");
        }
        // Symmetric in k ↔ n − k, inside [0, 1], and [0, 1] without data.
        let (lo, hi) = wilson(8, 8, Z95);
        let (lo0, hi0) = wilson(0, 8, Z95);
        assert!((lo - (1.0 - hi0)).abs() < 1e-15 && hi == 1.0 && lo0 == 0.0, "{lo} {hi} {lo0} {hi0}");
        assert_eq!(wilson(0, 0, Z95), (0.0, 1.0));
    }

    fn summary(case: &str, ad: f64, da: f64, outcome: &str, sizes: &[usize], lone: usize, captured: [usize; 2]) -> CaseSummary {
        serde_json::from_value(serde_json::json!({
            "schema": "agglo-case-summary", "schema_version": 1, "case": case, "kind": "pair", "agglomerate": "G1",
            "ad": ad, "da_over_rg0": da, "gamma": 0.01, "grid": 64, "t_end": 30.0, "outcome": outcome,
            "sizes": sizes, "lone": lone, "captured": captured, "first_encounter": null, "diagnostics": null,
            "revision": "test", "config": {}, "config_digest": "0", "agglomerate_digest": null, "initial_state": null
        }))
        .unwrap()
    }

    #[test]
    fn runs_of_one_class_are_counted_together() {
        let mut runs = [
            summary("B.6-o1", 666.0, 0.78, "merger", &[682], 0, [0, 0]),
            summary("B.6-o2", 666.0, 0.78, "fragmentation", &[331, 317, 8, 2], 3, [4, 6]),
            summary("B.6-o3", 666.0, 0.78, "bounce", &[342, 340], 0, [1, 1]),
            summary("B.6-o4", 666.0, 0.78, "merger", &[682], 0, [0, 0]),
            summary("B.2", 666.0, 0.52, "merger", &[682], 0, [0, 0]),
        ];
        // The first run's copies bounced at their first encounter, then merged.
        runs[0].first_encounter = Some(crate::summary::EncounterSummary { outcome: Some("bounce".into()), sizes: vec![342, 340], time: 17.0, parted: true, first_touch: Some(6.0) });
        // The fourth's missed each other on their first pass.
        runs[3].first_encounter = Some(crate::summary::EncounterSummary { outcome: None, sizes: vec![], time: 16.0, parted: true, first_touch: None });
        let cells = cells(&runs);
        assert_eq!(cells.len(), 2);
        let (b2, b6) = (&cells[0], &cells[1]);
        assert_eq!((b2.da_over_rg0, b2.counts), (0.52, [1, 0, 0]));
        assert_eq!((b6.counts, b6.first_counts), ([2, 1, 1], [0, 1, 0, 1]));
        assert_eq!(b6.cases, ["B.6-o1", "B.6-o2", "B.6-o3", "B.6-o4"]);
        assert_eq!(b6.fraction(0).0, 0.5);
        assert_eq!(b6.fraction(0).1, wilson(2, 4, Z95));
        // (0 + 10 + 2 + 0) / 4 particles exchanged.
        assert_eq!(b6.mean_captured, Some(3.0));
        // The fragmenting run's pieces 331, 317 (≥ 100), 8, 2 (2–9) and its 3 lone particles.
        assert_eq!(b6.fragment_classes, [3, 2, 0, 2]);
        let t = table(&cells, None);
        assert!(t.contains("| G1 | 666 | 0.78 | 4 | 0.50 [0.15, 0.85] | 0.25 [0.05, 0.70] | 0.25 [0.05, 0.70] | 0 / 1 / 0 / 1 | 3.0 | 3 / 2 / 0 / 2 |\n"), "{t}");
        // Beside the study's outcome of the case the runs were expanded from.
        let reference: crate::compare::Reference = serde_json::from_value(serde_json::json!({"pair_outcomes": {"B.6": ["F", [331, 317, 8]], "B.2": ["M", [656]]}})).unwrap();
        let t = table(&cells, Some(&reference));
        assert!(t.contains("| 3.0 | 3 / 2 / 0 / 2 | F |\n") && t.contains("| 1 | 1.00 [0.21, 1.00] |"), "{t}");
    }

    #[test]
    fn members_of_a_class_are_one_class() {
        assert_eq!(member_of("G1-m3"), ("G1", 3));
        assert_eq!(member_of("G1"), ("G1", 1));
        // Not a member's name: no number, or the class's own number.
        assert_eq!(member_of("my-model"), ("my-model", 1));
        assert_eq!(member_of("G1-m1"), ("G1-m1", 1));
        assert_eq!(member_of("G1-m2x"), ("G1-m2x", 1));
        assert_eq!(class_of("G1-m2+G3"), "G1+G3");
        let mut a = summary("B.6-m1", 666.0, 0.78, "merger", &[682], 0, [0, 0]);
        let mut b = summary("B.6-m2", 666.0, 0.78, "bounce", &[342, 340], 0, [1, 1]);
        a.agglomerate = "G1".into();
        b.agglomerate = "G1-m2".into();
        let cells = cells(&[a, b]);
        assert_eq!(cells.len(), 1);
        assert_eq!((cells[0].agglomerate.as_str(), cells[0].counts), ("G1", [1, 1, 0]));
    }

    #[test]
    fn ensemble_members_are_traced_to_their_study_case() {
        assert_eq!(base_case("B.11-o3"), "B.11");
        assert_eq!(base_case("B.11-m2"), "B.11");
        assert_eq!(base_case("B.11-m2-o12"), "B.11");
        assert_eq!(base_case("B.11"), "B.11");
        // Only a numbered tag is one.
        assert_eq!(base_case("my-own"), "my-own");
        assert_eq!(base_case("run-o"), "run-o");
    }
}
