//! Computed results beside the study's published ones (docs/methods.md §7).
//!
//! The reference is the study's results as data (`configs/study_reference.json`): pair
//! outcomes with their final sizes (G1 and G3 only; the G2 cases are withheld on purpose
//! to judge the model blind), notes, what the single runs do, case A.4's
//! diagnostics and stage 1's targets. [`compare`] puts each run beside its
//! entry: per pair case the computed outcome (the docs/methods.md §5 rule of
//! [`crate::outcome`]), sizes, lone count and captured particles beside the
//! published outcome and sizes, and whether the outcome matches; cases of
//! the reference without a run, and runs without a reference entry, are
//! listed as such, never dropped. Beside the `t_end` outcome, the outcome of
//! the first encounter ([`crate::encounter`]: before the copies can meet
//! each other's periodic image) and whether that one matches.
use crate::encounter::FirstEncounter;
use crate::outcome::{Classification, Outcome};
use crate::runs::{PostError, Run};
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use std::path::Path;

/// The study's results as stored.
#[derive(Clone, Debug, Deserialize, Serialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct Reference {
    #[serde(default)]
    pub about: String,
    /// Where this copy comes from.
    #[serde(default)]
    pub source: String,
    /// Case → (outcome letter M/B/F, published final sizes).
    pub pair_outcomes: BTreeMap<String, (String, Vec<usize>)>,
    #[serde(default)]
    pub pair_notes: BTreeMap<String, String>,
    /// Case → what the study says of the single run.
    #[serde(default)]
    pub single_runs: BTreeMap<String, String>,
    /// Case A.4's published diagnostics (quantity → text).
    #[serde(rename = "A.4", default)]
    pub a4: BTreeMap<String, String>,
    /// Stage 1's published targets, as stored.
    #[serde(default)]
    pub stage1: serde_json::Value,
}

/// A published outcome letter.
pub fn outcome_of_letter(letter: &str) -> Option<Outcome> {
    match letter {
        "M" => Some(Outcome::Merger),
        "B" => Some(Outcome::Bounce),
        "F" => Some(Outcome::Fragmentation),
        _ => None,
    }
}

impl Reference {
    /// Read and check a reference file; errors name the file and the field.
    pub fn read(path: &Path) -> Result<Self, PostError> {
        let text = std::fs::read_to_string(path).map_err(|e| PostError::Input(format!("{}: cannot read the reference ({e})", path.display())))?;
        Self::parse(path, &text)
    }

    /// Parse reference text (`path` names it in errors).
    pub fn parse(path: &Path, text: &str) -> Result<Self, PostError> {
        let r: Reference = serde_json::from_str(text).map_err(|e| PostError::Input(format!("{}: {e}", path.display())))?;
        for (case, (letter, sizes)) in &r.pair_outcomes {
            if outcome_of_letter(letter).is_none() {
                return Err(PostError::Input(format!("{}: pair_outcomes.{case}: expected the outcome M, B or F, found \"{letter}\"", path.display())));
            }
            if sizes.is_empty() {
                return Err(PostError::Input(format!("{}: pair_outcomes.{case}: no sizes", path.display())));
            }
        }
        Ok(r)
    }
}

/// One pair case: computed beside published.
#[derive(Clone, Debug, Serialize, PartialEq)]
pub struct PairComparison {
    pub case: String,
    /// The agglomerate (the stem of the run's agglomerate file, e.g. G1; empty without a run).
    pub agglomerate: String,
    pub ad: Option<f64>,
    pub da_over_rg0: Option<f64>,
    /// None: no run of this case.
    pub computed: Option<Outcome>,
    pub computed_sizes: Vec<usize>,
    pub lone: Option<usize>,
    pub captured_from_0: Option<usize>,
    pub captured_from_1: Option<usize>,
    /// None: the reference has no entry for this case.
    pub published: Option<Outcome>,
    pub published_sizes: Vec<usize>,
    pub note: String,
    /// Whether the outcomes agree (None when either side is missing).
    pub matches: Option<bool>,
    /// When the two computed agglomerates were one ([`crate::runs::merged_intervals`]; empty without a run).
    pub merged: Vec<[f64; 2]>,
    /// The state at the end of the first encounter, before the copies can
    /// meet each other's periodic image ([`crate::encounter`]; None without a run).
    pub first_encounter: Option<FirstEncounter>,
    /// Whether the first encounter's outcome is the published one (None
    /// when either side is missing; false when the copies missed each other).
    pub first_matches: Option<bool>,
}

