//! Case summaries: one small JSON file per finished case, so that a
//! campaign's results outlive the machine that ran it (they are committed
//! under `results/<campaign>/<case>.json`), and the tables generated from
//! them (docs/validation.md holds them between `<!-- BEGIN generated … -->`
//! and `<!-- END generated -->` marks; [`update_generated_blocks`]).
//!
//! A summary holds the outcome and sizes (the docs/methods.md §5 rule of
//! [`crate::outcome`]), the first encounter ([`crate::encounter`]), the
//! A.4-style diagnostics of single runs ([`crate::compare::single_diagnostics`]),
//! and what identifies the run: the build's revision, the recorded stage-2
//! configuration and its digest, the agglomerate's digest, the surface
//! energy and the initial contact state.
use crate::compare::{outcome_of_letter, Reference, SingleDiagnostics};
use crate::runs::{PostError, Run};
use data_schema::RunKind;
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};

pub const SUMMARY_SCHEMA: &str = "agglo-case-summary";
pub const SUMMARY_SCHEMA_VERSION: u32 = 1;

/// The first encounter of a pair run, in short.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct EncounterSummary {
    /// None: the copies missed each other.
    pub outcome: Option<String>,
    pub sizes: Vec<usize>,
    /// Time of the state classified.
    pub time: f64,
    /// Whether the copies were half the box apart by then.
    pub parted: bool,
    pub first_touch: Option<f64>,
}

/// The contact network over a run (`/timeseries/contacts`): which
/// mechanism acts.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct ContactEvents {
    /// Live contacts at the first and the last row.
    pub contacts_start: f64,
    pub contacts_end: f64,
    /// Contacts broken and formed per time unit over the run (between
    /// diagnostics rows; one that breaks and re-forms between two rows
    /// counts in neither).
    pub broken_per_time: f64,
    pub formed_per_time: f64,
    /// Mean fraction of the live contacts at their sliding and rolling yield.
    pub sliding_fraction: f64,
    pub rolling_fraction: f64,
}

impl ContactEvents {
    /// Of a run's contact rows (None: none recorded).
    pub fn of(rows: &[data_schema::ContactRow]) -> Option<Self> {
        let (first, last) = (rows.first()?, rows.last()?);
        let span = (last.time - first.time).max(f64::MIN_POSITIVE);
        let frac = |f: &dyn Fn(&data_schema::ContactRow) -> f64| rows.iter().map(|r| if r.contacts > 0.0 { f(r) / r.contacts } else { 0.0 }).sum::<f64>() / rows.len() as f64;
        Some(ContactEvents {
            contacts_start: first.contacts,
            contacts_end: last.contacts,
            broken_per_time: rows.iter().map(|r| r.broken).sum::<f64>() / span,
            formed_per_time: rows.iter().map(|r| r.formed).sum::<f64>() / span,
            sliding_fraction: frac(&|r| r.sliding),
            rolling_fraction: frac(&|r| r.rolling),
        })
    }
}

/// One finished case.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct CaseSummary {
    pub schema: String,
    pub schema_version: u32,
    pub case: String,
    pub kind: RunKind,
    /// The agglomerate (the stem of its file, e.g. G1).
    pub agglomerate: String,
    pub ad: f64,
    pub da_over_rg0: f64,
    /// The surface energy the case ran at.
    pub gamma: f64,
    pub grid: u32,
    pub t_end: f64,
    /// Pairs: merger, bounce or fragmentation at `t_end`; singles: None.
    pub outcome: Option<String>,
    /// Agglomerates at `t_end`, largest first.
    pub sizes: Vec<usize>,
    pub lone: usize,
    /// Pairs: particles of each origin captured by the other's agglomerate.
    pub captured: Vec<Option<usize>>,
    pub first_encounter: Option<EncounterSummary>,
    /// Single runs: the A.4-style diagnostics.
    pub diagnostics: Option<SingleDiagnostics>,
    /// The contact network over the run (None in runs of builds before it
    /// was recorded).
    #[serde(default)]
    pub contact_events: Option<ContactEvents>,
    /// The build that ran it (its version string: crate version and git revision).
    pub revision: String,
    /// The stage-2 configuration the run recorded (`/run@config`).
    pub config: serde_json::Value,
    /// FNV-1a digest of that configuration as compact JSON with sorted keys.
    pub config_digest: String,
    pub agglomerate_digest: Option<String>,
    /// The initial contact state's report (`/run@initial_state`; None in
    /// runs written before it was recorded).
    pub initial_state: Option<serde_json::Value>,
    /// Pairs of one agglomerate: what the effective spheres predict
    /// (docs/methods.md §5.5). None for singles and unequal pairs, in
    /// summaries made before it was kept, and when the agglomerate file
    /// the run recorded (the particles' material) cannot be read.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub effective: Option<crate::effective::EffectiveSummary>,
}

