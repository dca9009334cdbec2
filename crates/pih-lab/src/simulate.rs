//! Insertion attempts, one per controller asked for, each with its trace (`trace.csv`), summary
//! (`summary.json`) and force plots; several controllers on the same attempt also get the
//! comparison of figure 4 (`force_compare.png/.svg`). On the simulated test bed, or on a real
//! cell ([`CellChoice::Real`]): the same files either way, the attempt starting from the pose the
//! robot reports.

use std::path::{Path, PathBuf};

use pih_control::{Cell, ControllerName, Episode, Outcome, ToolLoad, TrajectoryParams};
use pih_core::{Valid, files};
use pih_sim::{Scenario, SimError, TestBedConfig, controller, start_episode};

use crate::cell::CellChoice;
use crate::error::LabError;
use crate::figures::{self, Envelope};
use crate::formats::summary::Summary;
use crate::formats::trace_csv;

/// What to simulate.
#[derive(Debug, Clone)]
pub struct SimulateParams {
    /// The test bed.
    pub config: Valid<TestBedConfig>,
    /// The controllers, each on the same attempt (one subfolder each when more than one).
    pub controllers: Vec<ControllerName>,
    /// Misalignment [ex, ey] at the start, mm (the paper samples each in [-3, 3]).
    pub misalignment_mm: [f64; 2],
    /// Seed of the sensor's noise.
    pub seed: u64,
    /// Where the attempts run. On a real cell the misalignment is where the user put the peg
    /// (it is recorded as given) and the seed is only recorded.
    pub cell: CellChoice,
}

/// One attempt's result.
#[derive(Debug, Clone)]
pub struct SimulatedAttempt {
    /// Its controller.
    pub controller: ControllerName,
    /// How it ended.
    pub outcome: Outcome,
    /// The files written for it.
    pub written: Vec<PathBuf>,
    /// Curves of fx, fy, fz, mx, my, mz against t (N, N·m; s).
    pub wrench: [Envelope; 6],
    /// On a real cell: the period of its cycles and our compute time in each.
    pub cycle_stats: Option<pih_cell::CycleStats>,
}

/// What a simulation wrote.
#[derive(Debug, Clone)]
pub struct SimulateReport {
    /// The attempts, in the order asked for.
    pub attempts: Vec<SimulatedAttempt>,
    /// The comparison figure (PNG, SVG), when more than one controller ran.
    pub comparison: Option<[PathBuf; 2]>,
}

impl SimulateParams {
    /// "misalignment (x, y) mm, seed n", for titles and reports.
    pub fn caption(&self) -> String {
        let [x, y] = self.misalignment_mm;
        format!("misalignment ({x}, {y}) mm, seed {}", self.seed)
    }
}

/// Runs the attempts and writes their files into `out` (one subfolder per controller when there
/// are several).
pub fn simulate(params: &SimulateParams, out: &Path) -> Result<SimulateReport, LabError> {
    let [x, y] = params.misalignment_mm;
    let scenario = Scenario::misaligned(x * 1e-3, y * 1e-3);
    files::create_dir(out)?;
    let single = params.controllers.len() == 1;
    let mut attempts = Vec::with_capacity(params.controllers.len());
    for &name in &params.controllers {
        let dir = if single {
            out.to_path_buf()
        } else {
            out.join(name.as_str())
        };
        attempts.push(attempt(params, name, &scenario, &dir)?);
    }
    let comparison = if single {
        None
    } else {
        let png = out.join("force_compare.png");
        let svg = out.join("force_compare.svg");
        let runs: Vec<(&str, &Envelope)> = attempts
            .iter()
            .map(|a| (a.controller.as_str(), &a.wrench[2]))
            .collect();
        let title = format!("F_z against time: {}", params.caption());
        figures::force::fz_compare(&runs, &title, &png, &svg)?;
        Some([png, svg])
    };
    Ok(SimulateReport {
        attempts,
        comparison,
    })
}

/// Runs `name` and writes its files into `dir`.
fn attempt(
    params: &SimulateParams,
    name: ControllerName,
    scenario: &Scenario,
    dir: &Path,
) -> Result<SimulatedAttempt, LabError> {
    match &params.cell {
        CellChoice::Simulated => {
            let cfg = &params.config;
            let episode = start_episode(cfg, controller(cfg, name), scenario, params.seed)
                .map_err(SimError::from)?;
            record(params, cfg, name, episode, dir)
        }
        CellChoice::Real(setup) => {
            let cfg = setup.config(&params.config)?;
            let trajectory: Valid<TrajectoryParams> = cfg.part();
            let tool: Valid<ToolLoad> = cfg.part();
            let safety = setup.safety(&cfg)?;
            let mut cell = setup.connect()?;
            let episode = Episode::start(
                &mut cell,
                controller(&cfg, name),
                &trajectory,
                &tool,
                &safety,
            )
            .map_err(|e| LabError::Cell(e.into()))?;
            let mut attempt = record(params, &cfg, name, episode, dir)?;
            attempt.cycle_stats = Some(cell.cycle_stats());
            Ok(attempt)
        }
    }
}

/// Runs `episode` to its end and writes its files into `dir`.
fn record<C: Cell>(
    params: &SimulateParams,
    cfg: &Valid<TestBedConfig>,
    name: ControllerName,
    mut episode: Episode<C>,
    dir: &Path,
) -> Result<SimulatedAttempt, LabError> {
    files::create_dir(dir)?;
    let mut wrench: [Envelope; 6] = Default::default();
    // The trace streams to disk as the attempt runs, so its length is bounded by the disk, not by
    // memory.
    let trace_path = dir.join("trace.csv");
    files::write_atomic(&trace_path, |out| {
        writeln!(out, "{}", trace_csv::HEADER)?;
        while let Some(sample) = episode.step().map_err(std::io::Error::other)? {
            trace_csv::write_row(out, &sample)?;
            for (curve, value) in wrench.iter_mut().zip(sample.wrench.iter()) {
                curve.push(sample.t, *value);
            }
        }
        Ok(())
    })?;
    let outcome = episode.outcome();
    let summary_path = dir.join("summary.json");
    let summary = Summary {
        cell: match &params.cell {
            CellChoice::Simulated => None,
            CellChoice::Real(setup) => Some(setup.name()),
        },
        ..Summary::new(
            name.as_str(),
            params.misalignment_mm,
            params.seed,
            &outcome,
            cfg,
        )
    };
    files::write_json(&summary_path, &summary)?;
    let png = dir.join("force.png");
    let svg = dir.join("force.svg");
    let title = format!("Sensed wrench, {}: {}", name.as_str(), params.caption());
    figures::force::force_panels(&wrench, &title, &png, &svg)?;
    Ok(SimulatedAttempt {
        controller: name,
        outcome,
        written: vec![trace_path, summary_path, png, svg],
        wrench,
        cycle_stats: None,
    })
}
