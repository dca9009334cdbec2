//! The controllers by name, as the command line, configuration files and reports spell them.

use serde::{Deserialize, Serialize};

/// A controller, by name: the paper's three and the bounded variant of eq. (2).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[cfg_attr(feature = "clap", derive(clap::ValueEnum))]
#[serde(rename_all = "kebab-case")]
pub enum ControllerName {
    /// The stock compliant position controller: the reference as is; contact force keeps rising.
    Stock,
    /// Linear accommodation, eq. (1): a discounted sum of past forces backs the command off.
    Linear,
    /// Nonlinear accommodation, eq. (2): a sigmoid of the force cancels the reference increment;
    /// the force creeps past f_sat logarithmically, without bound.
    Nonlinear,
    /// Bounded nonlinear accommodation (beyond the paper): eq. (2) with a gain schedule that is
    /// exactly zero at f_stop; the force settles at f_stop and stays under a stated bound.
    BoundedNonlinear,
}

impl ControllerName {
    /// All controllers, in the order comparisons run them.
    pub const ALL: [Self; 4] = [
        Self::Stock,
        Self::Linear,
        Self::Nonlinear,
        Self::BoundedNonlinear,
    ];

    /// The paper's three, in the order figure 4 runs them.
    pub const PAPER: [Self; 3] = [Self::Stock, Self::Linear, Self::Nonlinear];

    /// The name as files, reports and the command line spell it: `stock`, `linear`,
    /// `nonlinear`, `bounded-nonlinear`.
    pub fn as_str(self) -> &'static str {
        match self {
            Self::Stock => "stock",
            Self::Linear => "linear",
            Self::Nonlinear => "nonlinear",
            Self::BoundedNonlinear => "bounded-nonlinear",
        }
    }
}

impl std::fmt::Display for ControllerName {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.as_str())
    }
}

/// One of the accommodation controllers: those that level the contact force off, which a force
/// signature needs (collections, insertion).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[cfg_attr(feature = "clap", derive(clap::ValueEnum))]
#[serde(rename_all = "kebab-case")]
pub enum Accommodation {
    /// Linear accommodation, eq. (1).
    Linear,
    /// Nonlinear accommodation, eq. (2).
    Nonlinear,
    /// Bounded nonlinear accommodation (beyond the paper).
    BoundedNonlinear,
}

impl Accommodation {
    /// All three.
    pub const ALL: [Self; 3] = [Self::Linear, Self::Nonlinear, Self::BoundedNonlinear];

    /// The paper's two, in the order its experiments run them.
    pub const PAPER: [Self; 2] = [Self::Linear, Self::Nonlinear];

    /// The controller's name.
    pub fn controller(self) -> ControllerName {
        match self {
            Self::Linear => ControllerName::Linear,
            Self::Nonlinear => ControllerName::Nonlinear,
            Self::BoundedNonlinear => ControllerName::BoundedNonlinear,
        }
    }

    /// The name as files and reports spell it: `linear`, `nonlinear`, `bounded-nonlinear`.
    pub fn as_str(self) -> &'static str {
        self.controller().as_str()
    }
}

impl From<Accommodation> for ControllerName {
    fn from(a: Accommodation) -> Self {
        a.controller()
    }
}

impl std::fmt::Display for Accommodation {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.as_str())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names_are_spelled_alike_everywhere() {
        for name in ControllerName::ALL {
            let json = serde_json::to_string(&name).unwrap();
            assert_eq!(json, format!("\"{}\"", name.as_str()));
            assert_eq!(serde_json::from_str::<ControllerName>(&json).unwrap(), name);
        }
        for a in Accommodation::ALL {
            let json = serde_json::to_string(&a).unwrap();
            assert_eq!(json, format!("\"{}\"", a.as_str()));
        }
        assert!(
            ControllerName::PAPER
                .iter()
                .all(|n| ControllerName::ALL.contains(n))
        );
        assert!(
            Accommodation::PAPER
                .iter()
                .all(|a| Accommodation::ALL.contains(a))
        );
    }
}
