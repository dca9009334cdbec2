//! The adaptation curve (`pih adaptation-curve`): how many signatures of a new cell a model
//! needs when it may start from a model of another cell (`pih train --prior-model`), against
//! learning the new cell from scratch.
//!
//! Four collections in one folder, each an ordinary collection folder (resumable, readable by
//! `pih train`): `source/` (the cell the prior is learned on), `target/` (the new cell: its
//! first episodes are the few signatures adapted with, all of them train the reference model),
//! `heldout/` (the new cell again, another seed: the fixed test set). The prior is fitted as
//! `pih train` fits by default on every settled signature of `source/` and written to
//! `prior/model.json`. For each size n and repeat r, the settled episodes among episodes
//! [r·n, (r+1)·n) of `target/` train two models as `pih train` fits them, one from scratch and
//! one adapted from the prior, both scored on every settled episode of `heldout/`.

use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::time::Instant;

use pih_control::Accommodation;
use pih_core::params::ensure;
use pih_core::{InvalidParameter, Valid, Validate, files};
use pih_learn::MisalignmentModel;
use pih_learn::features::FeatureSet;
use serde::Serialize;

use crate::collect::{CollectParams, collect};
use crate::error::LabError;
use crate::figures::adaptation::AdaptationFigure;
use crate::figures::save_figure;
use crate::formats::signatures::{self, TrainingData};
use crate::progress::{Progress, TaskKind};
use crate::shift::NamedCell;
use crate::train::{self, Fitter, KernelChoice, Scores};

/// Layout version of `adaptation.json`.
pub const SCHEMA_VERSION: u32 = 1;
/// The curve's summary.
pub const ADAPTATION_JSON: &str = "adaptation.json";
/// The curve's table.
pub const ADAPTATION_CSV: &str = "adaptation.csv";

/// Salts of the collections' seeds, so that the three are different attempts.
const TARGET_SALT: u64 = 0x5441_5247_4554; // "TARGET"
const HELDOUT_SALT: u64 = 0x4845_4c44_4f55; // "HELDOU"

/// Largest size, and largest reference collection.
const MAX_EPISODES: u64 = 100_000;

/// What the adaptation curve runs.
#[derive(Debug, Clone, PartialEq)]
pub struct AdaptParams {
    /// The cell the prior is learned on.
    pub source: NamedCell,
    /// The cell adapted to.
    pub target: NamedCell,
    /// The accommodation controller of every collection.
    pub controller: Accommodation,
    /// Episodes of the source collection.
    pub source_episodes: u64,
    /// Episodes of the target collection: the reference model trains on all of them, and the
    /// adapted ones on blocks of its first episodes, so it must hold `repeats` blocks of the
    /// largest size.
    pub target_episodes: u64,
    /// Episodes of the held-out collection of the target cell.
    pub heldout: u64,
    /// Numbers of target episodes adapted with, increasing.
    pub sizes: Vec<u64>,
    /// Disjoint blocks of target episodes per size; the curve is their mean.
    pub repeats: u64,
    /// Half-widths of the misalignment ranges, mm (every collection).
    pub range_mm: [f64; 2],
    /// Seed of the source collection; the target's and the held-out one's are derived from it.
    pub seed: u64,
    /// Random restarts of each hyper-parameter search (`pih train --restarts`).
    pub restarts: u64,
    /// Worker threads (None: rayon's default). The results do not depend on it.
    pub threads: Option<usize>,
}

impl Default for AdaptParams {
    fn default() -> Self {
        let cell = |name: &str, p: pih_sim::Preset| NamedCell {
            name: name.to_string(),
            config: p.config().check().expect("presets are valid"),
        };
        Self {
            source: cell("ideal", pih_sim::Preset::Ideal),
            target: cell("lab", pih_sim::Preset::Lab),
            controller: Accommodation::Linear,
            source_episodes: 1200,
            target_episodes: 1200,
            heldout: 300,
            sizes: vec![10, 25, 50, 100, 200],
            repeats: 3,
            range_mm: [3.0, 3.0],
            seed: 1,
            restarts: train::AUTO_RESTARTS,
            threads: None,
        }
    }
}

