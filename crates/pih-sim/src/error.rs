//! The simulation's error type.

use pih_control::ControlError;

/// What can go wrong when setting up or running the simulated test bed.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum SimError {
    /// A parameter outside its allowed range.
    #[error("{field} = {value}: must be {allowed}")]
    InvalidParameter {
        /// Dotted path of the field, as in the TOML file.
        field: &'static str,
        /// The offending value, as written.
        value: String,
        /// What is allowed.
        allowed: &'static str,
    },
    /// A configuration document that does not parse: where and why.
    #[error("{0}")]
    Config(String),
    /// A controller parameter rejected by the control crate.
    #[error(transparent)]
    Control(#[from] ControlError),
}

impl SimError {
    /// An [`SimError::InvalidParameter`] for any displayable value.
    pub fn invalid(
        field: &'static str,
        value: impl std::fmt::Display,
        allowed: &'static str,
    ) -> Self {
        Self::InvalidParameter {
            field,
            value: value.to_string(),
            allowed,
        }
    }
}
