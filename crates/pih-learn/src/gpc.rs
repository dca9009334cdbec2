//! Binary Gaussian process classification with the Laplace approximation (Rasmussen & Williams,
//! *Gaussian Processes for Machine Learning*, 2006): logistic likelihood p(y | f) = σ(y f) with
//! y = ±1 for the labels false / true, RBF prior.
//!
//! - Mode: Newton's method as in R&W algorithm 3.1, in the stable formulation with
//!   B = I + W½ K W½ (never K⁻¹), stopped when the objective Ψ(f) = log p(y | f) - ½ fᵀK⁻¹f rises
//!   by less than `newton.tol`; a step that lowers Ψ is halved until it does not.
//! - Prediction: R&W algorithm 3.2, latent mean k*ᵀ ∇log p(y | f̂) and variance
//!   k(x*, x*) - vᵀv with v = L⁻¹ W½ k*; the class probability averages σ over that Gaussian with
//!   the approximation chosen in [`ProbabilityApproximation`].
//! - Hyper-parameters: the approximate log marginal likelihood
//!   log q(y | X, θ) = Ψ(f̂) - Σ ln L_ii and its analytic gradient (R&W algorithm 5.1, including
//!   the implicit dependence of f̂ on θ), maximised by restarted L-BFGS. Each evaluation starts
//!   Newton from the previous mode of the same run (a warm start), which changes the path but not
//!   the mode: Ψ is strictly concave.
//!
//! Algorithm 5.1 needs diag((K⁻¹ + W)⁻¹) for the implicit term; it is read off B⁻¹, which the
//! explicit term needs anyway, through (K⁻¹ + W)⁻¹ W = I - B⁻¹ (so that
//! s2_i = -½ (1 - B⁻¹_ii)(1 - 2π_i)), which saves the n³ triangular solve for L⁻¹ W½ K.

use serde::{Deserialize, Serialize};

use crate::error::LearnError;
use crate::gpr::rename;
use crate::kernel::{Rbf, RbfBounds, gram_scaled};
use crate::lbfgs;
use crate::linalg::{self, Scratch};
use crate::matrix::Matrix;
use crate::scaling::{Scaler, Scaling};
use crate::search::{self, SearchParams, SearchReport, ValidSearchParams};

/// How the predictive class probability ∫ σ(f) N(f | μ, v) df is approximated.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ProbabilityApproximation {
    /// σ written as a combination of five scaled probit functions, Σ_i c_i Φ(√2 λ_i f)
    /// (Williams & Barber 1998, appendix A), each of which integrates in closed form against a
    /// Gaussian. This is what scikit-learn's `GaussianProcessClassifier.predict_proba` uses, so
    /// the comparison with it uses this one; it is within about 1e-4 of the exact integral.
    #[default]
    ErfMixture,
    /// MacKay's probit approximation σ(μ / √(1 + π v / 8)) (R&W eq. 3.25 with σ ≈ Φ(√(π/8) f)).
    Probit,
    /// Ignore the latent variance: σ(μ), the MAP prediction.
    Map,
}

/// λ_i of the erf expansion of the logistic sigmoid (Williams & Barber 1998).
const ERF_LAMBDAS: [f64; 5] = [0.41, 0.4, 0.37, 0.44, 0.39];
/// c_i of the expansion: the least-squares fit of σ(x) by Σ c_i (1 + erf(λ_i x)) / 2 at
/// x = 0, 0.6, 2, 3.5, 4.5, ∞, to the precision scikit-learn tabulates them.
const ERF_COEFS: [f64; 5] = [
    -1854.8214151,
    3516.89893646,
    221.29346712,
    128.12323805,
    -2010.49422654,
];

impl ProbabilityApproximation {
    /// P(label = true) for the latent Gaussian N(mean, variance).
    pub fn probability(self, mean: f64, variance: f64) -> f64 {
        match self {
            ProbabilityApproximation::ErfMixture => {
                // ∫ Φ(√2 λ f) N(f | μ, v) df = ½ (1 + erf(λ μ / √(1 + 2 λ² v))).
                let mut p = 0.0;
                for (l, c) in ERF_LAMBDAS.iter().zip(ERF_COEFS) {
                    p += 0.5
                        * c
                        * (1.0 + libm::erf(l * mean / (1.0 + 2.0 * l * l * variance).sqrt()));
                }
                p
            }
            ProbabilityApproximation::Probit => {
                sigmoid(mean / (1.0 + std::f64::consts::PI * variance / 8.0).sqrt())
            }
            ProbabilityApproximation::Map => sigmoid(mean),
        }
    }
}

/// The logistic sigmoid, without overflow for large |x|.
pub(crate) fn sigmoid(x: f64) -> f64 {
    if x >= 0.0 {
        1.0 / (1.0 + (-x).exp())
    } else {
        let e = x.exp();
        e / (1.0 + e)
    }
}

/// log σ(t), stable for large |t|.
fn log_sigmoid(t: f64) -> f64 {
    if t >= 0.0 {
        -(-t).exp().ln_1p()
    } else {
        t - t.exp().ln_1p()
    }
}

/// Settings of the Newton iterations for the posterior mode.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct NewtonParams {
    /// Largest number of Newton steps (>= 1).
    pub max_iter: usize,
    /// Stop when a step raises Ψ by less than this (> 0); scikit-learn uses 1e-10.
    pub tol: f64,
    /// Largest number of halvings of one step that would lower Ψ (>= 0).
    pub max_halvings: usize,
}

