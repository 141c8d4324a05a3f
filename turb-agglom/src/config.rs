//! Stage-1 configuration (docs/methods.md §2): a plain serde struct, defaults
//! beside the fields, unknown fields rejected.
//!
//! **Default adhesion.** `surface_energy` = 0.3. With the study's strongest
//! shear-flow adhesion, γ = 0.0577 (Ad ≈ 1000 for G1), measured at 128³
//! (ν = 0.0067, 46,656 particles), collisions stick and nearly every
//! particle is in an agglomerate within ten time units, but the largest
//! agglomerate levels off at about 100 particles (90–194 from t ≈ 5 after
//! seeding) because the turbulence breaks larger ones up. The pull-off
//! force, the rolling and the sliding resistance all scale with γ, so the
//! default is raised 5.2× to the strongest adhesion docs/methods.md §1.3 allows at
//! E = 2e5: a0/r = 0.0998 (≲ 0.1). The 128³ result with this default is in
//! the README (stage 1).
use crate::spectral::Dealias;
use serde::{Deserialize, Serialize};

/// Stage 1's configuration (`turb-agglom default-config` prints it; every
/// field optional).
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq, schemars::JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct TurbConfig {
    /// Fourier modes per axis (N³ grid).
    #[serde(default = "d::grid")]
    #[schemars(extend("x-range" = "even, ≥ 8"))]
    pub grid: usize,
    /// Kinematic viscosity ν. Default 0.0048, measured at 128³ with the
    /// other defaults (P = 1, phase shift, spin-up to t = 20): Re_λ =
    /// 95.6 ± 4.6 and k_max η = 1.108 over t = 10–20 (ν = 0.0067 gave
    /// 83.4 ± 3.0 and 1.42).
    #[serde(default = "d::nu")]
    #[schemars(extend("x-unit" = "length²/time", "x-range" = "> 0"))]
    pub nu: f64,
    /// Energy injection rate P of the band forcing.
    #[serde(default = "d::power")]
    #[schemars(extend("x-unit" = "length²/time³", "x-range" = "> 0"))]
    pub power: f64,
    /// Forcing band radius k_f.
    #[serde(default = "d::k_force")]
    #[schemars(extend("x-unit" = "1/length", "x-range" = "> 0"))]
    pub k_force: f64,
    /// "phase_shift" (default) or "two_thirds".
    #[serde(default = "d::dealias")]
    pub dealias: Dealias,
    /// CFL number (Δt = cfl / Σ_i max|u_i|/Δx).
    #[serde(default = "d::cfl")]
    #[schemars(extend("x-range" = "> 0"))]
    pub cfl: f64,
    /// Largest Δt.
    #[serde(default = "d::dt_max")]
    #[schemars(extend("x-unit" = "time", "x-range" = "> 0"))]
    pub dt_max: f64,
    /// Seed of the initial field, the phase shifts and the particle positions.
    #[serde(default = "d::seed")]
    pub seed: u64,
    /// r.m.s. velocity of the random initial field.
    #[serde(default = "d::u0")]
    #[schemars(extend("x-unit" = "length/time", "x-range" = "> 0"))]
    pub initial_u_rms: f64,
    /// Peak wavenumber of the random initial field's spectrum.
    #[serde(default = "d::k_peak")]
    #[schemars(extend("x-unit" = "1/length", "x-range" = "> 0"))]
    pub initial_k_peak: f64,
    /// Spin-up duration (no particles). Default 10: at 128³ the turbulence
    /// is stationary after a few large-eddy times (T_L ≈ 0.92); over t =
    /// 5–10 Re_λ = 96.6 ± 2.4 (docs/stage1-calibration.md).
    #[serde(default = "d::spinup_time")]
    #[schemars(extend("x-unit" = "time", "x-range" = "≥ 0"))]
    pub spinup_time: f64,
    /// The spin-up's last `stats_window` time units are averaged.
    #[serde(default = "d::stats_window")]
    #[schemars(extend("x-unit" = "time", "x-range" = "≥ 0"))]
    pub stats_window: f64,
    /// Time between statistics records (spin-up and growth).
    #[serde(default = "d::stats_every")]
    #[schemars(extend("x-unit" = "time", "x-range" = "> 0"))]
    pub stats_every: f64,
    /// Number of particles.
    #[serde(default = "d::particles")]
    #[schemars(extend("x-range" = "≥ 0"))]
    pub particles: usize,
    /// Surface energy γ of the particles (d = 0.04 and ρp/ρf = 10 are the
    /// study's; the fields below default to `data_schema::Material`'s).
    #[serde(default = "d::surface_energy")]
    #[schemars(extend("x-unit" = "energy/length²", "x-range" = "≥ 0"))]
    pub surface_energy: f64,
    /// Young's modulus E during growth (docs/methods.md §1.3; not stated by the study).
    #[serde(default = "data_schema::material::defaults::young")]
    #[schemars(extend("x-unit" = "pressure", "x-range" = "> 0"))]
    pub young: f64,
    /// Sliding friction coefficient μ_f during growth (not stated by the study).
    #[serde(default = "data_schema::material::defaults::friction")]
    #[schemars(extend("x-range" = "≥ 0"))]
    pub friction: f64,
    /// Critical rolling angle θ_crit during growth (rad; not stated by the
    /// study). Default 0.01, calibrated (docs/stage1-calibration.md):
    /// rolling yields four times sooner than at the shear-flow default 0.04,
    /// so colliding agglomerates restructure and close loops — the study's
    /// mean coordination 3.9 — where 0.04 leaves 3.5–3.7. It lies below
    /// the 0.02–0.06 usually quoted (`data_schema::material`), a choice the
    /// study does not state.
    #[serde(default = "d::theta_crit")]
    #[schemars(extend("x-unit" = "rad", "x-range" = "≥ 0"))]
    pub theta_crit: f64,
    /// Tsuji normal damping coefficient α during growth (not stated by the study).
    #[serde(default = "data_schema::material::defaults::damping")]
    #[schemars(extend("x-range" = "≥ 0"))]
    pub damping: f64,
    /// Two-way coupling (false: one-way).
    #[serde(default = "d::two_way")]
    pub two_way: bool,
    /// Blob radius of the particle–fluid coupling in units of Δx (docs/methods.md §3).
    #[serde(default = "d::blob_radius")]
    #[schemars(extend("x-unit" = "Δx", "x-range" = "> 0"))]
    pub blob_radius: f64,
    /// The secondary fluid forces (docs/methods.md §1.4; default: all four, as the study).
    #[serde(default)]
    pub forces: data_schema::SecondaryForces,
    /// Growth duration after seeding. Default 17.5, calibrated
    /// (docs/stage1-calibration.md): at 128³ with θ_crit = 0.01 the fit
    /// over N ≥ 2 gives d_f = 2.06 (study 2.12 ± 0.10) and the mean
    /// coordination over N ≥ 100 4.02 (3.9 ± 0.4) at that time, and the
    /// agglomerates exported for G1, G2, G3 lie 0.04, 0.06, 0.22 from the
    /// study's (N0, Rg0/d); the shipped `data/agglomerates/` are those.
    #[serde(default = "d::grow_time")]
    #[schemars(extend("x-unit" = "time", "x-range" = "> 0"))]
    pub grow_time: f64,
    /// Stop the growth early once the largest agglomerate has this many particles.
    #[serde(default)]
    pub stop_at_size: Option<usize>,
    /// Smallest agglomerate in the fractal fit. Default 2: all agglomerates,
    /// as the study's Figure 1 (docs/methods.md §2); the fit over N ≥ 20 is reported
    /// beside it.
    #[serde(default = "d::fit_min_size")]
    pub fit_min_size: usize,
    /// Agglomerates to export: a name and either a target size (the
    /// agglomerate closest in N) or a rank (1 = the largest); each
    /// agglomerate is exported once (ranks are taken first).
    #[serde(default = "d::export")]
    pub export: Vec<ExportTarget>,
    /// Steps between checkpoints.
    #[serde(default = "d::checkpoint_every")]
    pub checkpoint_every: u64,
}

