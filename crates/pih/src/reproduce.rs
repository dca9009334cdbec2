//! `pih reproduce`: the paper end to end on the simulated test bed, by running the other
//! commands in order on one folder:
//!
//! ```text
//! DIR/compare/                      figure 4 (pih simulate --compare)
//! DIR/collections/{linear,nonlinear}/  pih collect --full (resumable)
//! DIR/convergence/{linear,nonlinear}/  figures 5-8 (pih convergence)
//! DIR/models/{linear,nonlinear}/       full-feature models, what `pih insert --models` takes
//! DIR/models/{linear,nonlinear}-reduced/
//! DIR/importance/{linear,nonlinear}/   figure 9 (pih importance)
//! DIR/vision/{train,eval,hard}/        generated RGB-D sets; DIR/vision/segmenter.bin
//! DIR/vision/eval-{normal,hard}/       vision_eval.json
//! DIR/insert/{controller}-{policy}/    insert.json, paths.png (pih insert)
//! DIR/results.json, DIR/timings.json, DIR/index.html
//! ```
//!
//! Every stage writes atomically and the collections resume, so an interrupted reproduction
//! rerun on the same folder continues where it stopped.

use std::collections::BTreeMap;
use std::fs;
use std::path::{Path, PathBuf};
use std::time::Instant;

use indicatif::{ProgressBar, ProgressStyle};
use pih_learn::features::FeatureSet;
use pih_learn::scaling::Scaling;
use serde_json::Value;

use crate::cli::{CollectArgs, CollectController, ConvergenceArgs, ReproduceArgs, SimulateArgs};
use crate::error::CliError;
use crate::files;
use crate::importance;
use crate::input;
use crate::insert;
use crate::progress;
use crate::report::{self, FigureRef, Page};
use crate::results::{
    ConvergenceSummary, ForceSummary, ImportanceSummary, InsertionSummary, LearningSummary,
    Results, VisionSummary,
};
use crate::train;
use crate::vision;

/// The sizes of a reproduction.
#[derive(Debug, Clone, Copy)]
struct Sizes {
    episodes: u64,
    vision_train: u64,
    vision_eval: u64,
    vision_steps: Option<u64>,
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

const CONTROLLERS: [CollectController; 2] =
    [CollectController::Linear, CollectController::Nonlinear];

fn read_json(path: &Path) -> Result<Value, CliError> {
    let text =
        fs::read_to_string(path).map_err(|e| CliError::input(path, format!("cannot read: {e}")))?;
    serde_json::from_str(&text).map_err(|e| CliError::input(path, e.to_string()))
}

fn f64_at(v: &Value, key: &str) -> Option<f64> {
    v.get(key).and_then(Value::as_f64)
}

/// Runs one stage under the stage bar, timing it.
struct Stages {
    bar: ProgressBar,
    timings: Vec<(String, f64)>,
}

impl Stages {
    fn new(total: u64) -> Self {
        let bar = progress::attach(ProgressBar::new(total));
        let style =
            ProgressStyle::with_template("reproduce {pos}/{len} [{bar:20}] {elapsed} {msg}")
                .unwrap_or_else(|_| ProgressStyle::default_bar());
        bar.set_style(style.progress_chars("=> "));
        Stages {
            bar,
            timings: Vec::new(),
        }
    }

