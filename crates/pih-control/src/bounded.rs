//! Bounded nonlinear accommodation: eq. (2) of the paper with a gain schedule that reaches
//! exactly zero at a stop force, so that its force bound holds for attempts of any length
//! (beyond the paper).
//!
//! # Why eq. (2) creeps
//!
//! Eq. (2) advances the command by Δx_r (1 − α) with 1 − α = σ(−K_a (f − f_sat)) > 0 for every
//! finite force. Against a spring of stiffness K_s and a reference advancing at v the force
//! therefore rises as df/dt ≈ K_s v e^{−K_a (f − f_sat)} once past f_sat, whose solution is
//!
//! ```text
//! f(t) ≈ f_sat + ln(K_a K_s v t) / K_a        (t: time since the contact began)
//! ```
//!
//! a creep of ln(10)/K_a per decade of time, without bound (1 s means on the default test bed,
//! `pih simulate --creep`: 5.58 N at 10 s, 5.73 N at 30 s, 5.97 N at 300 s, 6.22 N at 3600 s).
//!
//! # The schedule
//!
//! With ε = σ(−K_a (f_stop − f_sat)), the advance fraction at opposing force f is
//!
//! ```text
//! β(f) = (σ(−K_a (f − f_sat)) − ε) / (1 − ε),      x_c[k] = x_c[k−1] + Δx_r[k] β(f_opp[k])
//! ```
//!
//! eq. (2)'s 1 − α shifted down by ε and rescaled to keep β → 1 in free space. It is
//! continuous and decreasing in f; β(f_stop) = 0 exactly, β > 0 only below f_stop, and above
//! it β is a small back-off, never below −ε/(1 − ε). In free space β differs from eq. (2)'s
//! 1 − α by less than ε e^{−K_a f_sat} / (1 − ε), so the approach is as fast; at the stop its slope is
//! −K_a ε, so the force settles at f_stop with the time constant e^{K_a (f_stop − f_sat)} /
//! (K_a K_s v) (0.3 s with the defaults, f_stop = f_sat + 0.25 N, K_s = 2000 N/m, v = 2 mm/s),
//! provided the loop gain about the stop, g = K_a ε K_s s per cycle, is small enough for the
//! delay (g (2d + 1) ≤ 1 suffices in the tests; 0.011 with the defaults); a larger one chatters,
//! still under the bound below. Because β changes sign at f_stop, sensor noise makes the force
//! fluctuate about f_stop instead of ratcheting it upward (on the default test bed it holds
//! 5.27–5.28 N from 10 s to 3600 s, while eq. (2) creeps from 5.58 to 6.22 N).
//!
//! # The bound
//!
//! Model (the paper's Assumption 1 along the approach): the reading of step k is
//! f[k] = K_s p[k − 1 − d] + δ[k], where p is the command's penetration past the obstacle along
//! the reference (m), d ≥ 0 the cycles of delay beyond eq. (2)'s one, |δ| ≤ δ̄ the sensor noise,
//! and the reference advances s = |Δx_r| per cycle. Take any step j and the last step i ≤ j
//! whose β was > 0 (if none, p never grew: p[j] ≤ 0). After i only non-positive steps follow, so
//! p[j] ≤ p[i]; each of the d + 1 steps from i − d to i advanced at most s, so
//! p[i] ≤ p[i − 1 − d] + (d + 1) s; and β[i] > 0 means f[i] < f_stop, so
//! K_s p[i − 1 − d] < f_stop + δ̄. Hence, for every step of an attempt of any length,
//!
//! ```text
//! f ≤ f_stop + δ̄ + (d + 1) K_s s
//! ```
//!
//! ([`crate::bounds::bounded_nonlinear_bound`]). No such bound exists for eq. (2): its command
//! advances at every step, so its force passes any level given time.

use pih_core::params::{ensure, non_negative, positive};
use pih_core::{InvalidParameter, Valid, Validate};
use serde::{Deserialize, Serialize};