/// One agglomerate to export from the grown population.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq, schemars::JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct ExportTarget {
    /// The agglomerate's name (its file is NAME.h5).
    pub name: String,
    /// The target N: the agglomerate closest to it is exported.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub size: Option<usize>,
    /// With `size`, the target Rg/d: then the agglomerate closest jointly in
    /// (N, Rg/d) is exported (docs/methods.md §2; [`crate::export::target_distance`]).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub rg_over_d: Option<f64>,
    /// With `size`, the target second moment of coordination μ(coordination)
    /// (docs/methods.md §2, §5; below 1 when the rim is less coordinated
    /// than the core, the study's A.4 about 0.9): then the agglomerate
    /// closest jointly in N, Rg/d (if given) and μ is exported.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub coordination_moment: Option<f64>,
    /// The k-th largest agglomerate instead.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub rank: Option<usize>,
}

impl ExportTarget {
    /// The agglomerate closest to `n` particles.
    pub fn by_size(name: &str, n: usize) -> Self {
        Self { name: name.into(), size: Some(n), rg_over_d: None, coordination_moment: None, rank: None }
    }
    /// The agglomerate closest jointly to `n` particles and `rg_over_d`.
    pub fn by_size_and_rg(name: &str, n: usize, rg_over_d: f64) -> Self {
        Self { name: name.into(), size: Some(n), rg_over_d: Some(rg_over_d), coordination_moment: None, rank: None }
    }
    /// This target, also closest to the second moment of coordination `mu`.
    pub fn with_coordination_moment(self, mu: f64) -> Self {
        Self { coordination_moment: Some(mu), ..self }
    }
    /// The `k`-th largest agglomerate (1 = the largest).
    pub fn by_rank(name: &str, k: usize) -> Self {
        Self { name: name.into(), size: None, rg_over_d: None, coordination_moment: None, rank: Some(k) }
    }
}

