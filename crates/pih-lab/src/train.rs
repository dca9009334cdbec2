//! The misalignment models of a collection (paper V-C, V-D). The settled signatures
//! are split (stratified by the signs of ex and ey, seeded) or cross-validated; the classifiers
//! of the signs and the regressors of the size are fitted on the training rows and scored on the
//! held-out ones; `model.json` holds the models, `metrics.json` the scores and how they were got.

use std::path::Path;
use std::sync::Arc;
use std::time::Instant;

use pih_core::params::ensure;
use pih_core::{InvalidParameter, Valid, Validate, files};
use pih_learn::Matrix;
use pih_learn::calibration::{self, Coverage, Reliability};

use crate::figures::reliability;
use pih_learn::features::FeatureSet;
use pih_learn::kernel::{KernelKind, Rbf};
use pih_learn::metrics;
use pih_learn::scaling::Scaling;
use pih_learn::search::SearchParams;
use pih_learn::selection::{self, Candidate, SelectionParams, SelectionReport};
use pih_learn::split::{Split, SplitParams};
use pih_learn::{LearnError, MisalignmentModel, MisalignmentParams};
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::Serialize;

use crate::error::LabError;
use crate::formats::folder;
use crate::formats::signatures::{self, RowCounts, TrainingData};

/// Layout version of `metrics.json` (2: `kernel`, `selection`, a null `scaling` when chosen;
/// 3: `selection`'s screen, `screen_rows`, `finalists`, each candidate's `screen` scores and
/// no full-row scores for a candidate the screen did not pass; `prior`).
pub const SCHEMA_VERSION: u32 = 3;
/// The model file inside a `pih train` folder; `pih insert --models DIR` reads it.
pub const MODEL_FILE: &str = "model.json";
/// The metrics file inside a `pih train` folder.
pub const METRICS_FILE: &str = "metrics.json";

/// Which kernel shape the models use.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize)]
#[cfg_attr(feature = "clap", derive(clap::ValueEnum))]
#[serde(rename_all = "snake_case")]
pub enum KernelChoice {
    /// One length scale for every feature.
    Isotropic,
    /// One length scale per feature (ARD).
    Ard,
    /// Per model, the kernel shape and (unless `--scaling` fixes it) the scaling with the best
    /// 5-fold cross-validated score on the training rows (screened on a subsample of 300 of
    /// them when there are at least 600; see `pih_learn::selection`).
    #[default]
    Auto,
}

/// Default restarts of a fixed kernel's searches.
pub const FIXED_RESTARTS: u64 = 2;

/// Default restarts of `Auto`'s searches: none, since each ARD search starts from the
/// isotropic optimum (at least as likely as it) and there are four candidates to fit.
pub const AUTO_RESTARTS: u64 = 0;

/// Folds of the cross-validation behind [`KernelChoice::Auto`].
pub const SELECTION_FOLDS: usize = 5;

/// How to train: which inputs, how to split, how hard to search.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TrainParams {
    /// Wrench components the models see.
    pub features: FeatureSet,
    /// Kernel shape, or `Auto` to choose it per model.
    pub kernel: KernelChoice,
    /// Input scaling (fitted on the training rows only); `None`: standard for a fixed kernel,
    /// chosen between standard and quantile by `Auto`.
    pub scaling: Option<Scaling>,
    /// Fraction of the episodes held out for the test metrics (stratified by the signs of ex and
    /// ey), in (0, 1).
    pub test_fraction: f64,
    /// Instead of one split: k-fold cross-validation (2 to 20 folds); the metrics are the mean
    /// and standard deviation over the folds, and the model is fitted on all episodes.
    pub folds: Option<u64>,
    /// Seed of the split and of the hyper-parameter restarts.
    pub seed: u64,
    /// Random restarts of each hyper-parameter search, after the run from the default start
    /// (by default [`AUTO_RESTARTS`] for `Auto`, [`FIXED_RESTARTS`] for a fixed kernel).
    pub restarts: u64,
    /// Most rows a GP is fitted on (its cost grows as the cube of the rows, its memory as the
    /// square): a larger table is subsampled to this many, seeded, and the metrics say so.
    pub max_rows: usize,
}

