//! Stage 3 of the study and the report: tables, figures and field files
//! from the finished runs (`postproc` library), then `report.md` and
//! `report.html` with every table and figure, the parameters, the versions
//! and the wall times.
use crate::config::Study;
use crate::study::{finished_runs, rel, Reporter};
use postproc::make::{self, ColorBy};
use postproc::runs::{self, CaseRow, Run};
use std::fmt::Write as _;
use std::path::PathBuf;

/// One figure of the report.
struct Figure {
    title: String,
    path: PathBuf,
}

/// Figures drawn and notes on what was not.
struct Collected {
    figs: Vec<Figure>,
    notes: Vec<String>,
}

impl Collected {
    fn attempt(&mut self, title: String, path: PathBuf, r: Result<(), postproc::runs::PostError>) {
        match r {
            Ok(()) => self.figs.push(Figure { title, path }),
            Err(e) => self.notes.push(format!("{title}: not drawn ({e})")),
        }
    }
}

/// Everything postproc makes for the study; returns the report's path.
pub fn postprocess(study: &Study, rep: &Reporter, wall: Option<f64>) -> Result<PathBuf, String> {
    let res = study.results_dir();
    std::fs::create_dir_all(res.join("summaries")).map_err(|e| format!("{}: cannot create ({e})", res.join("summaries").display()))?;
    let paths = finished_runs(study);
    let missing: Vec<&str> = study.cases.iter().filter(|c| !paths.contains(&study.case_dir(c).join("run.h5"))).map(|c| c.id.as_str()).collect();
    let runs: Vec<Run> = paths.iter().map(|p| Run::load(p, false).map_err(|e| e.to_string())).collect::<Result<_, _>>()?;
    rep.say(&format!("postproc: {} finished run(s) -> tables, figures and field files in {}", runs.len(), res.display()));
    let rows: Vec<CaseRow> = runs.iter().map(CaseRow::of).collect();
    let (single, pair) = (runs::single_table_csv(&rows), runs::pair_table_csv(&rows));
    let w = |name: &str, text: &str| data_schema::atomic::write_text_atomic(&res.join(name), text).map_err(|e| format!("{}: {e}", res.join(name).display()));
    w("single_runs.csv", &single)?;
    w("pair_runs.csv", &pair)?;
    w("tables.json", &(serde_json::to_string_pretty(&rows).unwrap() + "\n"))?;
    // One summary per finished case (what a campaign commits under results/).
    let mut summaries = Vec::new();
    for r in &runs {
        let s = postproc::summary::CaseSummary::of(r).map_err(|e| e.to_string())?;
        w(&format!("summaries/{}.json", s.case), &s.to_text())?;
        summaries.push(s);
    }
    let mut o = Collected { figs: Vec::new(), notes: Vec::new() };
    // Study figures.
    let agg_files: Vec<PathBuf> = study.agglomerates.keys().map(|g| study.agglomerate_dir().join(format!("{g}.h5"))).collect();
    let fractal = res.join("fractal.png");
    let mut laws = Vec::new();
    // Stage 1 in turbulence: every grown agglomerate of the fit, not only the three used.
    let grown = study.stage1_dir().join("fractal.csv");
    let fractal_inputs = if grown.exists() { vec![grown] } else { agg_files };
    match make::fig_fractal(&fractal_inputs, 2.0, &fractal) {
        Ok(f) => {
            if let Some(f) = f {
                laws.push(format!("fractal fit over the {} agglomerates{}: d_f = {:.3}, k_f = {:.3}", f.points, if fractal_inputs[0].extension().is_some_and(|e| e == "csv") { " grown in stage 1" } else { "" }, f.exponent, f.prefactor));
            }
            o.figs.push(Figure { title: "Fractal fit of the agglomerates used".into(), path: fractal });
        }
        Err(e) => o.notes.push(format!("fractal fit: {e}")),
    }
    let reference = study.reference.as_ref().map(|(_, r)| r);
    if runs.iter().any(|r| r.is_pair()) {
        let title = if reference.is_some() { "Regime map (filled: computed; hollow: the study's outcome of the same case)" } else { "Regime map" };
        o.attempt(title.into(), res.join("regime.png"), make::fig_regime(&runs, reference, &res.join("regime.png")));
        o.attempt("Captured particles".into(), res.join("captured.png"), make::fig_captured(&runs, &res.join("captured.png")));
        o.attempt("Outcome probability: each collision class coloured by P(merger)".into(), res.join("ensemble.png"), make::fig_ensemble(&summaries, reference, &res.join("ensemble.png")));
    }
    // The effective spheres (docs/methods.md §5.5), calibrated on this study's published mergers and bounces.
    let calibration = reference.and_then(|r| postproc::effective::calibrate(&summaries, r));
    if summaries.iter().any(|s| s.effective.is_some()) {
        let title = match &calibration {
            Some(c) => format!("Effective spheres (γ_e = {:.1} γ): runs whose outcome they predict", c.factor),
            None => "Effective spheres (the particles' γ): runs whose outcome they predict".into(),
        };
        o.attempt(title, res.join("effective.png"), make::fig_effective(&summaries, reference, calibration.as_ref().map_or(1.0, |c| c.factor), &res.join("effective.png")));
    }
    let mut probabilities = String::new();
    if summaries.iter().any(|s| s.kind == data_schema::RunKind::Pair && s.outcome.is_some()) {
        probabilities += &format!(
            "\n## Outcome probabilities\n\nPer collision class (agglomerate, Ad, D_a/Rg0) over its runs (several with `stage2.orientations` or `stage2.members`), with Wilson 95 % intervals (docs/methods.md §5.4).\n\n{}",
            postproc::ensemble::table(&postproc::ensemble::cells(&summaries), reference)
        );
        if let Some(r) = reference {
            probabilities += &format!("\n## The effective-sphere comparison\n\nWhat two adhesive elastic spheres of the agglomerates' Rg and mass would have done (docs/methods.md §5.5).\n\n{}", postproc::effective::comparison(&summaries, r, None));
        }
    }
    if runs.iter().filter(|r| !r.is_pair()).count() >= 2 {
        match make::fig_fragments(&runs, &res.join("fragments.png")) {
            Ok(l) => {
                for x in l {
                    laws.push(format!("{} ∝ Ad^{:.3} ({} runs)", x.quantity, x.exponent, x.points));
                }
                o.figs.push(Figure { title: "Fragments and fragment size against Ad".into(), path: res.join("fragments.png") });
            }
            Err(e) => o.notes.push(format!("fragments: {e}")),
        }
    }
    // Per-run figures.
    let wanted = |id: &str| {
        let f = &study.config.postproc.figures_for;
        f.is_empty() || f.iter().any(|p| crate::config::matches(p, id))
    };
    let mut rotation = Vec::new();
    for r in runs.iter().filter(|r| wanted(&r.name())) {
        let id = r.name();
        let d = res.join(&id);
        std::fs::create_dir_all(&d).map_err(|e| format!("{}: cannot create ({e})", d.display()))?;
        let last = r.last_snapshot().time;
        o.attempt(format!("{id}: Rg and c_agg"), d.join("rg.png"), make::fig_rg(r, &d.join("rg.png")));
        o.attempt(format!("{id}: mean |v| and |w|"), d.join("velocities.png"), make::fig_velocities(r, &d.join("velocities.png")));
        o.attempt(format!("{id}: second moments and rotation rate"), d.join("moments.png"), make::fig_moments(r, &d.join("moments.png")));
        o.attempt(format!("{id}: particles by origin, t = {last:.1}"), d.join("scatter_origin.png"), make::fig_scatter(r, last, ColorBy::Origin, &d.join("scatter_origin.png")));
        o.attempt(format!("{id}: particles by |w|, t = {last:.1}"), d.join("scatter_slip.png"), make::fig_scatter(r, last, ColorBy::Slip, &d.join("scatter_slip.png")));
        o.attempt(format!("{id}: particles by compressive force, t = {last:.1}"), d.join("scatter_force.png"), make::fig_scatter(r, last, ColorBy::Force, &d.join("scatter_force.png")));
        if r.is_pair() {
            o.attempt(format!("{id}: contact between the agglomerates"), d.join("contacts.png"), make::fig_contacts(r, &d.join("contacts.png")));
        }
        if !r.file.field_files.is_empty() {
            o.attempt(format!("{id}: u_rel and u(y), t = {last:.1}"), d.join("flow.png"), make::fig_flow(r, last, &d.join("flow.png")));
            match postproc::fields::export(r, last, &d) {
                Ok(e) => o.notes.push(format!("{id}: ParaView files {}", e.files.iter().filter(|f| f.extension().is_some_and(|x| x == "xmf")).map(|f| rel(&study.out, f)).collect::<Vec<_>>().join(", "))),
                Err(e) => o.notes.push(format!("{id}: fields not exported ({e})")),
            }
        }
        if let Some(s) = runs::rotation_summary(r, last / 3.0, last) {
            let labelled = runs::labelled_rotation(r).map_or("– | –".to_string(), |l| format!("{:.4} ± {:.4} ({} particles) | {:.3}", l.frequency, l.frequency_err, l.particles, l.ratio));
            rotation.push(format!("| {id} | {:.1}–{:.1} | {:.5} ± {:.5} | {:.3} | {labelled} |", s.from, s.to, s.omega_z, s.omega_z_err, s.ratio));
        }
    }
    // The comparison with the study's published results.
    let comparison = match &study.reference {
        Some((path, reference)) => {
            let c = postproc::compare::compare_runs(reference, &runs);
            for (name, text) in &c.files() {
                w(name, text)?;
            }
            Some((path.clone(), c.markdown()))
        }
        None => None,
    };
    let report = write_report(study, &rows, &single, &pair, &o.figs, &o.notes, &laws, &rotation, &missing, wall, comparison, &probabilities)?;
    Ok(report)
}