impl Default for NewtonParams {
    fn default() -> Self {
        NewtonParams {
            max_iter: 100,
            tol: 1e-10,
            max_halvings: 30,
        }
    }
}

/// Parameters of a [`GpcModel`] fit.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct GpcParams {
    /// The kernel the search starts from, or the one used when `search.optimise` is false.
    pub kernel: Rbf,
    /// Search bounds of the kernel's hyper-parameters.
    pub kernel_bounds: RbfBounds,
    /// Scaling of the inputs, fitted on the training inputs.
    pub scaling: Scaling,
    /// Newton iterations for the mode.
    pub newton: NewtonParams,
    /// Approximation of the predictive class probability.
    pub probability: ProbabilityApproximation,
    /// Start each mode search of a hyper-parameter run from the previous mode.
    pub warm_start: bool,
    /// Hyper-parameter search.
    pub search: SearchParams,
}

impl Default for GpcParams {
    fn default() -> Self {
        GpcParams {
            kernel: Rbf::default(),
            kernel_bounds: RbfBounds::default(),
            scaling: Scaling::Standard,
            newton: NewtonParams::default(),
            probability: ProbabilityApproximation::default(),
            warm_start: true,
            search: SearchParams::default(),
        }
    }
}

/// Checked [`GpcParams`], ready to fit.
#[derive(Debug, Clone, PartialEq)]
pub struct ValidGpcParams {
    params: GpcParams,
    search: ValidSearchParams,
}

impl GpcParams {
    /// Validates the parameters (feature counts are checked against the data in `fit`).
    pub fn check(&self) -> Result<ValidGpcParams, LearnError> {
        self.kernel.check(None)?;
        self.kernel_bounds.check()?;
        if self.newton.max_iter == 0 {
            return Err(LearnError::param("newton.max_iter", 0, "at least 1"));
        }
        if !(self.newton.tol > 0.0 && self.newton.tol.is_finite()) {
            return Err(LearnError::param(
                "newton.tol",
                self.newton.tol,
                "finite and > 0",
            ));
        }
        Ok(ValidGpcParams {
            params: self.clone(),
            search: self.search.check()?,
        })
    }
}

impl ValidGpcParams {
    /// The checked parameters.
    pub fn params(&self) -> &GpcParams {
        &self.params
    }

    /// Fits the classifier to inputs `x` (one sample a row) and boolean labels.
    pub fn fit(&self, x: &Matrix, labels: &[bool]) -> Result<GpcModel, LearnError> {
        self.fit_from(x, labels, None)
    }

    /// [`ValidGpcParams::fit`], the final mode search starting from `mode` (latent values at the
    /// rows of `x`, e.g. another fit's mode at the same inputs) instead of zero. The mode is the
    /// same to the Newton tolerance (Ψ is strictly concave); the path to it is shorter. A start
    /// worse than zero is abandoned for zero.
    pub(crate) fn fit_from(
        &self,
        x: &Matrix,
        labels: &[bool],
        mode: Option<&[f64]>,
    ) -> Result<GpcModel, LearnError> {
        let p = &self.params;
        crate::error::check_len("GPC labels", x.n_rows(), labels.len())?;
        if let Some(f) = mode {
            crate::error::check_len("GPC starting mode", x.n_rows(), f.len())?;
        }
        check_two_classes(labels)?;
        x.check_finite("GPC training inputs")?;
        p.kernel.check(Some(x.n_cols()))?;
        let scaler = p.scaling.fit(x)?;
        let xs = scaler.transform(x)?;
        let initial = p.kernel.log_hyper();
        let bounds = p.kernel_bounds.log_bounds(p.kernel.length_scales().len());
        // Every mode the search found, with its θ: the final mode search starts from the one at
        // the winning θ.
        let modes: std::sync::Mutex<Vec<(Vec<f64>, Vec<f64>)>> = Default::default();
        let (theta, report) = if self.search.optimise {
            let (t, r) = search::multi_start(&self.search, &initial, &bounds, || Search {
                lap: Laplace::new(&p.kernel, &xs, labels, p.newton.clone()),
                warm: p.warm_start,
                modes: &modes,
            })?;
            (t, Some(r))
        } else {
            (initial, None)
        };
        // The final mode from the search's mode at the winning θ when exactly one evaluation
        // was there (which one of several was is up to the threads' timing, so then from
        // zero), else from the given start or zero. Ψ is strictly concave: the start changes
        // the Newton path, not the mode (to the Newton tolerance).
        let modes = modes.into_inner().expect("no panics while held");
        let mut at_theta = modes.iter().filter(|(t, _)| *t == theta);
        let searched = match (at_theta.next(), at_theta.next()) {
            (Some((_, f)), None) => Some(f.clone()),
            _ => None,
        };
        drop(modes);
        let mut lap = Laplace::new(&p.kernel, &xs, labels, p.newton.clone());
        lap.f_prev = searched.or_else(|| mode.map(<[f64]>::to_vec));
        let lml = lap
            .eval(&theta, None)
            .ok_or(LearnError::NotPositiveDefinite {
                what: "GPC matrix B = I + W½KW½",
                pivot: 0,
                n: xs.n_rows(),
            })?;
        let f_hat = std::mem::take(&mut lap.f);
        let newton_steps = lap.steps;
        drop(lap);
        GpcModelRepr {
            kernel: p.kernel.with_log_hyper(&theta),
            scaler,
            x_train_scaled: xs,
            labels: labels.to_vec(),
            f_hat,
            log_marginal_likelihood: lml,
            probability: p.probability,
            newton_steps,
            search: report,
        }
        .try_into()
    }
}

