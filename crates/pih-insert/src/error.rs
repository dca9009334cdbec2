//! The one error type of the crate.

use pih_control::ControlError;
use pih_learn::LearnError;
use pih_sim::SimError;

/// Why an insertion experiment could not be set up or run.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum InsertError {
    /// A policy or experiment parameter outside its allowed range.
    #[error("{field} = {value}: must be {allowed}")]
    InvalidParameter {
        /// Dotted path of the field, e.g. `policy.unit_step`.
        field: &'static str,
        /// The offending value, as written (SI units).
        value: String,
        /// What is allowed.
        allowed: &'static str,
    },
    /// The simulated test bed refused its configuration.
    #[error("simulation: {0}")]
    Sim(#[from] SimError),
    /// A controller or safety parameter was refused.
    #[error("control: {0}")]
    Control(#[from] ControlError),
    /// The misalignment models failed on a signature.
    #[error("model: {0}")]
    Model(#[from] LearnError),
    /// A hole estimator failed (not the same as "no detection", which is a trial outcome).
    #[error("estimator {name}: {message}")]
    Estimator {
        /// The estimator's name.
        name: String,
        /// What went wrong.
        message: String,
    },
}

impl InsertError {
    /// An [`InsertError::InvalidParameter`] for any displayable value.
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
