//! A collection's folder, as `pih collect` and `pih merge` write it and `pih convergence` reads it:
//!
//! - `run.json`: the run's identity ([`RunIdentity`]), written before the first episode, so a
//!   rerun can tell whether it continues this run or would mix two;
//! - `episodes/NNNNNN.trace`: one per finished episode ([`super::trace`]), renamed into place
//!   only when complete, so an interrupted run keeps every episode it finished;
//! - `signatures.csv`: one row per episode, sorted, built from the traces' headers only, so a
//!   resumed, a merged and an uninterrupted run write the same bytes;
//! - `meta.json`: the identity again, with counts, wall time and threads ([`Meta`]);
//! - `active.json`, in an active collection only (`pih collect --active`): the misalignment
//!   chosen for each episode ([`ActivePlan`]), written before the episodes of its batch run.

use std::fs;
use std::io;
use std::ops::Range;
use std::path::{Path, PathBuf};

use nalgebra::Vector2;
use pih_control::SignatureParams;
use pih_core::InvalidParameter;
use pih_core::files;
use pih_core::params::ensure;
use pih_sim::{PlannedEpisode, TestBedConfig, plan_episode};
use serde::{Deserialize, Serialize};

use super::signatures;
use super::trace::{self, Trace, TraceHeader};
use crate::error::LabError;

/// Layout version of `run.json` and `meta.json`.
pub const SCHEMA_VERSION: u32 = 1;
/// The identity file.
pub const RUN_FILE: &str = "run.json";
/// The summary file.
pub const META_FILE: &str = "meta.json";
/// The table of signatures.
pub const SIGNATURES_FILE: &str = "signatures.csv";
/// The folder of trace files.
pub const EPISODES_DIR: &str = "episodes";
/// The misalignments an active collection chose.
pub const ACTIVE_FILE: &str = "active.json";
/// Layout version of `active.json`.
pub const ACTIVE_SCHEMA_VERSION: u32 = 1;

/// One slice of a collection: the I-th (0-based) of N contiguous slices of its episodes, so a
/// collection can run as an array job, and a merge joins the slices.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub struct Shard {
    /// I, from 0.
    pub index: u64,
    /// N.
    pub count: u64,
}

impl Shard {
    /// Slice `index` of `count` of a collection of `episodes`: 0 ≤ index < count ≤ episodes.
    pub fn new(index: u64, count: u64, episodes: u64) -> Result<Self, InvalidParameter> {
        ensure(
            index < count && count <= episodes,
            "shard",
            format!("{index}/{count}"),
            "I/N with 0 <= I < N <= the episodes (I counts from 0)",
        )?;
        Ok(Self { index, count })
    }

    /// The episodes of this slice of `episodes`: contiguous, and together the N slices hold each
    /// episode exactly once.
    pub fn slice(&self, episodes: u64) -> Range<u64> {
        // u128: episodes × count cannot overflow.
        let at = |k: u64| (u128::from(k) * u128::from(episodes) / u128::from(self.count)) as u64;
        at(self.index)..at(self.index + 1)
    }
}

/// Everything that decides a collection's episodes: two runs with equal identities write equal
/// files. `run.json` holds exactly this.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RunIdentity {
    /// Layout version, [`SCHEMA_VERSION`].
    pub schema_version: u32,
    /// Version of the program: another version may simulate differently, so it is part of the
    /// identity and a collection is never continued by another version.
    pub program_version: String,
    /// `linear` or `nonlinear`.
    pub controller: String,
    /// Seed of the collection (episode i draws from its own stream of it).
    pub seed: u64,
    /// Episodes of the whole collection, all shards together.
    pub episodes: u64,
    /// The slice this folder holds; null for all of them.
    pub shard: Option<Shard>,
    /// Half-widths of the uniform misalignment ranges on x and y, mm.
    pub range_mm: [f64; 2],
    /// Whether every attempt ran to the configured duration (else it stopped at convergence).
    pub full: bool,
    /// How signatures were recorded (window in s, η_th in N, null: from the tare's noise).
    pub signature: SignatureParams,
    /// Units of `config`.
    pub config_units: String,
    /// The test bed's configuration, defaults filled in.
    pub config: TestBedConfig,
    /// The real cell the episodes ran on (`melfa://… netft://…`); absent for the simulation.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub cell: Option<String>,
    /// How an active collection chooses its misalignments (`pih collect --active`); absent for
    /// a collection that draws them at random (its run.json and fingerprint stay as before).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub active: Option<ActiveSpec>,
}

