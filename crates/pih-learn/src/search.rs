//! Hyper-parameter search by restarted L-BFGS: one run from the given initial hyper-parameters,
//! one from each explicit start point, then `n_restarts` runs from seeded log-uniform draws within
//! the bounds; the best log marginal likelihood wins. Start points outside the bounds are clamped
//! into them.
//!
//! The start points are drawn up front from one ChaCha stream, the runs go in parallel (rayon),
//! each with its own state, and the winner is chosen by value and then by index, so the result is
//! the same for any number of threads.

use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use crate::error::LearnError;
use crate::lbfgs::{self, LbfgsParams, Termination, ValidLbfgsParams};

/// How hyper-parameters are chosen.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct SearchParams {
    /// Maximise the log marginal likelihood (true) or keep the initial hyper-parameters (false).
    pub optimise: bool,
    /// Number of extra runs from random start points, after the run from the initial values.
    pub n_restarts: usize,
    /// Extra start points, log-hyper-parameters in the model's order (e.g. the θ of a previous
    /// model of the same data, or another implementation's start points for a like-for-like
    /// comparison); run after the initial values and before the random ones.
    pub starts: Vec<Vec<f64>>,
    /// Seed of the start points.
    pub seed: u64,
    /// Settings of each L-BFGS run.
    pub lbfgs: LbfgsParams,
}

impl Default for SearchParams {
    /// Optimise, 2 restarts (3 runs), seed 0.
    fn default() -> Self {
        SearchParams {
            optimise: true,
            n_restarts: 2,
            starts: Vec::new(),
            seed: 0,
            lbfgs: LbfgsParams::default(),
        }
    }
}

/// Checked [`SearchParams`].
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct ValidSearchParams {
    pub(crate) optimise: bool,
    pub(crate) n_restarts: usize,
    pub(crate) starts: Vec<Vec<f64>>,
    pub(crate) seed: u64,
    pub(crate) lbfgs: ValidLbfgsParams,
}

impl SearchParams {
    pub(crate) fn check(&self) -> Result<ValidSearchParams, LearnError> {
        Ok(ValidSearchParams {
            optimise: self.optimise,
            n_restarts: self.n_restarts,
            starts: self.starts.clone(),
            seed: self.seed,
            lbfgs: self.lbfgs.check()?,
        })
    }
}

/// One L-BFGS run of the search.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RunReport {
    /// Log-hyper-parameters it started from.
    pub start: Vec<f64>,
    /// Log-hyper-parameters it ended at (empty if the run failed).
    pub end: Vec<f64>,
    /// Log marginal likelihood at the end (-∞ if the run failed).
    pub log_marginal_likelihood: f64,
    /// L-BFGS iterations.
    pub iterations: usize,
    /// Objective evaluations.
    pub evaluations: usize,
    /// Why it stopped (`None` if the objective was undefined at the start).
    pub termination: Option<Termination>,
}

/// All runs of a search and which one won.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SearchReport {
    /// The runs, the one from the initial hyper-parameters first.
    pub runs: Vec<RunReport>,
    /// Index of the winning run.
    pub best: usize,
}

impl SearchReport {
    /// Total objective evaluations over all runs.
    pub fn evaluations(&self) -> usize {
        self.runs.iter().map(|r| r.evaluations).sum()
    }
}

