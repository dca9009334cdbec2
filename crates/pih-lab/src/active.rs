//! Active collection (`pih collect --active`): instead of drawing every misalignment at random,
//! each batch of episodes is placed where the models fitted on the episodes before it are least
//! sure, so that fewer attempts teach the models as much.
//!
//! The models map a signature to a misalignment, but a misalignment has to be chosen before its
//! signature exists. So each batch, on the settled episodes so far:
//!
//! 1. the **inverse models** are fitted as `pih train` fits them (GP classifiers of sign(ex) and
//!    sign(ey), GP regressors of ex and ey, full wrench, standardised, `restarts` restarts);
//! 2. a **forward surrogate** is fitted: one GP regressor per wrench component on (ex, ey), the
//!    signature a misalignment would give;
//! 3. a GP classifier on (ex, ey) of whether an episode gave a settled signature at all (a peg
//!    that goes in, near the hole's axis, gives none; such an episode teaches nothing);
//! 4. a fresh seeded **pool** of candidate misalignments (uniform in the collection's range) is
//!    scored. For candidate c with predicted signature ŝ(c), three parts, each divided by its
//!    mean over the pool: the inverse regressors' expected squared error (μ(ŝ) − c)² + σ²(ŝ)
//!    over both axes (mm²); the classifiers' chance of the wrong sign, P(sign ≠ sign(c) | ŝ),
//!    over both axes; and the surrogate's own predictive variance, each component over its
//!    spread in the episodes (where the signature itself is unknown). The first two are known
//!    because c is: they ask where the current models would get a new attempt wrong, not only
//!    where they are unsure. The score is their mean (1 on average over the pool);
//! 5. the batch is picked one candidate at a time, each time the one with the largest
//!    √min(score, 4) · P(settled | c) × the distance to the nearest episode already run or
//!    already picked. With equal scores this is the farthest-point (maximin) design, which
//!    fills the range more evenly than random draws; the score moves points towards where the
//!    models are unsure; the cap and the root keep the few attempts no model here learns (a peg
//!    caught on the chamfer just outside the insertion disk) from taking every batch, and the
//!    distance keeps a batch from piling up at one place, so that it runs in parallel like any
//!    collection's episodes.
//!
//! The first batch, and any batch before the models can be fitted (fewer than 8 settled
//! episodes or one sign only), takes the episodes' own random draws, as a random collection
//! does. Every episode keeps its own sensor-noise stream (seed, index), the fits are
//! deterministic for any thread count, and the choices depend on the episodes before them
//! only: the same seed and configuration give the same `active.json`, traces and
//! `signatures.csv` for any `--threads`, and the first k·B episodes of a longer active
//! collection are those of a shorter one. The chosen misalignments are written to
//! `active.json` before their batch runs; an interrupted collection resumes from the folder.

use std::path::Path;
use std::time::Instant;

use pih_core::params::ensure;
use pih_core::{InvalidParameter, Valid, Validate};
use pih_learn::features::FeatureSet;
use pih_learn::gpc::GpcParams;
use pih_learn::gpr::GprParams;
use pih_learn::kernel::KernelKind;
use pih_learn::scaling::Scaling;
use pih_learn::search::SearchParams;
use pih_learn::{LearnError, Matrix};
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rayon::prelude::*;

use crate::cell::CellChoice;
use crate::collect::{CollectParams, CollectReport, Prepared};
use crate::error::LabError;
use crate::formats::folder::{self, ACTIVE_SCHEMA_VERSION, ActivePlan, ActivePoint, Plans};
use crate::formats::trace::TraceHeader;
use crate::progress::{Progress, TaskKind};
use crate::train;

pub use crate::formats::folder::ActiveSpec;

/// Default episodes per batch.
pub const DEFAULT_BATCH: u64 = 25;
/// Default candidates scored per batch.
pub const DEFAULT_POOL: u64 = 2000;
/// Default restarts of the acquisition's hyper-parameter searches.
pub const DEFAULT_RESTARTS: u64 = 1;
/// Fewest settled episodes the acquisition fits its models on; before that, random draws.
pub const MIN_SETTLED: usize = 8;
/// Largest score a candidate's weight counts (the pool's mean score is 1).
pub const MAX_SCORE: f64 = 4.0;