impl Validate for AdaptParams {
    fn validate(&self) -> Result<(), InvalidParameter> {
        for (field, n, lo) in [
            ("source_episodes", self.source_episodes, 20),
            ("target_episodes", self.target_episodes, 20),
            ("heldout", self.heldout, 10),
        ] {
            ensure(
                (lo..=MAX_EPISODES).contains(&n),
                field,
                n,
                format!("{lo} to 100000 episodes"),
            )?;
        }
        let shown = self
            .sizes
            .iter()
            .map(u64::to_string)
            .collect::<Vec<_>>()
            .join(",");
        let ok = !self.sizes.is_empty()
            && self.sizes.windows(2).all(|w| w[0] < w[1])
            && self.sizes.iter().all(|&n| (4..=MAX_EPISODES).contains(&n));
        ensure(
            ok,
            "sizes",
            &shown,
            "increasing episode counts, each 4 to 100000, e.g. 10,25,50",
        )?;
        ensure(
            (1..=20).contains(&self.repeats),
            "repeats",
            self.repeats,
            "1 to 20",
        )?;
        let largest = self.sizes.last().copied().unwrap_or(0);
        ensure(
            largest.saturating_mul(self.repeats) <= self.target_episodes,
            "target_episodes",
            self.target_episodes,
            format!(
                "at least repeats × the largest size ({} × {largest}): the blocks are disjoint",
                self.repeats
            ),
        )?;
        for r in self.range_mm {
            ensure(
                r.is_finite() && r > 0.0 && r <= crate::collect::MAX_RANGE_MM,
                "range_mm",
                r,
                "a half-width in mm in (0, 20]",
            )?;
        }
        ensure(self.restarts <= 50, "restarts", self.restarts, "0 to 50")
    }
}

/// The two models of one block of target episodes.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct AdaptRun {
    /// Which block: episodes [repeat·n, (repeat+1)·n).
    pub repeat: u64,
    /// Of those, the settled ones fitted on.
    pub rows: usize,
    /// Held-out scores of the model learned from the block alone; null where it cannot be
    /// fitted (one sign only, too few rows).
    pub scratch: Option<Scores>,
    /// Held-out scores of the model adapted from the prior with the block.
    pub adapted: Option<Scores>,
}

/// One size of the curve.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct AdaptPoint {
    /// Target episodes adapted with.
    pub episodes: u64,
    /// Mean over the repeats whose model could be fitted.
    pub scratch: Option<Scores>,
    /// Mean over the repeats whose model could be fitted.
    pub adapted: Option<Scores>,
    /// Every repeat.
    pub runs: Vec<AdaptRun>,
}

/// `adaptation.json`.
#[derive(Debug, Clone, Serialize)]
pub struct AdaptReport {
    /// Layout version, [`SCHEMA_VERSION`].
    pub schema_version: u32,
    /// Version of the program that wrote it.
    pub program_version: &'static str,
    /// The source cell.
    pub source: String,
    /// The target cell.
    pub target: String,
    /// The controller.
    pub controller: &'static str,
    /// Seed of the source collection.
    pub seed: u64,
    /// Settled source signatures the prior was fitted on.
    pub source_rows: usize,
    /// Settled held-out signatures every score is over.
    pub heldout_rows: usize,
    /// How every model is fitted: `pih train`'s default (`auto`).
    pub kernel: KernelChoice,
    /// Restarts of every hyper-parameter search.
    pub restarts: u64,
    /// The prior alone on the held-out target signatures.
    pub prior: Scores,
    /// Target episodes of the reference model.
    pub reference_episodes: u64,
    /// The reference: a model of every settled signature of `target/`, from scratch.
    pub reference: Scores,
    /// One entry per size, increasing.
    pub points: Vec<AdaptPoint>,
    /// The fewest target episodes at which the adapted models' mean RMSE is within 10 % of the
    /// reference's on both axes; null if at none.
    pub adapted_within_10_percent_at: Option<u64>,
    /// The same for the models learned from scratch.
    pub scratch_within_10_percent_at: Option<u64>,
    /// Wall time of the four collections, s.
    pub collect_time_s: f64,
    /// Wall time of the fits and the scoring, s.
    pub fit_time_s: f64,
}

