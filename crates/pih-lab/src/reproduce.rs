//! The paper end to end on the simulated test bed, every stage a typed call of this crate, on one
//! folder:
//!
//! ```text
//! DIR/compare/                      figure 4 (three controllers on one attempt)
//! DIR/collections/{linear,nonlinear}/  full-length collections (resumable)
//! DIR/convergence/{linear,nonlinear}/  figures 5-8
//! DIR/models/{linear,nonlinear}/       full-feature models, what an insertion experiment takes
//! DIR/models/{linear,nonlinear}-reduced/
//! DIR/importance/{linear,nonlinear}/   figure 9
//! DIR/vision/{train,eval,hard}/        generated RGB-D sets; DIR/vision/segmenter.bin
//! DIR/vision/eval-{normal,hard}/       vision_eval.json
//! DIR/insert/{controller}-{policy}-{estimator}/  insert.json, paths.png
//! DIR/results.json, DIR/timings.json, DIR/index.html
//! ```
//!
//! Every stage writes atomically and the collections resume, so an interrupted reproduction
//! rerun on the same folder continues where it stopped.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::sync::Mutex;
use std::sync::atomic::{AtomicU64, Ordering};
use std::time::Instant;

use pih_control::{Accommodation, ControllerName};
use pih_core::{Valid, Validate, files};
use pih_insert::{MoveMode, PolicyKind};
use pih_learn::features::FeatureSet;
use pih_sim::TestBedConfig;
use pih_vision::DistractorLevel;

use crate::collect::{CollectParams, collect};
use crate::convergence::{AnalysisParams, convergence};
use crate::error::LabError;
use crate::importance;
use crate::insert::{self, EstimatorChoice, EstimatorKind, Experiment, PolicyFile};
use crate::progress::{Progress, Task, TaskKind};
use crate::report::{self, FigureRef, Page};
use crate::results::{
    ConvergenceSummary, ForceSummary, ImportanceSummary, InsertionSummary, LearningSummary,
    Results, VisionSummary,
};
use crate::simulate::{SimulateParams, simulate};
use crate::train::{self, TrainParams};
use crate::vision::{self, SegmenterTraining};

/// What to reproduce.
#[derive(Debug, Clone)]
pub struct ReproduceParams {
    /// The test bed.
    pub config: Valid<TestBedConfig>,
    /// The file the configuration came from (quoted in the report's command line).
    pub config_path: Option<PathBuf>,
    /// The preset the file's fields apply to (quoted in the report's command line).
    pub preset: pih_sim::Preset,
    /// Another reproduction's folder whose figures the report shows beside these (the same
    /// experiments on another cell); read before anything runs.
    pub beside: Option<PathBuf>,
    /// A small version for a smoke test: 120 episodes per collection, a few images and trials.
    pub quick: bool,
    /// Seed of every stage.
    pub seed: u64,
    /// Worker threads of the parallel stages (None: one per core); results do not depend on it.
    pub threads: Option<usize>,
}

/// What a reproduction produced.
#[derive(Debug, Clone)]
pub struct ReproduceReport {
    /// `results.json`, as written.
    pub results: Results,
    /// Wall time of each stage, s, in order.
    pub timings: Vec<(String, f64)>,
    /// Wall time of the whole run, s.
    pub wall_time_s: f64,
}

/// The sizes of a reproduction.
#[derive(Debug, Clone, Copy)]
struct Sizes {
    episodes: u64,
    vision_train: u64,
    vision_eval: u64,
    vision_steps: Option<usize>,
    trials: u64,
    restarts: u64,
}

impl Sizes {
    fn new(quick: bool) -> Self {
        if quick {
            Sizes {
                episodes: 120,
                vision_train: 12,
                vision_eval: 6,
                vision_steps: Some(20),
                trials: 4,
                restarts: 0,
            }
        } else {
            Sizes {
                episodes: 1200,
                vision_train: 300,
                vision_eval: 100,
                vision_steps: None,
                trials: 100,
                restarts: 2,
            }
        }
    }
}

/// Runs stages under the stage task, timing each; shared by the reproduction's two lanes.
struct Stages<'a> {
    task: Box<dyn Task + 'a>,
    done: AtomicU64,
    timings: Mutex<Vec<(String, f64)>>,
}