/// Keeps the candidate pools' random streams apart from the episodes'.
const POOL_SALT: u64 = 0x4143_5449_5645; // "ACTIVE"

impl Default for ActiveSpec {
    fn default() -> Self {
        Self {
            batch: DEFAULT_BATCH,
            pool: DEFAULT_POOL,
            restarts: DEFAULT_RESTARTS,
        }
    }
}

impl Validate for ActiveSpec {
    fn validate(&self) -> Result<(), InvalidParameter> {
        ensure(
            (2..=1000).contains(&self.batch),
            "batch",
            self.batch,
            "2 to 1000 episodes",
        )?;
        ensure(
            (100..=100_000).contains(&self.pool),
            "pool",
            self.pool,
            "100 to 100000 candidates",
        )?;
        ensure(self.restarts <= 10, "restarts", self.restarts, "0 to 10")
    }
}

/// What an active collection did.
#[derive(Debug, Clone)]
pub struct ActiveReport {
    /// What any collection reports.
    pub collect: CollectReport,
    /// Batches of the collection.
    pub batches: u64,
    /// Batches chosen by this call (the others were in `active.json` already).
    pub chosen: u64,
    /// Wall time of choosing them (the fits and the scoring), s.
    pub choose_time_s: f64,
}

/// Runs (or continues) the active collection `params` on the simulated test bed in `out`,
/// choosing its misalignments as `spec` says (module docs). A sharded one is refused: each
/// batch needs every episode before it.
pub fn collect_active(
    params: &Valid<CollectParams>,
    spec: &Valid<ActiveSpec>,
    out: &Path,
    progress: &dyn Progress,
) -> Result<ActiveReport, LabError> {
    if let Some(s) = params.shard {
        return Err(InvalidParameter::new(
            "shard",
            format!("{}/{}", s.index, s.count),
            "none with an active collection: each batch is chosen from all the episodes before it",
        )
        .into());
    }
    let started = Instant::now();
    let run = Prepared::new(params, &CellChoice::Simulated, Some(**spec))?;
    let identity = &run.identity;
    let dir = out;
    folder::open(dir, identity)?;
    let mut points = folder::read_active(dir, identity)?
        .map(|p| p.points)
        .unwrap_or_default();
    let (n, b) = (identity.episodes, spec.batch);
    let batches = n.div_ceil(b);
    let task = progress.task(TaskKind::Episodes, Some(n), 0);
    let attempt = run.attempt(dir);
    let mut headers: Vec<TraceHeader> = Vec::with_capacity(n as usize);
    let (mut resumed, mut ran, mut replaced, mut chosen) = (0, 0, 0, 0);
    let (mut run_time_s, mut choose_time_s) = (0.0, 0.0);
    for k in 0..batches {
        let range = k * b..((k + 1) * b).min(n);
        if (points.len() as u64) < range.end {
            // A file cut inside a batch is chosen again from its start (the same choice).
            points.truncate(range.start as usize);
            let t = Instant::now();
            task.message(&format!("choosing batch {} of {batches}", k + 1));
            let batch = run
                .pool
                .install(|| choose(identity, spec, k, range.clone(), &headers))?;
            choose_time_s += t.elapsed().as_secs_f64();
            points.extend(batch);
            chosen += 1;
            let plan = ActivePlan {
                schema_version: ACTIVE_SCHEMA_VERSION,
                run: identity.hash(),
                points: points.clone(),
            };
            folder::write_active(dir, &plan)?;
        }
        let plans = Plans::chosen(&points);
        let scan = run.scan(dir, &plans, range);
        resumed += scan.headers.len() as u64;
        replaced += scan.replaced;
        ran += scan.todo.len();
        task.advance(scan.headers.len() as u64);
        task.message(&format!("running batch {} of {batches}", k + 1));
        let t = Instant::now();
        let new = run.run_simulated(&attempt, &plans, &scan.todo, &*task)?;
        run_time_s += t.elapsed().as_secs_f64();
        headers.extend(scan.headers);
        headers.extend(new);
        headers.sort_by_key(|h| h.episode);
    }
    drop(task);
    let wall_time_s = started.elapsed().as_secs_f64();
    let threads = Some(run.pool.current_num_threads());
    let meta = folder::finish(dir, identity, &headers, resumed, wall_time_s, threads)?;
    Ok(ActiveReport {
        collect: CollectReport {
            meta,
            slice: 0..n,
            ran,
            replaced,
            run_time_s,
            median_converged_s: folder::median_converged(&headers),
            dir: dir.to_path_buf(),
        },
        batches,
        chosen,
        choose_time_s,
    })
}

