//! The numerical convergence analysis of the paper (section V-B) on a
//! collection. F_z of every episode, aligned on its first row (all attempts start moving at the
//! same time), is cut into windows; per window the mean and twice the standard deviation are taken
//! in each episode, and across episodes the four statistics of criterion (3) with their changes
//! from the previous window. The first window where all four changes stay below η_th for two
//! consecutive windows is where the controller converged.

use std::path::{Path, PathBuf};

use pih_control::{ConvergenceParams, ETA_FLOOR, analyze, eta_from_noise};
use pih_core::params::ensure;
use pih_core::{InvalidParameter, Valid, Validate, files};
use rayon::prelude::*;

use crate::error::LabError;
use crate::figures::convergence::{self as plots, Zoom};
use crate::formats::convergence::{Report, SCHEMA_VERSION, Window};
use crate::formats::folder::{self, median};
use crate::formats::trace::COLUMNS;

/// Consecutive calm windows of the criterion (the paper: 2).
pub const CONSECUTIVE: usize = 2;
/// Length of the zoomed panel of the figures, s (the paper's captions).
pub const ZOOM_S: f64 = 15.0;

/// One episode's part of the analysis.
struct Series {
    fz: Vec<f64>,
    t0: f64,
    noise: f64,
}

/// How to analyse a collection.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AnalysisParams {
    /// Length of a window, s; rounded to whole control periods (at least two), at most 60 s.
    pub window_s: f64,
    /// η_th, N: largest change of each of the four statistics between windows. None: three
    /// standard errors of the change of a window mean of the sensor's noise (see
    /// [`eta_from_noise`]), the same rule for every controller.
    pub eta: Option<f64>,
}

impl Default for AnalysisParams {
    fn default() -> Self {
        Self {
            window_s: 1.0,
            eta: None,
        }
    }
}

impl Validate for AnalysisParams {
    fn validate(&self) -> Result<(), InvalidParameter> {
        let w = self.window_s;
        let allowed = "a length in s of at least two control periods and at most 60";
        ensure(
            w.is_finite() && w > 0.0 && w <= 60.0,
            "window_s",
            w,
            allowed,
        )?;
        if let Some(eta) = self.eta {
            ensure(
                eta.is_finite() && eta > 0.0,
                "eta",
                eta,
                "a finite number > 0 (N)",
            )?;
        }
        Ok(())
    }
}