impl Default for TrainParams {
    fn default() -> Self {
        Self {
            features: FeatureSet::Full,
            kernel: KernelChoice::Auto,
            scaling: None,
            test_fraction: 0.3,
            folds: None,
            seed: 1,
            restarts: AUTO_RESTARTS,
            max_rows: DEFAULT_MAX_ROWS,
        }
    }
}

/// Default of [`TrainParams::max_rows`]: a fit of 4000 rows takes about a minute here.
pub const DEFAULT_MAX_ROWS: usize = 4000;

/// A table larger than [`TrainParams::max_rows`] was subsampled.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
pub struct Subsample {
    /// Rows usable before subsampling.
    pub from: usize,
    /// Rows kept.
    pub to: usize,
    /// Seed of the choice.
    pub seed: u64,
}

impl Validate for TrainParams {
    fn validate(&self) -> Result<(), InvalidParameter> {
        let f = self.test_fraction;
        ensure(
            f > 0.0 && f < 1.0,
            "test_fraction",
            f,
            "a fraction in (0, 1), e.g. 0.3",
        )?;
        if let Some(k) = self.folds {
            ensure((2..=20).contains(&k), "folds", k, "2 to 20")?;
        }
        ensure(self.restarts <= 50, "restarts", self.restarts, "0 to 50")?;
        let m = self.max_rows;
        ensure((10..=20_000).contains(&m), "max_rows", m, "10 to 20000")
    }
}

/// The test scores of the four models (on the held-out rows; means over folds for k-fold).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Scores {
    /// Classifier of sign(ex): fraction right.
    pub accuracy_x: f64,
    /// Classifier of sign(ey): fraction right.
    pub accuracy_y: f64,
    /// Regressor of ex: root-mean-square error, mm.
    pub rmse_x_mm: f64,
    /// Regressor of ey: root-mean-square error, mm.
    pub rmse_y_mm: f64,
    /// Regressor of ex: fraction of predicted means on the right side of zero.
    pub direction_accuracy_x: f64,
    /// Regressor of ey: the same.
    pub direction_accuracy_y: f64,
}

impl Scores {
    pub(crate) fn as_array(&self) -> [f64; 6] {
        [
            self.accuracy_x,
            self.accuracy_y,
            self.rmse_x_mm,
            self.rmse_y_mm,
            self.direction_accuracy_x,
            self.direction_accuracy_y,
        ]
    }

    pub(crate) fn from_array(a: [f64; 6]) -> Self {
        Scores {
            accuracy_x: a[0],
            accuracy_y: a[1],
            rmse_x_mm: a[2],
            rmse_y_mm: a[3],
            direction_accuracy_x: a[4],
            direction_accuracy_y: a[5],
        }
    }
}

/// Whether the models' uncertainty means what it says, on held-out rows (for k-fold, every
/// row once, predicted by the fold's model that did not see it).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Calibration {
    /// Held-out rows the figures are over.
    pub n: usize,
    /// Regressors of ex and ey: how often the central 50/90/95 % intervals of the predictive
    /// distribution of a new misalignment (latent variance plus the fitted noise variance) held
    /// the true one.
    pub coverage: [Vec<Coverage>; 2],
    /// The same with the latent variance alone (too narrow: the misalignment is not a function
    /// of the noisy signature; shown for contrast).
    pub latent_coverage: [Vec<Coverage>; 2],
    /// Classifiers of sign(ex) and sign(ey): reliability bins (10 equal-width) and the expected
    /// calibration error.
    pub reliability: [Reliability; 2],
    /// Classifiers: Brier score, mean (p − y)².
    pub brier: [f64; 2],
}