/// Whether an episode gave a signature the models learn from.
fn settled(h: &TraceHeader) -> bool {
    let w = [h.fx_n, h.fy_n, h.fz_n, h.mx_nm, h.my_nm, h.mz_nm];
    h.converged && !h.inserted && w.iter().all(|v| v.is_finite())
}

/// The episodes `range` (batch `k`) of the active collection `identity`, chosen from the
/// finished episodes `done` (all those before the batch).
fn choose(
    identity: &folder::RunIdentity,
    spec: &ActiveSpec,
    k: u64,
    range: std::ops::Range<u64>,
    done: &[TraceHeader],
) -> Result<Vec<ActivePoint>, LabError> {
    let random = || {
        range
            .clone()
            .map(|i| {
                let [ex_mm, ey_mm] = folder::planned_mm(&identity.plan(i));
                ActivePoint {
                    episode: i,
                    batch: k,
                    ex_mm,
                    ey_mm,
                    score: None,
                }
            })
            .collect()
    };
    let used: Vec<&TraceHeader> = done.iter().filter(|h| settled(h)).collect();
    let both_signs = |f: fn(&TraceHeader) -> f64| {
        used.iter().any(|h| f(h) > 0.0) && used.iter().any(|h| f(h) <= 0.0)
    };
    if k == 0 || used.len() < MIN_SETTLED || !both_signs(|h| h.ex_mm) || !both_signs(|h| h.ey_mm) {
        return Ok(random());
    }
    let fail = |e: LearnError| LabError::failed(format!("choosing active batch {k}"), e);
    let seed = identity.seed.wrapping_add(k);
    let search = SearchParams {
        n_restarts: spec.restarts as usize,
        seed,
        ..SearchParams::default()
    };

    // The inverse models, as `pih train` fits them.
    let rows: Vec<[f64; 6]> = used
        .iter()
        .map(|h| [h.fx_n, h.fy_n, h.fz_n, h.mx_nm, h.my_nm, h.mz_nm])
        .collect();
    let x = Matrix::from_rows(&rows).map_err(fail)?;
    let ex_m: Vec<f64> = used.iter().map(|h| h.ex_mm * 1e-3).collect();
    let ey_m: Vec<f64> = used.iter().map(|h| h.ey_mm * 1e-3).collect();
    // One length scale per feature, the shape `pih train` picks on such data, so that the
    // uncertainty the batch is placed by is the final model's kind of uncertainty.
    let p = train::model_params(
        FeatureSet::Full,
        KernelKind::Ard,
        Scaling::Standard,
        seed,
        spec.restarts,
    );
    let inverse = p
        .check()
        .map_err(fail)?
        .fit(&x, &ex_m, &ey_m)
        .map_err(fail)?;

    // The forward surrogate: misalignment (mm) → each wrench component.
    let e_used: Vec<[f64; 2]> = used.iter().map(|h| [h.ex_mm, h.ey_mm]).collect();
    let e_used = Matrix::from_rows(&e_used).map_err(fail)?;
    let gpr = GprParams {
        scaling: Scaling::Standard,
        search: search.clone(),
        ..GprParams::default()
    }
    .check()
    .map_err(fail)?;
    let forward = (0..6)
        .into_par_iter()
        .map(|j| {
            let y: Vec<f64> = rows.iter().map(|r| r[j]).collect();
            gpr.fit(&e_used, &y)
        })
        .collect::<Result<Vec<_>, _>>()
        .map_err(fail)?;

    // Which misalignments give a settled signature at all.
    let labels: Vec<bool> = done.iter().map(settled).collect();
    let e_done: Vec<[f64; 2]> = done.iter().map(|h| [h.ex_mm, h.ey_mm]).collect();
    let useful = if labels.iter().all(|&l| l) {
        None
    } else {
        let gpc = GpcParams {
            scaling: Scaling::Standard,
            search: SearchParams {
                seed: seed.wrapping_add(2),
                ..search
            },
            ..GpcParams::default()
        };
        let m = Matrix::from_rows(&e_done).map_err(fail)?;
        Some(gpc.check().map_err(fail)?.fit(&m, &labels).map_err(fail)?)
    };

    // The candidates, their predicted signatures, and what the models would make of them.
    let [rx, ry] = identity.range_mm;
    let mut rng = ChaCha8Rng::seed_from_u64(identity.seed ^ POOL_SALT);
    rng.set_stream(k);
    let pool: Vec<[f64; 2]> = (0..spec.pool)
        .map(|_| {
            let ex = rng.random_range(-1.0..=1.0) * rx;
            let ey = rng.random_range(-1.0..=1.0) * ry;
            [ex, ey]
        })
        .collect();
    let c = Matrix::from_rows(&pool).map_err(fail)?;
    let forecast = forward
        .par_iter()
        .map(|m| m.predict(&c))
        .collect::<Result<Vec<_>, _>>()
        .map_err(fail)?;
    let s: Vec<[f64; 6]> = (0..pool.len())
        .map(|i| std::array::from_fn(|j| forecast[j].mean[i]))
        .collect();
    let predicted = inverse
        .predict(&Matrix::from_rows(&s).map_err(fail)?)
        .map_err(fail)?;
    let p_useful = match &useful {
        None => vec![1.0; pool.len()],
        Some(m) => m.predict_proba(&c).map_err(fail)?,
    };
    // The spread of each wrench component over the episodes: the forecast's uncertainty in
    // those units.
    let spread: Vec<f64> = (0..6)
        .map(|j| {
            let m = rows.iter().map(|r| r[j]).sum::<f64>() / rows.len() as f64;
            let v = rows.iter().map(|r| (r[j] - m).powi(2)).sum::<f64>() / rows.len() as f64;
            v.max(1e-12)
        })
        .collect();
    let (mut reg, mut cls, mut fwd) = (
        Vec::with_capacity(pool.len()),
        Vec::with_capacity(pool.len()),
        Vec::with_capacity(pool.len()),
    );
    for (i, (e, q)) in pool.iter().zip(&predicted).enumerate() {
        let mut r = 0.0;
        let mut w = 0.0;
        for (a, &ea) in e.iter().enumerate() {
            let (mu, sd) = (q.mean_m[a] * 1e3, q.std_m[a] * 1e3);
            r += (mu - ea).powi(2) + sd * sd;
            w += if ea > 0.0 {
                1.0 - q.p_positive[a]
            } else {
                q.p_positive[a]
            };
        }
        reg.push(r);
        cls.push(w);
        fwd.push(
            (0..6)
                .map(|j| forecast[j].latent_variance[i] / spread[j])
                .sum::<f64>(),
        );
    }
    let mean = |v: &[f64]| v.iter().sum::<f64>() / v.len() as f64;
    let (mr, mc, mf) = (mean(&reg), mean(&cls), mean(&fwd));
    let part = |v: f64, m: f64| if m > 0.0 && m.is_finite() { v / m } else { 0.0 };
    let score: Vec<f64> = (0..pool.len())
        .map(|i| {
            let v = (part(reg[i], mr) + part(cls[i], mc) + part(fwd[i], mf)) / 3.0;
            if v.is_finite() { v } else { 0.0 }
        })
        .collect();
    // The weight of a candidate: its score (mean 1 over the pool), capped so that a few
    // candidates the models cannot learn (a peg caught on the chamfer) do not take every batch,
    // square-rooted to temper it against the distance, times its chance of a settled signature.
    let weight: Vec<f64> = (0..pool.len())
        .map(|i| score[i].min(MAX_SCORE).sqrt() * p_useful[i])
        .collect();
    let picked = pick(&pool, &weight, &e_done, (range.end - range.start) as usize);
    Ok(picked
        .into_iter()
        .zip(range)
        .map(|(j, i)| ActivePoint {
            episode: i,
            batch: k,
            ex_mm: pool[j][0],
            ey_mm: pool[j][1],
            score: Some(score[j]),
        })
        .collect())
}

