//! Insertion experiments (paper VI-B): N trials, each placing the fixture at a random pose in the
//! work area, estimating its hole, and running the policy from there; their records and summary.
//!
//! Trial i of a run with seed s draws from its own ChaCha8 stream (key from s, stream i): first
//! the placement (three draws), then the sensor's noise seed (one), then whatever the estimator
//! draws. So a trial's result depends on (s, i), the parameters and the models only, never on the
//! thread count or the order trials run in (docs/CONVENTIONS.md).

use std::collections::BTreeMap;

use nalgebra::Vector2;
use pih_control::{AnyController, ControllerKind, TrajectoryParams};
use pih_core::{Contains, InvalidParameter, Valid, Validate};
use pih_sim::{Scenario, TestBedConfig, start_cycle};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use crate::error::InsertError;
use crate::estimator::{HoleEstimate, HoleEstimator, Placement, WorkArea};
use crate::params::PolicyParams;
use crate::policy::{Correction, PolicyRun, TrialOutcome, run_policy};
use crate::predictor::MisalignmentPredictor;

/// Version of [`InsertReport`]'s layout; bumped whenever a field changes meaning.
pub const SCHEMA_VERSION: u32 = 1;

/// Added to the run's seed before keying the trials' generator, so that an experiment and a
/// collection run with the same seed do not share random streams.
pub const SEED_SALT: u64 = 0x494e_5345_5254; // "INSERT"

/// What an experiment runs.
#[derive(Debug, Clone, PartialEq)]
pub struct InsertParams {
    /// The simulated test bed.
    pub config: TestBedConfig,
    /// The accommodation controller active during the attempts.
    pub controller: ControllerKind,
    /// The policy.
    pub policy: PolicyParams,
    /// Where the fixture is placed.
    pub area: WorkArea,
}

impl Validate for InsertParams {
    /// Checks the configuration, the controller, the policy (its signature window against the
    /// test bed's control period too) and the area.
    fn validate(&self) -> Result<(), InvalidParameter> {
        self.config.validate()?;
        self.controller.validate()?;
        self.policy.validate()?;
        self.policy.signature.check_period(self.config.timing.dt)?;
        self.area.validate()
    }
}

impl Contains<TestBedConfig> for InsertParams {
    fn part(&self) -> &TestBedConfig {
        &self.config
    }
}

impl Contains<ControllerKind> for InsertParams {
    fn part(&self) -> &ControllerKind {
        &self.controller
    }
}

impl Contains<PolicyParams> for InsertParams {
    fn part(&self) -> &PolicyParams {
        &self.policy
    }
}

/// One attempt of the policy on the simulated test bed of `params`, in the hole's frame H (the
/// plant's hole at the origin; the plate is axisymmetric, so the fixture's yaw does not change
/// the contact): the reference starts `misalignment` (estimate − truth, m) from the hole's axis,
/// the sensor's noise from `sensor_seed`.
pub fn run_in_simulation(
    params: &Valid<InsertParams>,
    predictor: &dyn MisalignmentPredictor,
    misalignment: Vector2<f64>,
    sensor_seed: u64,
) -> Result<PolicyRun, InsertError> {
    if !(misalignment.x.is_finite() && misalignment.y.is_finite()) {
        return Err(InsertError::invalid(
            "misalignment",
            format!("[{}, {}]", misalignment.x, misalignment.y),
            "finite numbers (m)",
        ));
    }
    let config: Valid<TestBedConfig> = params.part();
    let controller = AnyController::new(&params.part::<ControllerKind>());
    let scenario = Scenario {
        hole: Vector2::zeros(),
        misalignment,
    };
    let cycle = start_cycle(&config, controller, &scenario, sensor_seed)?;
    let trajectory: &TrajectoryParams = &config.trajectory;
    run_policy(cycle, &params.part(), trajectory, predictor)
}

/// One correction as written in reports (mm for people, the wrench in N and N·m).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct CorrectionRecord {
    /// When the force settled, s from the start of the approach.
    pub t_s: f64,
    /// The settled signature [fx, fy, fz, mx, my, mz], sensor frame, N and N·m.
    pub signature: [f64; 6],
    /// P(ex > 0), P(ey > 0).
    pub p_positive: [f64; 2],
    /// Regressors' predictive mean of (ex, ey), mm.
    pub mean_mm: [f64; 2],
    /// Regressors' predictive standard deviation, mm.
    pub std_mm: [f64; 2],
    /// The step taken, W's x-y, mm.
    pub step_mm: [f64; 2],
}

impl From<&Correction> for CorrectionRecord {
    fn from(c: &Correction) -> Self {
        let mm = |v: [f64; 2]| [v[0] * 1e3, v[1] * 1e3];
        Self {
            t_s: c.t_s,
            signature: c.signature,
            p_positive: c.prediction.p_positive,
            mean_mm: mm(c.prediction.mean_m),
            std_mm: mm(c.prediction.std_m),
            step_mm: mm(c.step_m),
        }
    }
}

