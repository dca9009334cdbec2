//! The insertion policy of the paper (section VI-B) and the experiments around it.
//!
//! A hole estimator ([`HoleEstimator`]) guesses where the fixture's hole is; the robot starts
//! above the estimate and makes contact under an accommodation controller; whenever the contact
//! force settles (the online convergence criterion), the misalignment models
//! ([`MisalignmentPredictor`], implemented by `pih_learn::MisalignmentModel`) predict from the
//! settled force signature which side of the hole the peg is on, and the policy moves the
//! reference against it ([`PolicyState`], stepped on the control cycle's samples of any cell by
//! [`run_policy`]); a force-limit monitor
//! (`pih_control::ForceLimit`) aborts an attempt whose force exceeds a safety bound.
//! [`run_trials`] runs many attempts at random placements in parallel, deterministically, and
//! summarises them in an [`InsertReport`].
//!
//! Frames and units follow `docs/CONVENTIONS.md`: SI inside (m, s, N), mm only in report fields whose
//! name says so; W has z up with the fixture's top at z = 0; the policy works in the hole's frame
//! H (origin on the hole's axis, axes of W).

pub mod error;
pub mod estimator;
pub mod params;
pub mod policy;
pub mod predictor;
pub mod remember;
pub mod trials;
pub mod vision;

pub use error::InsertError;
pub use estimator::{
    HoleEstimate, HoleEstimator, NoisyEstimator, Placement, UniformEstimator, WorkArea,
};
pub use params::{MoveMode, PolicyKind, PolicyParams, RegressionRule};
pub use policy::{Action, Correction, PolicyRun, PolicyState, TrialOutcome, run_policy};
pub use predictor::{MisalignmentPrediction, MisalignmentPredictor};
pub use remember::Remembering;
pub use trials::{
    CorrectionRecord, InsertParams, InsertReport, PeakForce, TrialRecord, Z_95, plan_trial,
    run_in_simulation, run_trial, run_trial_with, run_trials, summarise, wilson_interval,
};
pub use vision::VisionEstimator;
