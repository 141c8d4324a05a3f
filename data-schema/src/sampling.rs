//! How the fluid velocity and vorticity are sampled at a particle
//! (docs/methods.md §3, "Sampling the fluid at a particle"). The spreading of
//! the particles' reaction onto the grid is the conservative blob spreading
//! either way.
use serde::{Deserialize, Serialize};

/// How `u`, `ω` and `Du/Dt` are evaluated at a particle's centre.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize, schemars::JsonSchema)]
#[serde(rename_all = "snake_case")]
pub enum FluidSampling {
    /// Averaged over the particle's blob with its normalised Gaussian
    /// weights (the adjoint of the spreading; the default).
    #[default]
    Blob,
    /// Interpolated trilinearly from the grid nodes around the particle's
    /// centre (the study's "at the particle centroid"). The void fraction
    /// stays the blob-weighted one.
    Centroid,
}

impl FluidSampling {
    /// The name used in configs and run files.
    pub fn label(self) -> &'static str {
        match self {
            FluidSampling::Blob => "blob",
            FluidSampling::Centroid => "centroid",
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_sampling_is_named_as_in_configs() {
        for s in [FluidSampling::Blob, FluidSampling::Centroid] {
            assert_eq!(serde_json::to_string(&s).unwrap(), format!("\"{}\"", s.label()));
            assert_eq!(serde_json::from_str::<FluidSampling>(&format!("\"{}\"", s.label())).unwrap(), s);
        }
        assert!(serde_json::from_str::<FluidSampling>("\"nearest\"").is_err());
        assert_eq!(FluidSampling::default(), FluidSampling::Blob);
    }
}