/// One single case: computed beside what the study says.
#[derive(Clone, Debug, Serialize, PartialEq)]
pub struct SingleComparison {
    pub case: String,
    pub ad: f64,
    pub fragments: usize,
    pub lone: usize,
    pub sizes: Vec<usize>,
    /// None: the reference says nothing of this case.
    pub published: Option<String>,
}

/// Matching outcomes of one agglomerate's pair cases.
#[derive(Clone, Debug, Serialize, PartialEq)]
pub struct MatchCount {
    pub agglomerate: String,
    /// Cases with both a run and a published outcome.
    pub compared: usize,
    /// Of those, matching by the docs/methods.md §5 outcome at `t_end`.
    pub matching: usize,
    /// Of those, matching by the first encounter's outcome ([`crate::encounter`]).
    pub matching_first_encounter: usize,
}

/// One quantity of case A.4: computed beside the study's words.
#[derive(Clone, Debug, Serialize, PartialEq)]
pub struct A4Row {
    pub quantity: String,
    pub computed: String,
    pub published: String,
}

/// The whole comparison.
#[derive(Clone, Debug, Serialize, PartialEq)]
pub struct Comparison {
    pub pairs: Vec<PairComparison>,
    pub singles: Vec<SingleComparison>,
    pub counts: Vec<MatchCount>,
    /// Case A.4 (empty without its run).
    pub a4: Vec<A4Row>,
    /// The run file the A.4 rows come from.
    pub a4_run: Option<String>,
}

/// `(max − min)/(2 · mean)` of a series, as a percentage.
fn oscillation(v: &[f64]) -> f64 {
    let (lo, hi) = v.iter().fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), &x| (a.min(x), b.max(x)));
    100.0 * (hi - lo) / (2.0 * v.iter().sum::<f64>() / v.len() as f64)
}

/// The A.4-style diagnostics of a single run, as numbers: of the largest
/// agglomerate of each particle snapshot from a third of the run on (the
/// window of the rigid-body fit), the mean coordination, the oscillations
/// `(max − min)/(2 · mean)` of Rg and c_agg, the second moments; the
/// rotation frequency of labelled particles over the whole run, and the
/// rigid-body rate.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
pub struct SingleDiagnostics {
    /// Start of the window.
    pub window_from: f64,
    pub coordination_t0: f64,
    pub coordination_mean: f64,
    /// Rg oscillation, % of the mean Rg.
    pub rg_oscillation_pct: f64,
    pub rg_mean: f64,
    pub rg0: f64,
    /// c_agg oscillation, % of the mean.
    pub c_agg_oscillation_pct: f64,
    /// The labelled-particle rotation frequency, its standard error, and
    /// its ratio to the fluid element's (S/2)/2π (None: not measurable).
    pub frequency: Option<f64>,
    pub frequency_err: Option<f64>,
    pub frequency_ratio: Option<f64>,
    pub fluid_frequency: f64,
    pub labelled_particles: usize,
    /// The rigid-body fit's Ω_z/(−S/2) (None: not measurable).
    pub rigid_ratio: Option<f64>,
    /// Second moment of coordination: mean, lowest, highest.
    pub mu_coordination: [f64; 3],
    /// Second moment of the slip magnitude: lowest, highest.
    pub mu_slip: [f64; 2],
    /// Second moment of the relative rotation: at t = 0, mean over the window.
    pub mu_rotation: [f64; 2],
}

