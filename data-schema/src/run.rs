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
//!                           @relaxation (JSON, optional: what the relaxation before t = 0 did)
//!                           @initial_state (JSON, optional: the initial contact state, its contact-state report)
//! /timeseries/agglomerates  (M, 10) f64: time, label, N, cx, cy, cz, Rg, coordination, mean|v|, mean|w|
//!                           @columns (the names, comma-separated)
//! /timeseries/pair          (T, 3) f64: time, cross-origin touching pairs, compressive force between origins
//! /timeseries/global        (T, 6) f64: time, agglomerate count, max |D u|, particle kinetic energy, ε min and mean
//! /timeseries/contacts      (T, 6) f64: time, live contacts, broken and formed since the previous row,
//!                           at their sliding yield, at their rolling yield (optional: absent in earlier builds' files)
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
//! radius (needed for the second-moment measures of docs/methods.md §5) and the
//! particle radius of the run. A version-1 file reads with those vectors
//! empty and `particle_radius = None`; consumers say what they cannot
//! compute from it.
use crate::atomic::atomic_path;
use crate::error::SchemaError;
use crate::h5util::*;
use std::path::Path;

pub const RUN_SCHEMA: &str = "agglo-run";
pub const RUN_SCHEMA_VERSION: u32 = 2;

/// A time-series row with named fields, stored as one row of an `(M, C)`
/// f64 dataset whose `@columns` attribute lists the column names in field
/// order. The macro keeps the names, the fields and their order in one place
/// (exported: stage 1's CSV tables use it too).
#[macro_export]
macro_rules! series_row {
    ($(#[$m:meta])* $name:ident { $($(#[$fm:meta])* $field:ident => $col:literal),+ $(,)? }) => {
        $(#[$m])*
        #[derive(Clone, Copy, Debug, PartialEq, Default, serde::Serialize)]
        pub struct $name { $($(#[$fm])* pub $field: f64),+ }

        impl $name {
            /// Column names, in storage order.
            pub const COLUMNS: &'static [&'static str] = &[$($col),+];
            /// Number of columns.
            pub const WIDTH: usize = Self::COLUMNS.len();

            /// The row in storage order.
            pub fn to_array(&self) -> [f64; Self::WIDTH] {
                [$(self.$field),+]
            }

            /// A row from its stored values (in storage order).
            pub fn from_array(r: [f64; Self::WIDTH]) -> Self {
                let [$($field),+] = r;
                Self { $($field),+ }
            }
        }
    };
}

series_row!(
    /// One agglomerate at one diagnostic time (`/timeseries/agglomerates`).
    AgglomerateRow {
        time => "time",
        /// The agglomerate's label at this time.
        label => "label",
        /// Number of particles.
        n => "N",
        cx => "cx",
        cy => "cy",
        cz => "cz",
        rg => "Rg",
        /// Mean contacts per particle.
        coordination => "coordination",
        /// Mean |v| over its particles.
        mean_v => "mean_v",
        /// Mean |w| = |v − u| over its particles.
        mean_w => "mean_w",
    }
);

series_row!(
    /// The contacts between the two origins of a pair run (`/timeseries/pair`).
    PairRow {
        time => "time",
        /// Live contacts between particles of different origin.
        cross_pairs => "cross_pairs",
        /// Total compressive normal force between the two origins.
        compressive_force => "compressive_force",
    }
);

series_row!(
    /// The contact network at one diagnostic time (`/timeseries/contacts`):
    /// which mechanism acts — contacts breaking and forming, springs at
    /// their sliding and rolling yield.
    ContactRow {
        time => "time",
        /// Live contacts.
        contacts => "contacts",
        /// Contacts broken since the previous row (0 in the first row).
        broken => "broken",
        /// Contacts formed since the previous row (0 in the first row).
        formed => "formed",
        /// Contacts whose sliding force is at the Coulomb limit μ_f |F_ne + 2F_c|.
        sliding => "sliding",
        /// Contacts whose rolling spring is at its limit θ_crit R*.
        rolling => "rolling",
    }
);

series_row!(
    /// Whole-run quantities (`/timeseries/global`).
    GlobalRow {
        time => "time",
        /// Number of agglomerates.
        agglomerates => "agglomerates",
        /// max |D u| of the flow (0 at t = 0).
        max_div => "max_div",
        /// Kinetic energy of the particles.
        kinetic_energy => "kinetic_energy",
        /// Smallest void fraction ε = 1 − c at a particle (docs/methods.md §3).
        eps_min => "eps_min",
        /// Mean void fraction at the particles.
        eps_mean => "eps_mean",
    }
);

/// Single agglomerate or colliding pair (`/run@kind`: "single" | "pair").
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum RunKind {
    #[default]
    Single,
    Pair,
}

impl RunKind {
    /// The name stored in files and case tables.
    pub fn as_str(self) -> &'static str {
        match self {
            RunKind::Single => "single",
            RunKind::Pair => "pair",
        }
    }
}

impl std::fmt::Display for RunKind {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.as_str())
    }
}

impl std::str::FromStr for RunKind {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        match s {
            "single" => Ok(RunKind::Single),
            "pair" => Ok(RunKind::Pair),
            _ => Err(format!("expected \"single\" or \"pair\", found {s:?}")),
        }
    }
}