/// Indices of `count` candidates of `pool`, picked one at a time: each time the one with the
/// largest `weight` × distance to the nearest of the points `existing` and those picked before
/// it (ties by index). With equal weights this is the farthest-point (maximin) design, which
/// fills the range more evenly than random draws; the weights move the points towards where
/// the models are unsure, and the distance keeps a batch from piling up at one place.
fn pick(pool: &[[f64; 2]], weight: &[f64], existing: &[[f64; 2]], count: usize) -> Vec<usize> {
    let d2 = |a: &[f64; 2], b: &[f64; 2]| (a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2);
    let mut nearest: Vec<f64> = pool
        .iter()
        .map(|c| {
            existing
                .iter()
                .map(|e| d2(e, c))
                .fold(f64::INFINITY, f64::min)
        })
        .collect();
    let mut picked: Vec<usize> = Vec::with_capacity(count);
    while picked.len() < count.min(pool.len()) {
        let value = |j: usize| {
            let d = nearest[j].sqrt();
            // Nothing to keep a distance from yet: the weight alone.
            let d = if d.is_finite() { d } else { 1.0 };
            let v = weight[j] * d;
            if picked.contains(&j) || !v.is_finite() {
                f64::NEG_INFINITY
            } else {
                v
            }
        };
        let best = (0..pool.len())
            .map(|j| (j, value(j)))
            .fold((usize::MAX, f64::NEG_INFINITY), |b, (j, v)| {
                if v > b.1 || b.0 == usize::MAX {
                    (j, v)
                } else {
                    b
                }
            })
            .0;
        picked.push(best);
        let c = pool[best];
        for (j, n) in nearest.iter_mut().enumerate() {
            *n = n.min(d2(&pool[j], &c));
        }
    }
    picked
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn picks_weigh_the_score_against_the_distance() {
        let pool = [[0.0, 0.0], [0.1, 0.0], [2.0, 0.0], [0.0, 2.0], [1.0, 1.0]];
        let weight = [5.0, 4.0, 1.0, 2.0, 0.5];
        // The heaviest first; then the next one far enough: the second heaviest sits next to
        // the first (4 × 0.1), the third heaviest 2 away (2 × 2).
        assert_eq!(pick(&pool, &weight, &[], 2), vec![0, 3]);
        // An episode already at the heaviest candidate pushes the choice away.
        assert_eq!(pick(&pool, &weight, &[[0.0, 0.0]], 1), vec![3]);
        // Equal weights: the farthest point from what is there.
        assert_eq!(pick(&pool, &[1.0; 5], &[[0.0, 0.0]], 1), vec![2]);
        // Every candidate once.
        let mut all = pick(&pool, &weight, &[], 9);
        all.sort_unstable();
        assert_eq!(all, vec![0, 1, 2, 3, 4]);
    }

    #[test]
    fn active_parameters_are_bounded() {
        assert!(ActiveSpec::default().check().is_ok());
        let bad = ActiveSpec {
            batch: 1,
            ..ActiveSpec::default()
        };
        assert!(bad.check().unwrap_err().to_string().contains("batch"));
    }
}
