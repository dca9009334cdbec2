//! Exact Gaussian process regression with an RBF + white-noise kernel (Rasmussen & Williams,
//! algorithm 2.1), hyper-parameters by maximising the log marginal likelihood with its analytic
//! gradient (R&W eq. 5.9) by restarted L-BFGS.
//!
//! Mean function: with `normalize_y` (the default) the targets are standardised with the training
//! mean and population std and the GP has zero mean on the standardised targets — a constant
//! mean equal to the training mean in target units, exactly as scikit-learn's
//! `normalize_y=True`; without it the GP has zero mean on the raw targets. The noise variance
//! and the log marginal likelihood are in the units the GP sees (standardised ones with
//! `normalize_y`); predictions are always in target units.
//!
//! A fixed `jitter` (scikit-learn's `alpha`, 1e-10) is added to the diagonal of the training
//! covariance for numerical safety; it is not a hyper-parameter and is not part of the predictive
//! variance.

use serde::{Deserialize, Serialize};

use crate::error::{LearnError, check_finite_vec, check_len};
use crate::kernel::{Interval, Rbf, RbfBounds, gram_scaled};
use crate::lbfgs;
use crate::linalg::{self, Scratch};
use crate::matrix::Matrix;
use crate::scaling::{Scaler, Scaling};
use crate::search::{self, SearchParams, SearchReport, ValidSearchParams};

/// Parameters of a [`GprModel`] fit.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct GprParams {
    /// The kernel the search starts from, or the one used when `search.optimise` is false.
    /// ARD (per-feature) length scales need one entry per feature.
    pub kernel: Rbf,
    /// σ_n², the white-noise variance to start from (> 0), in squared (standardised) target units.
    pub noise_variance: f64,
    /// Search bounds of the kernel's hyper-parameters.
    pub kernel_bounds: RbfBounds,
    /// Search bounds of σ_n².
    pub noise_bounds: Interval,
    /// Standardise the targets (constant mean = training mean); see the module docs.
    pub normalize_y: bool,
    /// Added to the diagonal of the training covariance (>= 0), like scikit-learn's `alpha`.
    pub jitter: f64,
    /// Scaling of the inputs, fitted on the training inputs.
    pub scaling: Scaling,
    /// Hyper-parameter search.
    pub search: SearchParams,
}

impl Default for GprParams {
    fn default() -> Self {
        GprParams {
            kernel: Rbf::default(),
            noise_variance: 0.1,
            kernel_bounds: RbfBounds::default(),
            noise_bounds: Interval::new(1e-5, 1e1),
            normalize_y: true,
            jitter: 1e-10,
            scaling: Scaling::Standard,
            search: SearchParams::default(),
        }
    }
}

/// Checked [`GprParams`], ready to fit.
#[derive(Debug, Clone, PartialEq)]
pub struct ValidGprParams {
    params: GprParams,
    search: ValidSearchParams,
}

impl GprParams {
    /// Validates the parameters (feature counts are checked against the data in `fit`).
    pub fn check(&self) -> Result<ValidGprParams, LearnError> {
        self.kernel.check(None)?;
        self.kernel_bounds.check()?;
        self.noise_bounds.check("noise_bounds")?;
        if !(self.noise_variance.is_finite() && self.noise_variance > 0.0) {
            return Err(LearnError::param(
                "noise_variance",
                self.noise_variance,
                "finite and > 0",
            ));
        }
        if !(self.jitter.is_finite() && self.jitter >= 0.0) {
            return Err(LearnError::param("jitter", self.jitter, "finite and >= 0"));
        }
        Ok(ValidGprParams {
            params: self.clone(),
            search: self.search.check()?,
        })
    }
}

impl ValidGprParams {
    /// The checked parameters.
    pub fn params(&self) -> &GprParams {
        &self.params
    }

