//! The study configuration (`configs/paper.json` and friends): which
//! agglomerates, which cases, at what resolution. Validated completely
//! before any work starts; every error names the file, the field and the
//! problem.
use schemars::JsonSchema;
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

/// A bad configuration (exit status 2).
#[derive(Debug)]
pub struct ConfigError(pub String);

impl std::fmt::Display for ConfigError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{}", self.0)
    }
}

/// The whole study.
#[derive(Clone, Debug, Deserialize, Serialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct StudyConfig {
    /// Name shown in the report.
    pub name: String,
    /// The case table (cases.json of the study), relative to this file.
    pub cases: PathBuf,
    /// Case ids to run ("A.4", or a prefix pattern "B.*"); empty or absent: all.
    #[serde(default)]
    pub select: Vec<String>,
    /// Stage 1: where the study's agglomerates come from.
    pub stage1: Stage1,
    /// Stage 2: the shear-flow runs of the selected cases.
    pub stage2: Stage2,
    /// Stage 3: what the report draws.
    #[serde(default)]
    pub postproc: Postproc,
    /// The study's published results (relative to this file; e.g.
    /// `study_reference.json`): the report compares the runs with them.
    #[serde(default)]
    pub reference: Option<PathBuf>,
    /// Output folder (relative to the working directory; `--out` overrides).
    #[serde(default = "default_out")]
    pub out: PathBuf,
}

fn default_out() -> PathBuf {
    PathBuf::from("study-out")
}

/// Where the agglomerates come from.
#[derive(Clone, Debug, Deserialize, Serialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct Stage1 {
    /// Where the agglomerates come from.
    pub mode: Stage1Mode,
    /// Fractal dimension of the synthetic agglomerates (mode "synthetic";
    /// default: the case table's).
    #[serde(default)]
    #[schemars(extend("x-range" = "1 < d_f < 3"))]
    pub df: Option<f64>,
    /// Mean coordination number of the synthetic agglomerates (closed
    /// loops; ≤ 2 builds single-contact trees). Default: the study's 3.9
    /// (docs/methods.md §2).
    #[serde(default = "default_coordination")]
    #[schemars(extend("x-range" = "0 < C < 6"))]
    pub coordination: f64,
    /// Random seed of the synthetic agglomerates (mode "synthetic").
    #[serde(default)]
    pub seed: Option<u64>,
    /// Agglomerate files by name (mode "files"; relative to this config):
    /// every agglomerate the selected cases use, e.g. `{"G1": "G1.h5"}`.
    #[serde(default)]
    pub files: BTreeMap<String, PathBuf>,
    /// Replace the table's N0 and Rg0/d of some agglomerates (reduced runs).
    #[serde(default)]
    pub sizes: BTreeMap<String, AgglomerateSpec>,
    /// The turbulence run (mode "turbulence"; every field optional, see
    /// `turb-agglom default-config`). Its export list is replaced by the
    /// study's agglomerates and their N0.
    #[serde(default)]
    pub turbulence: turb_agglom::config::TurbConfig,
}

/// The study's mean coordination number (docs/methods.md §2).
pub fn default_coordination() -> f64 {
    3.9
}

/// Where stage 1's agglomerates come from (`stage1.mode`).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(try_from = "String", into = "&'static str")]
pub enum Stage1Mode {
    /// Tunable fractal agglomerates with the table's N0 and Rg0/d (`turb-agglom synth`).
    Synthetic,
    /// Grown in forced turbulence by turb-agglom; each study agglomerate is
    /// the grown one closest to its (N0, Rg0/d).
    Turbulence,
    /// Agglomerate files given in `stage1.files` (grown earlier, shipped,
    /// or the user's own), copied into the output folder.
    Files,
}