/// The search's objective: −(approximate log marginal likelihood), NaN where a factorisation
/// fails; every mode it finds is kept with its θ, for the final fit.
struct Search<'a, 'm> {
    lap: Laplace<'a>,
    /// Whether each mode search starts from the previous one's mode.
    warm: bool,
    modes: &'m std::sync::Mutex<Vec<(Vec<f64>, Vec<f64>)>>,
}

impl lbfgs::Objective for Search<'_, '_> {
    fn value(&mut self, theta: &[f64]) -> f64 {
        if !self.warm {
            self.lap.f_prev = None;
        }
        match self.lap.lml(theta) {
            Some(lml) => {
                self.modes
                    .lock()
                    .expect("no panics while held")
                    .push((theta.to_vec(), self.lap.f.clone()));
                -lml
            }
            None => f64::NAN,
        }
    }

    fn gradient(&mut self, g: &mut [f64]) {
        self.lap.lml_gradient(g);
        g.iter_mut().for_each(|v| *v = -*v);
    }
}

fn check_two_classes(labels: &[bool]) -> Result<(), LearnError> {
    if labels.is_empty() {
        return Err(LearnError::TooFewSamples {
            what: "classifier training set",
            got: 0,
            need: 2,
        });
    }
    let first = labels[0];
    if labels.iter().all(|&l| l == first) {
        return Err(LearnError::SingleClass {
            n: labels.len(),
            label: first,
        });
    }
    Ok(())
}

/// The evaluation the hyper-parameter search repeats, for benchmarks and comparisons (e.g.
/// against scikit-learn's `base_estimator_.log_marginal_likelihood(theta, eval_gradient=True)`):
/// a function of θ = [ln σ_f², ln ℓ…] that finds the Laplace mode of `labels` at inputs `x` (as
/// the kernel sees them) and returns the approximate log marginal likelihood, writing its
/// gradient; `None` where a factorisation fails. With `warm` each mode search starts from the
/// previous call's mode, as in the search; without, from zero, as scikit-learn's default.
pub fn lml_evaluator<'a>(
    kernel: &'a Rbf,
    x: &'a Matrix,
    labels: &[bool],
    warm: bool,
) -> impl FnMut(&[f64], &mut [f64]) -> Option<f64> + 'a {
    let mut lap = Laplace::new(kernel, x, labels, NewtonParams::default());
    move |theta, grad| {
        if !warm {
            lap.f_prev = None;
        }
        lap.eval(theta, Some(grad))
    }
}

/// The Laplace approximation at given hyper-parameters: posterior mode, approximate log marginal
/// likelihood, its gradient; buffers reused between evaluations.
struct Laplace<'a> {
    template: &'a Rbf,
    x: &'a Matrix,
    /// Labels as 0 / 1 (the targets of ∇log p = y - π).
    y01: Vec<f64>,
    /// Labels as ±1.
    ys: Vec<f64>,
    newton: NewtonParams,
    /// Kernel matrix (lower triangle).
    k: Vec<f64>,
    /// B = I + W½KW½, then its Cholesky factor (lower triangle).
    l: Vec<f64>,
    /// B⁻¹, then R = W½B⁻¹W½ (lower triangle), for the gradient.
    r: Vec<f64>,
    f: Vec<f64>,
    a: Vec<f64>,
    pi: Vec<f64>,
    sw: Vec<f64>,
    /// Work vectors of length n.
    t1: Vec<f64>,
    t2: Vec<f64>,
    f_new: Vec<f64>,
    a_new: Vec<f64>,
    /// The previous mode, for warm starts.
    f_prev: Option<Vec<f64>>,
    /// Newton steps taken by the last mode search.
    steps: usize,
    traces: Vec<f64>,
    products: Vec<f64>,
    scratch: Scratch,
    /// The kernel and the inputs as it sees them at the last evaluation, for the gradient.
    kernel: Option<Rbf>,
    z: Vec<f64>,
}

impl<'a> Laplace<'a> {
    fn new(template: &'a Rbf, x: &'a Matrix, labels: &[bool], newton: NewtonParams) -> Self {
        let n = x.n_rows();
        let np = template.n_hyper();
        Laplace {
            template,
            x,
            y01: labels.iter().map(|&l| f64::from(u8::from(l))).collect(),
            ys: labels.iter().map(|&l| if l { 1.0 } else { -1.0 }).collect(),
            newton,
            k: vec![0.0; n * n],
            l: vec![0.0; n * n],
            r: Vec::new(),
            f: vec![0.0; n],
            a: vec![0.0; n],
            pi: vec![0.0; n],
            sw: vec![0.0; n],
            t1: vec![0.0; n],
            t2: vec![0.0; n],
            f_new: vec![0.0; n],
            a_new: vec![0.0; n],
            f_prev: None,
            steps: 0,
            traces: vec![0.0; np],
            products: Vec::new(),
            scratch: Scratch::new(n),
            kernel: None,
            z: Vec::new(),
        }
    }

