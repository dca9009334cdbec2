//! The data collection of the paper (section V-A). Episode i of a run attempts an insertion from
//! a misalignment drawn uniformly in the range, with the chosen accommodation controller active,
//! and records its force signature and sensor trace (see [`crate::formats::folder`] for the
//! folder, [`crate::formats::trace`] for the trace format).
//!
//! Episodes run in parallel; each one's result depends on the seed and its index only, and each
//! is written to its own file, so the files are the same for any thread count, shard split or
//! interruption.
//!
//! On a real cell ([`collect_on`]) the episodes run one after another in one session: before
//! each, the peg is moved up, across to its planned misalignment from the taught hole and down to
//! the start height ([`crate::cell::reposition`]); a stopped collection resumes like a simulated
//! one, keeping every episode it finished.

use std::ops::Range;
use std::path::{Path, PathBuf};
use std::time::Instant;

use nalgebra::Vector3;
use pih_control::{
    Accommodation, Cell, Episode, SignatureParams, ToolLoad, TrajectoryParams, record_signature,
};
use pih_core::params::ensure;
use pih_core::{InvalidParameter, Valid, Validate, files};
use pih_sim::{PlannedEpisode, TestBedConfig, controller, start_episode};
use rayon::prelude::*;

use crate::cell::{CellChoice, RealSetup, reposition};
use crate::error::LabError;
use crate::formats::folder::{self, ActiveSpec, Meta, Plans, RunIdentity, Shard};
use crate::formats::trace::{self, COLUMNS, TraceHeader};
use crate::progress::{Progress, Task, TaskKind};
use crate::threads::thread_pool;

/// Largest half-width of a collection's misalignment range, mm: beyond it the peg misses the
/// hole's neighbourhood and the signature says nothing about the hole.
pub const MAX_RANGE_MM: f64 = 20.0;

/// Most episodes of one collection.
pub const MAX_EPISODES: u64 = 1_000_000;

/// What a collection runs.
#[derive(Debug, Clone, PartialEq)]
pub struct CollectParams {
    /// The test bed.
    pub config: Valid<TestBedConfig>,
    /// The accommodation controller active during the attempts.
    pub controller: Accommodation,
    /// Episodes of the whole collection (all shards together), 1 to [`MAX_EPISODES`].
    pub episodes: u64,
    /// Seed: episode i draws its misalignment and sensor noise from its own stream of it.
    pub seed: u64,
    /// Half-widths of the misalignment ranges, mm: ex uniform in [-x, x], ey in [-y, y]; each in
    /// (0, [`MAX_RANGE_MM`]].
    pub range_mm: [f64; 2],
    /// Run every attempt to the configured duration (what the convergence analysis needs)
    /// instead of stopping it when the force has converged.
    pub full: bool,
    /// Only this slice of the episodes.
    pub shard: Option<Shard>,
    /// Worker threads (None: rayon's default). The files written do not depend on it.
    pub threads: Option<usize>,
}

impl Validate for CollectParams {
    fn validate(&self) -> Result<(), InvalidParameter> {
        let n = self.episodes;
        ensure(
            (1..=MAX_EPISODES).contains(&n),
            "episodes",
            n,
            "1 to 1000000",
        )?;
        let [x, y] = self.range_mm;
        let ok = |v: f64| v.is_finite() && v > 0.0 && v <= MAX_RANGE_MM;
        ensure(
            ok(x) && ok(y),
            "range_mm",
            format!("{x},{y}"),
            "two half-widths in mm, each in (0, 20]",
        )?;
        if let Some(s) = self.shard {
            Shard::new(s.index, s.count, n)?;
        }
        Ok(())
    }
}

