//! `pih collect` and `pih merge`: collections of insertion attempts (paper V-A) and the joining
//! of a sharded one.

use pih_core::Validate;
use pih_lab::active::{ActiveSpec, collect_active};
use pih_lab::collect::{CollectParams, CollectReport, collect_on};
use pih_lab::formats::folder::{ACTIVE_FILE, EPISODES_DIR, META_FILE, SIGNATURES_FILE};
use pih_lab::merge::merge;

use crate::cli::{CollectArgs, MergeArgs};
use crate::error::CliError;
use crate::input;
use crate::progress::Bars;

/// Runs `pih collect`; returns the text for standard output.
pub fn run(args: &CollectArgs) -> Result<String, CliError> {
    // Every input is checked before anything is written.
    if args.active {
        if let Some(s) = &args.shard {
            return Err(CliError::usage(
                "--shard",
                s,
                "left out with --active: each batch is chosen from all the episodes before it",
            ));
        }
        if let Some(r) = &args.cell.robot {
            return Err(CliError::usage(
                "--robot",
                r,
                "left out with --active: an active collection runs on the simulation",
            ));
        }
    }
    let (config, cell) = crate::input::load_config_and_cell(&args.config)?;
    let cell = input::cell_choice(&cell, &args.cell)?;
    let range_mm = input::range_mm(&args.range_mm)?;
    let shard = args
        .shard
        .as_deref()
        .map(|s| input::shard(s, args.episodes))
        .transpose()?;
    let params = CollectParams {
        config,
        controller: args.controller,
        episodes: args.episodes,
        seed: args.seed,
        range_mm,
        full: args.full,
        shard,
        // clap bounds --threads to 1..=1024.
        threads: args.threads.map(|t| t as usize),
    }
    .check()?;
    if args.active {
        let spec = ActiveSpec {
            batch: args.batch,
            pool: args.pool,
            restarts: args.active_restarts,
        }
        .check()?;
        let r = collect_active(&params, &spec, &args.out, &Bars)?;
        return Ok(format!(
            "{}active: {} batches of {} ({} chosen now, {:.2} s choosing), misalignments in {}\n",
            summary(&r.collect),
            r.batches,
            spec.batch,
            r.chosen,
            r.choose_time_s,
            args.out.join(ACTIVE_FILE).display(),
        ));
    }
    let report = collect_on(&params, &cell, &args.out, &Bars)?;
    Ok(summary(&report))
}

/// The summary on standard output.
fn summary(r: &CollectReport) -> String {
    let meta = &r.meta;
    let c = &meta.counts;
    let median = r
        .median_converged_s
        .map_or_else(|| "none converged".to_string(), |t| format!("{t:.3} s"));
    let rate = if r.run_time_s > 0.0 {
        r.ran as f64 / r.run_time_s
    } else {
        0.0
    };
    let replaced = if r.replaced > 0 {
        format!(" ({} damaged trace files run again)", r.replaced)
    } else {
        String::new()
    };
    let mode = if meta.run.full {
        "attempts run to the configured duration (--full)"
    } else {
        "attempts stop at convergence"
    };
    format!(
        "collect {}: episodes {}..{} of {} (seed {}), {mode}\n\
         episodes         {} ({} resumed, {} run{replaced})\n\
         inserted         {}\n\
         converged        {}\n\
         median t_converged_s {median}\n\
         wall time        {:.2} s ({:.2} s running episodes, {rate:.1} episodes/s, {} threads)\n\
         wrote {}, {}, {} trace files in {}\n",
        meta.run.controller,
        r.slice.start,
        r.slice.end,
        meta.run.episodes,
        meta.run.seed,
        c.episodes_in_dir,
        c.resumed,
        r.ran,
        c.inserted,
        c.converged,
        meta.wall_time_s,
        r.run_time_s,
        meta.threads.unwrap_or(0),
        r.dir.join(SIGNATURES_FILE).display(),
        r.dir.join(META_FILE).display(),
        c.episodes_in_dir,
        r.dir.join(EPISODES_DIR).display(),
    )
}

/// Runs `pih merge`; returns the text for standard output.
pub fn run_merge(args: &MergeArgs) -> Result<String, CliError> {
    let r = merge(&args.shards, &args.out)?;
    let (meta, c) = (&r.meta, &r.meta.counts);
    Ok(format!(
        "merge {}: {} shard folders, {} episodes of {} (seed {})\n\
         inserted         {}\n\
         converged        {}\n\
         wall time        {:.2} s (shards' sum)\n\
         wrote {}, {}, {} trace files in {}\n",
        meta.run.controller,
        r.shards,
        c.episodes_in_dir,
        meta.run.episodes,
        meta.run.seed,
        c.inserted,
        c.converged,
        meta.wall_time_s,
        args.out.join(SIGNATURES_FILE).display(),
        args.out.join(META_FILE).display(),
        c.episodes_in_dir,
        args.out.join(EPISODES_DIR).display(),
    ))
}
