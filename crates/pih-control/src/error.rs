//! The one error type of this crate.

/// Why a parameter set or a tool description was refused.
///
/// Controllers run in a hard real-time loop and never fail once built, so the only
/// error is a parameter that is out of range when a controller (or compensation) is
/// configured.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ControlError {
    /// A configuration value is outside the range the algorithm is defined for.
    #[error("{field} = {value}: must be {allowed}")]
    InvalidParameter {
        /// Dotted path of the offending value, e.g. `"linear.gain[2]"`.
        field: &'static str,
        /// The offending value, in the SI unit of that field.
        value: f64,
        /// What would have been accepted, in words, e.g. `"finite and >= 0"`.
        allowed: &'static str,
    },
}

/// Accepts finite values ≥ 0.
pub(crate) fn finite_non_negative(field: &'static str, value: f64) -> Result<(), ControlError> {
    if value.is_finite() && value >= 0.0 {
        Ok(())
    } else {
        Err(ControlError::InvalidParameter {
            field,
            value,
            allowed: "finite and >= 0",
        })
    }
}

/// Accepts finite values > 0.
pub(crate) fn finite_positive(field: &'static str, value: f64) -> Result<(), ControlError> {
    if value.is_finite() && value > 0.0 {
        Ok(())
    } else {
        Err(ControlError::InvalidParameter {
            field,
            value,
            allowed: "finite and > 0",
        })
    }
}

/// Accepts any finite value.
pub(crate) fn finite(field: &'static str, value: f64) -> Result<(), ControlError> {
    if value.is_finite() {
        Ok(())
    } else {
        Err(ControlError::InvalidParameter {
            field,
            value,
            allowed: "finite",
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn message_names_field_value_and_range() {
        let err = finite_positive("nonlinear.gain", -2.0).unwrap_err();
        assert_eq!(
            err.to_string(),
            "nonlinear.gain = -2: must be finite and > 0"
        );
    }

    #[test]
    fn helpers_reject_non_finite() {
        assert!(finite_non_negative("a", f64::NAN).is_err());
        assert!(finite_non_negative("a", f64::INFINITY).is_err());
        assert!(finite_non_negative("a", -1e-300).is_err());
        assert!(finite_non_negative("a", 0.0).is_ok());
        assert!(finite_positive("a", 0.0).is_err());
        assert!(finite_positive("a", 1e-300).is_ok());
        assert!(finite("a", f64::NEG_INFINITY).is_err());
        assert!(finite("a", -3.0).is_ok());
    }
}
