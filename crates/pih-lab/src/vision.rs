//! The vision front end as experiments (paper VI-A): generate an RGB-D data set with labelme
//! annotations, train the hole segmenter, detect a hole in one frame, evaluate the segmenter
//! against the Hough baseline, and time them.

use std::path::{Path, PathBuf};
use std::time::Instant;

use nalgebra::Vector3;
use pih_core::files;
use pih_vision::dataset::{self, DATASET_SCHEMA_VERSION, DatasetInfo, GenerateParams, SampleNames};
use pih_vision::perception::eval::{EVAL_SCHEMA_VERSION, Evaluation, MethodReport};
use pih_vision::perception::features::{TrainSample, training_sample};
use pih_vision::perception::segmenter::{Segmenter, TrainParams, train};
use pih_vision::{DetectParams, Detection, DistractorLevel, Frame, HoleDetector, VisionError};
use rayon::prelude::*;
use serde::Serialize;

use crate::error::{LabError, one_line};
use crate::progress::{Progress, TaskKind};
use crate::threads::thread_pool;

/// A vision error about the input `path`, as a one-line input error.
fn input_err(path: &Path, e: &VisionError) -> LabError {
    // The library's file errors already name the file.
    let text = one_line(&e.to_string());
    match e {
        VisionError::Io { path, .. } | VisionError::Format { path, .. } => {
            let prefix = format!("\"{}\": ", path.display());
            LabError::input(path, text.strip_prefix(&prefix).unwrap_or(&text))
        }
        _ => LabError::input(path, text),
    }
}

/// A failure while running, about the output `path`.
fn run_err(path: &Path, e: VisionError) -> LabError {
    match e {
        VisionError::File(f) => LabError::File(f),
        e => LabError::failed(path.display().to_string(), e),
    }
}

/// What [`generate`] made.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GenerateReport {
    /// Images written.
    pub images: u64,
    /// Wall time, s.
    pub wall_time_s: f64,
}

/// Renders `images` images of the simulated D435 (image i from its own stream of `seed`, with
/// the distractors of `level`) into `out`: colour and depth PNGs, camera and labelme JSON per
/// image, and `dataset.json`.
pub fn generate(
    images: u64,
    seed: u64,
    level: DistractorLevel,
    out: &Path,
    progress: &dyn Progress,
) -> Result<GenerateReport, LabError> {
    let started = Instant::now();
    let mut params = GenerateParams {
        seed,
        ..Default::default()
    };
    params.scene.distractors = level.params();
    files::create_dir(out)?;
    let info = DatasetInfo {
        schema_version: DATASET_SCHEMA_VERSION,
        program_version: env!("CARGO_PKG_VERSION").into(),
        images,
        params,
    };
    refuse_another_set(out, &info)?;
    files::write_json(&out.join("dataset.json"), &info)?;
    let task = progress.task(TaskKind::Items("images"), Some(images), 0);
    let results: Vec<Result<(), LabError>> = (0..images)
        .into_par_iter()
        .map(|i| {
            let names = SampleNames::of_index(i);
            let g =
                dataset::generate(&params, i).map_err(|e| run_err(&out.join(&names.color), e))?;
            dataset::write_sample(out, &names, &g).map_err(|e| run_err(out, e))?;
            task.advance(1);
            Ok(())
        })
        .collect();
    drop(task);
    results.into_iter().collect::<Result<Vec<()>, _>>()?;
    Ok(GenerateReport {
        images,
        wall_time_s: started.elapsed().as_secs_f64(),
    })
}

