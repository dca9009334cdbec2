//! The two searches of a design over one controller's box ([`SearchSpace`]): a full grid (the
//! baseline) and Bayesian optimisation with a constraint (the method).
//!
//! The Bayesian optimisation models, over the unit cube, ln of the objective (time per
//! successful insertion, s) and ln of the peak force (N) with two Gaussian processes
//! (`pih_learn::GprModel`, RBF with one length scale per axis, hyper-parameters by maximum
//! marginal likelihood), and evaluates next the candidate with the largest expected improvement
//! times probability that the peak stays below the limit ([`super::acquisition`]), among
//! [`POOL`] random candidates of the cube and [`LOCAL`] near the best feasible point so far. It
//! starts from a Latin hypercube of [`initial_points`] points. Every random draw comes from
//! ChaCha8 streams of the design's seed, so a search repeats exactly.

use pih_learn::gpr::{GprModel, GprParams};
use pih_learn::kernel::{Interval, Rbf};
use pih_learn::matrix::Matrix;
use pih_learn::search::SearchParams;
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;

use super::acquisition::constrained_ei;
use super::evaluate::{Bench, Evaluation, evaluate};
use super::space::{DIM, SearchSpace};
use crate::error::LabError;
use crate::progress::Task;

/// Random candidates of the whole cube scored per step.
pub const POOL: usize = 2000;
/// Random candidates near the best feasible point scored per step (within ±[`LOCAL_WIDTH`]).
pub const LOCAL: usize = 500;
/// Half-width of the local candidates' box, unit-cube units.
pub const LOCAL_WIDTH: f64 = 0.08;

/// Points of the initial Latin hypercube for a budget of `budget` evaluations: 2·DIM + 2, at
/// most half the budget, at least 2 (or the budget).
pub fn initial_points(budget: usize) -> usize {
    (2 * DIM + 2).min(budget / 2).max(2).min(budget)
}

/// The grid of `per_axis` points on each axis (the box's ends included; the middle for 1), in
/// the order it is evaluated: the last axis fastest.
pub fn grid_points(per_axis: usize) -> Vec<[f64; DIM]> {
    let at = |i: usize| {
        if per_axis <= 1 {
            0.5
        } else {
            i as f64 / (per_axis - 1) as f64
        }
    };
    let mut out = Vec::with_capacity(per_axis.pow(DIM as u32));
    for a in 0..per_axis {
        for b in 0..per_axis {
            for c in 0..per_axis {
                out.push([at(a), at(b), at(c)]);
            }
        }
    }
    out
}

/// Evaluates the grid of `per_axis` points per axis of `space`, each on attempts
/// `0..attempts`.
pub fn grid(
    bench: &Bench,
    space: &SearchSpace,
    per_axis: usize,
    attempts: u64,
    task: &dyn Task,
) -> Result<Vec<Evaluation>, LabError> {
    grid_points(per_axis)
        .into_iter()
        .map(|u| evaluate(bench, &space.point(u), 0..attempts, task))
        .collect()
}

/// How many of `evals` (in order) a search needed before one was feasible with an objective
/// within `target` (s); None if none was.
pub fn evaluations_to(evals: &[Evaluation], target: f64) -> Option<usize> {
    evals
        .iter()
        .position(|e| e.feasible && e.objective() <= target)
        .map(|i| i + 1)
}

/// The best (smallest) objective of the feasible evaluations, s.
pub fn best_feasible(evals: &[Evaluation]) -> Option<f64> {
    evals
        .iter()
        .filter(|e| e.feasible)
        .map(Evaluation::objective)
        .min_by(f64::total_cmp)
}

/// A Latin hypercube of `n` points from `rng`.
fn latin_hypercube(n: usize, rng: &mut ChaCha8Rng) -> Vec<[f64; DIM]> {
    let mut columns: Vec<Vec<f64>> = (0..DIM)
        .map(|_| {
            let mut cells: Vec<usize> = (0..n).collect();
            // Fisher-Yates, from the stream.
            for i in (1..n).rev() {
                let j = rng.random_range(0..=i);
                cells.swap(i, j);
            }
            cells
                .into_iter()
                .map(|c| (c as f64 + rng.random::<f64>()) / n as f64)
                .collect()
        })
        .collect();
    (0..n)
        .map(|i| std::array::from_fn(|d| std::mem::take(&mut columns[d][i])))
        .collect()
}

/// The Gaussian process of one modelled quantity over the evaluated points.
fn fit(x: &Matrix, y: &[f64], seed: u64) -> Option<GprModel> {
    let params = GprParams {
        kernel: Rbf::per_feature(1.0, vec![0.3; DIM]),
        noise_variance: 1e-2,
        noise_bounds: Interval::new(1e-6, 1.0),
        scaling: pih_learn::scaling::Scaling::None,
        search: SearchParams {
            seed,
            ..SearchParams::default()
        },
        ..GprParams::default()
    };
    params.check().ok()?.fit(x, y).ok()
}

