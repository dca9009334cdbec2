//! What a design writes: `design.json` (every evaluated point of both searches with its figures
//! of merit, the verifications, the evaluations each search needed), `design.toml` (the chosen
//! point as a configuration that `--config` takes) and the figures (`design_pareto`: time per
//! insertion against peak force for every point, the Pareto front marked; `design_traces`: the
//! chosen point's sensed force magnitude over a few verification attempts).

use std::path::{Path, PathBuf};

use pih_control::ControllerName;
use pih_core::files;
use serde::Serialize;

use super::evaluate::Evaluation;
use super::search::{best_feasible, evaluations_to};
use super::space::{DesignPoint, SearchSpace};
use super::{DesignParams, TARGET_FRACTION, files_of};
use crate::error::LabError;
use crate::figures::design::{ParetoFigure, TracesFigure};
use crate::figures::save_figure;

/// Version of `design.json`'s layout (2: each evaluation records its models and mean
/// corrections, the parameters the predictor and its training).
pub const SCHEMA_VERSION: u32 = 2;

/// The two searches of one controller.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ControllerSearch {
    /// The controller and its box.
    pub space: SearchSpace,
    /// The configuration's own point, on the searches' attempts.
    pub defaults: Evaluation,
    /// The grid's points, in the order evaluated.
    pub grid: Vec<Evaluation>,
    /// The Bayesian optimisation's points, in the order evaluated.
    pub bayes: Vec<Evaluation>,
    /// The grid's best feasible time per insertion, s.
    pub grid_best_s: Option<f64>,
    /// The Bayesian optimisation's best feasible time per insertion, s.
    pub bayes_best_s: Option<f64>,
    /// Within [`TARGET_FRACTION`] of the grid's best, s: what a search must reach.
    pub target_s: Option<f64>,
    /// Evaluations of the grid (it must evaluate all to know its best).
    pub grid_evaluations: usize,
    /// Evaluations after which the grid, in its order, first reached the target.
    pub grid_evaluations_to_target: Option<usize>,
    /// Evaluations after which the Bayesian optimisation first reached the target; None if it
    /// did not within its budget.
    pub bayes_evaluations_to_target: Option<usize>,
}

impl ControllerSearch {
    /// The record of the searches of `space`.
    pub fn new(
        space: SearchSpace,
        defaults: Evaluation,
        grid: Vec<Evaluation>,
        bayes: Vec<Evaluation>,
    ) -> Self {
        let grid_best_s = best_feasible(&grid);
        let target_s = grid_best_s.map(|b| b * (1.0 + TARGET_FRACTION));
        Self {
            space,
            grid_evaluations: grid.len(),
            grid_evaluations_to_target: target_s.and_then(|t| evaluations_to(&grid, t)),
            bayes_evaluations_to_target: target_s.and_then(|t| evaluations_to(&bayes, t)),
            bayes_best_s: best_feasible(&bayes),
            grid_best_s,
            target_s,
            defaults,
            grid,
            bayes,
        }
    }
}

/// `design.json`.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct DesignReport {
    /// [`SCHEMA_VERSION`].
    pub schema_version: u32,
    /// The program's version.
    pub program_version: &'static str,
    /// What was designed and how (SI units; the configuration included).
    pub params: DesignParams,
    /// The searches, one per controller.
    pub searches: Vec<ControllerSearch>,
    /// The points verified on fresh attempts, fastest first, until one was feasible.
    pub verifications: Vec<Evaluation>,
    /// The chosen point: the first verification that stayed feasible.
    pub chosen: Option<DesignPoint>,
    /// Its verification.
    pub verified: Option<Evaluation>,
    /// The configuration's own points (one per controller searched) on the same fresh attempts.
    pub defaults_verified: Vec<Evaluation>,
    /// The files written.
    #[serde(skip)]
    pub written: Vec<PathBuf>,
}

impl DesignReport {
    /// The report of a finished design.
    pub fn new(
        params: &DesignParams,
        searches: Vec<ControllerSearch>,
        verifications: Vec<Evaluation>,
        chosen: Option<usize>,
        defaults_verified: Vec<Evaluation>,
    ) -> Self {
        let verified = chosen.map(|i| verifications[i].clone());
        Self {
            schema_version: SCHEMA_VERSION,
            program_version: env!("CARGO_PKG_VERSION"),
            params: params.clone(),
            searches,
            chosen: verified.as_ref().map(|v| v.point),
            verified,
            verifications,
            defaults_verified,
            written: Vec::new(),
        }
    }

    /// The verification of the configuration's own point of `controller`.
    pub fn defaults_of(&self, controller: ControllerName) -> Option<&Evaluation> {
        self.defaults_verified
            .iter()
            .find(|e| e.point.controller == controller)
    }
}