impl JsonSchema for Stage1Mode {
    fn schema_name() -> std::borrow::Cow<'static, str> {
        "Stage1Mode".into()
    }
    fn json_schema(_: &mut schemars::SchemaGenerator) -> schemars::Schema {
        schemars::json_schema!({
            "description": "Where stage 1's agglomerates come from: \"synthetic\" (tunable fractal agglomerates with the table's N0 and Rg0/d, `turb-agglom synth`), \"turbulence\" (grown in forced turbulence by turb-agglom; each study agglomerate is the grown one closest to its N0 and Rg0/d) or \"files\" (the agglomerate files of `stage1.files`).",
            "type": "string",
            "enum": ["synthetic", "turbulence", "files"]
        })
    }
}

impl TryFrom<String> for Stage1Mode {
    type Error = String;
    fn try_from(s: String) -> Result<Self, String> {
        match s.as_str() {
            "synthetic" => Ok(Stage1Mode::Synthetic),
            "turbulence" => Ok(Stage1Mode::Turbulence),
            "files" => Ok(Stage1Mode::Files),
            m => Err(format!("expected \"synthetic\", \"turbulence\" or \"files\", found \"{m}\"")),
        }
    }
}

impl From<Stage1Mode> for &'static str {
    fn from(m: Stage1Mode) -> Self {
        match m {
            Stage1Mode::Synthetic => "synthetic",
            Stage1Mode::Turbulence => "turbulence",
            Stage1Mode::Files => "files",
        }
    }
}

pub use data_schema::{AgglomerateSpec, Case};

/// Stage 1 as validated: the mode with the fields it uses, and nothing it
/// does not (the config file's [`Stage1`] keeps every mode's fields side by
/// side, for its schema and its error messages).
#[derive(Clone, Debug, PartialEq)]
pub enum Stage1Source {
    /// Synthetic agglomerates of fractal dimension `df` and mean coordination
    /// `coordination` from `seed`.
    Synthetic { df: f64, coordination: f64, seed: u64 },
    /// Grown in forced turbulence by this stage-1 configuration.
    Turbulence(Box<turb_agglom::config::TurbConfig>),
    /// Agglomerate files by name (relative to the study config).
    Files(BTreeMap<String, PathBuf>),
}

impl Stage1Source {
    /// The mode this is.
    pub fn mode(&self) -> Stage1Mode {
        match self {
            Stage1Source::Synthetic { .. } => Stage1Mode::Synthetic,
            Stage1Source::Turbulence(_) => Stage1Mode::Turbulence,
            Stage1Source::Files(_) => Stage1Mode::Files,
        }
    }
}

