//! A long attempt of eq. (2) and of its bounded variant on the same scenario and seed (`pih
//! simulate --creep`): eq. (2)'s force creeps past f_sat as f_sat + ln(1 + K_a K_s v t)/K_a, t
//! from when it reached f_sat ([`pih_control::bounds::nonlinear_creep`]); the bounded variant's
//! settles at f_stop and stays under its bound f_stop + δ̄ + (d + 1) K_s v dt
//! ([`pih_control::bounds::bounded_nonlinear_bound`]). Writes `creep.csv` (1 s means of F_z),
//! `creep.json` (the numbers) and `creep.png/.svg` (the figure).

use std::path::{Path, PathBuf};

use pih_control::ControllerName;
use pih_control::bounds::{bounded_nonlinear_bound, nonlinear_creep};
use pih_core::{Valid, Validate, files};
use pih_sim::{Scenario, SimError, TestBedConfig, controller, start_episode};
use serde::Serialize;

use crate::error::LabError;
use crate::figures;
use crate::sweep::NOISE_SIGMAS;

/// What to run.
#[derive(Debug, Clone)]
pub struct CreepParams {
    /// The test bed; its trajectory's duration is replaced by `duration_s`.
    pub config: Valid<TestBedConfig>,
    /// Misalignment [ex, ey] at the start, mm.
    pub misalignment_mm: [f64; 2],
    /// Seed of the sensor's noise, the same for both attempts.
    pub seed: u64,
    /// Length of each attempt after the tare, s (within what `trajectory.duration` accepts).
    pub duration_s: f64,
}

/// Length of the windows whose mean F_z the figure and the table show, s (criterion 3's).
pub const WINDOW_S: f64 = 1.0;

/// Times (s from the start of the attempt) at which [`CreepRun::at`] reports the force.
pub const REPORT_TIMES_S: [f64; 4] = [10.0, 30.0, 300.0, 3600.0];

/// One controller's long attempt.
#[derive(Debug, Clone, Serialize)]
pub struct CreepRun {
    /// Its controller.
    pub controller: ControllerName,
    /// Mean compensated F_z (N) of each [`WINDOW_S`] window [k W, (k + 1) W) of time from the
    /// start of the attempt (s), by the window's end time (s).
    pub means: Vec<(f64, f64)>,
    /// Largest single reading of F_z, N (noise included).
    pub peak_n: f64,
    /// Largest window mean of F_z, N.
    pub peak_mean_n: f64,
    /// When F_z first passed 1 N, s from the start of the attempt: the contact.
    pub contact_s: Option<f64>,
    /// When F_z first reached f_sat, s from the start of the attempt: where eq. (2)'s creep
    /// begins.
    pub f_sat_s: Option<f64>,
    /// (t in s, the window mean ending there in N) at each of [`REPORT_TIMES_S`] the attempt
    /// reached.
    pub at: Vec<(f64, f64)>,
}

/// What the comparison found and wrote.
#[derive(Debug, Clone, Serialize)]
pub struct CreepReport {
    /// Schema of `creep.json`.
    pub schema_version: u32,
    /// Eq. (2)'s attempt.
    pub nonlinear: CreepRun,
    /// The bounded variant's attempt.
    pub bounded: CreepRun,
    /// The bounded variant's stated bound on the test bed, N: f_stop + 7 σ_z + (d + 1) K_s v dt.
    pub bound_n: f64,
    /// Its terms: f_stop (N), the noise margin 7 σ_z (N), the cycles of delay d, K_s v dt (N).
    pub bound_terms: BoundTerms,
    /// Eq. (2)'s predicted force at each of [`REPORT_TIMES_S`] (t in s, N), from when its force
    /// reached f_sat.
    pub predicted: Vec<(f64, f64)>,
    /// When eq. (2)'s 1 s mean first passed the bounded variant's bound, s from the start of
    /// the attempt, if it did.
    pub nonlinear_passes_bound_s: Option<f64>,
    /// When the bounded variant's 1 s mean first passed its bound, if it did (it should not).
    pub bounded_passes_bound_s: Option<f64>,
    /// The files written.
    #[serde(skip)]
    pub written: Vec<PathBuf>,
}