/// How an active collection chooses each batch's misalignments ([`crate::active`]); part of the
/// run's identity, since it decides the episodes.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub struct ActiveSpec {
    /// Episodes per batch: each batch is chosen from the episodes before it and runs in parallel.
    pub batch: u64,
    /// Candidate misalignments scored for each batch (drawn afresh per batch, seeded).
    pub pool: u64,
    /// Random restarts of each hyper-parameter search of the acquisition's models.
    pub restarts: u64,
}

/// One chosen episode of an active collection.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct ActivePoint {
    /// Its index.
    pub episode: u64,
    /// Its batch (episodes `batch·B .. (batch+1)·B`).
    pub batch: u64,
    /// Its misalignment, mm (the episode starts at `ex_mm · 1e-3` m).
    pub ex_mm: f64,
    /// Its misalignment, mm.
    pub ey_mm: f64,
    /// The acquisition score that chose it; null for the first batch, drawn at random.
    pub score: Option<f64>,
}

/// `active.json`: the misalignments chosen so far, in episode order from 0.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ActivePlan {
    /// Layout version, [`ACTIVE_SCHEMA_VERSION`].
    pub schema_version: u32,
    /// The collection's fingerprint ([`RunIdentity::hash`]).
    pub run: String,
    /// Episode i is `points[i]`.
    pub points: Vec<ActivePoint>,
}

/// Where a collection's episodes start: drawn from the seed's streams, or as an active
/// collection chose them.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Plans {
    /// The chosen misalignments, mm, episode i at index i (active collections only).
    chosen: Option<Vec<[f64; 2]>>,
}

impl Plans {
    /// The plans of a collection that draws its misalignments at random.
    pub fn random() -> Self {
        Self { chosen: None }
    }

    /// The plans of an active collection that chose `points` (in episode order from 0).
    pub fn chosen(points: &[ActivePoint]) -> Self {
        Self {
            chosen: Some(points.iter().map(|p| [p.ex_mm, p.ey_mm]).collect()),
        }
    }

    /// The plans of the collection `identity` in `dir`: for an active one, its `active.json`
    /// (none yet: no episode planned).
    pub fn load(dir: &Path, identity: &RunIdentity) -> Result<Self, LabError> {
        if identity.active.is_none() {
            return Ok(Self::random());
        }
        let plan = read_active(dir, identity)?;
        Ok(Self::chosen(&plan.map(|p| p.points).unwrap_or_default()))
    }

    /// Episode `i` of `identity`; None for an episode of an active collection not chosen yet.
    pub fn plan(&self, identity: &RunIdentity, i: u64) -> Option<PlannedEpisode> {
        match &self.chosen {
            None => Some(identity.plan(i)),
            Some(c) => {
                let [ex, ey] = *c.get(usize::try_from(i).ok()?)?;
                Some(identity.plan_at(i, [ex, ey]))
            }
        }
    }
}

/// The folder's `active.json`, checked against `identity`; None if there is none yet.
pub fn read_active(dir: &Path, identity: &RunIdentity) -> Result<Option<ActivePlan>, LabError> {
    let path = dir.join(ACTIVE_FILE);
    let Some(plan) = read_json::<ActivePlan>(&path)? else {
        return Ok(None);
    };
    let bad = |m: String| Err(LabError::input(&path, m));
    if plan.schema_version != ACTIVE_SCHEMA_VERSION {
        return bad(format!(
            "schema_version {}: this program reads {ACTIVE_SCHEMA_VERSION}",
            plan.schema_version
        ));
    }
    if plan.run != identity.hash() {
        return bad(format!(
            "belongs to the collection {}, not to this one ({})",
            plan.run,
            identity.hash()
        ));
    }
    let [rx, ry] = identity.range_mm;
    for (i, p) in plan.points.iter().enumerate() {
        let inside = p.ex_mm.abs() <= rx && p.ey_mm.abs() <= ry;
        if p.episode != i as u64 || !inside || p.episode >= identity.episodes {
            return bad(format!(
                "point {i} (episode {}, {} mm, {} mm) is out of order or outside the range \
                 ±{rx},±{ry} mm of the collection's {} episodes",
                p.episode, p.ex_mm, p.ey_mm, identity.episodes
            ));
        }
    }
    Ok(Some(plan))
}

/// Writes `active.json` (atomically).
pub fn write_active(dir: &Path, plan: &ActivePlan) -> Result<(), LabError> {
    Ok(files::write_json(&dir.join(ACTIVE_FILE), plan)?)
}

impl RunIdentity {
    /// The episodes this folder holds.
    pub fn slice(&self) -> Range<u64> {
        self.shard
            .map_or(0..self.episodes, |s| s.slice(self.episodes))
    }