/// [`SingleDiagnostics`] of a run (None: no snapshot in the window).
pub fn single_diagnostics(run: &Run) -> Option<SingleDiagnostics> {
    let t0 = run.file.info.t_end / 3.0;
    let largest: Vec<crate::runs::SnapshotDiag> = run
        .file
        .snapshots
        .iter()
        .filter(|s| s.time >= t0 - 1e-9)
        .filter_map(|s| crate::runs::snapshot_diagnostics(s, run.d).into_iter().next())
        .collect();
    if largest.is_empty() {
        return None;
    }
    let mean = |f: &dyn Fn(&crate::runs::SnapshotDiag) -> f64| largest.iter().map(f).sum::<f64>() / largest.len() as f64;
    let range = |f: &dyn Fn(&crate::runs::SnapshotDiag) -> f64| largest.iter().map(f).fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), x| (a.min(x), b.max(x)));
    let first = run.file.snapshots.first().and_then(|s| crate::runs::snapshot_diagnostics(s, run.d).into_iter().next());
    let rg: Vec<f64> = largest.iter().map(|d| d.rg).collect();
    let c: Vec<f64> = largest.iter().map(|d| d.c_agg).collect();
    let labelled = crate::runs::labelled_rotation(run);
    let last = run.last_snapshot().time;
    let (c_lo, c_hi) = range(&|d| d.mu_coordination);
    let (w_lo, w_hi) = range(&|d| d.mu_w);
    Some(SingleDiagnostics {
        window_from: t0,
        coordination_t0: first.as_ref().map(|d| d.coordination).unwrap_or(f64::NAN),
        coordination_mean: mean(&|d| d.coordination),
        rg_oscillation_pct: oscillation(&rg),
        rg_mean: rg.iter().sum::<f64>() / rg.len() as f64,
        rg0: run.rg0,
        c_agg_oscillation_pct: oscillation(&c),
        frequency: labelled.as_ref().map(|l| l.frequency),
        frequency_err: labelled.as_ref().map(|l| l.frequency_err),
        frequency_ratio: labelled.as_ref().map(|l| l.ratio),
        fluid_frequency: 0.5 * run.file.info.shear_rate / (2.0 * std::f64::consts::PI),
        labelled_particles: labelled.as_ref().map_or(0, |l| l.particles),
        rigid_ratio: crate::runs::rotation_summary(run, t0, last).map(|r| r.ratio),
        mu_coordination: [mean(&|d| d.mu_coordination), c_lo, c_hi],
        mu_slip: [w_lo, w_hi],
        mu_rotation: [first.as_ref().map(|d| d.mu_rotation).unwrap_or(f64::NAN), mean(&|d| d.mu_rotation)],
    })
}

/// Case A.4's diagnostics ([`single_diagnostics`]) beside the study's (docs/methods.md §7).
pub fn a4_rows(run: &Run, reference: &Reference) -> Vec<A4Row> {
    let Some(d) = single_diagnostics(run) else { return Vec::new() };
    let published = |k: &str| reference.a4.get(k).cloned().unwrap_or_else(|| "no reference entry".into());
    let t0 = d.window_from;
    let mut rows = Vec::new();
    let mut push = |q: &str, computed: String, key: &str| rows.push(A4Row { quantity: q.into(), computed, published: published(key) });
    push("coordination number", format!("{:.2} (t = 0: {:.2}; mean over t ≥ {t0:.1})", d.coordination_mean, d.coordination_t0), "coordination_number");
    push("Rg oscillation", format!("{:.1} % of the mean Rg {:.4} (Rg0 {:.4})", d.rg_oscillation_pct, d.rg_mean, d.rg0), "Rg_oscillation_amplitude");
    push("c_agg oscillation", format!("{:.1} % of the mean", d.c_agg_oscillation_pct), "c_agg_oscillation_amplitude");
    let f = match (d.frequency, d.frequency_err, d.frequency_ratio) {
        (Some(f), Some(e), Some(r)) => format!("f = {f:.4} ± {e:.4} ({r:.3} of the fluid element's {:.4}; {} particles)", d.fluid_frequency, d.labelled_particles),
        _ => "not measurable".into(),
    };
    push("rotation frequency (labelled particles)", f, "rotation_frequency");
    push("rotation rate (rigid-body fit)", d.rigid_ratio.map(|r| format!("Ω_z/(−S/2) = {r:.3}")).unwrap_or_else(|| "not measurable".into()), "rigid_body_rate");
    let [m, lo, hi] = d.mu_coordination;
    push("second moment of coordination", format!("mean {m:.3}, {lo:.3}–{hi:.3}"), "second_moment_coordination");
    let [lo, hi] = d.mu_slip;
    push("second moment of slip magnitude", format!("{lo:.2}–{hi:.2}"), "second_moment_slip_magnitude");
    let [r0, rm] = d.mu_rotation;
    push("second moment of relative rotation", format!("{r0:.2} at t = 0, mean {rm:.2} over t ≥ {t0:.1}"), "second_moment_relative_rotation");
    rows
}

