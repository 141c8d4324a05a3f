//! Loading run files and deriving the per-run quantities of docs/methods.md §5:
//! initial size and Rg, final classification, snapshot diagnostics and the
//! rotation rate; the study's two tables.
use crate::diag::{self, Rotation};
use crate::outcome::{classify, composition, members_by_label, Classification, SATELLITE_LIMIT};
use data_schema::{ParticleSnapshot, RunFile, RunKind};
use serde::Serialize;
use std::path::{Path, PathBuf};

/// A problem with the runs asked for (exit status 2 for input, 1 otherwise).
#[derive(Debug)]
pub enum PostError {
    /// Bad arguments or unreadable/incomplete input.
    Input(String),
    /// Failure while writing outputs.
    Output(String),
}

impl std::fmt::Display for PostError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            PostError::Input(s) | PostError::Output(s) => write!(f, "{s}"),
        }
    }
}

/// A run file with what postproc derives from it.
pub struct Run {
    pub path: PathBuf,
    pub file: RunFile,
    /// Particle diameter.
    pub d: f64,
    /// Particles per origin at the first snapshot (N0 for each copy).
    pub n0: usize,
    /// Radius of gyration of one copy at t = 0 (first time-series rows).
    pub rg0: f64,
}

impl Run {
    /// Read a run; an unfinished run is refused unless `allow_unfinished`.
    pub fn load(path: &Path, allow_unfinished: bool) -> Result<Self, PostError> {
        let file = RunFile::read(path).map_err(|e| PostError::Input(e.to_string()))?;
        let last_t = file.snapshots.last().map(|s| s.time).unwrap_or(f64::NAN);
        if !file.finished && !allow_unfinished {
            return Err(PostError::Input(format!(
                "{}: the run did not finish (it reached t = {last_t:.3} of t_end = {}); resume it, or pass --allow-unfinished to process what is there",
                path.display(),
                file.info.t_end
            )));
        }
        let Some(first) = file.snapshots.first() else {
            return Err(PostError::Input(format!("{}: /snapshots: the run holds no particle snapshot", path.display())));
        };
        let d = match (file.info.particle_radius, first.radius.first()) {
            (Some(r), _) => 2.0 * r,
            (None, Some(r)) => 2.0 * r,
            (None, None) => {
                return Err(PostError::Input(format!(
                    "{}: a version-1 run file without particle radii; postproc needs schema version 2 (rerun with this build)",
                    path.display()
                )))
            }
        };
        let n0 = first.origin.iter().filter(|&&o| o == 0).count();
        let t0 = file.agglomerates.first().map(|r| r.time).unwrap_or(0.0);
        let rgs: Vec<f64> = file.agglomerates.iter().take_while(|r| r.time == t0).map(|r| r.rg).collect();
        let rg0 = if rgs.is_empty() { f64::NAN } else { rgs.iter().sum::<f64>() / rgs.len() as f64 };
        Ok(Run { path: path.to_path_buf(), file, d, n0, rg0 })
    }

    pub fn is_pair(&self) -> bool {
        self.file.info.kind == RunKind::Pair
    }

    /// Pair runs: the intervals over which the two were one agglomerate
    /// ([`merged_intervals`]); empty for single runs.
    pub fn merged(&self) -> Vec<[f64; 2]> {
        if self.is_pair() {
            merged_intervals(&self.file.global)
        } else {
            Vec::new()
        }
    }

    /// Pair runs: the first encounter ([`crate::encounter`]); None for single runs.
    pub fn first_encounter(&self) -> Option<crate::encounter::FirstEncounter> {
        self.is_pair().then(|| crate::encounter::first_encounter(&self.file.snapshots, &self.file.pair)).flatten()
    }

    pub fn last_snapshot(&self) -> &ParticleSnapshot {
        self.file.snapshots.last().expect("checked at load")
    }

    /// Classification of the last snapshot.
    pub fn classify(&self) -> Classification {
        let s = self.last_snapshot();
        classify(&s.origin, &s.agglomerate, self.is_pair(), SATELLITE_LIMIT)
    }