/// What a collection did.
#[derive(Debug, Clone)]
pub struct CollectReport {
    /// The folder's `meta.json`, as written.
    pub meta: Meta,
    /// The episodes of the folder.
    pub slice: Range<u64>,
    /// Episodes run by this call (the others were finished already).
    pub ran: usize,
    /// Of those, episodes whose trace file was there but damaged.
    pub replaced: usize,
    /// Wall time of the episodes run, s.
    pub run_time_s: f64,
    /// Median convergence time of the episodes that converged, s.
    pub median_converged_s: Option<f64>,
    /// The folder.
    pub dir: PathBuf,
}

/// Runs (or continues) the collection `params` on the simulated test bed in the folder `out`.
pub fn collect(
    params: &Valid<CollectParams>,
    out: &Path,
    progress: &dyn Progress,
) -> Result<CollectReport, LabError> {
    collect_on(params, &CellChoice::Simulated, out, progress)
}

/// Runs (or continues) the collection `params` on `cell` in the folder `out`. On a real cell the
/// control period is the robot's cycle ([`RealSetup::config`]) and the run's identity names the
/// cell, so a collection is never continued on another one.
pub fn collect_on(
    params: &Valid<CollectParams>,
    cell: &CellChoice,
    out: &Path,
    progress: &dyn Progress,
) -> Result<CollectReport, LabError> {
    let started = Instant::now();
    let run = Prepared::new(params, cell, None)?;
    let dir = out;
    folder::open(dir, &run.identity)?;
    let plans = Plans::random();
    let slice = run.identity.slice();
    let scan = run.scan(dir, &plans, slice.clone());
    let resumed = scan.headers.len() as u64;
    let mut headers = scan.headers;

    let task = progress.task(TaskKind::Episodes, Some(slice.end - slice.start), resumed);
    let run_started = Instant::now();
    let attempt = run.attempt(dir);
    let ran: Result<Vec<TraceHeader>, LabError> = match cell {
        CellChoice::Simulated => run.run_simulated(&attempt, &plans, &scan.todo, &*task),
        CellChoice::Real(setup) => {
            attempt.run_on_real_cell(setup, &scan.todo, &mut || task.advance(1))
        }
    };
    drop(task);
    let ran = ran?;
    let run_time_s = run_started.elapsed().as_secs_f64();
    headers.extend(ran);
    headers.sort_by_key(|h| h.episode);

    let wall_time_s = started.elapsed().as_secs_f64();
    // A real cell runs its episodes one after another, in the calling thread.
    let threads = match cell {
        CellChoice::Simulated => run.pool.current_num_threads(),
        CellChoice::Real(_) => 1,
    };
    let meta = folder::finish(
        dir,
        &run.identity,
        &headers,
        resumed,
        wall_time_s,
        Some(threads),
    )?;
    Ok(CollectReport {
        meta,
        slice,
        ran: scan.todo.len(),
        replaced: scan.replaced,
        run_time_s,
        median_converged_s: folder::median_converged(&headers),
        dir: dir.to_path_buf(),
    })
}

/// A collection ready to run: its identity, test bed, signature recording and threads.
pub(crate) struct Prepared {
    pub(crate) identity: RunIdentity,
    pub(crate) config: Valid<TestBedConfig>,
    pub(crate) controller: Accommodation,
    pub(crate) signature: Valid<SignatureParams>,
    pub(crate) pool: rayon::ThreadPool,
}

/// What a look at a folder's traces found, for some episodes.
pub(crate) struct Scan {
    /// The episodes still to run, in order.
    pub(crate) todo: Vec<u64>,
    /// Of those, episodes whose trace file was there but damaged or of another plan.
    pub(crate) replaced: usize,
    /// The headers of the finished ones, in episode order.
    pub(crate) headers: Vec<TraceHeader>,
}

