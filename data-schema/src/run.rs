//! The run file of a stage-2 (shear-flow) run: time series, particle
//! snapshots and references to field snapshots.
//!
//! # Layout (schema `agglo-run`, version 2; version 1 files are read too)
//! ```text
//! /                         @schema = "agglo-run", @schema_version = 2 (u32)
//!                           @finished (u8: 1 when the run reached its end time)
//! /run                      @case @kind ("single" | "pair") @config (JSON) @tool @version (strings)
//!                           @ad @gamma @da_over_rg0 @x0 @nu @dt @t_end @shear_rate (f64), @grid (u32)
//!                           @particle_radius (f64, v2)
//! /timeseries/agglomerates  (M, 10) f64: time, label, N, cx, cy, cz, Rg, coordination, mean|v|, mean|w|
//!                           @columns (the names, comma-separated)
//! /timeseries/pair          (T, 3) f64: time, cross-origin touching pairs, compressive force between origins
//! /timeseries/global        (T, 4) f64: time, agglomerate count, max |D u|, particle kinetic energy
//! /snapshots/NNNNNN/        @time (f64)
//!     position, velocity    (N, 3) f64
//!     origin                (N,) u32
//!     agglomerate           (N,) i64 (−1: lone particle)
//!     compressive_force     (N,) f64
//!     slip                  (N, 3) f64: w = v − u(x_p), the velocity relative to the fluid (v2)
//!     angular_velocity      (N, 3) f64 (v2)
//!     coordination          (N,) u32: contacts of each particle (v2)
//!     radius                (N,) f64 (v2)
//! /fields                   @files: the field snapshot files (HDF5 + XDMF), comma-separated
//! ```
//!
//! Version 2 added the per-particle slip, angular velocity, coordination and
//! radius (needed for the second-moment measures of METHODS §5) and the
//! particle radius of the run. A version-1 file reads with those vectors
//! empty and `particle_radius = None`; consumers say what they cannot
//! compute from it.
use crate::atomic::{atomic_path, commit_atomic};
use crate::error::SchemaError;
use crate::h5util::*;
use std::path::Path;

pub const RUN_SCHEMA: &str = "agglo-run";
pub const RUN_SCHEMA_VERSION: u32 = 2;
pub const AGGLOMERATE_COLUMNS: [&str; 10] = ["time", "label", "N", "cx", "cy", "cz", "Rg", "coordination", "mean_v", "mean_w"];
pub const PAIR_COLUMNS: [&str; 3] = ["time", "cross_pairs", "compressive_force"];
pub const GLOBAL_COLUMNS: [&str; 4] = ["time", "agglomerates", "max_div", "kinetic_energy"];

/// Identity and parameters of a run.
#[derive(Clone, Debug, PartialEq, Default)]
pub struct RunInfo {
    pub case: String,
    /// "single" or "pair".
    pub kind: String,
    pub config: String,
    pub tool: String,
    pub version: String,
    pub ad: f64,
    pub gamma: f64,
    pub da_over_rg0: f64,
    pub x0: f64,
    pub nu: f64,
    pub dt: f64,
    pub t_end: f64,
    pub shear_rate: f64,
    pub grid: u32,
    /// Particle radius (None in version-1 files).
    pub particle_radius: Option<f64>,
}

/// One particle snapshot.
#[derive(Clone, Debug, PartialEq, Default)]
pub struct ParticleSnapshot {
    pub time: f64,
    pub position: Vec<[f64; 3]>,
    pub velocity: Vec<[f64; 3]>,
    pub origin: Vec<u32>,
    pub agglomerate: Vec<i64>,
    pub compressive_force: Vec<f64>,
    /// Velocity relative to the fluid at the particle (empty in v1 files).
    pub slip: Vec<[f64; 3]>,
    /// Angular velocity (empty in v1 files).
    pub angular_velocity: Vec<[f64; 3]>,
    /// Number of contacts of each particle (empty in v1 files).
    pub coordination: Vec<u32>,
    /// Particle radii (empty in v1 files).
    pub radius: Vec<f64>,
}

