//! Joins the folders of a sharded collection (`pih collect --shard I/N` on several
//! machines) into the folder the unsharded run would have written: the same traces and the same
//! `signatures.csv`; `meta.json` has no shard, the shards' summed wall time and no thread count.

use std::fs;
use std::path::{Path, PathBuf};

use pih_core::files;
use rayon::prelude::*;

use crate::error::LabError;
use crate::formats::folder::{self, Meta, Plans, RunIdentity};
use crate::formats::trace::TraceHeader;

/// What a merge did.
#[derive(Debug, Clone)]
pub struct MergeReport {
    /// The joined folder's `meta.json`, as written.
    pub meta: Meta,
    /// Shard folders joined.
    pub shards: usize,
}

/// Joins the finished shard folders `shards` of one collection into the new folder `out`.
pub fn merge(shards: &[PathBuf], out: &Path) -> Result<MergeReport, LabError> {
    let shards: Vec<(PathBuf, Meta)> = shards
        .iter()
        .map(|dir| folder::read_meta(dir).map(|m| (dir.clone(), m)))
        .collect::<Result<_, _>>()?;
    let identity = joined_identity(&shards)?;
    check_coverage(&shards, identity.episodes)?;
    files::create_dir(out)?;
    let canonical = fs::canonicalize(out).map_err(|e| LabError::input(out, e.to_string()))?;
    for (dir, _) in &shards {
        if fs::canonicalize(dir).is_ok_and(|d| d == canonical) {
            return Err(LabError::input(
                out,
                "is one of the shard folders; merge into a new folder",
            ));
        }
    }
    folder::open(out, &identity)?;

    // Each trace is checked against its shard's own identity; its episode's misalignment is
    // the joined run's too (it depends on the seed and the index only).
    // An active collection (never sharded) brings the misalignments it chose.
    let ids: Vec<(&Path, RunIdentity, Plans)> = shards
        .iter()
        .map(|(d, m)| {
            let id = m.identity();
            Plans::load(d, &id).map(|plans| (d.as_path(), id, plans))
        })
        .collect::<Result<_, _>>()?;
    if identity.active.is_some()
        && let Some((dir, id, _)) = ids.first()
        && let Some(plan) = folder::read_active(dir, id)?
    {
        folder::write_active(out, &plan)?;
    }
    let jobs: Vec<(&Path, &RunIdentity, &Plans, u64)> = ids
        .iter()
        .flat_map(|(dir, id, plans)| id.slice().map(move |i| (*dir, id, plans, i)))
        .collect();
    let mut headers: Vec<TraceHeader> = jobs
        .par_iter()
        .map(|&(dir, id, plans, i)| {
            let trace = folder::read_trace(dir, id, plans, i)?;
            files::write_bytes_unsynced(&folder::trace_path(out, i), trace.bytes())?;
            Ok(trace.header)
        })
        .collect::<Result<_, LabError>>()?;
    headers.sort_by_key(|h| h.episode);
    let resumed = shards.iter().map(|(_, m)| m.counts.resumed).sum();
    let wall_time_s = shards.iter().map(|(_, m)| m.wall_time_s).sum();
    let meta = folder::finish(out, &identity, &headers, resumed, wall_time_s, None)?;
    Ok(MergeReport {
        meta,
        shards: shards.len(),
    })
}

/// The identity of the joined collection: every shard's, without the shard.
fn joined_identity(shards: &[(PathBuf, Meta)]) -> Result<RunIdentity, LabError> {
    let unsharded = |m: &Meta| RunIdentity {
        shard: None,
        ..m.identity()
    };
    // clap requires at least one folder.
    let Some((first_dir, first)) = shards.first() else {
        return Err(LabError::input(Path::new("."), "no shard folder given"));
    };
    let joined = unsharded(first);
    let first_label = format!("in \"{}\"", first_dir.display());
    for (dir, meta) in &shards[1..] {
        if let Some(d) = unsharded(meta).difference(&joined, ["in it", &first_label]) {
            return Err(LabError::input(
                dir,
                format!(
                    "is not a shard of the same collection as \"{}\": it differs in {d}",
                    first_dir.display()
                ),
            ));
        }
    }
    Ok(joined)
}

/// Checks that the shards' slices hold every episode of `0..episodes` exactly once.
fn check_coverage(shards: &[(PathBuf, Meta)], episodes: u64) -> Result<(), LabError> {
    let mut slices: Vec<(std::ops::Range<u64>, &Path)> = shards
        .iter()
        .map(|(d, m)| (m.identity().slice(), d.as_path()))
        .collect();
    slices.sort_by_key(|(s, _)| (s.start, s.end));
    let mut next = 0;
    let mut last: Option<&Path> = None;
    for (s, dir) in &slices {
        if s.start < next {
            let other = last.map_or(String::new(), |p| p.display().to_string());
            return Err(LabError::input(
                dir,
                format!(
                    "holds episodes {}..{} that \"{other}\" holds too: give each shard once",
                    s.start,
                    next.min(s.end)
                ),
            ));
        }
        if s.start > next {
            return Err(missing(next, s.start, episodes, dir));
        }
        next = s.end;
        last = Some(dir);
    }
    if next < episodes {
        let dir = last.unwrap_or(Path::new("."));
        return Err(missing(next, episodes, episodes, dir));
    }
    Ok(())
}

fn missing(from: u64, to: u64, episodes: u64, near: &Path) -> LabError {
    LabError::input(
        near,
        format!(
            "the shards given miss episodes {from}..{to} of the collection's {episodes}: \
             add the folder of the shard that holds them"
        ),
    )
}