    fn run<T>(
        &mut self,
        name: impl Into<String>,
        f: impl FnOnce() -> Result<T, CliError>,
    ) -> Result<T, CliError> {
        let name = name.into();
        self.bar.set_message(name.clone());
        let t = Instant::now();
        let out = f()?;
        self.timings.push((name, t.elapsed().as_secs_f64()));
        self.bar.inc(1);
        Ok(out)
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

/// Runs `pih reproduce`.
pub fn run(args: &ReproduceArgs) -> Result<String, CliError> {
    let started = Instant::now();
    let dir = &args.out;
    files::create_dir(dir)?;
    let sizes = Sizes::new(args.quick);
    let config = input::load_config(args.config.as_deref())?;
    let mut figures: Vec<(&'static str, FigureRef)> = Vec::new();
    let mut outputs = BTreeMap::new();
    let mut stages = Stages::new(10);

    // Figure 4.
    let compare = dir.join("compare");
    let force_comparison = stages.run("figure 4: the three controllers", || {
        crate::simulate::run(&SimulateArgs {
            controller: None,
            compare: true,
            misalignment_mm: "2,1".to_string(),
            config: args.config.clone(),
            seed: args.seed,
            out: compare.clone(),
        })?;
        ["stock", "linear", "nonlinear"]
            .iter()
            .map(|c| {
                let s = read_json(&compare.join(c).join("summary.json"))?;
                Ok(ForceSummary {
                    controller: c.to_string(),
                    peak_fz_n: f64_at(&s, "peak_force_n").unwrap_or(f64::NAN),
                    final_fz_n: s["steady_wrench"][2].as_f64().unwrap_or(f64::NAN),
                    inserted: s["inserted"].as_bool().unwrap_or(false),
                })
            })
            .collect::<Result<Vec<_>, CliError>>()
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
    let mut convergence = BTreeMap::new();
    for c in CONTROLLERS {
        let name = c.as_str();
        let data = dir.join("collections").join(name);
        stages.run(
            format!("collect {name} ({} episodes)", sizes.episodes),
            || {
                crate::collect::run(&CollectArgs {
                    controller: c,
                    episodes: sizes.episodes,
                    seed: args.seed,
                    config: args.config.clone(),
                    range_mm: "3,3".to_string(),
                    full: true,
                    shard: None,
                    threads: args.threads,
                    out: data.clone(),
                })
            },
        )?;
        outputs.insert(format!("collection_{name}"), rel(dir, &data));
        let out = dir.join("convergence").join(name);
        let summary = stages.run(format!("convergence {name}"), || {
            crate::convergence::run(&ConvergenceArgs {
                data: data.clone(),
                out: out.clone(),
                window_s: 1.0,
                eta: None,
            })?;
            let r = read_json(&out.join("convergence.json"))?;
            let at = r["converged_window"].as_u64().map(|k| k as usize);
            Ok(ConvergenceSummary {
                converged_s: f64_at(&r, "converged_s"),
                mean_fz_n: at.and_then(|k| r["windows"][k]["mean_fz_n"].as_f64()),
                eta_th_n: f64_at(&r, "eta_th").unwrap_or(f64::NAN),
                episodes: r["episodes"].as_u64().unwrap_or(0) as usize,
            })
        })?;
        convergence.insert(name.to_string(), summary);
        let short = if name == "linear" { "lac" } else { "nlac" };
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
    for c in CONTROLLERS {
        let name = c.as_str();
        let data = dir.join("collections").join(name);
        stages.run(format!("models and importances, {name}"), || {
            for set in [FeatureSet::Full, FeatureSet::Reduced] {
                let out = match set {
                    FeatureSet::Full => dir.join("models").join(name),
                    FeatureSet::Reduced => dir.join("models").join(format!("{name}-reduced")),
                };
                let trained = train::train(
                    &data,
                    set,
                    Scaling::Standard,
                    0.3,
                    None,
                    args.seed,
                    sizes.restarts,
                )?;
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
            let r = importance::importances(&data, FeatureSet::Full, 100, args.seed)?;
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

    // Vision.
    let vdir = dir.join("vision");
    let segmenter = vdir.join("segmenter.bin");
    let vision_summary = stages.run(
        format!(
            "vision: {} training images, segmenter, evaluation",
            sizes.vision_train
        ),
        || vision_stage(&vdir, &segmenter, &sizes, args.seed),
    )?;
    outputs.insert("vision".into(), rel(dir, &vdir));

    // Insertion.
    let mut insertion = Vec::new();
    stages.run(
        format!(
            "insertion: {} trials per controller, policy and estimator",
            sizes.trials
        ),
        || {
            for estimator in [insert::EstimatorName::Vision, insert::EstimatorName::Noisy] {
                for c in CONTROLLERS {
                    for policy in [
                        insert::PolicyName::Classifier,
                        insert::PolicyName::Regression,
                    ] {
                        let (summary, fig, name) =
                            insertion_run(dir, &segmenter, c, policy, estimator, &sizes, args)?;
                        insertion.push(summary);
                        figures.push(("insertion", fig));
                        outputs.insert(format!("insert_{name}"), format!("insert/{name}"));
                    }
                }
            }
            Ok(())
        },
    )?;

    let results = Results {
        schema_version: crate::results::SCHEMA_VERSION,
        program_version: env!("CARGO_PKG_VERSION"),
        quick: args.quick,
        seed: args.seed,
        episodes: sizes.episodes,
        force_comparison,
        convergence,
        learning,
        importance: importance_summary,
        vision: vision_summary,
        insertion,
        outputs,
    };
    let command = format!(
        "pih reproduce --out {}{}{}",
        dir.display(),
        if args.quick { " --quick" } else { "" },
        args.config
            .as_ref()
            .map_or(String::new(), |c| format!(" --config {}", c.display()))
    );
    let timings_so_far = stages.timings.clone();
    stages.run("results.json and index.html", || {
        files::write_json(&dir.join("results.json"), &results)?;
        let page = report::html(&Page {
            results: &results,
            figures: &figures,
            config_toml: &config.to_toml(),
            command: &command,
            timings: &timings_so_far,
        });
        files::write_atomic(&dir.join("index.html"), |w| {
            std::io::Write::write_all(w, page.as_bytes())
        })
    })?;
    stages.bar.finish_and_clear();
    let wall = started.elapsed().as_secs_f64();
    let mut timings: BTreeMap<String, f64> = stages.timings.iter().cloned().collect();
    timings.insert("total".into(), wall);
    files::write_json(&dir.join("timings.json"), &timings)?;
    Ok(summary(&results, dir, wall))
}

/// One `pih insert` run: the vision estimator (the default), or the noisy one (σ = 1 mm) that
/// isolates the force policy from vision.
fn insertion_run(
    dir: &Path,
    segmenter: &Path,
    c: CollectController,
    policy: insert::PolicyName,
    estimator: insert::EstimatorName,
    sizes: &Sizes,
    args: &ReproduceArgs,
) -> Result<(InsertionSummary, FigureRef, String), CliError> {
    let pname = match policy {
        insert::PolicyName::Classifier => "classifier",
        insert::PolicyName::Regression => "regression",
    };
    let ename = match estimator {
        insert::EstimatorName::Vision => "vision",
        insert::EstimatorName::Hough => "hough",
        insert::EstimatorName::Noisy => "noisy",
    };
    let name = format!("{}-{pname}-{ename}", c.as_str());
    let out = dir.join("insert").join(&name);
    insert::run(&insert::InsertArgs {
        controller: c,
        policy,
        trials: sizes.trials,
        models: dir.join("models").join(c.as_str()),
        estimator,
        vision_model: Some(segmenter.to_path_buf()),
        sigma_mm: insert::DEFAULT_SIGMA_MM,
        bias_mm: "0,0".into(),
        move_mode: insert::MoveName::Lift,
        seed: args.seed,
        config: args.config.clone(),
        policy_config: None,
        threads: args.threads,
        out: out.clone(),
    })?;
    let path = out.join("insert.json");
    let r: pih_insert::InsertReport = serde_json::from_value(read_json(&path)?)
        .map_err(|e| CliError::input(&path, e.to_string()))?;
    let fig = figure(
        dir,
        out.join("paths.png"),
        "correction paths",
        format!(
            "Corrective paths in the hole frame, {} controller, {pname} policy, estimator {}, {} trials",
            c.as_str(),
            r.estimator,
            sizes.trials
        ),
    );
    Ok((InsertionSummary::from(&r), fig, name))
}

fn vision_stage(
    vdir: &Path,
    segmenter: &Path,
    sizes: &Sizes,
    seed: u64,
) -> Result<VisionSummary, CliError> {
    use crate::vision::{
        DistractorLevel, EvalArgs, GenerateArgs, TrainArgs, VisionArgs, VisionCommand,
    };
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
    for (name, images, seed, distractors) in sets {
        vision::run(&VisionArgs {
            command: VisionCommand::Generate(GenerateArgs {
                images,
                seed,
                distractors,
                hard: false,
                out: vdir.join(name),
            }),
        })?;
    }
    vision::run(&VisionArgs {
        command: VisionCommand::Train(TrainArgs {
            data: vdir.join("train"),
            out: segmenter.to_path_buf(),
            seed,
            epochs: 12,
            steps: sizes.vision_steps,
            max_images: None,
        }),
    })?;
    let mut out = BTreeMap::new();
    for (set, data) in [("normal", "eval"), ("hard", "hard")] {
        let eval_dir = vdir.join(format!("eval-{set}"));
        vision::run(&VisionArgs {
            command: VisionCommand::Eval(EvalArgs {
                data: vdir.join(data),
                model: segmenter.to_path_buf(),
                out: eval_dir.clone(),
                match_radius_mm: 5.0,
            }),
        })?;
        let path = eval_dir.join("vision_eval.json");
        let v = read_json(&path)?;
        let mut methods = BTreeMap::new();
        for m in ["learned", "hough"] {
            let r: pih_vision::MethodReport = serde_json::from_value(v[m].clone())
                .map_err(|e| CliError::input(&path, format!("{m}: {e}")))?;
            methods.insert(m.to_string(), r);
        }
        out.insert(set.to_string(), methods);
    }
    Ok(VisionSummary {
        train_images: sizes.vision_train,
        eval_images: sizes.vision_eval,
        sets: out,
    })
}

fn summary(r: &Results, dir: &Path, wall: f64) -> String {
    let mut s = String::new();
    for (c, v) in &r.convergence {
        s.push_str(&format!(
            "convergence {c}: {} s at {} N\n",
            v.converged_s.map_or("never".into(), |t| format!("{t:.1}")),
            v.mean_fz_n.map_or("-".into(), |f| format!("{f:.2}"))
        ));
    }
    for l in &r.learning {
        s.push_str(&format!(
            "models {} {:?}: accuracy {:.3}/{:.3}, rmse {:.3}/{:.3} mm\n",
            l.controller,
            l.features,
            l.scores.accuracy_x,
            l.scores.accuracy_y,
            l.scores.rmse_x_mm,
            l.scores.rmse_y_mm
        ));
    }
    for (set, m) in &r.vision.sets {
        for (name, v) in m {
            s.push_str(&format!(
                "vision {set} {name}: detection {:.3}, false positives/image {:.3}, median {} mm\n",
                v.detection_rate,
                v.false_positives_per_image,
                v.error_median_mm.map_or("-".into(), |e| format!("{e:.2}"))
            ));
        }
    }
    for i in &r.insertion {
        s.push_str(&format!(
            "insert {} {} ({}): {}/{} inserted, {} corrections per success\n",
            i.controller,
            i.policy,
            i.estimator,
            i.successes,
            i.trials,
            i.mean_corrections.map_or("-".into(), |c| format!("{c:.2}"))
        ));
    }
    s.push_str(&format!(
        "wall time {wall:.1} s; wrote {}\n",
        dir.join("index.html").display()
    ));
    s
}
