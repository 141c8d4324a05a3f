//! The figures of docs/methods.md §5 made from runs: one function per figure, used
//! by the `postproc figure` subcommands and by the pipeline's report.
use crate::diag::{self, power_law_fit};
use crate::figures::{self, Coloring, Fit, Panel, Plane, PointGroup, Series};
use crate::outcome::Outcome;
use crate::runs::{snapshot_diagnostics, PostError, Run, SnapshotDiag};
use data_schema::AgglomerateRow;
use std::path::{Path, PathBuf};

fn out_err(path: &Path) -> impl Fn(Box<dyn std::error::Error>) -> PostError + '_ {
    move |e| PostError::Output(format!("{}: cannot draw ({e})", path.display()))
}

/// The time series of the k-th largest agglomerate (rank 0 = largest) of
/// the quantity `value`, from the run's per-agglomerate series.
pub fn ranked_series(run: &Run, value: fn(&AgglomerateRow) -> f64, rank: usize) -> Vec<(f64, f64)> {
    let rows = &run.file.agglomerates;
    let mut out = Vec::new();
    let mut i = 0;
    while i < rows.len() {
        let t = rows[i].time;
        let mut j = i;
        while j < rows.len() && rows[j].time == t {
            j += 1;
        }
        let mut at: Vec<&AgglomerateRow> = rows[i..j].iter().filter(|r| r.n >= 2.0).collect();
        at.sort_by(|a, b| b.n.total_cmp(&a.n));
        if let Some(r) = at.get(rank) {
            out.push((t, value(r)));
        }
        i = j;
    }
    out
}

fn ranks(run: &Run) -> usize {
    if run.is_pair() {
        2
    } else {
        1
    }
}

fn rank_name(k: usize) -> &'static str {
    ["largest", "second largest"][k.min(1)]
}

/// Rg(t) with c_agg(t).
pub fn fig_rg(run: &Run, out: &Path) -> Result<(), PostError> {
    let mut rg = Vec::new();
    let mut c = Vec::new();
    for k in 0..ranks(run) {
        let r = ranked_series(run, |r| r.rg, k);
        let n = ranked_series(run, |r| r.n, k);
        c.push(Series { name: rank_name(k).into(), points: r.iter().zip(&n).map(|(a, b)| (a.0, diag::c_agg(b.1, run.d, a.1))).collect(), markers: false });
        rg.push(Series { name: rank_name(k).into(), points: r.iter().map(|p| (p.0, p.1 / run.d)).collect(), markers: false });
    }
    let panels = [Panel { y_label: "Rg / d".into(), series: rg }, Panel { y_label: "c_agg".into(), series: c }];
    figures::line_panels(out, &format!("{}: radius of gyration and concentration", run.name()), "t", &panels).map_err(out_err(out))
}

/// Mean |v| and |w| against time.
pub fn fig_velocities(run: &Run, out: &Path) -> Result<(), PostError> {
    let mut s = Vec::new();
    for k in 0..ranks(run) {
        s.push(Series { name: format!("mean |v|, {}", rank_name(k)), points: ranked_series(run, |r| r.mean_v, k), markers: false });
        s.push(Series { name: format!("mean |w|, {}", rank_name(k)), points: ranked_series(run, |r| r.mean_w, k), markers: false });
    }
    figures::line_panels(out, &format!("{}: particle velocity and slip (w = v − u)", run.name()), "t", &[Panel { y_label: "velocity".into(), series: s }]).map_err(out_err(out))
}

/// Per-snapshot diagnostics of the largest agglomerate.
pub fn largest_over_time(run: &Run) -> Vec<SnapshotDiag> {
    run.file.snapshots.iter().filter_map(|s| snapshot_diagnostics(s, run.d).into_iter().next()).collect()
}