    /// The snapshot nearest to time `t`.
    pub fn snapshot_near(&self, t: f64) -> &ParticleSnapshot {
        self.file.snapshots.iter().min_by(|a, b| (a.time - t).abs().total_cmp(&(b.time - t).abs())).expect("checked at load")
    }

    /// Display name: the case id, or the run's folder name.
    pub fn name(&self) -> String {
        if !self.file.info.case.is_empty() {
            return self.file.info.case.clone();
        }
        self.path.parent().and_then(|p| p.file_name()).map(|s| s.to_string_lossy().into_owned()).unwrap_or_else(|| self.path.display().to_string())
    }
}

/// Diagnostics of one agglomerate in one snapshot (docs/methods.md §5).
#[derive(Clone, Debug, Serialize)]
pub struct SnapshotDiag {
    pub time: f64,
    pub label: i64,
    pub n: usize,
    /// Majority origin (−1 on a tie).
    pub home: i64,
    /// Centroid (unwrapped across the periodic sides).
    pub centroid: [f64; 3],
    pub rg: f64,
    pub c_agg: f64,
    pub coordination: f64,
    pub mean_v: f64,
    pub mean_w: f64,
    pub mu_coordination: f64,
    pub mu_w: f64,
    pub mu_rotation: f64,
    pub rotation: Option<Rotation>,
}

/// Diagnostics of every agglomerate (≥ 2 particles) of a snapshot, largest
/// first. Quantities that need v2 data (slip, coordination) are NaN in a
/// version-1 file.
pub fn snapshot_diagnostics(s: &ParticleSnapshot, d: f64) -> Vec<SnapshotDiag> {
    let groups = members_by_label(&s.agglomerate);
    let have_v2 = !s.slip.is_empty() && !s.coordination.is_empty();
    let mut out: Vec<SnapshotDiag> = groups
        .into_iter()
        .filter(|(_, m)| m.len() >= 2)
        .map(|(label, m)| {
            let pos = diag::unwrap(&m.iter().map(|&i| s.position[i]).collect::<Vec<_>>());
            let vel: Vec<[f64; 3]> = m.iter().map(|&i| s.velocity[i]).collect();
            let n = m.len();
            let rg = diag::radius_of_gyration(&pos);
            let mean_v = vel.iter().map(diag::norm3).sum::<f64>() / n as f64;
            let home = composition(&s.origin, &m).1.map_or(-1, |o| o as i64);
            let (coordination, mean_w, mu_c, mu_w, mu_r) = if have_v2 {
                let coord: Vec<f64> = m.iter().map(|&i| s.coordination[i] as f64).collect();
                let slip: Vec<[f64; 3]> = m.iter().map(|&i| s.slip[i]).collect();
                let wmag: Vec<f64> = slip.iter().map(diag::norm3).collect();
                let rot = diag::relative_rotation_rate(&pos, &slip);
                (
                    coord.iter().sum::<f64>() / n as f64,
                    wmag.iter().sum::<f64>() / n as f64,
                    diag::second_moment(&pos, &coord),
                    diag::second_moment(&pos, &wmag),
                    diag::second_moment(&pos, &rot),
                )
            } else {
                (f64::NAN, f64::NAN, f64::NAN, f64::NAN, f64::NAN)
            };
            SnapshotDiag {
                time: s.time,
                label,
                n,
                home,
                centroid: diag::centroid(&pos),
                rg,
                c_agg: diag::c_agg(n as f64, d, rg),
                coordination,
                mean_v,
                mean_w,
                mu_coordination: mu_c,
                mu_w,
                mu_rotation: mu_r,
                rotation: diag::rigid_rotation(&pos, &vel),
            }
        })
        .collect();
    out.sort_by(|a, b| b.n.cmp(&a.n).then(a.label.cmp(&b.label)));
    out
}

/// Rotation rate of the largest agglomerate over a time window.
#[derive(Clone, Debug, Serialize)]
pub struct RotationSummary {
    pub from: f64,
    pub to: f64,
    pub snapshots: usize,
    /// Mean Ω_z and its standard error over the snapshots in the window.
    pub omega_z: f64,
    pub omega_z_err: f64,
    /// The ambient fluid element's rate, −S/2.
    pub fluid_rate: f64,
    /// Ω_z / (−S/2).
    pub ratio: f64,
}

