//! Insertion experiments with the policy of paper VI-B (`pih_insert`): N trials, each placing
//! the fixture at a random pose in the work area, estimating its hole, and letting the force
//! policy correct the misalignment with the models of [`crate::train`]. Writes `insert.json`
//! (the report), `run.json` (what was run, defaults filled in), and the corrective paths of all
//! trials in the hole's x-y plane (`paths.png`, `paths.svg`).
//!
//! On a real cell ([`insert_on`]) the trials run one after another in one session; each puts the
//! peg at its trial's initial misalignment (the estimator's error) from the taught hole
//! ([`crate::cell::reposition`]) and runs the policy from there. Only the noisy estimator applies
//! there: the camera estimators look at the simulated scene.

use std::path::{Path, PathBuf};
use std::time::Instant;

use nalgebra::Vector3;
use pih_control::{Accommodation, AnyController, ControlCycle, ControllerKind, ToolLoad};
use pih_core::params::ensure;
use pih_core::{Valid, Validate, files};
use pih_insert::{
    HoleEstimator, InsertParams, InsertReport, NoisyEstimator, PolicyParams, UniformEstimator,
    VisionEstimator, WorkArea, run_policy, run_trial_with, run_trials, summarise,
};
use pih_sim::TestBedConfig;
use pih_vision::{CameraParams, DetectParams, HoleDetector, SceneParams};
use serde::{Deserialize, Serialize};

use crate::cell::{CellChoice, RealSetup, reposition};
use crate::error::{LabError, one_line};
use crate::figures;
use crate::progress::{Progress, TaskKind};
use crate::threads::thread_pool;
use crate::{train, vision};

/// Default standard deviation of the noisy estimator, mm: about what the paper's vision front end
/// leaves (the hole found "in the vicinity", within the ±3 mm the models are trained on).
pub const DEFAULT_SIGMA_MM: f64 = 1.0;

/// Which hole estimator gives the first estimate.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[cfg_attr(feature = "clap", derive(clap::ValueEnum))]
#[serde(rename_all = "snake_case")]
pub enum EstimatorKind {
    /// The simulated RGB-D camera and the learned segmenter (a model written by
    /// `pih vision train`); the fixture is placed in the region the camera watches.
    Vision,
    /// The camera with the Hough-circle baseline instead of the segmenter (no model needed).
    Hough,
    /// The true hole position plus an isotropic Gaussian error and a bias: isolates the force
    /// policy from vision.
    Noisy,
    /// The true hole position plus an error uniform in ±range on each axis, as a collection
    /// draws its misalignments (the paper's ±3 mm).
    Uniform,
}

impl EstimatorKind {
    /// The name as reports spell it.
    pub fn as_str(self) -> &'static str {
        match self {
            Self::Vision => "vision",
            Self::Hough => "hough",
            Self::Noisy => "noisy",
            Self::Uniform => "uniform",
        }
    }
}

/// The hole estimator of an experiment, with its settings.
#[derive(Debug, Clone, PartialEq)]
pub struct EstimatorChoice {
    /// Which estimator.
    pub kind: EstimatorKind,
    /// [`EstimatorKind::Vision`]: the segmenter model file.
    pub vision_model: Option<PathBuf>,
    /// [`EstimatorKind::Noisy`]: standard deviation of the error on each axis, mm, in [0, 100].
    pub sigma_mm: f64,
    /// [`EstimatorKind::Noisy`]: constant bias of the estimate, mm, each within ±100.
    pub bias_mm: [f64; 2],
    /// [`EstimatorKind::Uniform`]: half-width of the error's square, mm, in (0, 100].
    pub range_mm: f64,
}

impl Default for EstimatorChoice {
    fn default() -> Self {
        Self {
            kind: EstimatorKind::Vision,
            vision_model: None,
            sigma_mm: DEFAULT_SIGMA_MM,
            bias_mm: [0.0; 2],
            range_mm: DEFAULT_RANGE_MM,
        }
    }
}

/// Default half-width of the uniform estimator's error, mm: the paper's collection range.
pub const DEFAULT_RANGE_MM: f64 = 3.0;

/// A policy file: a `[policy]` table with the fields of [`PolicyParams`] and an `[area]` table
/// with the fields of [`WorkArea`]; missing fields take their defaults.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct PolicyFile {
    /// The policy.
    pub policy: PolicyParams,
    /// Where the fixture is placed (a camera estimator replaces it with what it watches).
    pub area: WorkArea,
}