/// What a pair run contributes: its case, agglomerate, Ad, offset and final state.
#[derive(Clone, Debug)]
pub struct PairResult {
    pub case: String,
    pub agglomerate: String,
    pub ad: f64,
    pub da_over_rg0: f64,
    pub classification: Classification,
    /// When the two were one agglomerate ([`crate::runs::merged_intervals`]).
    pub merged: Vec<[f64; 2]>,
    /// The first encounter ([`crate::encounter::first_encounter`]).
    pub first_encounter: Option<FirstEncounter>,
}

/// The agglomerate name of a run: the stem of the agglomerate file it
/// recorded (`/run@config`), or "" when unknown.
pub fn agglomerate_name(run: &Run) -> String {
    let stem = |p: &str| Path::new(p).file_stem().map(|s| s.to_string_lossy().into_owned());
    data_schema::RunConfigRecord::parse(&run.path, &run.file.info.config)
        .ok()
        .and_then(|c| {
            let a = stem(&c.agglomerate)?;
            // A pair of two different agglomerates: "G1+G3".
            Some(match c.agglomerate_b.as_deref().and_then(stem) {
                Some(b) => format!("{a}+{b}"),
                None => a,
            })
        })
        .unwrap_or_default()
}

/// The match counts of some compared rows.
fn count(agglomerate: &str, of: &[&PairComparison]) -> MatchCount {
    MatchCount {
        agglomerate: agglomerate.into(),
        compared: of.len(),
        matching: of.iter().filter(|r| r.matches == Some(true)).count(),
        matching_first_encounter: of.iter().filter(|r| r.first_matches == Some(true)).count(),
    }
}

