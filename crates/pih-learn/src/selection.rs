//! Choosing each misalignment model's kernel shape and input scaling by k-fold cross-validation
//! on the training rows.
//!
//! Every candidate (a [`KernelKind`] and a [`Scaling`]) is fitted to the training rows, its
//! hyper-parameters by marginal likelihood as usual. Each of the four models then scores each
//! candidate by k-fold cross-validation with those hyper-parameters held fixed: the model is
//! refitted (scaler, Cholesky factor or Laplace mode) on k − 1 folds and predicts the held-out
//! one. Holding the hyper-parameters fixed is what makes the search affordable (re-optimising
//! them in every fold would cost k times as much); it lets the held-out fold inform the
//! hyper-parameters, which flatters every candidate a little, the richer ARD kernel most, so a
//! candidate is only preferred to the first one (the simplest) when it wins by more than
//! [`SelectionParams::margin`]. Each model keeps its own winner: a regressor of ex and a
//! classifier of sign(ey) need not share a kernel.
//!
//! Scores: regressors by the cross-validated RMSE of the predictive mean (target units);
//! classifiers by the cross-validated error rate (the policy acts on the sign), the Brier score
//! (mean (p − y)², how calibrated the probabilities are) reported beside it. Folds are
//! stratified by the signs of (ex, ey), and seeded.
//!
//! An ARD candidate's search starts from the isotropic candidate's optimum of the same model and
//! scaling (every ℓ_d at the isotropic ℓ), so the isotropic candidates are fitted first.
//!
//! **Screening** (successive halving with two rungs). A fit costs the cube of its rows, and the
//! ARD searches are the long ones, so on a large training set (at least twice
//! [`SelectionParams::screen_rows`]) all of the above is first done on a stratified, seeded
//! subsample of `screen_rows` rows; each model keeps its best [`SelectionParams::finalists`]
//! candidates there (by default one: the choice is the screen's), and only those are fitted to
//! all rows, each search starting from the candidate's optimum on the subsample (a few
//! iterations from the end), and cross-validated on all rows. The report has both sets of
//! scores. Everything is seeded and chosen by value, so the result does not depend on the
//! thread count.

use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use crate::error::LearnError;
use crate::gpc::{GpcModel, GpcParams};
use crate::gpr::{GprModel, GprParams};
use crate::kernel::KernelKind;
use crate::matrix::Matrix;
use crate::misalignment::{MisalignmentModel, MisalignmentParams};
use crate::scaling::Scaling;
use crate::search::SearchParams;
use crate::split::{KFoldParams, SplitParams};

/// One kernel shape and input scaling to try.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub struct Candidate {
    /// Length-scale shape.
    pub kernel: KernelKind,
    /// Input scaling, fitted on the rows each fit sees.
    pub scaling: Scaling,
}

/// How to choose among candidates.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SelectionParams {
    /// The candidates, simplest first (the first wins ties within `margin`).
    pub candidates: Vec<Candidate>,
    /// Folds of the cross-validation (2 to 20).
    pub folds: usize,
    /// Seed of the folds (and of the screening subsample).
    pub seed: u64,
    /// Relative improvement of the cross-validated score over the first candidate's that a
    /// later candidate needs to be chosen (e.g. 0.01: 1 % lower RMSE or error rate).
    pub margin: f64,
    /// Rows of the screening subsample (0: no screening). With at least twice as many training
    /// rows and more candidates than `finalists`, every candidate is first fitted and
    /// cross-validated on this many rows (stratified, seeded), and only each model's best
    /// `finalists` are fitted to all rows, their searches starting from the subsample's optimum.
    #[serde(default = "default_screen_rows")]
    pub screen_rows: usize,
    /// Candidates per model that pass the screen (1 to 16).
    #[serde(default = "default_finalists")]
    pub finalists: usize,
}

fn default_screen_rows() -> usize {
    SCREEN_ROWS
}

fn default_finalists() -> usize {
    FINALISTS
}

/// Default [`SelectionParams::screen_rows`].
pub const SCREEN_ROWS: usize = 300;
/// Default [`SelectionParams::finalists`].
pub const FINALISTS: usize = 1;