impl Stages<'_> {
    fn run<T>(
        &self,
        name: impl Into<String>,
        f: impl FnOnce() -> Result<T, LabError>,
    ) -> Result<T, LabError> {
        let name = name.into();
        self.task.message(&name);
        let t = Instant::now();
        let out = f()?;
        let elapsed = t.elapsed().as_secs_f64();
        if let Ok(mut timings) = self.timings.lock() {
            timings.push((name, elapsed));
        }
        self.task
            .set_done(self.done.fetch_add(1, Ordering::Relaxed) + 1);
        Ok(out)
    }

    fn timings(&self) -> Vec<(String, f64)> {
        self.timings.lock().map(|t| t.clone()).unwrap_or_default()
    }
}

fn rel(dir: &Path, path: &Path) -> String {
    path.strip_prefix(dir)
        .unwrap_or(path)
        .to_string_lossy()
        .replace('\\', "/")
}

fn figure(dir: &Path, png: PathBuf, label: &str, caption: String) -> FigureRef {
    let svg = png.with_extension("svg");
    FigureRef {
        label: label.to_string(),
        png: rel(dir, &png),
        svg: rel(dir, &svg),
        caption,
    }
}

/// What the force lane of a reproduction produced (figure 4, the collections and their
/// analyses, the models, and the insertions that need no camera).
struct ForceLane {
    force_comparison: Vec<ForceSummary>,
    convergence: BTreeMap<String, ConvergenceSummary>,
    learning: Vec<LearningSummary>,
    importance: BTreeMap<String, ImportanceSummary>,
    figures: Vec<(&'static str, FigureRef)>,
    outputs: BTreeMap<String, String>,
    /// The noisy and the uniform estimators' insertions, in the report's order.
    insertion: Vec<InsertionRun>,
}

/// The estimators of the insertion experiments, in the report's order: the camera first.
const ESTIMATORS: [EstimatorKind; 3] = [
    EstimatorKind::Vision,
    EstimatorKind::Noisy,
    EstimatorKind::Uniform,
];

/// Reproduces the paper into `dir`.
///
/// The stages run in two lanes at once, so that one lane's serial work (the segmenter's training,
/// a figure) overlaps the other's parallel work: the vision lane (data sets, segmenter,
/// evaluation) beside the force lane (figure 4, collections, convergence, models, the insertions
/// without a camera); then the camera's insertions, which need both. Every stage's result depends
/// only on its inputs and seed, never on what runs beside it.
pub fn reproduce(
    params: &ReproduceParams,
    dir: &Path,
    progress: &dyn Progress,
) -> Result<ReproduceReport, LabError> {
    let started = Instant::now();
    let beside = params
        .beside
        .as_deref()
        .map(report::Beside::read)
        .transpose()?;
    files::create_dir(dir)?;
    let sizes = Sizes::new(params.quick);
    let seed = params.seed;
    let stages = Stages {
        task: progress.task(TaskKind::Stages, Some(11), 0),
        done: AtomicU64::new(0),
        timings: Mutex::new(Vec::new()),
    };

    let vdir = dir.join("vision");
    let segmenter = vdir.join("segmenter.bin");
    let (forces, vision_summary) = std::thread::scope(|scope| {
        let vision = scope.spawn(|| {
            stages.run(
                format!(
                    "vision: {} training images, segmenter, evaluation",
                    sizes.vision_train
                ),
                // A pool of its own: on the global one, the segmenter's training would queue the
                // force lane's parallel analyses behind its batches.
                || {
                    crate::threads::thread_pool(params.threads)?
                        .install(|| vision_stage(&vdir, &segmenter, &sizes, seed, progress))
                },
            )
        });
        let forces = force_lane(params, &sizes, dir, &stages, progress);
        let vision = vision
            .join()
            .unwrap_or_else(|panic| std::panic::resume_unwind(panic));
        (forces, vision)
    });
    let (forces, vision_summary) = (forces?, vision_summary?);
    let ForceLane {
        force_comparison,
        convergence,
        learning,
        importance,
        mut figures,
        mut outputs,
        insertion: without_camera,
    } = forces;
    outputs.insert("vision".into(), rel(dir, &vdir));

    // The camera's insertions: every controller and policy over the same trials, so the
    // estimator remembers each trial's frame and detection after the first experiment.
    let with_camera = stages.run(
        format!(
            "insertion: {} trials per controller and policy, camera estimator",
            sizes.trials
        ),
        || {
            let choice = Insertion::choice(EstimatorKind::Vision, &segmenter);
            let camera = insert::PreparedEstimator::new(&choice, &params.config)?.remembering();
            let estimator = (EstimatorKind::Vision, Some(&camera));
            Insertion::every(params, &sizes, dir, &segmenter, estimator, progress)
        },
    )?;
    let mut insertion = Vec::new();
    for (summary, fig, name) in with_camera.into_iter().chain(without_camera) {
        insertion.push(summary);
        figures.push(("insertion", fig));
        outputs.insert(format!("insert_{name}"), format!("insert/{name}"));
    }

    let results = Results {
        schema_version: crate::results::SCHEMA_VERSION,
        program_version: env!("CARGO_PKG_VERSION"),
        quick: params.quick,
        seed,
        episodes: sizes.episodes,
        force_comparison,
        convergence,
        learning,
        importance,
        vision: vision_summary,
        insertion,
        outputs,
    };
    let command = format!(
        "pih reproduce --out {} --preset {}{}{}",
        dir.display(),
        params.preset,
        if params.quick { " --quick" } else { "" },
        params
            .config_path
            .as_ref()
            .map_or(String::new(), |c| format!(" --config {}", c.display()))
    );
    let timings_so_far = stages.timings();
    stages.run("results.json and index.html", || {
        files::write_json(&dir.join("results.json"), &results)?;
        let page = report::html(&Page {
            results: &results,
            figures: &figures,
            config_toml: &params.config.to_toml(),
            command: &command,
            timings: &timings_so_far,
            elapsed_s: started.elapsed().as_secs_f64(),
            beside: beside.as_ref(),
        });
        Ok(files::write_bytes(
            &dir.join("index.html"),
            page.as_bytes(),
        )?)
    })?;
    let timings = stages.timings();
    drop(stages);
    let wall_time_s = started.elapsed().as_secs_f64();
    let mut timing_file: BTreeMap<String, f64> = timings.iter().cloned().collect();
    timing_file.insert("total".into(), wall_time_s);
    files::write_json(&dir.join("timings.json"), &timing_file)?;
    Ok(ReproduceReport {
        results,
        timings,
        wall_time_s,
    })
}

/// The force lane: figure 4, the collections and their convergence analyses, the models and
/// importances, and the insertions of the estimators without a camera.
fn force_lane(
    params: &ReproduceParams,
    sizes: &Sizes,
    dir: &Path,
    stages: &Stages<'_>,
    progress: &dyn Progress,
) -> Result<ForceLane, LabError> {
    let config = &params.config;
    let seed = params.seed;
    let mut figures: Vec<(&'static str, FigureRef)> = Vec::new();
    let mut outputs = BTreeMap::new();

    // Figure 4.
    let compare = dir.join("compare");
    let force_comparison = stages.run("figure 4: the three controllers", || {
        let sim = SimulateParams {
            config: *config,
            controllers: ControllerName::PAPER.to_vec(),
            misalignment_mm: [2.0, 1.0],
            seed,
            cell: crate::cell::CellChoice::Simulated,
        };
        let report = simulate(&sim, &compare)?;
        Ok(report
            .attempts
            .iter()
            .map(|a| ForceSummary {
                controller: a.controller.as_str().to_string(),
                peak_fz_n: a.outcome.peak_force,
                final_fz_n: a.outcome.steady_wrench[2],
                inserted: a.outcome.inserted,
            })
            .collect::<Vec<_>>())
    })?;
    figures.push((
        "force",
        figure(
            dir,
            compare.join("force_compare.png"),
            "fig:force_compare",
            "Sensed F_z of the stock, linear and nonlinear controllers on the same attempt, 2 mm and 1 mm off the hole".into(),
        ),
    ));
    outputs.insert("figure_4".into(), rel(dir, &compare));

    // Collections and their convergence analysis.
    let mut convergence_summary = BTreeMap::new();
    for c in Accommodation::PAPER {
        let name = c.as_str();
        let data = dir.join("collections").join(name);
        stages.run(
            format!("collect {name} ({} episodes)", sizes.episodes),
            || {
                let p = CollectParams {
                    config: *config,
                    controller: c,
                    episodes: sizes.episodes,
                    seed,
                    range_mm: [3.0, 3.0],
                    full: true,
                    shard: None,
                    threads: params.threads,
                }
                .check()?;
                collect(&p, &data, progress)
            },
        )?;
        outputs.insert(format!("collection_{name}"), rel(dir, &data));
        let out = dir.join("convergence").join(name);
        let summary = stages.run(format!("convergence {name}"), || {
            let (r, _) = convergence(&data, &AnalysisParams::default().check()?, &out)?;
            Ok(ConvergenceSummary {
                converged_s: r.converged_s,
                mean_fz_n: r.converged_window.map(|k| r.windows[k].mean_fz_n),
                eta_th_n: r.eta_th,
                episodes: r.episodes,
            })
        })?;
        convergence_summary.insert(name.to_string(), summary);
        let short = if c == Accommodation::Linear {
            "lac"
        } else {
            "nlac"
        };
        for (file, label, what) in [
            ("mean_fz", "mean", "Mean"),
            ("std_fz", "std", "Two standard deviations of"),
        ] {
            figures.push((
                "convergence",
                figure(
                    dir,
                    out.join(format!("{file}.png")),
                    &format!("fig:{label}_analysis_{short}"),
                    format!(
                        "{what} F_z per 1 s window over the {name} collection, with criterion (3)"
                    ),
                ),
            ));
        }
        outputs.insert(format!("convergence_{name}"), rel(dir, &out));
    }

    // Models and importances.
    let mut learning = Vec::new();
    let mut importance_summary = BTreeMap::new();
    for c in Accommodation::PAPER {
        let name = c.as_str();
        let data = dir.join("collections").join(name);
        stages.run(format!("models and importances, {name}"), || {
            for set in [FeatureSet::Full, FeatureSet::Reduced] {
                let out = match set {
                    FeatureSet::Full => dir.join("models").join(name),
                    FeatureSet::Reduced => dir.join("models").join(format!("{name}-reduced")),
                };
                // The paper's models (scikit-learn's defaults): an isotropic kernel on
                // standardised features, so that Tables I and II are the paper's experiment.
                let p = TrainParams {
                    features: set,
                    kernel: train::KernelChoice::Isotropic,
                    scaling: Some(pih_learn::scaling::Scaling::Standard),
                    seed,
                    restarts: sizes.restarts,
                    ..TrainParams::default()
                }
                .check()?;
                let trained = train::train(&data, &p)?;
                train::write(&out, &trained)?;
                let m = &trained.metrics;
                learning.push(LearningSummary {
                    controller: name.to_string(),
                    features: set,
                    scores: m.scores,
                    rows: m.rows,
                    n_train: m.split.n_train,
                    n_test: m.split.n_test,
                });
                outputs.insert(
                    format!("models_{name}_{set:?}").to_lowercase(),
                    rel(dir, &out),
                );
            }
            let out = dir.join("importance").join(name);
            let r = importance::importances(&data, FeatureSet::Full, 100, seed)?;
            importance::write(
                &out,
                &r,
                &format!("Feature importance, {name} controller (fig:feature_analysis)"),
            )?;
            importance_summary.insert(
                name.to_string(),
                ImportanceSummary {
                    features: r.features.clone(),
                    ranking_x: r.ranking_x.clone(),
                    ranking_y: r.ranking_y.clone(),
                },
            );
            figures.push((
                "importance",
                figure(
                    dir,
                    out.join("importance.png"),
                    "fig:feature_analysis",
                    format!("Random-forest importance of the wrench components, {name} controller"),
                ),
            ));
            Ok(())
        })?;
    }

    // The insertions that need no camera.
    let insertion = stages.run(
        format!(
            "insertion: {} trials per controller and policy, noisy and uniform estimators",
            sizes.trials
        ),
        || {
            // The segmenter's path is named in every experiment's choice, as the report's
            // experiments always were; these estimators do not read it.
            let segmenter = dir.join("vision").join("segmenter.bin");
            let mut runs = Vec::new();
            for kind in &ESTIMATORS[1..] {
                let estimator = (*kind, None);
                runs.extend(Insertion::every(
                    params, sizes, dir, &segmenter, estimator, progress,
                )?);
            }
            Ok(runs)
        },
    )?;
    Ok(ForceLane {
        force_comparison,
        convergence: convergence_summary,
        learning,
        importance: importance_summary,
        figures,
        outputs,
        insertion,
    })
}

/// One insertion experiment of the reproduction: the vision estimator (the default), or the
/// noisy one (σ = 1 mm) that isolates the force policy from vision.
struct Insertion<'a> {
    dir: &'a Path,
    segmenter: &'a Path,
    controller: Accommodation,
    policy: PolicyKind,
    estimator: EstimatorKind,
}

/// An insertion experiment's summary, its figure and its folder's name.
type InsertionRun = (InsertionSummary, FigureRef, String);

impl Insertion<'_> {
    /// The experiments of every controller and policy with the estimator of `kind`, built for
    /// each experiment unless a `shared` one is given, in the report's order.
    fn every(
        params: &ReproduceParams,
        sizes: &Sizes,
        dir: &Path,
        segmenter: &Path,
        (kind, shared): (EstimatorKind, Option<&insert::PreparedEstimator>),
        progress: &dyn Progress,
    ) -> Result<Vec<InsertionRun>, LabError> {
        let mut runs = Vec::new();
        for controller in Accommodation::PAPER {
            for policy in [PolicyKind::Classifier, PolicyKind::Regression] {
                let run = Insertion {
                    dir,
                    segmenter,
                    controller,
                    policy,
                    estimator: kind,
                };
                runs.push(run.run(params, sizes, shared, progress)?);
            }
        }
        Ok(runs)
    }