/// Put pair results and single results beside the reference (cases in
/// natural order: the reference's cases without a run included).
pub fn compare(reference: &Reference, pairs: &[PairResult], singles: &[(String, f64, Classification)]) -> Comparison {
    let mut ids: Vec<String> = reference.pair_outcomes.keys().cloned().chain(pairs.iter().map(|p| p.case.clone())).collect();
    ids.sort_by(|a, b| crate::runs::case_order(a, b));
    ids.dedup();
    let rows: Vec<PairComparison> = ids
        .iter()
        .map(|id| {
            let run = pairs.iter().find(|p| &p.case == id);
            let published = reference.pair_outcomes.get(id);
            let computed = run.and_then(|r| r.classification.outcome);
            let pub_outcome = published.and_then(|(l, _)| outcome_of_letter(l));
            PairComparison {
                case: id.clone(),
                agglomerate: run.map(|r| r.agglomerate.clone()).unwrap_or_default(),
                ad: run.map(|r| r.ad),
                da_over_rg0: run.map(|r| r.da_over_rg0),
                computed,
                computed_sizes: run.map(|r| r.classification.sizes()).unwrap_or_default(),
                lone: run.map(|r| r.classification.lone),
                captured_from_0: run.and_then(|r| r.classification.captured_from(0)),
                captured_from_1: run.and_then(|r| r.classification.captured_from(1)),
                published: pub_outcome,
                published_sizes: published.map(|(_, s)| s.clone()).unwrap_or_default(),
                note: reference.pair_notes.get(id).cloned().unwrap_or_default(),
                matches: match (computed, pub_outcome) {
                    (Some(a), Some(b)) => Some(a == b),
                    _ => None,
                },
                merged: run.map(|r| r.merged.clone()).unwrap_or_default(),
                first_encounter: run.and_then(|r| r.first_encounter.clone()),
                first_matches: match (run.and_then(|r| r.first_encounter.as_ref()), pub_outcome) {
                    (Some(e), Some(b)) => Some(e.outcome() == Some(b)),
                    _ => None,
                },
            }
        })
        .collect();
    let mut aggs: Vec<String> = rows.iter().filter(|r| r.matches.is_some()).map(|r| r.agglomerate.clone()).collect();
    aggs.sort();
    aggs.dedup();
    let mut counts: Vec<MatchCount> = aggs
        .iter()
        .map(|a| {
            let of: Vec<&PairComparison> = rows.iter().filter(|r| &r.agglomerate == a && r.matches.is_some()).collect();
            count(a, &of)
        })
        .collect();
    let all: Vec<&PairComparison> = rows.iter().filter(|r| r.matches.is_some()).collect();
    counts.push(count("all", &all));
    let mut singles: Vec<SingleComparison> = singles
        .iter()
        .map(|(case, ad, c)| SingleComparison { case: case.clone(), ad: *ad, fragments: c.groups.len(), lone: c.lone, sizes: c.sizes(), published: reference.single_runs.get(case).cloned() })
        .collect();
    singles.sort_by(|a, b| crate::runs::case_order(&a.case, &b.case));
    Comparison { pairs: rows, singles, counts, a4: Vec::new(), a4_run: None }
}

/// [`compare`] on loaded runs (pair runs by their outcome, the rest as
/// single runs), with case A.4's rows when a run of that case is among them.
pub fn compare_runs(reference: &Reference, runs: &[Run]) -> Comparison {
    let pairs: Vec<PairResult> = runs
        .iter()
        .filter(|r| r.is_pair())
        .map(|r| PairResult { case: r.name(), agglomerate: agglomerate_name(r), ad: r.file.info.ad, da_over_rg0: r.file.info.da_over_rg0, classification: r.classify(), merged: r.merged(), first_encounter: r.first_encounter() })
        .collect();
    let singles: Vec<(String, f64, Classification)> = runs.iter().filter(|r| !r.is_pair()).map(|r| (r.name(), r.file.info.ad, r.classify())).collect();
    let mut c = compare(reference, &pairs, &singles);
    if let Some(a4) = runs.iter().find(|r| !r.is_pair() && r.name() == "A.4") {
        c.a4 = a4_rows(a4, reference);
        c.a4_run = Some(a4.path.display().to_string());
    }
    c
}

fn sizes(s: &[usize]) -> String {
    s.iter().map(|v| v.to_string()).collect::<Vec<_>>().join(" ")
}

fn opt<T: ToString>(v: &Option<T>) -> String {
    v.as_ref().map(|x| x.to_string()).unwrap_or_default()
}

/// A CSV cell: quoted when it holds a comma or a quote.
fn cell(v: &str) -> String {
    if v.contains(',') || v.contains('"') {
        format!("\"{}\"", v.replace('"', "\"\""))
    } else {
        v.to_string()
    }
}

fn csv(head: &[&str], rows: &[Vec<String>]) -> String {
    let mut s = head.join(",") + "\n";
    for r in rows {
        s += &(r.iter().map(|v| cell(v)).collect::<Vec<_>>().join(",") + "\n");
    }
    s
}

fn markdown(head: &[&str], rows: &[Vec<String>]) -> String {
    let mut s = format!("| {} |\n|{}\n", head.join(" | "), "---|".repeat(head.len()));
    for r in rows {
        s += &format!("| {} |\n", r.iter().map(|v| v.replace('|', "/")).collect::<Vec<_>>().join(" | "));
    }
    s
}

