//! Nonlinear (sigmoid) accommodation, eq. (2) of the paper, as the paper defines it: its force
//! creeps past f_sat logarithmically, without bound (see [`NonlinearAccommodation`]; the
//! bounded variant is [`crate::BoundedNonlinearAccommodation`]).

use pih_core::params::{non_negative, positive};
use pih_core::{InvalidParameter, Valid, Validate};
use serde::{Deserialize, Serialize};

use crate::{ControlInput, ControlOutput, Controller, Vector6};

/// Parameters of [`NonlinearAccommodation`].
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct NonlinearAccommodationParams {
    /// K_a, sigmoid slope, 1/N, > 0 finite. Default 1.0.
    pub gain: f64,
    /// f_sat, N, ≥ 0 finite: the sigmoid's centre, where the advance halves; the contact force
    /// passes it and then creeps upward by about ln(10)/K_a per decade of time. Default 5.0.
    pub f_sat: f64,
}

impl Default for NonlinearAccommodationParams {
    fn default() -> Self {
        Self {
            gain: 1.0,
            f_sat: 5.0,
        }
    }
}

impl Validate for NonlinearAccommodationParams {
    /// Checks the gain finite and > 0 and f_sat finite and ≥ 0.
    fn validate(&self) -> Result<(), InvalidParameter> {
        positive("nonlinear.gain", self.gain)?;
        non_negative("nonlinear.f_sat", self.f_sat)
    }
}

impl NonlinearAccommodationParams {
    /// α = 1/(1 + exp(-K_a (f_opp - f_sat))) for an opposing force `f_opp` (N), in [0, 1].
    pub fn alpha(&self, f_opp: f64) -> f64 {
        sigmoid(self.gain * (f_opp - self.f_sat))
    }
}

/// The logistic function 1/(1+exp(-z)), evaluated so that exp never overflows: for
/// negative z it uses the equivalent exp(z)/(1+exp(z)).
pub(crate) fn sigmoid(z: f64) -> f64 {
    if z >= 0.0 {
        1.0 / (1.0 + (-z).exp())
    } else {
        let e = z.exp();
        e / (1.0 + e)
    }
}

/// The part of the wrench's force (N) that opposes the translational reference motion:
/// f_opp = -(f_xyz · d̂), d̂ the unit direction of the translational part of
/// `reference_increment`; 0 when that part is zero.
///
/// Both vectors are in W. Scaling the increment by its largest component before
/// normalising keeps d̂ exact for increments so small that their squares underflow.
pub fn opposing_force(reference_increment: &Vector6, wrench: &Vector6) -> f64 {
    let translation = reference_increment.fixed_rows::<3>(0);
    let largest = translation.amax();
    if largest == 0.0 || !largest.is_finite() {
        return 0.0;
    }
    let scaled = translation / largest;
    let direction = scaled / scaled.norm();
    -wrench.fixed_rows::<3>(0).dot(&direction)
}

/// Nonlinear accommodation controller, eq. (2) of the paper, in W (m, rad):
///
/// ```text
/// x_c[k] = x_c[k-1] + Δx_r[k] (1 - α[k]),  α[k] = 1/(1 + exp(-K_a (f_opp[k] - f_sat)))
/// ```
///
/// with `f_opp[k]` = [`opposing_force`] of this step's increment and wrench. In free space
/// α ≈ 0 and the reference passes through; as the opposing force passes f_sat, α → 1 and
/// the whole increment, rotation included, is cancelled. Since 1 - α > 0 for every finite
/// force the command always keeps creeping along the reference, ever more slowly, so against
/// a spring-like obstacle of stiffness K_s, with the reference at speed v, the force rises
/// monotonically and without bound, logarithmically:
///
/// ```text
/// f(t) ≈ f_sat + ln(K_a K_s v t) / K_a     (t: time since the contact began)
/// ```
///
/// (1 s means on the default test bed, `pih simulate --creep`: 5.58 N at 10 s, 5.73 N at 30 s,
/// 5.97 N at 300 s, 6.22 N at 3600 s from the start of the attempt). Its
/// per-cycle change still falls below any ε, which is what the paper's theorem states; a
/// force bound for attempts of any length needs [`crate::BoundedNonlinearAccommodation`].
#[derive(Debug, Clone, PartialEq)]
pub struct NonlinearAccommodation {
    params: NonlinearAccommodationParams,
    command: Vector6,
    alpha: f64,
}