/// The terms of [`CreepReport::bound_n`].
#[derive(Debug, Clone, Copy, Serialize)]
pub struct BoundTerms {
    /// Where the schedule is zero, N.
    pub f_stop_n: f64,
    /// The sensor-noise margin, N: 7 standard deviations of F_z's noise.
    pub noise_n: f64,
    /// Cycles between a command and the reading that shows it (link delays and the robot's lag).
    pub delay: usize,
    /// The force one cycle's advance adds, K_s v dt, N.
    pub step_n: f64,
}

impl CreepReport {
    /// Eq. (2)'s predicted force (N) at `t` (s from the start of the attempt); NaN before its
    /// force reached f_sat.
    pub fn predicted_at(&self, cfg: &TestBedConfig, t: f64) -> f64 {
        predicted(cfg, self.nonlinear.f_sat_s, t)
    }
}

/// Eq. (2)'s force at `t` from f_sat at `start` (s), with the robot's stiffness along z.
fn predicted(cfg: &TestBedConfig, start: Option<f64>, t: f64) -> f64 {
    match start {
        Some(c) if t >= c => nonlinear_creep(
            &cfg.controllers.nonlinear,
            cfg.stiffness.translational[2],
            cfg.trajectory.speed,
            t - c,
        ),
        _ => f64::NAN,
    }
}

/// Runs both attempts and writes `creep.csv`, `creep.json` and `creep.png/.svg` into `out`.
pub fn creep(params: &CreepParams, out: &Path) -> Result<CreepReport, LabError> {
    let mut cfg = params.config.into_inner();
    cfg.trajectory.duration = params.duration_s;
    let cfg = cfg.check()?;
    let [x, y] = params.misalignment_mm;
    let scenario = Scenario::misaligned(x * 1e-3, y * 1e-3);
    files::create_dir(out)?;
    let nonlinear = run(&cfg, ControllerName::Nonlinear, &scenario, params.seed)?;
    let bounded = run(
        &cfg,
        ControllerName::BoundedNonlinear,
        &scenario,
        params.seed,
    )?;

    let b = &cfg.controllers.bounded_nonlinear;
    let k_s = cfg.stiffness.translational[2];
    let step = cfg.trajectory.speed * cfg.timing.dt;
    let terms = BoundTerms {
        f_stop_n: b.f_stop,
        noise_n: NOISE_SIGMAS * cfg.sensor.noise_std[2],
        delay: cfg.loop_delay(2),
        step_n: k_s * step,
    };
    let bound_n = bounded_nonlinear_bound(b, k_s, step, terms.delay, terms.noise_n);
    let predicted_pts = REPORT_TIMES_S
        .iter()
        .filter(|&&t| t <= cfg.trajectory.tare_time + params.duration_s)
        .map(|&t| (t, predicted(&cfg, nonlinear.f_sat_s, t)))
        .collect();

    let csv = out.join("creep.csv");
    files::write_atomic(&csv, |w| {
        writeln!(
            w,
            "t_s,nonlinear_fz_n,bounded_nonlinear_fz_n,predicted_fz_n,bound_n"
        )?;
        for (a, b) in nonlinear.means.iter().zip(&bounded.means) {
            let p = predicted(&cfg, nonlinear.f_sat_s, a.0);
            let p = if p.is_finite() {
                format!("{p:.6}")
            } else {
                String::new()
            };
            writeln!(w, "{:.3},{:.6},{:.6},{p},{:.6}", a.0, a.1, b.1, bound_n)?;
        }
        Ok(())
    })?;
    let passes = |run: &CreepRun| run.means.iter().find(|m| m.1 > bound_n).map(|m| m.0);
    let mut report = CreepReport {
        schema_version: 1,
        nonlinear_passes_bound_s: passes(&nonlinear),
        bounded_passes_bound_s: passes(&bounded),
        nonlinear,
        bounded,
        bound_n,
        bound_terms: terms,
        predicted: predicted_pts,
        written: Vec::new(),
    };
    let json = out.join("creep.json");
    files::write_json(&json, &report)?;
    let png = out.join("creep.png");
    let svg = out.join("creep.svg");
    let curve: Vec<(f64, f64)> = report
        .nonlinear
        .means
        .iter()
        .map(|&(t, _)| (t, predicted(&cfg, report.nonlinear.f_sat_s, t)))
        .filter(|p| p.1.is_finite())
        .collect();
    let figure = figures::creep::CreepFigure {
        title: format!(
            "F_z over {} s, 1 s means: misalignment ({x}, {y}) mm, seed {}",
            params.duration_s, params.seed
        ),
        nonlinear: &report.nonlinear.means,
        bounded: &report.bounded.means,
        predicted: &curve,
        f_sat: cfg.controllers.nonlinear.f_sat,
        f_stop: b.f_stop,
        bound: bound_n,
    };
    figures::save_figure(&figure, &png, &svg)?;
    report.written = vec![csv, json, png, svg];
    Ok(report)
}