const PAIR_HEAD: [&str; 17] = [
    "case",
    "agglomerate",
    "Ad",
    "Da_over_Rg0",
    "computed",
    "computed_sizes",
    "lone",
    "captured_from_0",
    "captured_from_1",
    "published",
    "published_sizes",
    "matches",
    "note",
    "merged_intervals",
    "first_encounter",
    "first_encounter_sizes",
    "first_encounter_matches",
];
const SINGLE_HEAD: [&str; 6] = ["case", "Ad", "fragments", "lone", "sizes", "published"];
const COUNT_HEAD: [&str; 4] = ["agglomerate", "compared", "matching", "matching_first_encounter"];
const A4_HEAD: [&str; 3] = ["quantity", "computed", "published"];

impl Comparison {
    fn pair_rows(&self) -> Vec<Vec<String>> {
        self.pairs
            .iter()
            .map(|r| {
                let yes_no = |m: Option<bool>| match m {
                    Some(true) => "yes",
                    Some(false) => "no",
                    None => "",
                };
                let first = r.first_encounter.as_ref();
                vec![
                    r.case.clone(),
                    r.agglomerate.clone(),
                    opt(&r.ad),
                    opt(&r.da_over_rg0),
                    r.computed.map(|o| o.as_str().to_string()).unwrap_or_else(|| "no run".into()),
                    sizes(&r.computed_sizes),
                    opt(&r.lone),
                    opt(&r.captured_from_0),
                    opt(&r.captured_from_1),
                    r.published.map(|o| o.as_str().to_string()).unwrap_or_else(|| "no reference entry".into()),
                    sizes(&r.published_sizes),
                    yes_no(r.matches).into(),
                    r.note.clone(),
                    crate::runs::intervals_text(&r.merged),
                    first.map(|e| e.text()).unwrap_or_default(),
                    first.and_then(|e| e.classification.as_ref()).map(|c| sizes(&c.sizes())).unwrap_or_default(),
                    yes_no(r.first_matches).into(),
                ]
            })
            .collect()
    }

    fn single_rows(&self) -> Vec<Vec<String>> {
        self.singles.iter().map(|r| vec![r.case.clone(), r.ad.to_string(), r.fragments.to_string(), r.lone.to_string(), sizes(&r.sizes), r.published.clone().unwrap_or_else(|| "no reference entry".into())]).collect()
    }

    fn count_rows(&self) -> Vec<Vec<String>> {
        self.counts.iter().map(|c| vec![c.agglomerate.clone(), c.compared.to_string(), c.matching.to_string(), c.matching_first_encounter.to_string()]).collect()
    }

    fn a4_rows(&self) -> Vec<Vec<String>> {
        self.a4.iter().map(|r| vec![r.quantity.clone(), r.computed.clone(), r.published.clone()]).collect()
    }

    /// The pair table as CSV (sizes space-separated).
    pub fn pairs_csv(&self) -> String {
        csv(&PAIR_HEAD, &self.pair_rows())
    }

    /// The single table as CSV.
    pub fn singles_csv(&self) -> String {
        csv(&SINGLE_HEAD, &self.single_rows())
    }

    /// The match counts as CSV.
    pub fn counts_csv(&self) -> String {
        csv(&COUNT_HEAD, &self.count_rows())
    }

    /// Case A.4's rows as CSV.
    pub fn a4_csv(&self) -> String {
        csv(&A4_HEAD, &self.a4_rows())
    }

