//! The robot's stock compliant position controller, the baseline of the paper.

use crate::{ControlInput, ControlOutput, Controller, Vector6};

/// Passes the reference straight through: `x_c[k] = x_c[k-1] + Δx_r[k]`, all in W (m, rad).
///
/// It ignores the wrench, so against an obstacle the contact force grows in proportion to
/// how far the reference advances past it; that unbounded growth is what the
/// accommodation controllers exist to prevent.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct StockCompliance {
    command: Vector6,
}

impl StockCompliance {
    /// A controller whose command starts at the origin of W; call
    /// [`Controller::reset`] to start elsewhere.
    pub fn new() -> Self {
        Self::default()
    }
}

impl Controller for StockCompliance {
    fn name(&self) -> &'static str {
        "stock"
    }

    fn reset(&mut self, initial_command: Vector6) {
        self.command = initial_command;
    }

    fn step(&mut self, input: &ControlInput) -> ControlOutput {
        // The wrench is unused, but a NaN there still signals a broken sensor chain, and
        // all controllers must react to bad input the same way.
        if !input.is_finite() {
            return ControlOutput::held(self.command);
        }
        self.command += input.reference_increment;
        ControlOutput::nominal(self.command)
    }

    fn command(&self) -> Vector6 {
        self.command
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::StepStatus;

    #[test]
    fn integrates_the_reference_and_ignores_force() {
        let mut c = StockCompliance::new();
        c.reset(Vector6::new(0.0, 0.0, 0.1, 0.0, 0.0, 0.0));
        let dx = Vector6::new(1e-4, 0.0, -1e-4, 0.0, 0.0, 1e-3);
        for _ in 0..10 {
            let out = c.step(&ControlInput::new(dx, Vector6::repeat(50.0)));
            assert_eq!(out.status, StepStatus::Nominal);
        }
        let expected = Vector6::new(1e-3, 0.0, 0.1 - 1e-3, 0.0, 0.0, 1e-2);
        assert!((c.command() - expected).amax() < 1e-15);
        assert_eq!(c.name(), "stock");
    }

    #[test]
    fn holds_on_non_finite_input() {
        let mut c = StockCompliance::new();
        let dx = Vector6::new(0.0, 0.0, -1e-4, 0.0, 0.0, 0.0);
        c.step(&ControlInput::new(dx, Vector6::zeros()));
        let before = c.clone();
        let mut bad_wrench = Vector6::zeros();
        bad_wrench[4] = f64::NAN;
        let out = c.step(&ControlInput::new(dx, bad_wrench));
        assert_eq!(out.status, StepStatus::HeldNonFiniteInput);
        assert_eq!(out.command, before.command());
        assert_eq!(c, before);
    }
}
