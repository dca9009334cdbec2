//! One design point on the simulated test bed: randomized attempts of the insertion policy with
//! its controller, speed and gains, and the figures of merit over them.
//!
//! Attempt j draws its robot stiffness (and damping ratio), contact stiffness, misalignment (the
//! hole estimator's error), sensor noise and link delays exactly as `pih sweep` does
//! ([`crate::sweep::draw`], from stream j of the design's seed), with the approach speed fixed to
//! the point's. Every point is evaluated on the same streams (common random numbers), so that
//! two points differ by their parameters, not by their luck; the verification uses other
//! streams.
//!
//! The policy is the paper's (VI-B, `pih_insert::PolicyState`, classifier steps of
//! `unit_step`, lifted moves), stepped on the attempt's samples. At each settled signature it
//! asks the point's own models, adapted from its controller's prior ([`super::predictor`]), or,
//! with [`Predictor::Oracle`], an oracle that answers the true side of the hole (the times then
//! measure the controller and the speed alone).

use std::collections::BTreeMap;
use std::sync::{Arc, Mutex};

use nalgebra::Vector3;
use pih_control::ControllerName;
use pih_core::{Valid, Validate};
use pih_insert::{
    Action, InsertError, MisalignmentPrediction, MisalignmentPredictor, PolicyParams, PolicyState,
    TrialOutcome,
};
use pih_learn::MisalignmentModel;
use pih_sim::{Scenario, TestBedConfig, start_cycle};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use super::journal::Journal;
use super::predictor::{self, ModelSummary, PointModels, Training};
use super::space::DesignPoint;
use crate::error::LabError;
use crate::progress::Task;
use crate::sweep::{Draw, SweepParams, SweepRanges, draw, theory_bound};

/// The test bed and the policy every point of a design is evaluated on.
#[derive(Debug, Clone)]
pub struct Bench {
    /// The configuration the draws start from (the point's speed and gains replace its own).
    pub config: TestBedConfig,
    /// The ranges of the draws (the speed range is replaced by the point's speed).
    pub ranges: SweepRanges,
    /// The insertion policy.
    pub policy: Valid<PolicyParams>,
    /// Seed of the draws and of the sensors' noise.
    pub seed: u64,
    /// The force limit the design keeps the peak force under, N.
    pub max_force_n: f64,
    /// What the policy's attempts act on.
    pub predictor: Predictor,
    /// Where finished evaluations are kept (None: nowhere).
    pub journal: Option<Journal>,
}

/// What the policy's attempts of every point act on at a settled signature.
#[derive(Debug, Clone)]
pub enum Predictor {
    /// Each point's models, `training.episodes` of its own adapted from its controller's prior.
    Trained {
        /// How the models are trained.
        training: Training,
        /// The prior of each controller the bench evaluates.
        priors: Vec<(ControllerName, Arc<MisalignmentModel>)>,
    },
    /// The oracle: the true side of the hole.
    Oracle,
}

impl Bench {
    /// The models `point`'s attempts act on.
    pub fn models(&self, point: &DesignPoint) -> Result<PointModels, LabError> {
        match &self.predictor {
            Predictor::Oracle => Ok(PointModels {
                model: None,
                summary: ModelSummary::oracle(),
            }),
            Predictor::Trained { training, priors } => {
                let prior = priors
                    .iter()
                    .find(|(name, _)| *name == point.controller)
                    .map(|(_, p)| p)
                    .ok_or_else(|| {
                        LabError::failed(
                            "design",
                            format!("no prior for the {} controller", point.controller.as_str()),
                        )
                    })?;
                let cell = |i| self.training_cell(point, predictor::POINT_STREAM + i);
                predictor::train_point(&cell, point, &self.policy.signature, training, prior)
            }
        }
    }

    /// The cell of random stream `stream` for a training episode of `point`: drawn as an attempt
    /// draws its cell, as long as a collection's attempt; None where validation refuses it.
    pub fn training_cell(&self, point: &DesignPoint, stream: u64) -> Option<Valid<TestBedConfig>> {
        let (_, cfg) = configure(self, point, stream);
        let mut c: TestBedConfig = *cfg.ok()?;
        c.trajectory.duration = predictor::collection_duration(&self.config, point.speed_m_s);
        c.check().ok()
    }

    /// Everything but the point and the attempts that an evaluation depends on, for its
    /// journal key.
    fn fingerprint(&self) -> impl Serialize + '_ {
        let training = match &self.predictor {
            Predictor::Trained { training, .. } => Some(training),
            Predictor::Oracle => None,
        };
        (
            &self.config,
            &self.ranges,
            &*self.policy,
            self.seed,
            self.max_force_n,
            training,
        )
    }
}