impl CaseSummary {
    /// The summary of a loaded run.
    pub fn of(run: &Run) -> Result<Self, PostError> {
        let info = &run.file.info;
        let config: serde_json::Value = serde_json::from_str(&info.config).map_err(|e| PostError::Input(format!("{}: /run@config: not JSON ({e})", run.path.display())))?;
        let record = data_schema::RunConfigRecord::parse(&run.path, &info.config).map_err(|e| PostError::Input(e.to_string()))?;
        let c = run.classify();
        let first_encounter = run.first_encounter().map(|e| EncounterSummary {
            outcome: e.outcome().map(|o| o.as_str().to_string()),
            sizes: e.classification.as_ref().map(|c| c.sizes()).unwrap_or_default(),
            time: e.time,
            parted: e.parted,
            first_touch: e.first_touch,
        });
        let initial_state = match &info.initial_state {
            Some(t) => Some(serde_json::from_str(t).map_err(|e| PostError::Input(format!("{}: /run@initial_state: not JSON ({e})", run.path.display())))?),
            None => None,
        };
        Ok(CaseSummary {
            schema: SUMMARY_SCHEMA.into(),
            schema_version: SUMMARY_SCHEMA_VERSION,
            case: run.name(),
            kind: info.kind,
            agglomerate: crate::compare::agglomerate_name(run),
            ad: info.ad,
            da_over_rg0: info.da_over_rg0,
            gamma: info.gamma,
            grid: info.grid,
            t_end: info.t_end,
            outcome: c.outcome.map(|o| o.as_str().to_string()),
            sizes: c.sizes(),
            lone: c.lone,
            captured: if run.is_pair() { vec![c.captured_from(0), c.captured_from(1)] } else { Vec::new() },
            first_encounter,
            diagnostics: if run.is_pair() { None } else { crate::compare::single_diagnostics(run) },
            contact_events: ContactEvents::of(&run.file.contacts),
            revision: info.version.clone(),
            config_digest: data_schema::digest::fnv1a_hex(config.to_string().as_bytes()),
            config,
            agglomerate_digest: record.agglomerate_digest,
            initial_state,
            effective: crate::effective::inputs_of(run).ok().flatten().map(|p| crate::effective::EffectiveSummary::of(&crate::effective::predict(&p), &p)),
        })
    }

    /// Read a summary; errors name the file.
    pub fn read(path: &Path) -> Result<Self, PostError> {
        let text = std::fs::read_to_string(path).map_err(|e| PostError::Input(format!("{}: cannot read ({e})", path.display())))?;
        let s: CaseSummary = serde_json::from_str(&text).map_err(|e| PostError::Input(format!("{}: not a case summary ({e})", path.display())))?;
        if s.schema != SUMMARY_SCHEMA || s.schema_version != SUMMARY_SCHEMA_VERSION {
            return Err(PostError::Input(format!("{}: schema {} version {}, this build reads {SUMMARY_SCHEMA} version {SUMMARY_SCHEMA_VERSION}", path.display(), s.schema, s.schema_version)));
        }
        Ok(s)
    }

    /// The file text (pretty JSON, a final newline).
    pub fn to_text(&self) -> String {
        serde_json::to_string_pretty(self).expect("plain data serialises") + "\n"
    }
}

/// The summaries in folder `dir` (`*.json`), in case order.
pub fn read_campaign(dir: &Path) -> Result<Vec<CaseSummary>, PostError> {
    let entries = std::fs::read_dir(dir).map_err(|e| PostError::Input(format!("{}: cannot list ({e})", dir.display())))?;
    let mut paths: Vec<PathBuf> = entries.filter_map(|e| e.ok().map(|e| e.path())).filter(|p| p.extension().is_some_and(|x| x == "json")).collect();
    paths.sort();
    let mut out = paths.iter().map(|p| CaseSummary::read(p)).collect::<Result<Vec<_>, _>>()?;
    out.sort_by(|a, b| crate::runs::case_order(&a.case, &b.case));
    Ok(out)
}