/// One attempt of `name`, its F_z reduced to window means.
fn run(
    cfg: &Valid<TestBedConfig>,
    name: ControllerName,
    scenario: &Scenario,
    seed: u64,
) -> Result<CreepRun, LabError> {
    let mut episode =
        start_episode(cfg, controller(cfg, name), scenario, seed).map_err(SimError::from)?;
    let f_sat = cfg.controllers.nonlinear.f_sat;
    let (mut sum, mut count, mut window) = (0.0, 0usize, 0.0f64);
    let mut means = Vec::new();
    let (mut peak_n, mut contact_s, mut f_sat_s) = (f64::NEG_INFINITY, None, None);
    while let Some(s) = episode
        .step()
        .map_err(|e| LabError::Sim(SimError::from(e)))?
    {
        let fz = s.wrench[2];
        peak_n = peak_n.max(fz);
        if contact_s.is_none() && fz > 1.0 {
            contact_s = Some(s.t);
        }
        if f_sat_s.is_none() && fz >= f_sat {
            f_sat_s = Some(s.t);
        }
        let w = (s.t / WINDOW_S).floor();
        if w != window && count > 0 {
            means.push(((window + 1.0) * WINDOW_S, sum / count as f64));
            (sum, count) = (0.0, 0);
        }
        window = w;
        sum += fz;
        count += 1;
    }
    if count > 0 {
        means.push(((window + 1.0) * WINDOW_S, sum / count as f64));
    }
    let peak_mean_n = means.iter().map(|m| m.1).fold(f64::NEG_INFINITY, f64::max);
    // The window that ends at each report time, if the attempt got there.
    let at = REPORT_TIMES_S
        .iter()
        .filter_map(|&t| means.iter().find(|m| (m.0 - t).abs() < 1e-9).copied())
        .collect();
    Ok(CreepRun {
        controller: name,
        means,
        peak_n,
        peak_mean_n,
        contact_s,
        f_sat_s,
        at,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_short_comparison_writes_its_files_and_keeps_the_bound() {
        let dir = std::env::temp_dir().join(format!("pih-creep-{}", std::process::id()));
        let params = CreepParams {
            config: TestBedConfig::default().check().unwrap(),
            misalignment_mm: [2.0, 1.0],
            seed: 3,
            duration_s: 30.0,
        };
        let r = creep(&params, &dir).unwrap();
        for f in &r.written {
            assert!(std::fs::metadata(f).unwrap().len() > 100, "{}", f.display());
        }
        let csv = std::fs::read_to_string(dir.join("creep.csv")).unwrap();
        assert!(csv.starts_with("t_s,nonlinear_fz_n,bounded_nonlinear_fz_n"));
        let cfg = &params.config;
        let b = &cfg.controllers.bounded_nonlinear;
        assert!(
            r.bounded.peak_mean_n <= r.bound_n,
            "{}",
            r.bounded.peak_mean_n
        );
        assert_eq!(r.bounded_passes_bound_s, None);
        // At 30 s: the bounded variant near f_stop, eq. (2) higher and near its prediction.
        let (b30, n30) = (r.bounded.at[1], r.nonlinear.at[1]);
        assert_eq!((b30.0, n30.0), (30.0, 30.0));
        assert!((b30.1 - b.f_stop).abs() < 0.1, "{b30:?}");
        assert!(n30.1 > b30.1 + 0.3, "{n30:?}");
        assert!(
            (n30.1 - r.predicted[1].1).abs() < 0.1,
            "{n30:?} {:?}",
            r.predicted
        );
        // The same approach: both touch within a cycle of each other.
        let (cn, cb) = (r.nonlinear.contact_s.unwrap(), r.bounded.contact_s.unwrap());
        assert!((cn - cb).abs() <= cfg.timing.dt * 1.01, "{cn} {cb}");
        let _ = std::fs::remove_dir_all(&dir);
    }
}