impl Default for SelectionParams {
    /// Isotropic and ARD, each with standard and quantile scaling; 5 folds; 1 % margin; a
    /// screen on 300 rows that passes one candidate per model.
    fn default() -> Self {
        let c = |kernel, scaling| Candidate { kernel, scaling };
        SelectionParams {
            candidates: vec![
                c(KernelKind::Isotropic, Scaling::Standard),
                c(KernelKind::Ard, Scaling::Standard),
                c(KernelKind::Isotropic, Scaling::Quantile),
                c(KernelKind::Ard, Scaling::Quantile),
            ],
            folds: 5,
            seed: 0,
            margin: 0.01,
            screen_rows: SCREEN_ROWS,
            finalists: FINALISTS,
        }
    }
}

impl SelectionParams {
    /// Checks the parameters: 1 to 16 distinct candidates, 2 to 20 folds, a margin in [0, 1),
    /// 1 to 16 finalists, a screen of 0 or at least 10 folds' worth of rows.
    pub fn check(&self) -> Result<(), LearnError> {
        let n = self.candidates.len();
        if !(1..=16).contains(&n) {
            return Err(LearnError::param("candidates", n, "1 to 16 candidates"));
        }
        for (i, c) in self.candidates.iter().enumerate() {
            if self.candidates[..i].contains(c) {
                return Err(LearnError::param(
                    "candidates",
                    format!("{c:?} twice"),
                    "distinct candidates",
                ));
            }
        }
        if !(2..=20).contains(&self.folds) {
            return Err(LearnError::param("folds", self.folds, "2 to 20"));
        }
        if !(self.margin.is_finite() && (0.0..1.0).contains(&self.margin)) {
            return Err(LearnError::param("margin", self.margin, "in [0, 1)"));
        }
        if !(1..=16).contains(&self.finalists) {
            return Err(LearnError::param("finalists", self.finalists, "1 to 16"));
        }
        if self.screen_rows != 0 && self.screen_rows < 10 * self.folds {
            return Err(LearnError::param(
                "screen_rows",
                self.screen_rows,
                "0 (no screen) or at least 10 rows per fold",
            ));
        }
        Ok(())
    }

    /// Whether a training set of `n` rows is screened first.
    pub fn screens(&self, n: usize) -> bool {
        self.screen_rows > 0 && n >= 2 * self.screen_rows && self.candidates.len() > self.finalists
    }
}

/// A candidate's cross-validated scores for one model on one set of rows.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Scored {
    /// The cross-validated score the choice is made on (lower is better): RMSE in target units
    /// for a regressor, the error rate (1 − `cv_accuracy`) for a classifier.
    pub cv_score: f64,
    /// Classifiers: the cross-validated Brier score, mean (p − y)²; null for a regressor.
    pub cv_brier: Option<f64>,
    /// Classifiers: the cross-validated fraction right; regressors: the cross-validated fraction
    /// of predicted means on the right side of zero.
    pub cv_accuracy: f64,
    /// Log marginal likelihood of the fit to these rows (approximate for a classifier).
    pub log_marginal_likelihood: f64,
}

/// One candidate's cross-validated scores for one model.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct CandidateScore {
    /// The candidate.
    pub candidate: Candidate,
    /// Scores on all training rows, written inline (`cv_score`, `cv_brier`, …); the choice among
    /// the finalists is made on these. `None` (the fields absent) for a candidate the screen did
    /// not pass.
    #[serde(flatten)]
    pub full: Option<Scored>,
    /// Scores on the screening subsample; null without a screen.
    pub screen: Option<Scored>,
}

/// The scores of every candidate for one model, and which was chosen.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ModelSelection {
    /// `classifier_x`, `classifier_y`, `regressor_x` or `regressor_y`.
    pub model: String,
    /// What `cv_score` is: `rmse` (target units) or `error_rate`.
    pub score: String,
    /// One entry per candidate, in the order of [`SelectionParams::candidates`].
    pub candidates: Vec<CandidateScore>,
    /// Index of the chosen candidate.
    pub chosen: usize,
}

/// The names of the four models, in the order of [`SelectionReport::models`].
pub const MODEL_NAMES: [&str; 4] = ["classifier_x", "classifier_y", "regressor_x", "regressor_y"];