fn sizes_text(s: &[usize], most: usize) -> String {
    let mut t = s.iter().take(most).map(|v| v.to_string()).collect::<Vec<_>>().join(" + ");
    if s.len() > most {
        t += &format!(" + {} more", s.len() - most);
    }
    t
}

fn letter(outcome: &str) -> &'static str {
    match outcome {
        "merger" => "M",
        "bounce" => "B",
        "fragmentation" => "F",
        _ => "?",
    }
}

/// The tables of a campaign as Markdown: the pair cases beside the study's
/// outcomes (`reference`), the match counts per published outcome, the
/// single cases with their diagnostics, and the builds and settings the
/// summaries record.
pub fn campaign_tables(summaries: &[CaseSummary], reference: &Reference) -> String {
    let mut md = String::new();
    let pairs: Vec<&CaseSummary> = summaries.iter().filter(|s| s.kind == RunKind::Pair).collect();
    let singles: Vec<&CaseSummary> = summaries.iter().filter(|s| s.kind == RunKind::Single).collect();
    if !pairs.is_empty() {
        md += "| case | agglomerate | Ad | D_a/Rg0 | outcome at t_end | sizes | lone | first encounter | published | published sizes | matches (t_end / first) |\n|---|---|---|---|---|---|---|---|---|---|---|\n";
        for s in &pairs {
            let published = reference.pair_outcomes.get(&s.case);
            let pub_outcome = published.and_then(|(l, _)| outcome_of_letter(l)).map(|o| o.as_str());
            let first = s.first_encounter.as_ref();
            let first_text = match first {
                Some(e) => match &e.outcome {
                    Some(o) => format!("{} {}{}", letter(o), sizes_text(&e.sizes, 4), if e.parted { format!(" (t = {:.1})", e.time) } else { String::new() }),
                    None => "missed".into(),
                },
                None => String::new(),
            };
            let mark = |m: Option<bool>| match m {
                Some(true) => "✓",
                Some(false) => "✗",
                None => "–",
            };
            let at_end = pub_outcome.map(|p| s.outcome.as_deref() == Some(p));
            let at_first = pub_outcome.map(|p| first.and_then(|e| e.outcome.as_deref()) == Some(p));
            md += &format!(
                "| {} | {} | {} | {} | {} | {} | {} | {} | {} | {} | {} / {} |\n",
                s.case,
                s.agglomerate,
                s.ad,
                s.da_over_rg0,
                s.outcome.as_deref().unwrap_or("–"),
                sizes_text(&s.sizes, 6),
                s.lone,
                first_text,
                pub_outcome.unwrap_or("(withheld)"),
                published.map(|(_, z)| sizes_text(z, 6)).unwrap_or_default(),
                mark(at_end),
                mark(at_first)
            );
        }
        md += "\n";
        md += &match_counts(&pairs, reference);
    }
    if !singles.is_empty() {
        md += "\n| case | agglomerate | Ad | fragments | sizes | lone | coordination (mean) | Rg osc. | c_agg osc. | f (labelled) | f / f_fluid | rigid fit | μ(coordination) | μ(slip) | μ(rotation) 0 → mean | broken / formed per time | at sliding / rolling yield | published |\n|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|\n";
        for s in &singles {
            let d = s.diagnostics.as_ref();
            let num = |v: Option<f64>, p: usize| v.map(|x| format!("{x:.p$}")).unwrap_or_else(|| "–".into());
            let ev = s.contact_events.as_ref();
            md += &format!(
                "| {} | {} | {} | {} | {} | {} | {} | {} | {} | {} | {} | {} | {} | {} | {} | {} | {} | {} |\n",
                s.case,
                s.agglomerate,
                s.ad,
                s.sizes.len(),
                sizes_text(&s.sizes, 8),
                s.lone,
                num(d.map(|d| d.coordination_mean), 2),
                d.map(|d| format!("{:.1} %", d.rg_oscillation_pct)).unwrap_or_default(),
                d.map(|d| format!("{:.1} %", d.c_agg_oscillation_pct)).unwrap_or_default(),
                num(d.and_then(|d| d.frequency), 4),
                num(d.and_then(|d| d.frequency_ratio), 3),
                num(d.and_then(|d| d.rigid_ratio), 3),
                num(d.map(|d| d.mu_coordination[0]), 3),
                d.map(|d| format!("{:.2}–{:.2}", d.mu_slip[0], d.mu_slip[1])).unwrap_or_default(),
                d.map(|d| format!("{:.2} → {:.2}", d.mu_rotation[0], d.mu_rotation[1])).unwrap_or_default(),
                ev.map(|e| format!("{:.1} / {:.1}", e.broken_per_time, e.formed_per_time)).unwrap_or_else(|| "–".into()),
                ev.map(|e| format!("{:.1} % / {:.1} %", 100.0 * e.sliding_fraction, 100.0 * e.rolling_fraction)).unwrap_or_else(|| "–".into()),
                reference.single_runs.get(&s.case).map(String::as_str).unwrap_or("")
            );
        }
    }
    // The initial contact state of each case (its report's numbers).
    let states: Vec<(&CaseSummary, &serde_json::Value)> = summaries.iter().filter_map(|s| s.initial_state.as_ref().map(|v| (s, v))).collect();
    if !states.is_empty() {
        md += "\n| case | γ of the case | relaxed at γ | DEM steps | converged | contacts at t = 0 | at rolling yield | at sliding yield | largest \\|δ − δ0\\|/δ_c | median |\n|---|---|---|---|---|---|---|---|---|---|\n";
        for (s, v) in states {
            let f = |path: &[&str]| path.iter().try_fold(v, |x, k| x.get(*k)).and_then(|x| x.as_f64());
            let b = |path: &[&str]| path.iter().try_fold(v, |x, k| x.get(*k)).and_then(|x| x.as_bool());
            let opt = |x: Option<f64>, p: usize| x.map(|x| format!("{x:.p$}")).unwrap_or_else(|| "–".into());
            md += &format!(
                "| {} | {} | {} | {} | {} | {} | {} | {} | {} | {} |\n",
                s.case,
                opt(f(&["case_gamma"]), 5),
                opt(f(&["relax_gamma"]), 4),
                opt(f(&["relaxation", "steps"]), 0),
                b(&["relaxation", "converged"]).map_or("–", |c| if c { "yes" } else { "no" }),
                opt(f(&["at_start", "contacts"]), 0),
                f(&["at_start", "at_rolling_yield"]).map(|x| format!("{:.1} %", 100.0 * x)).unwrap_or_default(),
                f(&["at_start", "at_sliding_yield"]).map(|x| format!("{:.1} %", 100.0 * x)).unwrap_or_default(),
                opt(f(&["at_start", "max_overlap_offset"]), 2),
                opt(f(&["at_start", "median_overlap_offset"]), 2)
            );
        }
    }
    let mut builds: Vec<&str> = summaries.iter().map(|s| s.revision.as_str()).collect();
    builds.sort();
    builds.dedup();
    let mut states: Vec<String> = summaries.iter().map(|s| s.config.get("initial_state").map(|v| v.to_string()).unwrap_or_else(|| "not recorded".into())).collect();
    states.sort();
    states.dedup();
    md += &format!(
        "\n{} cases; grid {}; initial state {}; built by {}.\n",
        summaries.len(),
        grids_text(summaries),
        states.join(", "),
        builds.join(", ")
    );
    md
}

