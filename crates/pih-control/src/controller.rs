//! The interface shared by every accommodation controller.

use crate::Vector6;

/// Everything a controller sees in one control cycle.
///
/// Pose coordinates are 6-vectors `[x, y, z, rx, ry, rz]` in the robot base frame W
/// (m; small rotation vector in rad about W's axes).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ControlInput {
    /// `Δx_r[k] = x_r[k] - x_r[k-1]`, reference increment in W (m, rad).
    pub reference_increment: Vector6,
    /// Compensated wrench of the environment on the peg `[fx, fy, fz, mx, my, mz]`
    /// (N, N·m), axes of W.
    pub wrench: Vector6,
}

impl ControlInput {
    /// Bundles a reference increment (W; m, rad) and a compensated wrench (W axes; N, N·m).
    pub fn new(reference_increment: Vector6, wrench: Vector6) -> Self {
        Self {
            reference_increment,
            wrench,
        }
    }

    /// Whether all twelve numbers are finite; a controller acts only on inputs that are.
    pub fn is_finite(&self) -> bool {
        self.reference_increment.iter().all(|v| v.is_finite())
            && self.wrench.iter().all(|v| v.is_finite())
    }
}

/// How a control cycle went.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum StepStatus {
    /// The input was used and the command updated.
    Nominal,
    /// The input held a NaN or an infinity: it was ignored, the internal state is as it
    /// was before the call and the previous command is repeated.
    HeldNonFiniteInput,
}

/// What a controller returns from one control cycle.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ControlOutput {
    /// `x_c[k]`, the pose commanded to the robot's low-level compliant position controller,
    /// in W (m, rad).
    pub command: Vector6,
    /// Whether the input of this cycle was used.
    pub status: StepStatus,
}

impl ControlOutput {
    /// An output for a cycle whose input was used.
    pub(crate) fn nominal(command: Vector6) -> Self {
        Self {
            command,
            status: StepStatus::Nominal,
        }
    }

    /// An output for a cycle whose input was refused.
    pub(crate) fn held(command: Vector6) -> Self {
        Self {
            command,
            status: StepStatus::HeldNonFiniteInput,
        }
    }
}

/// A discrete-time law turning reference increments and measured wrenches into commanded
/// poses for the robot's stock compliant position controller.
pub trait Controller: Send {
    /// Short name: "stock", "linear", "nonlinear", "bounded-nonlinear".
    fn name(&self) -> &'static str;

    /// Restart from a commanded pose `x_c[0]` in W (m, rad); clears all internal state.
    ///
    /// The pose is taken as given: a non-finite pose would be repeated by every later step.
    fn reset(&mut self, initial_command: Vector6);

    /// One control cycle: O(1), no allocation, no I/O, no panic.
    ///
    /// A non-finite value anywhere in the input leaves the internal state untouched and
    /// returns the last command with [`StepStatus::HeldNonFiniteInput`].
    fn step(&mut self, input: &ControlInput) -> ControlOutput;

    /// Last command returned (`x_c[k]`), in W (m, rad).
    fn command(&self) -> Vector6;
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn finiteness_checks_every_component() {
        let ok = ControlInput::new(Vector6::repeat(1.0), Vector6::repeat(-1.0));
        assert!(ok.is_finite());
        for i in 0..6 {
            let mut bad = ok;
            bad.reference_increment[i] = f64::NAN;
            assert!(!bad.is_finite());
            let mut bad = ok;
            bad.wrench[i] = f64::INFINITY;
            assert!(!bad.is_finite());
        }
    }

    #[test]
    fn trait_is_object_safe() {
        fn _takes(_: &dyn Controller) {}
    }
}

/// Helpers shared by the accommodation controllers' unit tests.
#[cfg(test)]
pub(crate) mod test_support {
    use super::{ControlInput, Controller};
    use crate::StepStatus;
    use crate::Vector6;

    /// A reference increment straight down by `dz` (m per cycle).
    pub(crate) fn down(dz: f64) -> Vector6 {
        Vector6::new(0.0, 0.0, -dz, 0.0, 0.0, 0.0)
    }

    /// A wrench pushing the peg up with `fz` (N).
    pub(crate) fn push_up(fz: f64) -> Vector6 {
        Vector6::new(0.0, 0.0, fz, 0.0, 0.0, 0.0)
    }

    /// Steps a copy of `clean` through 40 cycles of a rising force, feeding it a NaN wrench and
    /// an infinite increment every fifth cycle: each bad reading is held without a trace (status,
    /// command and state as before it), so the copy stays step for step equal to `clean`.
    pub(crate) fn assert_non_finite_input_leaves_no_trace<C>(mut clean: C)
    where
        C: Controller + Clone + PartialEq + std::fmt::Debug,
    {
        let mut dirty = clean.clone();
        for k in 0..40 {
            let input = ControlInput::new(down(1e-4), push_up(k as f64 * 0.3));
            if k % 5 == 2 {
                let before = dirty.clone();
                let mut bad = input;
                bad.wrench[k % 6] = f64::NAN;
                assert_eq!(dirty.step(&bad).status, StepStatus::HeldNonFiniteInput);
                let mut bad = input;
                bad.reference_increment[k % 6] = f64::NEG_INFINITY;
                let out = dirty.step(&bad);
                assert_eq!(out.status, StepStatus::HeldNonFiniteInput);
                assert_eq!(out.command, before.command());
                assert_eq!(dirty, before);
            }
            assert_eq!(clean.step(&input), dirty.step(&input));
        }
    }
}