impl Prepared {
    /// Checks `params` on `cell` and builds the run's identity (`active`: how an active
    /// collection chooses its misalignments).
    pub(crate) fn new(
        params: &Valid<CollectParams>,
        cell: &CellChoice,
        active: Option<ActiveSpec>,
    ) -> Result<Self, LabError> {
        let (config, cell_name) = match cell {
            CellChoice::Simulated => (params.config, None),
            CellChoice::Real(setup) => (setup.config(&params.config)?, Some(setup.name())),
        };
        let signature = SignatureParams {
            stop_at_convergence: !params.full,
            ..Default::default()
        };
        signature.check_period(config.timing.dt)?;
        let signature_checked = signature.check()?;
        let identity = RunIdentity {
            schema_version: folder::SCHEMA_VERSION,
            program_version: env!("CARGO_PKG_VERSION").into(),
            controller: params.controller.as_str().into(),
            seed: params.seed,
            episodes: params.episodes,
            shard: params.shard,
            range_mm: params.range_mm,
            full: params.full,
            signature,
            config_units: "SI".into(),
            config: *config,
            cell: cell_name,
            active,
        };
        Ok(Self {
            identity,
            config,
            controller: params.controller,
            signature: signature_checked,
            pool: thread_pool(params.threads)?,
        })
    }

    /// The traces of `episodes` in `dir`: a trace that reads back whole and belongs to this run
    /// (as `plans` plans it) is a finished episode.
    pub(crate) fn scan(&self, dir: &Path, plans: &Plans, episodes: Range<u64>) -> Scan {
        let identity = &self.identity;
        let found: Vec<(u64, Option<TraceHeader>, bool)> = self.pool.install(|| {
            episodes
                .into_par_iter()
                .map(|i| {
                    let exists = folder::trace_path(dir, i).exists();
                    let header = exists
                        .then(|| folder::read_trace(dir, identity, plans, i).ok())
                        .flatten()
                        .map(|t| t.header);
                    (i, header, exists)
                })
                .collect()
        });
        let todo = found
            .iter()
            .filter(|(_, h, _)| h.is_none())
            .map(|(i, _, _)| *i)
            .collect();
        let replaced = found.iter().filter(|(_, h, e)| h.is_none() && *e).count();
        let headers = found.into_iter().filter_map(|(_, h, _)| h).collect();
        Scan {
            todo,
            replaced,
            headers,
        }
    }

    /// What every episode of the run in `dir` shares.
    pub(crate) fn attempt<'a>(&'a self, dir: &'a Path) -> Attempt<'a> {
        Attempt {
            dir,
            identity: &self.identity,
            config: &self.config,
            controller: self.controller,
            signature: &self.signature,
        }
    }

    /// Runs the episodes `todo` on the simulated test bed in parallel, as `plans` plans them;
    /// returns their headers in the order of `todo`.
    pub(crate) fn run_simulated(
        &self,
        attempt: &Attempt<'_>,
        plans: &Plans,
        todo: &[u64],
        task: &dyn Task,
    ) -> Result<Vec<TraceHeader>, LabError> {
        self.pool.install(|| {
            todo.par_iter()
                .map(|&i| {
                    let plan = plans.plan(attempt.identity, i).ok_or_else(|| {
                        LabError::failed(
                            "active collection",
                            format!("episode {i} was run before its misalignment was chosen"),
                        )
                    })?;
                    let header = attempt.run(i, &plan);
                    task.advance(1);
                    header
                })
                .collect()
        })
    }
}

/// What every episode of a collection shares.
pub(crate) struct Attempt<'a> {
    dir: &'a Path,
    identity: &'a RunIdentity,
    config: &'a Valid<TestBedConfig>,
    controller: Accommodation,
    signature: &'a Valid<SignatureParams>,
}