impl NonlinearAccommodation {
    /// A controller whose command starts at the origin of W.
    pub fn new(params: Valid<NonlinearAccommodationParams>) -> Self {
        Self::from_checked(params.into_inner())
    }

    /// The controller for parameters already checked (inside a checked [`crate::ControllerKind`]).
    pub(crate) fn from_checked(params: NonlinearAccommodationParams) -> Self {
        Self {
            params,
            command: Vector6::zeros(),
            alpha: params.alpha(0.0),
        }
    }

    /// The parameters it was built with.
    pub fn params(&self) -> &NonlinearAccommodationParams {
        &self.params
    }

    /// α of the last accepted step (dimensionless, in [0, 1]); the value at zero force
    /// after a reset.
    pub fn alpha(&self) -> f64 {
        self.alpha
    }
}

impl Default for NonlinearAccommodation {
    fn default() -> Self {
        Self::from_checked(NonlinearAccommodationParams::default())
    }
}

impl Controller for NonlinearAccommodation {
    fn name(&self) -> &'static str {
        "nonlinear"
    }

    fn reset(&mut self, initial_command: Vector6) {
        self.command = initial_command;
        self.alpha = self.params.alpha(0.0);
    }

    fn step(&mut self, input: &ControlInput) -> ControlOutput {
        if !input.is_finite() {
            return ControlOutput::held(self.command);
        }
        let z = self.params.gain
            * (opposing_force(&input.reference_increment, &input.wrench) - self.params.f_sat);
        self.alpha = sigmoid(z);
        // 1 - α computed as σ(-z): subtracting from 1 would round a tiny remaining
        // advance to exactly zero.
        self.command += input.reference_increment * sigmoid(-z);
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
    use crate::controller::test_support::{assert_non_finite_input_leaves_no_trace, down, push_up};

    #[test]
    fn sigmoid_is_safe_and_symmetric() {
        for z in [0.0, 1e-9, 0.5, 3.0, 40.0, 800.0, 1e308, f64::INFINITY] {
            let (p, n) = (sigmoid(z), sigmoid(-z));
            assert!((0.0..=1.0).contains(&p) && (0.0..=1.0).contains(&n), "{z}");
            assert!((p + n - 1.0).abs() < 1e-15, "{z}");
        }
        assert_eq!(sigmoid(0.0), 0.5);
        assert_eq!(sigmoid(f64::INFINITY), 1.0);
        assert_eq!(sigmoid(f64::NEG_INFINITY), 0.0);
        // Far tail stays resolved instead of rounding to 0.
        assert!(sigmoid(-700.0) > 0.0);
    }

    #[test]
    fn opposing_force_projects_on_the_motion() {
        assert_eq!(opposing_force(&down(1e-5), &push_up(7.0)), 7.0);
        assert_eq!(opposing_force(&down(-1e-5), &push_up(7.0)), -7.0);
        let diagonal = Vector6::new(1e-5, 1e-5, 0.0, 0.0, 0.0, 0.0);
        let f = Vector6::new(-3.0, -3.0, 9.0, 1.0, 1.0, 1.0);
        assert!((opposing_force(&diagonal, &f) - 6.0 / 2f64.sqrt()).abs() < 1e-12);
        // Pure rotation or no motion at all: nothing to oppose.
        let spin = Vector6::new(0.0, 0.0, 0.0, 0.0, 0.0, 1e-3);
        assert_eq!(opposing_force(&spin, &f), 0.0);
        assert_eq!(opposing_force(&Vector6::zeros(), &f), 0.0);
        // Increments whose squares underflow still give the right direction.
        assert_eq!(opposing_force(&down(1e-200), &push_up(7.0)), 7.0);
        assert_eq!(opposing_force(&down(5e-324), &push_up(7.0)), 7.0);
    }

    #[test]
    fn free_space_passes_through_and_contact_stops() {
        let params = NonlinearAccommodationParams {
            gain: 2.0,
            f_sat: 10.0,
        };
        let mut c = NonlinearAccommodation::new(params.check().unwrap());
        let dx = down(1e-4);
        let out = c.step(&ControlInput::new(dx, Vector6::zeros()));
        assert!((out.command - dx).amax() < 1e-4 * 1e-8);
        let at_sat = c.step(&ControlInput::new(dx, push_up(10.0)));
        assert!(((at_sat.command - out.command) - dx * 0.5).amax() < 1e-18);
        assert_eq!(c.alpha(), 0.5);
        let blocked = c.step(&ControlInput::new(dx, push_up(60.0)));
        assert!((blocked.command - at_sat.command).amax() < 1e-4 * 1e-40);
        // A force pulling along the motion does not slow it.
        let pulled = c.step(&ControlInput::new(dx, push_up(-60.0)));
        assert!(((pulled.command - blocked.command) - dx).amax() < 1e-18);
    }

    #[test]
    fn alpha_never_nan_for_huge_forces() {
        let params = NonlinearAccommodationParams {
            gain: 1e3,
            f_sat: 0.0,
        };
        let mut c = NonlinearAccommodation::new(params.check().unwrap());
        for fz in [f64::MAX, -f64::MAX, 1e300, -1e300] {
            let f = Vector6::new(f64::MAX, -f64::MAX, fz, f64::MAX, 0.0, 0.0);
            for dx in [
                down(1e-4),
                Vector6::new(1e-4, 1e-4, 1e-4, 0.0, 0.0, 0.0),
                Vector6::new(-1e-4, 1e-4, 0.0, 0.0, 0.0, 0.0),
            ] {
                let out = c.step(&ControlInput::new(dx, f));
                assert_eq!(out.status, StepStatus::Nominal);
                assert!(!c.alpha().is_nan());
                assert!(out.command.iter().all(|v| v.is_finite()));
            }
        }
    }

    #[test]
    fn validation_names_the_field() {
        let field_of = |p: NonlinearAccommodationParams| match p.validate() {
            Err(e) => e.field.into_owned(),
            Ok(()) => panic!("{p:?} accepted"),
        };
        for gain in [0.0, -1.0, f64::NAN, f64::INFINITY] {
            let p = NonlinearAccommodationParams {
                gain,
                ..Default::default()
            };
            assert_eq!(field_of(p), "nonlinear.gain");
            assert!(p.check().is_err());
        }
        for f_sat in [-0.1, f64::NAN, f64::INFINITY] {
            let p = NonlinearAccommodationParams {
                f_sat,
                ..Default::default()
            };
            assert_eq!(field_of(p), "nonlinear.f_sat");
        }
        assert!(
            NonlinearAccommodationParams {
                gain: 0.1,
                f_sat: 0.0
            }
            .validate()
            .is_ok()
        );
    }

    #[test]
    fn non_finite_input_leaves_no_trace() {
        assert_non_finite_input_leaves_no_trace(NonlinearAccommodation::default());
    }

    #[test]
    fn reset_restores_the_start() {
        let mut c = NonlinearAccommodation::default();
        c.step(&ControlInput::new(down(1e-4), push_up(30.0)));
        let x0 = Vector6::repeat(0.2);
        c.reset(x0);
        assert_eq!(c.command(), x0);
        assert_eq!(c.alpha(), c.params().alpha(0.0));
        assert_eq!(c.name(), "nonlinear");
    }
}