use crate::nonlinear::{opposing_force, sigmoid};
use crate::{ControlInput, ControlOutput, Controller, Vector6};

/// Parameters of [`BoundedNonlinearAccommodation`].
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct BoundedNonlinearParams {
    /// K_a, sigmoid slope, 1/N, > 0 finite. Default 10.
    pub gain: f64,
    /// f_sat, N, ≥ 0 finite: the sigmoid's centre, as in eq. (2). Default 5.
    pub f_sat: f64,
    /// f_stop, N, finite and > f_sat: the opposing force at which the advance is exactly zero and
    /// about which the force settles; above it the command backs off. Default 5.25.
    pub f_stop: f64,
}

impl Default for BoundedNonlinearParams {
    fn default() -> Self {
        Self {
            gain: 10.0,
            f_sat: 5.0,
            f_stop: 5.25,
        }
    }
}

impl Validate for BoundedNonlinearParams {
    /// Checks the gain finite and > 0, f_sat finite and ≥ 0, f_stop finite and > f_sat.
    fn validate(&self) -> Result<(), InvalidParameter> {
        positive("bounded_nonlinear.gain", self.gain)?;
        non_negative("bounded_nonlinear.f_sat", self.f_sat)?;
        ensure(
            self.f_stop.is_finite() && self.f_stop > self.f_sat,
            "bounded_nonlinear.f_stop",
            self.f_stop,
            format!("a finite number > f_sat ({} N)", self.f_sat),
        )
    }
}

impl BoundedNonlinearParams {
    /// ε = σ(−K_a (f_stop − f_sat)), in (0, 0.5): eq. (2)'s remaining advance at f_stop.
    pub fn floor(&self) -> f64 {
        sigmoid(-self.gain * (self.f_stop - self.f_sat))
    }

    /// The advance fraction β for an opposing force `f_opp` (N), dimensionless, in
    /// [−ε/(1 − ε), 1]: > 0 only for f_opp < f_stop, exactly 0 at f_stop; 0 for a NaN force.
    pub fn advance(&self, f_opp: f64) -> f64 {
        advance(self.gain, self.f_sat, self.f_stop, self.floor(), f_opp)
    }
}

/// β of [`BoundedNonlinearParams::advance`] with ε = `floor` already computed.
fn advance(gain: f64, f_sat: f64, f_stop: f64, floor: f64, f_opp: f64) -> f64 {
    if f_opp.is_nan() {
        return 0.0;
    }
    let beta = (sigmoid(-gain * (f_opp - f_sat)) - floor) / (1.0 - floor);
    if f_opp < f_stop {
        beta.clamp(0.0, 1.0)
    } else {
        // Never an advance at or above the stop, whatever the rounding of the sigmoid.
        beta.min(0.0)
    }
}

/// Bounded nonlinear accommodation controller, in W (m, rad):
///
/// ```text
/// x_c[k] = x_c[k-1] + Δx_r[k] β(f_opp[k]),  β(f) = (σ(−K_a (f − f_sat)) − ε) / (1 − ε)
/// ```
///
/// with ε = σ(−K_a (f_stop − f_sat)) and `f_opp[k]` = [`opposing_force`] of this step's
/// increment and wrench (N). Like eq. (2) it passes the reference through in free space, and
/// the whole increment, rotation included, is scaled by β; unlike eq. (2) it stops advancing at
/// f_stop and backs off (by at most ε/(1 − ε) of the increment) above it, so against a spring
/// its force never exceeds f_stop + δ̄ + (d + 1) K_s |Δx_r| (module docs).
#[derive(Debug, Clone, PartialEq)]
pub struct BoundedNonlinearAccommodation {
    params: BoundedNonlinearParams,
    floor: f64,
    command: Vector6,
    advance: f64,
}

impl BoundedNonlinearAccommodation {
    /// A controller whose command starts at the origin of W.
    pub fn new(params: Valid<BoundedNonlinearParams>) -> Self {
        Self::from_checked(params.into_inner())
    }

