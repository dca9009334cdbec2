//! A small limited-memory BFGS minimiser with box bounds, for the handful of log-hyper-parameters
//! of the Gaussian processes.
//!
//! Bounds are handled by projection: the iterate is clamped into the box, a coordinate that sits
//! on a bound with its gradient pushing outwards is held fixed for that iteration (its component of
//! the search direction is zeroed), and the line search walks the projected path
//! P(x + t d). The line search backtracks from t = 1 with safeguarded quadratic interpolation
//! until the Armijo condition holds, or, when the full step is accepted but the slope there is
//! still steep (Wolfe's curvature condition fails), doubles t a few times while that pays; a
//! curvature pair (s, y) enters the memory only when sᵀy > 0, which keeps the implicit Hessian
//! positive definite without a full Moré–Thuente search. With few variables and expensive
//! evaluations (each one a Cholesky factorisation or several) this spends the evaluations where
//! they matter.
//!
//! Stopping follows scipy's L-BFGS-B defaults, so that the comparison with scikit-learn stops
//! at a like tolerance: the projected gradient's largest component below `grad_tol` (1e-5), or
//! a relative decrease of the objective below `rel_tol` (factr 1e7 x machine epsilon).

use serde::{Deserialize, Serialize};

use crate::error::LearnError;

/// Settings of the minimiser.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct LbfgsParams {
    /// Number of curvature pairs kept (>= 1).
    pub memory: usize,
    /// Largest number of iterations (>= 1).
    pub max_iter: usize,
    /// Largest number of objective evaluations (>= 1).
    pub max_evals: usize,
    /// Stop when max_i |projected gradient_i| <= grad_tol (>= 0).
    pub grad_tol: f64,
    /// Stop when (f_k - f_{k+1}) / max(|f_k|, |f_{k+1}|, 1) <= rel_tol (>= 0).
    pub rel_tol: f64,
    /// Sufficient-decrease constant of the Armijo condition, in (0, 0.5).
    pub armijo: f64,
    /// Largest number of step reductions in one line search (>= 1).
    pub max_backtracks: usize,
    /// Largest number of step doublings in one line search (>= 0).
    pub max_expansions: usize,
    /// A full step is doubled while the slope along the search direction at the new point is
    /// below `curvature` times the slope at the old one (Wolfe's constant), in (armijo, 1).
    pub curvature: f64,
}

impl Default for LbfgsParams {
    fn default() -> Self {
        LbfgsParams {
            memory: 10,
            max_iter: 200,
            max_evals: 400,
            grad_tol: 1e-5,
            rel_tol: 1e7 * f64::EPSILON,
            armijo: 1e-4,
            max_backtracks: 30,
            max_expansions: 4,
            curvature: 0.9,
        }
    }
}

/// Checked [`LbfgsParams`].
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ValidLbfgsParams(LbfgsParams);

impl LbfgsParams {
    /// Validates the settings.
    pub fn check(&self) -> Result<ValidLbfgsParams, LearnError> {
        if self.memory == 0 {
            return Err(LearnError::param("lbfgs.memory", self.memory, "at least 1"));
        }
        if self.max_iter == 0 {
            return Err(LearnError::param(
                "lbfgs.max_iter",
                self.max_iter,
                "at least 1",
            ));
        }
        if self.max_evals == 0 {
            return Err(LearnError::param(
                "lbfgs.max_evals",
                self.max_evals,
                "at least 1",
            ));
        }
        if self.grad_tol.is_nan() || self.grad_tol < 0.0 {
            return Err(LearnError::param("lbfgs.grad_tol", self.grad_tol, ">= 0"));
        }
        if self.rel_tol.is_nan() || self.rel_tol < 0.0 {
            return Err(LearnError::param("lbfgs.rel_tol", self.rel_tol, ">= 0"));
        }
        if !(self.armijo > 0.0 && self.armijo < 0.5) {
            return Err(LearnError::param(
                "lbfgs.armijo",
                self.armijo,
                "in (0, 0.5)",
            ));
        }
        if self.max_backtracks == 0 {
            return Err(LearnError::param(
                "lbfgs.max_backtracks",
                self.max_backtracks,
                "at least 1",
            ));
        }
        if !(self.curvature > self.armijo && self.curvature < 1.0) {
            return Err(LearnError::param(
                "lbfgs.curvature",
                self.curvature,
                "in (armijo, 1)",
            ));
        }
        Ok(ValidLbfgsParams(self.clone()))
    }
}