    /// log p(y | f) = Σ log σ(y_i f_i).
    fn log_lik(&self, f: &[f64]) -> f64 {
        f.iter()
            .zip(&self.ys)
            .map(|(f, y)| log_sigmoid(y * f))
            .sum()
    }

    /// π, W½ at the current f, and the Cholesky factor of B = I + W½KW½ into `l`.
    fn factor(&mut self) -> Option<()> {
        let n = self.f.len();
        for i in 0..n {
            let p = sigmoid(self.f[i]);
            self.pi[i] = p;
            self.sw[i] = (p * (1.0 - p)).sqrt();
        }
        for j in 0..n {
            let swj = self.sw[j];
            for i in j..n {
                self.l[j * n + i] = self.sw[i] * self.k[j * n + i] * swj;
            }
            self.l[j * n + j] += 1.0;
        }
        linalg::cholesky_in_place(&mut self.l, n, &mut self.scratch).ok()
    }

    /// Newton iterations for the mode (R&W algorithm 3.1) with the kernel matrix in `k`.
    /// On return f, a hold the mode and a = K⁻¹f, and π, W½, L are those *at* the mode.
    /// Returns Ψ(f̂).
    fn find_mode(&mut self) -> Option<f64> {
        let n = self.f.len();
        // Start from the previous mode (its latent values change little with θ, unlike K⁻¹f,
        // which scales with σ_f²), or from zero. Ψ at a warm start is unknown (it needs K⁻¹f), so
        // its first step is not halved; if it lands below Ψ(0) the search restarts from zero.
        let psi_cold = -(n as f64) * std::f64::consts::LN_2;
        let mut psi = match &self.f_prev {
            Some(f_prev) => {
                self.f.copy_from_slice(f_prev);
                f64::NEG_INFINITY
            }
            None => {
                self.f.fill(0.0);
                psi_cold
            }
        };
        self.a.fill(0.0);
        let mut converged = false;
        self.steps = 0;
        loop {
            self.factor()?;
            if converged || self.steps == self.newton.max_iter {
                break;
            }
            self.steps += 1;
            // b = W f + ∇log p, into t1.
            for i in 0..n {
                let w = self.sw[i] * self.sw[i];
                self.t1[i] = w * self.f[i] + (self.y01[i] - self.pi[i]);
            }
            // a = b - W½ B⁻¹ W½ K b.
            linalg::sym_lower_matvec(&self.k, n, &self.t1, &mut self.t2);
            for i in 0..n {
                self.t2[i] *= self.sw[i];
            }
            linalg::cholesky_solve_in_place(&self.l, n, &mut self.t2);
            for i in 0..n {
                self.a_new[i] = self.t1[i] - self.sw[i] * self.t2[i];
            }
            linalg::sym_lower_matvec(&self.k, n, &self.a_new, &mut self.f_new);
            let mut psi_new =
                -0.5 * linalg::dot(&self.a_new, &self.f_new) + self.log_lik(&self.f_new);
            if psi == f64::NEG_INFINITY && (psi_new.is_nan() || psi_new < psi_cold) {
                self.f.fill(0.0);
                psi = psi_cold;
                continue;
            }
            // Step halving: f = K a is linear in a, so halving the step in a halves it in f.
            let mut halvings = 0;
            while (psi_new.is_nan() || psi_new < psi) && halvings < self.newton.max_halvings {
                for i in 0..n {
                    self.a_new[i] = 0.5 * (self.a_new[i] + self.a[i]);
                    self.f_new[i] = 0.5 * (self.f_new[i] + self.f[i]);
                }
                psi_new = -0.5 * linalg::dot(&self.a_new, &self.f_new) + self.log_lik(&self.f_new);
                halvings += 1;
            }
            if psi_new.is_nan() || psi_new < psi {
                // No step raises Ψ any more: f is the mode to working precision.
                converged = true;
                continue;
            }
            converged = psi_new - psi < self.newton.tol;
            std::mem::swap(&mut self.a, &mut self.a_new);
            std::mem::swap(&mut self.f, &mut self.f_new);
            psi = psi_new;
        }
        Some(psi)
    }

    /// The approximate log marginal likelihood at θ and, if `grad` is given, its gradient
    /// (R&W algorithm 5.1). `None` if a factorisation failed.
    fn eval(&mut self, theta: &[f64], grad: Option<&mut [f64]>) -> Option<f64> {
        let lml = self.lml(theta)?;
        if let Some(grad) = grad {
            self.lml_gradient(grad);
        }
        Some(lml)
    }

    /// The approximate log marginal likelihood at θ; `None` if a factorisation failed. Keeps
    /// the mode and what [`Self::lml_gradient`] needs.
    fn lml(&mut self, theta: &[f64]) -> Option<f64> {
        let n = self.x.n_rows();
        let d = self.x.n_cols();
        let kernel = self.template.with_log_hyper(theta);
        self.z = kernel.scale(self.x);
        gram_scaled(kernel.signal_variance, &self.z, d, &mut self.k);
        self.kernel = None;
        let psi = self.find_mode()?;
        match &mut self.f_prev {
            Some(f_prev) => f_prev.copy_from_slice(&self.f),
            None => self.f_prev = Some(self.f.clone()),
        }
        self.kernel = Some(kernel);
        Some(psi - linalg::half_log_det(&self.l, n))
    }