/// The TOML table of the configuration file `path`, or an empty one.
pub fn read_table(path: Option<&Path>) -> Result<toml::Table, LabError> {
    let Some(path) = path else {
        return Ok(toml::Table::new());
    };
    let text = std::fs::read_to_string(path).map_err(|e| LabError::Config {
        path: path.to_path_buf(),
        message: format!("cannot read: {e}"),
    })?;
    toml::from_str(&text).map_err(|e| LabError::Config {
        path: path.to_path_buf(),
        message: e.message().to_string(),
    })
}

/// The sub-table `key` of `table`, created (or replacing a non-table) if needed.
fn table<'a>(table: &'a mut toml::Table, key: &str) -> &'a mut toml::Table {
    let entry = table
        .entry(key.to_string())
        .or_insert_with(|| toml::Value::Table(toml::Table::new()));
    if !entry.is_table() {
        *entry = toml::Value::Table(toml::Table::new());
    }
    match entry {
        toml::Value::Table(t) => t,
        _ => unreachable!("made a table above"),
    }
}

/// `point` written into `base` (the table of the configuration the design ran on): the
/// trajectory's speed and the controller's section.
pub fn config_table(
    point: &DesignPoint,
    params: &DesignParams,
    mut base: toml::Table,
) -> toml::Table {
    table(&mut base, "trajectory").insert("speed".into(), point.speed_m_s.into());
    let controllers = table(&mut base, "controllers");
    match point.controller {
        ControllerName::Linear | ControllerName::Stock => {
            let linear = table(controllers, "linear");
            let mut gain = params.config.controllers.linear.gain;
            gain[2] = point.gain;
            linear.insert(
                "gamma".into(),
                point
                    .gamma
                    .unwrap_or(params.config.controllers.linear.gamma)
                    .into(),
            );
            linear.insert(
                "gain".into(),
                toml::Value::Array(gain.iter().map(|&g| g.into()).collect()),
            );
        }
        ControllerName::Nonlinear => {
            let n = table(controllers, "nonlinear");
            n.insert("gain".into(), point.gain.into());
            n.insert("f_sat".into(), point.f_sat_n.unwrap_or(0.0).into());
        }
        ControllerName::BoundedNonlinear => {
            let n = table(controllers, "bounded_nonlinear");
            let f_sat = point.f_sat_n.unwrap_or(0.0);
            n.insert("gain".into(), point.gain.into());
            n.insert("f_sat".into(), f_sat.into());
            n.insert(
                "f_stop".into(),
                point
                    .f_stop_n
                    .unwrap_or(f_sat + super::space::STOP_MARGIN / point.gain)
                    .into(),
            );
        }
    }
    base
}

/// The text of `design.toml` for `point`.
pub fn config_text(
    point: &DesignPoint,
    params: &DesignParams,
    base_table: toml::Table,
    base: Option<&Path>,
) -> Result<String, LabError> {
    let table = config_table(point, params, base_table);
    let body = toml::to_string(&table).map_err(|e| LabError::failed("design.toml", e))?;
    let over = base.map_or_else(
        || "the preset's values".to_string(),
        |p| format!("{} (whose other fields it repeats)", p.display()),
    );
    Ok(format!(
        "# pih design: {}, peak force below {} N over {} verification attempts.\n\
         # Run it with `--config design.toml --controller {}` (same --preset as the design).\n\
         # SI units (m/s; linear gain m/N per cycle; nonlinear gain 1/N, forces N). Fields left\n\
         # out take {over}.\n\n{body}",
        point.describe(),
        params.max_force_n,
        params.verify_attempts,
        point.controller.as_str(),
    ))
}

/// Writes `design.json`, `design.toml` (when a point was chosen) and the figures.
pub fn write(
    report: &DesignReport,
    traces: &[Vec<[f64; 2]>],
    base_table: toml::Table,
    base: Option<&Path>,
    out: &Path,
) -> Result<Vec<PathBuf>, LabError> {
    let paths = files_of(out);
    let mut written = Vec::new();
    files::write_json(&paths[0], report)?;
    written.push(paths[0].clone());
    if let Some(point) = &report.chosen {
        let text = config_text(point, &report.params, base_table, base)?;
        files::write_bytes(&paths[1], text.as_bytes())?;
        written.push(paths[1].clone());
    }
    save_figure(&ParetoFigure { report }, &paths[2], &paths[3])?;
    written.extend([paths[2].clone(), paths[3].clone()]);
    if let Some(point) = &report.chosen {
        save_figure(
            &TracesFigure {
                point,
                traces,
                max_force_n: report.params.max_force_n,
            },
            &paths[4],
            &paths[5],
        )?;
        written.extend([paths[4].clone(), paths[5].clone()]);
    }
    Ok(written)
}