impl ValidLbfgsParams {
    /// The checked settings.
    pub fn params(&self) -> &LbfgsParams {
        &self.0
    }
}

/// Why the minimiser stopped.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Termination {
    /// The projected gradient is below `grad_tol`.
    Gradient,
    /// The relative decrease is below `rel_tol`.
    RelativeDecrease,
    /// The line search found no decrease (at the limit of numerical precision).
    LineSearch,
    /// `max_iter` reached.
    MaxIterations,
    /// `max_evals` reached.
    MaxEvaluations,
}

/// Result of a minimisation.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Minimum {
    /// The best point found (inside the bounds).
    pub x: Vec<f64>,
    /// The objective there.
    pub value: f64,
    /// The gradient there.
    pub gradient: Vec<f64>,
    /// Iterations done.
    pub iterations: usize,
    /// Objective evaluations done, the first included.
    pub evaluations: usize,
    /// Why it stopped.
    pub termination: Termination,
}

/// A function to minimise, asked in two steps: its value at a point, then its gradient there,
/// which the line search asks only at the points it keeps. A Gaussian process's gradient costs
/// more than its value (the inverse of the covariance against its Cholesky factor), and one
/// trial point in five or so is rejected.
pub trait Objective {
    /// The objective at `x`; not finite where it is undefined (e.g. a failed factorisation).
    fn value(&mut self, x: &[f64]) -> f64;
    /// The gradient at the point of the last [`Objective::value`] call, into `g`.
    fn gradient(&mut self, g: &mut [f64]);
}

impl<T: Objective + ?Sized> Objective for &mut T {
    fn value(&mut self, x: &[f64]) -> f64 {
        (**self).value(x)
    }

    fn gradient(&mut self, g: &mut [f64]) {
        (**self).gradient(g);
    }
}

/// An [`Objective`] given as one function `f(x, g)` that returns the value at x and writes the
/// gradient into g, for functions whose gradient comes with the value at little cost.
#[derive(Debug, Clone)]
pub struct Eager<F> {
    f: F,
    g: Vec<f64>,
}

impl<F: FnMut(&[f64], &mut [f64]) -> f64> Eager<F> {
    /// Wraps `f`.
    pub fn new(f: F) -> Self {
        Eager { f, g: Vec::new() }
    }
}

impl<F: FnMut(&[f64], &mut [f64]) -> f64> Objective for Eager<F> {
    fn value(&mut self, x: &[f64]) -> f64 {
        self.g.resize(x.len(), 0.0);
        (self.f)(x, &mut self.g)
    }

    fn gradient(&mut self, g: &mut [f64]) {
        g.copy_from_slice(&self.g);
    }
}