    /// The collection's fingerprint: FNV-1a-64 of this identity as JSON with the shard left out
    /// (the shards of a collection and their merge share it), 16 hex digits. Every trace carries
    /// it.
    pub fn hash(&self) -> String {
        let whole = Self {
            shard: None,
            ..self.clone()
        };
        // A struct of numbers, booleans and strings always serialises.
        let json = serde_json::to_vec(&whole).unwrap_or_default();
        format!("{:016x}", trace::fnv1a64(&json))
    }

    /// Episode `i` as a random collection draws it: its misalignment and sensor seed.
    pub fn plan(&self, i: u64) -> PlannedEpisode {
        let [x, y] = self.range_mm;
        plan_episode(self.seed, i, Vector2::new(x * 1e-3, y * 1e-3))
    }

    /// Episode `i` started at the misalignment `e_mm` (mm) instead: the sensor seed of its own
    /// stream, as in [`Self::plan`], so its noise does not depend on how it was chosen.
    pub fn plan_at(&self, i: u64, e_mm: [f64; 2]) -> PlannedEpisode {
        let mut plan = self.plan(i);
        plan.scenario.misalignment = Vector2::new(e_mm[0] * 1e-3, e_mm[1] * 1e-3);
        plan
    }

    /// The first field in which `self` differs from `other`, as "the seed (1 in the folder, 2 in
    /// this command)" with `labels` naming the two; None if they agree.
    pub fn difference(&self, other: &Self, labels: [&str; 2]) -> Option<String> {
        let [la, lb] = labels;
        let field = |name: &str, a: String, b: String| {
            (a != b).then(|| format!("the {name} ({a} {la}, {b} {lb})"))
        };
        let shard =
            |s: &Option<Shard>| s.map_or("none".into(), |s| format!("{}/{}", s.index, s.count));
        field(
            "schema version",
            self.schema_version.to_string(),
            other.schema_version.to_string(),
        )
        .or_else(|| {
            field(
                "program version",
                self.program_version.clone(),
                other.program_version.clone(),
            )
        })
        .or_else(|| {
            field(
                "controller",
                self.controller.clone(),
                other.controller.clone(),
            )
        })
        .or_else(|| field("seed", self.seed.to_string(), other.seed.to_string()))
        .or_else(|| {
            field(
                "episodes",
                self.episodes.to_string(),
                other.episodes.to_string(),
            )
        })
        .or_else(|| field("shard", shard(&self.shard), shard(&other.shard)))
        .or_else(|| {
            field(
                "range_mm",
                format!("{:?}", self.range_mm),
                format!("{:?}", other.range_mm),
            )
        })
        .or_else(|| {
            field(
                "--full setting",
                self.full.to_string(),
                other.full.to_string(),
            )
        })
        .or_else(|| {
            (self.signature != other.signature).then(|| "the signature parameters".to_string())
        })
        .or_else(|| {
            (self.config_units != other.config_units || self.config != other.config)
                .then(|| "the test-bed configuration (--config)".to_string())
        })
        .or_else(|| {
            let cell = |c: &Option<String>| c.clone().unwrap_or_else(|| "the simulation".into());
            field("cell", cell(&self.cell), cell(&other.cell))
        })
        .or_else(|| {
            let active = |a: &Option<ActiveSpec>| {
                a.map_or("random".into(), |a| {
                    format!(
                        "active, batch {}, pool {}, restarts {}",
                        a.batch, a.pool, a.restarts
                    )
                })
            };
            field(
                "choice of misalignments",
                active(&self.active),
                active(&other.active),
            )
        })
    }
}

/// The misalignment of a planned episode, mm, exactly as the trace header stores it.
pub fn planned_mm(plan: &PlannedEpisode) -> [f64; 2] {
    let e = plan.scenario.misalignment;
    [e.x * 1e3, e.y * 1e3]
}

/// How many episodes of what kind a folder holds.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Counts {
    /// Trace files, one per episode of the slice.
    pub episodes_in_dir: u64,
    /// Episodes whose peg went in.
    pub inserted: u64,
    /// Episodes whose force converged (online criterion).
    pub converged: u64,
    /// Episodes found finished and not run again by the run that wrote this.
    pub resumed: u64,
}

/// `meta.json`: the run's identity and what came of it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Meta {
    /// The run it describes (the same fields as `run.json`).
    #[serde(flatten)]
    pub run: RunIdentity,
    /// Version of the trace files' layout.
    pub trace_format_version: u32,
    /// Counts.
    pub counts: Counts,
    /// Wall time of the run that wrote this (for a merge: the shards' sum), s.
    pub wall_time_s: f64,
    /// Worker threads of that run; null for a merge.
    pub threads: Option<usize>,
}

