//! `pih adaptation-curve`: a model of one cell adapted to another with a few of its episodes,
//! against learning the other from scratch (`pih_lab::adapt`).

use pih_core::Validate;
use pih_lab::adapt::{AdaptParams, adaptation_curve};
use pih_lab::train::Scores;

use crate::cli::AdaptationCurveArgs;
use crate::commands::shift::cell;
use crate::error::CliError;
use crate::progress::Bars;

/// Runs `pih adaptation-curve`; returns the text for standard output.
pub fn run(args: &AdaptationCurveArgs) -> Result<String, CliError> {
    let params = AdaptParams {
        source: cell("--source", &args.source)?,
        target: cell("--target", &args.target)?,
        controller: args.controller,
        source_episodes: args.source_episodes,
        target_episodes: args.target_episodes,
        heldout: args.heldout,
        sizes: args.sizes.clone(),
        repeats: args.repeats,
        range_mm: [args.range_mm; 2],
        seed: args.seed,
        restarts: args.restarts,
        // clap bounds --threads to 1..=1024.
        threads: args.threads.map(|t| t as usize),
    }
    .check()?;
    let (r, written) = adaptation_curve(&params, &args.out, &Bars)?;
    let line = |s: Option<Scores>| match s {
        Some(s) => format!(
            "{:.3} / {:.3}   {:.3} / {:.3}",
            s.accuracy_x, s.accuracy_y, s.rmse_x_mm, s.rmse_y_mm
        ),
        None => "(no models: one sign only or too few rows)".to_string(),
    };
    let mut text = format!(
        "{} → {} ({} controller); held-out: {} settled signatures of {}\n\
         {:32} accuracy x / y   RMSE x / y, mm\n\
         {:32} {}\n{:32} {}\n",
        r.source,
        r.target,
        r.controller,
        r.heldout_rows,
        r.target,
        "",
        format!("prior alone ({} rows of {})", r.source_rows, r.source),
        line(Some(r.prior)),
        format!("from scratch, {} episodes", r.reference_episodes),
        line(Some(r.reference)),
    );
    for q in &r.points {
        text.push_str(&format!(
            "{:32} {}\n{:32} {}\n",
            format!("{} episodes, from scratch", q.episodes),
            line(q.scratch),
            format!("{} episodes, adapted", q.episodes),
            line(q.adapted),
        ));
    }
    let at = |n: Option<u64>| n.map_or("at no size".to_string(), |n| format!("from {n} episodes"));
    text.push_str(&format!(
        "within 10 % of the reference RMSE: adapted {}, from scratch {}\n\
         collections {:.1} s, fits {:.1} s\n",
        at(r.adapted_within_10_percent_at),
        at(r.scratch_within_10_percent_at),
        r.collect_time_s,
        r.fit_time_s
    ));
    for p in written {
        text.push_str(&format!("wrote {}\n", p.display()));
    }
    Ok(text)
}