/// Bins of the classifiers' reliability diagrams.
pub const RELIABILITY_BINS: usize = 10;

/// Held-out predictions, pooled over folds, that [`Calibration`] is computed from.
#[derive(Debug, Clone, Default)]
struct HeldOut {
    /// Per axis: P(e > 0), true sign.
    p: [Vec<f64>; 2],
    sign: [Vec<bool>; 2],
    /// Per axis: predictive mean, observation std, latent std, truth; m.
    mean: [Vec<f64>; 2],
    std: [Vec<f64>; 2],
    latent_std: [Vec<f64>; 2],
    truth: [Vec<f64>; 2],
}

impl HeldOut {
    fn add(
        &mut self,
        model: &MisalignmentModel,
        data: &TrainingData,
        rows: &[usize],
    ) -> Result<(), LearnError> {
        let raw = data.features.select_rows(rows);
        let x = &*model.inputs(&raw)?;
        for (axis, truth) in [&data.ex_m, &data.ey_m].into_iter().enumerate() {
            let p = model.classifier(axis).predict_proba(x)?;
            let r = model.regressor(axis).predict(x)?;
            self.p[axis].extend(p);
            self.sign[axis].extend(rows.iter().map(|&i| truth[i] > 0.0));
            self.mean[axis].extend(r.mean);
            self.std[axis].extend(r.variance.iter().map(|v| v.max(0.0).sqrt()));
            self.latent_std[axis].extend(r.latent_variance.iter().map(|v| v.max(0.0).sqrt()));
            self.truth[axis].extend(rows.iter().map(|&i| truth[i]));
        }
        Ok(())
    }

    fn calibration(&self) -> Result<Calibration, LearnError> {
        let axes = |f: &dyn Fn(usize) -> Result<Vec<Coverage>, LearnError>| -> Result<[Vec<Coverage>; 2], LearnError> {
            Ok([f(0)?, f(1)?])
        };
        Ok(Calibration {
            n: self.truth[0].len(),
            coverage: axes(&|a| {
                calibration::standard_coverage(&self.mean[a], &self.std[a], &self.truth[a])
            })?,
            latent_coverage: axes(&|a| {
                calibration::standard_coverage(&self.mean[a], &self.latent_std[a], &self.truth[a])
            })?,
            reliability: [
                calibration::reliability(&self.p[0], &self.sign[0], RELIABILITY_BINS)?,
                calibration::reliability(&self.p[1], &self.sign[1], RELIABILITY_BINS)?,
            ],
            brier: [
                calibration::brier_score(&self.p[0], &self.sign[0])?,
                calibration::brier_score(&self.p[1], &self.sign[1])?,
            ],
        })
    }
}

/// How the rows were divided.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct SplitReport {
    /// `holdout` (one stratified train/test split) or `k_fold`.
    pub kind: &'static str,
    /// Held-out fraction (holdout only).
    pub test_fraction: Option<f64>,
    /// Number of folds (k-fold only).
    pub folds: Option<u64>,
    /// Stratified by the pair (ex > 0, ey > 0).
    pub stratified_by: &'static str,
    /// Seed of the shuffle.
    pub seed: u64,
    /// Training rows (holdout; for k-fold, of the first fold).
    pub n_train: usize,
    /// Test rows (holdout; for k-fold, of the first fold).
    pub n_test: usize,
}

/// The fitted hyper-parameters of one model.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Hyper {
    /// The input scaling this model was fitted with.
    pub scaling: Scaling,
    /// The kernel (σ_f² and ℓ in scaled input units).
    pub kernel: Rbf,
    /// σ_n² of a regressor, in standardised target units; null for a classifier.
    pub noise_variance: Option<f64>,
    /// The (approximate, for a classifier) log marginal likelihood at the optimum.
    pub log_marginal_likelihood: f64,
}