/// What the selection did.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SelectionReport {
    /// Folds of the cross-validation.
    pub folds: usize,
    /// Seed of the folds.
    pub seed: u64,
    /// The margin a later candidate needed.
    pub margin: f64,
    /// Rows of the screening subsample; null when every candidate was fitted to all rows.
    pub screen_rows: Option<usize>,
    /// Candidates per model fitted to all rows.
    pub finalists: usize,
    /// Per model, in the order of [`MODEL_NAMES`].
    pub models: Vec<ModelSelection>,
}

/// Keeps the screening subsample's stream apart from the folds'.
const SCREEN_SALT: u64 = 0x5343_5245_454e; // "SCREEN"

/// Fits every candidate of `selection` with `base` (features, search, bounds; its kernels and
/// scalings are replaced by each candidate's) to signatures `x` and misalignments `ex_m`,
/// `ey_m` (metres), and returns, per model, the candidate with the best cross-validated score.
///
/// Without a screen ([`SelectionParams::screens`]) every candidate is fitted to all rows, the
/// isotropic ones first, and each ARD search starts from the isotropic optimum of the same model
/// and scaling (every ℓ_d = ℓ): its likelihood is at least that one's, and the search has less
/// far to go. With one, the same is done on a stratified subsample of `screen_rows` rows, each
/// model keeps its best `finalists` candidates there (the first candidate's score counted
/// `margin` lower, as in the choice), and only those are fitted to all rows, each search
/// starting from that candidate's optimum on the subsample, and cross-validated on all rows.
pub fn fit_selected(
    base: &MisalignmentParams,
    selection: &SelectionParams,
    x: &Matrix,
    ex_m: &[f64],
    ey_m: &[f64],
) -> Result<(MisalignmentModel, SelectionReport), LearnError> {
    selection.check()?;
    // With a prior, every candidate sees the signatures stacked with its predictions.
    let stacked = base.inputs(x)?;
    let x = &*stacked;
    let n_models = MODEL_NAMES.len();
    let n_candidates = selection.candidates.len();
    let strata = strata_of(ex_m, ey_m);
    let screen = selection.screens(x.n_rows());
    let all: Vec<Vec<usize>> = vec![(0..n_candidates).collect(); n_models];
    let (finalists, starts, screen_scores) = if screen {
        let rows = SplitParams {
            test_fraction: selection.screen_rows as f64 / x.n_rows() as f64,
            seed: selection.seed ^ SCREEN_SALT,
        }
        .split(&strata)?
        .test;
        let pick = |v: &[f64]| rows.iter().map(|&i| v[i]).collect::<Vec<_>>();
        let (xs, exs, eys) = (x.select_rows(&rows), pick(ex_m), pick(ey_m));
        let fits = fit_staged(base, selection, &all, &xs, &[&exs, &eys])?;
        let scores = cross_validate(base, selection, &all, &fits, &xs, &[&exs, &eys])?;
        let finalists: Vec<Vec<usize>> = (0..n_models)
            .map(|m| shortlist(&scores[m], selection.margin, selection.finalists))
            .collect();
        (finalists, Some(fits), Some(scores))
    } else {
        (all, None, None)
    };
    let targets = [ex_m, ey_m];
    let fits = match &starts {
        Some(starts) => fit_jobs(base, selection, &finalists, x, &targets, |c, m| {
            starts[c * n_models + m].as_ref()
        })?,
        None => fit_staged(base, selection, &finalists, x, &targets)?,
    };
    let scores = cross_validate(base, selection, &finalists, &fits, x, &targets)?;
    let mut models = Vec::with_capacity(n_models);
    let mut chosen_fits = Vec::with_capacity(n_models);
    for (m, name) in MODEL_NAMES.iter().enumerate() {
        let ranked: Vec<(usize, f64)> = finalists[m]
            .iter()
            .map(|&c| (c, scores[m][c].expect("finalists are scored").cv_score))
            .collect();
        let chosen = choose(&ranked, selection.margin);
        chosen_fits.push(
            fits[chosen * n_models + m]
                .clone()
                .expect("finalists are fitted"),
        );
        let candidates = (0..n_candidates)
            .map(|c| CandidateScore {
                candidate: selection.candidates[c],
                full: scores[m][c],
                screen: screen_scores.as_ref().and_then(|s| s[m][c]),
            })
            .collect();
        models.push(ModelSelection {
            model: name.to_string(),
            score: if m < 2 { "error_rate" } else { "rmse" }.to_string(),
            candidates,
            chosen,
        });
    }
    let mut chosen = chosen_fits.into_iter();
    let mut next = || chosen.next().expect("four models");
    let (cx, cy, rx, ry) = (next(), next(), next(), next());
    let model = MisalignmentModel::with_prior(
        base.features,
        base.prior.clone(),
        [cx.into_classifier(), cy.into_classifier()],
        [rx.into_regressor(), ry.into_regressor()],
    )?;
    let report = SelectionReport {
        folds: selection.folds,
        seed: selection.seed,
        margin: selection.margin,
        screen_rows: screen.then_some(selection.screen_rows),
        finalists: if screen {
            selection.finalists
        } else {
            n_candidates
        },
        models,
    };
    Ok((model, report))
}