/// The grids a campaign's summaries ran at, e.g. "64³" or "64³, 128³".
fn grids_text(summaries: &[CaseSummary]) -> String {
    let mut grids: Vec<u32> = summaries.iter().map(|s| s.grid).collect();
    grids.sort();
    grids.dedup();
    grids.iter().map(|g| format!("{g}³")).collect::<Vec<_>>().join(", ")
}

/// The matches per published outcome of a campaign's pair cases, as a
/// Markdown table.
fn match_counts(pairs: &[&CaseSummary], reference: &Reference) -> String {
    let mut md = String::from("| published outcome | cases | matched at t_end | matched at the first encounter |\n|---|---|---|---|\n");
    let mut total = [0usize; 3];
    for o in ["merger", "bounce", "fragmentation"] {
        let of: Vec<&&CaseSummary> = pairs.iter().filter(|s| reference.pair_outcomes.get(&s.case).and_then(|(l, _)| outcome_of_letter(l)).map(|x| x.as_str()) == Some(o)).collect();
        let end = of.iter().filter(|s| s.outcome.as_deref() == Some(o)).count();
        let first = of.iter().filter(|s| s.first_encounter.as_ref().and_then(|e| e.outcome.as_deref()) == Some(o)).count();
        md += &format!("| {o} | {} | {end} | {first} |\n", of.len());
        total = [total[0] + of.len(), total[1] + end, total[2] + first];
    }
    md += &format!("| all | {} | {} | {} |\n", total[0], total[1], total[2]);
    md
}