fn timing(study: &Study, id: &str) -> Option<f64> {
    let t = std::fs::read_to_string(study.out.join("cases").join(id).join("timing.json")).ok()?;
    // The total over the processes that ran the case (older files: this one's).
    let v = serde_json::from_str::<serde_json::Value>(&t).ok()?;
    v.get("total_wall_seconds").or_else(|| v.get("wall_seconds"))?.as_f64()
}

#[allow(clippy::too_many_arguments)]
fn write_report(
    study: &Study,
    rows: &[CaseRow],
    single: &str,
    pair: &str,
    figs: &[Figure],
    notes: &[String],
    laws: &[String],
    rotation: &[String],
    missing: &[&str],
    wall: Option<f64>,
    comparison: Option<(PathBuf, String)>,
    probabilities: &str,
) -> Result<PathBuf, String> {
    let mut md = String::new();
    let _ = writeln!(md, "# agglo study report: {}\n", study.config.name);
    let _ = writeln!(md, "agglo {}, git revision {}; report written {}.\n", env!("CARGO_PKG_VERSION"), env!("AGGLO_GIT_REV"), run_control::lock::utc_now());
    let _ = writeln!(md, "Config `{}`; case table `{}`; {} case(s) selected, {} finished.", study.path.display(), study.cases_path.display(), study.cases.len(), rows.len());
    if let Some(w) = wall {
        let _ = writeln!(md, "Wall time of this invocation: {w:.1} s.");
    }
    if !missing.is_empty() {
        let _ = writeln!(md, "\n**Not finished (not in the tables):** {}", missing.join(", "));
    }
    let _ = writeln!(md, "\n## Results\n");
    if single.lines().count() > 1 {
        let _ = writeln!(md, "### Single agglomerates\n\n{}", runs::csv_to_markdown(single));
    }
    if pair.lines().count() > 1 {
        let _ = writeln!(md, "### Colliding pairs\n\n{}", runs::csv_to_markdown(pair));
    }
    for l in laws {
        let _ = writeln!(md, "- {l}");
    }
    if !rotation.is_empty() {
        let _ = writeln!(
            md,
            "\n### Rotation rate of the largest agglomerate\n\nTwo measures (docs/methods.md §5): the rigid-body fit `I Ω = L` averaged over the last two thirds of each run, and, as the study measured it, the rotation frequency f of the particles of the first snapshot's largest agglomerate about their centroid over the whole run (unwrapped angle in the x-y plane; the fluid element's f = (S/2)/2π).\n\n| case | t window | Ω_z (mean ± s.e.) | Ω_z / (−S/2) | f (mean ± s.e. over particles) | f / ((S/2)/2π) |\n|---|---|---|---|---|---|"
        );
        for r in rotation {
            let _ = writeln!(md, "{r}");
        }
    }
    if let Some((path, cmp)) = &comparison {
        let _ = writeln!(
            md,
            "\n## Comparison with the study\n\nThe study's published results from `{}` (its G2 cases are withheld on purpose, to judge the model blind; the study calls its regime plot \"only a rough indication\"). Outcomes by the rule of docs/methods.md §5 at t_end; sizes largest first. The first_encounter columns classify the state where the two copies, having passed each other, are half the box apart in x (before they can meet each other's periodic image), or at t_end if they never part; \"missed\" when they had not touched by then.\n\n{cmp}",
            path.display()
        );
    }
    md += probabilities;
    let _ = writeln!(md, "\n## Figures\n");
    for f in figs {
        let _ = writeln!(md, "### {}\n\n![{}]({})\n", f.title, f.title, rel(&study.out, &f.path));
    }
    if !notes.is_empty() {
        let _ = writeln!(md, "## Notes\n");
        for n in notes {
            let _ = writeln!(md, "- {n}");
        }
    }
    let _ = writeln!(md, "\n## Wall times\n\n| case | wall time (s) |\n|---|---|");
    for c in &study.cases {
        let _ = writeln!(md, "| {} | {} |", c.id, timing(study, &c.id).map(|t| format!("{t:.1}")).unwrap_or_else(|| "–".into()));
    }
    let _ = writeln!(md, "\n## Parameters and versions\n\nagglo {} (pipeline, shear-collide, postproc, turb-agglom share the workspace version).\n\n```json\n{}\n```", env!("CARGO_PKG_VERSION"), serde_json::to_string_pretty(&study.config).unwrap());
    let md_path = study.out.join("report.md");
    data_schema::atomic::write_text_atomic(&md_path, &md).map_err(|e| format!("{}: {e}", md_path.display()))?;
    let html_path = study.out.join("report.html");
    data_schema::atomic::write_text_atomic(&html_path, &markdown_to_html(&md, &study.config.name)).map_err(|e| format!("{}: {e}", html_path.display()))?;
    Ok(html_path)
}