    /// Fits the regressor to inputs `x` (one sample a row) and targets `y` (target units).
    pub fn fit(&self, x: &Matrix, y: &[f64]) -> Result<GprModel, LearnError> {
        let p = &self.params;
        if x.n_rows() < 2 {
            return Err(LearnError::TooFewSamples {
                what: "GPR training set",
                got: x.n_rows(),
                need: 2,
            });
        }
        check_len("GPR targets", x.n_rows(), y.len())?;
        x.check_finite("GPR training inputs")?;
        check_finite_vec("GPR targets", y)?;
        p.kernel.check(Some(x.n_cols()))?;
        let scaler = p.scaling.fit(x)?;
        let xs = scaler.transform(x)?;
        let (y_mean, y_std) = if p.normalize_y {
            let n = y.len() as f64;
            let m = y.iter().sum::<f64>() / n;
            let s = (y.iter().map(|v| (v - m) * (v - m)).sum::<f64>() / n).sqrt();
            (m, if s < 10.0 * f64::EPSILON { 1.0 } else { s })
        } else {
            (0.0, 1.0)
        };
        let yn: Vec<f64> = y.iter().map(|v| (v - y_mean) / y_std).collect();

        let mut initial = p.kernel.log_hyper();
        initial.push(p.noise_variance.ln());
        let mut bounds = p.kernel_bounds.log_bounds(p.kernel.length_scales().len());
        bounds.push(p.noise_bounds.ln());
        let (theta, report) = if self.search.optimise {
            let (t, r) = search::multi_start(&self.search, &initial, &bounds, || {
                Negated(Objective::new(&p.kernel, &xs, &yn, p.jitter))
            })?;
            (t, Some(r))
        } else {
            (initial, None)
        };
        let mut obj = Objective::new(&p.kernel, &xs, &yn, p.jitter);
        let lml = obj
            .eval(&theta, None)
            .ok_or(LearnError::NotPositiveDefinite {
                what: "GPR training covariance",
                pivot: obj.failed_pivot,
                n: xs.n_rows(),
            })?;
        let np = p.kernel.n_hyper();
        let (alpha, chol) = (std::mem::take(&mut obj.alpha), std::mem::take(&mut obj.l));
        drop(obj);
        Ok(GprModel {
            kernel: p.kernel.with_log_hyper(&theta[..np]),
            noise_variance: theta[np].exp(),
            jitter: p.jitter,
            scaler,
            x_train: xs,
            alpha,
            y_mean,
            y_std,
            log_marginal_likelihood: lml,
            search: report,
            chol,
        })
    }
}

/// The evaluation the hyper-parameter search repeats, for benchmarks and comparisons (e.g.
/// against scikit-learn's `log_marginal_likelihood(theta, eval_gradient=True)`): a function of
/// θ = [ln σ_f², ln ℓ…, ln σ_n²] (ℓ of `kernel`'s shape) that returns the log marginal likelihood
/// of `y` at inputs `x` and writes its gradient, reusing its buffers between calls; `None` where
/// the covariance is not positive definite. `x` and `y` as the GP sees them: scaled inputs,
/// standardised targets for `normalize_y`.
pub fn lml_evaluator<'a>(
    kernel: &'a Rbf,
    x: &'a Matrix,
    y: &'a [f64],
    jitter: f64,
) -> impl FnMut(&[f64], &mut [f64]) -> Option<f64> + 'a {
    let mut obj = Objective::new(kernel, x, y, jitter);
    move |theta, grad| obj.eval(theta, Some(grad))
}

/// The log marginal likelihood and its gradient as a function of θ = [ln σ_f², ln ℓ…, ln σ_n²],
/// with buffers reused between evaluations.
struct Objective<'a> {
    template: &'a Rbf,
    x: &'a Matrix,
    y: &'a [f64],
    jitter: f64,
    /// Kernel matrix (lower triangle).
    k: Vec<f64>,
    /// Cholesky factor of K + (σ_n² + jitter) I (lower triangle).
    l: Vec<f64>,
    /// (K + σ_n² I)⁻¹, then the gradient weights α αᵀ - (K + σ_n² I)⁻¹ (lower triangle).
    w: Vec<f64>,
    alpha: Vec<f64>,
    traces: Vec<f64>,
    scratch: Scratch,
    failed_pivot: usize,
    /// The kernel, the inputs as it sees them and the noise variance of the last evaluation,
    /// which the gradient needs.
    kernel: Option<Rbf>,
    z: Vec<f64>,
    noise: f64,
}

/// The search's objective: −log marginal likelihood, NaN where the covariance is not positive
/// definite.
struct Negated<'a>(Objective<'a>);

