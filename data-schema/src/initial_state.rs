//! The contact state a stage-2 agglomerate starts from (docs/methods.md,
//! "Initial contact state").
//!
//! An agglomerate file carries its contacts as the growth left them:
//! overlaps made at the growth's surface energy and springs loaded by the
//! turbulence. A case runs at another surface energy, so the state it starts
//! from is a set-up parameter with first-order effect on restructuring and
//! breakage. In JSON:
//!
//! ```text
//! "initial_state": "relaxed_at_growth"          (default)
//! "initial_state": "relaxed_at_case"
//! "initial_state": "as_grown"
//! "initial_state": {"relaxed_at": {"gamma": 0.1}}
//! "initial_state": {"relaxed_at": {"gamma": 0.3, "max_steps": 2000}}
//! ```
use serde::{Deserialize, Serialize};

/// How the contacts of an agglomerate are prepared before `t = 0`. Every
/// relaxation is at rest, without fluid, at the stage-2 material (E, θ_crit,
/// μ_f) with the surface energy the variant names; the case's own surface
/// energy acts from `t = 0`.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize, Default, schemars::JsonSchema)]
#[serde(rename_all = "snake_case", deny_unknown_fields)]
pub enum InitialState {
    /// Relaxed at the surface energy of the agglomerate file's material
    /// (the growth's adhesion), then given the case's.
    #[default]
    RelaxedAtGrowth,
    /// Relaxed at the case's own surface energy: the network starts in
    /// equilibrium at the case's adhesion.
    RelaxedAtCase,
    /// The contacts exactly as the file holds them (overlaps, springs).
    AsGrown,
    /// Relaxed at a preparation surface energy `gamma`, for at most
    /// `max_steps` DEM steps when given (a limited relaxation).
    RelaxedAt {
        /// The preparation surface energy γ (> 0).
        gamma: f64,
        /// The most DEM steps of the relaxation (≥ 1; default: until converged).
        #[serde(default, skip_serializing_if = "Option::is_none")]
        max_steps: Option<usize>,
    },
}

impl InitialState {
    /// The surface energy the agglomerate is relaxed at, given the growth's
    /// (the file's) and the case's; None: not relaxed.
    pub fn relax_gamma(&self, growth: f64, case: f64) -> Option<f64> {
        match *self {
            InitialState::RelaxedAtGrowth => Some(growth),
            InitialState::RelaxedAtCase => Some(case),
            InitialState::AsGrown => None,
            InitialState::RelaxedAt { gamma, .. } => Some(gamma),
        }
    }

    /// The most DEM steps of the relaxation (None: until converged).
    pub fn max_steps(&self) -> Option<usize> {
        match *self {
            InitialState::RelaxedAt { max_steps, .. } => max_steps,
            _ => None,
        }
    }

    /// Why this state cannot be used, if it cannot.
    pub fn check(&self) -> Result<(), String> {
        match *self {
            InitialState::RelaxedAt { gamma, .. } if !(gamma > 0.0 && gamma.is_finite()) => Err(format!("initial_state.relaxed_at.gamma must be a positive number, found {gamma}")),
            InitialState::RelaxedAt { max_steps: Some(0), .. } => Err("initial_state.relaxed_at.max_steps must be at least 1 (use \"as_grown\" for no relaxation)".into()),
            _ => Ok(()),
        }
    }

    /// A short label for tables and logs.
    pub fn label(&self) -> String {
        match *self {
            InitialState::RelaxedAtGrowth => "relaxed at the growth's γ".into(),
            InitialState::RelaxedAtCase => "relaxed at the case's γ".into(),
            InitialState::AsGrown => "as grown".into(),
            InitialState::RelaxedAt { gamma, max_steps: None } => format!("relaxed at γ = {gamma}"),
            InitialState::RelaxedAt { gamma, max_steps: Some(n) } => format!("relaxed at γ = {gamma} for at most {n} steps"),
        }
    }