/// The short form of a campaign's tables (a README's): the match counts of
/// its pair cases and one line per single case.
pub fn campaign_counts(summaries: &[CaseSummary], reference: &Reference) -> String {
    let pairs: Vec<&CaseSummary> = summaries.iter().filter(|s| s.kind == RunKind::Pair).collect();
    let mut md = match_counts(&pairs, reference);
    md += &format!("\n{} pair cases at {}.", pairs.len(), grids_text(summaries));
    for s in summaries.iter().filter(|s| s.kind == RunKind::Single) {
        let d = s.diagnostics.as_ref();
        md += &format!(
            " {} ({}, Ad {}): {} fragment{} ({}){}.",
            s.case,
            s.agglomerate,
            s.ad,
            s.sizes.len(),
            if s.sizes.len() == 1 { "" } else { "s" },
            sizes_text(&s.sizes, 4),
            d.map(|d| format!(", Rg oscillation {:.1} %, coordination {:.2}{}", d.rg_oscillation_pct, d.coordination_mean, d.frequency.map(|f| format!(", f = {f:.4}")).unwrap_or_default())).unwrap_or_default()
        );
    }
    md + "\n"
}

/// What a generated block holds: a campaign's tables, their short form
/// (`--counts`), the outcome probabilities per collision class
/// (`--ensemble`, [`crate::ensemble::table`]) or the effective-sphere
/// comparison per class (`--effective`, [`crate::effective::comparison`]),
/// calibrated on the summaries of another folder (`--calibration DIR`).
enum Block {
    Campaign,
    Counts,
    Ensemble,
    Effective(Option<String>),
}

/// The mark that opens a generated block; its argument line names the
/// summaries folder and the reference, relative to the repository root.
pub const BEGIN: &str = "<!-- BEGIN generated: postproc summary-table ";
pub const END: &str = "<!-- END generated -->";

/// Regenerate every block of `text` (a Markdown page) between [`BEGIN`]
/// `<dir> --reference <file> -->` and [`END`], with the summaries folder and
/// reference paths taken relative to `root`. Returns the new text.
pub fn update_generated_blocks(text: &str, root: &Path) -> Result<String, PostError> {
    let mut out = String::new();
    let mut rest = text;
    while let Some(at) = rest.find(BEGIN) {
        let line_end = rest[at..].find('\n').map(|e| at + e + 1).ok_or_else(|| PostError::Input("a BEGIN mark without a line end".into()))?;
        let args = rest[at + BEGIN.len()..line_end].trim().trim_end_matches("-->").trim();
        let words: Vec<&str> = args.split_whitespace().collect();
        let (dir, reference, kind) = match words.as_slice() {
            [dir, "--reference", r] => (*dir, *r, Block::Campaign),
            [dir, "--reference", r, "--counts"] => (*dir, *r, Block::Counts),
            [dir, "--reference", r, "--ensemble"] => (*dir, *r, Block::Ensemble),
            [dir, "--reference", r, "--effective"] => (*dir, *r, Block::Effective(None)),
            [dir, "--reference", r, "--effective", "--calibration", c] => (*dir, *r, Block::Effective(Some(c.to_string()))),
            _ => return Err(PostError::Input(format!("a generated block's mark must read `{BEGIN}DIR --reference FILE [--counts | --ensemble | --effective [--calibration DIR]] -->`, found `{}`", rest[at..line_end].trim()))),
        };
        let end = rest[line_end..].find(END).map(|e| line_end + e).ok_or_else(|| PostError::Input(format!("the block of {dir} has no `{END}`")))?;
        let summaries = read_campaign(&root.join(dir))?;
        let reference = Reference::read(&root.join(reference))?;
        out += &rest[..line_end];
        out += &match kind {
            Block::Campaign => campaign_tables(&summaries, &reference),
            Block::Counts => campaign_counts(&summaries, &reference),
            Block::Ensemble => crate::ensemble::table(&crate::ensemble::cells(&summaries), Some(&reference)),
            Block::Effective(None) => crate::effective::comparison(&summaries, &reference, None),
            Block::Effective(Some(c)) => crate::effective::comparison(&summaries, &reference, Some((c.as_str(), &read_campaign(&root.join(&c))?))),
        };
        out += END;
        rest = &rest[end + END.len()..];
    }
    out += rest;
    Ok(out)
}