    /// The reproduction's settings of an estimator of `kind`.
    fn choice(kind: EstimatorKind, segmenter: &Path) -> EstimatorChoice {
        EstimatorChoice {
            kind,
            vision_model: Some(segmenter.to_path_buf()),
            sigma_mm: insert::DEFAULT_SIGMA_MM,
            bias_mm: [0.0; 2],
            range_mm: insert::DEFAULT_RANGE_MM,
        }
    }

    fn run(
        &self,
        params: &ReproduceParams,
        sizes: &Sizes,
        estimator: Option<&insert::PreparedEstimator>,
        progress: &dyn Progress,
    ) -> Result<InsertionRun, LabError> {
        let c = self.controller.as_str();
        let pname = self.policy.as_str();
        let name = format!("{c}-{pname}-{}", self.estimator.as_str());
        let out = self.dir.join("insert").join(&name);
        let mut policy = PolicyFile::default();
        policy.policy.kind = self.policy;
        policy.policy.move_mode = MoveMode::Lift;
        let experiment = Experiment {
            config: params.config,
            controller: self.controller,
            policy,
            policy_source: None,
            models: self.dir.join("models").join(c),
            estimator: Self::choice(self.estimator, self.segmenter),
            trials: sizes.trials,
            seed: params.seed,
            threads: params.threads,
        };
        let r = match estimator {
            Some(e) => insert::insert_with(&experiment, e, &out, progress)?,
            None => insert::insert(&experiment, &out, progress)?,
        }
        .report;
        let fig = figure(
            self.dir,
            out.join("paths.png"),
            "correction paths",
            format!(
                "Corrective paths in the hole frame, {c} controller, {pname} policy, estimator {}, {} trials",
                r.estimator, sizes.trials
            ),
        );
        Ok((InsertionSummary::from(&r), fig, name))
    }
}