impl lbfgs::Objective for Negated<'_> {
    fn value(&mut self, theta: &[f64]) -> f64 {
        self.0.lml(theta).map_or(f64::NAN, |lml| -lml)
    }

    fn gradient(&mut self, g: &mut [f64]) {
        self.0.lml_gradient(g);
        g.iter_mut().for_each(|v| *v = -*v);
    }
}

impl<'a> Objective<'a> {
    fn new(template: &'a Rbf, x: &'a Matrix, y: &'a [f64], jitter: f64) -> Self {
        let n = x.n_rows();
        Objective {
            template,
            x,
            y,
            jitter,
            k: vec![0.0; n * n],
            l: vec![0.0; n * n],
            w: Vec::new(),
            alpha: vec![0.0; n],
            traces: vec![0.0; template.n_hyper()],
            scratch: Scratch::new(n),
            failed_pivot: 0,
            kernel: None,
            z: Vec::new(),
            noise: 0.0,
        }
    }

    /// log p(y | X, θ) (R&W eq. 2.30), and its gradient (eq. 5.9) into `grad` if given;
    /// `None` if the covariance is not numerically positive definite.
    fn eval(&mut self, theta: &[f64], grad: Option<&mut [f64]>) -> Option<f64> {
        let lml = self.lml(theta)?;
        if let Some(grad) = grad {
            self.lml_gradient(grad);
        }
        Some(lml)
    }

    /// log p(y | X, θ) (R&W eq. 2.30); `None` if the covariance is not numerically positive
    /// definite. Keeps what [`Self::lml_gradient`] needs.
    fn lml(&mut self, theta: &[f64]) -> Option<f64> {
        let n = self.x.n_rows();
        let d = self.x.n_cols();
        let np = self.template.n_hyper();
        let kernel = self.template.with_log_hyper(&theta[..np]);
        let noise = theta[np].exp();
        self.z = kernel.scale(self.x);
        gram_scaled(kernel.signal_variance, &self.z, d, &mut self.k);
        self.kernel = None;
        self.l.copy_from_slice(&self.k);
        for i in 0..n {
            self.l[i * n + i] += noise + self.jitter;
        }
        if let Err(pivot) = linalg::cholesky_in_place(&mut self.l, n, &mut self.scratch) {
            self.failed_pivot = pivot;
            return None;
        }
        self.alpha.copy_from_slice(self.y);
        linalg::cholesky_solve_in_place(&self.l, n, &mut self.alpha);
        let lml = -0.5 * linalg::dot(self.y, &self.alpha)
            - linalg::half_log_det(&self.l, n)
            - 0.5 * n as f64 * (2.0 * std::f64::consts::PI).ln();
        self.kernel = Some(kernel);
        self.noise = noise;
        Some(lml)
    }

    /// The gradient of log p(y | X, θ) (R&W eq. 5.9) at the θ of the last [`Self::lml`] call,
    /// which must have succeeded, into `grad`.
    fn lml_gradient(&mut self, grad: &mut [f64]) {
        let kernel = self
            .kernel
            .as_ref()
            .expect("the gradient follows a successful evaluation");
        let n = self.x.n_rows();
        let d = self.x.n_cols();
        let np = kernel.n_hyper();
        // ∂/∂θ_p = ½ tr((α αᵀ - K_y⁻¹) ∂K_y/∂θ_p); only the lower triangle of W is formed.
        self.w.resize(n * n, 0.0);
        linalg::inverse_lower_from_cholesky(&self.l, n, &mut self.w, &mut self.scratch);
        for j in 0..n {
            let aj = self.alpha[j];
            for i in j..n {
                self.w[j * n + i] = self.alpha[i] * aj - self.w[j * n + i];
            }
        }
        kernel.gradient_pass(
            &self.z,
            d,
            &self.k,
            &self.w,
            None,
            &mut self.traces,
            &mut [],
        );
        for (g, t) in grad[..np].iter_mut().zip(&self.traces) {
            *g = 0.5 * t;
        }
        // ∂K_y/∂ln σ_n² = σ_n² I.
        grad[np] = 0.5 * self.noise * (0..n).map(|i| self.w[i * n + i]).sum::<f64>();
    }
}