/// The record of one trial.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TrialRecord {
    /// Index of the trial in the run.
    pub trial: u64,
    /// The fixture's true pose, W (m, rad).
    pub placement: Placement,
    /// The estimator's answer (W, m); absent when it detected nothing.
    pub estimate: Option<HoleEstimate>,
    /// Initial misalignment, estimate − truth, W's x-y, mm; absent without a detection.
    pub initial_misalignment_mm: Option<[f64; 2]>,
    /// How the trial ended.
    pub outcome: TrialOutcome,
    /// Number of corrections made.
    pub corrections: usize,
    /// The reference's x-y in the hole frame, mm: the initial misalignment, then the target of
    /// each correction.
    pub path_mm: Vec<[f64; 2]>,
    /// Time from the start of the approach to insertion, s.
    pub time_to_insertion_s: Option<f64>,
    /// Length of the attempt from the start of the approach, s.
    pub duration_s: f64,
    /// Largest sensed force magnitude, N.
    pub peak_force_n: f64,
    /// What the policy saw and did at each correction.
    pub steps: Vec<CorrectionRecord>,
}

/// Largest and mean over trials of each trial's peak sensed force, N.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct PeakForce {
    /// Largest, N.
    pub max: f64,
    /// Mean, N.
    pub mean: f64,
}

/// The result of an experiment.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct InsertReport {
    /// [`SCHEMA_VERSION`].
    pub schema_version: u32,
    /// The accommodation controller: `linear` or `nonlinear` (or `stock`).
    pub controller: String,
    /// The policy: `classifier` or `regression`.
    pub policy: String,
    /// The hole estimator's name.
    pub estimator: String,
    /// The run's seed.
    pub seed: u64,
    /// Number of trials.
    pub trials: u64,
    /// Trials that inserted.
    pub successes: u64,
    /// successes / trials (0 for no trials).
    pub success_rate: f64,
    /// Wilson score 95 % interval of the success rate.
    pub success_ci95: [f64; 2],
    /// Mean number of corrections over the successful trials.
    pub mean_corrections: Option<f64>,
    /// Mean time to insertion over the successful trials, s.
    pub mean_time_to_insertion_s: Option<f64>,
    /// Peak sensed force over trials (trials that ran an attempt).
    pub peak_force_n: PeakForce,
    /// Number of trials per outcome name.
    pub outcomes: BTreeMap<String, u64>,
    /// The policy's parameters (SI).
    pub policy_params: PolicyParams,
    /// The work area (SI).
    pub area: WorkArea,
    /// One record per trial, in trial order.
    pub records: Vec<TrialRecord>,
}

/// The Wilson score interval for `successes` out of `n` at the normal quantile `z` (1.96 for
/// 95 %): [(p̂ + z²/2n ∓ z √(p̂(1−p̂)/n + z²/4n²)) / (1 + z²/n)]. [0, 1] for n = 0.
pub fn wilson_interval(successes: u64, n: u64, z: f64) -> [f64; 2] {
    if n == 0 {
        return [0.0, 1.0];
    }
    let nf = n as f64;
    let p = successes.min(n) as f64 / nf;
    let z2 = z * z;
    let denom = 1.0 + z2 / nf;
    let centre = (p + z2 / (2.0 * nf)) / denom;
    let half = z * (p * (1.0 - p) / nf + z2 / (4.0 * nf * nf)).sqrt() / denom;
    [(centre - half).max(0.0), (centre + half).min(1.0)]
}

/// The 97.5 % quantile of the standard normal distribution (two-sided 95 %).
pub const Z_95: f64 = 1.959_963_984_540_054;

/// Trial `index` of a run seeded with `seed`: its placement, sensor seed and estimate.
pub fn plan_trial(
    area: &WorkArea,
    estimator: &dyn HoleEstimator,
    seed: u64,
    index: u64,
) -> Result<(Placement, u64, Option<HoleEstimate>), InsertError> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed.wrapping_add(SEED_SALT));
    rng.set_stream(index);
    let placement = area.sample(&mut rng);
    let sensor_seed = rng.next_u64();
    let estimate = estimator.estimate(&placement, &mut rng)?;
    Ok((placement, sensor_seed, estimate))
}

/// Runs trial `index` of a run seeded with `seed` on the simulated test bed.
pub fn run_trial(
    params: &Valid<InsertParams>,
    predictor: &dyn MisalignmentPredictor,
    estimator: &dyn HoleEstimator,
    seed: u64,
    index: u64,
) -> Result<TrialRecord, InsertError> {
    let mut simulate = |e, sensor_seed| run_in_simulation(params, predictor, e, sensor_seed);
    run_trial_with(params, estimator, seed, index, &mut simulate)
}