fn vision_stage(
    vdir: &Path,
    segmenter: &Path,
    sizes: &Sizes,
    seed: u64,
    progress: &dyn Progress,
) -> Result<VisionSummary, LabError> {
    let sets = [
        ("train", sizes.vision_train, seed, DistractorLevel::Normal),
        (
            "eval",
            sizes.vision_eval,
            seed.wrapping_add(1000),
            DistractorLevel::Normal,
        ),
        (
            "hard",
            sizes.vision_eval,
            seed.wrapping_add(2000),
            DistractorLevel::Hard,
        ),
    ];
    for (name, images, seed, level) in sets {
        vision::generate(images, seed, level, &vdir.join(name), progress)?;
    }
    let training = SegmenterTraining {
        seed,
        epochs: 12,
        steps: sizes.vision_steps,
        max_images: None,
    };
    vision::train_segmenter(&vdir.join("train"), segmenter, &training, progress)?;
    let mut out = BTreeMap::new();
    for (set, data) in [("normal", "eval"), ("hard", "hard")] {
        let eval_dir = vdir.join(format!("eval-{set}"));
        let (file, _) = vision::evaluate(&vdir.join(data), segmenter, 5.0, &eval_dir, progress)?;
        let methods = BTreeMap::from([
            ("learned".to_string(), file.learned),
            ("hough".to_string(), file.hough),
        ]);
        out.insert(set.to_string(), methods);
    }
    Ok(VisionSummary {
        train_images: sizes.vision_train,
        eval_images: sizes.vision_eval,
        sets: out,
    })
}