/// The stratum of each row: the signs of (ex, ey).
fn strata_of(ex_m: &[f64], ey_m: &[f64]) -> Vec<(bool, bool)> {
    ex_m.iter()
        .zip(ey_m)
        .map(|(&a, &b)| (a > 0.0, b > 0.0))
        .collect()
}

/// Fits candidates `jobs[m]` of every model `m`: the isotropic ones first, then each ARD one
/// from the isotropic optimum of the same model and scaling, where there is one. The result is
/// indexed by `c * 4 + m`, `None` where not fitted.
fn fit_staged(
    base: &MisalignmentParams,
    selection: &SelectionParams,
    jobs: &[Vec<usize>],
    x: &Matrix,
    targets: &[&[f64]; 2],
) -> Result<Vec<Option<Fitted>>, LearnError> {
    let n_models = MODEL_NAMES.len();
    let is_iso = |c: usize| selection.candidates[c].kernel == KernelKind::Isotropic;
    let iso_jobs: Vec<Vec<usize>> = jobs
        .iter()
        .map(|j| j.iter().copied().filter(|&c| is_iso(c)).collect())
        .collect();
    let other_jobs: Vec<Vec<usize>> = jobs
        .iter()
        .map(|j| j.iter().copied().filter(|&c| !is_iso(c)).collect())
        .collect();
    let mut fits = fit_jobs(base, selection, &iso_jobs, x, targets, |_, _| None)?;
    let more = fit_jobs(base, selection, &other_jobs, x, targets, |c, m| {
        let cand = selection.candidates[c];
        selection
            .candidates
            .iter()
            .position(|o| o.kernel == KernelKind::Isotropic && o.scaling == cand.scaling)
            .and_then(|o| fits[o * n_models + m].as_ref())
    })?;
    for (f, g) in fits.iter_mut().zip(more) {
        if g.is_some() {
            *f = g;
        }
    }
    Ok(fits)
}

/// Fits candidates `jobs[m]` of every model `m` in parallel, each search starting from
/// `warm(c, m)`'s hyper-parameters where given. Indexed by `c * 4 + m`.
fn fit_jobs<'a, W>(
    base: &MisalignmentParams,
    selection: &SelectionParams,
    jobs: &[Vec<usize>],
    x: &Matrix,
    targets: &[&[f64]; 2],
    warm: W,
) -> Result<Vec<Option<Fitted>>, LearnError>
where
    W: Fn(usize, usize) -> Option<&'a Fitted> + Sync,
{
    let n_models = MODEL_NAMES.len();
    let pairs: Vec<(usize, usize)> = jobs
        .iter()
        .enumerate()
        .flat_map(|(m, cs)| cs.iter().map(move |&c| (c, m)))
        .collect();
    let done: Vec<Fitted> = pairs
        .par_iter()
        .map(|&(c, m)| fit_one(base, selection.candidates[c], m, warm(c, m), x, targets))
        .collect::<Result<_, _>>()?;
    let mut fits = vec![None; selection.candidates.len() * n_models];
    for (&(c, m), f) in pairs.iter().zip(done) {
        fits[c * n_models + m] = Some(f);
    }
    Ok(fits)
}