/// Trial `index` of a run seeded with `seed`, its attempt run by `attempt` from the initial
/// misalignment (estimate − truth, m) with the trial's sensor seed: the simulation, or a real
/// cell whose peg is put at that misalignment from its taught hole.
pub fn run_trial_with(
    params: &Valid<InsertParams>,
    estimator: &dyn HoleEstimator,
    seed: u64,
    index: u64,
    attempt: &mut dyn FnMut(Vector2<f64>, u64) -> Result<PolicyRun, InsertError>,
) -> Result<TrialRecord, InsertError> {
    let (placement, sensor_seed, estimate) = plan_trial(&params.area, estimator, seed, index)?;
    let Some(est) = estimate else {
        return Ok(TrialRecord {
            trial: index,
            placement,
            estimate: None,
            initial_misalignment_mm: None,
            outcome: TrialOutcome::NoDetection,
            corrections: 0,
            path_mm: Vec::new(),
            time_to_insertion_s: None,
            duration_s: 0.0,
            peak_force_n: 0.0,
            steps: Vec::new(),
        });
    };
    // The plant works in the hole's frame (axes of W; the plate is axisymmetric), so the
    // policy's path is in H already.
    let e: Vector2<f64> = est.position() - placement.position();
    let run = attempt(e, sensor_seed)?;
    Ok(TrialRecord {
        trial: index,
        placement,
        estimate: Some(est),
        initial_misalignment_mm: Some([e.x * 1e3, e.y * 1e3]),
        outcome: run.outcome,
        corrections: run.path_m.len() - 1,
        path_mm: run
            .path_m
            .iter()
            .map(|p| [p[0] * 1e3, p[1] * 1e3])
            .collect(),
        time_to_insertion_s: run.time_to_insertion_s,
        duration_s: run.duration_s,
        peak_force_n: run.peak_force_n,
        steps: run.corrections.iter().map(CorrectionRecord::from).collect(),
    })
}

/// Runs `n` trials in parallel (rayon's current pool) and summarises them; `progress` is called
/// once per finished trial, from any thread. The report is the same for any thread count.
pub fn run_trials(
    params: &Valid<InsertParams>,
    predictor: &dyn MisalignmentPredictor,
    estimator: &dyn HoleEstimator,
    n: u64,
    seed: u64,
    progress: &(dyn Fn() + Sync),
) -> Result<InsertReport, InsertError> {
    let records: Vec<TrialRecord> = (0..n)
        .into_par_iter()
        .map(|i| {
            let r = run_trial(params, predictor, estimator, seed, i);
            progress();
            r
        })
        .collect::<Result<_, _>>()?;
    Ok(summarise(params, estimator.name(), seed, records))
}

/// The report of a set of trial records.
pub fn summarise(
    params: &InsertParams,
    estimator: &str,
    seed: u64,
    records: Vec<TrialRecord>,
) -> InsertReport {
    let n = records.len() as u64;
    let ok: Vec<&TrialRecord> = records
        .iter()
        .filter(|r| r.outcome == TrialOutcome::Inserted)
        .collect();
    let successes = ok.len() as u64;
    let mean = |v: &[f64]| (!v.is_empty()).then(|| v.iter().sum::<f64>() / v.len() as f64);
    let corrections: Vec<f64> = ok.iter().map(|r| r.corrections as f64).collect();
    let times: Vec<f64> = ok.iter().filter_map(|r| r.time_to_insertion_s).collect();
    let peaks: Vec<f64> = records
        .iter()
        .filter(|r| r.estimate.is_some())
        .map(|r| r.peak_force_n)
        .collect();
    let mut outcomes: BTreeMap<String, u64> = TrialOutcome::ALL
        .iter()
        .map(|o| (o.as_str().to_string(), 0))
        .collect();
    for r in &records {
        *outcomes.entry(r.outcome.as_str().to_string()).or_default() += 1;
    }
    InsertReport {
        schema_version: SCHEMA_VERSION,
        controller: params.controller.name().to_string(),
        policy: params.policy.kind.as_str().to_string(),
        estimator: estimator.to_string(),
        seed,
        trials: n,
        successes,
        success_rate: if n > 0 {
            successes as f64 / n as f64
        } else {
            0.0
        },
        success_ci95: wilson_interval(successes, n, Z_95),
        mean_corrections: mean(&corrections),
        mean_time_to_insertion_s: mean(&times),
        peak_force_n: PeakForce {
            max: peaks.iter().copied().fold(0.0, f64::max),
            mean: mean(&peaks).unwrap_or(0.0),
        },
        outcomes,
        policy_params: params.policy,
        area: params.area,
        records,
    }
}