/// One attempt of a point.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct AttemptRecord {
    /// The random stream the attempt drew from.
    pub stream: u64,
    /// What it drew (its speed is the point's).
    pub draw: Draw,
    /// How the policy's attempt ended; None when it could not run (`error`).
    pub outcome: Option<TrialOutcome>,
    /// From the start of the approach to the first sensed f_z above the signature's contact
    /// force, s.
    pub time_to_contact_s: Option<f64>,
    /// From the start of the approach to the first settled force (the online convergence
    /// detector, criterion (3)), s; None if the peg went in before the force settled.
    pub time_to_convergence_s: Option<f64>,
    /// From the start of the approach to insertion, s.
    pub time_to_insertion_s: Option<f64>,
    /// Length of the attempt from the start of the approach, s.
    pub duration_s: f64,
    /// Corrections the policy made.
    pub corrections: usize,
    /// Largest sensed force magnitude, N (the retreat after a force-limit abort included).
    pub peak_force_n: f64,
    /// Largest sensed f_z over readings the monitor did not refuse, N (opposing the approach).
    pub peak_fz_n: f64,
    /// The theory's bound on that f_z for this attempt (`crate::sweep::theory_bound` over the
    /// attempt's length), N.
    pub bound_n: f64,
    /// Why the attempt could not run.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub error: Option<String>,
}

/// The figures of merit of one point over its attempts.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Evaluation {
    /// The point.
    pub point: DesignPoint,
    /// Attempts run.
    pub attempts: u64,
    /// Attempts that inserted.
    pub successes: u64,
    /// successes / attempts.
    pub success_rate: f64,
    /// Mean time to contact over the attempts that made contact, s.
    pub mean_time_to_contact_s: Option<f64>,
    /// Mean time to the first settled force over the attempts whose force settled, s.
    pub mean_time_to_convergence_s: Option<f64>,
    /// Attempts whose force settled at least once.
    pub converged: u64,
    /// Mean time to insertion over the successful attempts, s.
    pub mean_time_to_insertion_s: Option<f64>,
    /// Time spent per successful insertion, the summed length of all attempts over the
    /// successes, s (the mean time to insertion when all succeed; failures cost their whole
    /// length). None without a success.
    pub time_per_insertion_s: Option<f64>,
    /// The objective the searches minimise, s: `time_per_insertion_s`, or without a success the
    /// policy's time limit (what a failed attempt may cost).
    pub objective_s: f64,
    /// Largest peak sensed force magnitude over the attempts, N: the constraint.
    pub peak_force_n: f64,
    /// Mean of the attempts' peak force magnitudes, N.
    pub mean_peak_force_n: f64,
    /// Largest peak sensed f_z over the attempts, N.
    pub peak_fz_n: f64,
    /// Largest of the attempts' theory bounds on the peak f_z, N.
    pub bound_n: f64,
    /// Attempts whose peak f_z stayed within their own bound.
    pub within_bound: u64,
    /// Whether the point is feasible: at least one success and a peak force below the limit.
    pub feasible: bool,
    /// Attempts per outcome (`inserted`, `timeout`, ..., `error`).
    pub outcomes: BTreeMap<String, u64>,
    /// Mean length of an attempt from the start of the approach, s.
    pub mean_duration_s: f64,
    /// Mean number of corrections per attempt.
    #[serde(default)]
    pub mean_corrections: f64,
    /// The models the attempts acted on (None in files written before they were recorded).
    #[serde(default)]
    pub model: Option<ModelSummary>,
    /// Why the first attempt that could not run did not (validation's or the simulation's
    /// one-line reason).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub first_error: Option<String>,
}

impl Evaluation {
    /// The objective the search minimises, s ([`Evaluation::objective_s`]).
    pub fn objective(&self) -> f64 {
        self.objective_s
    }
}

/// The oracle predictor: it knows the reference's misalignment (reference − hole, W's x-y, m) at
/// the start and follows the policy's steps.
struct Oracle {
    policy: PolicyParams,
    misalignment: Mutex<[f64; 2]>,
}

impl MisalignmentPredictor for Oracle {
    fn predict(&self, _wrench: &[f64; 6]) -> Result<MisalignmentPrediction, InsertError> {
        let mut e = self
            .misalignment
            .lock()
            .unwrap_or_else(std::sync::PoisonError::into_inner);
        let side = |v: f64| {
            if v > 0.0 {
                1.0
            } else if v < 0.0 {
                0.0
            } else {
                0.5
            }
        };
        let prediction = MisalignmentPrediction {
            p_positive: [side(e[0]), side(e[1])],
            mean_m: *e,
            std_m: [0.0; 2],
        };
        let step = self.policy.step(&prediction);
        *e = [e[0] + step[0], e[1] + step[1]];
        Ok(prediction)
    }
}