/// The cross-validated scores of candidates `jobs[m]` of every model `m` (fitted in `fits`),
/// with their hyper-parameters fixed, on stratified folds of the rows of `x`; indexed
/// `[m][c]`, `None` where not scored.
fn cross_validate(
    base: &MisalignmentParams,
    selection: &SelectionParams,
    jobs: &[Vec<usize>],
    fits: &[Option<Fitted>],
    x: &Matrix,
    targets: &[&[f64]; 2],
) -> Result<Vec<Vec<Option<Scored>>>, LearnError> {
    let n_models = MODEL_NAMES.len();
    let labels: [Vec<bool>; 2] = targets.map(|t| t.iter().map(|&v| v > 0.0).collect());
    let folds = KFoldParams {
        k: selection.folds,
        seed: selection.seed,
    }
    .folds(&strata_of(targets[0], targets[1]))?;
    let pairs: Vec<(usize, usize)> = jobs
        .iter()
        .enumerate()
        .flat_map(|(m, cs)| cs.iter().map(move |&c| (m, c)))
        .collect();
    let scored: Vec<Scored> = pairs
        .par_iter()
        .map(|&(m, c)| {
            let axis = m % 2;
            Ok(match fits[c * n_models + m].as_ref().expect("fitted") {
                Fitted::Classifier(model) => {
                    let (brier, acc) = cv_classifier(base, model, x, &labels[axis], &folds)?;
                    Scored {
                        cv_score: 1.0 - acc,
                        cv_brier: Some(brier),
                        cv_accuracy: acc,
                        log_marginal_likelihood: model.log_marginal_likelihood(),
                    }
                }
                Fitted::Regressor(model) => {
                    let (rmse, dir) = cv_regressor(base, model, x, targets[axis], &folds)?;
                    Scored {
                        cv_score: rmse,
                        cv_brier: None,
                        cv_accuracy: dir,
                        log_marginal_likelihood: model.log_marginal_likelihood(),
                    }
                }
            })
        })
        .collect::<Result<_, LearnError>>()?;
    let mut out = vec![vec![None; selection.candidates.len()]; n_models];
    for (&(m, c), s) in pairs.iter().zip(scored) {
        out[m][c] = Some(s);
    }
    Ok(out)
}

/// The `keep` best scored candidates, in candidate order: lowest score first, the first
/// candidate's counted `margin` lower (as [`choose`] does), ties to the earlier candidate.
fn shortlist(scores: &[Option<Scored>], margin: f64, keep: usize) -> Vec<usize> {
    let mut ranked: Vec<(usize, f64)> = scores
        .iter()
        .enumerate()
        .filter_map(|(c, s)| {
            s.map(|s| {
                let v = if c == 0 {
                    s.cv_score * (1.0 - margin)
                } else {
                    s.cv_score
                };
                (c, v)
            })
        })
        .collect();
    ranked.sort_by(|a, b| a.1.total_cmp(&b.1).then(a.0.cmp(&b.0)));
    let mut keep: Vec<usize> = ranked.iter().take(keep).map(|&(c, _)| c).collect();
    keep.sort_unstable();
    keep
}

/// One fitted model of a candidate.
#[derive(Debug, Clone)]
enum Fitted {
    Classifier(GpcModel),
    Regressor(GprModel),
}

impl Fitted {
    fn into_classifier(self) -> GpcModel {
        match self {
            Fitted::Classifier(m) => m,
            Fitted::Regressor(_) => unreachable!("models 0 and 1 are classifiers"),
        }
    }

    fn into_regressor(self) -> GprModel {
        match self {
            Fitted::Regressor(m) => m,
            Fitted::Classifier(_) => unreachable!("models 2 and 3 are regressors"),
        }
    }
}