    /// The controller for parameters already checked (inside a checked [`crate::ControllerKind`]).
    pub(crate) fn from_checked(params: BoundedNonlinearParams) -> Self {
        let floor = params.floor();
        Self {
            params,
            floor,
            command: Vector6::zeros(),
            advance: params.advance(0.0),
        }
    }

    /// The parameters it was built with.
    pub fn params(&self) -> &BoundedNonlinearParams {
        &self.params
    }

    /// β of the last accepted step (dimensionless, in [−ε/(1 − ε), 1]); the value at zero force
    /// after a reset.
    pub fn advance(&self) -> f64 {
        self.advance
    }
}

impl Default for BoundedNonlinearAccommodation {
    fn default() -> Self {
        Self::from_checked(BoundedNonlinearParams::default())
    }
}

impl Controller for BoundedNonlinearAccommodation {
    fn name(&self) -> &'static str {
        "bounded-nonlinear"
    }

    fn reset(&mut self, initial_command: Vector6) {
        self.command = initial_command;
        self.advance = self.params.advance(0.0);
    }

    fn step(&mut self, input: &ControlInput) -> ControlOutput {
        if !input.is_finite() {
            return ControlOutput::held(self.command);
        }
        let p = &self.params;
        let f = opposing_force(&input.reference_increment, &input.wrench);
        self.advance = advance(p.gain, p.f_sat, p.f_stop, self.floor, f);
        self.command += input.reference_increment * self.advance;
        ControlOutput::nominal(self.command)
    }

    fn command(&self) -> Vector6 {
        self.command
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::controller::test_support::{assert_non_finite_input_leaves_no_trace, down, push_up};
    use crate::{NonlinearAccommodationParams, StepStatus};

    #[test]
    fn the_schedule_is_zero_at_the_stop_and_eq2_in_free_space() {
        let p = BoundedNonlinearParams::default();
        let eq2 = NonlinearAccommodationParams {
            gain: p.gain,
            f_sat: p.f_sat,
        };
        assert_eq!(p.advance(p.f_stop), 0.0);
        let eps = p.floor();
        assert!(eps > 0.0 && eps < 0.5);
        // Free space and pulling forces: the reference passes, as with eq. (2).
        for f in [0.0, -3.0, -1e300, 1.0] {
            let b = p.advance(f);
            let gap = eps / (1.0 - eps) * (-p.gain * (p.f_sat - f)).exp() + 1e-15;
            assert!((b - (1.0 - eq2.alpha(f))).abs() <= gap, "{f}: {b}");
            assert!(b > 0.99, "{f}: {b}");
        }
        // Decreasing, positive exactly below the stop, a bounded back-off above it.
        let mut previous = f64::INFINITY;
        for i in 0..=4000 {
            let f = -2.0 + i as f64 * 0.005;
            let b = p.advance(f);
            assert!(b <= previous, "{f}");
            assert_eq!(b > 0.0, f < p.f_stop, "{f}: {b}");
            assert!(b >= -eps / (1.0 - eps) - 1e-15 && b <= 1.0, "{f}: {b}");
            previous = b;
        }
        assert!((p.advance(1e300) + eps / (1.0 - eps)).abs() < 1e-12);
        assert_eq!(p.advance(f64::NAN), 0.0);
        // Just below the stop, still a (tiny) advance; just above, none.
        assert!(p.advance(p.f_stop - 1e-9) > 0.0);
        assert!(p.advance(p.f_stop + 1e-12) <= 0.0);
    }

    #[test]
    fn a_stop_far_beyond_f_sat_still_stops() {
        // ε underflows to 0: β is eq. (2)'s 1 - α below the stop, and 0 from it on.
        let p = BoundedNonlinearParams {
            gain: 100.0,
            f_sat: 1.0,
            f_stop: 20.0,
        };
        assert_eq!(p.floor(), 0.0);
        assert!(p.advance(5.0) > 0.0);
        assert_eq!(p.advance(20.0), 0.0);
        assert_eq!(p.advance(1e6), 0.0);
    }

    #[test]
    fn free_space_passes_through_and_the_stop_stops() {
        let mut c = BoundedNonlinearAccommodation::default();
        let dx = down(1e-4);
        let out = c.step(&ControlInput::new(dx, Vector6::zeros()));
        assert!((out.command - dx).amax() < 1e-4 * 1e-8);
        let stopped = c.step(&ControlInput::new(dx, push_up(5.25)));
        assert_eq!(stopped.command, out.command);
        assert_eq!(c.advance(), 0.0);
        // Above the stop it backs off along the reference, by at most ε/(1-ε) of it.
        let back = c.step(&ControlInput::new(dx, push_up(60.0)));
        let eps = c.params().floor();
        let moved = back.command[2] - stopped.command[2];
        assert!(moved > 0.0 && moved <= 1e-4 * eps / (1.0 - eps) * (1.0 + 1e-12));
        // A force pulling along the motion does not slow it.
        let pulled = c.step(&ControlInput::new(dx, push_up(-60.0)));
        assert!(((pulled.command - back.command) - dx).amax() < 1e-18);
    }

    #[test]
    fn huge_forces_give_finite_commands() {
        let mut c = BoundedNonlinearAccommodation::default();
        for fz in [f64::MAX, -f64::MAX, 1e300, -1e300] {
            let f = Vector6::new(f64::MAX, -f64::MAX, fz, f64::MAX, 0.0, 0.0);
            for dx in [
                down(1e-4),
                Vector6::new(1e-4, 1e-4, 1e-4, 0.0, 0.0, 0.0),
                Vector6::new(-1e-4, 1e-4, 0.0, 0.0, 0.0, 0.0),
            ] {
                let out = c.step(&ControlInput::new(dx, f));
                assert_eq!(out.status, StepStatus::Nominal);
                assert!(c.advance().is_finite());
                assert!(out.command.iter().all(|v| v.is_finite()));
            }
        }
    }

    #[test]
    fn validation_names_the_field() {
        let field_of = |p: BoundedNonlinearParams| match p.validate() {
            Err(e) => e.field.into_owned(),
            Ok(()) => panic!("{p:?} accepted"),
        };
        for gain in [0.0, -1.0, f64::NAN, f64::INFINITY] {
            let p = BoundedNonlinearParams {
                gain,
                ..Default::default()
            };
            assert_eq!(field_of(p), "bounded_nonlinear.gain");
            assert!(p.check().is_err());
        }
        for f_sat in [-0.1, f64::NAN, f64::INFINITY] {
            let p = BoundedNonlinearParams {
                f_sat,
                ..Default::default()
            };
            assert_eq!(field_of(p), "bounded_nonlinear.f_sat");
        }
        for f_stop in [5.0, 4.0, f64::NAN, f64::INFINITY] {
            let p = BoundedNonlinearParams {
                f_stop,
                ..Default::default()
            };
            assert_eq!(field_of(p), "bounded_nonlinear.f_stop");
        }
        let e = BoundedNonlinearParams {
            f_stop: 4.0,
            ..Default::default()
        }
        .validate()
        .unwrap_err();
        assert_eq!(
            e.to_string(),
            "bounded_nonlinear.f_stop = 4: must be a finite number > f_sat (5 N)"
        );
        assert!(BoundedNonlinearParams::default().validate().is_ok());
    }

    #[test]
    fn non_finite_input_leaves_no_trace() {
        assert_non_finite_input_leaves_no_trace(BoundedNonlinearAccommodation::default());
    }

    #[test]
    fn reset_restores_the_start() {
        let mut c = BoundedNonlinearAccommodation::default();
        c.step(&ControlInput::new(down(1e-4), push_up(30.0)));
        let x0 = Vector6::repeat(0.2);
        c.reset(x0);
        assert_eq!(c.command(), x0);
        assert_eq!(c.advance(), c.params().advance(0.0));
        assert_eq!(c.name(), "bounded-nonlinear");
    }
}