/// Ω_z of the largest agglomerate, averaged over snapshots with `from ≤ t ≤ to`.
pub fn rotation_summary(run: &Run, from: f64, to: f64) -> Option<RotationSummary> {
    let mut w = Vec::new();
    for s in run.file.snapshots.iter().filter(|s| s.time >= from - 1e-12 && s.time <= to + 1e-12) {
        if let Some(r) = snapshot_diagnostics(s, run.d).first().and_then(|g| g.rotation) {
            w.push(r.omega[2]);
        }
    }
    if w.is_empty() {
        return None;
    }
    let (m, e) = diag::mean_and_error(&w);
    let fluid = -0.5 * run.file.info.shear_rate;
    Some(RotationSummary { from, to, snapshots: w.len(), omega_z: m, omega_z_err: e, fluid_rate: fluid, ratio: m / fluid })
}

/// The study's rotation measure (docs/methods.md §5): the particles of the
/// largest agglomerate of the first snapshot, followed over every snapshot.
#[derive(Clone, Debug, Serialize)]
pub struct LabelledRotation {
    /// Rotation frequency (clockwise positive) and its standard error over the particles.
    pub frequency: f64,
    pub frequency_err: f64,
    /// Particles used.
    pub particles: usize,
    /// The fluid element's frequency (S/2)/2π.
    pub fluid_frequency: f64,
    /// frequency / fluid_frequency.
    pub ratio: f64,
}

/// [`diag::rotation_frequency`] of the first snapshot's largest agglomerate over the whole run.
pub fn labelled_rotation(run: &Run) -> Option<LabelledRotation> {
    let first = run.file.snapshots.first()?;
    let members = members_by_label(&first.agglomerate).into_values().max_by_key(|m| m.len())?;
    let times: Vec<f64> = run.file.snapshots.iter().map(|s| s.time).collect();
    let frames: Vec<Vec<[f64; 3]>> = run.file.snapshots.iter().map(|s| members.iter().map(|&i| s.position[i]).collect()).collect();
    let (f, e, used) = diag::rotation_frequency(&times, &frames)?;
    let fluid = 0.5 * run.file.info.shear_rate / (2.0 * std::f64::consts::PI);
    Some(LabelledRotation { frequency: f, frequency_err: e, particles: used, fluid_frequency: fluid, ratio: f / fluid })
}

/// One row of a results table.
#[derive(Clone, Debug, Serialize)]
pub struct CaseRow {
    pub case: String,
    pub kind: RunKind,
    pub ad: f64,
    pub n0: usize,
    pub rg0_over_d: f64,
    pub da_over_rg0: f64,
    pub finished: bool,
    pub final_time: f64,
    #[serde(flatten)]
    pub classification: Classification,
    /// Pair runs: the intervals over which the two were one agglomerate
    /// ([`merged_intervals`]); empty for single runs.
    pub merged: Vec<[f64; 2]>,
    /// Pair runs: the first encounter ([`crate::encounter`]); None for single runs.
    pub first_encounter: Option<crate::encounter::FirstEncounter>,
    pub path: String,
}

impl CaseRow {
    pub fn of(run: &Run) -> Self {
        CaseRow {
            case: run.name(),
            kind: run.file.info.kind,
            ad: run.file.info.ad,
            n0: run.n0,
            rg0_over_d: run.rg0 / run.d,
            da_over_rg0: run.file.info.da_over_rg0,
            finished: run.file.finished,
            final_time: run.last_snapshot().time,
            classification: run.classify(),
            merged: run.merged(),
            first_encounter: run.first_encounter(),
            path: run.path.display().to_string(),
        }
    }
}

/// The time intervals `[first, last]` (diagnostic times) over which a
/// pair run was one agglomerate (`/timeseries/global`: agglomerate count
/// 1): when the two joined, parted and joined again — the history behind
/// the outcome at the end (a bounce that parts early can meet the other's
/// periodic image and merge again before `t_end`).
pub fn merged_intervals(global: &[data_schema::GlobalRow]) -> Vec<[f64; 2]> {
    let mut out: Vec<[f64; 2]> = Vec::new();
    let mut open = false;
    for r in global {
        let one = r.agglomerates == 1.0;
        match (one, open) {
            (true, false) => out.push([r.time, r.time]),
            (true, true) => out.last_mut().expect("an interval is open")[1] = r.time,
            _ => {}
        }
        open = one;
    }
    out
}