/// Fits model `m` (0, 1: classifiers of x, y; 2, 3: regressors) of candidate `cand`, its search
/// starting from `warm`'s hyper-parameters when given: those of a fit of the same model, either
/// of the same shape (used as they are) or isotropic (spread to every ℓ_d of an ARD kernel).
fn fit_one(
    base: &MisalignmentParams,
    cand: Candidate,
    m: usize,
    warm: Option<&Fitted>,
    x: &Matrix,
    targets: &[&[f64]; 2],
) -> Result<Fitted, LearnError> {
    let d = x.n_cols();
    let axis = m % 2;
    let start = |k: &crate::kernel::Rbf| {
        if KernelKind::of(k) == cand.kernel {
            k.clone()
        } else {
            let l = k.length_scales()[0];
            crate::kernel::Rbf::per_feature(k.signal_variance, vec![l; d])
        }
    };
    if m < 2 {
        let mut p = base.classifier.clone();
        p.scaling = cand.scaling;
        p.kernel = match warm {
            Some(Fitted::Classifier(w)) => start(w.kernel()),
            _ => cand.kernel.initial(d),
        };
        let labels: Vec<bool> = targets[axis].iter().map(|&v| v > 0.0).collect();
        Ok(Fitted::Classifier(p.check()?.fit(x, &labels)?))
    } else {
        let mut p = base.regressor.clone();
        p.scaling = cand.scaling;
        p.kernel = cand.kernel.initial(d);
        if let Some(Fitted::Regressor(w)) = warm {
            p.kernel = start(w.kernel());
            p.noise_variance = w.noise_variance();
        }
        Ok(Fitted::Regressor(p.check()?.fit(x, targets[axis])?))
    }
}

/// The candidate of `scores` (candidate index, score; in candidate order) with the lowest
/// score, unless it is within `margin` of the first one's; ties go to the earlier candidate.
fn choose(scores: &[(usize, f64)], margin: f64) -> usize {
    let mut best = 0;
    for (i, s) in scores.iter().enumerate().skip(1) {
        if s.1 < scores[best].1 {
            best = i;
        }
    }
    if scores[best].1 < scores[0].1 * (1.0 - margin) {
        scores[best].0
    } else {
        scores[0].0
    }
}

fn fixed(search: &SearchParams) -> SearchParams {
    SearchParams {
        optimise: false,
        ..search.clone()
    }
}

/// Cross-validated (RMSE, direction accuracy) of a regressor with its hyper-parameters fixed.
fn cv_regressor(
    base: &MisalignmentParams,
    model: &GprModel,
    x: &Matrix,
    y: &[f64],
    folds: &[crate::split::Split],
) -> Result<(f64, f64), LearnError> {
    let p = GprParams {
        kernel: model.kernel().clone(),
        noise_variance: model.noise_variance(),
        scaling: model.scaler().kind,
        search: fixed(&base.regressor.search),
        ..base.regressor.clone()
    }
    .check()?;
    let (mut sq, mut right, mut n) = (0.0, 0usize, 0usize);
    for f in folds {
        let train_y: Vec<f64> = f.train.iter().map(|&i| y[i]).collect();
        let m = p.fit(&x.select_rows(&f.train), &train_y)?;
        let mean = m.predict_mean(&x.select_rows(&f.test))?;
        for (&i, mu) in f.test.iter().zip(&mean) {
            sq += (mu - y[i]).powi(2);
            right += usize::from((*mu > 0.0) == (y[i] > 0.0));
            n += 1;
        }
    }
    Ok(((sq / n as f64).sqrt(), right as f64 / n as f64))
}