/// The configuration a stage-2 run records in `/run@config` (JSON): what
/// must match for a checkpoint to be resumed. Written with serde and
/// compared as a value, so formatting and key order never matter.
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RunConfigRecord {
    /// The agglomerate file the run started from.
    pub agglomerate: String,
    pub ad: f64,
    pub da_over_rg0: f64,
    /// The copies' half-distance along x actually used.
    pub x0: f64,
    pub grid: u32,
    pub t_end: f64,
    /// Young's modulus actually used.
    pub young: f64,
    /// Critical rolling angle θ_crit actually used (None in runs written
    /// before it was recorded: those rolled at the agglomerate file's).
    #[serde(default)]
    pub theta_crit: Option<f64>,
    /// Sliding friction μ_f actually used (None in runs written before it
    /// was recorded: those slid at the agglomerate file's).
    #[serde(default)]
    pub friction: Option<f64>,
    /// The sliding spring's stiffness (runs written before it was recorded
    /// used `8G*a`, the default).
    #[serde(default)]
    pub sliding_stiffness: crate::SlidingStiffness,
    /// How the fluid was sampled at the particles (runs written before it
    /// was recorded used the blob weights, the default).
    #[serde(default)]
    pub sampling: crate::FluidSampling,
    /// Blob radius of the coupling in units of Δx (runs written before it
    /// was recorded used Δx).
    #[serde(default = "unit")]
    pub blob_radius: f64,
    /// The secondary fluid forces that acted (runs written before they
    /// were recorded had none).
    #[serde(default = "forces_off")]
    pub secondary_forces: crate::SecondaryForces,
    /// Whether the agglomerate was relaxed at the case's material before
    /// t = 0 (docs/methods.md §4; runs written before it was recorded were not).
    #[serde(default)]
    pub relaxed: bool,
    /// The initial contact state (None in runs written before it was a
    /// parameter: those were relaxed at the case's material when `relaxed`,
    /// else as grown; [`RunConfigRecord::initial_state`]).
    #[serde(default, rename = "initial_state")]
    pub initial_state_recorded: Option<crate::InitialState>,
    /// The Rg0/d that set γ from Ad (None: the agglomerate's own Rg0, as
    /// runs written before it was recorded did).
    #[serde(default)]
    pub rg0_over_d: Option<f64>,
    /// [`crate::AgglomerateFile::digest`] of the agglomerate file the run
    /// started from (None in runs written before it was recorded): a
    /// finished run on another agglomerate of the same name is told apart.
    #[serde(default)]
    pub agglomerate_digest: Option<String>,
    /// Pairs of two different agglomerates: the second one's file and
    /// digest (absent when the copies are of the same file).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub agglomerate_b: Option<String>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub agglomerate_b_digest: Option<String>,
    /// The random orientation applied before the ±45° turns (absent: the
    /// principal axes, as the study).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub orientation: Option<crate::Orientation>,
}

fn unit() -> f64 {
    1.0
}

fn forces_off() -> crate::SecondaryForces {
    crate::SecondaryForces::NONE
}

impl RunConfigRecord {
    /// The JSON stored in the run file.
    pub fn to_json(&self) -> String {
        serde_json::to_string(self).expect("plain data serialises")
    }

    /// The initial contact state the run started from.
    pub fn initial_state(&self) -> crate::InitialState {
        self.initial_state_recorded.unwrap_or_else(|| crate::InitialState::from_legacy_relax(self.relaxed))
    }

    /// Parse `/run@config` of `path`.
    pub fn parse(path: &Path, text: &str) -> Result<Self, SchemaError> {
        serde_json::from_str(text).map_err(|e| SchemaError::new(path, "/run@config", format!("not a stage-2 run configuration ({e})")))
    }
}