/// The whole content of a run file.
#[derive(Clone, Debug, PartialEq, Default)]
pub struct RunFile {
    pub info: RunInfo,
    pub finished: bool,
    pub agglomerates: Vec<[f64; 10]>,
    pub pair: Vec<[f64; 3]>,
    pub global: Vec<[f64; 4]>,
    pub snapshots: Vec<ParticleSnapshot>,
    pub field_files: Vec<String>,
}

fn werr<'a>(path: &'a Path, at: &'a str) -> impl Fn(hdf5::Error) -> SchemaError + 'a {
    move |e| SchemaError::new(path, at, format!("cannot write ({e})"))
}

impl RunFile {
    /// Write atomically.
    pub fn write(&self, path: &Path) -> Result<(), SchemaError> {
        let tmp = atomic_path(path);
        {
            let f = create_file(&tmp).map_err(werr(path, "/"))?;
            write_schema(&f, path, RUN_SCHEMA, RUN_SCHEMA_VERSION)?;
            f.new_attr::<u8>().create("finished").and_then(|a| a.write_scalar(&(self.finished as u8))).map_err(werr(path, "/@finished"))?;
            let r = create_group(&f, "run").map_err(werr(path, "/run"))?;
            let i = &self.info;
            for (k, v) in [("case", &i.case), ("kind", &i.kind), ("config", &i.config), ("tool", &i.tool), ("version", &i.version)] {
                write_attr_str(&r, k, v).map_err(werr(path, "/run"))?;
            }
            for (k, v) in [("ad", i.ad), ("gamma", i.gamma), ("da_over_rg0", i.da_over_rg0), ("x0", i.x0), ("nu", i.nu), ("dt", i.dt), ("t_end", i.t_end), ("shear_rate", i.shear_rate)] {
                write_attr_f64(&r, k, v).map_err(werr(path, "/run"))?;
            }
            write_attr_u32(&r, "grid", i.grid).map_err(werr(path, "/run@grid"))?;
            if let Some(rp) = i.particle_radius {
                write_attr_f64(&r, "particle_radius", rp).map_err(werr(path, "/run@particle_radius"))?;
            }
            let ts = create_group(&f, "timeseries").map_err(werr(path, "/timeseries"))?;
            let d = write_rows(&ts, "agglomerates", &self.agglomerates).map_err(werr(path, "/timeseries/agglomerates"))?;
            write_attr_str(&d, "columns", &AGGLOMERATE_COLUMNS.join(",")).map_err(werr(path, "/timeseries/agglomerates@columns"))?;
            let d = write_rows(&ts, "pair", &self.pair).map_err(werr(path, "/timeseries/pair"))?;
            write_attr_str(&d, "columns", &PAIR_COLUMNS.join(",")).map_err(werr(path, "/timeseries/pair@columns"))?;
            let d = write_rows(&ts, "global", &self.global).map_err(werr(path, "/timeseries/global"))?;
            write_attr_str(&d, "columns", &GLOBAL_COLUMNS.join(",")).map_err(werr(path, "/timeseries/global@columns"))?;
            let sg = create_group(&f, "snapshots").map_err(werr(path, "/snapshots"))?;
            for (k, s) in self.snapshots.iter().enumerate() {
                let name = format!("{k:06}");
                let g = create_group(&sg, &name).map_err(werr(path, "/snapshots"))?;
                write_attr_f64(&g, "time", s.time).map_err(werr(path, "/snapshots"))?;
                write_rows(&g, "position", &s.position).map_err(werr(path, "/snapshots"))?;
                write_rows(&g, "velocity", &s.velocity).map_err(werr(path, "/snapshots"))?;
                write_vec(&g, "origin", &s.origin).map_err(werr(path, "/snapshots"))?;
                write_vec(&g, "agglomerate", &s.agglomerate).map_err(werr(path, "/snapshots"))?;
                write_vec(&g, "compressive_force", &s.compressive_force).map_err(werr(path, "/snapshots"))?;
                if !s.slip.is_empty() {
                    write_rows(&g, "slip", &s.slip).map_err(werr(path, "/snapshots"))?;
                }
                if !s.angular_velocity.is_empty() {
                    write_rows(&g, "angular_velocity", &s.angular_velocity).map_err(werr(path, "/snapshots"))?;
                }
                if !s.coordination.is_empty() {
                    write_vec(&g, "coordination", &s.coordination).map_err(werr(path, "/snapshots"))?;
                }
                if !s.radius.is_empty() {
                    write_vec(&g, "radius", &s.radius).map_err(werr(path, "/snapshots"))?;
                }
            }
            let fg = create_group(&f, "fields").map_err(werr(path, "/fields"))?;
            write_attr_str(&fg, "files", &self.field_files.join(",")).map_err(werr(path, "/fields@files"))?;
            f.close().map_err(werr(path, "/"))?;
        }
        commit_atomic(&tmp, path).map_err(|e| SchemaError::new(path, "/", format!("cannot rename ({e})")))
    }