/// `metrics.json`.
#[derive(Debug, Clone, Serialize)]
pub struct Metrics {
    /// Layout version, [`SCHEMA_VERSION`].
    pub schema_version: u32,
    /// Version of the program that wrote it.
    pub program_version: &'static str,
    /// The signature table trained on.
    pub data: String,
    /// Controller of the collection (from its meta.json; null for a table without one).
    pub controller: Option<String>,
    /// `full` or `reduced`.
    pub features: FeatureSet,
    /// Column names, in model input order.
    pub feature_names: Vec<&'static str>,
    /// Kernel shape asked for.
    pub kernel: KernelChoice,
    /// Input scaling asked for; null when `auto` chose it per model (each model's is in
    /// `hyper_parameters`).
    pub scaling: Option<Scaling>,
    /// `auto` only: every candidate's cross-validated scores per model, and the choice (for
    /// k-fold, of the final fit on all rows).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub selection: Option<SelectionReport>,
    /// Rows used and left out.
    pub rows: RowCounts,
    /// The split.
    pub split: SplitReport,
    /// Present when the table was larger than `max_rows` and subsampled.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub subsample: Option<Subsample>,
    /// Test scores (k-fold: mean over folds).
    #[serde(flatten)]
    pub scores: Scores,
    /// Standard deviation of the scores over folds (k-fold only).
    pub scores_std: Option<Scores>,
    /// Interval coverage and classifier calibration on the held-out rows.
    pub calibration: Calibration,
    /// Present when the models were adapted from a prior model (`--prior-model`).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub prior: Option<PriorReport>,
    /// Hyper-parameters of the models in model.json: classifier_x, classifier_y, regressor_x,
    /// regressor_y.
    pub hyper_parameters: [Hyper; 4],
    /// Wall time of the fits and predictions, s.
    pub fit_time_s: f64,
}

/// A model of another cell that `train` adapts from (`pih train --prior-model`).
#[derive(Debug, Clone, PartialEq)]
pub struct Prior {
    /// The model.
    pub model: Arc<MisalignmentModel>,
    /// Where it came from, for the report (its file).
    pub source: String,
}

impl Prior {
    /// Reads the model file at `path` (written by `pih train`).
    pub fn read(path: &Path) -> Result<Prior, LabError> {
        Ok(Prior {
            model: Arc::new(read_model(path)?),
            source: path.display().to_string(),
        })
    }
}

/// What `metrics.json` says of the prior the models were adapted from.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct PriorReport {
    /// Its model file.
    pub model: String,
    /// Rows it was fitted on (its regressor of ex).
    pub n_train: usize,
    /// The prior alone, unadapted, on the same held-out rows as the adapted models (k-fold:
    /// on every row, none of which it saw): what adapting bought.
    pub scores: Scores,
}

/// How `train` fits: the command's flags as the learning crate's parameters.
pub fn model_params(
    features: FeatureSet,
    kernel: KernelKind,
    scaling: Scaling,
    seed: u64,
    restarts: u64,
) -> MisalignmentParams {
    let mut p = MisalignmentParams {
        features,
        ..MisalignmentParams::default()
    };
    p.classifier.kernel = kernel.initial(features.len());
    p.regressor.kernel = kernel.initial(features.len());
    let search = SearchParams {
        n_restarts: restarts as usize,
        seed,
        ..SearchParams::default()
    };
    p.classifier.scaling = scaling;
    p.classifier.search = search.clone();
    p.regressor.scaling = scaling;
    p.regressor.search = SearchParams {
        // Different start points for the regressors: their surfaces are unrelated.
        seed: seed.wrapping_add(1),
        ..search
    };
    p
}

/// How the models are fitted: one configuration, or per model the best of several by
/// cross-validation on the training rows.
#[derive(Debug, Clone, PartialEq)]
pub enum Fitter {
    /// One kernel shape and scaling for all four models.
    Fixed(MisalignmentParams),
    /// The candidates of `selection`, fitted with `base`'s other settings.
    Selected {
        /// Features, search and bounds of every candidate.
        base: MisalignmentParams,
        /// The candidates and the cross-validation.
        selection: SelectionParams,
    },
}

