//! The learning curve of random against active collection (`pih learning-curve`): how the
//! held-out accuracy and RMSE of the misalignment models grow with the number of episodes
//! collected, when the misalignments are drawn at random (the paper's 1,200) and when each
//! batch is placed where the models are least sure ([`crate::active`]).
//!
//! Three collections in one folder, each an ordinary collection folder (resumable, readable by
//! `pih train`): `heldout/` (random, another seed: the fixed test set), `random/` and `active/`
//! (the same seed). For each size n, the models are fitted as `pih train` fits them on the
//! settled episodes among the first n of a collection (no split: all of them train) and scored
//! on every settled episode of `heldout/`. An active collection's first n episodes are what an
//! active collection of n would hold when n is a multiple of its batch (each batch depends on
//! the episodes before it only), so one collection gives the whole curve.

use std::path::{Path, PathBuf};
use std::time::Instant;

use pih_control::Accommodation;
use pih_core::params::ensure;
use pih_core::{InvalidParameter, Valid, Validate, files};
use pih_learn::features::FeatureSet;
use pih_sim::TestBedConfig;
use serde::Serialize;

use crate::active::{ActiveSpec, collect_active};
use crate::collect::{CollectParams, collect};
use crate::error::LabError;
use crate::figures::learning_curve::LearningCurveFigure;
use crate::figures::save_figure;
use crate::formats::signatures::{self, TrainingData};
use crate::progress::{Progress, TaskKind};
use crate::train::{self, KernelChoice, Scores};

/// Layout version of `curve.json`.
pub const SCHEMA_VERSION: u32 = 1;
/// The curve's summary.
pub const CURVE_JSON: &str = "curve.json";
/// The curve's table.
pub const CURVE_CSV: &str = "curve.csv";

/// What the learning curve runs.
#[derive(Debug, Clone, PartialEq)]
pub struct CurveParams {
    /// The test bed.
    pub config: Valid<TestBedConfig>,
    /// The accommodation controller of all three collections.
    pub controller: Accommodation,
    /// Seed of the random and the active collections (and of the fits).
    pub seed: u64,
    /// Seed of the held-out collection; must differ from `seed`.
    pub heldout_seed: u64,
    /// Episodes of the held-out collection.
    pub heldout: u64,
    /// Sizes at which the random collection is scored (its largest is its length).
    pub random_sizes: Vec<u64>,
    /// Sizes at which the active collection is scored (its largest is its length).
    pub active_sizes: Vec<u64>,
    /// How the active collection chooses.
    pub active: ActiveSpec,
    /// Half-widths of the misalignment ranges, mm (all three collections).
    pub range_mm: [f64; 2],
    /// Random restarts of each hyper-parameter search of the scored fits (`pih train
    /// --restarts`).
    pub restarts: u64,
    /// Worker threads (None: rayon's default). The results do not depend on it.
    pub threads: Option<usize>,
}

impl CurveParams {
    /// The sizes of `random_sizes` and `active_sizes` together would need a collection of
    /// more than this many episodes.
    const MAX_SIZE: u64 = 100_000;
}

impl Validate for CurveParams {
    fn validate(&self) -> Result<(), InvalidParameter> {
        ensure(
            self.seed != self.heldout_seed,
            "heldout_seed",
            self.heldout_seed,
            "a seed other than the collections' (the held-out episodes must be new ones)",
        )?;
        ensure(
            (10..=Self::MAX_SIZE).contains(&self.heldout),
            "heldout",
            self.heldout,
            "10 to 100000 episodes",
        )?;
        for (name, sizes) in [
            ("random_sizes", &self.random_sizes),
            ("active_sizes", &self.active_sizes),
        ] {
            let ok = !sizes.is_empty()
                && sizes.windows(2).all(|w| w[0] < w[1])
                && sizes.iter().all(|&n| (2..=Self::MAX_SIZE).contains(&n));
            let shown = sizes
                .iter()
                .map(u64::to_string)
                .collect::<Vec<_>>()
                .join(",");
            ensure(
                ok,
                name,
                shown,
                "increasing episode counts, each 2 to 100000, e.g. 25,50,100",
            )?;
        }
        ensure(self.restarts <= 50, "restarts", self.restarts, "0 to 50")?;
        self.active.validate()
    }
}

