//! `pih design`: designing the controller (issue 16).

use std::fmt::Write as _;
use std::time::Instant;

use pih_core::Validate;
use pih_lab::design::{DesignParams, Evaluation, design};

use crate::cli::DesignArgs;
use crate::error::CliError;
use crate::progress::Bars;

fn seconds(v: Option<f64>) -> String {
    v.map_or_else(|| "-".to_string(), |v| format!("{v:.2} s"))
}

fn evaluations(v: Option<usize>) -> String {
    v.map_or_else(|| "not reached".to_string(), |n| n.to_string())
}

fn line(text: &mut String, label: &str, e: &Evaluation) {
    let _ = writeln!(
        text,
        "  {label:<9} {}: success {}/{} ({:.1} %), time per insertion {}, mean insertion {}, \
         contact {}, convergence {}, corrections {:.2}, peak force {:.2} N (mean {:.2} N), \
         peak f_z {:.2} N against the theory's {:.2} N{}",
        e.point.describe(),
        e.successes,
        e.attempts,
        100.0 * e.success_rate,
        seconds(e.time_per_insertion_s),
        seconds(e.mean_time_to_insertion_s),
        seconds(e.mean_time_to_contact_s),
        seconds(e.mean_time_to_convergence_s),
        e.mean_corrections,
        e.peak_force_n,
        e.mean_peak_force_n,
        e.peak_fz_n,
        e.bound_n,
        match e.model.as_ref().and_then(|m| m.fallback.as_ref()) {
            Some(why) => format!(" (its own rows could not be fitted, {why}: the prior alone)"),
            None => String::new(),
        },
    );
}

/// What the attempts act on, in words.
fn acting_on(params: &DesignParams) -> String {
    match params.predictor {
        pih_lab::design::PredictorChoice::Trained => format!(
            "models trained per point ({} episodes, adapted from a prior of {})",
            params.model_episodes, params.prior_episodes
        ),
        pih_lab::design::PredictorChoice::Oracle => "the oracle".to_string(),
    }
}

/// Runs the command; returns the text for standard output.
pub fn run(args: &DesignArgs) -> Result<String, CliError> {
    let config = crate::input::load_config(&args.config)?;
    let params = DesignParams {
        margin: args.margin,
        budget: args.budget,
        grid: args.grid,
        attempts: args.attempts,
        verify_attempts: args.verify_attempts,
        seed: args.seed,
        estimator_error_mm: args.estimator_error_mm,
        predictor: args.predictor,
        model_episodes: args.model_episodes,
        prior_episodes: args.prior_episodes,
        speed_m_s: [args.min_speed_mm_s * 1e-3, args.max_speed_mm_s * 1e-3],
        ..DesignParams::new(*config, args.controller, args.max_force)
    }
    .check()?;
    let threads = args.threads.map(|t| t as usize);
    if let Some(list) = &args.speeds_mm_s {
        return speeds(&params, list, args, threads);
    }
    let started = Instant::now();
    let report = design(
        &params,
        args.config.config.as_deref(),
        &args.out,
        threads,
        &Bars,
    )?;
    let wall = started.elapsed().as_secs_f64();
    let mut text = String::new();
    let _ = writeln!(
        text,
        "design for a peak force below {} N: {} attempts per point, {} to verify, the policy \
         acting on {} ({wall:.0} s)",
        params.max_force_n,
        params.attempts,
        params.verify_attempts,
        acting_on(&params)
    );
    for s in &report.searches {
        let _ = writeln!(
            text,
            "  {:<9} grid: {} evaluations, best {}; Bayesian optimisation: {} evaluations, best \
             {}; to within {:.0} % of the grid's best: grid {}, BO {}",
            s.space.controller.as_str(),
            s.grid_evaluations,
            seconds(s.grid_best_s),
            s.bayes.len(),
            seconds(s.bayes_best_s),
            100.0 * pih_lab::design::TARGET_FRACTION,
            evaluations(s.grid_evaluations_to_target),
            evaluations(s.bayes_evaluations_to_target),
        );
    }
    match &report.verified {
        Some(v) => {
            line(&mut text, "chosen", v);
            if let Some(d) = report.defaults_of(v.point.controller) {
                line(&mut text, "defaults", d);
            }
        }
        None => {
            let _ = writeln!(
                text,
                "  no point kept the peak force below {} N and inserted as reliably as the \
                 configuration's own on the verification attempts ({} tried): raise --max-force, \
                 --budget, --grid or --model-episodes",
                params.max_force_n,
                report.verifications.len()
            );
        }
    }
    for d in &report.defaults_verified {
        if report
            .chosen
            .is_none_or(|c| c.controller != d.point.controller)
        {
            line(&mut text, "defaults", d);
        }
    }
    let files: Vec<String> = report
        .written
        .iter()
        .map(|p| p.display().to_string())
        .collect();
    let _ = writeln!(text, "wrote {}", files.join(", "));
    Ok(text)
}

/// `--speeds-mm-s`: the controllers across approach speeds.
fn speeds(
    params: &pih_core::Valid<DesignParams>,
    list: &str,
    args: &DesignArgs,
    threads: Option<usize>,
) -> Result<String, CliError> {
    let bad = || {
        CliError::usage(
            "--speeds-mm-s",
            list,
            "comma-separated speeds in (0, 50] mm/s, e.g. 1,2,5,10,20",
        )
    };
    let speeds: Vec<f64> = list
        .split(',')
        .map(|v| v.trim().parse::<f64>().map_err(|_| bad()))
        .collect::<Result<_, _>>()?;
    if speeds
        .iter()
        .any(|v| !(v.is_finite() && *v > 0.0 && *v <= 50.0))
    {
        return Err(bad());
    }
    let si: Vec<f64> = speeds.iter().map(|v| v * 1e-3).collect();
    let started = Instant::now();
    let (evals, written) =
        pih_lab::design::speeds::compare_speeds(params, &si, &args.out, threads, &Bars)?;
    let mut text = String::new();
    let _ = writeln!(
        text,
        "{} attempts per speed, force limit {} N, the policy acting on {} ({:.0} s)",
        params.attempts,
        params.max_force_n,
        acting_on(params),
        started.elapsed().as_secs_f64()
    );
    let _ = writeln!(
        text,
        "  controller  speed mm/s  success  convergence  insertion  peak force"
    );
    for e in &evals {
        let _ = writeln!(
            text,
            "  {:<10}  {:>10.1}  {:>6.1} %  {:>11}  {:>9}  {:>8.2} N{}",
            e.point.controller.as_str(),
            e.point.speed_m_s * 1e3,
            100.0 * e.success_rate,
            seconds(e.mean_time_to_convergence_s),
            seconds(e.mean_time_to_insertion_s),
            e.peak_force_n,
            match e.outcomes.get("error") {
                Some(n) => format!(" ({n} attempts refused by validation)"),
                None if !e.feasible => " (over the limit)".to_string(),
                None => String::new(),
            }
        );
    }
    let files: Vec<String> = written.iter().map(|p| p.display().to_string()).collect();
    let _ = writeln!(text, "wrote {}", files.join(", "));
    Ok(text)
}