impl Fitter {
    /// The fitter of `pih train`'s flags: `scaling` `None` means standard for a fixed kernel,
    /// and both standard and quantile for `Auto`.
    pub fn new(
        features: FeatureSet,
        kernel: KernelChoice,
        scaling: Option<Scaling>,
        seed: u64,
        restarts: u64,
    ) -> Fitter {
        let fixed = |k| model_params(features, k, scaling.unwrap_or_default(), seed, restarts);
        match kernel {
            KernelChoice::Isotropic => Fitter::Fixed(fixed(KernelKind::Isotropic)),
            KernelChoice::Ard => Fitter::Fixed(fixed(KernelKind::Ard)),
            KernelChoice::Auto => {
                let scalings = match scaling {
                    Some(s) => vec![s],
                    None => vec![Scaling::Standard, Scaling::Quantile],
                };
                let candidates = scalings
                    .iter()
                    .flat_map(|&scaling| {
                        [KernelKind::Isotropic, KernelKind::Ard]
                            .map(|kernel| Candidate { kernel, scaling })
                    })
                    .collect();
                Fitter::Selected {
                    base: fixed(KernelKind::Isotropic),
                    selection: SelectionParams {
                        candidates,
                        folds: SELECTION_FOLDS,
                        seed: seed ^ SELECTION_SALT,
                        ..SelectionParams::default()
                    },
                }
            }
        }
    }

    /// The same fitter, adapting from `prior` (`crate::train::Prior`): every model's kernel
    /// takes the stacked inputs (`pih_learn::prior`).
    pub fn with_prior(self, prior: Option<Arc<MisalignmentModel>>) -> Fitter {
        let adapt = |mut p: MisalignmentParams| {
            p.prior = prior.clone();
            let d = p.input_width();
            p.classifier.kernel = KernelKind::of(&p.classifier.kernel).initial(d);
            p.regressor.kernel = KernelKind::of(&p.regressor.kernel).initial(d);
            p
        };
        match self {
            Fitter::Fixed(p) => Fitter::Fixed(adapt(p)),
            Fitter::Selected { base, selection } => Fitter::Selected {
                base: adapt(base),
                selection,
            },
        }
    }

    /// Fits the models to signatures `x` and misalignments (m).
    pub fn fit(
        &self,
        x: &Matrix,
        ex_m: &[f64],
        ey_m: &[f64],
    ) -> Result<(MisalignmentModel, Option<SelectionReport>), LearnError> {
        match self {
            Fitter::Fixed(p) => Ok((p.check()?.fit(x, ex_m, ey_m)?, None)),
            Fitter::Selected { base, selection } => {
                let (m, r) = selection::fit_selected(base, selection, x, ex_m, ey_m)?;
                Ok((m, Some(r)))
            }
        }
    }
}

/// Keeps the selection's folds apart from the split's stream.
const SELECTION_SALT: u64 = 0x5345_4c45_4354; // "SELECT"

fn learn(path: &Path) -> impl Fn(LearnError) -> LabError + '_ {
    move |e| LabError::input(path, format!("cannot fit the models: {e}"))
}

/// Fits on `split.train`, scores on `split.test`.
pub fn fit_and_score(
    data: &TrainingData,
    p: &MisalignmentParams,
    split: &Split,
) -> Result<(MisalignmentModel, Scores), LabError> {
    let (model, scores, _) = fit_and_score_with(data, &Fitter::Fixed(p.clone()), split)?;
    Ok((model, scores))
}