mod d {
    use super::*;
    pub fn grid() -> usize {
        128
    }
    pub fn nu() -> f64 {
        0.0048
    }
    pub fn power() -> f64 {
        1.0
    }
    pub fn k_force() -> f64 {
        2.5
    }
    pub fn dealias() -> Dealias {
        Dealias::PhaseShift
    }
    pub fn cfl() -> f64 {
        1.0
    }
    pub fn dt_max() -> f64 {
        0.02
    }
    pub fn seed() -> u64 {
        1
    }
    pub fn u0() -> f64 {
        1.0
    }
    pub fn k_peak() -> f64 {
        3.0
    }
    pub fn spinup_time() -> f64 {
        10.0
    }
    pub fn stats_window() -> f64 {
        5.0
    }
    pub fn stats_every() -> f64 {
        0.1
    }
    pub fn particles() -> usize {
        46656
    }
    pub fn surface_energy() -> f64 {
        0.3
    }
    pub fn two_way() -> bool {
        true
    }
    pub fn blob_radius() -> f64 {
        1.0
    }
    pub fn grow_time() -> f64 {
        17.5
    }
    pub fn fit_min_size() -> usize {
        2
    }
    pub fn theta_crit() -> f64 {
        0.01
    }
    pub fn export() -> Vec<ExportTarget> {
        // The study's three (docs/methods.md §2), by joint closeness in (N, Rg/d).
        [("G1", 328, 4.81), ("G2", 269, 4.40), ("G3", 577, 6.17)].iter().map(|(n, s, g)| ExportTarget::by_size_and_rg(n, *s, *g)).collect()
    }
    pub fn checkpoint_every() -> u64 {
        200
    }
}

impl Default for TurbConfig {
    fn default() -> Self {
        serde_json::from_str("{}").expect("all fields have defaults")
    }
}

impl TurbConfig {
    /// The particle material (docs/methods.md §1.3): this config's adhesion,
    /// stiffness, friction, rolling limit and damping, the rest the defaults.
    pub fn material(&self) -> data_schema::Material {
        data_schema::Material { surface_energy: self.surface_energy, young: self.young, friction: self.friction, theta_crit: self.theta_crit, damping: self.damping, ..data_schema::Material::default() }
    }

