//! `pih learning-curve`: held-out accuracy and RMSE against the episodes collected, random
//! against active collection.

use pih_core::Validate;
use pih_lab::active::ActiveSpec;
use pih_lab::curve::{CurveParams, learning_curve};

use crate::cli::LearningCurveArgs;
use crate::error::CliError;
use crate::input;
use crate::progress::Bars;

/// Runs `pih learning-curve`; returns the text for standard output.
pub fn run(args: &LearningCurveArgs) -> Result<String, CliError> {
    let (config, _) = input::load_config_and_cell(&args.config)?;
    let params = CurveParams {
        config,
        controller: args.controller,
        seed: args.seed,
        heldout_seed: args.heldout_seed,
        heldout: args.heldout,
        random_sizes: args.random_sizes.clone(),
        active_sizes: args.active_sizes.clone(),
        active: ActiveSpec {
            batch: args.batch,
            pool: args.pool,
            restarts: args.active_restarts,
        },
        range_mm: input::range_mm(&args.range_mm)?,
        restarts: args.restarts,
        // clap bounds --threads to 1..=1024.
        threads: args.threads.map(|t| t as usize),
    }
    .check()?;
    let (report, written) = learning_curve(&params, &args.out, &Bars)?;
    let mut text = format!(
        "learning curve ({} controller), held-out: {} settled of {} episodes (seed {})\n\
         collection episodes rows accuracy_x accuracy_y rmse_x_mm rmse_y_mm\n",
        report.controller, report.heldout_rows, report.heldout_episodes, report.heldout_seed
    );
    for q in &report.points {
        match q.scores {
            Some(s) => text.push_str(&format!(
                "{:10} {:8} {:4} {:10.4} {:10.4} {:9.3} {:9.3}\n",
                q.collection,
                q.episodes,
                q.rows,
                s.accuracy_x,
                s.accuracy_y,
                s.rmse_x_mm,
                s.rmse_y_mm
            )),
            None => text.push_str(&format!(
                "{:10} {:8} {:4} (too few settled episodes or one sign only: no models)\n",
                q.collection, q.episodes, q.rows
            )),
        }
    }
    text.push_str(&match report.active_matches_reference_at {
        Some(n) => format!(
            "active matches random's {} episodes (all four scores) at {n} episodes\n",
            report.reference_episodes
        ),
        None => format!(
            "no active size matches random's {} episodes on all four scores\n",
            report.reference_episodes
        ),
    });
    text.push_str(&format!(
        "collections {:.1} s (active choosing {:.1} s)\n",
        report.collect_time_s, report.choose_time_s
    ));
    for p in written {
        text.push_str(&format!("wrote {}\n", p.display()));
    }
    Ok(text)
}