/// Fits with `fitter` on `split.train`, scores on `split.test`.
pub fn fit_and_score_with(
    data: &TrainingData,
    fitter: &Fitter,
    split: &Split,
) -> Result<(MisalignmentModel, Scores, Option<SelectionReport>), LabError> {
    let err = learn(&data.path);
    let pick = |v: &[f64], idx: &[usize]| idx.iter().map(|&i| v[i]).collect::<Vec<_>>();
    let x_train = data.features.select_rows(&split.train);
    let (model, selection) = fitter
        .fit(
            &x_train,
            &pick(&data.ex_m, &split.train),
            &pick(&data.ey_m, &split.train),
        )
        .map_err(&err)?;
    let scores = score(&model, data, &split.test)?;
    Ok((model, scores, selection))
}

/// The scores of `model` on the rows `rows` of `data` (which may come from another cell than
/// the one it was fitted on).
pub fn score(
    model: &MisalignmentModel,
    data: &TrainingData,
    rows: &[usize],
) -> Result<Scores, LabError> {
    let err = learn(&data.path);
    let pick = |v: &[f64], idx: &[usize]| idx.iter().map(|&i| v[i]).collect::<Vec<_>>();
    let x_test = data.features.select_rows(rows);
    let pred = model.predict(&x_test).map_err(&err)?;
    let truth = [pick(&data.ex_m, rows), pick(&data.ey_m, rows)];
    let mut a = [0.0; 6];
    for axis in 0..2 {
        let sign: Vec<bool> = truth[axis].iter().map(|&e| e > 0.0).collect();
        let label: Vec<bool> = pred.iter().map(|q| q.p_positive[axis] > 0.5).collect();
        let mean_mm: Vec<f64> = pred.iter().map(|q| q.mean_m[axis] * 1e3).collect();
        let truth_mm: Vec<f64> = truth[axis].iter().map(|e| e * 1e3).collect();
        a[axis] = metrics::accuracy(&label, &sign).map_err(&err)?;
        a[2 + axis] = metrics::rmse(&mean_mm, &truth_mm).map_err(&err)?;
        a[4 + axis] = metrics::direction_accuracy(&mean_mm, &truth_mm).map_err(&err)?;
    }
    Ok(Scores::from_array(a))
}

/// The stratum of each row: the signs of its misalignment.
pub fn strata(data: &TrainingData) -> Vec<(bool, bool)> {
    data.ex_m
        .iter()
        .zip(&data.ey_m)
        .map(|(&x, &y)| (x > 0.0, y > 0.0))
        .collect()
}

/// What `pih train` produces, before it is written.
pub struct Trained {
    /// The models (fitted on the training rows; on all rows for k-fold).
    pub model: MisalignmentModel,
    /// Their scores and provenance.
    pub metrics: Metrics,
}

/// Trains on the collection (or signature table) in `data_dir`.
pub fn train(data_dir: &Path, params: &Valid<TrainParams>) -> Result<Trained, LabError> {
    train_with(data_dir, params, None)
}