    /// Read and validate a run file.
    pub fn read(path: &Path) -> Result<Self, SchemaError> {
        let f = open(path)?;
        let version = check_schema_versions(&f, path, RUN_SCHEMA, 1..=RUN_SCHEMA_VERSION)?;
        let v2 = version >= 2;
        let finished = f.attr("finished").and_then(|a| a.read_scalar::<u8>()).map_err(|_| SchemaError::new(path, "/@finished", "missing attribute"))? != 0;
        let r = f.group("run").map_err(|_| SchemaError::new(path, "/run", "missing group"))?;
        let s = |k: &str| read_attr_str(&r, path, "/run", k);
        let x = |k: &str| read_attr_f64(&r, path, "/run", k);
        let info = RunInfo {
            case: s("case")?,
            kind: s("kind")?,
            config: s("config")?,
            tool: s("tool")?,
            version: s("version")?,
            ad: x("ad")?,
            gamma: x("gamma")?,
            da_over_rg0: x("da_over_rg0")?,
            x0: x("x0")?,
            nu: x("nu")?,
            dt: x("dt")?,
            t_end: x("t_end")?,
            shear_rate: x("shear_rate")?,
            grid: read_attr_u32(&r, path, "/run", "grid")?,
            particle_radius: if v2 { Some(x("particle_radius")?) } else { None },
        };
        let agglomerates: Vec<[f64; 10]> = read_rows(&f, path, "/timeseries/agglomerates", None)?;
        let pair: Vec<[f64; 3]> = read_rows(&f, path, "/timeseries/pair", None)?;
        let global: Vec<[f64; 4]> = read_rows(&f, path, "/timeseries/global", None)?;
        check_finite(path, "/timeseries/agglomerates", &agglomerates)?;
        let mut snapshots = Vec::new();
        let sg = f.group("snapshots").map_err(|_| SchemaError::new(path, "/snapshots", "missing group"))?;
        let mut names = sg.member_names().map_err(|e| SchemaError::new(path, "/snapshots", format!("cannot list ({e})")))?;
        names.sort();
        for name in names {
            let at = format!("/snapshots/{name}");
            let g = sg.group(&name).map_err(|_| SchemaError::new(path, &at, "missing group"))?;
            let position: Vec<[f64; 3]> = read_rows(&f, path, &format!("{at}/position"), None)?;
            let n = Some(position.len());
            snapshots.push(ParticleSnapshot {
                time: read_attr_f64(&g, path, &at, "time")?,
                velocity: read_rows(&f, path, &format!("{at}/velocity"), n)?,
                origin: read_vec(&f, path, &format!("{at}/origin"), n)?,
                agglomerate: read_vec(&f, path, &format!("{at}/agglomerate"), n)?,
                compressive_force: read_vec(&f, path, &format!("{at}/compressive_force"), n)?,
                slip: if v2 { read_rows(&f, path, &format!("{at}/slip"), n)? } else { Vec::new() },
                angular_velocity: if v2 { read_rows(&f, path, &format!("{at}/angular_velocity"), n)? } else { Vec::new() },
                coordination: if v2 { read_vec(&f, path, &format!("{at}/coordination"), n)? } else { Vec::new() },
                radius: if v2 { read_vec(&f, path, &format!("{at}/radius"), n)? } else { Vec::new() },
                position,
            });
        }
        let fg = f.group("fields").map_err(|_| SchemaError::new(path, "/fields", "missing group"))?;
        let files = read_attr_str(&fg, path, "/fields", "files")?;
        let field_files = files.split(',').filter(|s| !s.is_empty()).map(String::from).collect();
        Ok(Self { info, finished, agglomerates, pair, global, snapshots, field_files })
    }
}
