//! Accommodation controllers for safe peg-in-hole insertion, after section IV of
//! the paper on adaptive compliance controllers for
//! peg-in-hole insertion (`shared/paper/`).
//!
//! A controller turns the increments of a reference trajectory and the measured contact
//! wrench into poses commanded to the robot's own compliant position controller:
//!
//! - [`StockCompliance`]: the reference as is; contact force grows without bound.
//! - [`LinearAccommodation`]: eq. (1), a discounted sum of past forces backs the command
//!   off; the force settles at [`LinearAccommodation::fixed_point_force`].
//! - [`NonlinearAccommodation`]: eq. (2), a sigmoid of the opposing force cancels the
//!   increment; the force settles near f_sat.
//!
//! [`AnyController`] and [`ControllerKind`] select one at run time and from configuration
//! files; [`WrenchCompensation`] and [`Tare`] prepare raw sensor readings for them;
//! [`ConvergenceDetector`] tells online when the contact force has settled (eq. (3)).
//!
//! Poses and wrenches are 6-vectors in the robot base frame W, SI units throughout
//! (m, rad, N, N·m); see `CONVENTIONS.md` for the frames and the wrench sign.

mod any;
mod compensation;
mod controller;
mod convergence;
mod error;
mod linear;
mod nonlinear;
mod safety;
mod stock;

pub use any::{AnyController, ControllerKind};
pub use compensation::{STANDARD_GRAVITY, Tare, ToolLoad, WrenchCompensation};
pub use controller::{ControlInput, ControlOutput, Controller, StepStatus};
pub use convergence::{
    ConvergenceAnalysis, ConvergenceDetector, ConvergenceParams, WindowAccumulator, WindowStats,
    WindowSummary, analyze, eta_from_noise, t_quantile_975,
};
pub use error::ControlError;
pub use linear::{LinearAccommodation, LinearAccommodationParams};
pub use nonlinear::{NonlinearAccommodation, NonlinearAccommodationParams, opposing_force};
pub use safety::{ForceLimit, ForceLimitParams, SafetyStatus};
pub use stock::StockCompliance;

/// A pose `[x, y, z, rx, ry, rz]` (m, rad), an increment of one, or a wrench
/// `[fx, fy, fz, mx, my, mz]` (N, N·m); the frame is stated where it is used.
pub type Vector6 = nalgebra::Vector6<f64>;
