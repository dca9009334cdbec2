//! Choosing a controller at run time: a closed enum, its configuration form, and the parameters
//! of every controller an experiment may pick.

use pih_core::{InvalidParameter, Valid, Validate};
use serde::{Deserialize, Serialize};

use crate::names::ControllerName;
use crate::{
    BoundedNonlinearAccommodation, BoundedNonlinearParams, ControlInput, ControlOutput, Controller,
    LinearAccommodation, LinearAccommodationParams, NonlinearAccommodation,
    NonlinearAccommodationParams, StockCompliance, Vector6,
};

/// Any of the four controllers, held by value so that a control loop can switch between
/// them without boxing or dynamic dispatch.
#[derive(Debug, Clone, PartialEq)]
pub enum AnyController {
    /// The stock compliant position controller.
    Stock(StockCompliance),
    /// Linear accommodation, eq. (1).
    Linear(LinearAccommodation),
    /// Nonlinear accommodation, eq. (2).
    Nonlinear(NonlinearAccommodation),
    /// Bounded nonlinear accommodation (beyond the paper).
    BoundedNonlinear(BoundedNonlinearAccommodation),
}

impl AnyController {
    /// Builds the checked `kind`; its command starts at the origin of W until
    /// [`Controller::reset`].
    pub fn new(kind: &Valid<ControllerKind>) -> Self {
        match **kind {
            ControllerKind::Stock => StockCompliance::new().into(),
            ControllerKind::Linear(p) => LinearAccommodation::from_checked(p).into(),
            ControllerKind::Nonlinear(p) => NonlinearAccommodation::from_checked(p).into(),
            ControllerKind::BoundedNonlinear(p) => {
                BoundedNonlinearAccommodation::from_checked(p).into()
            }
        }
    }

    /// The controller `name` with the parameters of the checked `config`.
    pub fn from_config(config: &Valid<ControllersConfig>, name: ControllerName) -> Self {
        match name {
            ControllerName::Stock => StockCompliance::new().into(),
            ControllerName::Linear => LinearAccommodation::from_checked(config.linear).into(),
            ControllerName::Nonlinear => {
                NonlinearAccommodation::from_checked(config.nonlinear).into()
            }
            ControllerName::BoundedNonlinear => {
                BoundedNonlinearAccommodation::from_checked(config.bounded_nonlinear).into()
            }
        }
    }

    fn inner(&self) -> &dyn Controller {
        match self {
            Self::Stock(c) => c,
            Self::Linear(c) => c,
            Self::Nonlinear(c) => c,
            Self::BoundedNonlinear(c) => c,
        }
    }
}

impl Controller for AnyController {
    fn name(&self) -> &'static str {
        self.inner().name()
    }

    fn reset(&mut self, initial_command: Vector6) {
        match self {
            Self::Stock(c) => c.reset(initial_command),
            Self::Linear(c) => c.reset(initial_command),
            Self::Nonlinear(c) => c.reset(initial_command),
            Self::BoundedNonlinear(c) => c.reset(initial_command),
        }
    }

    // Matched directly rather than through `inner` so the hot path stays statically
    // dispatched and inlinable.
    fn step(&mut self, input: &ControlInput) -> ControlOutput {
        match self {
            Self::Stock(c) => c.step(input),
            Self::Linear(c) => c.step(input),
            Self::Nonlinear(c) => c.step(input),
            Self::BoundedNonlinear(c) => c.step(input),
        }
    }

    fn command(&self) -> Vector6 {
        self.inner().command()
    }
}

impl From<StockCompliance> for AnyController {
    fn from(c: StockCompliance) -> Self {
        Self::Stock(c)
    }
}

impl From<LinearAccommodation> for AnyController {
    fn from(c: LinearAccommodation) -> Self {
        Self::Linear(c)
    }
}

impl From<NonlinearAccommodation> for AnyController {
    fn from(c: NonlinearAccommodation) -> Self {
        Self::Nonlinear(c)
    }
}

