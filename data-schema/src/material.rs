//! Particle material and the units of the study (docs/methods.md §1.3).
//!
//! All quantities are dimensionless as in the reference study (Dizaji,
//! Marshall & Grant): lengths in the units of the shear domain (−2, 2)³,
//! velocities in units of the wall speed, fluid density 1.
//!
//! # Defaults (the study does not state E, σ, μ_f, θ_crit; docs/methods.md §1.3)
//! | symbol | field | default | why |
//! |---|---|---|---|
//! | d | `diameter` | 0.04 | the study |
//! | ρp | `density_particle` | 10 | the study (ρp/ρf = 10) |
//! | ρf | `density_fluid` | 1 | the study |
//! | E | `young` | 2e5 | a0/r = 0.058 at the strongest adhesion of the study (γ = 0.0577), below the 0.1 limit of §1.3; a factor 4 either way (5e4 … 8e5) keeps a0/r in 0.037 … 0.092 |
//! | σ | `poisson` | 0.25 | §1.3 |
//! | γ | `surface_energy` | 0.0192 | the study's middle value (Ad ≈ 333 for G1); set per case from Ad |
//! | μ_f | `friction` | 0.3 | §1.3 |
//! | θ_crit | `theta_crit` | 0.04 | §1.3 (the range is 0.02–0.06) |
//! | α | `damping` | 1.5 | Tsuji coefficient; see `dem::contact::damping` for the measured restitution |
use serde::{Deserialize, Serialize};

/// Particle material of an agglomerate (all particles share one material).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Material {
    /// Particle diameter d.
    #[serde(default = "defaults::diameter")]
    pub diameter: f64,
    /// Particle density ρp.
    #[serde(default = "defaults::density_particle")]
    pub density_particle: f64,
    /// Fluid density ρf.
    #[serde(default = "defaults::density_fluid")]
    pub density_fluid: f64,
    /// Young's modulus E of each particle.
    #[serde(default = "defaults::young")]
    pub young: f64,
    /// Poisson ratio σ.
    #[serde(default = "defaults::poisson")]
    pub poisson: f64,
    /// Surface energy γ (JKR work of adhesion per unit area is 2γ for like surfaces;
    /// the study's F_c = 3πγR uses γ directly).
    #[serde(default = "defaults::surface_energy")]
    pub surface_energy: f64,
    /// Sliding friction coefficient μ_f.
    #[serde(default = "defaults::friction")]
    pub friction: f64,
    /// Critical rolling angle θ_crit (rad).
    #[serde(default = "defaults::theta_crit")]
    pub theta_crit: f64,
    /// Tsuji normal damping coefficient α (docs/methods.md §1.1).
    #[serde(default = "defaults::damping")]
    pub damping: f64,
}

/// The stiffness of the sliding spring per unit contact radius
/// (docs/methods.md, "Sliding"): docs/methods.md §1.2's `k_T = 8 G* a` with
/// Marshall's effective shear modulus, or `8 G a` with the particles' own
/// shear modulus `G = E/(2(1+σ))`, as the study prints it (for σ = 0.25 the
/// second is 2(2 − σ) = 3.5 times stiffer). Stage 2's `sliding_stiffness`.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize, schemars::JsonSchema)]
pub enum SlidingStiffness {
    /// `k_T = 8 G* a`, `1/G* = (2−σi)/Gi + (2−σj)/Gj` (the default).
    #[default]
    #[serde(rename = "8G*a")]
    EffectiveShearModulus,
    /// `k_T = 8 G a`, `G = E/(2(1+σ))`: the study's printed form.
    #[serde(rename = "8Ga")]
    ShearModulus,
}

impl SlidingStiffness {
    /// The name used in configs and run files.
    pub fn label(self) -> &'static str {
        match self {
            SlidingStiffness::EffectiveShearModulus => "8G*a",
            SlidingStiffness::ShearModulus => "8Ga",
        }
    }
}

pub mod defaults {
    pub fn diameter() -> f64 {
        0.04
    }
    pub fn density_particle() -> f64 {
        10.0
    }
    pub fn density_fluid() -> f64 {
        1.0
    }
    pub fn young() -> f64 {
        2.0e5
    }
    pub fn poisson() -> f64 {
        0.25
    }
    pub fn surface_energy() -> f64 {
        0.0192
    }
    pub fn friction() -> f64 {
        0.3
    }
    pub fn theta_crit() -> f64 {
        0.04
    }
    pub fn damping() -> f64 {
        1.5
    }
}

impl Default for Material {
    fn default() -> Self {
        Self {
            diameter: defaults::diameter(),
            density_particle: defaults::density_particle(),
            density_fluid: defaults::density_fluid(),
            young: defaults::young(),
            poisson: defaults::poisson(),
            surface_energy: defaults::surface_energy(),
            friction: defaults::friction(),
            theta_crit: defaults::theta_crit(),
            damping: defaults::damping(),
        }
    }
}

impl Material {
    /// Whether `theta` is a critical rolling angle a run may set for its
    /// cases (`stage2.theta_crit`, `--theta-crit`): an angle in (0, π/2) rad
    /// (false for NaN). The one bound of that override.
    pub fn theta_crit_override_ok(theta: f64) -> bool {
        theta > 0.0 && theta < std::f64::consts::FRAC_PI_2
    }