/// Trains on the collection (or signature table) in `data_dir`, adapting from `prior` when one
/// is given (its feature set must be `params`'s).
pub fn train_with(
    data_dir: &Path,
    params: &Valid<TrainParams>,
    prior: Option<&Prior>,
) -> Result<Trained, LabError> {
    let TrainParams {
        features,
        kernel,
        scaling,
        test_fraction,
        folds,
        seed,
        restarts,
        max_rows,
    } = **params;
    let data = signatures::read_training(data_dir, features)?;
    let (data, subsample) = subsample(data, max_rows, seed);
    let controller = if data_dir.join(folder::META_FILE).exists() {
        Some(folder::read_meta(data_dir)?.run.controller)
    } else {
        None
    };
    if let Some(p) = prior
        && p.model.features() != features
    {
        return Err(LabError::input(
            Path::new(&p.source),
            format!(
                "the prior model takes the {:?} feature set, the models to fit the {features:?} one (--features)",
                p.model.features()
            ),
        ));
    }
    let fitter = Fitter::new(features, kernel, scaling, seed, restarts)
        .with_prior(prior.map(|p| p.model.clone()));
    let strata = strata(&data);
    let err = learn(&data.path);
    let started = Instant::now();
    let mut held_out = HeldOut::default();
    // The rows the scores come from, for the prior's own scores.
    let mut scored_rows: Vec<usize> = Vec::new();
    let (model, scores, scores_std, split, selection) = match folds {
        None => {
            let split = SplitParams {
                test_fraction,
                seed,
            }
            .split(&strata)
            .map_err(&err)?;
            let (model, scores, selection) = fit_and_score_with(&data, &fitter, &split)?;
            held_out.add(&model, &data, &split.test).map_err(&err)?;
            scored_rows.clone_from(&split.test);
            let report = SplitReport {
                kind: "holdout",
                test_fraction: Some(test_fraction),
                folds: None,
                stratified_by: "sign(ex), sign(ey)",
                seed,
                n_train: split.train.len(),
                n_test: split.test.len(),
            };
            (model, scores, None, report, selection)
        }
        Some(k) => {
            let splits = pih_learn::split::KFoldParams {
                k: k as usize,
                seed,
            }
            .folds(&strata)
            .map_err(&err)?;
            let mut all = Vec::with_capacity(splits.len());
            for s in &splits {
                let (m, scores, _) = fit_and_score_with(&data, &fitter, s)?;
                held_out.add(&m, &data, &s.test).map_err(&err)?;
                all.push(scores.as_array());
            }
            let n = all.len() as f64;
            let mean: [f64; 6] = std::array::from_fn(|j| all.iter().map(|a| a[j]).sum::<f64>() / n);
            let std: [f64; 6] = std::array::from_fn(|j| {
                (all.iter().map(|a| (a[j] - mean[j]).powi(2)).sum::<f64>() / n).sqrt()
            });
            let (model, selection) = fitter
                .fit(&data.features, &data.ex_m, &data.ey_m)
                .map_err(&err)?;
            scored_rows = (0..data.ex_m.len()).collect();
            let report = SplitReport {
                kind: "k_fold",
                test_fraction: None,
                folds: Some(k),
                stratified_by: "sign(ex), sign(ey)",
                seed,
                n_train: splits[0].train.len(),
                n_test: splits[0].test.len(),
            };
            (
                model,
                Scores::from_array(mean),
                Some(Scores::from_array(std)),
                report,
                selection,
            )
        }
    };
    let fit_time_s = started.elapsed().as_secs_f64();
    let calibration = held_out.calibration().map_err(&err)?;
    let prior = match prior {
        Some(p) => Some(PriorReport {
            model: p.source.clone(),
            n_train: p.model.regressor(0).n_train(),
            scores: score(&p.model, &data, &scored_rows)?,
        }),
        None => None,
    };
    let hyper = |axis: usize, classifier: bool| {
        if classifier {
            let m = model.classifier(axis);
            Hyper {
                scaling: m.scaler().kind,
                kernel: m.kernel().clone(),
                noise_variance: None,
                log_marginal_likelihood: m.log_marginal_likelihood(),
            }
        } else {
            let m = model.regressor(axis);
            Hyper {
                scaling: m.scaler().kind,
                kernel: m.kernel().clone(),
                noise_variance: Some(m.noise_variance()),
                log_marginal_likelihood: m.log_marginal_likelihood(),
            }
        }
    };
    let metrics = Metrics {
        schema_version: SCHEMA_VERSION,
        program_version: env!("CARGO_PKG_VERSION"),
        data: data.path.display().to_string(),
        controller,
        features,
        feature_names: features.columns().to_vec(),
        kernel,
        scaling,
        selection,
        rows: data.counts,
        split,
        subsample,
        scores,
        scores_std,
        calibration,
        prior,
        hyper_parameters: [
            hyper(0, true),
            hyper(1, true),
            hyper(0, false),
            hyper(1, false),
        ],
        fit_time_s,
    };
    Ok(Trained { model, metrics })
}