/// Refuses a folder that holds another data set: one whose `dataset.json` describes other images,
/// or images without a `dataset.json`. The same set again is fine (it is rewritten as it was).
fn refuse_another_set(out: &Path, info: &DatasetInfo) -> Result<(), LabError> {
    let path = out.join("dataset.json");
    match std::fs::read(&path) {
        Ok(bytes) => {
            let theirs: serde_json::Value = serde_json::from_slice(&bytes)
                .map_err(|e| LabError::input(&path, format!("not a dataset.json: {e}")))?;
            let ours =
                serde_json::to_value(info).map_err(|e| LabError::failed("dataset.json", e))?;
            if theirs != ours {
                return Err(LabError::input(
                    out,
                    "holds another data set (its dataset.json differs in images, seed or \
                     scene): use another --out, or the same flags to write it again",
                ));
            }
        }
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => {
            let images = dataset::list(out).map_err(|e| input_err(out, &e))?;
            if !images.is_empty() {
                return Err(LabError::input(
                    out,
                    format!(
                        "holds {} images but no dataset.json: they cannot be told from another \
                         set's; use an empty --out",
                        images.len()
                    ),
                ));
            }
        }
        Err(e) => return Err(LabError::input(&path, format!("cannot read: {e}"))),
    }
    Ok(())
}

/// Loads the training samples of a folder, in stem order (at most `max`).
fn load_samples(
    dir: &Path,
    max: Option<usize>,
    progress: &dyn Progress,
) -> Result<Vec<TrainSample>, LabError> {
    let mut stems = dataset::list(dir).map_err(|e| input_err(dir, &e))?;
    if stems.is_empty() {
        return Err(LabError::input(
            dir,
            "no images (STEM_camera.json with STEM.png, STEM_depth.png, STEM.json) in the folder",
        ));
    }
    if let Some(m) = max {
        stems.truncate(m);
    }
    let task = progress.task(
        TaskKind::Items("images loaded"),
        Some(stems.len() as u64),
        0,
    );
    stems
        .par_iter()
        .map(|stem| {
            let item = dataset::load(dir, stem).map_err(|e| input_err(dir, &e))?;
            let Some(ann) = item.annotation else {
                return Err(LabError::input(
                    &dir.join(SampleNames::of_stem(stem).labelme),
                    "missing: training needs a labelme annotation for every image",
                ));
            };
            let s =
                training_sample(&item.frame, &ann).map_err(|e| input_err(&dir.join(stem), &e))?;
            task.advance(1);
            Ok(s)
        })
        .collect()
}

/// How to train the segmenter.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SegmenterTraining {
    /// Seed of the initial weights, crops and flips: the same seed and data give the same file.
    pub seed: u64,
    /// Passes over the images.
    pub epochs: usize,
    /// Stop after this many optimisation steps (None: all epochs).
    pub steps: Option<usize>,
    /// Use only the first N images of the folder.
    pub max_images: Option<usize>,
}

impl Default for SegmenterTraining {
    fn default() -> Self {
        Self {
            seed: 1,
            epochs: TrainParams::default().epochs,
            steps: None,
            max_images: None,
        }
    }
}

/// What [`train_segmenter`] did.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TrainReport {
    /// Images trained on.
    pub images: usize,
    /// Time to load them, s.
    pub load_s: f64,
    /// Time to train, s.
    pub train_s: f64,
    /// Optimisation steps.
    pub steps: usize,
    /// Mean loss over the first steps.
    pub first_loss: f64,
    /// Mean loss over the last steps.
    pub final_loss: f64,
}

/// Trains the hole segmenter on the images of `data` (with their labelme annotations) and writes
/// the model to `out`.
pub fn train_segmenter(
    data: &Path,
    out: &Path,
    params: &SegmenterTraining,
    progress: &dyn Progress,
) -> Result<TrainReport, LabError> {
    let loading = Instant::now();
    let samples = load_samples(data, params.max_images, progress)?;
    let load_s = loading.elapsed().as_secs_f64();
    let train_params = TrainParams {
        seed: params.seed,
        epochs: params.epochs,
        max_steps: params.steps.unwrap_or(0),
        ..Default::default()
    };
    let started = Instant::now();
    let task = progress.task(TaskKind::Items("steps"), None, 0);
    // rayon's default threads: each crop of a batch is one task (milliseconds of work), and the
    // batch's gradients are summed in its order, so the model file does not depend on the
    // thread count.
    let pool = thread_pool(None)?;
    let segmenter = pool
        .install(|| {
            train(&samples, &train_params, &mut |p| {
                task.set_total(p.steps as u64);
                task.set_done(p.step as u64);
                task.message(&format!("loss {:.4}", p.loss_avg));
            })
        })
        .map_err(|e| run_err(out, e))?;
    drop(task);
    let train_s = started.elapsed().as_secs_f64();
    let bytes = segmenter.to_bytes().map_err(|e| run_err(out, e))?;
    if let Some(parent) = out.parent().filter(|p| !p.as_os_str().is_empty()) {
        files::create_dir(parent)?;
    }
    files::write_bytes(out, &bytes)?;
    let s = segmenter.summary.as_ref();
    Ok(TrainReport {
        images: samples.len(),
        load_s,
        train_s,
        steps: s.map_or(0, |s| s.steps),
        first_loss: s.map_or(f64::NAN, |s| s.first_loss),
        final_loss: s.map_or(f64::NAN, |s| s.final_loss),
    })
}