/// Predictions of a [`GprModel`], in target units.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct GprPrediction {
    /// Predictive mean.
    pub mean: Vec<f64>,
    /// Variance of the latent function f(x*) (without the observation noise).
    pub latent_variance: Vec<f64>,
    /// Variance of a new observation y* = f(x*) + noise: `latent_variance` plus σ_n² (scaled to
    /// target units). This is what scikit-learn's `predict(return_std=True)` returns (squared)
    /// when the kernel has a `WhiteKernel` term.
    pub variance: Vec<f64>,
}

/// A fitted Gaussian process regressor: everything prediction needs (scaler, scaled training
/// inputs, α = K_y⁻¹ y, target standardisation, hyper-parameters). Serialisable; the Cholesky
/// factor is recomputed on load rather than stored.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(try_from = "GprModelRepr", into = "GprModelRepr")]
pub struct GprModel {
    kernel: Rbf,
    noise_variance: f64,
    jitter: f64,
    scaler: Scaler,
    x_train: Matrix,
    alpha: Vec<f64>,
    y_mean: f64,
    y_std: f64,
    log_marginal_likelihood: f64,
    search: Option<SearchReport>,
    chol: Vec<f64>,
}

/// Serialised form of [`GprModel`], without the Cholesky factor.
#[derive(Serialize, Deserialize)]
struct GprModelRepr {
    kernel: Rbf,
    noise_variance: f64,
    jitter: f64,
    scaler: Scaler,
    x_train_scaled: Matrix,
    alpha: Vec<f64>,
    y_mean: f64,
    y_std: f64,
    log_marginal_likelihood: f64,
    search: Option<SearchReport>,
}

impl From<GprModel> for GprModelRepr {
    fn from(m: GprModel) -> Self {
        GprModelRepr {
            kernel: m.kernel,
            noise_variance: m.noise_variance,
            jitter: m.jitter,
            scaler: m.scaler,
            x_train_scaled: m.x_train,
            alpha: m.alpha,
            y_mean: m.y_mean,
            y_std: m.y_std,
            log_marginal_likelihood: m.log_marginal_likelihood,
            search: m.search,
        }
    }
}

impl TryFrom<GprModelRepr> for GprModel {
    type Error = LearnError;
    fn try_from(r: GprModelRepr) -> Result<Self, LearnError> {
        let n = r.x_train_scaled.n_rows();
        let d = r.x_train_scaled.n_cols();
        r.kernel.check(Some(d))?;
        if r.scaler.n_features() != d {
            return Err(LearnError::FeatureCount {
                what: "GPR model scaler",
                expected: d,
                got: r.scaler.n_features(),
            });
        }
        check_len("GPR model alpha", n, r.alpha.len())?;
        check_loaded_inputs("GPR model", &r.scaler, &r.x_train_scaled)?;
        crate::error::check_finite_vec("GPR model alpha", &r.alpha)?;
        let positive = |field: &'static str, v: f64| {
            if v.is_finite() && v > 0.0 {
                Ok(())
            } else {
                Err(LearnError::param(field, v, "finite and > 0"))
            }
        };
        positive("noise_variance", r.noise_variance)?;
        if !(r.jitter.is_finite() && r.jitter >= 0.0) {
            return Err(LearnError::param("jitter", r.jitter, "finite and >= 0"));
        }
        if !r.y_mean.is_finite() {
            return Err(LearnError::param("y_mean", r.y_mean, "finite"));
        }
        positive("y_std", r.y_std)?;
        let mut l = vec![0.0; n * n];
        gram_scaled(
            r.kernel.signal_variance,
            &r.kernel.scale(&r.x_train_scaled),
            d,
            &mut l,
        );
        for i in 0..n {
            l[i * n + i] += r.noise_variance + r.jitter;
        }
        linalg::cholesky_in_place(&mut l, n, &mut Scratch::new(n)).map_err(|pivot| {
            LearnError::NotPositiveDefinite {
                what: "GPR model training covariance",
                pivot,
                n,
            }
        })?;
        let model = GprModel {
            kernel: r.kernel,
            noise_variance: r.noise_variance,
            jitter: r.jitter,
            scaler: r.scaler,
            x_train: r.x_train_scaled,
            alpha: r.alpha,
            y_mean: r.y_mean,
            y_std: r.y_std,
            log_marginal_likelihood: r.log_marginal_likelihood,
            search: r.search,
            chol: l,
        };
        let probe = model.probe_inputs()?;
        let p = model.predict(&probe)?;
        let finite = p.mean.iter().chain(&p.variance).all(|v| v.is_finite());
        if !finite {
            return Err(LearnError::param(
                "GPR model",
                "non-finite predictions at its own training inputs",
                "a model whose numbers give finite predictions",
            ));
        }
        Ok(model)
    }
}

