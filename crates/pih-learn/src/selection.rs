//! Choosing each misalignment model's kernel shape and input scaling by k-fold cross-validation
//! on the training rows.
//!
//! Every candidate (a [`KernelKind`] and a [`Scaling`]) is fitted to all training rows, its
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
use crate::split::KFoldParams;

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
    /// Seed of the folds.
    pub seed: u64,
    /// Relative improvement of the cross-validated score over the first candidate's that a
    /// later candidate needs to be chosen (e.g. 0.01: 1 % lower RMSE or error rate).
    pub margin: f64,
}

impl Default for SelectionParams {
    /// Isotropic and ARD, each with standard and quantile scaling; 5 folds; 1 % margin.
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
        }
    }
}

impl SelectionParams {
    /// Checks the parameters: 1 to 16 distinct candidates, 2 to 20 folds, a margin in [0, 1).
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
        Ok(())
    }
}

/// One candidate's cross-validated score for one model.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct CandidateScore {
    /// The candidate.
    pub candidate: Candidate,
    /// The cross-validated score the choice is made on (lower is better): RMSE in target units
    /// for a regressor, the error rate (1 − `cv_accuracy`) for a classifier.
    pub cv_score: f64,
    /// Classifiers: the cross-validated Brier score, mean (p − y)²; null for a regressor.
    pub cv_brier: Option<f64>,
    /// Classifiers: the cross-validated fraction right; regressors: the cross-validated fraction
    /// of predicted means on the right side of zero.
    pub cv_accuracy: f64,
    /// Log marginal likelihood of the fit to all training rows (approximate for a classifier).
    pub log_marginal_likelihood: f64,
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
    /// Per model, in the order of [`MODEL_NAMES`].
    pub models: Vec<ModelSelection>,
}

/// Fits every candidate of `selection` with `base` (features, search, bounds; its kernels and
/// scalings are replaced by each candidate's) to signatures `x` and misalignments `ex_m`,
/// `ey_m` (metres), and returns, per model, the candidate with the best cross-validated score.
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
    let targets = [ex_m, ey_m];
    let n_models = MODEL_NAMES.len();
    // Isotropic candidates first; an ARD candidate's search then starts from the isotropic
    // optimum of the same model and scaling (every ℓ_d = ℓ), where there is one: its likelihood
    // is at least that one's, and the search has less far to go.
    let order = |iso: bool| {
        (0..selection.candidates.len())
            .filter(move |&c| (selection.candidates[c].kernel == KernelKind::Isotropic) == iso)
    };
    let mut fits: Vec<Option<Fitted>> = vec![None; selection.candidates.len() * n_models];
    for iso in [true, false] {
        let jobs: Vec<(usize, usize)> = order(iso)
            .flat_map(|c| (0..n_models).map(move |m| (c, m)))
            .collect();
        let done: Vec<Fitted> = jobs
            .par_iter()
            .map(|&(c, m)| {
                let cand = selection.candidates[c];
                let warm = selection
                    .candidates
                    .iter()
                    .position(|o| o.kernel == KernelKind::Isotropic && o.scaling == cand.scaling)
                    .filter(|_| cand.kernel == KernelKind::Ard)
                    .and_then(|o| fits[o * n_models + m].as_ref());
                fit_one(base, cand, m, warm, x, &targets)
            })
            .collect::<Result<_, _>>()?;
        for (&(c, m), f) in jobs.iter().zip(done) {
            fits[c * n_models + m] = Some(f);
        }
    }
    let fits: Vec<Fitted> = fits
        .into_iter()
        .map(|f| f.expect("every job ran"))
        .collect();
    let labels: [Vec<bool>; 2] = targets.map(|t| t.iter().map(|&v| v > 0.0).collect());
    let strata: Vec<(bool, bool)> = labels[0]
        .iter()
        .zip(&labels[1])
        .map(|(&a, &b)| (a, b))
        .collect();
    let folds = KFoldParams {
        k: selection.folds,
        seed: selection.seed,
    }
    .folds(&strata)?;
    // Every (model, candidate) pair's cross-validation, in parallel.
    let n_candidates = selection.candidates.len();
    let jobs: Vec<(usize, usize)> = (0..n_models)
        .flat_map(|m| (0..n_candidates).map(move |c| (m, c)))
        .collect();
    let scores: Vec<CandidateScore> = jobs
        .par_iter()
        .map(|&(m, c)| {
            let axis = m % 2;
            let (cv_score, cv_brier, cv_accuracy, lml) = match &fits[c * n_models + m] {
                Fitted::Classifier(model) => {
                    let (brier, acc) = cv_classifier(base, model, x, &labels[axis], &folds)?;
                    (1.0 - acc, Some(brier), acc, model.log_marginal_likelihood())
                }
                Fitted::Regressor(model) => {
                    let (rmse, dir) = cv_regressor(base, model, x, targets[axis], &folds)?;
                    (rmse, None, dir, model.log_marginal_likelihood())
                }
            };
            Ok(CandidateScore {
                candidate: selection.candidates[c],
                cv_score,
                cv_brier,
                cv_accuracy,
                log_marginal_likelihood: lml,
            })
        })
        .collect::<Result<_, LearnError>>()?;
    let mut models = Vec::with_capacity(4);
    for (m, name) in MODEL_NAMES.iter().enumerate() {
        let candidates = scores[m * n_candidates..(m + 1) * n_candidates].to_vec();
        let chosen = choose(&candidates, selection.margin);
        models.push(ModelSelection {
            model: name.to_string(),
            score: if m < 2 { "error_rate" } else { "rmse" }.to_string(),
            candidates,
            chosen,
        });
    }
    let mut chosen = models
        .iter()
        .enumerate()
        .map(|(m, s)| fits[s.chosen * n_models + m].clone());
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
        models,
    };
    Ok((model, report))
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
/// starting from `warm`'s hyper-parameters (an isotropic fit of the same model) when given.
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
    let spread = |k: &crate::kernel::Rbf| {
        let l = k.length_scales()[0];
        crate::kernel::Rbf::per_feature(k.signal_variance, vec![l; d])
    };
    if m < 2 {
        let mut p = base.classifier.clone();
        p.scaling = cand.scaling;
        p.kernel = match warm {
            Some(Fitted::Classifier(w)) => spread(w.kernel()),
            _ => cand.kernel.initial(d),
        };
        let labels: Vec<bool> = targets[axis].iter().map(|&v| v > 0.0).collect();
        Ok(Fitted::Classifier(p.check()?.fit(x, &labels)?))
    } else {
        let mut p = base.regressor.clone();
        p.scaling = cand.scaling;
        p.kernel = cand.kernel.initial(d);
        if let Some(Fitted::Regressor(w)) = warm {
            p.kernel = spread(w.kernel());
            p.noise_variance = w.noise_variance();
        }
        Ok(Fitted::Regressor(p.check()?.fit(x, targets[axis])?))
    }
}