/// Reads a segmenter model file; a missing, corrupt or other-version file is an input error.
pub fn load_model(path: &Path) -> Result<Segmenter, LabError> {
    Segmenter::load(path).map_err(|e| input_err(path, &e))
}

/// A detection in the units a person reads (mm).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct DetectionMm {
    /// The hole's centre in W, mm.
    pub centre_w_mm: [f64; 3],
    /// The fitted radius, mm.
    pub radius_mm: f64,
    /// The detector's confidence, in [0, 1].
    pub confidence: f64,
    /// The candidate's pixel (column, row).
    pub pixel: [f64; 2],
}

/// The detections in mm, in the detector's order (most confident first).
pub fn to_mm(list: &[Detection]) -> Vec<DetectionMm> {
    list.iter()
        .map(|d| DetectionMm {
            centre_w_mm: [d.centre_w.x * 1e3, d.centre_w.y * 1e3, d.centre_w.z * 1e3],
            radius_mm: d.radius_m * 1e3,
            confidence: d.confidence,
            pixel: d.pixel,
        })
        .collect()
}

/// Reads one RGB-D frame (colour PNG, 16-bit depth PNG, camera JSON).
pub fn read_frame(color: &Path, depth: &Path, camera: &Path) -> Result<Frame, LabError> {
    let (frame, _) = pih_vision::dataset::codec::read_frame(color, depth, camera)
        .map_err(|e| input_err(color, &e))?;
    Ok(frame)
}

/// Runs `detector` on `frame` (read from `color` and `depth`, named in errors).
pub fn detect(
    detector: &HoleDetector,
    frame: &Frame,
    color: &Path,
    depth: &Path,
) -> Result<Vec<Detection>, LabError> {
    detector.detect(frame).map_err(|e| match e {
        VisionError::NoDepth { .. } => LabError::input(depth, format!("no detection: {e}")),
        e => input_err(color, &e),
    })
}

/// `vision_eval.json`.
#[derive(Debug, Clone, Serialize)]
pub struct EvalFile {
    /// Layout version.
    pub schema_version: u32,
    /// Version of the program that wrote it.
    pub program_version: String,
    /// The evaluated folder.
    pub data: String,
    /// The segmenter model.
    pub model: String,
    /// A detection within this distance of the true centre is the hole, mm.
    pub match_radius_mm: f64,
    /// The learned segmenter's figures.
    pub learned: MethodReport,
    /// The Hough baseline's figures.
    pub hough: MethodReport,
    /// Per image: the truth and each method's detections (mm), to look into failures.
    pub per_image: Vec<ImageResult>,
}

/// One image of an evaluation.
#[derive(Debug, Clone, Serialize)]
pub struct ImageResult {
    /// The image's stem.
    pub stem: String,
    /// The true hole centre in W, mm.
    pub hole_centre_w_mm: [f64; 3],
    /// The learned segmenter's detections.
    pub learned: Vec<DetectionMm>,
    /// The Hough baseline's detections.
    pub hough: Vec<DetectionMm>,
}