/// Minimises `f` from `x0` within `bounds` (one `(low, high)` per variable; infinite allowed).
///
/// A non-finite value or gradient marks a point where the objective is undefined: the line
/// search steps back from it. The gradient is asked only where the value passes the line
/// search's test. Fails only when the objective is not finite at the (clamped) start.
pub fn minimize<O: Objective>(
    params: &ValidLbfgsParams,
    mut f: O,
    x0: &[f64],
    bounds: &[(f64, f64)],
) -> Result<Minimum, LearnError> {
    let p = &params.0;
    let n = x0.len();
    assert_eq!(bounds.len(), n, "one bound per variable");
    let clamp = |x: &mut [f64]| {
        for (v, &(lo, hi)) in x.iter_mut().zip(bounds) {
            *v = v.clamp(lo, hi);
        }
    };
    let mut x = x0.to_vec();
    clamp(&mut x);
    let mut g = vec![0.0; n];
    let mut fx = f.value(&x);
    if fx.is_finite() {
        f.gradient(&mut g);
    }
    let mut evals = 1;
    if !fx.is_finite() || g.iter().any(|v| !v.is_finite()) {
        return Err(LearnError::OptimisationFailed {
            starts: 1,
            reason: format!("objective is {fx} at the start point {x:?}"),
        });
    }
    // Curvature pairs, oldest first, with ρ = 1 / sᵀy.
    let mut s_mem: Vec<Vec<f64>> = Vec::with_capacity(p.memory);
    let mut y_mem: Vec<Vec<f64>> = Vec::with_capacity(p.memory);
    let mut rho: Vec<f64> = Vec::with_capacity(p.memory);
    let mut alpha = vec![0.0; p.memory];
    let (mut d, mut pg) = (vec![0.0; n], vec![0.0; n]);
    let (mut x_new, mut g_new) = (vec![0.0; n], vec![0.0; n]);
    let (mut x_try, mut g_try) = (vec![0.0; n], vec![0.0; n]);
    let mut active = vec![false; n];
    let mut iterations = 0;

    let termination = loop {
        // Projected gradient; a variable on a bound with the gradient pointing out is active.
        for i in 0..n {
            let (lo, hi) = bounds[i];
            active[i] = (x[i] <= lo && g[i] > 0.0) || (x[i] >= hi && g[i] < 0.0) || lo == hi;
            pg[i] = if active[i] { 0.0 } else { g[i] };
        }
        if pg.iter().fold(0.0f64, |m, v| m.max(v.abs())) <= p.grad_tol {
            break Termination::Gradient;
        }
        if iterations >= p.max_iter {
            break Termination::MaxIterations;
        }
        if evals >= p.max_evals {
            break Termination::MaxEvaluations;
        }
        iterations += 1;

        // Two-loop recursion on the projected gradient: d = -H pg.
        d.copy_from_slice(&pg);
        let m = s_mem.len();
        for k in (0..m).rev() {
            alpha[k] = rho[k] * dot(&s_mem[k], &d);
            axpy(-alpha[k], &y_mem[k], &mut d);
        }
        let gamma = if m > 0 {
            dot(&s_mem[m - 1], &y_mem[m - 1]) / dot(&y_mem[m - 1], &y_mem[m - 1])
        } else {
            // First step: unit length in the largest gradient component, so that the first trial
            // point stays within a sensible distance in log space.
            1.0 / pg.iter().fold(0.0f64, |a, v| a.max(v.abs())).max(1.0)
        };
        d.iter_mut().for_each(|v| *v *= gamma);
        for k in 0..m {
            let beta = rho[k] * dot(&y_mem[k], &d);
            axpy(alpha[k] - beta, &s_mem[k], &mut d);
        }
        for i in 0..n {
            d[i] = if active[i] { 0.0 } else { -d[i] };
        }
        let mut slope = dot(&g, &d);
        if slope.is_nan() || slope >= 0.0 {
            // Not a descent direction once projected: forget the curvature and go downhill.
            s_mem.clear();
            y_mem.clear();
            rho.clear();
            let scale = 1.0 / pg.iter().fold(0.0f64, |a, v| a.max(v.abs())).max(1.0);
            for i in 0..n {
                d[i] = -pg[i] * scale;
            }
            slope = dot(&g, &d);
        }

        // Backtracking along the projected path.
        let mut t = 1.0;
        let mut accepted = None;
        for _ in 0..p.max_backtracks {
            for i in 0..n {
                x_new[i] = x[i] + t * d[i];
            }
            clamp(&mut x_new);
            let f_new = f.value(&x_new);
            evals += 1;
            // Decrease predicted along the projected step, not the raw one.
            let pred: f64 = (0..n).map(|i| g[i] * (x_new[i] - x[i])).sum();
            let mut finite = f_new.is_finite();
            if finite && f_new <= fx + p.armijo * pred.min(0.0) {
                f.gradient(&mut g_new);
                if g_new.iter().all(|v| v.is_finite()) {
                    accepted = Some(f_new);
                    break;
                }
                finite = false;
            }
            if evals >= p.max_evals {
                break;
            }
            // Minimiser of the quadratic through f(0), f'(0) and f(t), kept in [0.1 t, 0.5 t].
            let t_next = if finite {
                let denom = 2.0 * (f_new - fx - slope * t);
                if denom > 0.0 {
                    -slope * t * t / denom
                } else {
                    0.5 * t
                }
            } else {
                0.25 * t
            };
            t = t_next.clamp(0.1 * t, 0.5 * t);
        }
        let Some(mut f_new) = accepted else {
            break if evals >= p.max_evals {
                Termination::MaxEvaluations
            } else {
                Termination::LineSearch
            };
        };
        // Expansion: a full step that was accepted while the slope along d is still nearly as
        // steep as at the start (the curvature condition of Wolfe fails) was too short, as on
        // the plateaus of a likelihood far from its optimum; doubling t then saves iterations.
        if t == 1.0 {
            let mut expansions = 0;
            while expansions < p.max_expansions
                && evals < p.max_evals
                && dot(&g_new, &d) < p.curvature * slope
            {
                let t_try = 2.0 * t;
                for i in 0..n {
                    x_try[i] = x[i] + t_try * d[i];
                }
                clamp(&mut x_try);
                if x_try == x_new {
                    break; // every moving variable is on a bound
                }
                let f_try = f.value(&x_try);
                evals += 1;
                let pred: f64 = (0..n).map(|i| g[i] * (x_try[i] - x[i])).sum();
                if !(f_try.is_finite() && f_try < f_new && f_try <= fx + p.armijo * pred.min(0.0)) {
                    break;
                }
                f.gradient(&mut g_try);
                if !g_try.iter().all(|v| v.is_finite()) {
                    break;
                }
                std::mem::swap(&mut x_new, &mut x_try);
                std::mem::swap(&mut g_new, &mut g_try);
                f_new = f_try;
                t = t_try;
                expansions += 1;
            }
        }

        // Curvature pair from the accepted step.
        let s: Vec<f64> = (0..n).map(|i| x_new[i] - x[i]).collect();
        let y: Vec<f64> = (0..n).map(|i| g_new[i] - g[i]).collect();
        let sy = dot(&s, &y);
        if sy > 1e-12 * dot(&y, &y).max(f64::MIN_POSITIVE) && sy > 0.0 {
            if s_mem.len() == p.memory {
                s_mem.remove(0);
                y_mem.remove(0);
                rho.remove(0);
            }
            s_mem.push(s);
            y_mem.push(y);
            rho.push(1.0 / sy);
        }
        let decrease = fx - f_new;
        x.copy_from_slice(&x_new);
        g.copy_from_slice(&g_new);
        let f_old = fx;
        fx = f_new;
        if decrease <= p.rel_tol * f_old.abs().max(f_new.abs()).max(1.0) {
            break Termination::RelativeDecrease;
        }
    };
    Ok(Minimum {
        x,
        value: fx,
        gradient: g,
        iterations,
        evaluations: evals,
        termination,
    })
}