impl Attempt<'_> {
    /// Runs episode `i`, planned as `plan`, on the simulated test bed and writes its trace;
    /// returns its header.
    fn run(&self, i: u64, plan: &PlannedEpisode) -> Result<TraceHeader, LabError> {
        let cfg = self.config;
        let name = self.controller.controller();
        let episode = start_episode(cfg, controller(cfg, name), &plan.scenario, plan.sensor_seed)
            .map_err(|e| LabError::Episode {
            index: i,
            source: e.into(),
        })?;
        Ok(self.record(i, plan, episode)?.0)
    }

    /// Runs the episodes `todo` in order in one session on the real cell of `setup`, moving the
    /// peg to each one's start first; returns their headers. An error ends the session (END to
    /// the robot); the episodes finished before it are on disk.
    fn run_on_real_cell(
        &self,
        setup: &RealSetup,
        todo: &[u64],
        done: &mut dyn FnMut(),
    ) -> Result<Vec<TraceHeader>, LabError> {
        let cfg = self.config;
        let trajectory: Valid<TrajectoryParams> = cfg.part();
        let tool: Valid<ToolLoad> = cfg.part();
        let safety = setup.safety(cfg)?;
        let mut cell = setup.connect()?;
        let name = self.controller.controller();
        let mut headers = Vec::with_capacity(todo.len());
        // The last command in force: the arm may lag it (its compliance), and the cell measures
        // steps from it.
        let mut last_command = None;
        for &i in todo {
            let plan = self.identity.plan(i);
            let e = plan.scenario.misalignment;
            let start = Vector3::new(e.x, e.y, cfg.trajectory.start_height);
            let episode_error = |e: pih_control::CellError| LabError::Episode {
                index: i,
                source: e.into(),
            };
            let speed = cfg.safety.retract_speed;
            reposition(&mut cell, last_command, start, speed, safety.max_step)
                .map_err(episode_error)?;
            let episode = Episode::start(
                &mut cell,
                controller(cfg, name),
                &trajectory,
                &tool,
                &safety,
            )
            .map_err(episode_error)?;
            let (header, command) = self.record(i, &plan, episode)?;
            headers.push(header);
            last_command = command;
            done();
        }
        Ok(headers)
    }

    /// Runs `episode`, the attempt of episode `i` planned as `plan`, and writes its trace;
    /// returns its header and its last command (W).
    fn record<C: Cell>(
        &self,
        i: u64,
        plan: &PlannedEpisode,
        episode: Episode<C>,
    ) -> Result<(TraceHeader, Option<pih_control::Vector6>), LabError> {
        let (dir, identity, cfg, signature) =
            (self.dir, self.identity, self.config, self.signature);
        // Room for a full attempt up front (capped: a very long configured attempt grows instead).
        let mut rows: Vec<[f32; 6]> = Vec::with_capacity(cfg.control_steps().min(1 << 20));
        let mut t0 = None;
        let mut last_command = None;
        let sig = record_signature(episode, signature, |s| {
            last_command = Some(s.command);
            t0.get_or_insert(s.t);
            rows.push(std::array::from_fn(|c| s.wrench[c] as f32));
        })
        .map_err(|e| LabError::Episode {
            index: i,
            source: e,
        })?;
        let [ex_mm, ey_mm] = folder::planned_mm(plan);
        let (w, o) = (&sig.wrench, &sig.outcome);
        let header = TraceHeader {
            run: identity.hash(),
            episode: i,
            ex_mm,
            ey_mm,
            fx_n: w[0],
            fy_n: w[1],
            fz_n: w[2],
            mx_nm: w[3],
            my_nm: w[4],
            mz_nm: w[5],
            t_converged_s: sig.converged_at,
            converged: sig.converged_at.is_some(),
            inserted: o.inserted,
            t_inserted_s: o.insertion_time,
            peak_force_n: o.peak_force,
            eta_n: sig.eta,
            noise_std_n: sig.noise_std,
            steps: o.steps,
            safety: o.safety.map(|e| e.fault),
            // An attempt without a row (none after the tare) has no first row: its end stands in.
            t0_s: t0.unwrap_or(o.duration),
            dt_s: cfg.timing.dt,
            columns: COLUMNS.iter().map(|c| c.to_string()).collect(),
        };
        let bytes = trace::encode(&header, &rows);
        files::write_bytes_unsynced(&folder::trace_path(dir, i), &bytes)?;
        Ok((header, last_command))
    }
}
