//! Which secondary fluid forces act on the particles (docs/methods.md §1.4):
//! plain data shared by the stage configs, the run files and the force law
//! (`dem::fluid_force`).

/// Which secondary fluid forces act (docs/methods.md §1.4): all on by default, as
/// in the study; each can be switched off to measure its effect.
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize, serde::Deserialize, schemars::JsonSchema)]
#[serde(deny_unknown_fields, default)]
pub struct SecondaryForces {
    /// The added-mass force.
    pub added_mass: bool,
    /// The pressure-gradient (fluid acceleration) force.
    pub pressure_gradient: bool,
    /// The Saffman lift force.
    pub saffman: bool,
    /// The Magnus lift force.
    pub magnus: bool,
}

impl Default for SecondaryForces {
    fn default() -> Self {
        Self::ALL
    }
}

impl SecondaryForces {
    /// All four on (the study's set-up).
    pub const ALL: Self = Self { added_mass: true, pressure_gradient: true, saffman: true, magnus: true };
    /// Drag and viscous torque only.
    pub const NONE: Self = Self { added_mass: false, pressure_gradient: false, saffman: false, magnus: false };

    /// Whether a force needs the fluid acceleration `Du/Dt`.
    pub fn need_acceleration(&self) -> bool {
        self.added_mass || self.pressure_gradient
    }

    /// Parse a command-line list: `all`, `none`, or names from
    /// `added_mass`, `pressure_gradient`, `saffman`, `magnus`, comma-separated.
    pub fn parse_list(text: &str) -> Result<Self, String> {
        match text.trim() {
            "all" => return Ok(Self::ALL),
            "none" | "" => return Ok(Self::NONE),
            _ => {}
        }
        let mut f = Self::NONE;
        for name in text.split(',').map(str::trim) {
            match name {
                "added_mass" => f.added_mass = true,
                "pressure_gradient" => f.pressure_gradient = true,
                "saffman" => f.saffman = true,
                "magnus" => f.magnus = true,
                _ => return Err(format!("unknown secondary force \"{name}\" (expected all, none, or a comma-separated list of added_mass, pressure_gradient, saffman, magnus)")),
            }
        }
        Ok(f)
    }

    /// The names of those on, comma-separated ("none" for none).
    pub fn describe(&self) -> String {
        let on: Vec<&str> = [(self.added_mass, "added mass"), (self.pressure_gradient, "pressure gradient"), (self.saffman, "Saffman–Mei lift"), (self.magnus, "Magnus lift")]
            .iter()
            .filter(|(b, _)| *b)
            .map(|(_, n)| *n)
            .collect();
        if on.is_empty() {
            "none".into()
        } else {
            on.join(", ")
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn lists_parse_and_unknown_names_are_refused() {
        assert_eq!(SecondaryForces::parse_list("all"), Ok(SecondaryForces::ALL));
        assert_eq!(SecondaryForces::parse_list("none"), Ok(SecondaryForces::NONE));
        assert_eq!(SecondaryForces::parse_list("saffman, magnus"), Ok(SecondaryForces { saffman: true, magnus: true, ..SecondaryForces::NONE }));
        assert!(SecondaryForces::parse_list("lift").unwrap_err().contains("\"lift\""));
        assert_eq!(SecondaryForces::default(), SecondaryForces::ALL);
    }
}