impl PolicyFile {
    /// Reads a policy file (TOML, SI units).
    pub fn read(path: &Path) -> Result<Self, LabError> {
        let text = std::fs::read_to_string(path)
            .map_err(|e| LabError::input(path, format!("cannot read the policy file: {e}")))?;
        toml::from_str(&text).map_err(|e| {
            LabError::input(
                path,
                format!("not a policy file ([policy], [area]): {}", e.message()),
            )
        })
    }
}

/// An insertion experiment.
#[derive(Debug, Clone)]
pub struct Experiment {
    /// The test bed.
    pub config: Valid<TestBedConfig>,
    /// The accommodation controller active during the attempts (the models should be trained on
    /// a collection of the same controller).
    pub controller: Accommodation,
    /// The policy and the work area.
    pub policy: PolicyFile,
    /// Where the policy file came from (named in its errors); None for the defaults.
    pub policy_source: Option<PathBuf>,
    /// Folder holding `model.json`, as `train` writes it.
    pub models: PathBuf,
    /// The hole estimator.
    pub estimator: EstimatorChoice,
    /// Number of trials.
    pub trials: u64,
    /// Seed: trial i draws its placement, sensor noise and estimator noise from its own stream.
    pub seed: u64,
    /// Worker threads (None: rayon's default). The results do not depend on it.
    pub threads: Option<usize>,
}

/// What an experiment did.
#[derive(Debug, Clone)]
pub struct ExperimentReport {
    /// The report, as written to `insert.json`.
    pub report: InsertReport,
    /// Wall time of the trials, s.
    pub wall_time_s: f64,
    /// Worker threads used.
    pub threads: usize,
}

/// `run.json`: what was run, so that the report can be regenerated.
#[derive(Debug, Serialize)]
struct RunRecord<'a> {
    schema_version: u32,
    program_version: &'static str,
    command: &'static str,
    controller: &'static str,
    models: &'a Path,
    estimator: &'a str,
    trials: u64,
    seed: u64,
    config_units: &'static str,
    config: &'a TestBedConfig,
    policy: &'a PolicyParams,
    area: &'a WorkArea,
}

/// An experiment's hole estimator, built and checked once: experiments over the same trials
/// can share it ([`PreparedEstimator::remembering`], then [`insert_with`]).
pub struct PreparedEstimator {
    estimator: Box<dyn HoleEstimator>,
    /// For a camera, the work area it watches (the fixture is placed there).
    area: Option<WorkArea>,
}

impl PreparedEstimator {
    /// The estimator of `choice` on the cell of `config`, its settings checked.
    pub fn new(choice: &EstimatorChoice, config: &TestBedConfig) -> Result<Self, LabError> {
        let (estimator, area) = estimator(choice, config)?;
        Ok(Self { estimator, area })
    }

    /// The same estimator, remembering its answers per trial
    /// ([`pih_insert::Remembering`]): experiments run with it over the same seed and trials
    /// observe each trial's scene once, with results identical to asking each time.
    pub fn remembering(self) -> Self {
        Self {
            estimator: Box::new(pih_insert::Remembering::new(self.estimator)),
            area: self.area,
        }
    }
}

/// The estimator chosen, and for a camera the work area it watches.
fn estimator(
    choice: &EstimatorChoice,
    config: &TestBedConfig,
) -> Result<(Box<dyn HoleEstimator>, Option<WorkArea>), LabError> {
    let calibration = pih_sim::realism::camera_calibration(&config.realism);
    let camera = |detector: HoleDetector, label: &str| {
        let est = VisionEstimator::new(
            detector,
            &CameraParams::default(),
            SceneParams::default(),
            label,
        )?
        .with_calibration(calibration)?;
        let area = est.work_area();
        Ok::<_, LabError>((Box::new(est) as Box<dyn HoleEstimator>, Some(area)))
    };
    match choice.kind {
        EstimatorKind::Vision => {
            let Some(path) = choice.vision_model.as_deref() else {
                return Err(pih_core::InvalidParameter::new(
                    "vision_model",
                    "",
                    "a segmenter model file (pih vision train --out FILE) with the vision \
                     estimator, or another estimator (hough, noisy)",
                )
                .into());
            };
            let segmenter = vision::load_model(path)?;
            camera(
                HoleDetector::learned(segmenter, DetectParams::default()),
                "vision(learned)",
            )
        }
        EstimatorKind::Hough => camera(
            HoleDetector::hough(DetectParams::default()),
            "vision(hough)",
        ),
        EstimatorKind::Noisy => {
            let s = choice.sigma_mm;
            ensure(
                s.is_finite() && (0.0..=100.0).contains(&s),
                "sigma_mm",
                s,
                "a number in [0, 100] (mm)",
            )?;
            let [bx, by] = choice.bias_mm;
            let ok = |b: f64| b.is_finite() && b.abs() <= 100.0;
            ensure(
                ok(bx) && ok(by),
                "bias_mm",
                format!("{bx},{by}"),
                "two numbers X,Y in mm, each within ±100",
            )?;
            let est = NoisyEstimator::new(s * 1e-3, [bx * 1e-3, by * 1e-3])?;
            Ok((Box::new(est), None))
        }
        EstimatorKind::Uniform => {
            let r = choice.range_mm;
            ensure(
                r.is_finite() && r > 0.0 && r <= 100.0,
                "range_mm",
                r,
                "a number in (0, 100] (mm)",
            )?;
            Ok((Box::new(UniformEstimator::new(r * 1e-3)?), None))
        }
    }
}