/// Runs the collections in `out` (continuing any already there), fits and scores the curve,
/// writes `prior/model.json`, `adaptation.json`, `adaptation.csv` and `adaptation.png/.svg`;
/// returns the report and the files written.
pub fn adaptation_curve(
    params: &Valid<AdaptParams>,
    out: &Path,
    progress: &dyn Progress,
) -> Result<(AdaptReport, Vec<PathBuf>), LabError> {
    let p = &**params;
    files::create_dir(out)?;
    let started = Instant::now();
    let stages = progress.task(TaskKind::Stages, Some(3), 0);
    let run = |name: &str, cell: &NamedCell, seed: u64, episodes: u64| {
        stages.message(&format!("{name} collection ({})", cell.name));
        let dir = out.join(name);
        let c = CollectParams {
            config: cell.config,
            controller: p.controller,
            episodes,
            seed,
            range_mm: p.range_mm,
            full: false,
            shard: None,
            threads: p.threads,
        }
        .check()?;
        collect(&c, &dir, progress)?;
        stages.advance(1);
        Ok::<_, LabError>(dir)
    };
    let source_dir = run("source", &p.source, p.seed, p.source_episodes)?;
    let target_dir = run("target", &p.target, p.seed ^ TARGET_SALT, p.target_episodes)?;
    let heldout_dir = run("heldout", &p.target, p.seed ^ HELDOUT_SALT, p.heldout)?;
    drop(stages);
    let collect_time_s = started.elapsed().as_secs_f64();

    let started = Instant::now();
    let features = FeatureSet::Full;
    let fitter = Fitter::new(features, KernelChoice::Auto, None, p.seed, p.restarts);
    let heldout = signatures::read_training(&heldout_dir, features)?;
    let test_rows: Vec<usize> = (0..heldout.ex_m.len()).collect();
    let n_fits = 2 + 2 * p.sizes.len() as u64 * p.repeats;
    let fits = progress.task(TaskKind::Items("fits"), Some(n_fits), 0);

    fits.message("prior (source cell)");
    let source = signatures::read_training(&source_dir, features)?;
    let prior = Arc::new(fit(&fitter, &source)?.ok_or_else(|| {
        LabError::input(
            &source.path,
            "the source collection has too few settled signatures, or one sign only, for a prior",
        )
    })?);
    write_model(&out.join("prior"), &prior)?;
    fits.advance(1);

    fits.message("reference (every target episode)");
    let target = signatures::read_training(&target_dir, features)?;
    let reference_model = fit(&fitter, &target)?.ok_or_else(|| {
        LabError::input(
            &target.path,
            "the target collection has too few settled signatures, or one sign only",
        )
    })?;
    let reference = train::score(&reference_model, &heldout, &test_rows)?;
    fits.advance(1);

    let adapting = fitter.clone().with_prior(Some(prior.clone()));
    let mut points = Vec::with_capacity(p.sizes.len());
    for &n in &p.sizes {
        let mut runs = Vec::with_capacity(p.repeats as usize);
        for r in 0..p.repeats {
            fits.message(&format!("{n} target episodes, block {}", r + 1));
            let block = episodes_block(&target_dir, features, r * n, n)?;
            let scratch = fit(&fitter, &block)?;
            fits.advance(1);
            let adapted = fit(&adapting, &block)?;
            fits.advance(1);
            let score = |m: Option<MisalignmentModel>| {
                m.map(|m| train::score(&m, &heldout, &test_rows))
                    .transpose()
            };
            runs.push(AdaptRun {
                repeat: r,
                rows: block.ex_m.len(),
                scratch: score(scratch)?,
                adapted: score(adapted)?,
            });
        }
        points.push(AdaptPoint {
            episodes: n,
            scratch: mean(runs.iter().filter_map(|r| r.scratch)),
            adapted: mean(runs.iter().filter_map(|r| r.adapted)),
            runs,
        });
    }
    drop(fits);
    let within = |pick: fn(&AdaptPoint) -> Option<Scores>| {
        points
            .iter()
            .find(|q| {
                pick(q).is_some_and(|s| {
                    s.rmse_x_mm <= 1.1 * reference.rmse_x_mm
                        && s.rmse_y_mm <= 1.1 * reference.rmse_y_mm
                })
            })
            .map(|q| q.episodes)
    };
    let report = AdaptReport {
        schema_version: SCHEMA_VERSION,
        program_version: env!("CARGO_PKG_VERSION"),
        source: p.source.name.clone(),
        target: p.target.name.clone(),
        controller: p.controller.as_str(),
        seed: p.seed,
        source_rows: source.ex_m.len(),
        heldout_rows: test_rows.len(),
        kernel: KernelChoice::Auto,
        restarts: p.restarts,
        prior: train::score(&prior, &heldout, &test_rows)?,
        reference_episodes: p.target_episodes,
        reference,
        adapted_within_10_percent_at: within(|q| q.adapted),
        scratch_within_10_percent_at: within(|q| q.scratch),
        points,
        collect_time_s,
        fit_time_s: started.elapsed().as_secs_f64(),
    };
    let written = write(out, &report)?;
    Ok((report, written))
}

