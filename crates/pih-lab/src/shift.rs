//! Robustness under shift: models trained on one cell, evaluated on others (the question every
//! user of a learned policy asks first). For the training cell a collection and the models of
//! `pih train`; for each test cell a collection of its own (its episodes drawn from another seed,
//! so that even the training cell is met with new attempts), the models' accuracy and RMSE on
//! it, and insertion trials on it from start errors uniform in ±range (as the collection drew
//! them):
//!
//! ```text
//! DIR/train/collection/  DIR/train/models/
//! DIR/test/{name}/collection/  DIR/test/{name}/insert/
//! DIR/shift.json  DIR/shift.png  DIR/shift.svg
//! ```
//!
//! Every collection resumes, so an interrupted run continues where it stopped.

use std::path::Path;

use pih_control::Accommodation;
use pih_core::params::ensure;
use pih_core::{InvalidParameter, Valid, Validate, files};
use pih_insert::PolicyKind;
use pih_learn::features::FeatureSet;
use pih_sim::TestBedConfig;
use serde::Serialize;

use crate::collect::{CollectParams, collect};
use crate::error::LabError;
use crate::figures::save_figure;
use crate::figures::shift::ShiftFigure;
use crate::formats::signatures;
use crate::insert::{self, EstimatorChoice, EstimatorKind, Experiment, PolicyFile};
use crate::progress::Progress;
use crate::train::{self, Scores, TrainParams};

/// Version of `shift.json`.
pub const SCHEMA_VERSION: u32 = 1;

/// Added to the run's seed for the test collections, so that they are new attempts even on
/// the training cell.
const TEST_SEED_SALT: u64 = 0x0053_4849_4654; // "SHIFT"

/// A cell by name: a preset (`lab`), a preset set up again (`lab@7`: calibration seed 7) or a
/// configuration file.
#[derive(Debug, Clone, PartialEq)]
pub struct NamedCell {
    /// How reports name it.
    pub name: String,
    /// Its configuration.
    pub config: Valid<TestBedConfig>,
}

/// What a shift experiment runs.
#[derive(Debug, Clone, PartialEq)]
pub struct ShiftParams {
    /// The cell the models are trained on.
    pub train: NamedCell,
    /// The cells they are evaluated on.
    pub tests: Vec<NamedCell>,
    /// The accommodation controller of every attempt.
    pub controller: Accommodation,
    /// The insertion policy of the trials.
    pub policy: PolicyKind,
    /// Episodes of the training collection.
    pub train_episodes: u64,
    /// Episodes of each test collection.
    pub test_episodes: u64,
    /// Insertion trials on each test cell.
    pub trials: u64,
    /// Half-width of the collections' misalignment and of the trials' start errors, mm.
    pub range_mm: f64,
    /// Seed of every stage.
    pub seed: u64,
    /// Restarts of the GP hyper-parameter search.
    pub restarts: u64,
    /// Worker threads (None: one per core); results do not depend on it.
    pub threads: Option<usize>,
}

impl Validate for ShiftParams {
    fn validate(&self) -> Result<(), InvalidParameter> {
        ensure(
            !self.tests.is_empty() && self.tests.len() <= 16,
            "test",
            self.tests.len(),
            "1 to 16 test cells",
        )?;
        for (field, n, lo) in [
            ("train_episodes", self.train_episodes, 20),
            ("test_episodes", self.test_episodes, 10),
            ("trials", self.trials, 1),
        ] {
            ensure(
                (lo..=crate::collect::MAX_EPISODES).contains(&n),
                field,
                n,
                format!("{lo} to 1000000"),
            )?;
        }
        let r = self.range_mm;
        ensure(
            r.is_finite() && r > 0.0 && r <= crate::collect::MAX_RANGE_MM,
            "range_mm",
            r,
            "a half-width in mm in (0, 20]",
        )?;
        let mut names: Vec<&str> = self.tests.iter().map(|c| c.name.as_str()).collect();
        names.sort_unstable();
        names.dedup();
        ensure(
            names.len() == self.tests.len(),
            "test",
            self.tests
                .iter()
                .map(|c| c.name.as_str())
                .collect::<Vec<_>>()
                .join(","),
            "distinct cells",
        )
    }
}