/// Up to eight rows of the scaled training inputs `x`, back in input units.
pub(crate) fn probe_rows(scaler: &Scaler, x: &Matrix) -> Result<Matrix, LearnError> {
    let n = x.n_rows().min(8);
    let d = x.n_cols();
    let data: Vec<f64> = (0..n).flat_map(|i| scaler.unscale(x.row(i))).collect();
    Matrix::new(n, d, data)
}

/// Largest scaled training input a model file may hold: beyond a million spreads from the centre
/// a value is not data, and its kernel terms underflow to nothing.
pub(crate) const MAX_SCALED_INPUT: f64 = 1e6;

/// Checks the scaler and the scaled training inputs of a model read from a file: at least one
/// row, every value finite and within ±[`MAX_SCALED_INPUT`].
pub(crate) fn check_loaded_inputs(
    what: &'static str,
    scaler: &Scaler,
    x: &Matrix,
) -> Result<(), LearnError> {
    if x.n_rows() == 0 {
        return Err(LearnError::TooFewSamples {
            what,
            got: 0,
            need: 1,
        });
    }
    scaler.check_fitted(what)?;
    x.check_finite(what)?;
    match x.rows().flatten().find(|v| v.abs() > MAX_SCALED_INPUT) {
        Some(&v) => Err(LearnError::param(
            "x_train_scaled",
            v,
            "within ±1e6 (scaled units) for every training input",
        )),
        None => Ok(()),
    }
}

/// Test points are processed in blocks of this many, to bound the n x block buffer.
const BLOCK: usize = 256;

impl GprModel {
    /// The fitted kernel (acting on scaled inputs).
    pub fn kernel(&self) -> &Rbf {
        &self.kernel
    }

    /// The fitted σ_n², in squared standardised target units with `normalize_y`.
    pub fn noise_variance(&self) -> f64 {
        self.noise_variance
    }

    /// The input scaler fitted on the training inputs.
    pub fn scaler(&self) -> &Scaler {
        &self.scaler
    }

    /// Log marginal likelihood of the training targets (as the GP sees them) at the fitted
    /// hyper-parameters.
    pub fn log_marginal_likelihood(&self) -> f64 {
        self.log_marginal_likelihood
    }

    /// The hyper-parameter search, if one was run.
    pub fn search(&self) -> Option<&SearchReport> {
        self.search.as_ref()
    }

    /// Number of input features.
    pub fn n_features(&self) -> usize {
        self.x_train.n_cols()
    }

    /// Up to eight of the training inputs, in input units: where a loaded model is probed.
    pub(crate) fn probe_inputs(&self) -> Result<Matrix, LearnError> {
        probe_rows(&self.scaler, &self.x_train)
    }

    /// Number of training samples.
    pub fn n_train(&self) -> usize {
        self.x_train.n_rows()
    }

    /// Mean and (target-unit) variance at the rows of `x` (raw, unscaled features).
    pub fn predict(&self, x: &Matrix) -> Result<GprPrediction, LearnError> {
        let xs = self
            .scaler
            .transform(x)
            .map_err(|e| rename(e, "GPR prediction inputs"))?;
        let n = self.n_train();
        let m = xs.n_rows();
        let mut out = GprPrediction {
            mean: Vec::with_capacity(m),
            latent_variance: Vec::with_capacity(m),
            variance: Vec::with_capacity(m),
        };
        let s2 = self.y_std * self.y_std;
        let mut ks = vec![0.0; n * BLOCK.min(m)];
        for start in (0..m).step_by(BLOCK) {
            let b = BLOCK.min(m - start);
            let block = xs.select_rows(&(start..start + b).collect::<Vec<_>>());
            // Column j of ks: k(X_train, x*_j), so the triangular solve takes all b at once.
            let kt = self.kernel.cross(&block, &self.x_train);
            let ks = &mut ks[..n * b];
            ks.copy_from_slice(kt.as_slice());
            for j in 0..b {
                out.mean.push(
                    linalg::dot(&ks[j * n..(j + 1) * n], &self.alpha) * self.y_std + self.y_mean,
                );
            }
            linalg::solve_lower_in_place(&self.chol, n, ks);
            for j in 0..b {
                let v = &ks[j * n..(j + 1) * n];
                // Clamp: rounding can make the difference slightly negative at training points.
                let latent = (self.kernel.signal_variance - linalg::dot(v, v)).max(0.0);
                out.latent_variance.push(latent * s2);
                out.variance.push((latent + self.noise_variance) * s2);
            }
        }
        Ok(out)
    }