/// The models of `data` as `fitter` fits them; None where they cannot be fitted (one sign
/// only, too few rows, a fold without both signs).
fn fit(fitter: &Fitter, data: &TrainingData) -> Result<Option<MisalignmentModel>, LabError> {
    let signs = |v: &[f64]| v.iter().any(|&e| e > 0.0) && v.iter().any(|&e| e <= 0.0);
    if data.ex_m.len() < 4 || !signs(&data.ex_m) || !signs(&data.ey_m) {
        return Ok(None);
    }
    Ok(fitter
        .fit(&data.features, &data.ex_m, &data.ey_m)
        .ok()
        .map(|(m, _)| m))
}

/// The settled signatures among episodes [start, start + n) of the collection in `dir`.
fn episodes_block(
    dir: &Path,
    features: FeatureSet,
    start: u64,
    n: u64,
) -> Result<TrainingData, LabError> {
    let before = signatures::read_training_first(dir, features, start as usize)?;
    let upto = signatures::read_training_first(dir, features, (start + n) as usize)?;
    let skip = before.ex_m.len();
    let rows: Vec<usize> = (skip..upto.ex_m.len()).collect();
    Ok(TrainingData {
        features: upto.features.select_rows(&rows),
        ex_m: upto.ex_m[skip..].to_vec(),
        ey_m: upto.ey_m[skip..].to_vec(),
        ..upto
    })
}

/// The mean of each score over `runs`; None when there are none.
fn mean(runs: impl Iterator<Item = Scores>) -> Option<Scores> {
    let all: Vec<[f64; 6]> = runs.map(|s| s.as_array()).collect();
    if all.is_empty() {
        return None;
    }
    let n = all.len() as f64;
    Some(Scores::from_array(std::array::from_fn(|j| {
        all.iter().map(|a| a[j]).sum::<f64>() / n
    })))
}

/// Writes `dir/model.json`, read back first as `pih train` does.
fn write_model(dir: &Path, model: &MisalignmentModel) -> Result<(), LabError> {
    let fail = |e: serde_json::Error| LabError::failed("prior/model.json", e);
    let mut bytes = serde_json::to_vec_pretty(model).map_err(fail)?;
    bytes.push(b'\n');
    serde_json::from_slice::<MisalignmentModel>(&bytes).map_err(fail)?;
    files::create_dir(dir)?;
    files::write_bytes(&dir.join(train::MODEL_FILE), &bytes)?;
    Ok(())
}

/// Writes `adaptation.json`, `adaptation.csv` and the figure into `out`.
fn write(out: &Path, report: &AdaptReport) -> Result<Vec<PathBuf>, LabError> {
    let json = out.join(ADAPTATION_JSON);
    files::write_json(&json, report)?;
    let fail = |e: csv::Error| LabError::failed(ADAPTATION_CSV, e);
    let mut w = csv::Writer::from_writer(Vec::new());
    w.write_record([
        "model",
        "episodes",
        "repeat",
        "rows",
        "accuracy_x",
        "accuracy_y",
        "rmse_x_mm",
        "rmse_y_mm",
    ])
    .map_err(fail)?;
    let mut row = |model: &str, episodes: u64, repeat: String, rows: String, s: Option<Scores>| {
        let f =
            |g: fn(&Scores) -> f64| s.as_ref().map_or(String::new(), |s| format!("{:.6}", g(s)));
        w.write_record([
            model.to_string(),
            episodes.to_string(),
            repeat,
            rows,
            f(|s| s.accuracy_x),
            f(|s| s.accuracy_y),
            f(|s| s.rmse_x_mm),
            f(|s| s.rmse_y_mm),
        ])
    };
    row(
        "prior",
        0,
        String::new(),
        report.source_rows.to_string(),
        Some(report.prior),
    )
    .map_err(fail)?;
    row(
        "reference",
        report.reference_episodes,
        String::new(),
        String::new(),
        Some(report.reference),
    )
    .map_err(fail)?;
    for q in &report.points {
        for r in &q.runs {
            for (model, s) in [("scratch", r.scratch), ("adapted", r.adapted)] {
                row(
                    model,
                    q.episodes,
                    r.repeat.to_string(),
                    r.rows.to_string(),
                    s,
                )
                .map_err(fail)?;
            }
        }
    }
    let bytes = w
        .into_inner()
        .map_err(|e| LabError::failed(ADAPTATION_CSV, e.error()))?;
    let csv = out.join(ADAPTATION_CSV);
    files::write_bytes(&csv, &bytes)?;
    let (png, svg) = (out.join("adaptation.png"), out.join("adaptation.svg"));
    save_figure(&AdaptationFigure { report }, &png, &svg)?;
    Ok(vec![json, csv, png, svg])
}
