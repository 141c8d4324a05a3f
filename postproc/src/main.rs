//! `postproc`: stage 3 (docs/methods.md §5): outcome classification, tables,
//! diagnostics, figures (PNG) and ParaView field output from run files.
//!
//! Exit status: 0 success, 2 bad arguments or unreadable/incomplete input
//! (nothing written), 1 failure while writing.
use clap::{Parser, Subcommand};
use postproc::make::{self, ColorBy};
use postproc::runs::{self, load_all, CaseRow, PostError, Run};
use std::path::{Path, PathBuf};

#[derive(Parser)]
#[command(name = "postproc", version, about = "Stage 3: outcomes, tables, diagnostics, figures and ParaView output from agglo run files (docs/methods.md §5)")]
struct Cli {
    #[command(subcommand)]
    cmd: Cmd,
}

#[derive(clap::Args, Clone)]
struct Common {
    /// Process runs that did not reach their end time (their last snapshot is used).
    #[arg(long)]
    allow_unfinished: bool,
}

#[derive(Subcommand)]
enum Cmd {
    /// Classify runs (merger / bounce / fragmentation), final sizes, captured particles; CSV + JSON
    Classify {
        /// Run files (run.h5) or folders holding them
        #[arg(required = true)]
        runs: Vec<PathBuf>,
        /// Output folder for classify.csv and classify.json
        #[arg(long, default_value = "postproc-out")]
        out: PathBuf,
        #[command(flatten)]
        common: Common,
    },
    /// Computed results beside the study's published ones (docs/methods.md §7): per pair case outcome, sizes, lone and captured counts against the published outcome and sizes; the single cases; case A.4's diagnostics; matching outcomes per agglomerate. CSV, Markdown, JSON
    Compare {
        /// The study's results as data (configs/study_reference.json)
        #[arg(long)]
        reference: PathBuf,
        /// Run files (run.h5) or folders holding them
        #[arg(required = true)]
        runs: Vec<PathBuf>,
        /// Output folder for compare_*.csv, compare.md and compare.json
        #[arg(long, default_value = "postproc-out")]
        out: PathBuf,
        #[command(flatten)]
        common: Common,
    },
    /// One small JSON summary per finished case (outcome, sizes, first encounter, diagnostics, revision, config and agglomerate digests), written as <case>.json into --into: what a campaign commits under results/
    Summarize {
        /// Run files (run.h5) or folders holding them
        #[arg(required = true)]
        runs: Vec<PathBuf>,
        /// Folder for the summaries, e.g. results/calibration64
        #[arg(long)]
        into: PathBuf,
        #[command(flatten)]
        common: Common,
    },
    /// The tables of a campaign from its committed summaries: printed for one folder, or regenerated in place in Markdown pages between their `<!-- BEGIN generated … -->` and `<!-- END generated -->` marks (--update)
    SummaryTable {
        /// A folder of summaries (print its tables)
        dir: Option<PathBuf>,
        /// The study's results as data (with DIR)
        #[arg(long, default_value = "configs/study_reference.json")]
        reference: PathBuf,
        /// Markdown pages whose generated blocks to regenerate (paths in the marks are relative to the current folder)
        #[arg(long)]
        update: Vec<PathBuf>,
    },
    /// Outcome probabilities from case summaries: per (agglomerate, Ad, D_a/Rg0), the fractions of merger, bounce and fragmentation with Wilson 95 % intervals, the mean particles exchanged and the fragments' sizes (Markdown)
    Ensemble {
        /// Folders of case summaries (e.g. results/calibration64), read together
        #[arg(required = true)]
        dirs: Vec<PathBuf>,
        /// The study's results (configs/study_reference.json): its outcome of each class's case in a last column
        #[arg(long)]
        reference: Option<PathBuf>,
        /// Print the effective-sphere comparison per class instead (from the summaries' effective-sphere predictions; needs --reference)
        #[arg(long)]
        effective: bool,
        /// With --effective: calibrate the effective surface energy on the study's mergers and bounces among these summaries (default: the ones compared)
        #[arg(long)]
        calibration: Vec<PathBuf>,
    },
    /// The effective-sphere comparison of pair runs (docs/methods.md §5.5): St_A, what two adhesive elastic spheres of the agglomerates' Rg and mass would do (stick or bounce, with e), beside the CFD-DEM outcome (Markdown)
    Effective {
        #[arg(required = true)]
        runs: Vec<PathBuf>,
        #[command(flatten)]
        common: Common,
    },
    /// The study's two tables (single runs, pair runs) from folders of runs: CSV, Markdown, JSON
    Table {
        #[arg(required = true)]
        runs: Vec<PathBuf>,
        #[arg(long, default_value = "postproc-out")]
        out: PathBuf,
        #[command(flatten)]
        common: Common,
    },
    /// Diagnostics over time for one run: per-agglomerate CSV, second moments, rotation rate vs S/2
    Diagnostics {
        run: PathBuf,
        #[arg(long, default_value = "postproc-out")]
        out: PathBuf,
        /// Start of the window for the mean rotation rate (default: a third of the run)
        #[arg(long)]
        from: Option<f64>,
        /// End of the window (default: the last snapshot)
        #[arg(long)]
        to: Option<f64>,
        #[command(flatten)]
        common: Common,
    },
    /// Draw one figure as PNG
    Figure {
        #[command(subcommand)]
        fig: Fig,
    },
    /// Fields (u, u_rel, ω, ω_rel, |ω_rel|, c) and particles at a time, as HDF5 + XDMF for ParaView
    Fields {
        run: PathBuf,
        /// Time (the nearest field and particle snapshots are used)
        #[arg(long)]
        time: f64,
        #[arg(long, default_value = "postproc-out")]
        out: PathBuf,
        #[command(flatten)]
        common: Common,
    },
}