/// The shear-flow runs.
#[derive(Clone, Debug, Deserialize, Serialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct Stage2 {
    /// Grid nodes per direction of the shear domain (the study: 128).
    #[schemars(extend("x-range" = "even, ≥ 12"))]
    pub grid: usize,
    /// End time of every case (the study: 30).
    #[schemars(extend("x-unit" = "time", "x-range" = "> 0"))]
    pub t_end: f64,
    /// Time step of the flow and the coupling (the study's).
    #[serde(default = "shear_collide::run::defaults::dt")]
    #[schemars(extend("x-unit" = "time", "x-range" = "> 0"))]
    pub dt: f64,
    /// Kinematic viscosity ν of the fluid (the study's).
    #[serde(default = "shear_collide::run::defaults::nu")]
    #[schemars(extend("x-unit" = "length²/time", "x-range" = "> 0"))]
    pub nu: f64,
    /// Time between diagnostics rows of the run file.
    #[serde(default = "shear_collide::run::defaults::diag_every")]
    #[schemars(extend("x-unit" = "time", "x-range" = "> 0"))]
    pub diag_every: f64,
    /// Time between particle snapshots of the run file.
    #[serde(default = "shear_collide::run::defaults::snapshot_every")]
    #[schemars(extend("x-unit" = "time", "x-range" = "> 0"))]
    pub snapshot_every: f64,
    /// Field snapshot times (default: the end time).
    #[serde(default)]
    #[schemars(extend("x-unit" = "time", "x-range" = "0 … t_end"))]
    pub field_times: Vec<f64>,
    /// Steps between checkpoints of a case (0: none).
    #[serde(default = "shear_collide::run::defaults::checkpoint_every")]
    pub checkpoint_every: u64,
    /// Blob radius of the coupling in units of Δx (docs/methods.md §3; default: the
    /// same length on every grid, 6 Δx at 128³, `shear_collide::run::defaults`).
    #[serde(default)]
    #[schemars(extend("x-unit" = "Δx", "x-range" = "> 0, support inside the domain"))]
    pub blob_radius: Option<f64>,
    /// The secondary fluid forces (docs/methods.md §1.4; default: all four, as the
    /// study), e.g. `{"saffman": false}`.
    #[serde(default)]
    pub forces: data_schema::SecondaryForces,
    /// How each agglomerate's contacts are prepared before t = 0:
    /// "relaxed_at_growth" (default: relaxed at rest at the agglomerate
    /// file's own γ, then given the case's), "relaxed_at_case", "as_grown",
    /// or {"relaxed_at": {"gamma": G, "max_steps": N}} (docs/methods.md).
    #[serde(default = "shear_collide::run::defaults::initial_state")]
    pub initial_state: data_schema::InitialState,
    /// Which Rg0 turns a case's Ad into γ = Ad μ S Rg0: "study" (default:
    /// the case table's Rg0/d, so every agglomerate sees the study's five
    /// surface energies) or "agglomerate" (the agglomerate's own Rg0).
    #[serde(default)]
    pub ad_rg0: AdRg0,
    /// Young's modulus E of the particles in every case (default: the
    /// agglomerate file's; the study configs state it; docs/methods.md §1.3).
    #[serde(default)]
    #[schemars(extend("x-unit" = "pressure", "x-range" = "> 0"))]
    pub young: Option<f64>,
    /// Critical rolling angle θ_crit (rad) of the particles in every case
    /// (default: the agglomerate file's — the shipped grown agglomerates
    /// carry their growth's 0.01, the synthetic ones docs/methods.md §1.3's 0.04).
    #[serde(default)]
    #[schemars(extend("x-unit" = "rad", "x-range" = "(0, π/2)"))]
    pub theta_crit: Option<f64>,
    /// Sliding friction coefficient μ_f of the particles in every case
    /// (default: the agglomerate file's; docs/methods.md §1.3 gives 0.3).
    #[serde(default)]
    #[schemars(extend("x-range" = "≥ 0"))]
    pub friction: Option<f64>,
    /// The sliding spring's stiffness: "8G*a" (Marshall's effective shear
    /// modulus, docs/methods.md §1.2, the default) or "8Ga" (the particles' own
    /// shear modulus, as the study prints it; 3.5 times stiffer at σ = 0.25).
    #[serde(default)]
    pub sliding_stiffness: data_schema::SlidingStiffness,
    /// How the fluid velocity, vorticity and acceleration are sampled at
    /// the particles: "blob" (averaged with the normalised blob weights,
    /// the default) or "centroid" (interpolated trilinearly at the particle
    /// centre, the study's wording); docs/methods.md §3.
    #[serde(default)]
    pub sampling: data_schema::FluidSampling,
    /// Ensembles (docs/methods.md §4, "Orientations and unequal pairs"):
    /// every selected case runs in `count` random orientations, as the
    /// cases `<id>-o1` … `<id>-o<count>`; absent: each case once, in the
    /// principal axes, as the study.
    #[serde(default)]
    pub orientations: Option<Orientations>,
    /// Ensembles over agglomerates of one class (docs/methods.md §4,
    /// "Orientations and unequal pairs"): every selected case runs on
    /// `count` agglomerates of its class, as the cases `<id>-m1` (the
    /// class's own, e.g. G1) … `<id>-m<count>` (G1-m2 …), before any
    /// orientations (`<id>-m2-o3`). Stage 1 provides the members: grown,
    /// the next-nearest candidates to the class's (N0, Rg0/d) in turn;
    /// synthetic, with seeds seed + 1, seed + 2, …; from files, as
    /// `stage1.files` entries named `G1-m2` …. Absent: one agglomerate per
    /// class, as the study.
    #[serde(default)]
    pub members: Option<Members>,
}