/// The models of the training cell on one test cell.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ShiftRow {
    /// The test cell.
    pub test: String,
    /// Accuracy and RMSE of the models on the test collection's converged signatures.
    pub scores: Scores,
    /// Signatures scored.
    pub signatures: usize,
    /// Insertion trials.
    pub trials: u64,
    /// Share of them inserted.
    pub success_rate: f64,
    /// Wilson 95 % interval of that share.
    pub success_ci95: [f64; 2],
    /// Mean corrections of the successful trials.
    pub mean_corrections: Option<f64>,
}

/// `shift.json`.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ShiftReport {
    /// [`SCHEMA_VERSION`].
    pub schema_version: u32,
    /// The training cell.
    pub train: String,
    /// The controller.
    pub controller: String,
    /// The policy of the trials.
    pub policy: String,
    /// Episodes of the training collection.
    pub train_episodes: u64,
    /// The models' own held-out scores (30 % of the training collection).
    pub train_scores: Scores,
    /// One row per test cell, in the order given.
    pub rows: Vec<ShiftRow>,
}

fn slug(name: &str) -> String {
    name.chars()
        .map(|c| if c.is_ascii_alphanumeric() { c } else { '_' })
        .collect()
}

/// Runs the experiment into `out`.
pub fn shift(
    params: &Valid<ShiftParams>,
    out: &Path,
    progress: &dyn Progress,
) -> Result<ShiftReport, LabError> {
    files::create_dir(out)?;
    let range = [params.range_mm; 2];
    let collection = |config: &Valid<TestBedConfig>, episodes, seed, dir: &Path| {
        let p = CollectParams {
            config: *config,
            controller: params.controller,
            episodes,
            seed,
            range_mm: range,
            full: false,
            shard: None,
            threads: params.threads,
        }
        .check()?;
        collect(&p, dir, progress)
    };
    let train_dir = out.join("train");
    let data = train_dir.join("collection");
    collection(
        &params.train.config,
        params.train_episodes,
        params.seed,
        &data,
    )?;
    let models = train_dir.join("models");
    let tp = TrainParams {
        seed: params.seed,
        restarts: params.restarts,
        ..TrainParams::default()
    }
    .check()?;
    let trained = train::train(&data, &tp)?;
    train::write(&models, &trained)?;

    let mut rows = Vec::with_capacity(params.tests.len());
    for cell in &params.tests {
        let dir = out.join("test").join(slug(&cell.name));
        let data = dir.join("collection");
        collection(
            &cell.config,
            params.test_episodes,
            params.seed.wrapping_add(TEST_SEED_SALT),
            &data,
        )?;
        let table = signatures::read_training(&data, FeatureSet::Full)?;
        let all: Vec<usize> = (0..table.ex_m.len()).collect();
        let scores = train::score(&trained.model, &table, &all)?;
        let mut policy = PolicyFile::default();
        policy.policy.kind = params.policy;
        let experiment = Experiment {
            config: cell.config,
            controller: params.controller,
            policy,
            policy_source: None,
            models: models.clone(),
            estimator: EstimatorChoice {
                kind: EstimatorKind::Uniform,
                range_mm: params.range_mm,
                ..EstimatorChoice::default()
            },
            trials: params.trials,
            seed: params.seed,
            threads: params.threads,
        };
        let r = insert::insert(&experiment, &dir.join("insert"), progress)?.report;
        rows.push(ShiftRow {
            test: cell.name.clone(),
            scores,
            signatures: all.len(),
            trials: r.trials,
            success_rate: r.success_rate,
            success_ci95: r.success_ci95,
            mean_corrections: r.mean_corrections,
        });
    }
    let report = ShiftReport {
        schema_version: SCHEMA_VERSION,
        train: params.train.name.clone(),
        controller: params.controller.as_str().to_string(),
        policy: params.policy.as_str().to_string(),
        train_episodes: params.train_episodes,
        train_scores: trained.metrics.scores,
        rows,
    };
    files::write_json(&out.join("shift.json"), &report)?;
    save_figure(
        &ShiftFigure { report: &report },
        &out.join("shift.png"),
        &out.join("shift.svg"),
    )?;
    Ok(report)
}