/// Second-moment measures (coordination, |w|, relative rotation rate) of
/// the largest agglomerate against time, and its rotation rate against S/2.
pub fn fig_moments(run: &Run, out: &Path) -> Result<(), PostError> {
    if run.last_snapshot().slip.is_empty() {
        return Err(PostError::Input(format!("{}: snapshots without slip/coordination (schema version 1): second moments need version 2", run.path.display())));
    }
    let d = largest_over_time(run);
    let pick = |f: fn(&SnapshotDiag) -> f64| d.iter().map(|x| (x.time, f(x))).collect::<Vec<_>>();
    let m = vec![
        Series { name: "μ(coordination)".into(), points: pick(|x| x.mu_coordination), markers: true },
        Series { name: "μ(|w|)".into(), points: pick(|x| x.mu_w), markers: true },
        Series { name: "μ(relative rotation rate)".into(), points: pick(|x| x.mu_rotation), markers: true },
    ];
    let fluid = -0.5 * run.file.info.shear_rate;
    let rot = vec![
        Series { name: "Ω_z of the largest agglomerate".into(), points: d.iter().filter_map(|x| x.rotation.map(|r| (x.time, r.omega[2]))).collect(), markers: true },
        Series { name: "fluid element −S/2".into(), points: d.iter().map(|x| (x.time, fluid)).collect(), markers: false },
    ];
    figures::line_panels(
        out,
        &format!("{}: second-moment measures and rotation rate", run.name()),
        "t",
        &[Panel { y_label: "second moment μ".into(), series: m }, Panel { y_label: "rotation rate".into(), series: rot }],
    )
    .map_err(out_err(out))
}

/// Cross-origin touching pairs and compressive force against time (pairs).
pub fn fig_contacts(run: &Run, out: &Path) -> Result<(), PostError> {
    if !run.is_pair() || run.file.pair.is_empty() {
        return Err(PostError::Input(format!("{}: not a pair run (no /timeseries/pair rows)", run.path.display())));
    }
    let p = &run.file.pair;
    let panels = [
        Panel { y_label: "touching pairs of different origin".into(), series: vec![Series { name: "cross-origin pairs".into(), points: p.iter().map(|r| (r.time, r.cross_pairs)).collect(), markers: false }] },
        Panel { y_label: "compressive force".into(), series: vec![Series { name: "between the origins".into(), points: p.iter().map(|r| (r.time, r.compressive_force)).collect(), markers: false }] },
    ];
    figures::line_panels(out, &format!("{}: contact between the two agglomerates", run.name()), "t", &panels).map_err(out_err(out))
}

/// Colouring of particle scatter plots.
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum ColorBy {
    Origin,
    /// |w|, the slip speed.
    Slip,
    Force,
}

/// Projected particle views at the snapshot nearest `t`.
pub fn fig_scatter(run: &Run, t: f64, by: ColorBy, out: &Path) -> Result<(), PostError> {
    let s = run.snapshot_near(t);
    let slip: Vec<f64> = s.slip.iter().map(diag::norm3).collect();
    let coloring = match by {
        ColorBy::Origin => Coloring::Category(&s.origin),
        ColorBy::Slip => {
            if s.slip.is_empty() {
                return Err(PostError::Input(format!("{}: snapshots without slip (schema version 1)", run.path.display())));
            }
            Coloring::Value("|w|", &slip)
        }
        ColorBy::Force => Coloring::Value("compressive force", &s.compressive_force),
    };
    let what = match by {
        ColorBy::Origin => "origin",
        ColorBy::Slip => "|w|",
        ColorBy::Force => "compressive force",
    };
    figures::particle_views(out, &format!("{}: particles at t = {:.2}, coloured by {what}", run.name(), s.time), &s.position, &coloring).map_err(out_err(out))
}