/// `stage2.members`: K agglomerates per class.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Deserialize, Serialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct Members {
    /// Agglomerates per class, K (the class's own included).
    #[schemars(extend("x-range" = "1 … 100"))]
    pub count: u32,
}

/// The name of member `k` (1 …) of agglomerate class `class`: the class's
/// own for k = 1, else `<class>-m<k>`.
pub fn member_name(class: &str, k: u32) -> String {
    if k <= 1 {
        class.to_string()
    } else {
        format!("{class}-m{k}")
    }
}

pub use postproc::ensemble::member_of;

/// Each case on `m.count` agglomerates of its class, as `<id>-m<k>` on
/// [`member_name`]`(class, k)` (a pair of two agglomerates: the first
/// one's members, the second kept), in case order.
pub fn expand_members(cases: &[Case], m: Members) -> Vec<Case> {
    cases
        .iter()
        .flat_map(|c| (1..=m.count).map(move |k| Case { id: format!("{}-m{k}", c.id), agglomerate: member_name(&c.agglomerate, k), ..c.clone() }))
        .collect()
}

/// `stage2.orientations`: K seeded random orientations per case.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Deserialize, Serialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct Orientations {
    /// Orientations per case, K.
    #[schemars(extend("x-range" = "1 … 1000"))]
    pub count: u32,
    /// Seed of the first orientation; orientation k (1 … K) uses seed + k − 1.
    #[serde(default = "first_seed")]
    pub seed: u64,
    /// Pairs: each copy draws its own rotation (true) or both share one (false, the default).
    #[serde(default)]
    pub independent: bool,
}

fn first_seed() -> u64 {
    1
}

/// Which Rg0 sets γ from a case's Ad (`stage2.ad_rg0`).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Deserialize, Serialize, JsonSchema)]
#[serde(rename_all = "lowercase")]
pub enum AdRg0 {
    /// The study's Rg0 of the case's agglomerate (the case table's `Rg0_over_d`).
    #[default]
    Study,
    /// The Rg0 of the agglomerate file the case runs on.
    Agglomerate,
}

/// What the report draws.
#[derive(Clone, Debug, Deserialize, Serialize, Default, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct Postproc {
    /// Cases that get the per-run figures (default: every case).
    #[serde(default)]
    pub figures_for: Vec<String>,
}

/// A loaded, validated study: the config, its cases in order, the agglomerates.
#[derive(Clone, Debug)]
pub struct Study {
    pub path: PathBuf,
    /// The configuration as the file gives it.
    pub config: StudyConfig,
    /// Its stage 1, validated: the mode with its own fields.
    pub stage1: Stage1Source,
    pub cases_path: PathBuf,
    /// Selected cases in table order (singles, then pairs); the Slurm array index.
    pub cases: Vec<Case>,
    /// Agglomerates the selected cases need, with their sizes.
    pub agglomerates: BTreeMap<String, AgglomerateSpec>,
    pub out: PathBuf,
    /// The reference (config `reference`): its resolved path and content.
    pub reference: Option<(PathBuf, postproc::compare::Reference)>,
}

fn err(path: &Path, field: &str, problem: impl std::fmt::Display) -> ConfigError {
    ConfigError(format!("{}: {field}: {problem}", path.display()))
}