/// Evaluates the segmenter in `model` and the Hough baseline on the generated set `data` (a
/// detection within `match_radius_mm` of the truth is the hole) and writes `vision_eval.json`
/// into `out`; returns the file's content and its path.
pub fn evaluate(
    data: &Path,
    model: &Path,
    match_radius_mm: f64,
    out: &Path,
    progress: &dyn Progress,
) -> Result<(EvalFile, PathBuf), LabError> {
    pih_core::params::in_range(
        "match_radius_mm",
        match_radius_mm,
        f64::MIN_POSITIVE..=50.0,
        "a number in (0, 50]",
    )?;
    let learned = HoleDetector::learned(load_model(model)?, DetectParams::default());
    let hough = HoleDetector::hough(DetectParams::default());
    let dir = data;
    let stems = dataset::list(dir).map_err(|e| input_err(dir, &e))?;
    if stems.is_empty() {
        return Err(LabError::input(
            dir,
            "no images (STEM_camera.json …) in the folder",
        ));
    }
    files::create_dir(out)?;
    let task = progress.task(TaskKind::Items("images"), Some(stems.len() as u64), 0);
    type Outcome = (Vec<Detection>, Vec<Detection>, Vector3<f64>);
    let outcomes: Result<Vec<Outcome>, LabError> = stems
        .par_iter()
        .map(|stem| {
            let item = dataset::load(dir, stem).map_err(|e| input_err(dir, &e))?;
            let Some(truth) = item.truth else {
                return Err(LabError::input(
                    &dir.join(SampleNames::of_stem(stem).camera),
                    "has no truth (hole_centre_w_mm): eval needs a generated set",
                ));
            };
            let t = Vector3::from(truth.hole_centre_w_mm) * 1e-3;
            let detect = |d: &HoleDetector| -> Result<Vec<Detection>, LabError> {
                match d.detect(&item.frame) {
                    Ok(v) => Ok(v),
                    Err(VisionError::NoDepth { .. }) => Ok(Vec::new()),
                    Err(e) => Err(input_err(&dir.join(stem), &e)),
                }
            };
            let (l, h) = (detect(&learned)?, detect(&hough)?);
            task.advance(1);
            Ok((l, h, t))
        })
        .collect();
    drop(task);
    let outcomes = outcomes?;
    let radius = match_radius_mm * 1e-3;
    let (mut el, mut eh) = (Evaluation::new(radius), Evaluation::new(radius));
    for (l, h, t) in &outcomes {
        el.add(l, t);
        eh.add(h, t);
    }
    let file = EvalFile {
        schema_version: EVAL_SCHEMA_VERSION,
        program_version: env!("CARGO_PKG_VERSION").into(),
        data: dir.display().to_string(),
        model: model.display().to_string(),
        match_radius_mm,
        learned: el.report(),
        hough: eh.report(),
        per_image: stems
            .iter()
            .zip(&outcomes)
            .map(|(stem, (l, h, t))| ImageResult {
                stem: stem.clone(),
                hole_centre_w_mm: [t.x * 1e3, t.y * 1e3, t.z * 1e3],
                learned: to_mm(l),
                hough: to_mm(h),
            })
            .collect(),
    };
    let path = out.join("vision_eval.json");
    files::write_json(&path, &file)?;
    Ok((file, path))
}

/// What [`bench`] measured (medians over the frames), ms and s.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct BenchReport {
    /// Layout version.
    pub schema_version: u32,
    /// Frames timed per method.
    pub frames: u64,
    /// Rendering one frame, ms.
    pub render_ms_median: f64,
    /// Segmenter + localisation per frame, one thread, ms.
    pub learned_ms_median: f64,
    /// The segmenter alone per frame, ms.
    pub learned_segmenter_ms_median: f64,
    /// Hough + localisation per frame, ms.
    pub hough_ms_median: f64,
    /// Images of the training measurement.
    pub train_images: u64,
    /// Optimisation steps of one epoch.
    pub train_steps: usize,
    /// Wall time of one epoch on one thread, s.
    pub train_s: f64,
    /// One step on one thread, ms.
    pub train_ms_per_step: f64,
    /// One image of one epoch on one thread, s.
    pub train_s_per_image_epoch: f64,
    /// One step on all threads, ms.
    pub train_all_threads_ms_per_step: f64,
    /// rayon's default thread count.
    pub threads_all: usize,
}

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    if v.is_empty() {
        f64::NAN
    } else {
        v[v.len() / 2]
    }
}