/// [`merged_intervals`] as text: `5.0-16.1 24.0-30.0` (empty: never one).
pub fn intervals_text(iv: &[[f64; 2]]) -> String {
    iv.iter().map(|[a, b]| format!("{a:.1}-{b:.1}")).collect::<Vec<_>>().join(" ")
}

/// Every `run.h5` below `dir` (sorted).
pub fn find_runs(dir: &Path) -> Result<Vec<PathBuf>, PostError> {
    let mut out = Vec::new();
    let mut stack = vec![dir.to_path_buf()];
    while let Some(d) = stack.pop() {
        let rd = std::fs::read_dir(&d).map_err(|e| PostError::Input(format!("{}: cannot list ({e})", d.display())))?;
        for e in rd.flatten() {
            let p = e.path();
            if p.is_dir() {
                stack.push(p);
            } else if p.file_name().is_some_and(|n| n == "run.h5") {
                out.push(p);
            }
        }
    }
    out.sort();
    Ok(out)
}

/// Case ids such as "A.4", "B.12", "B.1-o2", "B.11-m2-o3" in natural
/// order: each run of digits compares as a number, the text between them
/// as text ("B.1-o2" before "B.10", "B.2" before "B.2-o1").
pub fn case_order(a: &str, b: &str) -> std::cmp::Ordering {
    // (text, number) pairs: the text before each run of digits and its value.
    let key = |s: &str| -> Vec<(String, u64)> {
        let mut out = Vec::new();
        let (mut text, mut digits) = (String::new(), String::new());
        for c in s.chars() {
            if c.is_ascii_digit() {
                digits.push(c);
            } else {
                if !digits.is_empty() {
                    out.push((std::mem::take(&mut text), digits.parse().unwrap_or(u64::MAX)));
                    digits.clear();
                }
                text.push(c);
            }
        }
        if !digits.is_empty() || !text.is_empty() {
            out.push((text, if digits.is_empty() { 0 } else { digits.parse().unwrap_or(u64::MAX) }));
        }
        out
    };
    key(a).cmp(&key(b)).then_with(|| a.cmp(b))
}

/// Load runs given as files or folders (folders are searched for `run.h5`).
pub fn load_all(inputs: &[PathBuf], allow_unfinished: bool) -> Result<Vec<Run>, PostError> {
    let mut paths = Vec::new();
    for p in inputs {
        if p.is_dir() {
            let found = find_runs(p)?;
            if found.is_empty() {
                return Err(PostError::Input(format!("{}: no run.h5 below this folder", p.display())));
            }
            paths.extend(found);
        } else {
            paths.push(p.clone());
        }
    }
    let mut runs = paths.iter().map(|p| Run::load(p, allow_unfinished)).collect::<Result<Vec<_>, _>>()?;
    runs.sort_by(|a, b| case_order(&a.name(), &b.name()));
    Ok(runs)
}

fn fmt_f(x: f64) -> String {
    if x.is_finite() {
        format!("{x:.4}")
    } else {
        String::new()
    }
}

/// CSV of the single-run table (docs/methods.md §5: case, Ad, N0, Rg0/d, fragments, sizes).
pub fn single_table_csv(rows: &[CaseRow]) -> String {
    let mut s = String::from("case,Ad,N0,Rg0_over_d,fragments,lone,fragment_sizes,finished\n");
    for r in rows.iter().filter(|r| r.kind == RunKind::Single) {
        let sizes: Vec<String> = r.classification.sizes().iter().map(|x| x.to_string()).collect();
        s += &format!("{},{},{},{},{},{},{},{}\n", r.case, r.ad, r.n0, fmt_f(r.rg0_over_d), sizes.len(), r.classification.lone, sizes.join(" "), r.finished);
    }
    s
}