#[derive(Subcommand)]
enum Fig {
    /// Fractal fit N vs Rg/r from agglomerate files and/or CSV tables (columns N, Rg_over_r)
    Fractal {
        #[arg(required = true)]
        inputs: Vec<PathBuf>,
        /// Smallest N included in the fit
        #[arg(long, default_value_t = 5.0)]
        min_n: f64,
        #[arg(long, default_value = "results/fractal.png")]
        out: PathBuf,
    },
    /// Rg(t) with c_agg(t)
    Rg { run: PathBuf, #[arg(long, default_value = "results/rg.png")] out: PathBuf, #[command(flatten)] common: Common },
    /// Mean |v| and |w| vs t
    Velocities { run: PathBuf, #[arg(long, default_value = "results/velocities.png")] out: PathBuf, #[command(flatten)] common: Common },
    /// Second-moment measures vs t, with the rotation rate against S/2
    Moments { run: PathBuf, #[arg(long, default_value = "results/moments.png")] out: PathBuf, #[command(flatten)] common: Common },
    /// Touching cross-origin pairs and compressive force vs t (pair runs)
    Contacts { run: PathBuf, #[arg(long, default_value = "results/contacts.png")] out: PathBuf, #[command(flatten)] common: Common },
    /// u_rel contour in the x-y plane and u(y) through the agglomerate against the ambient line
    Flow {
        run: PathBuf,
        #[arg(long)]
        time: f64,
        #[arg(long, default_value = "results/flow.png")]
        out: PathBuf,
        #[command(flatten)]
        common: Common,
    },
    /// Particle scatter plots (projected views) coloured by origin, |w| or compressive force
    Scatter {
        run: PathBuf,
        #[arg(long)]
        time: f64,
        #[arg(long, value_enum, default_value = "origin")]
        color: ColorBy,
        #[arg(long, default_value = "results/scatter.png")]
        out: PathBuf,
        #[command(flatten)]
        common: Common,
    },
    /// Fragments and fragment size vs Ad with fitted power laws (single runs)
    Fragments { #[arg(required = true)] runs: Vec<PathBuf>, #[arg(long, default_value = "results/fragments.png")] out: PathBuf, #[command(flatten)] common: Common },
    /// Regime map: outcome over Ad × D_a/Rg0 (pair runs); with --reference the study's outcomes as hollow markers
    Regime {
        #[arg(required = true)]
        runs: Vec<PathBuf>,
        #[arg(long, default_value = "results/regime.png")]
        out: PathBuf,
        /// The study's results (configs/study_reference.json): its outcome of each case drawn hollow
        #[arg(long)]
        reference: Option<PathBuf>,
        #[command(flatten)]
        common: Common,
    },
    /// Ensemble regime map from case summaries: each (agglomerate, Ad, D_a/Rg0) coloured by P(merger); with --reference the study's outcomes as hollow markers
    Ensemble {
        /// Folders of case summaries, read together
        #[arg(required = true)]
        dirs: Vec<PathBuf>,
        #[arg(long, default_value = "results/ensemble.png")]
        out: PathBuf,
        #[arg(long)]
        reference: Option<PathBuf>,
    },
    /// Where the effective spheres are wrong, from case summaries: each (agglomerate, Ad, D_a/Rg0) coloured by the fraction of runs whose CFD-DEM outcome they predict
    Effective {
        #[arg(required = true)]
        dirs: Vec<PathBuf>,
        #[arg(long, default_value = "results/effective.png")]
        out: PathBuf,
        #[arg(long)]
        reference: Option<PathBuf>,
        /// Calibrate the effective surface energy once on the study's mergers and bounces among these summaries (needs --reference); default: the particles' own
        #[arg(long)]
        calibration: Vec<PathBuf>,
    },
    /// Captured particles vs N0 (pair runs)
    Captured { #[arg(required = true)] runs: Vec<PathBuf>, #[arg(long, default_value = "results/captured.png")] out: PathBuf, #[command(flatten)] common: Common },
}

fn write(path: &Path, text: &str) -> Result<(), PostError> {
    if let Some(d) = path.parent().filter(|d| !d.as_os_str().is_empty()) {
        std::fs::create_dir_all(d).map_err(|e| PostError::Output(format!("{}: cannot create ({e})", d.display())))?;
    }
    data_schema::atomic::write_text_atomic(path, text).map_err(|e| PostError::Output(format!("{}: cannot write ({e})", path.display())))
}

fn prepare(out: &Path) -> Result<(), PostError> {
    if let Some(d) = out.parent().filter(|d| !d.as_os_str().is_empty()) {
        std::fs::create_dir_all(d).map_err(|e| PostError::Output(format!("{}: cannot create ({e})", d.display())))?;
    }
    Ok(())
}

fn one(run: &Path, c: &Common) -> Result<Run, PostError> {
    Run::load(run, c.allow_unfinished)
}

/// The case summaries of several folders, read together.
fn read_summaries(dirs: &[PathBuf]) -> Result<Vec<postproc::summary::CaseSummary>, PostError> {
    let mut summaries = Vec::new();
    for d in dirs {
        summaries.extend(postproc::summary::read_campaign(d)?);
    }
    Ok(summaries)
}

fn json<T: serde::Serialize>(v: &T) -> String {
    serde_json::to_string_pretty(v).expect("serialisable") + "\n"
}

fn classify_line(r: &CaseRow) -> String {
    let c = &r.classification;
    let what = c.outcome.map(|o| o.as_str().to_string()).unwrap_or_else(|| format!("{} fragment(s)", c.groups.len()));
    let cap = c.captured.as_ref().map(|v| v.iter().map(|x| format!("{} of origin {}", x.count, x.origin)).collect::<Vec<_>>().join(", ")).unwrap_or_else(|| "n/a".into());
    format!(
        "{:<8} {:<6} t = {:<8.3} {:<14} sizes {:?}, lone {}, captured: {cap}{}{}",
        r.case,
        r.kind,
        r.final_time,
        what,
        c.sizes(),
        c.lone,
        r.first_encounter.as_ref().map(|e| format!("; first encounter: {}", e.text())).unwrap_or_default(),
        if r.finished { "" } else { "  [UNFINISHED]" }
    )
}

fn run(cli: Cli) -> Result<(), PostError> {
    match cli.cmd {
        Cmd::Classify { runs, out, common } => {
            let rs = load_all(&runs, common.allow_unfinished)?;
            let rows: Vec<CaseRow> = rs.iter().map(CaseRow::of).collect();
            for r in &rows {
                println!("{}", classify_line(r));
            }
            let mut csv = String::from("case,kind,Ad,Da_over_Rg0,final_time,outcome,fragments,sizes,lone,captured_from_0,captured_from_1,finished,path\n");
            for r in &rows {
                let c = &r.classification;
                let cap = |o: u32| c.captured_from(o).map_or_else(|| "n/a".into(), |x| x.to_string());
                let sizes: Vec<String> = c.sizes().iter().map(|s| s.to_string()).collect();
                csv += &format!(
                    "{},{},{},{},{},{},{},{},{},{},{},{},{}\n",
                    r.case, r.kind, r.ad, r.da_over_rg0, r.final_time, c.outcome.map(|o| o.as_str()).unwrap_or(""), sizes.len(), sizes.join(" "), c.lone, cap(0), cap(1), r.finished, r.path
                );
            }
            write(&out.join("classify.csv"), &csv)?;
            write(&out.join("classify.json"), &json(&rows))?;
            println!("wrote {}/classify.csv and classify.json", out.display());
        }
        Cmd::Compare { reference, runs, out, common } => {
            let reference = postproc::compare::Reference::read(&reference)?;
            let rs = load_all(&runs, common.allow_unfinished)?;
            let c = postproc::compare::compare_runs(&reference, &rs);
            let files = c.files();
            for (name, text) in &files {
                write(&out.join(name), text)?;
            }
            print!("{}", c.markdown());
            println!("\nwrote {}/{}", out.display(), files.iter().map(|f| f.0).collect::<Vec<_>>().join(", "));
        }
        Cmd::Summarize { runs, into, common } => {
            let rs = load_all(&runs, common.allow_unfinished)?;
            for r in &rs {
                let s = postproc::summary::CaseSummary::of(r)?;
                let path = into.join(format!("{}.json", s.case));
                write(&path, &s.to_text())?;
                println!("{}: {} {:?} → {}", s.case, s.outcome.as_deref().unwrap_or("single"), s.sizes, path.display());
            }
        }
        Cmd::SummaryTable { dir, reference, update } => {
            if update.is_empty() && dir.is_none() {
                return Err(PostError::Input("give a folder of summaries, or --update PAGE".into()));
            }
            if let Some(dir) = dir {
                let summaries = postproc::summary::read_campaign(&dir)?;
                let reference = postproc::compare::Reference::read(&reference)?;
                print!("{}", postproc::summary::campaign_tables(&summaries, &reference));
            }
            for page in update {
                let text = std::fs::read_to_string(&page).map_err(|e| PostError::Input(format!("{}: cannot read ({e})", page.display())))?;
                let new = postproc::summary::update_generated_blocks(&text, Path::new(".")).map_err(|e| PostError::Input(format!("{}: {e}", page.display())))?;
                if new != text {
                    write(&page, &new)?;
                    println!("{}: generated blocks updated", page.display());
                } else {
                    println!("{}: generated blocks current", page.display());
                }
            }
        }
        Cmd::Ensemble { dirs, reference, effective, calibration } => {
            let summaries = read_summaries(&dirs)?;
            let reference = reference.map(|p| postproc::compare::Reference::read(&p)).transpose()?;
            let cells = postproc::ensemble::cells(&summaries);
            if cells.is_empty() {
                return Err(PostError::Input(format!("no pair run with an outcome in {}", dirs.iter().map(|d| d.display().to_string()).collect::<Vec<_>>().join(", "))));
            }
            if effective {
                let reference = reference.ok_or_else(|| PostError::Input("--effective needs --reference (the study's outcomes, for the calibration and the last column)".into()))?;
                let set = read_summaries(&calibration)?;
                let name = calibration.iter().map(|d| d.display().to_string()).collect::<Vec<_>>().join(", ");
                print!("{}", postproc::effective::comparison(&summaries, &reference, (!calibration.is_empty()).then(|| (name.as_str(), set.as_slice()))));
            } else {
                print!("{}", postproc::ensemble::table(&cells, reference.as_ref()));
            }
        }
        Cmd::Effective { runs, common } => {
            let rs = load_all(&runs, common.allow_unfinished)?;
            print!("{}", postproc::effective::table(&rs)?);
        }
        Cmd::Table { runs, out, common } => {
            let rs = load_all(&runs, common.allow_unfinished)?;
            let rows: Vec<CaseRow> = rs.iter().map(CaseRow::of).collect();
            let (single, pair) = (runs::single_table_csv(&rows), runs::pair_table_csv(&rows));
            write(&out.join("single_runs.csv"), &single)?;
            write(&out.join("pair_runs.csv"), &pair)?;
            let md = format!("## Single agglomerates\n\n{}\n## Colliding pairs\n\n{}", runs::csv_to_markdown(&single), runs::csv_to_markdown(&pair));
            write(&out.join("tables.md"), &md)?;
            write(&out.join("tables.json"), &json(&rows))?;
            print!("{md}");
            println!("\nwrote {0}/single_runs.csv, {0}/pair_runs.csv, {0}/tables.md, {0}/tables.json", out.display());
        }
        Cmd::Diagnostics { run, out, from, to, common } => {
            let r = one(&run, &common)?;
            let name = r.name();
            let mut csv = String::from("time,label,N,home_origin,Rg,Rg_over_d,c_agg,coordination,mean_v,mean_w,mu_coordination,mu_w,mu_rotation,omega_x,omega_y,omega_z,omega_z_err,rigid_rms_residual\n");
            for s in &r.file.snapshots {
                for g in runs::snapshot_diagnostics(s, r.d) {
                    let (o, e, res) = g.rotation.map(|x| (x.omega, x.omega_err[2], x.rms_residual)).unwrap_or(([f64::NAN; 3], f64::NAN, f64::NAN));
                    csv += &format!(
                        "{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{}\n",
                        g.time, g.label, g.n, g.home, g.rg, g.rg / r.d, g.c_agg, g.coordination, g.mean_v, g.mean_w, g.mu_coordination, g.mu_w, g.mu_rotation, o[0], o[1], o[2], e, res
                    );
                }
            }
            let mut ts = format!("{},c_agg\n", data_schema::AgglomerateRow::COLUMNS.join(","));
            for row in &r.file.agglomerates {
                let cells: Vec<String> = row.to_array().iter().map(|v| v.to_string()).collect();
                ts += &format!("{},{}\n", cells.join(","), postproc::diag::c_agg(row.n, r.d, row.rg));
            }
            let last = r.last_snapshot().time;
            let (t0, t1) = (from.unwrap_or(last / 3.0), to.unwrap_or(last));
            let rot = runs::rotation_summary(&r, t0, t1);
            let labelled = runs::labelled_rotation(&r);
            write(&out.join(format!("{name}_diagnostics.csv")), &csv)?;
            write(&out.join(format!("{name}_timeseries.csv")), &ts)?;
            write(&out.join(format!("{name}_rotation.json")), &json(&serde_json::json!({ "rigid_body_fit": rot, "labelled_particles": labelled })))?;
            if r.is_pair() {
                let mut pc = String::from("time,cross_origin_pairs,compressive_force\n");
                for row in &r.file.pair {
                    pc += &format!("{},{},{}\n", row.time, row.cross_pairs, row.compressive_force);
                }
                write(&out.join(format!("{name}_pair.csv")), &pc)?;
            }
            match &rot {
                Some(x) => println!(
                    "{name}: rotation rate of the largest agglomerate over t = {:.2}..{:.2} ({} snapshots): Ω_z = {:.5} ± {:.5}; fluid element −S/2 = {:.4}; ratio {:.3}",
                    x.from, x.to, x.snapshots, x.omega_z, x.omega_z_err, x.fluid_rate, x.ratio
                ),
                None => println!("{name}: no snapshot with an agglomerate of ≥ 3 particles in t = {t0:.2}..{t1:.2}: no rotation rate"),
            }
            if let Some(l) = &labelled {
                println!(
                    "{name}: rotation of the first snapshot's largest agglomerate's {} particles about their centroid over the run (the study's measure): f = {:.4} ± {:.4}; fluid element (S/2)/2π = {:.4}; ratio {:.3}",
                    l.particles, l.frequency, l.frequency_err, l.fluid_frequency, l.ratio
                );
            }
            println!("wrote {0}/{name}_diagnostics.csv, {0}/{name}_timeseries.csv, {0}/{name}_rotation.json", out.display());
        }
        Cmd::Fields { run, time, out, common } => {
            let r = one(&run, &common)?;
            let e = postproc::fields::export(&r, time, &out)?;
            if (e.field_time - time).abs() > 1e-9 || (e.particle_time - time).abs() > 1e-9 {
                println!("asked for t = {time}: nearest fields at t = {:.4}, nearest particles at t = {:.4}", e.field_time, e.particle_time);
            }
            for f in &e.files {
                println!("wrote {}", f.display());
            }
            println!("open the .xmf files in ParaView (File > Open, reader \"XDMF Reader\" or \"Xdmf3 Reader S\")");
        }
        Cmd::Figure { fig } => figure(fig)?,
    }
    Ok(())
}

/// A figure of one run: load it, draw, say where.
fn per_run(run: &Path, common: &Common, out: &Path, draw: fn(&Run, &Path) -> Result<(), PostError>) -> Result<(), PostError> {
    prepare(out)?;
    draw(&one(run, common)?, out)?;
    println!("wrote {}", out.display());
    Ok(())
}

fn figure(fig: Fig) -> Result<(), PostError> {
    let done = |out: &Path| println!("wrote {}", out.display());
    match fig {
        Fig::Fractal { inputs, min_n, out } => {
            prepare(&out)?;
            match make::fig_fractal(&inputs, min_n, &out)? {
                Some(f) => println!("fractal fit over {} agglomerates: d_f = {:.4}, k_f = {:.4}", f.points, f.exponent, f.prefactor),
                None => println!("too few agglomerates (or one size only) for a fit"),
            }
            done(&out);
        }
        Fig::Rg { run, out, common } => per_run(&run, &common, &out, make::fig_rg)?,
        Fig::Velocities { run, out, common } => per_run(&run, &common, &out, make::fig_velocities)?,
        Fig::Moments { run, out, common } => per_run(&run, &common, &out, make::fig_moments)?,
        Fig::Contacts { run, out, common } => per_run(&run, &common, &out, make::fig_contacts)?,
        Fig::Flow { run, time, out, common } => {
            prepare(&out)?;
            make::fig_flow(&one(&run, &common)?, time, &out)?;
            done(&out);
        }
        Fig::Scatter { run, time, color, out, common } => {
            prepare(&out)?;
            make::fig_scatter(&one(&run, &common)?, time, color, &out)?;
            done(&out);
        }
        Fig::Fragments { runs, out, common } => {
            prepare(&out)?;
            for l in make::fig_fragments(&load_all(&runs, common.allow_unfinished)?, &out)? {
                println!("{} ∝ Ad^{:.4} (prefactor {:.4}, {} runs)", l.quantity, l.exponent, l.prefactor, l.points);
            }
            done(&out);
        }
        Fig::Regime { runs, out, reference, common } => {
            let reference = reference.map(|p| postproc::compare::Reference::read(&p)).transpose()?;
            prepare(&out)?;
            make::fig_regime(&load_all(&runs, common.allow_unfinished)?, reference.as_ref(), &out)?;
            done(&out);
        }
        Fig::Ensemble { dirs, out, reference } => {
            let reference = reference.map(|p| postproc::compare::Reference::read(&p)).transpose()?;
            prepare(&out)?;
            make::fig_ensemble(&read_summaries(&dirs)?, reference.as_ref(), &out)?;
            done(&out);
        }
        Fig::Effective { dirs, out, reference, calibration } => {
            let reference = reference.map(|p| postproc::compare::Reference::read(&p)).transpose()?;
            let factor = match (&reference, calibration.is_empty()) {
                (_, true) => 1.0,
                (None, false) => return Err(PostError::Input("--calibration needs --reference (the study's outcomes it is calibrated on)".into())),
                (Some(r), false) => {
                    let set = read_summaries(&calibration)?;
                    postproc::effective::calibrate(&set, r).ok_or_else(|| PostError::Input("no published merger or bounce with an effective-sphere prediction among the calibration summaries".into()))?.factor
                }
            };
            prepare(&out)?;
            make::fig_effective(&read_summaries(&dirs)?, reference.as_ref(), factor, &out)?;
            done(&out);
        }
        Fig::Captured { runs, out, common } => {
            prepare(&out)?;
            make::fig_captured(&load_all(&runs, common.allow_unfinished)?, &out)?;
            done(&out);
        }
    }
    Ok(())
}

fn main() {
    run_control::stop::default_sigpipe();
    dem::cpu::require("postproc");
    let cli = Cli::parse();
    if let Err(e) = run(cli) {
        eprintln!("postproc: {e}");
        std::process::exit(match e {
            PostError::Input(_) => 2,
            PostError::Output(_) => 1,
        });
    }
}