/// Cross-validated (Brier score, accuracy) of a classifier with its hyper-parameters fixed.
fn cv_classifier(
    base: &MisalignmentParams,
    model: &GpcModel,
    x: &Matrix,
    labels: &[bool],
    folds: &[crate::split::Split],
) -> Result<(f64, f64), LearnError> {
    let p = GpcParams {
        kernel: model.kernel().clone(),
        scaling: model.scaler().kind,
        search: fixed(&base.classifier.search),
        ..base.classifier.clone()
    }
    .check()?;
    let (mut loss, mut right, mut n) = (0.0, 0usize, 0usize);
    for f in folds {
        let train: Vec<bool> = f.train.iter().map(|&i| labels[i]).collect();
        // Newton from the full fit's mode at the fold's rows: a few steps instead of a dozen.
        let start: Vec<f64> = f.train.iter().map(|&i| model.mode()[i]).collect();
        let m = p.fit_from(&x.select_rows(&f.train), &train, Some(&start))?;
        let prob = m.predict_proba(&x.select_rows(&f.test))?;
        for (&i, &q) in f.test.iter().zip(&prob) {
            loss += (q - f64::from(u8::from(labels[i]))).powi(2);
            right += usize::from((q > 0.5) == labels[i]);
            n += 1;
        }
    }
    Ok((loss / n as f64, right as f64 / n as f64))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::features::FeatureSet;
    use rand::{RngExt, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    /// 160 signatures whose ex depends on feature 0 and ey on feature 1 only; features 2..6 are
    /// wide noise. One shared length scale must either ignore features 0 and 1 or be disturbed
    /// by the noise features; per-feature length scales can switch the noise off.
    fn ard_problem() -> (Matrix, Vec<f64>, Vec<f64>) {
        let mut rng = ChaCha8Rng::seed_from_u64(7);
        let n = 160;
        let mut rows = Vec::with_capacity(n);
        let (mut ex, mut ey) = (Vec::new(), Vec::new());
        for _ in 0..n {
            let r: [f64; 6] = std::array::from_fn(|_| rng.random_range(-1.0..1.0));
            rows.push(r);
            ex.push(1e-3 * (2.0 * r[0]).sin() + 2e-5 * rng.random_range(-1.0..1.0));
            ey.push(1e-3 * r[1].powi(3) + 0.3e-3 * r[1] + 2e-5 * rng.random_range(-1.0..1.0));
        }
        (Matrix::from_rows(&rows).unwrap(), ex, ey)
    }

    fn base() -> MisalignmentParams {
        let mut p = MisalignmentParams {
            features: FeatureSet::Full,
            ..MisalignmentParams::default()
        };
        p.classifier.search.n_restarts = 0;
        p.regressor.search.n_restarts = 0;
        p
    }

    /// Isotropic against ARD, both on standardised features, 4 folds, a 1 % margin.
    fn iso_and_ard() -> SelectionParams {
        SelectionParams {
            candidates: vec![
                Candidate {
                    kernel: KernelKind::Isotropic,
                    scaling: Scaling::Standard,
                },
                Candidate {
                    kernel: KernelKind::Ard,
                    scaling: Scaling::Standard,
                },
            ],
            folds: 4,
            seed: 3,
            margin: 0.01,
            ..SelectionParams::default()
        }
    }

    #[test]
    fn auto_picks_ard_where_only_some_features_matter() {
        let (x, ex, ey) = ard_problem();
        let sel = iso_and_ard();
        let (model, report) = fit_selected(&base(), &sel, &x, &ex, &ey).unwrap();
        assert_eq!(report.models.len(), 4);
        for (m, s) in report.models.iter().enumerate() {
            // The chosen candidate is the one with the best cross-validated score (the
            // simplest one only if the richer one does not beat it by the margin).
            let best = (0..2)
                .min_by(|&a, &b| {
                    s.candidates[a]
                        .full
                        .unwrap()
                        .cv_score
                        .total_cmp(&s.candidates[b].full.unwrap().cv_score)
                })
                .unwrap();
            let score = |c: usize| s.candidates[c].full.unwrap();
            let beats = score(best).cv_score < score(0).cv_score * 0.99;
            assert_eq!(s.chosen, if beats { best } else { 0 }, "{}", s.model);
            if m >= 2 {
                // Regressors: ARD must win, and by far (the noise features cost the isotropic
                // kernel most of its resolution).
                assert_eq!(s.chosen, 1, "{}: {:?}", s.model, s.candidates);
                assert!(score(1).cv_score < 0.5 * score(0).cv_score);
                // Started from the isotropic optimum, ARD's likelihood is at least its.
                assert!(score(1).log_marginal_likelihood >= score(0).log_marginal_likelihood);
            }
        }
        for axis in 0..2 {
            assert_eq!(
                KernelKind::of(model.regressor(axis).kernel()),
                KernelKind::Ard
            );
            // The relevant feature's length scale is the shortest of the six.
            let l = model.regressor(axis).kernel().length_scales();
            let shortest = (0..6).min_by(|&a, &b| l[a].total_cmp(&l[b])).unwrap();
            assert_eq!(shortest, axis, "{l:?}");
        }
        // The same inputs give the same report, bit for bit.
        let (_, again) = fit_selected(&base(), &sel, &x, &ex, &ey).unwrap();
        assert_eq!(again, report);
    }

    #[test]
    fn a_screen_on_a_subsample_passes_the_best_candidate_to_the_full_fit() {
        let (x, ex, ey) = ard_problem();
        let sel = SelectionParams {
            screen_rows: 80,
            finalists: 1,
            ..iso_and_ard()
        };
        assert!(sel.screens(160) && !sel.screens(159));
        let (model, report) = fit_selected(&base(), &sel, &x, &ex, &ey).unwrap();
        assert_eq!((report.screen_rows, report.finalists), (Some(80), 1));
        for s in &report.models {
            // Every candidate was scored on the subsample, only the chosen one on all rows.
            for (c, cand) in s.candidates.iter().enumerate() {
                assert!(cand.screen.is_some(), "{}", s.model);
                assert_eq!(cand.full.is_some(), c == s.chosen, "{}", s.model);
            }
            let screen = |c: usize| s.candidates[c].screen.unwrap().cv_score;
            let beats = screen(1) < screen(0) * 0.99;
            assert_eq!(s.chosen, usize::from(beats), "{}", s.model);
        }
        for axis in 0..2 {
            assert_eq!(report.models[2 + axis].chosen, 1);
            assert_eq!(
                KernelKind::of(model.regressor(axis).kernel()),
                KernelKind::Ard
            );
            assert_eq!(model.regressor(axis).n_train(), 160);
        }
        let again = rayon::ThreadPoolBuilder::new()
            .num_threads(1)
            .build()
            .unwrap()
            .install(|| fit_selected(&base(), &sel, &x, &ex, &ey).unwrap());
        assert_eq!(again.1, report);
        assert_eq!(again.0, model);
    }

    #[test]
    fn the_margin_keeps_the_simplest_candidate_on_a_near_tie() {
        let s = |v: &[f64]| v.iter().copied().enumerate().collect::<Vec<_>>();
        assert_eq!(choose(&s(&[1.0, 0.995, 1.2]), 0.01), 0);
        assert_eq!(choose(&s(&[1.0, 0.98, 0.97]), 0.01), 2);
        assert_eq!(choose(&s(&[0.0, 0.0]), 0.01), 0);
        // Among finalists the earliest is the reference.
        assert_eq!(choose(&[(1, 1.0), (3, 0.995)], 0.01), 1);
        assert_eq!(choose(&[(1, 1.0), (3, 0.98)], 0.01), 3);
        // The screen ranks the same way, and returns candidates in order.
        let sc = |v: f64| {
            Some(Scored {
                cv_score: v,
                cv_brier: None,
                cv_accuracy: 1.0,
                log_marginal_likelihood: 0.0,
            })
        };
        assert_eq!(
            shortlist(&[sc(1.0), sc(0.995), sc(1.2), sc(0.5)], 0.01, 2),
            [0, 3]
        );
        assert_eq!(
            shortlist(&[sc(1.0), sc(0.98), sc(1.2), sc(0.5)], 0.01, 2),
            [1, 3]
        );
        assert_eq!(
            shortlist(&[sc(1.0), None, sc(1.2), sc(0.5)], 0.01, 3),
            [0, 2, 3]
        );
    }

    #[test]
    fn bad_selections_are_refused() {
        let c = Candidate {
            kernel: KernelKind::Ard,
            scaling: Scaling::Quantile,
        };
        let bad = [
            SelectionParams {
                candidates: vec![],
                ..SelectionParams::default()
            },
            SelectionParams {
                candidates: vec![c, c],
                ..SelectionParams::default()
            },
            SelectionParams {
                folds: 1,
                ..SelectionParams::default()
            },
            SelectionParams {
                margin: f64::NAN,
                ..SelectionParams::default()
            },
        ];
        for p in bad {
            assert!(p.check().is_err(), "{p:?}");
        }
        assert!(SelectionParams::default().check().is_ok());
    }
}