/// Analyses the finished collection in `data` and writes `convergence.json` and figures 5-8
/// into `out`; returns the report and the files written.
pub fn convergence(
    data: &Path,
    params: &Valid<AnalysisParams>,
    out: &Path,
) -> Result<(Report, Vec<PathBuf>), LabError> {
    let meta = folder::read_meta(data)?;
    let identity = meta.identity();
    let dt = identity.config.timing.dt;
    let window = (params.window_s / dt).round();
    if window < 2.0 {
        let allowed = "a length in s of at least two control periods and at most 60";
        return Err(InvalidParameter::new("window_s", params.window_s, allowed).into());
    }
    let window = window as usize;
    let fz = COLUMNS.iter().position(|c| *c == "fz_n").unwrap_or(2);
    let slice: Vec<u64> = identity.slice().collect();
    let plans = folder::Plans::load(data, &identity)?;
    let series: Vec<Series> = slice
        .par_iter()
        .map(|&i| {
            let trace = folder::read_trace(data, &identity, &plans, i)?;
            let column = trace.column(fz);
            if let Some(r) = column.iter().position(|v| !v.is_finite()) {
                return Err(LabError::input(
                    &folder::trace_path(data, i),
                    format!(
                        "row {r} (t = {:.4} s): f_z is {}: the analysis needs finite forces in \
                         every row (a sensor fault recorded in the trace?)",
                        trace.header.t0_s + r as f64 * trace.header.dt_s,
                        column[r]
                    ),
                ));
            }
            Ok(Series {
                fz: column,
                t0: trace.header.t0_s,
                noise: trace.header.noise_std_n,
            })
        })
        .collect::<Result<_, LabError>>()?;
    let t0 = common_start(&series, &slice, data)?;
    let mut noises: Vec<f64> = series.iter().map(|s| s.noise).collect();
    let noise = median(&mut noises).unwrap_or(0.0);
    let (eta, eta_rule) = match params.eta {
        Some(eta) => (eta, "given: --eta".to_string()),
        None => (
            eta_from_noise(noise, window),
            format!(
                "eta_from_noise: 3·√2·σ/√n, three standard errors of the change of a window \
                 mean of white noise, with σ = {noise:.5} N (the median over episodes of the f_z \
                 noise measured in the tare) and n = {window} samples per window"
            ),
        ),
    };
    let criterion = ConvergenceParams {
        window,
        // Noise-free data (a configuration without sensor noise) gives 0: the floor asks for no
        // change the sensor could not resolve.
        eta: eta.max(ETA_FLOOR),
        consecutive: CONSECUTIVE,
        // The same contact level as the online criterion: calm free space is not convergence.
        min_mean: identity.signature.contact_force,
    };
    let slices: Vec<&[f64]> = series.iter().map(|s| s.fz.as_slice()).collect();
    let checked = criterion
        .check()
        .map_err(|e| LabError::input(data, e.to_string()))?;
    let analysis = analyze(&slices, &checked);
    let window_s = window as f64 * dt;
    // Times as the simulation computes them, control index × dt (row 0 is index k0), so window
    // bounds print as the samples' own times.
    let k0 = (t0 / dt).round();
    let at = |samples: usize| (k0 + samples as f64) * dt;
    let report = Report {
        schema_version: SCHEMA_VERSION,
        program_version: env!("CARGO_PKG_VERSION"),
        controller: identity.controller.clone(),
        episodes: series.len(),
        collection_full: identity.full,
        t0_s: t0,
        dt_s: dt,
        window_s,
        window_samples: window,
        consecutive: CONSECUTIVE,
        eta_th: criterion.eta,
        eta_rule,
        noise_std_median_n: noise,
        converged_s: analysis.converged_window.map(|k| at((k + 1) * window)),
        converged_window: analysis.converged_window,
        windows: analysis
            .windows
            .iter()
            .map(|w| Window {
                t_start_s: at(w.start),
                t_end_s: at(w.start + window),
                episodes: w.episodes,
                mean_fz_n: w.mean,
                mean_fz_ci95_n: w.mean_ci95,
                two_sigma_of_means_n: w.two_sigma_of_means,
                mean_two_sigma_fz_n: w.mean_two_sigma,
                mean_two_sigma_fz_ci95_n: w.mean_two_sigma_ci95,
                two_sigma_of_two_sigma_n: w.two_sigma_of_two_sigma,
                deltas_n: w.deltas,
                calm: w.calm,
            })
            .collect(),
    };
    files::create_dir(out)?;
    let json = out.join("convergence.json");
    files::write_json(&json, &report)?;
    let zoom = if identity.controller == "linear" {
        Zoom::Last(ZOOM_S)
    } else {
        Zoom::First(ZOOM_S)
    };
    let mut written: Vec<PathBuf> = vec![json];
    written.extend(plots::figures(&report, zoom, out)?);
    Ok((report, written))
}

/// The time of row 0, which every episode must share: the windows are aligned on it.
fn common_start(series: &[Series], slice: &[u64], data: &std::path::Path) -> Result<f64, LabError> {
    let mut with_rows = series.iter().zip(slice).filter(|(s, _)| !s.fz.is_empty());
    let Some((first, _)) = with_rows.next() else {
        return Ok(series.first().map_or(0.0, |s| s.t0));
    };
    for (s, &i) in with_rows {
        if (s.t0 - first.t0).abs() > 1e-9 {
            return Err(LabError::input(
                &folder::trace_path(data, i),
                format!(
                    "t0_s {} differs from the first episode's {}: windows cannot be aligned",
                    s.t0, first.t0
                ),
            ));
        }
    }
    Ok(first.t0)
}