/// u_rel in the x–y plane through the largest agglomerate's centroid, and
/// u(y) through the centroid against the ambient line u = S y.
pub fn fig_flow(run: &Run, t: f64, out: &Path) -> Result<(), PostError> {
    let fs = crate::fields::field_near(run, t)?;
    let (g, u_rel) = crate::fields::read_vector(&fs.h5, "u_rel")?;
    let (_, u) = crate::fields::read_vector(&fs.h5, "u")?;
    let s = run.snapshot_near(fs.time);
    let largest = snapshot_diagnostics(s, run.d).into_iter().next();
    let centre = largest.as_ref().map_or([0.0; 3], |l| l.centroid);
    let [nx, ny, nz] = g.n;
    let node = |x: f64, k: usize, n: usize| (((x - g.origin[k]) / g.spacing[k]).round().max(0.0) as usize).min(n - 1);
    let (ixc, izc) = (node(centre[0], 0, nx), node(centre[2], 2, nz));
    let idx = |ix: usize, iy: usize, iz: usize| (ix * ny + iy) * nz + iz;
    let plane_vals: Vec<f64> = (0..nx).flat_map(|ix| (0..ny).map(move |iy| (ix, iy))).map(|(ix, iy)| u_rel[idx(ix, iy, izc)][0]).collect();
    let plane = Plane { nx, ny, x0: g.origin[0], y0: g.origin[1], hx: g.spacing[0], hy: g.spacing[1], values: &plane_vals };
    let z_c = g.origin[2] + g.spacing[2] * izc as f64;
    let near: Vec<(f64, f64)> = s.position.iter().filter(|p| (p[2] - z_c).abs() < 0.1).map(|p| (p[0], p[1])).collect();
    let yv = |iy: usize| g.origin[1] + g.spacing[1] * iy as f64;
    // The profile is drawn over the agglomerate's neighbourhood, where it
    // departs from the ambient line (over the whole gap the departure is
    // too small to see).
    let half = (4.0 * largest.as_ref().map_or(0.1, |l| l.rg)).max(0.5);
    let window: Vec<usize> = (0..ny).filter(|&iy| (yv(iy) - centre[1]).abs() <= half).collect();
    let profile: Vec<(f64, f64)> = window.iter().map(|&iy| (u[idx(ixc, iy, izc)][0], yv(iy))).collect();
    let sr = run.file.info.shear_rate;
    let reference: Vec<(f64, f64)> = window.iter().map(|&iy| (sr * yv(iy), yv(iy))).collect();
    figures::plane_and_profile(
        out,
        &format!("{}: u_rel (x component) at z = {z_c:.2}, t = {:.2}; u(y) at x = {:.2}", run.name(), fs.time, g.origin[0] + g.spacing[0] * ixc as f64),
        &plane,
        "u_rel,x",
        &near,
        &profile,
        &reference,
        "u",
    )
    .map_err(out_err(out))
}

/// A fitted power law and the points it used.
#[derive(Clone, Debug, serde::Serialize)]
pub struct PowerLaw {
    pub quantity: String,
    pub exponent: f64,
    pub prefactor: f64,
    pub points: usize,
}

/// Fragments and mean fragment size against Ad over single runs, with
/// fitted power laws (returned, and printed in the legend).
pub fn fig_fragments(runs: &[Run], out: &Path) -> Result<Vec<PowerLaw>, PostError> {
    let singles: Vec<&Run> = runs.iter().filter(|r| !r.is_pair()).collect();
    if singles.is_empty() {
        return Err(PostError::Input("no single-agglomerate runs among the inputs".into()));
    }
    let mut count = Vec::new();
    let mut size = Vec::new();
    for r in &singles {
        let c = r.classify();
        let sizes = c.sizes();
        count.push((r.file.info.ad, sizes.len() as f64));
        let mean = if sizes.is_empty() { f64::NAN } else { sizes.iter().sum::<usize>() as f64 / sizes.len() as f64 };
        size.push((r.file.info.ad, mean));
    }
    let mut fits = Vec::new();
    let mut laws = Vec::new();
    for (name, pts) in [("fragments", &count), ("mean fragment size", &size)] {
        let (x, y): (Vec<f64>, Vec<f64>) = pts.iter().cloned().unzip();
        if let Some((p, k, n)) = power_law_fit(&x, &y) {
            fits.push(Fit { label: format!("{name} ∝ Ad^{p:.3}"), p, k });
            laws.push(PowerLaw { quantity: name.into(), exponent: p, prefactor: k, points: n });
        }
    }
    let groups = vec![
        PointGroup { name: "number of fragments".into(), points: count, marker: 0 },
        PointGroup { name: "mean fragment size N".into(), points: size, marker: 1 },
    ];
    figures::scatter(out, "Fragmentation of single agglomerates against Ad", "Ad", "fragments / fragment size", &groups, &fits, true, true).map_err(out_err(out))?;
    Ok(laws)
}