/// The rows of `data`, or `max_rows` of them chosen uniformly at random (seeded by `seed`),
/// in table order.
fn subsample(data: TrainingData, max_rows: usize, seed: u64) -> (TrainingData, Option<Subsample>) {
    let n = data.ex_m.len();
    if n <= max_rows {
        return (data, None);
    }
    let mut rng = ChaCha8Rng::seed_from_u64(seed ^ SUBSAMPLE_SALT);
    let mut idx: Vec<usize> = (0..n).collect();
    for i in 0..max_rows {
        let j = rng.random_range(i..n);
        idx.swap(i, j);
    }
    idx.truncate(max_rows);
    idx.sort_unstable();
    let pick = |v: &[f64]| idx.iter().map(|&i| v[i]).collect::<Vec<_>>();
    let kept = TrainingData {
        features: data.features.select_rows(&idx),
        ex_m: pick(&data.ex_m),
        ey_m: pick(&data.ey_m),
        ..data
    };
    let report = Subsample {
        from: n,
        to: max_rows,
        seed,
    };
    (kept, Some(report))
}

/// Keeps the subsample's random stream apart from the split's.
const SUBSAMPLE_SALT: u64 = 0x5355_4253_414d; // "SUBSAM"

/// Writes model.json and metrics.json into `out`. The model file is read back before it is
/// written: what `train` writes, [`read_model`] reads, or nothing is written.
pub fn write(out: &Path, trained: &Trained) -> Result<(), LabError> {
    let fail = |e: serde_json::Error| LabError::failed("model.json", e);
    let mut bytes = serde_json::to_vec_pretty(&trained.model).map_err(fail)?;
    bytes.push(b'\n');
    serde_json::from_slice::<MisalignmentModel>(&bytes).map_err(|e| {
        LabError::failed(
            "the fitted models",
            format!("would not load back ({e}): the training data break the fit"),
        )
    })?;
    files::create_dir(out)?;
    files::write_bytes(&out.join(MODEL_FILE), &bytes)?;
    files::write_json(&out.join(METRICS_FILE), &trained.metrics)?;
    let c = &trained.metrics.calibration;
    reliability::reliability_diagram(
        &out.join(RELIABILITY_FIGURE),
        &[
            ("sign(ex) classifier", &c.reliability[0]),
            ("sign(ey) classifier", &c.reliability[1]),
        ],
    )?;
    reliability::coverage_chart(
        &out.join(COVERAGE_FIGURE),
        &[
            ("ex regressor", &c.coverage[0]),
            ("ey regressor", &c.coverage[1]),
            ("ex, latent std only", &c.latent_coverage[0]),
            ("ey, latent std only", &c.latent_coverage[1]),
        ],
    )?;
    Ok(())
}

/// Stem of the classifiers' reliability diagram in a `pih train` folder (PNG and SVG).
pub const RELIABILITY_FIGURE: &str = "reliability";
/// Stem of the regressors' interval-coverage chart in a `pih train` folder (PNG and SVG).
pub const COVERAGE_FIGURE: &str = "coverage";

/// Largest model file read, bytes: a model of the largest training set is a few megabytes.
pub const MAX_MODEL_BYTES: u64 = 256 << 20;

/// Reads a model file written by `pih train`: a missing, corrupt or other-version file is an
/// input error naming it.
pub fn read_model(path: &Path) -> Result<MisalignmentModel, LabError> {
    if let Ok(m) = std::fs::metadata(path)
        && m.len() > MAX_MODEL_BYTES
    {
        return Err(LabError::input(
            path,
            format!(
                "{} bytes: larger than any model file (at most {MAX_MODEL_BYTES} bytes)",
                m.len()
            ),
        ));
    }
    let text = std::fs::read_to_string(path)
        .map_err(|e| LabError::input(path, format!("cannot read the model file: {e}")))?;
    serde_json::from_str(&text).map_err(|e| {
        LabError::input(
            path,
            format!(
                "not a model file of this program (pih train writes schema_version {}): {e}",
                pih_learn::misalignment::SCHEMA_VERSION
            ),
        )
    })
}