/// One point of the curve.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct CurvePoint {
    /// `random` or `active`.
    pub collection: &'static str,
    /// The first n episodes of the collection.
    pub episodes: u64,
    /// Of those, the settled ones the models were fitted on.
    pub rows: usize,
    /// Held-out scores; null where the models cannot be fitted (one sign only, too few rows).
    #[serde(flatten)]
    pub scores: Option<Scores>,
    /// Wall time of the fit and the scoring, s.
    pub fit_time_s: f64,
}

/// `curve.json`.
#[derive(Debug, Clone, Serialize)]
pub struct CurveReport {
    /// Layout version, [`SCHEMA_VERSION`].
    pub schema_version: u32,
    /// Version of the program that wrote it.
    pub program_version: &'static str,
    /// The controller.
    pub controller: &'static str,
    /// Seed of the random and the active collections.
    pub seed: u64,
    /// Seed of the held-out collection.
    pub heldout_seed: u64,
    /// Held-out episodes, and the settled ones scored.
    pub heldout_episodes: u64,
    /// Settled held-out episodes the scores are over.
    pub heldout_rows: usize,
    /// How the active collection chose.
    pub active: ActiveSpec,
    /// `pih train`'s features; the kernel and scaling are `pih train`'s default choice
    /// (`auto`) at every point.
    pub features: FeatureSet,
    /// The kernel choice of every fit: `auto`.
    pub kernel: KernelChoice,
    /// Restarts of the scored fits.
    pub restarts: u64,
    /// Every point, random first, by size.
    pub points: Vec<CurvePoint>,
    /// The random collection's largest size: the reference.
    pub reference_episodes: u64,
    /// The fewest active episodes whose four scores are all at least as good as the random
    /// reference's (accuracy ≥, RMSE ≤); null if none is.
    pub active_matches_reference_at: Option<u64>,
    /// Wall time of the active collection choosing its batches, s.
    pub choose_time_s: f64,
    /// Wall time of the three collections, s (including the choosing).
    pub collect_time_s: f64,
}