/// The lowest score, unless it is within `margin` of the first candidate's; ties go to the
/// earlier candidate.
fn choose(scores: &[CandidateScore], margin: f64) -> usize {
    let mut best = 0;
    for (i, s) in scores.iter().enumerate().skip(1) {
        if s.cv_score < scores[best].cv_score {
            best = i;
        }
    }
    if scores[best].cv_score < scores[0].cv_score * (1.0 - margin) {
        best
    } else {
        0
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
        let m = p.fit(&x.select_rows(&f.train), &train)?;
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

    #[test]
    fn auto_picks_ard_where_only_some_features_matter() {
        let (x, ex, ey) = ard_problem();
        let sel = SelectionParams {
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
        };
        let (model, report) = fit_selected(&base(), &sel, &x, &ex, &ey).unwrap();
        assert_eq!(report.models.len(), 4);
        for (m, s) in report.models.iter().enumerate() {
            // The chosen candidate is the one with the best cross-validated score (the
            // simplest one only if the richer one does not beat it by the margin).
            let best = (0..2)
                .min_by(|&a, &b| {
                    s.candidates[a]
                        .cv_score
                        .total_cmp(&s.candidates[b].cv_score)
                })
                .unwrap();
            let beats = s.candidates[best].cv_score < s.candidates[0].cv_score * 0.99;
            assert_eq!(s.chosen, if beats { best } else { 0 }, "{}", s.model);
            if m >= 2 {
                // Regressors: ARD must win, and by far (the noise features cost the isotropic
                // kernel most of its resolution).
                assert_eq!(s.chosen, 1, "{}: {:?}", s.model, s.candidates);
                assert!(s.candidates[1].cv_score < 0.5 * s.candidates[0].cv_score);
                // Started from the isotropic optimum, ARD's likelihood is at least its.
                assert!(
                    s.candidates[1].log_marginal_likelihood
                        >= s.candidates[0].log_marginal_likelihood
                );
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
    fn the_margin_keeps_the_simplest_candidate_on_a_near_tie() {
        let s = |v: f64| CandidateScore {
            candidate: Candidate {
                kernel: KernelKind::Isotropic,
                scaling: Scaling::Standard,
            },
            cv_score: v,
            cv_brier: None,
            cv_accuracy: 1.0,
            log_marginal_likelihood: 0.0,
        };
        assert_eq!(choose(&[s(1.0), s(0.995), s(1.2)], 0.01), 0);
        assert_eq!(choose(&[s(1.0), s(0.98), s(0.97)], 0.01), 2);
        assert_eq!(choose(&[s(0.0), s(0.0)], 0.01), 0);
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