/// The configuration of attempt `stream` of `point`: the draw, then the configuration if
/// validation accepts it, or why not. Unlike the sweep, a refused draw is not drawn again: a point
/// that validation refuses on part of the cell's range (an approach too fast for its stiffest
/// contact, a gain unstable on its stiffest robot) fails there.
fn configure(
    bench: &Bench,
    point: &DesignPoint,
    stream: u64,
) -> (Draw, Result<Valid<TestBedConfig>, String>) {
    let mut config = bench.config;
    point.apply(&mut config);
    let params = SweepParams {
        config,
        attempts: 1,
        seed: bench.seed,
        ranges: SweepRanges {
            speed: [point.speed_m_s; 2],
            ..bench.ranges
        },
    };
    let mut rng = ChaCha8Rng::seed_from_u64(bench.seed);
    rng.set_stream(stream);
    let (d, cfg) = draw(&params, &mut rng);
    (d, cfg.check().map_err(|e| e.to_string()))
}

/// Runs attempt `stream` of `point`, its policy acting on `models`; with `trace`, also returns
/// its sensed force magnitude (the constrained quantity) against the time from the start of the
/// approach, `[t_s, |f|_n]` per control cycle.
pub fn run_attempt(
    bench: &Bench,
    point: &DesignPoint,
    models: &PointModels,
    stream: u64,
    trace: bool,
) -> (AttemptRecord, Vec<[f64; 2]>) {
    let (draw, cfg) = configure(bench, point, stream);
    let mut record = unrun(draw, stream);
    let mut samples = Vec::new();
    let cfg = match cfg {
        Ok(c) => c,
        Err(e) => {
            record.error = Some(e);
            return (record, samples);
        }
    };
    match policy_attempt(
        bench,
        point.controller,
        models.model.as_deref(),
        &cfg,
        &draw,
        stream,
        trace.then_some(&mut samples),
    ) {
        Ok(r) => record = AttemptRecord { stream, ..r },
        Err(e) => record.error = Some(crate::error::one_line(&e.to_string())),
    }
    (record, samples)
}

/// The record of attempt `stream`, drawn as `draw`, before it runs (or when it cannot).
fn unrun(draw: Draw, stream: u64) -> AttemptRecord {
    AttemptRecord {
        stream,
        draw,
        outcome: None,
        time_to_contact_s: None,
        time_to_convergence_s: None,
        time_to_insertion_s: None,
        duration_s: 0.0,
        corrections: 0,
        peak_force_n: f64::INFINITY,
        peak_fz_n: f64::INFINITY,
        bound_n: 0.0,
        error: None,
    }
}

fn policy_attempt(
    bench: &Bench,
    name: ControllerName,
    model: Option<&MisalignmentModel>,
    cfg: &Valid<TestBedConfig>,
    draw: &Draw,
    stream: u64,
    mut samples: Option<&mut Vec<[f64; 2]>>,
) -> Result<AttemptRecord, InsertError> {
    let e = draw.misalignment_m;
    let scenario = Scenario::misaligned(e[0], e[1]);
    let sensor_seed = bench.seed ^ stream.wrapping_mul(0x9E37_79B9_7F4A_7C15);
    let controller = pih_sim::controller(cfg, name);
    let mut cycle = start_cycle(cfg, controller, &scenario, sensor_seed)?;
    let t0 = cycle.motion_start();
    let oracle = Oracle {
        policy: *bench.policy,
        misalignment: Mutex::new(e),
    };
    let mut policy = PolicyState::new(&bench.policy, &cfg.trajectory, &cycle)?;
    let contact_force = bench.policy.signature.contact_force;
    let (mut contact, mut peak_fz) = (None, 0.0f64);
    let mut action = Action::Accommodate(Vector3::zeros());
    loop {
        let s = match action {
            Action::Accommodate(d) => cycle.step(&d)?,
            Action::Hold(d) => cycle.step_frozen(&d)?,
            Action::Done => break,
        };
        let fz = s.wrench[2];
        if !s.held() && fz.is_finite() {
            peak_fz = peak_fz.max(fz);
            if contact.is_none() && fz > contact_force {
                contact = Some(s.t - t0);
            }
        }
        if let Some(samples) = samples.as_deref_mut() {
            samples.push([s.t - t0, s.wrench.fixed_rows::<3>(0).norm()]);
        }
        action = match model {
            Some(m) => policy.on_sample(&s, m)?,
            None => policy.on_sample(&s, &oracle)?,
        };
    }
    let run = policy.finish();
    let cycles = (run.duration_s / cfg.timing.dt).ceil() as usize;
    let bound = theory_bound(cfg, name, draw, cycles.max(1));
    Ok(AttemptRecord {
        stream,
        draw: *draw,
        outcome: Some(run.outcome),
        time_to_contact_s: contact,
        time_to_convergence_s: run.corrections.first().map(|c| c.t_s),
        time_to_insertion_s: run.time_to_insertion_s,
        duration_s: run.duration_s,
        corrections: run.corrections.len(),
        peak_force_n: run.peak_force_n,
        peak_fz_n: peak_fz,
        bound_n: bound.total(),
        error: None,
    })
}