/// Regime map: outcome over Ad × D_a/Rg0 for pair runs (filled); with a
/// reference, the study's published outcome of each run's case as a hollow
/// marker of the same shape and colour around it.
pub fn fig_regime(runs: &[Run], reference: Option<&crate::compare::Reference>, out: &Path) -> Result<(), PostError> {
    let pairs: Vec<&Run> = runs.iter().filter(|r| r.is_pair()).collect();
    if pairs.is_empty() {
        return Err(PostError::Input("no pair runs among the inputs".into()));
    }
    let kinds = [Outcome::Merger, Outcome::Bounce, Outcome::Fragmentation];
    let mut groups: Vec<PointGroup> = kinds
        .iter()
        .enumerate()
        .map(|(k, o)| PointGroup {
            name: o.as_str().into(),
            points: pairs.iter().filter(|r| r.classify().outcome == Some(*o)).map(|r| (r.file.info.ad, r.file.info.da_over_rg0)).collect(),
            marker: k,
        })
        .collect();
    if let Some(reference) = reference {
        let published = |r: &Run| reference.pair_outcomes.get(&r.name()).and_then(|(l, _)| crate::compare::outcome_of_letter(l));
        for (k, o) in kinds.iter().enumerate() {
            let points: Vec<(f64, f64)> = pairs.iter().filter(|r| published(r) == Some(*o)).map(|r| (r.file.info.ad, r.file.info.da_over_rg0)).collect();
            if !points.is_empty() {
                groups.push(PointGroup { name: format!("{} (study)", o.as_str()), points, marker: 4 + k });
            }
        }
    }
    figures::scatter(out, "Collision outcome: regime map", "Ad", "D_a / Rg0", &groups, &[], true, false).map_err(out_err(out))
}

/// The study's outcome of each collision class (the case its runs were
/// expanded from) as hollow markers: merger, bounce, fragmentation.
fn study_overlay(cells: &[crate::ensemble::Cell], reference: Option<&crate::compare::Reference>) -> Vec<PointGroup> {
    let Some(reference) = reference else { return Vec::new() };
    ["M", "B", "F"]
        .iter()
        .zip(crate::ensemble::OUTCOMES)
        .enumerate()
        .filter_map(|(k, (letter, name))| {
            let points: Vec<(f64, f64)> = cells.iter().filter(|c| crate::ensemble::published(c, reference) == *letter).map(|c| (c.ad, c.da_over_rg0)).collect();
            (!points.is_empty()).then(|| PointGroup { name: format!("{name} (the study, one run)"), points, marker: 4 + k })
        })
        .collect()
}

/// The class's name on a map: its run counts, with the agglomerate when
/// the map holds more than one.
fn map_label(c: &crate::ensemble::Cell, k: usize, n: usize, several: bool) -> String {
    if several {
        format!("{} {k}/{n}", c.agglomerate)
    } else {
        format!("{k}/{n}")
    }
}

/// The regime map of an ensemble: each collision class (agglomerate, Ad,
/// D_a/Rg0) of the summaries coloured by P(merger), labelled with its
/// mergers over its runs, and the study's outcomes overlaid.
pub fn fig_ensemble(summaries: &[crate::summary::CaseSummary], reference: Option<&crate::compare::Reference>, out: &Path) -> Result<(), PostError> {
    let cells = crate::ensemble::cells(summaries);
    if cells.is_empty() {
        return Err(PostError::Input("no pair run with an outcome among the summaries".into()));
    }
    let several = cells.iter().any(|c| c.agglomerate != cells[0].agglomerate);
    let map: Vec<figures::MapCell> = cells.iter().map(|c| figures::MapCell { x: c.ad, y: c.da_over_rg0, p: c.fraction(0).0, label: map_label(c, c.counts[0], c.runs(), several) }).collect();
    figures::probability_map(out, "Outcome probability: P(merger), mergers / runs", "Ad", "D_a / Rg0", "P(merger)", &map, &study_overlay(&cells, reference)).map_err(out_err(out))
}

/// Where the effective spheres are wrong (docs/methods.md §5.5): each
/// collision class coloured by the fraction of its runs whose CFD-DEM
/// outcome the effective spheres predict (surface energy scaled by
/// `factor`), labelled with that count, and the study's outcomes overlaid.
pub fn fig_effective(summaries: &[crate::summary::CaseSummary], reference: Option<&crate::compare::Reference>, factor: f64, out: &Path) -> Result<(), PostError> {
    let classes = crate::effective::by_class(summaries, factor);
    if classes.is_empty() {
        return Err(PostError::Input("no pair summary with an effective-sphere prediction (summaries of pairs of one agglomerate made by this build keep one)".into()));
    }
    let several = classes.iter().any(|c| c.cell.agglomerate != classes[0].cell.agglomerate);
    let map: Vec<figures::MapCell> = classes.iter().map(|c| figures::MapCell { x: c.cell.ad, y: c.cell.da_over_rg0, p: c.agree as f64 / c.runs as f64, label: map_label(&c.cell, c.agree, c.runs, several) }).collect();
    let cells: Vec<crate::ensemble::Cell> = classes.iter().map(|c| c.cell.clone()).collect();
    figures::probability_map(out, "Effective spheres: runs whose CFD-DEM outcome they predict", "Ad", "D_a / Rg0", "fraction agreeing", &map, &study_overlay(&cells, reference)).map_err(out_err(out))
}