/// Times inference per frame on one thread (segmenter + localisation, the segmenter alone,
/// Hough), rendering, and one epoch of training on `train_images` images (one thread, then all),
/// over `frames` frames; with `model` its segmenter, else the one trained here.
pub fn bench(
    model: Option<&Path>,
    frames: u64,
    train_images: u64,
) -> Result<BenchReport, LabError> {
    let params = GenerateParams {
        seed: 9001,
        ..Default::default()
    };
    let fail = |e: VisionError| LabError::failed("vision bench", e);
    let n_train = train_images;
    let gens: Vec<dataset::Generated> = (0..n_train.max(frames))
        .into_par_iter()
        .map(|i| dataset::generate(&params, i))
        .collect::<Result<_, _>>()
        .map_err(fail)?;
    let render_ms = {
        let t = Instant::now();
        dataset::generate(&params, 0).map_err(fail)?;
        t.elapsed().as_secs_f64() * 1e3
    };
    let samples: Vec<TrainSample> = gens[..n_train as usize]
        .iter()
        .map(|g| training_sample(&g.frame, &g.annotation))
        .collect::<Result<_, _>>()
        .map_err(fail)?;
    let tp = TrainParams {
        epochs: 1,
        ..Default::default()
    };
    // Training as `pih vision train` runs it (one thread), then on rayon's default threads.
    let one = rayon::ThreadPoolBuilder::new()
        .num_threads(1)
        .build()
        .map_err(|e| LabError::Threads {
            threads: 1,
            message: e.to_string(),
        })?;
    let t = Instant::now();
    let trained = one
        .install(|| train(&samples, &tp, &mut |_| {}))
        .map_err(fail)?;
    let train_s = t.elapsed().as_secs_f64();
    let t = Instant::now();
    train(&samples, &tp, &mut |_| {}).map_err(fail)?;
    let train_all_s = t.elapsed().as_secs_f64();
    let steps = trained.summary.map_or(0, |s| s.steps);
    let seg = match model {
        Some(p) => load_model(p)?,
        None => trained,
    };
    let learned = HoleDetector::learned(seg.clone(), DetectParams::default());
    let hough = HoleDetector::hough(DetectParams::default());
    // Inference on one thread: a pool of one (the segmenter's network runs on the calling thread).
    let pool = one;
    let (mut tl, mut ts, mut th) = (Vec::new(), Vec::new(), Vec::new());
    pool.install(|| -> Result<(), LabError> {
        for g in gens.iter().take(frames as usize) {
            let t = Instant::now();
            let _ = learned.detect(&g.frame);
            tl.push(t.elapsed().as_secs_f64() * 1e3);
            let t = Instant::now();
            let cam = g.frame.check().map_err(fail)?;
            let input =
                pih_vision::perception::features::network_input(&g.frame, &cam).map_err(fail)?;
            seg.probabilities(&input).map_err(fail)?;
            ts.push(t.elapsed().as_secs_f64() * 1e3);
            let t = Instant::now();
            let _ = hough.detect(&g.frame);
            th.push(t.elapsed().as_secs_f64() * 1e3);
        }
        Ok(())
    })?;
    let report = BenchReport {
        schema_version: 1,
        frames,
        render_ms_median: render_ms,
        learned_ms_median: median(tl),
        learned_segmenter_ms_median: median(ts),
        hough_ms_median: median(th),
        train_images: n_train,
        train_steps: steps,
        train_s,
        train_ms_per_step: train_s / steps.max(1) as f64 * 1e3,
        train_s_per_image_epoch: train_s / n_train as f64,
        train_all_threads_ms_per_step: train_all_s / steps.max(1) as f64 * 1e3,
        threads_all: rayon::current_num_threads(),
    };
    Ok(report)
}