/// Trains `point`'s models and runs its attempts `streams` in parallel (on the current rayon
/// pool), advancing `task` by one per attempt; the result does not depend on the number of
/// threads. An evaluation the bench's journal holds is read instead of run, and one that is run
/// is written to it.
pub fn evaluate(
    bench: &Bench,
    point: &DesignPoint,
    streams: std::ops::Range<u64>,
    task: &dyn Task,
) -> Result<Evaluation, LabError> {
    let attempts = streams.end.saturating_sub(streams.start);
    let key = bench
        .journal
        .as_ref()
        .map(|_| Journal::key(&bench.fingerprint(), point, &streams));
    if let (Some(journal), Some(key)) = (&bench.journal, &key)
        && let Some(done) = journal.get(key)
    {
        task.advance(attempts);
        return Ok(done);
    }
    // A point whose models cannot be trained (its setting refused on the nominal cell, a
    // simulation that fails) fails on every attempt, as one that validation refuses does.
    let (records, model) = match bench.models(point) {
        Ok(models) => {
            let records: Vec<AttemptRecord> = streams
                .into_par_iter()
                .map(|j| {
                    let r = run_attempt(bench, point, &models, j, false).0;
                    task.advance(1);
                    r
                })
                .collect();
            (records, Some(models.summary))
        }
        Err(e) => {
            let why = crate::error::one_line(&e.to_string());
            task.advance(attempts);
            let records = streams
                .map(|j| AttemptRecord {
                    error: Some(why.clone()),
                    ..unrun(configure(bench, point, j).0, j)
                })
                .collect();
            (records, None)
        }
    };
    let evaluation = Evaluation {
        model,
        ..summarize(bench, point, &records)
    };
    if let (Some(journal), Some(key)) = (&bench.journal, &key) {
        journal.put(key, &evaluation)?;
    }
    Ok(evaluation)
}

fn mean(values: impl Iterator<Item = f64>) -> Option<f64> {
    let (sum, n) = values.fold((0.0, 0u64), |(s, n), v| (s + v, n + 1));
    (n > 0).then(|| sum / n as f64)
}

/// The figures of merit of `point` over `records` (in stream order).
pub fn summarize(bench: &Bench, point: &DesignPoint, records: &[AttemptRecord]) -> Evaluation {
    let attempts = records.len() as u64;
    let inserted = |r: &&AttemptRecord| r.outcome == Some(TrialOutcome::Inserted);
    let successes = records.iter().filter(inserted).count() as u64;
    let mut outcomes = BTreeMap::new();
    for r in records {
        let key = r.outcome.map_or("error", TrialOutcome::as_str);
        *outcomes.entry(key.to_string()).or_insert(0) += 1;
    }
    let total: f64 = records.iter().map(|r| r.duration_s).sum();
    let max = |f: fn(&AttemptRecord) -> f64| records.iter().map(f).fold(0.0f64, f64::max);
    let peak_force_n = max(|r| r.peak_force_n);
    Evaluation {
        point: *point,
        attempts,
        successes,
        success_rate: if attempts > 0 {
            successes as f64 / attempts as f64
        } else {
            0.0
        },
        mean_time_to_contact_s: mean(records.iter().filter_map(|r| r.time_to_contact_s)),
        mean_time_to_convergence_s: mean(records.iter().filter_map(|r| r.time_to_convergence_s)),
        converged: records
            .iter()
            .filter(|r| r.time_to_convergence_s.is_some())
            .count() as u64,
        mean_time_to_insertion_s: mean(records.iter().filter_map(|r| r.time_to_insertion_s)),
        time_per_insertion_s: (successes > 0).then(|| total / successes as f64),
        objective_s: if successes > 0 {
            total / successes as f64
        } else {
            bench.policy.time_limit
        },
        peak_force_n,
        mean_peak_force_n: mean(records.iter().map(|r| r.peak_force_n)).unwrap_or(0.0),
        peak_fz_n: max(|r| r.peak_fz_n),
        bound_n: max(|r| r.bound_n),
        within_bound: records.iter().filter(|r| r.peak_fz_n <= r.bound_n).count() as u64,
        feasible: successes > 0 && peak_force_n < bench.max_force_n,
        outcomes,
        mean_corrections: mean(records.iter().map(|r| r.corrections as f64)).unwrap_or(0.0),
        model: None,
        first_error: records.iter().find_map(|r| r.error.clone()),
        mean_duration_s: if attempts > 0 {
            total / attempts as f64
        } else {
            0.0
        },
    }
}