/// Runs the three collections in `out` (continuing any already there), scores the curve,
/// writes `curve.json`, `curve.csv` and `learning_curve.png/.svg`; returns the report and the
/// files written.
pub fn learning_curve(
    params: &Valid<CurveParams>,
    out: &Path,
    progress: &dyn Progress,
) -> Result<(CurveReport, Vec<PathBuf>), LabError> {
    let p = &**params;
    files::create_dir(out)?;
    let collection = |seed, episodes| {
        CollectParams {
            config: p.config,
            controller: p.controller,
            episodes,
            seed,
            range_mm: p.range_mm,
            full: false,
            shard: None,
            threads: p.threads,
        }
        .check()
    };
    let last = |v: &[u64]| v.last().copied().unwrap_or(0);
    let started = Instant::now();
    let stages = progress.task(TaskKind::Stages, Some(3), 0);
    stages.message("held-out collection");
    let heldout_dir = out.join("heldout");
    collect(
        &collection(p.heldout_seed, p.heldout)?,
        &heldout_dir,
        progress,
    )?;
    stages.advance(1);
    stages.message("random collection");
    let random_dir = out.join("random");
    collect(
        &collection(p.seed, last(&p.random_sizes))?,
        &random_dir,
        progress,
    )?;
    stages.advance(1);
    stages.message("active collection");
    let active_dir = out.join("active");
    let active = collect_active(
        &collection(p.seed, last(&p.active_sizes))?,
        &p.active.check()?,
        &active_dir,
        progress,
    )?;
    stages.advance(1);
    drop(stages);
    let collect_time_s = started.elapsed().as_secs_f64();

    let features = FeatureSet::Full;
    let heldout = signatures::read_training(&heldout_dir, features)?;
    let test_rows: Vec<usize> = (0..heldout.ex_m.len()).collect();
    let jobs: Vec<(&'static str, &Path, u64)> = p
        .random_sizes
        .iter()
        .map(|&n| ("random", random_dir.as_path(), n))
        .chain(
            p.active_sizes
                .iter()
                .map(|&n| ("active", active_dir.as_path(), n)),
        )
        .collect();
    let fits = progress.task(TaskKind::Items("fits"), Some(jobs.len() as u64), 0);
    let mut points = Vec::with_capacity(jobs.len());
    for (name, dir, n) in jobs {
        fits.message(&format!("{name}, {n} episodes"));
        points.push(point(p, name, dir, n, &heldout, &test_rows)?);
        fits.advance(1);
    }
    drop(fits);

    let reference_episodes = last(&p.random_sizes);
    let reference = points
        .iter()
        .find(|q| q.collection == "random" && q.episodes == reference_episodes)
        .and_then(|q| q.scores);
    let active_matches_reference_at = reference.and_then(|r| {
        points
            .iter()
            .filter(|q| q.collection == "active")
            .find(|q| {
                q.scores.is_some_and(|s| {
                    s.accuracy_x >= r.accuracy_x
                        && s.accuracy_y >= r.accuracy_y
                        && s.rmse_x_mm <= r.rmse_x_mm
                        && s.rmse_y_mm <= r.rmse_y_mm
                })
            })
            .map(|q| q.episodes)
    });
    let report = CurveReport {
        schema_version: SCHEMA_VERSION,
        program_version: env!("CARGO_PKG_VERSION"),
        controller: p.controller.as_str(),
        seed: p.seed,
        heldout_seed: p.heldout_seed,
        heldout_episodes: p.heldout,
        heldout_rows: test_rows.len(),
        active: p.active,
        features,
        kernel: KernelChoice::Auto,
        restarts: p.restarts,
        points,
        reference_episodes,
        active_matches_reference_at,
        choose_time_s: active.choose_time_s,
        collect_time_s,
    };
    let written = write(out, &report)?;
    Ok((report, written))
}

/// The models fitted on the first `n` episodes of the collection in `dir`, scored on `heldout`.
fn point(
    p: &CurveParams,
    name: &'static str,
    dir: &Path,
    n: u64,
    heldout: &TrainingData,
    test_rows: &[usize],
) -> Result<CurvePoint, LabError> {
    let t = Instant::now();
    let features = FeatureSet::Full;
    let data = signatures::read_training_first(dir, features, n as usize)?;
    let rows = data.ex_m.len();
    let signs = |v: &[f64]| v.iter().any(|&e| e > 0.0) && v.iter().any(|&e| e <= 0.0);
    let scores = if rows >= 2 && signs(&data.ex_m) && signs(&data.ey_m) {
        // As `pih train` fits by default.
        let fitter = train::Fitter::new(features, KernelChoice::Auto, None, p.seed, p.restarts);
        match fitter.fit(&data.features, &data.ex_m, &data.ey_m) {
            Ok((model, _)) => Some(train::score(&model, heldout, test_rows)?),
            Err(_) => None,
        }
    } else {
        None
    };
    Ok(CurvePoint {
        collection: name,
        episodes: n,
        rows,
        scores,
        fit_time_s: t.elapsed().as_secs_f64(),
    })
}

/// Writes `curve.json`, `curve.csv` and the figure into `out`.
fn write(out: &Path, report: &CurveReport) -> Result<Vec<PathBuf>, LabError> {
    let json = out.join(CURVE_JSON);
    files::write_json(&json, report)?;
    let fail = |e: csv::Error| LabError::failed(CURVE_CSV, e);
    let mut w = csv::Writer::from_writer(Vec::new());
    w.write_record([
        "collection",
        "episodes",
        "rows",
        "accuracy_x",
        "accuracy_y",
        "rmse_x_mm",
        "rmse_y_mm",
        "direction_accuracy_x",
        "direction_accuracy_y",
    ])
    .map_err(fail)?;
    for q in &report.points {
        let f = |g: fn(&Scores) -> f64| {
            q.scores
                .as_ref()
                .map_or(String::new(), |s| format!("{:.6}", g(s)))
        };
        w.write_record([
            q.collection.to_string(),
            q.episodes.to_string(),
            q.rows.to_string(),
            f(|s| s.accuracy_x),
            f(|s| s.accuracy_y),
            f(|s| s.rmse_x_mm),
            f(|s| s.rmse_y_mm),
            f(|s| s.direction_accuracy_x),
            f(|s| s.direction_accuracy_y),
        ])
        .map_err(fail)?;
    }
    let bytes = w
        .into_inner()
        .map_err(|e| LabError::failed(CURVE_CSV, e.error()))?;
    let csv = out.join(CURVE_CSV);
    files::write_bytes(&csv, &bytes)?;
    let (png, svg) = (
        out.join("learning_curve.png"),
        out.join("learning_curve.svg"),
    );
    save_figure(&LearningCurveFigure { report }, &png, &svg)?;
    Ok(vec![json, csv, png, svg])
}
