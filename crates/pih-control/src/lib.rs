//! Accommodation controllers for safe peg-in-hole insertion, after section IV of *Design of
//! Adaptive Compliance Controllers for Safe Robotic Assembly* (Jha, Romeres, Jain, Yerazunis,
//! Nikovski; arXiv:2204.10447), and the robot-side application around them: everything a lab
//! runs on its arm, and nothing of the simulation.
//!
//! Following the paper's block diagram (figure 3):
//!
//! - the reference trajectory ([`TrajectoryParams`]) and the control cycle ([`ControlCycle`]):
//!   tare, compensation of the wrist sensor ([`Tare`], [`WrenchCompensation`]), one controller
//!   step and one command per cycle, on a [`Cell`] (the robot's stiffness controller, the plant
//!   and the sensor: the simulated test bed or a real arm);
//! - the controllers ([`Controller`]): [`StockCompliance`], [`LinearAccommodation`] (eq. 1),
//!   [`NonlinearAccommodation`] (eq. 2, whose force creeps logarithmically) and, beyond the
//!   paper, [`BoundedNonlinearAccommodation`] (eq. 2 with a schedule that stops at f_stop, its
//!   force bound proved in its docs); [`AnyController`] and [`ControllerKind`] select one at
//!   run time and from configuration files;
//! - the force limit ([`ForceLimit`]) that aborts an attempt;
//! - convergence (criterion 3): online ([`ConvergenceDetector`], [`SignatureWindow`]) and over a
//!   collection ([`analyze`]); an attempt of a collection ([`Episode`]) and its force signature
//!   ([`record_signature`]).
//!
//! Poses and wrenches are 6-vectors; frames are stated where they are used (W: z up, the
//! fixture's top at z = 0; S: the sensor, axes of the peg frame P), SI units throughout (m, rad,
//! N, N·m); see `docs/CONVENTIONS.md` for the frames and the wrench sign.

mod any;
mod bounded;
pub mod bounds;
mod cell;
mod compensation;
mod controller;
mod convergence;
mod cycle;
mod episode;
mod error;
mod linear;
mod names;
mod nonlinear;
mod safety;
mod signature;
mod stock;
mod trajectory;

pub use any::{AnyController, ControllerKind, ControllersConfig};
pub use bounded::{BoundedNonlinearAccommodation, BoundedNonlinearParams};
pub use cell::{Cell, CellError, Measurement};
pub use compensation::{STANDARD_GRAVITY, Tare, ToolLoad, WrenchCompensation};
pub use controller::{ControlInput, ControlOutput, Controller, StepStatus};
pub use convergence::{
    ConvergenceAnalysis, ConvergenceDetector, ConvergenceParams, ETA_FLOOR, SettledWindow,
    SignatureParams, SignatureWindow, WindowAccumulator, WindowStats, WindowSummary, analyze,
    eta_from_noise, t_quantile_975,
};
pub use cycle::{ControlCycle, Sample};
pub use episode::{Episode, Flow, Outcome, STEADY_WINDOW};
pub use error::ControlError;
pub use linear::{LinearAccommodation, LinearAccommodationParams};
pub use names::{Accommodation, ControllerName};
pub use nonlinear::{NonlinearAccommodation, NonlinearAccommodationParams, opposing_force};
pub use safety::{
    Fault, ForceLimit, ForceLimitParams, MAX_RAISE, Reaction, Retreat, SafetyEvent, SafetyMonitor,
    SafetyParams, SafetyStatus, Verdict,
};
pub use signature::{Signature, record_signature};
pub use stock::StockCompliance;
pub use trajectory::TrajectoryParams;

/// A pose `[x, y, z, rx, ry, rz]` (m, rad), an increment of one, or a wrench
/// `[fx, fy, fz, mx, my, mz]` (N, N·m); the frame is stated where it is used.
pub type Vector6 = nalgebra::Vector6<f64>;