fn dot(a: &[f64], b: &[f64]) -> f64 {
    a.iter().zip(b).map(|(x, y)| x * y).sum()
}

fn axpy(a: f64, x: &[f64], y: &mut [f64]) {
    for (yi, xi) in y.iter_mut().zip(x) {
        *yi += a * xi;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn rosenbrock(x: &[f64], g: &mut [f64]) -> f64 {
        let (a, b) = (x[0], x[1]);
        g[0] = -2.0 * (1.0 - a) - 400.0 * a * (b - a * a);
        g[1] = 200.0 * (b - a * a);
        (1.0 - a).powi(2) + 100.0 * (b - a * a).powi(2)
    }

    fn tight() -> ValidLbfgsParams {
        LbfgsParams {
            grad_tol: 1e-10,
            rel_tol: 0.0,
            max_iter: 1000,
            max_evals: 5000,
            ..Default::default()
        }
        .check()
        .unwrap()
    }

    #[test]
    fn minimises_rosenbrock() {
        let inf = f64::INFINITY;
        let m = minimize(
            &tight(),
            Eager::new(rosenbrock),
            &[-1.2, 1.0],
            &[(-inf, inf); 2],
        )
        .unwrap();
        assert!(
            (m.x[0] - 1.0).abs() < 1e-6 && (m.x[1] - 1.0).abs() < 1e-6,
            "{m:?}"
        );
        assert!(m.value < 1e-12);
        assert_eq!(m.termination, Termination::Gradient);
        // A well-behaved L-BFGS needs a few dozen iterations here, not hundreds.
        assert!(m.iterations < 100, "{} iterations", m.iterations);
    }

    /// Rosenbrock's function, counting what it is asked.
    #[derive(Default)]
    struct Counting {
        values: usize,
        gradients: usize,
        at: Vec<f64>,
    }

    impl Objective for Counting {
        fn value(&mut self, x: &[f64]) -> f64 {
            self.values += 1;
            self.at = x.to_vec();
            rosenbrock(x, &mut [0.0; 2])
        }

        fn gradient(&mut self, g: &mut [f64]) {
            self.gradients += 1;
            rosenbrock(&self.at, g);
        }
    }

    #[test]
    fn asks_the_gradient_only_where_it_keeps_the_point() {
        let inf = f64::INFINITY;
        let bounds = [(-inf, inf); 2];
        let eager = minimize(&tight(), Eager::new(rosenbrock), &[-1.2, 1.0], &bounds).unwrap();
        let mut counting = Counting::default();
        let lazy = minimize(&tight(), &mut counting, &[-1.2, 1.0], &bounds).unwrap();
        // The same path, bit for bit: the gradients it skipped were never used.
        assert_eq!(lazy, eager);
        assert_eq!(counting.values, lazy.evaluations);
        // One gradient at the start and one per iteration (more where a step was expanded),
        // none at the trial points the line search stepped back from.
        assert!(
            counting.gradients > lazy.iterations,
            "{}",
            counting.gradients
        );
        assert!(
            counting.gradients < counting.values,
            "{} gradients for {} values",
            counting.gradients,
            counting.values
        );
    }

    #[test]
    fn minimises_rosenbrock_in_higher_dimension() {
        // The chained Rosenbrock function in 6 variables; minimum at all ones.
        let f = |x: &[f64], g: &mut [f64]| {
            g.fill(0.0);
            let mut v = 0.0;
            for i in 0..x.len() - 1 {
                let (a, b) = (x[i], x[i + 1]);
                v += (1.0 - a).powi(2) + 100.0 * (b - a * a).powi(2);
                g[i] += -2.0 * (1.0 - a) - 400.0 * a * (b - a * a);
                g[i + 1] += 200.0 * (b - a * a);
            }
            v
        };
        let inf = f64::INFINITY;
        let m = minimize(
            &tight(),
            Eager::new(f),
            &[-1.0, 1.2, -0.5, 0.8, 1.5, 0.0],
            &[(-inf, inf); 6],
        )
        .unwrap();
        for v in &m.x {
            assert!((v - 1.0).abs() < 1e-6, "{m:?}");
        }
    }

    #[test]
    fn respects_bounds() {
        // Unconstrained minimum at (3, -2), outside the box [0, 1] x [-1, 5].
        let f = |x: &[f64], g: &mut [f64]| {
            g[0] = 2.0 * (x[0] - 3.0);
            g[1] = 2.0 * (x[1] + 2.0);
            (x[0] - 3.0).powi(2) + (x[1] + 2.0).powi(2)
        };
        let m = minimize(
            &tight(),
            Eager::new(f),
            &[0.5, 4.0],
            &[(0.0, 1.0), (-1.0, 5.0)],
        )
        .unwrap();
        assert_eq!(m.x, vec![1.0, -1.0]);
        assert_eq!(m.termination, Termination::Gradient);
    }

    #[test]
    fn steps_back_from_undefined_regions() {
        // f is undefined (NaN) for x > 2; minimum of (x - 1)² at 1, start near the edge.
        let f = |x: &[f64], g: &mut [f64]| {
            if x[0] > 2.0 {
                return f64::NAN;
            }
            g[0] = 2.0 * (x[0] - 1.0) * 50.0;
            50.0 * (x[0] - 1.0).powi(2)
        };
        let inf = f64::INFINITY;
        let m = minimize(&tight(), Eager::new(f), &[-3.0], &[(-inf, inf)]).unwrap();
        assert!((m.x[0] - 1.0).abs() < 1e-8, "{m:?}");
    }

    #[test]
    fn undefined_start_is_an_error_and_params_are_checked() {
        let f = |_: &[f64], _: &mut [f64]| f64::NAN;
        assert!(minimize(&tight(), Eager::new(f), &[0.0], &[(-1.0, 1.0)]).is_err());
        let bad = LbfgsParams {
            memory: 0,
            ..Default::default()
        };
        assert!(matches!(
            bad.check(),
            Err(LearnError::InvalidParameter(e)) if e.field == "lbfgs.memory"
        ));
    }
}