    /// Whether `mu` is a sliding friction coefficient a run may set for its
    /// cases (`stage2.friction`, `--friction`): finite and ≥ 0 (false for NaN).
    pub fn friction_override_ok(mu: f64) -> bool {
        mu >= 0.0 && mu.is_finite()
    }

    /// The attribute names used in files, in a fixed order, with their values.
    pub fn fields(&self) -> [(&'static str, f64); 9] {
        [
            ("diameter", self.diameter),
            ("density_particle", self.density_particle),
            ("density_fluid", self.density_fluid),
            ("young", self.young),
            ("poisson", self.poisson),
            ("surface_energy", self.surface_energy),
            ("friction", self.friction),
            ("theta_crit", self.theta_crit),
            ("damping", self.damping),
        ]
    }

    /// Build from named values (the inverse of [`Material::fields`]).
    pub fn from_fields(get: impl Fn(&'static str) -> Result<f64, String>) -> Result<Self, String> {
        Ok(Self {
            diameter: get("diameter")?,
            density_particle: get("density_particle")?,
            density_fluid: get("density_fluid")?,
            young: get("young")?,
            poisson: get("poisson")?,
            surface_energy: get("surface_energy")?,
            friction: get("friction")?,
            theta_crit: get("theta_crit")?,
            damping: get("damping")?,
        })
    }

    /// Check physical admissibility; the error names the field and the value.
    pub fn validate(&self) -> Result<(), (String, String)> {
        for (name, v) in self.fields() {
            if !v.is_finite() {
                return Err((name.into(), format!("must be finite, found {v}")));
            }
        }
        let positive = [
            ("diameter", self.diameter),
            ("density_particle", self.density_particle),
            ("density_fluid", self.density_fluid),
            ("young", self.young),
        ];
        for (name, v) in positive {
            if v <= 0.0 {
                return Err((name.into(), format!("must be > 0, found {v}")));
            }
        }
        let non_negative = [
            ("surface_energy", self.surface_energy),
            ("friction", self.friction),
            ("theta_crit", self.theta_crit),
            ("damping", self.damping),
        ];
        for (name, v) in non_negative {
            if v < 0.0 {
                return Err((name.into(), format!("must be >= 0, found {v}")));
            }
        }
        if !(self.poisson > -1.0 && self.poisson < 0.5) {
            return Err(("poisson".into(), format!("must lie in (-1, 0.5), found {}", self.poisson)));
        }
        Ok(())
    }

    /// Particle radius r = d/2.
    pub fn radius(&self) -> f64 {
        0.5 * self.diameter
    }

    /// Particle mass m = ρp π d³/6 (docs/methods.md §1).
    pub fn particle_mass(&self) -> f64 {
        self.density_particle * std::f64::consts::PI * self.diameter.powi(3) / 6.0
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_theta_crit_override_is_an_angle_between_0_and_a_right_angle() {
        assert!(Material::theta_crit_override_ok(0.01) && Material::theta_crit_override_ok(0.04));
        for bad in [0.0, -0.01, std::f64::consts::FRAC_PI_2, 2.0, f64::NAN, f64::INFINITY] {
            assert!(!Material::theta_crit_override_ok(bad), "{bad}");
        }
    }

    #[test]
    fn a_friction_override_is_finite_and_not_negative() {
        assert!(Material::friction_override_ok(0.0) && Material::friction_override_ok(0.3) && Material::friction_override_ok(2.0));
        for bad in [-0.1, f64::NAN, f64::INFINITY] {
            assert!(!Material::friction_override_ok(bad), "{bad}");
        }
    }

    #[test]
    fn the_sliding_stiffness_is_named_as_printed() {
        for (s, name) in [(SlidingStiffness::EffectiveShearModulus, "8G*a"), (SlidingStiffness::ShearModulus, "8Ga")] {
            assert_eq!(serde_json::to_string(&s).unwrap(), format!("\"{name}\""));
            assert_eq!(serde_json::from_str::<SlidingStiffness>(&format!("\"{name}\"")).unwrap(), s);
            assert_eq!(s.label(), name);
        }
        assert_eq!(SlidingStiffness::default(), SlidingStiffness::EffectiveShearModulus);
    }

    #[test]
    fn default_material_is_valid_and_json_round_trips() {
        let m = Material::default();
        m.validate().unwrap();
        let s = serde_json::to_string(&m).unwrap();
        let back: Material = serde_json::from_str(&s).unwrap();
        assert_eq!(m, back);
        // Missing fields take defaults; unknown fields are rejected.
        let partial: Material = serde_json::from_str(r#"{"young": 1e6}"#).unwrap();
        assert_eq!(partial.young, 1e6);
        assert_eq!(partial.poisson, 0.25);
        let err = serde_json::from_str::<Material>(r#"{"youngs": 1e6}"#).unwrap_err();
        assert!(err.to_string().contains("unknown field"), "{err}");
    }

    #[test]
    fn invalid_material_names_the_field() {
        let m = Material { poisson: 0.5, ..Default::default() };
        assert_eq!(m.validate().unwrap_err().0, "poisson");
        let m = Material { young: -1.0, ..Default::default() };
        assert_eq!(m.validate().unwrap_err().0, "young");
    }
}