/// Each case `o.count` times, as `<id>-o<k>` with orientation seed
/// `o.seed + k − 1` (k = 1 … count), in case order.
pub fn expand_orientations(cases: &[Case], o: Orientations) -> Vec<Case> {
    cases
        .iter()
        .flat_map(|c| {
            (1..=o.count as u64).map(move |k| Case {
                id: format!("{}-o{k}", c.id),
                orientation: Some(data_schema::Orientation { seed: o.seed.wrapping_add(k - 1), independent: o.independent }),
                ..c.clone()
            })
        })
        .collect()
}

/// Whether case `id` matches a selection pattern: an id, or a prefix ending in `*`.
pub fn matches(pattern: &str, id: &str) -> bool {
    match pattern.strip_suffix('*') {
        Some(prefix) => id.starts_with(prefix),
        None => pattern == id,
    }
}

impl Study {
    /// Parse and validate a config file.
    pub fn load(path: &Path, out_override: Option<&Path>) -> Result<Self, ConfigError> {
        let text = std::fs::read_to_string(path).map_err(|e| ConfigError(format!("{}: cannot read ({e})", path.display())))?;
        Self::from_text(path, &text, out_override)
    }

    /// Parse and validate config text (`path` names it in errors and anchors relative paths).
    pub fn from_text(path: &Path, text: &str, out_override: Option<&Path>) -> Result<Self, ConfigError> {
        let mut de = serde_json::Deserializer::from_str(text);
        let config: StudyConfig = serde_path_to_error::deserialize(&mut de).map_err(|e| {
            let at = e.path().to_string();
            if at == "." {
                ConfigError(format!("{}: {}", path.display(), e.inner()))
            } else {
                ConfigError(format!("{}: {at}: {}", path.display(), e.inner()))
            }
        })?;
        let s1 = &config.stage1;
        let source = match s1.mode {
            Stage1Mode::Turbulence => {
                s1.turbulence.validate().map_err(|(f, p)| err(path, &format!("stage1.turbulence.{f}"), p))?;
                Stage1Source::Turbulence(Box::new(s1.turbulence.clone()))
            }
            Stage1Mode::Synthetic => match (s1.df, s1.seed) {
                (Some(df), Some(seed)) => Stage1Source::Synthetic { df, coordination: s1.coordination, seed },
                (df, _) => {
                    let field = if df.is_none() { "df" } else { "seed" };
                    return Err(err(path, "stage1", format!("missing field `{field}` (mode \"synthetic\" needs it)")));
                }
            },
            Stage1Mode::Files => Stage1Source::Files(s1.files.clone()),
        };
        if let Some(df) = s1.df.filter(|df| !(*df > 1.0 && *df <= 3.0)) {
            return Err(err(path, "stage1.df", format!("expected 1 < d_f ≤ 3, found {df}")));
        }
        if s1.mode != Stage1Mode::Files && !s1.files.is_empty() {
            return Err(err(path, "stage1.files", format!("only used by mode \"files\" (the mode is \"{}\")", <&str>::from(s1.mode))));
        }
        if !(s1.coordination > 0.0 && s1.coordination < 6.0) {
            return Err(err(path, "stage1.coordination", format!("expected 0 < C < 6 (≤ 2: single-contact trees), found {}", s1.coordination)));
        }
        let s2 = &config.stage2;
        if s2.grid < 12 || s2.grid % 2 != 0 || s2.grid > 512 {
            return Err(err(path, "stage2.grid", format!("expected an even number from 12 to 512, found {}", s2.grid)));
        }
        for (name, v) in [("stage2.t_end", s2.t_end), ("stage2.dt", s2.dt), ("stage2.nu", s2.nu), ("stage2.diag_every", s2.diag_every), ("stage2.snapshot_every", s2.snapshot_every)] {
            if !(v > 0.0 && v.is_finite()) {
                return Err(err(path, name, format!("expected a positive number, found {v}")));
            }
        }
        if let Some(e) = s2.young.filter(|e| !(*e > 0.0 && e.is_finite())) {
            return Err(err(path, "stage2.young", format!("expected a positive number, found {e}")));
        }
        if let Some(t) = s2.theta_crit.filter(|t| !data_schema::Material::theta_crit_override_ok(*t)) {
            return Err(err(path, "stage2.theta_crit", format!("expected an angle in (0, π/2) rad, found {t}")));
        }
        if let Some(mu) = s2.friction.filter(|mu| !data_schema::Material::friction_override_ok(*mu)) {
            return Err(err(path, "stage2.friction", format!("expected a number ≥ 0, found {mu}")));
        }
        if let Some(t) = s2.field_times.iter().find(|t| !(**t >= 0.0 && **t <= s2.t_end)) {
            return Err(err(path, "stage2.field_times", format!("{t} is outside 0..t_end = {}", s2.t_end)));
        }
        let base = path.parent().unwrap_or(Path::new("."));
        let cases_path = base.join(&config.cases);
        let (all, table_aggs) = read_cases(&cases_path).map_err(|e| err(path, "cases", e.0))?;
        for p in &config.select {
            if !all.iter().any(|c| matches(p, &c.id)) {
                return Err(err(path, "select", format!("\"{p}\" matches no case of {}", cases_path.display())));
            }
        }
        for p in &config.postproc.figures_for {
            if !all.iter().any(|c| matches(p, &c.id)) {
                return Err(err(path, "postproc.figures_for", format!("\"{p}\" matches no case")));
            }
        }
        let mut cases: Vec<Case> = all.into_iter().filter(|c| config.select.is_empty() || config.select.iter().any(|p| matches(p, &c.id))).collect();
        if let Some(m) = s2.members {
            if !(1..=100).contains(&m.count) {
                return Err(err(path, "stage2.members.count", format!("expected 1 to 100, found {}", m.count)));
            }
            cases = expand_members(&cases, m);
        }
        if let Some(o) = s2.orientations {
            if !(1..=1000).contains(&o.count) {
                return Err(err(path, "stage2.orientations.count", format!("expected 1 to 1000, found {}", o.count)));
            }
            cases = expand_orientations(&cases, o);
        }
        for (g, spec) in &s1.sizes {
            if !table_aggs.contains_key(g) {
                return Err(err(path, &format!("stage1.sizes.{g}"), format!("no agglomerate \"{g}\" in {}", cases_path.display())));
            }
            if spec.n0 < 2 || !(spec.rg0_over_d > 0.0) {
                return Err(err(path, &format!("stage1.sizes.{g}"), "expected N0 ≥ 2 and Rg0_over_d > 0"));
            }
        }
        let mut agglomerates = BTreeMap::new();
        for name in cases.iter().flat_map(|c| std::iter::once(&c.agglomerate).chain(&c.agglomerate_b)) {
            // A member (G1-m2) has its class's size.
            let class = member_of(name).0;
            let spec = [name.as_str(), class].iter().find_map(|n| s1.sizes.get(*n).or(table_aggs.get(*n))).copied().expect("read_cases checked every case's agglomerate");
            agglomerates.insert(name.clone(), spec);
        }
        if let Stage1Source::Files(files) = &source {
            // Every file the cases need is there and readable, before any work.
            for g in agglomerates.keys() {
                let Some(f) = files.get(g) else {
                    return Err(err(path, "stage1.files", format!("no file for {g} (the selected cases use {})", agglomerates.keys().cloned().collect::<Vec<_>>().join(", "))));
                };
                data_schema::AgglomerateFile::read(&base.join(f)).map_err(|e| err(path, &format!("stage1.files.{g}"), e))?;
            }
        }
        let out = out_override.map(Path::to_path_buf).unwrap_or_else(|| config.out.clone());
        let reference = match &config.reference {
            Some(r) => {
                let p = base.join(r);
                let reference = postproc::compare::Reference::read(&p).map_err(|e| err(path, "reference", e))?;
                Some((p, reference))
            }
            None => None,
        };
        Ok(Study { path: path.to_path_buf(), config, stage1: source, cases_path, cases, agglomerates, out, reference })
    }