impl From<BoundedNonlinearAccommodation> for AnyController {
    fn from(c: BoundedNonlinearAccommodation) -> Self {
        Self::BoundedNonlinear(c)
    }
}

/// Which controller to run, with its parameters, as written in configuration files:
/// tagged by `kind` = `"stock"` | `"linear"` | `"nonlinear"` | `"bounded-nonlinear"`, the
/// parameters beside the tag and each defaulted when left out.
///
/// Defaults to linear accommodation with the paper's parameters.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "kebab-case")]
pub enum ControllerKind {
    /// [`StockCompliance`]; it has no parameters.
    Stock,
    /// [`LinearAccommodation`] with these parameters.
    Linear(LinearAccommodationParams),
    /// [`NonlinearAccommodation`] with these parameters.
    Nonlinear(NonlinearAccommodationParams),
    /// [`BoundedNonlinearAccommodation`] with these parameters.
    BoundedNonlinear(BoundedNonlinearParams),
}

impl Default for ControllerKind {
    fn default() -> Self {
        Self::Linear(LinearAccommodationParams::default())
    }
}

impl ControllerKind {
    /// Checks the parameters and builds the controller; its command starts at the origin of W
    /// until [`Controller::reset`].
    pub fn build(self) -> Result<AnyController, InvalidParameter> {
        Ok(AnyController::new(&self.check()?))
    }

    /// The name of the controller it builds, as returned by [`Controller::name`].
    pub fn name(&self) -> &'static str {
        self.controller().as_str()
    }

    /// Which controller it builds.
    pub fn controller(&self) -> ControllerName {
        match self {
            Self::Stock => ControllerName::Stock,
            Self::Linear(_) => ControllerName::Linear,
            Self::Nonlinear(_) => ControllerName::Nonlinear,
            Self::BoundedNonlinear(_) => ControllerName::BoundedNonlinear,
        }
    }
}

impl Validate for ControllerKind {
    /// Checks the chosen controller's parameters.
    fn validate(&self) -> Result<(), InvalidParameter> {
        match self {
            Self::Stock => Ok(()),
            Self::Linear(p) => p.validate(),
            Self::Nonlinear(p) => p.validate(),
            Self::BoundedNonlinear(p) => p.validate(),
        }
    }
}

/// The accommodation controllers' parameters, one set per controller, so that a configuration
/// file describes every controller an experiment may pick.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ControllersConfig {
    /// Linear accommodation, eq. (1).
    pub linear: LinearAccommodationParams,
    /// Nonlinear accommodation, eq. (2).
    pub nonlinear: NonlinearAccommodationParams,
    /// Bounded nonlinear accommodation (beyond the paper).
    pub bounded_nonlinear: BoundedNonlinearParams,
}

impl Default for ControllersConfig {
    /// The test bed's defaults: γ = 0.35 (the paper) with K_a = 1.1e-6 m/N per cycle on z,
    /// which settles at about 11.8 N at 2 mm/s; K_a = 10 /N and f_sat = 5 N (eq. 2, whose force
    /// creeps past f_sat logarithmically); the bounded variant with the same K_a and f_sat and
    /// f_stop = 5.25 N.
    fn default() -> Self {
        Self {
            linear: LinearAccommodationParams {
                gamma: 0.35,
                gain: [0.0, 0.0, 1.1e-6, 0.0, 0.0, 0.0],
            },
            nonlinear: NonlinearAccommodationParams {
                gain: 10.0,
                f_sat: 5.0,
            },
            bounded_nonlinear: BoundedNonlinearParams::default(),
        }
    }
}

impl ControllersConfig {
    /// The selection of `name` with this configuration's parameters.
    pub fn kind(&self, name: ControllerName) -> ControllerKind {
        match name {
            ControllerName::Stock => ControllerKind::Stock,
            ControllerName::Linear => ControllerKind::Linear(self.linear),
            ControllerName::Nonlinear => ControllerKind::Nonlinear(self.nonlinear),
            ControllerName::BoundedNonlinear => {
                ControllerKind::BoundedNonlinear(self.bounded_nonlinear)
            }
        }
    }
}