/// ln of a positive quantity, kept finite (a peak of 0 N, an infinite one of a failed run).
fn log_clamped(v: f64) -> f64 {
    v.clamp(1e-3, 1e6).ln()
}

/// The next point of the Bayesian optimisation after `evals` (at `xs` in the cube), or None when
/// a model cannot be fitted (then the caller draws at random).
fn next_point(
    xs: &[[f64; DIM]],
    evals: &[Evaluation],
    max_force_n: f64,
    rng: &mut ChaCha8Rng,
    seed: u64,
) -> Option<[f64; DIM]> {
    let x = Matrix::from_rows(xs).ok()?;
    let y: Vec<f64> = evals.iter().map(|e| log_clamped(e.objective())).collect();
    // A point that could not run (validation refused it) counts as four times the limit: far
    // out, without the jump an infinite peak would put in the model.
    let c: Vec<f64> = evals
        .iter()
        .map(|e| log_clamped(e.peak_force_n.min(4.0 * max_force_n)))
        .collect();
    let objective = fit(&x, &y, seed)?;
    let constraint = fit(&x, &c, seed ^ 1)?;
    let best = evals
        .iter()
        .zip(xs)
        .filter(|(e, _)| e.feasible)
        .min_by(|a, b| a.0.objective().total_cmp(&b.0.objective()));
    let mut pool: Vec<[f64; DIM]> = (0..POOL)
        .map(|_| std::array::from_fn(|_| rng.random::<f64>()))
        .collect();
    if let Some((_, at)) = best {
        pool.extend((0..LOCAL).map(|_| {
            std::array::from_fn(|d| {
                (at[d] + (2.0 * rng.random::<f64>() - 1.0) * LOCAL_WIDTH).clamp(0.0, 1.0)
            })
        }));
    }
    let candidates = Matrix::from_rows(&pool).ok()?;
    let f = objective.predict(&candidates).ok()?;
    let g = constraint.predict(&candidates).ok()?;
    let best = best.map(|(e, _)| log_clamped(e.objective()));
    let limit = max_force_n.ln();
    let seen = |u: &[f64; DIM]| {
        xs.iter()
            .any(|x| x.iter().zip(u).all(|(a, b)| (a - b).abs() < 1e-6))
    };
    let mut chosen: Option<(f64, usize)> = None;
    for (i, u) in pool.iter().enumerate() {
        let a = constrained_ei(
            (f.mean[i], f.latent_variance[i].max(0.0).sqrt()),
            (g.mean[i], g.latent_variance[i].max(0.0).sqrt()),
            best,
            limit,
        );
        if a.is_finite() && !seen(u) && chosen.is_none_or(|(b, _)| a > b) {
            chosen = Some((a, i));
        }
    }
    chosen.map(|(_, i)| pool[i])
}

/// Constrained Bayesian optimisation of `space`: `budget` evaluations, each on attempts
/// `0..attempts`, keeping the peak force below `bench.max_force_n`. `seed` keys its draws.
pub fn bayes(
    bench: &Bench,
    space: &SearchSpace,
    budget: usize,
    attempts: u64,
    seed: u64,
    task: &dyn Task,
) -> Result<Vec<Evaluation>, LabError> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut xs = latin_hypercube(initial_points(budget), &mut rng);
    let mut evals: Vec<Evaluation> = xs
        .iter()
        .map(|u| evaluate(bench, &space.point(*u), 0..attempts, task))
        .collect::<Result<_, _>>()?;
    while evals.len() < budget {
        let step_seed = seed.wrapping_add(evals.len() as u64);
        let u = next_point(&xs, &evals, bench.max_force_n, &mut rng, step_seed)
            .unwrap_or_else(|| std::array::from_fn(|_| rng.random::<f64>()));
        evals.push(evaluate(bench, &space.point(u), 0..attempts, task)?);
        xs.push(u);
    }
    Ok(evals)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn grids_and_hypercubes_cover_the_cube() {
        let g = grid_points(3);
        assert_eq!(g.len(), 27);
        assert_eq!(g[0], [0.0; 3]);
        assert_eq!(g[26], [1.0; 3]);
        assert_eq!(grid_points(1), vec![[0.5; 3]]);
        let mut rng = ChaCha8Rng::seed_from_u64(1);
        let h = latin_hypercube(8, &mut rng);
        for d in 0..DIM {
            let mut cells: Vec<usize> = h.iter().map(|p| (p[d] * 8.0) as usize).collect();
            cells.sort_unstable();
            assert_eq!(cells, (0..8).collect::<Vec<_>>());
        }
        assert_eq!(initial_points(30), 8);
        assert_eq!(initial_points(6), 3);
        assert_eq!(initial_points(1), 1);
    }
}