/// CSV of the pair-run table (case, Ad, N0, Rg0/d, D_a/Rg0, outcome, sizes
/// of up to five agglomerates, captured counts per origin).
pub fn pair_table_csv(rows: &[CaseRow]) -> String {
    let mut s = String::from("case,Ad,N0,Rg0_over_d,Da_over_Rg0,outcome,size1,size2,size3,size4,size5,more,lone,captured_from_0,captured_from_1,finished,merged_intervals,first_encounter\n");
    for r in rows.iter().filter(|r| r.kind == RunKind::Pair) {
        let c = &r.classification;
        let sizes = c.sizes();
        let cell = |k: usize| sizes.get(k).map(|x| x.to_string()).unwrap_or_default();
        let cap = |o: u32| c.captured_from(o).map_or_else(|| "n/a".into(), |x| x.to_string());
        s += &format!(
            "{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{}\n",
            r.case,
            r.ad,
            r.n0,
            fmt_f(r.rg0_over_d),
            r.da_over_rg0,
            c.outcome.map(|o| o.as_str()).unwrap_or(""),
            cell(0),
            cell(1),
            cell(2),
            cell(3),
            cell(4),
            sizes.len().saturating_sub(5),
            c.lone,
            cap(0),
            cap(1),
            r.finished,
            intervals_text(&r.merged),
            r.first_encounter.as_ref().map(|e| e.text()).unwrap_or_default()
        );
    }
    s
}

/// A CSV string as a Markdown table.
pub fn csv_to_markdown(csv: &str) -> String {
    let mut lines = csv.lines();
    let Some(head) = lines.next() else { return String::new() };
    let cols = head.split(',').count();
    let mut s = format!("| {} |\n|{}\n", head.split(',').collect::<Vec<_>>().join(" | "), "---|".repeat(cols));
    for l in lines {
        s += &format!("| {} |\n", l.split(',').collect::<Vec<_>>().join(" | "));
    }
    s
}

#[cfg(test)]
mod tests {
    use super::{case_order, intervals_text, merged_intervals};

    #[test]
    fn case_ids_sort_naturally_with_members_and_orientations() {
        let mut ids = vec!["B.10", "B.1-o2", "B.2", "A.12", "B.11-m2-o3", "B.1", "A.4", "B.11-m2-o10", "B.11-m10", "B.1-o10", "B.11"];
        ids.sort_by(|a, b| case_order(a, b));
        assert_eq!(ids, ["A.4", "A.12", "B.1", "B.1-o2", "B.1-o10", "B.2", "B.10", "B.11", "B.11-m2-o3", "B.11-m2-o10", "B.11-m10"]);
        // Equal numbers written differently still order (and not as equal).
        assert_eq!(case_order("B.01", "B.1"), "B.01".cmp("B.1"));
    }
    use data_schema::GlobalRow;

    fn rows(counts: &[(f64, f64)]) -> Vec<GlobalRow> {
        counts.iter().map(|&(time, agglomerates)| GlobalRow { time, agglomerates, ..Default::default() }).collect()
    }

    #[test]
    fn merged_intervals_follow_joining_parting_and_joining_again() {
        // Two until 5, one 5–16, two 16.1–23.9, one from 24 to the end.
        let g = rows(&[(0.0, 2.0), (4.9, 2.0), (5.0, 1.0), (10.0, 1.0), (16.0, 1.0), (16.1, 2.0), (23.9, 2.0), (24.0, 1.0), (30.0, 1.0)]);
        assert_eq!(merged_intervals(&g), vec![[5.0, 16.0], [24.0, 30.0]]);
        assert_eq!(intervals_text(&merged_intervals(&g)), "5.0-16.0 24.0-30.0");
        // Three fragments after a merger are not "one agglomerate"; a lone
        // moment of one is an interval of zero length.
        let g = rows(&[(0.0, 2.0), (6.0, 1.0), (7.0, 3.0), (8.0, 2.0)]);
        assert_eq!(merged_intervals(&g), vec![[6.0, 6.0]]);
        assert!(merged_intervals(&rows(&[(0.0, 2.0), (30.0, 2.0)])).is_empty());
        assert_eq!(intervals_text(&[]), "");
    }
}
