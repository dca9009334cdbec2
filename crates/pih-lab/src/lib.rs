//! The experiments of the peg-in-hole toolkit as typed functions, after *Design of Adaptive
//! Compliance Controllers for Safe Robotic Assembly* (Jha, Romeres, Jain, Yerazunis, Nikovski;
//! arXiv:2204.10447), sections IV-VI:
//!
//! - [`simulate`]: one attempt per controller, its trace, summary and force plots (figure 4);
//!   [`creep`]: a long attempt of eq. (2) and of its bounded variant (beyond the paper);
//! - [`collect`] and [`merge`]: collections of attempts with random misalignments (V-A), their
//!   folder ([`formats::folder`]), traces ([`formats::trace`]) and signature tables
//!   ([`formats::signatures`]);
//! - [`convergence`]: the convergence analysis of a collection (V-B, figures 5-8);
//! - [`train`] and [`importance`]: the misalignment models and their scores (V-C, Tables I and
//!   II) and the forest importances (V-D, figure 9);
//! - [`vision`]: data sets, segmenter training, detection and evaluation (VI-A);
//! - [`insert`]: insertion trials with the force policy (VI-B);
//! - [`sweep`]: the force-bound sweep, randomized attempts against the theory's bounds (IV);
//! - [`reproduce`]: all of it on one folder, [`results`] and the HTML [`report`].
//!
//! Every function takes typed parameters and returns a typed result; nothing reads back its own
//! JSON to learn what it computed. Long jobs report to a [`Progress`]. Files are written
//! atomically (`pih_core::files`). SI units inside; mm and N where a file's column says so.

pub mod active;
pub mod adapt;
pub mod cell;
pub mod collect;
pub mod config;
pub mod convergence;
pub mod creep;
pub mod curve;
pub mod design;
pub mod error;
pub mod figures;
pub mod formats;
pub mod importance;
pub mod insert;
pub mod merge;
pub mod progress;
pub mod report;
pub mod reproduce;
pub mod results;
pub mod shift;
pub mod simulate;
pub mod sweep;
pub mod threads;
pub mod train;
pub mod vision;

pub use error::{LabError, Result};
pub use progress::{Progress, Silent, Task, TaskKind};