    /// The gradient of the approximate log marginal likelihood (R&W algorithm 5.1) at the θ of
    /// the last [`Self::lml`] call, which must have succeeded, into `grad`.
    fn lml_gradient(&mut self, grad: &mut [f64]) {
        let kernel = self
            .kernel
            .as_ref()
            .expect("the gradient follows a successful evaluation");
        let n = self.x.n_rows();
        let d = self.x.n_cols();
        let z = &self.z;
        let np = kernel.n_hyper();
        self.r.resize(n * n, 0.0);
        linalg::inverse_lower_from_cholesky(&self.l, n, &mut self.r, &mut self.scratch);
        // s2 = ∂log q / ∂f̂ (explicit part through W), from diag(B⁻¹); into t1.
        for i in 0..n {
            self.t1[i] = -0.5 * (1.0 - self.r[i * n + i]) * (1.0 - 2.0 * self.pi[i]);
        }
        // R = W½ B⁻¹ W½, and the weights a aᵀ - R of s1 = ½ (aᵀ C a - tr(R C)), in one pass.
        // The gradient weights replace R in place, so R is rebuilt afterwards from them.
        for j in 0..n {
            let (swj, aj) = (self.sw[j], self.a[j]);
            for i in j..n {
                let rij = self.sw[i] * self.r[j * n + i] * swj;
                self.r[j * n + i] = self.a[i] * aj - rij;
            }
        }
        // ∇log p at the mode, for b_p = (∂K/∂θ_p) ∇log p.
        for i in 0..n {
            self.t2[i] = self.y01[i] - self.pi[i];
        }
        self.products.resize(np * n, 0.0);
        kernel.gradient_pass(
            z,
            d,
            &self.k,
            &self.r,
            Some(&self.t2),
            &mut self.traces,
            &mut self.products,
        );
        // Back to R = a aᵀ - weights.
        for j in 0..n {
            let aj = self.a[j];
            for i in j..n {
                self.r[j * n + i] = self.a[i] * aj - self.r[j * n + i];
            }
        }
        for (p, g) in grad.iter_mut().enumerate().take(np) {
            let b = &self.products[p * n..(p + 1) * n];
            // s3 = b - K R b.
            linalg::sym_lower_matvec(&self.r, n, b, &mut self.f_new);
            linalg::sym_lower_matvec(&self.k, n, &self.f_new, &mut self.a_new);
            let implicit: f64 = self
                .t1
                .iter()
                .zip(b)
                .zip(&self.a_new)
                .map(|((s2, b), krb)| s2 * (b - krb))
                .sum();
            *g = 0.5 * self.traces[p] + implicit;
        }
    }
}

/// Latent predictive distribution of a [`GpcModel`].
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct LatentPrediction {
    /// Mean of the latent f(x*).
    pub mean: Vec<f64>,
    /// Variance of the latent f(x*).
    pub variance: Vec<f64>,
}

/// A fitted Gaussian process classifier: everything prediction needs (scaler, scaled training
/// inputs and labels, the posterior mode f̂, hyper-parameters). Serialisable; W, ∇log p and the
/// Cholesky factor of B are recomputed from f̂ on load.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(try_from = "GpcModelRepr", into = "GpcModelRepr")]
pub struct GpcModel {
    repr: GpcModelRepr,
    /// ∇log p(y | f̂) = y - π(f̂).
    grad: Vec<f64>,
    /// W½ at f̂.
    sw: Vec<f64>,
    /// Cholesky factor of B at f̂ (lower triangle).
    chol: Vec<f64>,
}

/// Serialised form of [`GpcModel`].
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
struct GpcModelRepr {
    kernel: Rbf,
    scaler: Scaler,
    x_train_scaled: Matrix,
    labels: Vec<bool>,
    f_hat: Vec<f64>,
    log_marginal_likelihood: f64,
    probability: ProbabilityApproximation,
    newton_steps: usize,
    search: Option<SearchReport>,
}

impl From<GpcModel> for GpcModelRepr {
    fn from(m: GpcModel) -> Self {
        m.repr
    }
}

impl TryFrom<GpcModelRepr> for GpcModel {
    type Error = LearnError;
    fn try_from(r: GpcModelRepr) -> Result<Self, LearnError> {
        let n = r.x_train_scaled.n_rows();
        let d = r.x_train_scaled.n_cols();
        r.kernel.check(Some(d))?;
        if r.scaler.n_features() != d {
            return Err(LearnError::FeatureCount {
                what: "GPC model scaler",
                expected: d,
                got: r.scaler.n_features(),
            });
        }
        crate::error::check_len("GPC model labels", n, r.labels.len())?;
        crate::error::check_len("GPC model f_hat", n, r.f_hat.len())?;
        crate::gpr::check_loaded_inputs("GPC model", &r.scaler, &r.x_train_scaled)?;
        crate::error::check_finite_vec("GPC model f_hat", &r.f_hat)?;
        // R&W algorithm 3.2, lines 2-3: W, L at the mode.
        let mut k = vec![0.0; n * n];
        gram_scaled(
            r.kernel.signal_variance,
            &r.kernel.scale(&r.x_train_scaled),
            d,
            &mut k,
        );
        let pi: Vec<f64> = r.f_hat.iter().map(|&f| sigmoid(f)).collect();
        let sw: Vec<f64> = pi.iter().map(|p| (p * (1.0 - p)).sqrt()).collect();
        let grad = pi
            .iter()
            .zip(&r.labels)
            .map(|(p, &l)| f64::from(u8::from(l)) - p)
            .collect();
        for j in 0..n {
            for i in j..n {
                k[j * n + i] *= sw[i] * sw[j];
            }
            k[j * n + j] += 1.0;
        }
        linalg::cholesky_in_place(&mut k, n, &mut Scratch::new(n)).map_err(|pivot| {
            LearnError::NotPositiveDefinite {
                what: "GPC model matrix B",
                pivot,
                n,
            }
        })?;
        let model = GpcModel {
            repr: r,
            grad,
            sw,
            chol: k,
        };
        let probe = crate::gpr::probe_rows(&model.repr.scaler, &model.repr.x_train_scaled)?;
        let ok = model
            .predict_proba(&probe)?
            .iter()
            .all(|p| (0.0..=1.0).contains(p));
        if !ok {
            return Err(LearnError::param(
                "GPC model",
                "probabilities outside [0, 1] at its own training inputs",
                "a model whose numbers give probabilities",
            ));
        }
        Ok(model)
    }
}