fn esc(s: &str) -> String {
    s.replace('&', "&amp;").replace('<', "&lt;").replace('>', "&gt;")
}

/// The small Markdown subset the report uses (headings, tables, images,
/// lists, code blocks, paragraphs) as a standalone HTML page.
pub fn markdown_to_html(md: &str, title: &str) -> String {
    let mut h = format!(
        "<!DOCTYPE html>\n<html><head><meta charset=\"utf-8\"><title>{}</title><style>body{{font-family:sans-serif;max-width:1250px;margin:auto}}div.t{{overflow-x:auto;max-width:100%}}table{{border-collapse:collapse}}td,th{{border:1px solid #999;padding:2px 6px;vertical-align:top;max-width:24em;overflow-wrap:break-word}}img{{max-width:100%}}</style></head><body>\n",
        esc(title)
    );
    let mut in_code = false;
    let mut in_table = false;
    let mut in_list = false;
    for line in md.lines() {
        if line.starts_with("```") {
            h += if in_code { "</pre>\n" } else { "<pre>" };
            in_code = !in_code;
            continue;
        }
        if in_code {
            h += &format!("{}\n", esc(line));
            continue;
        }
        if in_table && !line.starts_with('|') {
            h += "</table></div>\n";
            in_table = false;
        }
        if in_list && !line.starts_with("- ") {
            h += "</ul>\n";
            in_list = false;
        }
        if let Some(t) = line.strip_prefix("### ") {
            h += &format!("<h3>{}</h3>\n", esc(t));
        } else if let Some(t) = line.strip_prefix("## ") {
            h += &format!("<h2>{}</h2>\n", esc(t));
        } else if let Some(t) = line.strip_prefix("# ") {
            h += &format!("<h1>{}</h1>\n", esc(t));
        } else if line.starts_with("|---") {
            continue;
        } else if line.starts_with('|') {
            if !in_table {
                h += "<div class=\"t\"><table>\n";
                in_table = true;
            }
            let cells: Vec<&str> = line.trim_matches('|').split('|').map(str::trim).collect();
            // Long column names may wrap at their underscores.
            h += &format!("<tr>{}</tr>\n", cells.iter().map(|c| format!("<td>{}</td>", esc(c).replace('_', "_<wbr>"))).collect::<String>());
        } else if let Some(t) = line.strip_prefix("- ") {
            if !in_list {
                h += "<ul>\n";
                in_list = true;
            }
            h += &format!("<li>{}</li>\n", esc(t));
        } else if let Some(rest) = line.strip_prefix("![") {
            if let Some((alt, src)) = rest.split_once("](") {
                h += &format!("<p><img alt=\"{}\" src=\"{}\"></p>\n", esc(alt), esc(src.trim_end_matches(')')));
            }
        } else if !line.trim().is_empty() {
            h += &format!("<p>{}</p>\n", esc(line).replace("**", ""));
        }
    }
    if in_table {
        h += "</table></div>\n";
    }
    if in_list {
        h += "</ul>\n";
    }
    h + "</body></html>\n"
}