    pub fn agglomerate_dir(&self) -> PathBuf {
        self.out.join("agglomerates")
    }

    /// The agglomerate file of `name` in mode "files" (resolved against the config's folder).
    pub fn agglomerate_source(&self, name: &str) -> Option<PathBuf> {
        let base = self.path.parent().unwrap_or(Path::new("."));
        match &self.stage1 {
            Stage1Source::Files(files) => files.get(name).map(|f| base.join(f)),
            _ => None,
        }
    }

    /// Stage 1's own output (mode "turbulence").
    pub fn stage1_dir(&self) -> PathBuf {
        self.out.join("stage1")
    }

    pub fn case_dir(&self, c: &Case) -> PathBuf {
        self.out.join("cases").join(&c.id)
    }

    pub fn results_dir(&self) -> PathBuf {
        self.out.join("results")
    }

    /// Steps of one case.
    pub fn steps_per_case(&self) -> u64 {
        (self.config.stage2.t_end / self.config.stage2.dt).round() as u64
    }
}

/// Read the study's case table: cases in order (singles, then pairs) and the agglomerates.
pub fn read_cases(path: &Path) -> Result<(Vec<Case>, BTreeMap<String, AgglomerateSpec>), ConfigError> {
    let table = data_schema::CaseTable::read(path).map_err(ConfigError)?;
    Ok((table.cases(), table.agglomerates))
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A study config text beside the shipped `configs/cases.json`.
    fn load(stage1: &str) -> Result<Study, ConfigError> {
        let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../configs/test-study.json");
        let text = format!(r#"{{"name": "t", "cases": "cases.json", "select": ["A.4"], "stage1": {stage1}, "stage2": {{"grid": 16, "t_end": 1}}}}"#);
        Study::from_text(&path, &text, None)
    }

    #[test]
    fn stage1_is_validated_into_its_mode_with_its_fields() {
        let s = load(r#"{"mode": "synthetic", "df": 2.2, "seed": 7}"#).unwrap();
        assert_eq!(s.stage1, Stage1Source::Synthetic { df: 2.2, coordination: 3.9, seed: 7 });
        assert_eq!(s.stage1.mode(), Stage1Mode::Synthetic);
        assert_eq!(s.agglomerate_source("G1"), None);

        let s = load(r#"{"mode": "files", "files": {"G1": "../data/agglomerates/G1.h5"}}"#).unwrap();
        let Stage1Source::Files(files) = &s.stage1 else { panic!("files mode: {:?}", s.stage1) };
        assert_eq!(files.len(), 1);
        assert!(s.agglomerate_source("G1").is_some_and(|p| p.ends_with("../data/agglomerates/G1.h5")));
        assert_eq!(s.agglomerate_source("G3"), None);

        let s = load(r#"{"mode": "turbulence", "turbulence": {"grid": 32}}"#).unwrap();
        let Stage1Source::Turbulence(t) = &s.stage1 else { panic!("turbulence mode: {:?}", s.stage1) };
        assert_eq!(t.grid, 32);
    }

    #[test]
    fn a_mode_without_its_fields_is_refused() {
        let e = load(r#"{"mode": "synthetic", "df": 2.2}"#).unwrap_err().0;
        assert!(e.ends_with("test-study.json: stage1: missing field `seed` (mode \"synthetic\" needs it)"), "{e}");
        let e = load(r#"{"mode": "synthetic", "seed": 1}"#).unwrap_err().0;
        assert!(e.ends_with("stage1: missing field `df` (mode \"synthetic\" needs it)"), "{e}");
        let e = load(r#"{"mode": "files"}"#).unwrap_err().0;
        assert!(e.contains("stage1.files: no file for G1"), "{e}");
    }
}