/// Identity and parameters of a run.
#[derive(Clone, Debug, PartialEq, Default)]
pub struct RunInfo {
    pub case: String,
    pub kind: RunKind,
    /// The run's configuration as JSON (written by the stage that made the
    /// run; the stage compares it structurally on resume).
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
    /// The relaxation before t = 0 as JSON (steps, Rg and coordination
    /// before and after; None when the run did not relax).
    pub relaxation: Option<String>,
    /// The initial contact state as JSON (the variant, the surface energy it
    /// was relaxed at, the contact state as read and at t = 0; None in runs
    /// written before it was recorded).
    pub initial_state: Option<String>,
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
    pub agglomerates: Vec<AgglomerateRow>,
    pub pair: Vec<PairRow>,
    pub global: Vec<GlobalRow>,
    /// The contact network over time (empty in files of builds before it
    /// was recorded).
    pub contacts: Vec<ContactRow>,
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
            for (k, v) in [("case", i.case.as_str()), ("kind", i.kind.as_str()), ("config", &i.config), ("tool", &i.tool), ("version", &i.version)] {
                write_attr_str(&r, k, v).map_err(werr(path, "/run"))?;
            }
            for (k, v) in [("ad", i.ad), ("gamma", i.gamma), ("da_over_rg0", i.da_over_rg0), ("x0", i.x0), ("nu", i.nu), ("dt", i.dt), ("t_end", i.t_end), ("shear_rate", i.shear_rate)] {
                write_attr_f64(&r, k, v).map_err(werr(path, "/run"))?;
            }
            write_attr_u32(&r, "grid", i.grid).map_err(werr(path, "/run@grid"))?;
            if let Some(rp) = i.particle_radius {
                write_attr_f64(&r, "particle_radius", rp).map_err(werr(path, "/run@particle_radius"))?;
            }
            if let Some(rx) = &i.relaxation {
                write_attr_str(&r, "relaxation", rx).map_err(werr(path, "/run@relaxation"))?;
            }
            if let Some(st) = &i.initial_state {
                write_attr_str(&r, "initial_state", st).map_err(werr(path, "/run@initial_state"))?;
            }
            let ts = create_group(&f, "timeseries").map_err(werr(path, "/timeseries"))?;
            macro_rules! series {
                ($name:literal, $rows:expr, $ty:ty) => {
                    let rows: Vec<[f64; <$ty>::WIDTH]> = $rows.iter().map(|r| r.to_array()).collect();
                    let d = write_rows(&ts, $name, &rows).map_err(werr(path, concat!("/timeseries/", $name)))?;
                    write_attr_str(&d, "columns", &<$ty>::COLUMNS.join(",")).map_err(werr(path, concat!("/timeseries/", $name, "@columns")))?;
                };
            }
            series!("agglomerates", self.agglomerates, AgglomerateRow);
            series!("pair", self.pair, PairRow);
            series!("global", self.global, GlobalRow);
            series!("contacts", self.contacts, ContactRow);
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
        crate::h5util::commit_sealed(&tmp, path)
    }

    /// Read and validate a run file (no damage to it can crash the process:
    /// [`crate::h5util::read_guarded`]).
    pub fn read(path: &Path) -> Result<Self, SchemaError> {
        crate::h5util::read_guarded(path, Self::read_unguarded)
    }

    fn read_unguarded(path: &Path) -> Result<Self, SchemaError> {
        let f = open(path)?;
        let version = check_schema_versions(&f, path, RUN_SCHEMA, 1..=RUN_SCHEMA_VERSION)?;
        let v2 = version >= 2;
        let finished = f.attr("finished").and_then(|a| a.read_scalar::<u8>()).map_err(|_| SchemaError::new(path, "/@finished", "missing attribute"))? != 0;
        let r = f.group("run").map_err(|_| SchemaError::new(path, "/run", "missing group"))?;
        let s = |k: &str| read_attr_str(&r, path, "/run", k);
        let x = |k: &str| read_attr_f64(&r, path, "/run", k);
        let info = RunInfo {
            case: s("case")?,
            kind: s("kind")?.parse().map_err(|e: String| SchemaError::new(path, "/run@kind", e))?,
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
            relaxation: if r.attr("relaxation").is_ok() { Some(s("relaxation")?) } else { None },
            initial_state: if r.attr("initial_state").is_ok() { Some(s("initial_state")?) } else { None },
        };
        let agglomerates: Vec<[f64; AgglomerateRow::WIDTH]> = read_rows(&f, path, "/timeseries/agglomerates", None)?;
        check_finite(path, "/timeseries/agglomerates", &agglomerates)?;
        let agglomerates = agglomerates.into_iter().map(AgglomerateRow::from_array).collect();
        let pair = read_rows(&f, path, "/timeseries/pair", None)?.into_iter().map(PairRow::from_array).collect();
        let global = read_rows(&f, path, "/timeseries/global", None)?.into_iter().map(GlobalRow::from_array).collect();
        let contacts = if link_exists(&f, "/timeseries/contacts") { read_rows(&f, path, "/timeseries/contacts", None)?.into_iter().map(ContactRow::from_array).collect() } else { Vec::new() };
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
        Ok(Self { info, finished, agglomerates, pair, global, contacts, snapshots, field_files })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn recorded_configs_compare_as_values_whatever_their_formatting() {
        let r = RunConfigRecord { agglomerate: "a/G1.h5".into(), ad: 133.0, da_over_rg0: 0.0, x0: 0.12075036270884143, grid: 24, t_end: 6.0, young: 200000.0, theta_crit: None, friction: None, sliding_stiffness: crate::SlidingStiffness::EffectiveShearModulus, sampling: crate::FluidSampling::Blob, blob_radius: 1.0, secondary_forces: crate::SecondaryForces::NONE, relaxed: false, initial_state_recorded: None, rg0_over_d: None, agglomerate_digest: None, agglomerate_b: None, agglomerate_b_digest: None, orientation: None };
        let p = Path::new("run.h5");
        assert_eq!(RunConfigRecord::parse(p, &r.to_json()).unwrap(), r);
        // As written by builds before the serde record (format! with spaces, integers without ".0").
        let old = r#"{"agglomerate": "a/G1.h5", "ad": 133, "da_over_rg0": 0, "x0": 0.12075036270884143, "grid": 24, "t_end": 6, "young": 200000}"#;
        assert_eq!(RunConfigRecord::parse(p, old).unwrap(), r, "older runs had no secondary forces and no relaxation");
        let on = RunConfigRecord { secondary_forces: crate::SecondaryForces::ALL, ..r.clone() };
        assert_eq!(RunConfigRecord::parse(p, &on.to_json()).unwrap(), on);
        assert_ne!(on, r);
        let digest = RunConfigRecord { agglomerate_digest: Some("0123456789abcdef".into()), ..r.clone() };
        assert_eq!(RunConfigRecord::parse(p, &digest.to_json()).unwrap(), digest);
        assert_ne!(digest, r, "the same file name with another content is another configuration");
        // A copy pair in the principal axes writes no second agglomerate or
        // orientation, so the records (and the committed summaries' digests
        // over them) of runs made before they existed stay as they were.
        assert!(!r.to_json().contains("agglomerate_b") && !r.to_json().contains("orientation"), "{}", r.to_json());
        let turned = RunConfigRecord { agglomerate_b: Some("a/G3.h5".into()), agglomerate_b_digest: Some("0".into()), orientation: Some(crate::Orientation { seed: 3, independent: true }), ..r.clone() };
        assert_eq!(RunConfigRecord::parse(p, &turned.to_json()).unwrap(), turned);
        assert_ne!(turned, r);
        let e = RunConfigRecord::parse(p, r#"{"ad": 1}"#).unwrap_err().to_string();
        assert!(e.contains("run.h5") && e.contains("/run@config") && e.contains("missing field"), "{e}");
    }

    #[test]
    fn series_rows_round_trip_through_their_storage_order() {
        let a = AgglomerateRow { time: 1.0, label: 2.0, n: 3.0, cx: 4.0, cy: 5.0, cz: 6.0, rg: 7.0, coordination: 8.0, mean_v: 9.0, mean_w: 10.0 };
        assert_eq!(a.to_array(), [1.0, 2.0, 3.0, 4.0, 5.0, 6.0, 7.0, 8.0, 9.0, 10.0]);
        assert_eq!(AgglomerateRow::from_array(a.to_array()), a);
        assert_eq!(AgglomerateRow::COLUMNS, ["time", "label", "N", "cx", "cy", "cz", "Rg", "coordination", "mean_v", "mean_w"]);
        assert_eq!(PairRow::COLUMNS, ["time", "cross_pairs", "compressive_force"]);
        assert_eq!(GlobalRow::COLUMNS, ["time", "agglomerates", "max_div", "kinetic_energy", "eps_min", "eps_mean"]);
        assert_eq!("pair".parse::<RunKind>(), Ok(RunKind::Pair));
        assert!("both".parse::<RunKind>().is_err());
    }
}