/// Test points are processed in blocks of this many, to bound the n x block buffer.
const BLOCK: usize = 256;

impl GpcModel {
    /// The fitted kernel (acting on scaled inputs).
    pub fn kernel(&self) -> &Rbf {
        &self.repr.kernel
    }

    /// The input scaler fitted on the training inputs.
    pub fn scaler(&self) -> &Scaler {
        &self.repr.scaler
    }

    /// The posterior mode f̂ at the training points.
    pub fn mode(&self) -> &[f64] {
        &self.repr.f_hat
    }

    /// Approximate log marginal likelihood at the fitted hyper-parameters.
    pub fn log_marginal_likelihood(&self) -> f64 {
        self.repr.log_marginal_likelihood
    }

    /// Newton steps of the final mode search.
    pub fn newton_steps(&self) -> usize {
        self.repr.newton_steps
    }

    /// The hyper-parameter search, if one was run.
    pub fn search(&self) -> Option<&SearchReport> {
        self.repr.search.as_ref()
    }

    /// The approximation used by [`GpcModel::predict_proba`].
    pub fn probability_approximation(&self) -> ProbabilityApproximation {
        self.repr.probability
    }

    /// Number of input features.
    pub fn n_features(&self) -> usize {
        self.repr.x_train_scaled.n_cols()
    }

    /// Number of training samples.
    pub fn n_train(&self) -> usize {
        self.repr.x_train_scaled.n_rows()
    }

    /// Latent mean and variance at the rows of `x` (raw features), R&W algorithm 3.2.
    pub fn predict_latent(&self, x: &Matrix) -> Result<LatentPrediction, LearnError> {
        let xs = self
            .repr
            .scaler
            .transform(x)
            .map_err(|e| rename(e, "GPC prediction inputs"))?;
        let n = self.n_train();
        let m = xs.n_rows();
        let mut out = LatentPrediction {
            mean: Vec::with_capacity(m),
            variance: Vec::with_capacity(m),
        };
        let kernel = &self.repr.kernel;
        for start in (0..m).step_by(BLOCK) {
            let b = BLOCK.min(m - start);
            let block = xs.select_rows(&(start..start + b).collect::<Vec<_>>());
            // Row-major b x n is column-major n x b: column j is k(X_train, x*_j).
            let kt = kernel.cross(&block, &self.repr.x_train_scaled);
            let mut v = kt.as_slice().to_vec();
            for j in 0..b {
                let col = &mut v[j * n..(j + 1) * n];
                out.mean.push(linalg::dot(col, &self.grad));
                for (c, s) in col.iter_mut().zip(&self.sw) {
                    *c *= s;
                }
            }
            linalg::solve_lower_in_place(&self.chol, n, &mut v);
            for j in 0..b {
                let col = &v[j * n..(j + 1) * n];
                out.variance
                    .push((kernel.signal_variance - linalg::dot(col, col)).max(0.0));
            }
        }
        Ok(out)
    }

    /// P(label = true) at the rows of `x`, with the model's [`ProbabilityApproximation`].
    pub fn predict_proba(&self, x: &Matrix) -> Result<Vec<f64>, LearnError> {
        let lat = self.predict_latent(x)?;
        Ok(lat
            .mean
            .iter()
            .zip(&lat.variance)
            .map(|(&m, &v)| self.repr.probability.probability(m, v))
            .collect())
    }