/// Runs the experiment on the simulated test bed and writes its files into `out`.
pub fn insert(
    experiment: &Experiment,
    out: &Path,
    progress: &dyn Progress,
) -> Result<ExperimentReport, LabError> {
    insert_on(experiment, &CellChoice::Simulated, out, progress)
}

/// Runs the experiment on the simulated test bed with an estimator built beforehand (shared by
/// experiments over the same trials); `experiment.estimator` is not read again.
pub fn insert_with(
    experiment: &Experiment,
    estimator: &PreparedEstimator,
    out: &Path,
    progress: &dyn Progress,
) -> Result<ExperimentReport, LabError> {
    run_experiment(
        experiment,
        &experiment.config,
        &CellChoice::Simulated,
        estimator,
        out,
        progress,
    )
}

/// Runs the experiment on `cell` and writes its files into `out`.
pub fn insert_on(
    experiment: &Experiment,
    cell: &CellChoice,
    out: &Path,
    progress: &dyn Progress,
) -> Result<ExperimentReport, LabError> {
    // Every input is checked before anything runs or is written.
    let config = &match cell {
        CellChoice::Simulated => experiment.config,
        CellChoice::Real(setup) => {
            if experiment.estimator.kind != EstimatorKind::Noisy {
                return Err(pih_core::InvalidParameter::new(
                    "estimator",
                    experiment.estimator.kind.as_str(),
                    "noisy on a real cell (the camera estimators look at the simulated scene)",
                )
                .into());
            }
            setup.config(&experiment.config)?
        }
    };
    let estimator = PreparedEstimator::new(&experiment.estimator, &experiment.config)?;
    run_experiment(experiment, config, cell, &estimator, out, progress)
}

/// Runs the experiment on `cell` (whose configuration is `config`) with `estimator`.
fn run_experiment(
    experiment: &Experiment,
    config: &Valid<TestBedConfig>,
    cell: &CellChoice,
    estimator: &PreparedEstimator,
    out: &Path,
    progress: &dyn Progress,
) -> Result<ExperimentReport, LabError> {
    let controller = config.controllers.kind(experiment.controller.controller());
    let (estimator, camera_area) = (&estimator.estimator, estimator.area);
    let file = experiment.policy;
    let params = InsertParams {
        config: **config,
        controller,
        policy: file.policy,
        // A camera estimator can only see the fixture where it looks.
        area: camera_area.unwrap_or(file.area),
    };
    let params = params.check().map_err(|e| {
        let path = experiment
            .policy_source
            .as_deref()
            .unwrap_or(Path::new("(defaults)"));
        LabError::input(path, one_line(&e.to_string()))
    })?;
    let model_path = experiment.models.join(train::MODEL_FILE);
    let model = train::read_model(&model_path)?;
    let pool = thread_pool(experiment.threads)?;
    files::create_dir(out)?;

    let started = Instant::now();
    let task = progress.task(TaskKind::Episodes, Some(experiment.trials), 0);
    let report = match cell {
        CellChoice::Simulated => pool.install(|| {
            run_trials(
                &params,
                &model,
                estimator.as_ref(),
                experiment.trials,
                experiment.seed,
                &|| task.advance(1),
            )
        })?,
        CellChoice::Real(setup) => {
            let records = on_real_cell(
                setup,
                &params,
                &model,
                estimator.as_ref(),
                experiment,
                &|| task.advance(1),
            )?;
            summarise(&params, estimator.name(), experiment.seed, records)
        }
    };
    drop(task);
    let wall_time_s = started.elapsed().as_secs_f64();

    files::write_json(&out.join("insert.json"), &report)?;
    files::write_json(
        &out.join("run.json"),
        &RunRecord {
            schema_version: 1,
            program_version: env!("CARGO_PKG_VERSION"),
            command: "insert",
            controller: experiment.controller.as_str(),
            models: &model_path,
            estimator: estimator.name(),
            trials: experiment.trials,
            seed: experiment.seed,
            config_units: "SI",
            config: &params.config,
            policy: &params.policy,
            area: &params.area,
        },
    )?;
    let (hole, peg) = (&params.config.hole, &params.config.peg);
    let clearance_mm = (hole.radius - peg.radius) * 1e3;
    let guide_mm = clearance_mm + (hole.chamfer + peg.chamfer) * 1e3;
    figures::paths::paths(
        &report,
        clearance_mm,
        guide_mm,
        &out.join("paths.png"),
        &out.join("paths.svg"),
    )?;
    Ok(ExperimentReport {
        report,
        wall_time_s,
        threads: pool.current_num_threads(),
    })
}

