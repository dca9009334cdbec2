//! The simulated peg-in-hole test bed of the paper: a 6-DoF compliant end effector holding a
//! cylindrical peg, a fixture with a hole at a pose unknown to the controller, and a wrist
//! force/torque sensor, with the real arm's link delays. It is one implementation of the cell
//! ([`pih_control::Cell`]) that the controllers, the collection and the policy run on.
//!
//! The modules follow the block diagram: the controller's command (from `pih-control`) goes
//! through the link ([`delay`]) to the robot's [`stiffness`] controller, which drives the [`body`];
//! the [`peg`]'s surface meets the [`fixture`] through the [`contact`] model; the [`sensor`]
//! reads the wrench back. [`testbed`] steps them together, [`cell`] hands them to the control
//! side one cycle at a time.

pub mod bench;
pub mod body;
pub mod cell;
pub mod config;
pub mod contact;
pub mod delay;
pub mod error;
pub mod fixture;
#[cfg(target_arch = "x86_64")]
pub mod lanes;
pub mod peg;
pub mod plan;
pub mod realism;
pub mod sensor;
pub mod sensor_faults;
pub mod stiffness;
pub mod testbed;

pub use cell::{Scenario, SimCell, controller, safety, start_cycle, start_episode};
pub use config::TestBedConfig;
pub use error::SimError;
pub use fixture::{Fixture, HolePlate};
pub use plan::{PlannedEpisode, plan_episode};
pub use realism::{Preset, RealismConfig};
pub use testbed::TestBed;