    /// Every output file of a comparison: (name, content) of
    /// `compare_pairs.csv`, `compare_singles.csv`, `compare_counts.csv`,
    /// `compare_a4.csv`, `compare.md`, `compare.json`.
    pub fn files(&self) -> [(&'static str, String); 6] {
        [
            ("compare_pairs.csv", self.pairs_csv()),
            ("compare_singles.csv", self.singles_csv()),
            ("compare_counts.csv", self.counts_csv()),
            ("compare_a4.csv", self.a4_csv()),
            ("compare.md", self.markdown()),
            ("compare.json", serde_json::to_string_pretty(self).expect("plain data serialises") + "\n"),
        ]
    }

    /// All tables as Markdown.
    pub fn markdown(&self) -> String {
        let mut md = format!(
            "### Pair collisions: computed and published outcomes\n\n{}\n### Matching outcomes per agglomerate\n\n{}\n### Single agglomerates\n\n{}",
            markdown(&PAIR_HEAD, &self.pair_rows()),
            markdown(&COUNT_HEAD, &self.count_rows()),
            markdown(&SINGLE_HEAD, &self.single_rows())
        );
        if !self.a4.is_empty() {
            md += &format!("\n### Case A.4\n\nFrom `{}`.\n\n{}", self.a4_run.clone().unwrap_or_default(), markdown(&A4_HEAD, &self.a4_rows()));
        }
        md
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::outcome::classify;

    fn reference() -> Reference {
        let text = r#"{"about": "test", "pair_outcomes": {"B.1": ["F", [213, 392, 51]], "B.2": ["M", [656]], "B.10": ["B", [350, 305]]},
            "pair_notes": {"B.1": "a note"}, "single_runs": {"A.4": "does not break"}}"#;
        Reference::parse(Path::new("ref.json"), text).unwrap()
    }

    /// Two origins of `n` each; `labels` per particle.
    fn state(labels: &[i64]) -> Classification {
        let n = labels.len() / 2;
        let origin: Vec<u32> = (0..2 * n).map(|i| (i >= n) as u32).collect();
        classify(&origin, labels, true, crate::outcome::SATELLITE_LIMIT)
    }

    fn pair(case: &str, agg: &str, labels: &[i64]) -> PairResult {
        let first = FirstEncounter { time: 30.0, parted: false, first_touch: Some(5.0), classification: Some(state(labels)) };
        PairResult { case: case.into(), agglomerate: agg.into(), ad: 333.0, da_over_rg0: 0.52, classification: state(labels), merged: vec![[5.0, 16.0], [24.0, 30.0]], first_encounter: Some(first) }
    }

    #[test]
    fn match_mismatch_missing_reference_and_missing_run() {
        let r = reference();
        // B.2 merged (published M: match), B.10 merged (published B: mismatch),
        // B.13 has no reference entry (withheld), B.1 has no run.
        let merged = [0i64; 8];
        let mut runs = [pair("B.2", "G1", &merged), pair("B.10", "G1", &merged), pair("B.13", "G2", &[0, 0, 0, 0, 1, 1, 1, 1])];
        // B.10 bounced on its first encounter (apart at t = 18) and met the
        // other's image later: its first encounter matches the published bounce.
        runs[1].first_encounter = Some(FirstEncounter { time: 18.0, parted: true, first_touch: Some(5.0), classification: Some(state(&[0, 0, 0, 0, 1, 1, 1, 1])) });
        let singles = [("A.4".to_string(), 999.0, classify(&[0; 4], &[0; 4], false, 1)), ("A.7".to_string(), 100.0, classify(&[0; 4], &[0, 0, 1, 1], false, 1))];
        let c = compare(&r, &runs, &singles);
        let ids: Vec<&str> = c.pairs.iter().map(|p| p.case.as_str()).collect();
        assert_eq!(ids, ["B.1", "B.2", "B.10", "B.13"], "natural order, nothing dropped");
        let by = |id: &str| c.pairs.iter().find(|p| p.case == id).unwrap();
        assert_eq!((by("B.2").computed, by("B.2").published, by("B.2").matches), (Some(Outcome::Merger), Some(Outcome::Merger), Some(true)));
        assert_eq!((by("B.10").computed, by("B.10").published, by("B.10").matches), (Some(Outcome::Merger), Some(Outcome::Bounce), Some(false)));
        assert_eq!(by("B.10").published_sizes, vec![350, 305]);
        assert_eq!((by("B.13").published, by("B.13").matches, by("B.13").computed), (None, None, Some(Outcome::Bounce)));
        assert_eq!((by("B.1").computed, by("B.1").matches, by("B.1").note.as_str()), (None, None, "a note"));
        assert!(by("B.1").computed_sizes.is_empty() && by("B.1").lone.is_none());
        assert_eq!((by("B.2").first_matches, by("B.10").first_matches, by("B.13").first_matches, by("B.1").first_matches), (Some(true), Some(true), None, None));
        // Counts: G1 has two compared cases, one matching at t_end and both
        // on the first encounter; G2 none compared.
        assert_eq!(
            c.counts,
            vec![
                MatchCount { agglomerate: "G1".into(), compared: 2, matching: 1, matching_first_encounter: 2 },
                MatchCount { agglomerate: "all".into(), compared: 2, matching: 1, matching_first_encounter: 2 }
            ]
        );
        // Singles: the reference's text, or none.
        assert_eq!(c.singles[0].published.as_deref(), Some("does not break"));
        assert_eq!((c.singles[1].fragments, c.singles[1].published.clone()), (2, None));
        // The tables say so in words.
        let csv = c.pairs_csv();
        assert!(csv.contains("B.1,,,,no run,,,,,fragmentation,213 392 51,,a note"), "{csv}");
        assert!(csv.contains("B.13,G2,333,0.52,bounce,4 4,0,0,0,no reference entry,,,"), "{csv}");
        assert!(csv.contains("B.10,G1,333,0.52,merger,8,0,,,bounce,350 305,no,"), "{csv}");
        assert!(c.markdown().contains("| B.2 | G1 |"));
        // When the computed pair was one agglomerate, then the first encounter.
        assert!(csv.contains("B.2,G1,333,0.52,merger,8,0,,,merger,656,yes,,5.0-16.0 24.0-30.0,merger at t_end,8,yes\n"), "{csv}");
        assert!(csv.contains("B.10,G1,333,0.52,merger,8,0,,,bounce,350 305,no,,5.0-16.0 24.0-30.0,bounce at t = 18.0,4 4,yes\n"), "{csv}");
        assert!(csv.contains(",a note,,,,\n"), "no run, no intervals, no first encounter: {csv}");
        assert!(c.counts_csv().contains("G1,2,1,2\n"), "{}", c.counts_csv());
        assert!(c.singles_csv().contains("A.7,100,2,0,2 2,no reference entry"));
        // A note with commas stays one cell.
        let mut r2 = r.clone();
        r2.pair_notes.insert("B.2".into(), "262/263, 315, 69".into());
        let c2 = compare(&r2, &runs, &singles);
        assert!(c2.pairs_csv().contains(",yes,\"262/263, 315, 69\""), "{}", c2.pairs_csv());
        assert!(c2.markdown().contains("| yes | 262/263, 315, 69 |"));
    }

    #[test]
    fn the_repositorys_reference_reads_and_bad_ones_name_the_field() {
        let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../configs/study_reference.json");
        let r = Reference::read(&path).unwrap();
        assert_eq!(r.pair_outcomes.len(), 18, "B.1–B.12 and B.25–B.30");
        assert!(r.pair_outcomes.keys().all(|k| !(13..=24).any(|n| k == &format!("B.{n}"))), "no G2 case");
        assert_eq!(r.pair_outcomes["B.1"], ("F".to_string(), vec![213, 392, 51]));
        assert!(r.source.contains("study_outcomes.json"));
        let e = Reference::parse(Path::new("r.json"), r#"{"pair_outcomes": {"B.1": ["X", [1]]}}"#).unwrap_err().to_string();
        assert!(e.contains("r.json") && e.contains("pair_outcomes.B.1") && e.contains("\"X\""), "{e}");
        let e = Reference::parse(Path::new("r.json"), r#"{"pair_outcomes": {}, "extra": 1}"#).unwrap_err().to_string();
        assert!(e.contains("r.json") && e.contains("extra"), "{e}");
    }
}
