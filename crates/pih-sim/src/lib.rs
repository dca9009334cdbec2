//! The simulated peg-in-hole test bed of the paper: a 6-DoF compliant end effector holding a
//! cylindrical peg, a fixture with a hole at a pose unknown to the controller, and a wrist
//! force/torque sensor, with the real arm's link delays.
//!
//! The modules follow the block diagram: the controller's command (from `pih-control`) goes
//! through the link ([`delay`]) to the robot's [`stiffness`] controller, which drives the [`body`];
//! the [`peg`]'s surface meets the [`fixture`] through the [`contact`] model; the [`sensor`]
//! reads the wrench back. [`testbed`] steps them together, [`episode`] runs an insertion attempt.

pub mod attempt;
pub mod bench;
pub mod body;
pub mod config;
pub mod contact;
pub mod delay;
pub mod episode;
pub mod error;
pub mod fixture;
pub mod peg;
pub mod plan;
pub mod sensor;
pub mod signature;
pub mod stiffness;
pub mod testbed;

pub use attempt::Attempt;
pub use config::TestBedConfig;
pub use episode::{Episode, Flow, Outcome, STEADY_WINDOW, Sample, Scenario, run_episode};
pub use error::SimError;
pub use fixture::{Fixture, HolePlate};
pub use plan::{PlannedEpisode, plan_episode};
pub use signature::{Signature, SignatureParams, record_signature};
pub use testbed::TestBed;