    /// Predictive mean only (no triangular solve).
    pub fn predict_mean(&self, x: &Matrix) -> Result<Vec<f64>, LearnError> {
        let xs = self
            .scaler
            .transform(x)
            .map_err(|e| rename(e, "GPR prediction inputs"))?;
        let kt = self.kernel.cross(&xs, &self.x_train);
        Ok(kt
            .rows()
            .map(|r| linalg::dot(r, &self.alpha) * self.y_std + self.y_mean)
            .collect())
    }
}

/// Names prediction inputs in scaler errors.
pub(crate) fn rename(e: LearnError, what: &'static str) -> LearnError {
    match e {
        LearnError::FeatureCount { expected, got, .. } => LearnError::FeatureCount {
            what,
            expected,
            got,
        },
        LearnError::NonFinite {
            row, column, value, ..
        } => LearnError::NonFinite {
            what,
            row,
            column,
            value,
        },
        e => e,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Dense Gaussian elimination with partial pivoting, independent of faer.
    fn solve_dense(a: &[Vec<f64>], b: &[f64]) -> Vec<f64> {
        let n = b.len();
        let mut m: Vec<Vec<f64>> = a
            .iter()
            .zip(b)
            .map(|(r, &v)| [r.clone(), vec![v]].concat())
            .collect();
        for c in 0..n {
            let p = (c..n)
                .max_by(|&i, &j| m[i][c].abs().total_cmp(&m[j][c].abs()))
                .unwrap();
            m.swap(c, p);
            for r in 0..n {
                if r != c {
                    let f = m[r][c] / m[c][c];
                    let pivot_row = m[c].clone();
                    for (v, p) in m[r][c..].iter_mut().zip(&pivot_row[c..]) {
                        *v -= f * p;
                    }
                }
            }
        }
        (0..n).map(|i| m[i][n] / m[i][i]).collect()
    }

    fn fixed(kernel: Rbf, noise: f64, normalize_y: bool) -> ValidGprParams {
        GprParams {
            kernel,
            noise_variance: noise,
            normalize_y,
            jitter: 0.0,
            scaling: Scaling::None,
            search: SearchParams {
                optimise: false,
                ..Default::default()
            },
            ..Default::default()
        }
        .check()
        .unwrap()
    }

    /// A smooth 2-D test function with noise-free samples on a scattered design.
    fn toy(n: usize) -> (Matrix, Vec<f64>) {
        let rows: Vec<[f64; 2]> = (0..n)
            .map(|i| {
                let t = i as f64;
                [
                    (t * 0.618).fract() * 4.0 - 2.0,
                    (t * 0.414 + 0.3).fract() * 4.0 - 2.0,
                ]
            })
            .collect();
        let y = rows
            .iter()
            .map(|r| (1.3 * r[0]).sin() + 0.5 * r[1] * r[1] - 0.3 * r[0] * r[1])
            .collect();
        (Matrix::from_rows(&rows).unwrap(), y)
    }

    #[test]
    fn three_points_match_a_direct_dense_solve() {
        let x = Matrix::from_rows(&[[0.0], [1.0], [2.5]]).unwrap();
        let y = [1.0, -0.5, 2.0];
        let (sf2, l, sn2) = (1.7, 0.9, 0.05);
        let k = |a: f64, b: f64| sf2 * (-0.5 * ((a - b) / l).powi(2)).exp();
        let xs = [0.0, 1.0, 2.5];
        let ky: Vec<Vec<f64>> = (0..3)
            .map(|i| {
                (0..3)
                    .map(|j| k(xs[i], xs[j]) + if i == j { sn2 } else { 0.0 })
                    .collect()
            })
            .collect();
        let alpha = solve_dense(&ky, &y);
        let xq = 1.7;
        let kq: Vec<f64> = xs.iter().map(|&a| k(a, xq)).collect();
        let mean: f64 = kq.iter().zip(&alpha).map(|(a, b)| a * b).sum();
        let v = solve_dense(&ky, &kq);
        let var = sf2 - kq.iter().zip(&v).map(|(a, b)| a * b).sum::<f64>();
        // log |K_y| from the product of the pivots of an LU is avoided: use the 3x3 determinant.
        let det = ky[0][0] * (ky[1][1] * ky[2][2] - ky[1][2] * ky[2][1])
            - ky[0][1] * (ky[1][0] * ky[2][2] - ky[1][2] * ky[2][0])
            + ky[0][2] * (ky[1][0] * ky[2][1] - ky[1][1] * ky[2][0]);
        let lml = -0.5 * y.iter().zip(&alpha).map(|(a, b)| a * b).sum::<f64>()
            - 0.5 * det.ln()
            - 1.5 * (2.0 * std::f64::consts::PI).ln();

        let model = fixed(Rbf::isotropic(sf2, l), sn2, false)
            .fit(&x, &y)
            .unwrap();
        let p = model.predict(&Matrix::from_rows(&[[xq]]).unwrap()).unwrap();
        assert!((p.mean[0] - mean).abs() < 1e-12, "{} vs {mean}", p.mean[0]);
        assert!((p.latent_variance[0] - var).abs() < 1e-12);
        assert!((p.variance[0] - var - sn2).abs() < 1e-12);
        assert!((model.log_marginal_likelihood() - lml).abs() < 1e-12);
        assert!(
            (model
                .predict_mean(&Matrix::from_rows(&[[xq]]).unwrap())
                .unwrap()[0]
                - mean)
                .abs()
                < 1e-12
        );
    }

    #[test]
    fn normalize_y_is_a_constant_mean_with_scaled_variance() {
        let x = Matrix::from_rows(&[[0.0], [1.0], [2.5], [4.0]]).unwrap();
        let y = [10.0, 12.0, 9.0, 11.0];
        let model = fixed(Rbf::isotropic(1.0, 1.0), 0.1, true)
            .fit(&x, &y)
            .unwrap();
        // Far from the data the mean reverts to the training mean and the variance to the
        // prior variance in target units: std(y)² (σ_f² + σ_n²).
        let p = model
            .predict(&Matrix::from_rows(&[[100.0]]).unwrap())
            .unwrap();
        let var_y = y.iter().map(|v| (v - 10.5) * (v - 10.5)).sum::<f64>() / 4.0;
        assert!((p.mean[0] - 10.5).abs() < 1e-12);
        assert!((p.variance[0] - var_y * 1.1).abs() < 1e-12);
    }

    #[test]
    fn gradient_matches_central_differences() {
        let (x, y) = toy(25);
        for kernel in [
            Rbf::per_feature(1.4, vec![0.7, 1.9]),
            Rbf::isotropic(0.8, 1.2),
        ] {
            let mut obj = Objective::new(&kernel, &x, &y, 1e-10);
            let mut theta = kernel.log_hyper();
            theta.push(0.03f64.ln());
            let mut g = vec![0.0; theta.len()];
            obj.eval(&theta, Some(&mut g)).unwrap();
            for p in 0..theta.len() {
                let h = 1e-5;
                let mut tp = theta.clone();
                tp[p] += h;
                let mut tm = theta.clone();
                tm[p] -= h;
                let fd = (obj.eval(&tp, None).unwrap() - obj.eval(&tm, None).unwrap()) / (2.0 * h);
                let rel = (fd - g[p]).abs() / g[p].abs().max(1e-3);
                assert!(rel < 1e-5, "param {p}: analytic {} vs fd {fd}", g[p]);
            }
        }
    }

    #[test]
    fn variance_shrinks_at_training_points() {
        let (x, y) = toy(30);
        let model = fixed(Rbf::isotropic(1.0, 0.8), 1e-6, false)
            .fit(&x, &y)
            .unwrap();
        let p = model.predict(&x).unwrap();
        for (i, v) in p.latent_variance.iter().enumerate() {
            assert!(*v < 1e-5, "latent variance {v} at training point {i}");
            assert!((p.mean[i] - y[i]).abs() < 1e-3);
        }
        let far = model
            .predict(&Matrix::from_rows(&[[30.0, 30.0]]).unwrap())
            .unwrap();
        assert!((far.latent_variance[0] - 1.0).abs() < 1e-12);
    }

    #[test]
    fn optimisation_raises_the_likelihood_and_is_deterministic() {
        let (x, y) = toy(40);
        let params = GprParams {
            kernel: Rbf::per_feature(1.0, vec![1.0, 1.0]),
            search: SearchParams {
                n_restarts: 2,
                seed: 3,
                ..Default::default()
            },
            ..Default::default()
        };
        let fixed_lml = GprParams {
            search: SearchParams {
                optimise: false,
                ..params.search.clone()
            },
            ..params.clone()
        }
        .check()
        .unwrap()
        .fit(&x, &y)
        .unwrap()
        .log_marginal_likelihood();
        let a = params.check().unwrap().fit(&x, &y).unwrap();
        let b = params.check().unwrap().fit(&x, &y).unwrap();
        assert_eq!(a, b);
        assert!(a.log_marginal_likelihood() > fixed_lml + 1.0);
        let report = a.search().unwrap();
        assert_eq!(report.runs.len(), 3);
        let best = &report.runs[report.best];
        assert!(
            report
                .runs
                .iter()
                .all(|r| r.log_marginal_likelihood <= best.log_marginal_likelihood)
        );
        // A smooth noise-free function: the fitted noise goes to its lower bound region and the
        // fit interpolates held-out points well.
        let xq = Matrix::from_rows(&[[0.3, -0.4], [1.1, 0.9]]).unwrap();
        let want = [
            (1.3f64 * 0.3).sin() + 0.08 + 0.036,
            (1.3f64 * 1.1).sin() + 0.405 - 0.297,
        ];
        for (m, w) in a.predict_mean(&xq).unwrap().iter().zip(want) {
            assert!((m - w).abs() < 0.05, "{m} vs {w}");
        }
    }

    #[test]
    fn serde_round_trip_predicts_identically() {
        let (x, y) = toy(20);
        let model = GprParams::default().check().unwrap().fit(&x, &y).unwrap();
        let json = serde_json::to_string(&model).unwrap();
        let back: GprModel = serde_json::from_str(&json).unwrap();
        assert_eq!(back, model);
        let q = Matrix::from_rows(&[[0.1, 0.2], [-1.0, 1.5]]).unwrap();
        assert_eq!(back.predict(&q).unwrap(), model.predict(&q).unwrap());
    }

    #[test]
    fn bad_inputs_are_clear_errors() {
        let (x, y) = toy(10);
        let p = GprParams::default().check().unwrap();
        let mut ynan = y.clone();
        ynan[3] = f64::NAN;
        assert!(matches!(
            p.fit(&x, &ynan),
            Err(LearnError::NonFinite { row: 3, .. })
        ));
        assert!(matches!(
            p.fit(&x, &y[..9]),
            Err(LearnError::LengthMismatch { .. })
        ));
        let one = Matrix::from_rows(&[[1.0, 2.0]]).unwrap();
        assert!(matches!(
            p.fit(&one, &[1.0]),
            Err(LearnError::TooFewSamples { .. })
        ));
        let model = p.fit(&x, &y).unwrap();
        let wrong = Matrix::from_rows(&[[1.0, 2.0, 3.0]]).unwrap();
        assert!(matches!(
            model.predict(&wrong),
            Err(LearnError::FeatureCount {
                expected: 2,
                got: 3,
                ..
            })
        ));
        let ard = GprParams {
            kernel: Rbf::per_feature(1.0, vec![1.0; 3]),
            ..Default::default()
        };
        assert!(matches!(
            ard.check().unwrap().fit(&x, &y),
            Err(LearnError::FeatureCount { .. })
        ));
        assert!(
            GprParams {
                noise_variance: -1.0,
                ..Default::default()
            }
            .check()
            .is_err()
        );
    }
}