impl Validate for ControllersConfig {
    /// Checks every controller's parameters.
    fn validate(&self) -> Result<(), InvalidParameter> {
        self.linear.validate()?;
        self.nonlinear.validate()?;
        self.bounded_nonlinear.validate()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::StepStatus;

    fn kinds() -> [ControllerKind; 4] {
        [
            ControllerKind::Stock,
            ControllerKind::Linear(LinearAccommodationParams::default()),
            ControllerKind::Nonlinear(NonlinearAccommodationParams::default()),
            ControllerKind::BoundedNonlinear(BoundedNonlinearParams::default()),
        ]
    }

    #[test]
    fn builds_what_it_names() {
        for kind in kinds() {
            let c = kind.build().unwrap();
            assert_eq!(c.name(), kind.name());
            assert!(kind.validate().is_ok());
        }
    }

    #[test]
    fn delegates_to_the_inner_controller() {
        let input = ControlInput::new(
            Vector6::new(0.0, 0.0, -1e-4, 0.0, 0.0, 0.0),
            Vector6::new(0.0, 0.0, 8.0, 0.0, 0.0, 0.0),
        );
        let x0 = Vector6::repeat(0.1);
        let mut linear = LinearAccommodation::default();
        let mut any = AnyController::from(linear.clone());
        linear.reset(x0);
        any.reset(x0);
        for _ in 0..5 {
            assert_eq!(linear.step(&input), any.step(&input));
        }
        assert_eq!(linear.command(), any.command());

        let mut nonlinear = NonlinearAccommodation::default();
        let mut any = AnyController::from(nonlinear.clone());
        for _ in 0..5 {
            assert_eq!(nonlinear.step(&input), any.step(&input));
        }
        let mut bad = input;
        bad.wrench[0] = f64::NAN;
        assert_eq!(any.step(&bad).status, StepStatus::HeldNonFiniteInput);
    }

    #[test]
    fn invalid_parameters_fail_to_build() {
        let kind = ControllerKind::Nonlinear(NonlinearAccommodationParams {
            gain: -1.0,
            f_sat: 5.0,
        });
        assert_eq!(kind.build().unwrap_err().field, "nonlinear.gain");
    }

    #[test]
    fn config_form_in_json_and_toml() {
        for kind in kinds() {
            let json = serde_json::to_string(&kind).unwrap();
            assert_eq!(serde_json::from_str::<ControllerKind>(&json).unwrap(), kind);
            let toml_text = toml::to_string(&kind).unwrap();
            assert_eq!(toml::from_str::<ControllerKind>(&toml_text).unwrap(), kind);
        }
        let linear: ControllerKind = serde_json::from_str(r#"{"kind":"linear"}"#).unwrap();
        assert_eq!(linear, ControllerKind::default());
        let nonlinear: ControllerKind =
            toml::from_str("kind = \"nonlinear\"\nf_sat = 8.0\n").unwrap();
        assert_eq!(
            nonlinear,
            ControllerKind::Nonlinear(NonlinearAccommodationParams {
                gain: 1.0,
                f_sat: 8.0
            })
        );
        let bounded: ControllerKind =
            toml::from_str("kind = \"bounded-nonlinear\"\nf_stop = 6.0\n").unwrap();
        assert_eq!(
            bounded,
            ControllerKind::BoundedNonlinear(BoundedNonlinearParams {
                f_stop: 6.0,
                ..Default::default()
            })
        );
        let below = ControllerKind::BoundedNonlinear(BoundedNonlinearParams {
            f_stop: 1.0,
            ..Default::default()
        });
        assert_eq!(below.build().unwrap_err().field, "bounded_nonlinear.f_stop");
        let stock: ControllerKind = serde_json::from_str(r#"{"kind":"stock"}"#).unwrap();
        assert_eq!(stock, ControllerKind::Stock);
        assert!(serde_json::from_str::<ControllerKind>(r#"{"kind":"linear","gama":0.3}"#).is_err());
        assert!(serde_json::from_str::<ControllerKind>(r#"{"kind":"pid"}"#).is_err());
    }
}