/// Runs the search. `make_objective` builds the per-run state; the objective it returns maps
/// θ to -log marginal likelihood (non-finite where undefined) and gives its gradient there.
pub(crate) fn multi_start<M, O>(
    params: &ValidSearchParams,
    initial: &[f64],
    bounds: &[(f64, f64)],
    make_objective: M,
) -> Result<(Vec<f64>, SearchReport), LearnError>
where
    M: Fn() -> O + Sync,
    O: lbfgs::Objective,
{
    if let Some(s) = params
        .starts
        .iter()
        .find(|s| s.len() != initial.len() || s.iter().any(|v| !v.is_finite()))
    {
        return Err(LearnError::param(
            "search.starts",
            format!("{s:?}"),
            "finite log-hyper-parameters, as many as the model has",
        ));
    }
    let mut starts = vec![initial.to_vec()];
    starts.extend(params.starts.iter().cloned());
    let mut rng = ChaCha8Rng::seed_from_u64(params.seed);
    for _ in 0..params.n_restarts {
        starts.push(
            bounds
                .iter()
                .map(|&(lo, hi)| {
                    if lo < hi {
                        rng.random_range(lo..hi)
                    } else {
                        lo
                    }
                })
                .collect(),
        );
    }
    let runs: Vec<RunReport> = starts
        .par_iter()
        .map(|start| {
            let objective = make_objective();
            match lbfgs::minimize(&params.lbfgs, objective, start, bounds) {
                Ok(m) => RunReport {
                    start: start.clone(),
                    end: m.x,
                    log_marginal_likelihood: -m.value,
                    iterations: m.iterations,
                    evaluations: m.evaluations,
                    termination: Some(m.termination),
                },
                Err(_) => RunReport {
                    start: start.clone(),
                    end: Vec::new(),
                    log_marginal_likelihood: f64::NEG_INFINITY,
                    iterations: 0,
                    evaluations: 1,
                    termination: None,
                },
            }
        })
        .collect();
    // Highest likelihood; the earliest run on a tie.
    let best = runs
        .iter()
        .enumerate()
        .filter(|(_, r)| r.log_marginal_likelihood.is_finite())
        .fold(None::<(usize, f64)>, |acc, (i, r)| match acc {
            Some((_, v)) if v >= r.log_marginal_likelihood => acc,
            _ => Some((i, r.log_marginal_likelihood)),
        });
    let Some((best, _)) = best else {
        return Err(LearnError::OptimisationFailed {
            starts: runs.len(),
            reason: "the log marginal likelihood is undefined at every start point".into(),
        });
    };
    let theta = runs[best].end.clone();
    Ok((theta, SearchReport { runs, best }))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn finds_global_minimum_among_restarts_deterministically() {
        // Two wells: a shallow one at -2 (the initial run falls in it), a deep one at 3.
        let make = || {
            lbfgs::Eager::new(|x: &[f64], g: &mut [f64]| {
                let (a, b) = ((x[0] + 2.0).powi(2), (x[0] - 3.0).powi(2));
                let v = -(-a).exp() - 2.0 * (-b).exp();
                g[0] = 2.0 * (x[0] + 2.0) * (-a).exp() + 4.0 * (x[0] - 3.0) * (-b).exp();
                v
            })
        };
        let params = SearchParams {
            n_restarts: 8,
            seed: 7,
            ..Default::default()
        }
        .check()
        .unwrap();
        let (t1, r1) = multi_start(&params, &[-2.2], &[(-5.0, 5.0)], make).unwrap();
        assert!((t1[0] - 3.0).abs() < 1e-3, "{r1:?}");
        assert!((r1.runs[0].end[0] + 2.0).abs() < 1e-3);
        let (t2, r2) = multi_start(&params, &[-2.2], &[(-5.0, 5.0)], make).unwrap();
        assert_eq!((t1, r1), (t2, r2));
        // An explicit start in the deep well is run second.
        let explicit = SearchParams {
            n_restarts: 0,
            starts: vec![vec![2.5]],
            ..Default::default()
        }
        .check()
        .unwrap();
        let (t3, r3) = multi_start(&explicit, &[-2.2], &[(-5.0, 5.0)], make).unwrap();
        assert_eq!((r3.runs.len(), r3.best), (2, 1));
        assert!((t3[0] - 3.0).abs() < 1e-3);
        let wrong = SearchParams {
            starts: vec![vec![1.0, 2.0]],
            ..Default::default()
        }
        .check()
        .unwrap();
        assert!(multi_start(&wrong, &[-2.2], &[(-5.0, 5.0)], make).is_err());
    }
}