    /// Predicted labels: the sign of the latent mean (which is also where every approximation
    /// of the averaged probability crosses ½).
    pub fn predict(&self, x: &Matrix) -> Result<Vec<bool>, LearnError> {
        let xs = self
            .repr
            .scaler
            .transform(x)
            .map_err(|e| rename(e, "GPC prediction inputs"))?;
        let kt = self.repr.kernel.cross(&xs, &self.repr.x_train_scaled);
        Ok(kt
            .rows()
            .map(|r| linalg::dot(r, &self.grad) > 0.0)
            .collect())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Two overlapping classes in 2-D: label = sign of a curved boundary, with some flips.
    fn toy(n: usize) -> (Matrix, Vec<bool>) {
        let mut rows = Vec::new();
        let mut labels = Vec::new();
        for i in 0..n {
            let t = i as f64;
            let x = [
                (t * 0.618).fract() * 4.0 - 2.0,
                (t * 0.414 + 0.3).fract() * 4.0 - 2.0,
            ];
            let g = x[0] + 0.5 * x[1] * x[1] - 0.8 + 0.6 * (7.3 * t).sin();
            rows.push(x);
            labels.push(g > 0.0);
        }
        (Matrix::from_rows(&rows).unwrap(), labels)
    }

    fn fixed(kernel: Rbf) -> GpcParams {
        GpcParams {
            kernel,
            scaling: Scaling::None,
            search: SearchParams {
                optimise: false,
                ..Default::default()
            },
            ..Default::default()
        }
    }

    #[test]
    fn mode_satisfies_its_fixed_point_equation() {
        let (x, y) = toy(40);
        let kernel = Rbf::per_feature(2.0, vec![0.8, 1.3]);
        let model = fixed(kernel.clone()).check().unwrap().fit(&x, &y).unwrap();
        // f̂ = K ∇log p(y | f̂), with K built independently of the fitting code.
        let k = kernel.gram(&x);
        let n = 40;
        let grad: Vec<f64> = (0..n)
            .map(|i| f64::from(u8::from(y[i])) - sigmoid(model.mode()[i]))
            .collect();
        for i in 0..n {
            let kg: f64 = (0..n).map(|j| k[j * n + i] * grad[j]).sum();
            assert!(
                (kg - model.mode()[i]).abs() < 1e-8,
                "row {i}: {kg} vs {}",
                model.mode()[i]
            );
        }
        assert!(model.newton_steps() >= 3 && model.newton_steps() < 20);
    }

    #[test]
    fn gradient_matches_central_differences() {
        let (x, y) = toy(30);
        let tight = NewtonParams {
            tol: 1e-14,
            ..Default::default()
        };
        for kernel in [
            Rbf::per_feature(1.5, vec![0.7, 1.4]),
            Rbf::isotropic(3.0, 0.9),
        ] {
            let mut lap = Laplace::new(&kernel, &x, &y, tight.clone());
            let theta = kernel.log_hyper();
            let mut g = vec![0.0; theta.len()];
            lap.eval(&theta, Some(&mut g)).unwrap();
            for p in 0..theta.len() {
                let h = 1e-5;
                let mut tp = theta.clone();
                tp[p] += h;
                let mut tm = theta.clone();
                tm[p] -= h;
                let fd = (lap.eval(&tp, None).unwrap() - lap.eval(&tm, None).unwrap()) / (2.0 * h);
                let rel = (fd - g[p]).abs() / g[p].abs().max(1e-3);
                assert!(rel < 1e-5, "param {p}: analytic {} vs fd {fd}", g[p]);
            }
        }
    }

    #[test]
    fn implicit_term_matters_in_the_gradient() {
        // Guards the s2·s3 term: dropping it must break agreement with finite differences, so
        // the gradient test above really exercises it.
        let (x, y) = toy(30);
        let kernel = Rbf::isotropic(3.0, 0.9);
        let mut lap = Laplace::new(&kernel, &x, &y, NewtonParams::default());
        let theta = kernel.log_hyper();
        let mut g = vec![0.0; 2];
        lap.eval(&theta, Some(&mut g)).unwrap();
        let explicit = 0.5 * lap.traces[1];
        assert!((explicit - g[1]).abs() > 1e-3 * g[1].abs().max(1e-3));
    }

    #[test]
    fn latent_variance_is_below_the_prior_at_training_points() {
        let (x, y) = toy(40);
        let model = fixed(Rbf::isotropic(2.0, 0.7))
            .check()
            .unwrap()
            .fit(&x, &y)
            .unwrap();
        let lat = model.predict_latent(&x).unwrap();
        for v in &lat.variance {
            assert!(*v < 2.0 * 0.9 && *v > 0.0, "variance {v}");
        }
        // Far away the prior comes back.
        let far = model
            .predict_latent(&Matrix::from_rows(&[[40.0, -40.0]]).unwrap())
            .unwrap();
        assert!((far.variance[0] - 2.0).abs() < 1e-12 && far.mean[0].abs() < 1e-12);
        // The latent mean at training points is the mode.
        for (m, f) in lat.mean.iter().zip(model.mode()) {
            assert!((m - f).abs() < 1e-8);
        }
    }

    #[test]
    fn separable_problem_is_classified_perfectly() {
        let rows: Vec<[f64; 2]> = (0..60)
            .map(|i| {
                let t = i as f64;
                let side = if i % 2 == 0 { 1.0 } else { -1.0 };
                [
                    side * (1.0 + (t * 0.37).fract()),
                    (t * 0.618).fract() * 4.0 - 2.0,
                ]
            })
            .collect();
        let y: Vec<bool> = rows.iter().map(|r| r[0] > 0.0).collect();
        let x = Matrix::from_rows(&rows).unwrap();
        let model = GpcParams::default().check().unwrap().fit(&x, &y).unwrap();
        assert_eq!(model.predict(&x).unwrap(), y);
        let q = Matrix::from_rows(&[[1.5, 0.0], [-1.5, 1.0]]).unwrap();
        assert_eq!(model.predict(&q).unwrap(), vec![true, false]);
        let p = model.predict_proba(&q).unwrap();
        assert!(p[0] > 0.8 && p[1] < 0.2, "{p:?}");
    }

    #[test]
    fn probability_approximations_agree_with_quadrature() {
        // ∫ σ(f) N(f | μ, v) df by the trapezoidal rule on a wide fine grid.
        let exact = |mu: f64, v: f64| {
            let s = v.sqrt();
            let (lo, hi, m) = (mu - 12.0 * s, mu + 12.0 * s, 20000);
            let h = (hi - lo) / m as f64;
            (0..=m)
                .map(|i| {
                    let f = lo + i as f64 * h;
                    let w = if i == 0 || i == m { 0.5 } else { 1.0 };
                    w * sigmoid(f) * (-(f - mu).powi(2) / (2.0 * v)).exp()
                })
                .sum::<f64>()
                * h
                / (2.0 * std::f64::consts::PI * v).sqrt()
        };
        for (mu, v) in [(0.0, 1.0), (1.2, 0.3), (-2.5, 4.0), (4.0, 0.01), (0.3, 9.0)] {
            let e = exact(mu, v);
            let erf = ProbabilityApproximation::ErfMixture.probability(mu, v);
            let probit = ProbabilityApproximation::Probit.probability(mu, v);
            assert!(
                (erf - e).abs() < 1e-3,
                "erf mixture at ({mu}, {v}): {erf} vs {e}"
            );
            assert!(
                (probit - e).abs() < 2e-2,
                "probit at ({mu}, {v}): {probit} vs {e}"
            );
        }
        // The tabulated coefficients sum to 1 - 1e-8, hence ½ - 5e-9 at μ = 0 (as scikit-learn).
        assert!((ProbabilityApproximation::ErfMixture.probability(0.0, 2.0) - 0.5).abs() < 1e-8);
        assert_eq!(
            ProbabilityApproximation::Map.probability(0.7, 5.0),
            sigmoid(0.7)
        );
    }

    #[test]
    fn single_class_and_bad_inputs_are_clear_errors() {
        let (x, _) = toy(10);
        let p = GpcParams::default().check().unwrap();
        let e = p.fit(&x, &[true; 10]).unwrap_err();
        assert_eq!(e, LearnError::SingleClass { n: 10, label: true });
        assert!(e.to_string().contains("both classes"));
        let mut rows: Vec<Vec<f64>> = x.rows().map(|r| r.to_vec()).collect();
        rows[4][1] = f64::NAN;
        let xn = Matrix::from_rows(&rows).unwrap();
        let y: Vec<bool> = (0..10).map(|i| i % 3 == 0).collect();
        assert!(matches!(
            p.fit(&xn, &y),
            Err(LearnError::NonFinite {
                row: 4,
                column: 1,
                ..
            })
        ));
        assert!(matches!(
            p.fit(&x, &y[..5]),
            Err(LearnError::LengthMismatch { .. })
        ));
        let model = p.fit(&x, &y).unwrap();
        let wrong = Matrix::from_rows(&[[1.0]]).unwrap();
        assert!(matches!(
            model.predict_proba(&wrong),
            Err(LearnError::FeatureCount {
                expected: 2,
                got: 1,
                ..
            })
        ));
        let nanq = Matrix::from_rows(&[[1.0, f64::INFINITY]]).unwrap();
        assert!(matches!(
            model.predict(&nanq),
            Err(LearnError::NonFinite { .. })
        ));
        let bad = GpcParams {
            newton: NewtonParams {
                tol: 0.0,
                ..Default::default()
            },
            ..Default::default()
        };
        assert!(bad.check().is_err());
    }

    #[test]
    fn restarts_in_parallel_give_the_same_model_for_any_thread_count() {
        let (x, y) = toy(40);
        let params = GpcParams {
            search: SearchParams {
                n_restarts: 3,
                seed: 5,
                ..Default::default()
            },
            ..Default::default()
        }
        .check()
        .unwrap();
        let fit_with = |threads: usize| {
            rayon::ThreadPoolBuilder::new()
                .num_threads(threads)
                .build()
                .unwrap()
                .install(|| params.fit(&x, &y).unwrap())
        };
        let one = fit_with(1);
        assert_eq!(one, fit_with(2));
        assert_eq!(one.search().unwrap().runs.len(), 4);
    }

    #[test]
    fn optimisation_is_deterministic_and_serialises() {
        let (x, y) = toy(50);
        let params = GpcParams {
            kernel: Rbf::per_feature(1.0, vec![1.0, 1.0]),
            search: SearchParams {
                n_restarts: 2,
                seed: 11,
                ..Default::default()
            },
            ..Default::default()
        };
        let a = params.check().unwrap().fit(&x, &y).unwrap();
        let b = params.check().unwrap().fit(&x, &y).unwrap();
        assert_eq!(a, b);
        let fixed_lml = fixed(params.kernel.clone())
            .check()
            .unwrap()
            .fit(&x, &y)
            .unwrap()
            .log_marginal_likelihood();
        assert!(a.log_marginal_likelihood() >= fixed_lml);
        let json = serde_json::to_string(&a).unwrap();
        let back: GpcModel = serde_json::from_str(&json).unwrap();
        assert_eq!(back, a);
        assert_eq!(
            back.predict_proba(&x).unwrap(),
            a.predict_proba(&x).unwrap()
        );
        // Warm starts change the Newton path, not the optimum found.
        let cold = GpcParams {
            warm_start: false,
            ..params
        }
        .check()
        .unwrap()
        .fit(&x, &y)
        .unwrap();
        assert!((cold.log_marginal_likelihood() - a.log_marginal_likelihood()).abs() < 1e-6);
    }
}