impl Meta {
    /// The identity of the run it describes.
    pub fn identity(&self) -> RunIdentity {
        self.run.clone()
    }
}

/// The trace file of episode `i`.
pub fn trace_path(dir: &Path, i: u64) -> PathBuf {
    dir.join(EPISODES_DIR).join(format!("{i:06}.trace"))
}

fn read_json<T: for<'de> Deserialize<'de>>(path: &Path) -> Result<Option<T>, LabError> {
    let text = match fs::read_to_string(path) {
        Ok(text) => text,
        Err(e) if e.kind() == io::ErrorKind::NotFound => return Ok(None),
        Err(e) => return Err(LabError::input(path, format!("cannot read: {e}"))),
    };
    serde_json::from_str(&text)
        .map(Some)
        .map_err(|e| LabError::input(path, format!("not a file of this program's layout: {e}")))
}

/// The folder's `meta.json`; an error if it has none (the collection did not finish).
pub fn read_meta(dir: &Path) -> Result<Meta, LabError> {
    let path = dir.join(META_FILE);
    read_json(&path)?.ok_or_else(|| {
        LabError::input(
            &path,
            "missing: not a finished collection (rerun its `pih collect` to finish it)",
        )
    })
}

/// Readies `dir` for the run `identity`: creates it, refuses it if it holds another run, writes
/// `run.json`, and removes temporary files an interrupted run left behind.
pub fn open(dir: &Path, identity: &RunIdentity) -> Result<(), LabError> {
    let episodes = dir.join(EPISODES_DIR);
    files::create_dir(&episodes)?;
    let run_path = dir.join(RUN_FILE);
    let stored_run: Option<RunIdentity> = read_json(&run_path)?;
    let stored_meta = read_json::<Meta>(&dir.join(META_FILE))?.map(|m| m.identity());
    for (name, stored) in [(RUN_FILE, &stored_run), (META_FILE, &stored_meta)] {
        let labels = ["in the folder", "in this command"];
        if let Some(difference) = stored.as_ref().and_then(|s| s.difference(identity, labels)) {
            return Err(LabError::input(
                dir,
                format!(
                    "holds another collection: its {name} differs in {difference}; use another \
                     --out, or the same flags to continue it"
                ),
            ));
        }
    }
    let entries = fs::read_dir(&episodes).map_err(|e| LabError::input(&episodes, e.to_string()))?;
    for entry in entries.flatten() {
        let name = entry.file_name().to_string_lossy().into_owned();
        if files::is_temp_name(&name) {
            // A write that an interrupted run did not finish; its episode runs again.
            let _ = fs::remove_file(entry.path());
        } else if stored_run.is_none() && stored_meta.is_none() && name.ends_with(".trace") {
            return Err(LabError::input(
                dir,
                "holds trace files but no run.json: they cannot be told from another run's; \
                 use an empty --out",
            ));
        }
    }
    if stored_run.is_none() {
        files::write_json(&run_path, identity)?;
    }
    Ok(())
}

/// Reads episode `i`'s trace from `dir` and checks that it belongs to `identity`, whose episodes
/// start as `plans` says.
pub fn read_trace(
    dir: &Path,
    identity: &RunIdentity,
    plans: &Plans,
    i: u64,
) -> Result<Trace, LabError> {
    let path = trace_path(dir, i);
    let plan = plans.plan(identity, i).ok_or_else(|| {
        LabError::input(
            &path,
            format!("episode {i} has no misalignment in the folder's {ACTIVE_FILE}"),
        )
    })?;
    let bytes = fs::read(&path).map_err(|e| LabError::input(&path, format!("cannot read: {e}")))?;
    let trace = trace::decode(bytes).map_err(|m| LabError::input(&path, m))?;
    check_header(identity, &plan, i, &trace.header).map_err(|m| LabError::input(&path, m))?;
    Ok(trace)
}

/// Whether `header` is episode `i` of `identity`, planned as `plan`: its index, misalignment and
/// control period.
fn check_header(
    identity: &RunIdentity,
    plan: &PlannedEpisode,
    i: u64,
    header: &TraceHeader,
) -> Result<(), String> {
    if header.episode != i {
        return Err(format!("holds episode {}, not {i}", header.episode));
    }
    let hash = identity.hash();
    if header.run != hash {
        return Err(format!(
            "belongs to the collection {}, not to this one ({hash}): the file is from another run",
            header.run
        ));
    }
    let [ex, ey] = planned_mm(plan);
    if header.ex_mm != ex || header.ey_mm != ey {
        return Err(format!(
            "misalignment ({}, {}) mm, but episode {i} of this run is at ({ex}, {ey}) mm: \
             the file is from another run",
            header.ex_mm, header.ey_mm
        ));
    }
    if header.dt_s != identity.config.timing.dt {
        return Err(format!(
            "dt_s {} differs from the configuration's {}",
            header.dt_s, identity.config.timing.dt
        ));
    }
    Ok(())
}

