//! The comparison the paper left open (issue 16 item 2): each controller with the
//! configuration's gains across approach speeds, on the design's randomized attempts: time to the
//! first settled force, time to insertion, success rate and peak force against the force limit.
//! Writes `speeds.json`, `speeds.csv` and `speeds.png/.svg`.

use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use pih_core::{Valid, files};

use super::DesignParams;
use super::evaluate::{Bench, Evaluation, evaluate};
use super::journal::Journal;
use super::space::DesignPoint;
use crate::error::LabError;
use crate::figures::design::SpeedsFigure;
use crate::figures::save_figure;
use crate::progress::{Progress, TaskKind};
use crate::threads::thread_pool;

/// Runs each controller of `params.choice` with the configuration's gains at each of `speeds`
/// (m/s) on attempts `0..params.attempts`, and writes the files into `out`. Returns the
/// evaluations (controller by controller, speeds in order) and the files written.
pub fn compare_speeds(
    params: &Valid<DesignParams>,
    speeds: &[f64],
    out: &Path,
    threads: Option<usize>,
    progress: &dyn Progress,
) -> Result<(Vec<Evaluation>, Vec<PathBuf>), LabError> {
    for &v in speeds {
        pih_core::params::ensure(
            v.is_finite() && v > 0.0 && v <= 0.05,
            "speeds",
            v * 1e3,
            "speeds in (0, 50] mm/s",
        )?;
    }
    let pool = thread_pool(threads)?;
    files::create_dir(out)?;
    let controllers = params.choice.controllers();
    let total = (controllers.len() * speeds.len()) as u64 * params.attempts;
    let bar = progress.task(TaskKind::Items("attempts"), Some(total), 0);
    let task = bar.as_ref();
    let journal = Journal::open(out)?;
    let bench: Bench =
        pool.install(|| params.bench(&controllers, params.max_force_n, Some(journal), task))?;
    let mut evals = Vec::new();
    for &name in &controllers {
        for &v in speeds {
            let mut point = DesignPoint::of_config(&params.config, name);
            point.speed_m_s = v;
            task.message(&point.describe());
            evals.push(pool.install(|| evaluate(&bench, &point, 0..params.attempts, task))?);
        }
    }
    drop(bar);
    let written = vec![
        out.join("speeds.json"),
        out.join("speeds.csv"),
        out.join("speeds.png"),
        out.join("speeds.svg"),
    ];
    files::write_json(&written[0], &evals)?;
    files::write_bytes(&written[1], table(&evals).as_bytes())?;
    save_figure(
        &SpeedsFigure {
            evals: &evals,
            max_force_n: params.max_force_n,
        },
        &written[2],
        &written[3],
    )?;
    Ok((evals, written))
}

/// The CSV table of `evals`: controller, speed (mm/s), success rate, mean times to contact, to
/// the first settled force and to insertion (s, empty when none), time per insertion (s), peak
/// force (N), mean peak force (N), whether the peak stayed below the limit.
pub fn table(evals: &[Evaluation]) -> String {
    let mut t = String::from(
        "controller,speed_mm_s,success_rate,time_to_contact_s,time_to_convergence_s,\
         time_to_insertion_s,time_per_insertion_s,peak_force_n,mean_peak_force_n,feasible\n",
    );
    let o = |v: Option<f64>| v.map_or_else(String::new, |v| format!("{v:.3}"));
    for e in evals {
        let _ = writeln!(
            t,
            "{},{:.3},{:.4},{},{},{},{},{:.3},{:.3},{}",
            e.point.controller.as_str(),
            e.point.speed_m_s * 1e3,
            e.success_rate,
            o(e.mean_time_to_contact_s),
            o(e.mean_time_to_convergence_s),
            o(e.mean_time_to_insertion_s),
            o(e.time_per_insertion_s),
            e.peak_force_n,
            e.mean_peak_force_n,
            e.feasible
        );
    }
    t
}