    /// The parameters a spun-up field depends on: recorded in the field and
    /// in checkpoints, and compared when either is read back.
    pub fn field_params(&self) -> [(&'static str, f64); 5] {
        [("grid", self.grid as f64), ("nu", self.nu), ("power", self.power), ("k_force", self.k_force), ("dealias", self.dealias as u8 as f64)]
    }

    /// Read a JSON config; errors name the file and the field.
    pub fn load(path: &std::path::Path) -> Result<Self, String> {
        let text = std::fs::read_to_string(path).map_err(|e| format!("{}: cannot read ({e})", path.display()))?;
        let c: Self = serde_json::from_str(&text).map_err(|e| format!("{}: {e}", path.display()))?;
        c.validate().map_err(|(f, p)| format!("{}: {f}: {p}", path.display()))?;
        Ok(c)
    }

    /// Semantic checks: (field, problem).
    pub fn validate(&self) -> Result<(), (String, String)> {
        let bad = |f: &str, p: String| Err((f.to_string(), p));
        if self.grid < 8 || self.grid > 512 || self.grid % 2 != 0 {
            return bad("grid", format!("expected an even number in 8..=512, found {}", self.grid));
        }
        for (f, v) in [("nu", self.nu), ("cfl", self.cfl), ("dt_max", self.dt_max), ("stats_every", self.stats_every), ("initial_u_rms", self.initial_u_rms), ("initial_k_peak", self.initial_k_peak), ("surface_energy", self.surface_energy)] {
            if !(v > 0.0 && v.is_finite()) {
                return bad(f, format!("expected a positive number, found {v}"));
            }
        }
        for (f, v) in [("power", self.power), ("spinup_time", self.spinup_time), ("stats_window", self.stats_window), ("grow_time", self.grow_time)] {
            if !(v >= 0.0 && v.is_finite()) {
                return bad(f, format!("expected a number ≥ 0, found {v}"));
            }
        }
        if self.k_force < 1.0 || self.k_force >= self.grid as f64 / 3.0 {
            return bad("k_force", format!("expected 1 ≤ k_f < N/3 = {:.1}, found {}", self.grid as f64 / 3.0, self.k_force));
        }
        if self.cfl > 2.0 {
            return bad("cfl", format!("RK4 is unstable for advection beyond CFL ≈ 2.8 (and inaccurate well before); expected ≤ 2, found {}", self.cfl));
        }
        if self.stats_window > self.spinup_time {
            return bad("stats_window", format!("longer than the spin-up ({} > {})", self.stats_window, self.spinup_time));
        }
        // The blob support must fit the periodic box.
        let g = dem::grid::UniformGrid::periodic_cube(self.grid, crate::spectral::BOX);
        if let Err(e) = dem::coupling::BlobSpreader::check(&g, self.blob_radius * g.spacing[0], dem::coupling::BLOB_CUTOFF) {
            return bad("blob_radius", format!("{} Δx: {e}", self.blob_radius));
        }
        self.material().validate()?;
        if self.fit_min_size < 2 {
            return bad("fit_min_size", format!("expected ≥ 2, found {}", self.fit_min_size));
        }
        for (k, e) in self.export.iter().enumerate() {
            if e.name.is_empty() || e.name.contains(['/', '\\']) {
                return bad(&format!("export[{k}].name"), format!("expected a plain file name, found {:?}", e.name));
            }
            match (e.size, e.rank) {
                (Some(n), None) if n >= 2 => {}
                (None, Some(r)) if r >= 1 => {}
                _ => return bad(&format!("export[{k}]"), format!("expected either \"size\" ≥ 2 or \"rank\" ≥ 1, found size {:?}, rank {:?}", e.size, e.rank)),
            }
            match (e.rg_over_d, e.size) {
                (Some(g), Some(_)) if !(g > 0.0 && g.is_finite()) => return bad(&format!("export[{k}].rg_over_d"), format!("expected a positive number, found {g}")),
                (Some(_), None) => return bad(&format!("export[{k}].rg_over_d"), "needs \"size\" (it refines a target size)".into()),
                _ => {}
            }
            match (e.coordination_moment, e.size) {
                (Some(m), Some(_)) if !(m > 0.0 && m.is_finite()) => return bad(&format!("export[{k}].coordination_moment"), format!("expected a positive number, found {m}")),
                (Some(_), None) => return bad(&format!("export[{k}].coordination_moment"), "needs \"size\" (it refines a target size)".into()),
                _ => {}
            }
        }
        if self.checkpoint_every == 0 {
            return bad("checkpoint_every", "expected ≥ 1".into());
        }
        Ok(())
    }
}