/// Writes `signatures.csv` and `meta.json` for `headers` (the slice's, sorted) and returns the
/// meta written.
pub fn finish(
    dir: &Path,
    identity: &RunIdentity,
    headers: &[TraceHeader],
    resumed: u64,
    wall_time_s: f64,
    threads: Option<usize>,
) -> Result<Meta, LabError> {
    files::write_bytes(&dir.join(SIGNATURES_FILE), &signatures::table(headers)?)?;
    let count = |f: fn(&TraceHeader) -> bool| headers.iter().filter(|h| f(h)).count() as u64;
    let meta = Meta {
        run: identity.clone(),
        trace_format_version: trace::VERSION,
        counts: Counts {
            episodes_in_dir: headers.len() as u64,
            inserted: count(|h| h.inserted),
            converged: count(|h| h.converged),
            resumed,
        },
        wall_time_s,
        threads,
    };
    files::write_json(&dir.join(META_FILE), &meta)?;
    Ok(meta)
}

/// The median of the convergence times of the episodes that converged.
pub fn median_converged(headers: &[TraceHeader]) -> Option<f64> {
    let mut t: Vec<f64> = headers.iter().filter_map(|h| h.t_converged_s).collect();
    median(&mut t)
}

/// The median of `values` (sorted in place); None if empty.
pub fn median(values: &mut [f64]) -> Option<f64> {
    values.sort_by(f64::total_cmp);
    let n = values.len();
    match n {
        0 => None,
        _ if n % 2 == 1 => Some(values[n / 2]),
        _ => Some(0.5 * (values[n / 2 - 1] + values[n / 2])),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn median_of_odd_even_and_empty() {
        assert_eq!(median(&mut [3.0, 1.0, 2.0]), Some(2.0));
        assert_eq!(median(&mut [4.0, 1.0, 2.0, 3.0]), Some(2.5));
        assert_eq!(median(&mut []), None);
    }

    #[test]
    fn identities_name_their_first_difference() {
        let a = RunIdentity {
            schema_version: SCHEMA_VERSION,
            program_version: "0.1.0".into(),
            controller: "linear".into(),
            seed: 1,
            episodes: 10,
            shard: None,
            range_mm: [3.0, 3.0],
            full: false,
            signature: SignatureParams::default(),
            config_units: "SI".into(),
            config: TestBedConfig::default(),
            cell: None,
            active: None,
        };
        let l = ["there", "here"];
        assert_eq!(a.difference(&a.clone(), l), None);
        let mut b = a.clone();
        b.seed = 2;
        assert_eq!(a.difference(&b, l).unwrap(), "the seed (1 there, 2 here)");
        let mut c = a.clone();
        c.config.trajectory.duration = 12.0;
        assert!(a.difference(&c, l).unwrap().contains("--config"));
        let mut d = a.clone();
        d.shard = Some(Shard { index: 0, count: 2 });
        assert_eq!(
            a.difference(&d, l).unwrap(),
            "the shard (none there, 0/2 here)"
        );
        // The fingerprint every trace carries: the same for the shards and their merge, another
        // for another seed or configuration.
        assert_eq!(a.hash(), d.hash());
        assert_eq!(a.hash().len(), 16);
        assert_ne!(a.hash(), b.hash());
        assert_ne!(a.hash(), c.hash());
        // An active collection is another run; a random one's run.json has no `active` field.
        let mut e = a.clone();
        e.active = Some(ActiveSpec {
            batch: 25,
            pool: 2000,
            restarts: 1,
        });
        assert_ne!(a.hash(), e.hash());
        assert!(
            a.difference(&e, l)
                .unwrap()
                .starts_with("the choice of misalignments (random there, active")
        );
        assert!(!serde_json::to_string(&a).unwrap().contains("active"));
        // The chosen misalignment replaces the drawn one; the sensor's stream stays the episode's.
        let (drawn, chosen) = (e.plan(3), e.plan_at(3, [1.5, -2.0]));
        assert_eq!(drawn.sensor_seed, chosen.sensor_seed);
        let [x, y] = planned_mm(&chosen);
        assert!((x - 1.5).abs() < 1e-12 && (y + 2.0).abs() < 1e-12);
    }
}