    /// Parse the command-line form: `relaxed_at_growth`, `relaxed_at_case`,
    /// `as_grown`, or `relaxed_at=GAMMA` with an optional `:MAX_STEPS`.
    pub fn parse_arg(s: &str) -> Result<Self, String> {
        let st = match s {
            "relaxed_at_growth" => InitialState::RelaxedAtGrowth,
            "relaxed_at_case" => InitialState::RelaxedAtCase,
            "as_grown" => InitialState::AsGrown,
            _ => {
                let bad = || format!("expected relaxed_at_growth, relaxed_at_case, as_grown or relaxed_at=GAMMA[:MAX_STEPS], found {s:?}");
                let rest = s.strip_prefix("relaxed_at=").ok_or_else(bad)?;
                let (g, n) = match rest.split_once(':') {
                    Some((g, n)) => (g, Some(n.parse::<usize>().map_err(|_| bad())?)),
                    None => (rest, None),
                };
                InitialState::RelaxedAt { gamma: g.parse().map_err(|_| bad())?, max_steps: n }
            }
        };
        st.check().map(|_| st)
    }

    /// The state a run recorded before the initial state was a parameter:
    /// relaxed at the case's material, or not at all.
    pub fn from_legacy_relax(relaxed: bool) -> Self {
        if relaxed {
            InitialState::RelaxedAtCase
        } else {
            InitialState::AsGrown
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_variant_reads_from_its_documented_json() {
        let read = |s: &str| serde_json::from_str::<InitialState>(s);
        assert_eq!(read("\"relaxed_at_growth\"").unwrap(), InitialState::RelaxedAtGrowth);
        assert_eq!(read("\"relaxed_at_case\"").unwrap(), InitialState::RelaxedAtCase);
        assert_eq!(read("\"as_grown\"").unwrap(), InitialState::AsGrown);
        assert_eq!(read(r#"{"relaxed_at": {"gamma": 0.1}}"#).unwrap(), InitialState::RelaxedAt { gamma: 0.1, max_steps: None });
        assert_eq!(read(r#"{"relaxed_at": {"gamma": 0.3, "max_steps": 2000}}"#).unwrap(), InitialState::RelaxedAt { gamma: 0.3, max_steps: Some(2000) });
        assert!(read("\"relaxed\"").is_err());
        assert!(read(r#"{"relaxed_at": {"gamma": 0.1, "steps": 3}}"#).is_err(), "unknown fields are refused");
        for s in [InitialState::RelaxedAtGrowth, InitialState::AsGrown, InitialState::RelaxedAt { gamma: 0.2, max_steps: Some(7) }] {
            assert_eq!(read(&serde_json::to_string(&s).unwrap()).unwrap(), s);
        }
    }

    #[test]
    fn the_command_line_form_reads_every_variant_and_refuses_the_rest() {
        assert_eq!(InitialState::parse_arg("as_grown"), Ok(InitialState::AsGrown));
        assert_eq!(InitialState::parse_arg("relaxed_at_growth"), Ok(InitialState::RelaxedAtGrowth));
        assert_eq!(InitialState::parse_arg("relaxed_at_case"), Ok(InitialState::RelaxedAtCase));
        assert_eq!(InitialState::parse_arg("relaxed_at=0.1"), Ok(InitialState::RelaxedAt { gamma: 0.1, max_steps: None }));
        assert_eq!(InitialState::parse_arg("relaxed_at=0.3:500"), Ok(InitialState::RelaxedAt { gamma: 0.3, max_steps: Some(500) }));
        for bad in ["", "relaxed", "relaxed_at=", "relaxed_at=x", "relaxed_at=0.1:-3", "relaxed_at=-0.1", "relaxed_at=0.1:0"] {
            assert!(InitialState::parse_arg(bad).is_err(), "{bad:?} accepted");
        }
    }

    #[test]
    fn the_relaxation_gamma_follows_the_variant() {
        assert_eq!(InitialState::RelaxedAtGrowth.relax_gamma(0.3, 0.01), Some(0.3));
        assert_eq!(InitialState::RelaxedAtCase.relax_gamma(0.3, 0.01), Some(0.01));
        assert_eq!(InitialState::AsGrown.relax_gamma(0.3, 0.01), None);
        assert_eq!(InitialState::RelaxedAt { gamma: 0.1, max_steps: None }.relax_gamma(0.3, 0.01), Some(0.1));
        assert!(InitialState::RelaxedAt { gamma: -1.0, max_steps: None }.check().is_err());
        assert!(InitialState::RelaxedAt { gamma: 0.1, max_steps: Some(0) }.check().is_err());
        assert!(InitialState::RelaxedAt { gamma: 0.1, max_steps: Some(1) }.check().is_ok());
    }
}