/// The trials of `experiment` one after another in one session on the real cell of `setup`.
fn on_real_cell(
    setup: &RealSetup,
    params: &Valid<InsertParams>,
    model: &pih_learn::MisalignmentModel,
    estimator: &dyn HoleEstimator,
    experiment: &Experiment,
    done: &dyn Fn(),
) -> Result<Vec<pih_insert::TrialRecord>, LabError> {
    let config: Valid<TestBedConfig> = params.part();
    let trajectory = config.part();
    let tool: Valid<ToolLoad> = config.part();
    let safety = setup.safety(&config)?;
    let mut cell = setup.connect()?;
    let mut last_command = None;
    let mut records = Vec::with_capacity(experiment.trials as usize);
    for i in 0..experiment.trials {
        let mut attempt = |e: nalgebra::Vector2<f64>, _sensor_seed| {
            let start = Vector3::new(e.x, e.y, config.trajectory.start_height);
            let speed = config.safety.retract_speed;
            reposition(&mut cell, last_command, start, speed, safety.max_step)?;
            let controller = AnyController::new(&params.part::<ControllerKind>());
            let cycle = ControlCycle::start(&mut cell, controller, &trajectory, &tool, &safety)?;
            let run = run_policy(cycle, &params.part(), &config.trajectory, model)?;
            last_command = Some(run.final_command);
            Ok(run)
        };
        records.push(run_trial_with(
            params,
            estimator,
            experiment.seed,
            i,
            &mut attempt,
        )?);
        done();
    }
    Ok(records)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_policy_file_takes_defaults() {
        let f: PolicyFile = toml::from_str("[policy]\nunit_step = 0.001\n").unwrap();
        assert_eq!(f.policy.unit_step, 0.001);
        assert_eq!(f.area, WorkArea::default());
        assert!(toml::from_str::<PolicyFile>("[policy]\nunit_stp = 1.0\n").is_err());
    }

    #[test]
    fn the_noisy_estimator_checks_its_settings() {
        let choice = |sigma_mm, bias_mm| EstimatorChoice {
            kind: EstimatorKind::Noisy,
            vision_model: None,
            sigma_mm,
            bias_mm,
            range_mm: DEFAULT_RANGE_MM,
        };
        let cfg = TestBedConfig::default();
        assert!(estimator(&choice(1.0, [0.5, -1.0]), &cfg).is_ok());
        for (s, b) in [(-1.0, [0.0; 2]), (f64::NAN, [0.0; 2]), (1.0, [200.0, 0.0])] {
            let e = estimator(&choice(s, b), &cfg).err().unwrap();
            assert!(e.is_input(), "{e}");
        }
        let vision = EstimatorChoice::default();
        let e = estimator(&vision, &cfg).err().unwrap();
        assert!(e.to_string().contains("vision_model"), "{e}");
        for r in [0.0, -1.0, f64::NAN, 200.0] {
            let uniform = EstimatorChoice {
                kind: EstimatorKind::Uniform,
                range_mm: r,
                ..EstimatorChoice::default()
            };
            let e = estimator(&uniform, &cfg).err().unwrap();
            assert!(e.to_string().contains("range_mm"), "{e}");
        }
    }
}