/// Captured particles against the agglomerate size N0 for pair runs.
pub fn fig_captured(runs: &[Run], out: &Path) -> Result<(), PostError> {
    let pairs: Vec<&Run> = runs.iter().filter(|r| r.is_pair()).collect();
    if pairs.is_empty() {
        return Err(PostError::Input("no pair runs among the inputs".into()));
    }
    let groups: Vec<PointGroup> = [Outcome::Bounce, Outcome::Fragmentation]
        .iter()
        .enumerate()
        .map(|(k, o)| PointGroup {
            name: format!("{} (total of both origins)", o.as_str()),
            points: pairs
                .iter()
                .filter_map(|r| {
                    let c = r.classify();
                    (c.outcome == Some(*o)).then(|| (r.n0 as f64, c.captured.map(|v| v.iter().map(|x| x.count).sum::<usize>()).unwrap_or(0) as f64))
                })
                .collect(),
            marker: k + 1,
        })
        .collect();
    figures::scatter(out, "Particles captured by the other agglomerate", "N0", "captured particles", &groups, &[], false, false).map_err(out_err(out))
}

/// (N, Rg/r) of one agglomerate file, or the rows of a CSV table with
/// columns `N` and `Rg_over_r` (stage 1 writes such a table).
pub fn fractal_points(input: &Path) -> Result<Vec<(f64, f64)>, PostError> {
    if input.extension().is_some_and(|e| e == "csv") {
        let text = std::fs::read_to_string(input).map_err(|e| PostError::Input(format!("{}: cannot read ({e})", input.display())))?;
        let mut lines = text.lines();
        let head: Vec<&str> = lines.next().unwrap_or("").split(',').map(str::trim).collect();
        let find = |c: &str| head.iter().position(|h| *h == c).ok_or_else(|| PostError::Input(format!("{}: header: missing column \"{c}\" (found {head:?})", input.display())));
        let (cn, cr) = (find("N")?, find("Rg_over_r")?);
        let mut out = Vec::new();
        for (k, l) in lines.enumerate().filter(|(_, l)| !l.trim().is_empty()) {
            let f: Vec<&str> = l.split(',').collect();
            let num = |c: usize| -> Result<f64, PostError> {
                f.get(c).and_then(|s| s.trim().parse::<f64>().ok()).filter(|v| v.is_finite()).ok_or_else(|| PostError::Input(format!("{}: line {}: column {c} is not a number", input.display(), k + 2)))
            };
            out.push((num(cr)?, num(cn)?));
        }
        return Ok(out);
    }
    let a = data_schema::AgglomerateFile::read(input).map_err(|e| PostError::Input(e.to_string()))?;
    let r = a.radius.iter().sum::<f64>() / a.radius.len() as f64;
    Ok(vec![(diag::radius_of_gyration(&a.position) / r, a.len() as f64)])
}

/// Fractal fit N = k_f (Rg/r)^d_f over inputs with N ≥ `min_n`.
pub fn fig_fractal(inputs: &[PathBuf], min_n: f64, out: &Path) -> Result<Option<PowerLaw>, PostError> {
    let mut pts = Vec::new();
    for i in inputs {
        pts.extend(fractal_points(i)?);
    }
    let used: Vec<(f64, f64)> = pts.iter().cloned().filter(|p| p.1 >= min_n).collect();
    let (x, y): (Vec<f64>, Vec<f64>) = used.iter().cloned().unzip();
    let fit = power_law_fit(&x, &y);
    let fits: Vec<Fit> = fit.iter().map(|&(p, k, _)| Fit { label: format!("N = {k:.3} (Rg/r)^{p:.3}"), p, k }).collect();
    let groups = vec![PointGroup { name: format!("agglomerates (N ≥ {min_n})"), points: used, marker: 0 }];
    figures::scatter(out, "Fractal fit", "Rg / r", "N", &groups, &fits, true, true).map_err(out_err(out))?;
    Ok(fit.map(|(p, k, n)| PowerLaw { quantity: "N vs Rg/r".into(), exponent: p, prefactor: k, points: n }))
}
