//! The command line: every clap type of `pih`, in one place. The choices are the libraries' own
//! enums (clap's `ValueEnum` behind their `clap` feature). Values whose checks clap cannot express
//! in one line naming the flag, the value and what is allowed (the misalignment) stay strings here
//! and are checked in [`crate::input`].

use std::path::PathBuf;

use clap::{ArgGroup, Args, Parser, Subcommand};
use pih_control::{Accommodation, ControllerName};
use pih_insert::{MoveMode, PolicyKind};
use pih_lab::design::{DesignChoice, PredictorChoice};
use pih_lab::insert::{DEFAULT_RANGE_MM, DEFAULT_SIGMA_MM, EstimatorKind};
use pih_lab::train::KernelChoice;
use pih_learn::features::FeatureSet;
use pih_learn::scaling::Scaling;
use pih_sim::Preset;
use pih_vision::{DistractorLevel, MethodName};

/// Simulated peg-in-hole insertion with the stock compliant controller and the linear and
/// nonlinear accommodation controllers of the paper.
///
/// Flags and files use millimetres, newtons and seconds (names carry the unit: `_mm`, `_n`, `_s`);
/// configuration files are SI (m, s, N, N·m, rad, kg).
#[derive(Debug, Parser)]
#[command(name = "pih", version, propagate_version = true)]
pub struct Cli {
    /// What to do.
    #[command(subcommand)]
    pub command: Command,
}

/// The subcommands.
#[derive(Debug, Subcommand)]
pub enum Command {
    /// Run one insertion attempt (or one per controller with --compare) and write its trace,
    /// summary and force plots. `pih attempt` is the same command (on a real cell it reads
    /// better).
    #[command(alias = "attempt")]
    Simulate(SimulateArgs),
    /// Time the closed loop (linear controller holding the peg on the fixture's edge, one thread).
    Bench(BenchArgs),
    /// Print a configuration as TOML (SI units): the default one, or a preset's with --preset,
    /// to start a configuration file from.
    Config(ConfigPrintArgs),
    /// Run a collection of insertion attempts with random misalignments (paper V-A), or with
    /// misalignments chosen where the models are least sure (--active), and record each one's
    /// force signature and sensor trace; resumable, shardable, parallel.
    Collect(CollectArgs),
    /// Join the folders of `pih collect --shard I/N` runs into one collection.
    Merge(MergeArgs),
    /// The learning curve of random against active collection: a held-out collection, a random
    /// and an active one; the models of the first n episodes of each, scored on the held-out
    /// set (curve.json, curve.csv, learning_curve.png/.svg).
    LearningCurve(LearningCurveArgs),
    /// The adaptation curve: a model of one cell adapted to another with n of its episodes
    /// (`pih train --prior-model`), against learning the other from scratch, both scored on a
    /// held-out collection of it (adaptation.json, adaptation.csv, adaptation.png/.svg).
    AdaptationCurve(AdaptationCurveArgs),
    /// The convergence analysis of a collection (paper V-B, criterion (3)): window statistics
    /// of F_z over episodes, convergence.json and figures 5-8.
    Convergence(ConvergenceArgs),
    /// Fit the misalignment models of a collection (paper V-C, V-D): a GP classifier of the sign
    /// of ex and of ey, a GP regressor of each; writes model.json and metrics.json.
    Train(TrainArgs),
    /// Random-forest feature importances of a collection's signatures (paper figure 9):
    /// importance.json and importance.png/.svg.
    Importance(ImportanceArgs),
    /// Predict the direction and size of the misalignment from one sensor wrench with a model
    /// written by `pih train`.
    Predict(PredictArgs),
    /// The paper end to end on the simulated test bed: collections with both controllers,
    /// convergence, models, importances, vision, insertion trials; results.json and a
    /// self-contained report, index.html.
    Reproduce(ReproduceArgs),
    /// The vision front end (paper VI-A): generate RGB-D data sets with labelme annotations,
    /// train the hole segmenter, detect a hole's 3D position, evaluate against the Hough
    /// baseline, time it.
    Vision(VisionArgs),
    /// Insertion experiments with the force policy of paper VI-B: random fixture placements, a
    /// hole estimate, corrections from the models of `pih train`; insert.json and the corrective
    /// paths (paths.png/.svg).
    Insert(InsertArgs),
    /// The force-bound sweep: randomized attempts over robot stiffness, contact stiffness,
    /// approach speed, misalignment, sensor noise and link delays, each peak force against the
    /// bound the theory predicts (or the safety limit); summary.json, sweep.csv, sweep.png/.svg.
    Sweep(SweepArgs),
    /// Design the controller (the paper's future work): search the approach speed and the
    /// gains (γ and K_a linear; K_a and f_sat nonlinear) for the fastest insertion whose peak
    /// force stays below --max-force over randomized attempts, by Bayesian optimisation against
    /// a grid; verify the choice on fresh attempts; design.json, design.toml (for --config),
    /// design_pareto.png/.svg, design_traces.png/.svg.
    Design(DesignArgs),
    /// Robustness under shift: models trained on one cell (a collection there), evaluated on
    /// others (a collection and insertion trials on each); shift.json, shift.png/.svg.
    Shift(ShiftArgs),
    /// The real cell: `pih cell emulate` puts the simulated test bed behind the MELFA and
    /// Net F/T protocols on loopback, for `--robot melfa://… --ft netft://…` to drive.
    Cell(CellArgs),
}

/// Arguments of `pih design`.
#[derive(Debug, Args)]
pub struct DesignArgs {
    /// The controller(s) to design; with both, linear and nonlinear are each searched and the
    /// faster feasible design wins.
    #[arg(long, value_enum, value_name = "NAME", default_value = "both")]
    pub controller: DesignChoice,

    /// The limit the peak sensed force must stay below over every attempt, N, in (0, 1000].
    #[arg(long, value_name = "N")]
    pub max_force: f64,

    /// The test bed: a configuration file, a preset, or both (see `pih config`); its speed and
    /// gains are the defaults the design is compared with.
    #[command(flatten)]
    pub config: ConfigArgs,

    /// The searches keep the peak force of their few attempts per point below (1 − margin) ×
    /// --max-force, so that the verification's many attempts stay below --max-force; in [0, 0.9].
    #[arg(long, value_name = "FRACTION", default_value_t = 0.1)]
    pub margin: f64,

    /// Evaluations of the Bayesian optimisation per controller, 2 to 1000.
    #[arg(long, value_name = "EVALS", default_value_t = 30)]
    pub budget: usize,

    /// Points per axis of the baseline grid, 1 to 20 (the grid evaluates its cube).
    #[arg(long, value_name = "N", default_value_t = 5)]
    pub grid: usize,

    /// Randomized attempts per evaluated point, 1 to 100000.
    #[arg(long, value_name = "K", default_value_t = 24)]
    pub attempts: u64,

    /// Fresh attempts of the final verification of the chosen point (and of the defaults),
    /// 1 to 1000000.
    #[arg(long, value_name = "K", default_value_t = 1000)]
    pub verify_attempts: u64,

    /// The hole estimator's error: each axis of the initial misalignment uniform in ±this, mm,
    /// in [0, 5].
    #[arg(long, value_name = "MM", default_value_t = 1.0)]
    pub estimator_error_mm: f64,

    /// Slowest approach speed searched, mm/s.
    #[arg(long, value_name = "MM_S", default_value_t = 1.0)]
    pub min_speed_mm_s: f64,

    /// Fastest approach speed searched, mm/s, at most 35.
    #[arg(long, value_name = "MM_S", default_value_t = 20.0)]
    pub max_speed_mm_s: f64,

    /// Seed of every draw (the results do not depend on --threads).
    #[arg(long, value_name = "S", default_value_t = 1)]
    pub seed: u64,

    /// What the policy's attempts act on at a settled force: `trained`, each point's own models
    /// (--model-episodes of its setting adapted from a prior of --prior-episodes at the
    /// configuration's), or `oracle`, the true side of the hole.
    #[arg(long, value_enum, value_name = "P", default_value = "trained")]
    pub predictor: PredictorChoice,

    /// Episodes each point collects with its own setting to adapt its models, 4 to 10000.
    #[arg(long, value_name = "N", default_value_t = 100)]
    pub model_episodes: u64,

    /// Episodes of each controller's prior collection, 20 to 100000.
    #[arg(long, value_name = "N", default_value_t = 400)]
    pub prior_episodes: u64,

    /// Instead of searching: run each controller with the configuration's gains at each of
    /// these approach speeds (mm/s, comma-separated, e.g. 1,2,5,10,20) on --attempts attempts;
    /// speeds.json, speeds.csv, speeds.png/.svg.
    #[arg(long, value_name = "V,...")]
    pub speeds_mm_s: Option<String>,

    /// Worker threads (default: rayon's). The files written do not depend on it.
    #[arg(long, value_name = "T",
          value_parser = clap::value_parser!(u64).range(1..=1024))]
    pub threads: Option<u64>,

    /// Output folder, created if missing.
    #[arg(long, value_name = "DIR")]
    pub out: PathBuf,
}

/// Arguments of `pih sweep`.
#[derive(Debug, Args)]
pub struct SweepArgs {
    /// Attempts, 1 to 10000000 (the three controllers in turn).
    #[arg(long, value_name = "N",
          value_parser = clap::value_parser!(u64).range(1..=10_000_000))]
    pub episodes: u64,

    /// Seed of the draws and the sensors' noise.
    #[arg(long, value_name = "S", default_value_t = 1)]
    pub seed: u64,

    /// The test bed: a configuration file, a preset, or both (see `pih config`).
    #[command(flatten)]
    pub config: ConfigArgs,

    /// Worker threads (default: rayon's). The files written do not depend on it.
    #[arg(long, value_name = "T",
          value_parser = clap::value_parser!(u64).range(1..=1024))]
    pub threads: Option<u64>,

    /// Output folder: run.json, chunks/, sweep.csv, summary.json, sweep.png/.svg. A folder of
    /// the same sweep is continued; one of another is refused.
    #[arg(long, value_name = "DIR")]
    pub out: PathBuf,
}

/// Arguments of `pih simulate`.
#[derive(Debug, Args)]
#[command(group(ArgGroup::new("which").required(true).args(["controller", "compare", "creep"])))]
pub struct SimulateArgs {
    /// Controller to run (bounded-nonlinear: eq. (2) with a schedule that stops at f_stop,
    /// beyond the paper).
    #[arg(long, value_enum, value_name = "NAME")]
    pub controller: Option<ControllerName>,

    /// Run stock, linear and nonlinear on the same scenario and seed; write one subfolder each
    /// and force_compare.png/.svg (F_z in N against t in s). Not on a real cell.
    #[arg(long, conflicts_with = "robot")]
    pub compare: bool,

    /// Run nonlinear (eq. 2) and bounded-nonlinear on the same scenario and seed for
    /// --duration-s (default 300) and write creep.csv, creep.json and creep.png/.svg: F_z's 1 s
    /// means against t, eq. (2)'s predicted creep f_sat + ln(1 + K_a K_s v t)/K_a and the
    /// bounded variant's bound. Not on a real cell.
    #[arg(long, conflicts_with = "robot")]
    pub creep: bool,

    /// Length of each attempt after the tare, s, in (0, 3600]: replaces the configuration's
    /// trajectory.duration (default: the configuration's, 30 s; 300 s with --creep).
    #[arg(long, value_name = "S")]
    pub duration_s: Option<f64>,

    /// Misalignment e = (ex, ey) at the start, mm: the peg axis' position minus the hole axis'
    /// position in the world's x-y plane; two numbers separated by a comma, each within ±50,
    /// e.g. 1.5,-0.5 (the paper samples each in [-3, 3]).
    #[arg(long, value_name = "X,Y", allow_hyphen_values = true)]
    pub misalignment_mm: String,

    /// The test bed: a configuration file, a preset, or both (see `pih config`).
    #[command(flatten)]
    pub config: ConfigArgs,

    /// Seed of the random generator (sensor noise).
    #[arg(long, value_name = "N", default_value_t = 1)]
    pub seed: u64,

    /// Output folder, created if missing: trace.csv (t_s, positions in mm, rotations in mrad,
    /// wrench in N and N·m), summary.json, force.png, force.svg.
    #[arg(long, value_name = "DIR")]
    pub out: PathBuf,

    /// A real cell instead of the simulation. The attempt starts from the pose the robot
    /// reports; --misalignment-mm is recorded as given.
    #[command(flatten)]
    pub cell: RealCellArgs,
}

/// The real cell a command runs on instead of the simulation; the rest of the cell (cycle,
/// frames, sensor counts and mounting, limits) is the config's [cell] section.
#[derive(Debug, Args)]
#[command(next_help_heading = "Real cell (instead of the simulation; see docs/guide.md)")]
pub struct RealCellArgs {
    /// The robot's MELFA real-time external control address, melfa://HOST[:PORT] (port 10000
    /// by default). Needs --ft.
    #[arg(long, value_name = "URL", requires = "ft")]
    pub robot: Option<String>,

    /// The wrist sensor's Net F/T RDT address, netft://HOST[:PORT] (port 49152 by default).
    /// Needs --robot.
    #[arg(long, value_name = "URL", requires = "robot")]
    pub ft: Option<String>,
}

/// Arguments of `pih cell`.
#[derive(Debug, Args)]
pub struct CellArgs {
    /// What to do.
    #[command(subcommand)]
    pub command: CellCommand,
}

/// The subcommands of `pih cell`.
#[derive(Debug, Subcommand)]
pub enum CellCommand {
    /// The simulated test bed behind the MELFA and Net F/T protocols on UDP, in real time at
    /// the test bed's control period, for one session (until the client's END, Ctrl-C or
    /// --idle-timeout of silence). Prints `robot ADDR sensor ADDR` first.
    Emulate(EmulateArgs),
    /// Teach the hole: with the peg jogged into the hole (centred by its walls), read the pose
    /// the robot reports (nothing moves) and write taught_hole.toml beside --config; commands
    /// with that --config then take it as [cell.frames] taught_hole_mm.
    Teach(TeachArgs),
}

/// Arguments of `pih cell teach`.
#[derive(Debug, Args)]
pub struct TeachArgs {
    /// The robot's MELFA real-time external control address, melfa://HOST[:PORT].
    #[arg(long, value_name = "URL")]
    pub robot: String,

    /// The wrist sensor's RDT address, netft://HOST[:PORT] (the session needs its stream).
    #[arg(long, value_name = "URL")]
    pub ft: String,

    /// The configuration the taught hole goes with; taught_hole.toml is written beside it.
    #[arg(long, value_name = "FILE")]
    pub config: PathBuf,

    /// How far the peg's tip is below the hole's top, mm (0 to 100).
    #[arg(long, value_name = "D", default_value_t = 0.0)]
    pub depth_mm: f64,

    /// How long to average the reported pose, s (0.01 to 60).
    #[arg(long, value_name = "S", default_value_t = 1.0)]
    pub seconds: f64,
}

/// Arguments of `pih cell emulate`.
#[derive(Debug, Args)]
pub struct EmulateArgs {
    /// Address of the emulated robot controller (port 0: any free port).
    #[arg(long, value_name = "ADDR", default_value = "127.0.0.1:10000")]
    pub melfa: String,

    /// Address of the emulated Net F/T (port 0: any free port).
    #[arg(long, value_name = "ADDR", default_value = "127.0.0.1:49152")]
    pub ft: String,

    /// The test bed: a configuration file, a preset, or both (see `pih config`).
    #[command(flatten)]
    pub config: ConfigArgs,

    /// Where the peg starts: misalignment (ex, ey) from the hole, mm.
    #[arg(
        long,
        value_name = "X,Y",
        allow_hyphen_values = true,
        default_value = "2,0"
    )]
    pub misalignment_mm: String,

    /// Seed of the sensor's noise.
    #[arg(long, value_name = "N", default_value_t = 1)]
    pub seed: u64,

    /// End after this long without a packet from the client, s (0.1 to 3600).
    #[arg(long, value_name = "S", default_value_t = 5.0)]
    pub idle_timeout: f64,
}

/// Arguments of `pih bench`.
#[derive(Debug, Args)]
pub struct BenchArgs {
    /// Print the report as one JSON object on one line (contact resolution in m and mm).
    #[arg(long)]
    pub json: bool,

    /// The test bed: a configuration file, a preset, or both (see `pih config`).
    #[command(flatten)]
    pub config: ConfigArgs,

    /// Control cycles timed per run (five runs, each after 10 s of simulated settling).
    #[arg(long, value_name = "N", default_value_t = 200_000,
          value_parser = clap::value_parser!(u64).range(1..=1_000_000_000))]
    pub steps: u64,
}

/// Arguments of `pih collect`.
#[derive(Debug, Args)]
pub struct CollectArgs {
    /// Accommodation controller active during the attempts.
    #[arg(long, value_enum, value_name = "NAME")]
    pub controller: Accommodation,

    /// Episodes of the whole collection (all shards together), 1 to 1000000.
    #[arg(long, value_name = "N",
          value_parser = clap::value_parser!(u64).range(1..=1_000_000))]
    pub episodes: u64,

    /// Seed of the collection: episode i draws its misalignment and sensor noise from its own
    /// stream of it, so results do not depend on threads or shards.
    #[arg(long, value_name = "S", default_value_t = 1)]
    pub seed: u64,

    /// The test bed: a configuration file, a preset, or both (see `pih config`).
    #[command(flatten)]
    pub config: ConfigArgs,

    /// Half-widths of the misalignment ranges, mm: ex uniform in [-X, X], ey in [-Y, Y]; each
    /// in (0, 20].
    #[arg(long, value_name = "X,Y", default_value = "3,3")]
    pub range_mm: String,

    /// Run every attempt to the configured duration (what `pih convergence` needs) instead of
    /// stopping it when the force has converged (the paper's use of the criterion).
    #[arg(long)]
    pub full: bool,

    /// Run only the I-th (0-based) of N contiguous slices of the episodes; `pih merge` joins the
    /// slices' folders.
    #[arg(long, value_name = "I/N")]
    pub shard: Option<String>,

    /// Worker threads (default: rayon's, the number of CPUs or RAYON_NUM_THREADS). The files
    /// written do not depend on it.
    #[arg(long, value_name = "T",
          value_parser = clap::value_parser!(u64).range(1..=1024))]
    pub threads: Option<u64>,

    /// Output folder: run.json, episodes/NNNNNN.trace, signatures.csv, meta.json. A folder of
    /// the same run is continued (finished episodes are kept); one of another run is refused.
    #[arg(long, value_name = "DIR")]
    pub out: PathBuf,

    /// A real cell instead of the simulation: the episodes one after another in one session;
    /// before each, the peg moves up, across to its misalignment from the taught hole
    /// ([cell.frames] taught_hole_mm) and down to the start height. --threads does not apply.
    #[command(flatten)]
    pub cell: RealCellArgs,

    /// Active collection: each batch of episodes goes where the models fitted on the episodes
    /// before it are least sure (predicted error and wrong-sign chance of the misalignment
    /// models at the signature a surrogate predicts); the first batch is random. Writes
    /// active.json with the chosen misalignments. Simulation only, not sharded.
    #[arg(long)]
    pub active: bool,

    /// Episodes per batch of an active collection, 2 to 1000 (each batch runs in parallel).
    #[arg(long, value_name = "B", requires = "active",
          default_value_t = pih_lab::active::DEFAULT_BATCH)]
    pub batch: u64,

    /// Candidate misalignments scored for each batch of an active collection, 100 to 100000.
    #[arg(long, value_name = "M", requires = "active",
          default_value_t = pih_lab::active::DEFAULT_POOL)]
    pub pool: u64,

    /// Random restarts of the hyper-parameter searches of an active collection's models, 0 to
    /// 10.
    #[arg(long, value_name = "R", requires = "active",
          default_value_t = pih_lab::active::DEFAULT_RESTARTS)]
    pub active_restarts: u64,
}

/// Arguments of `pih adaptation-curve`.
#[derive(Debug, Args)]
pub struct AdaptationCurveArgs {
    /// The cell the prior model is learned on: a preset (ideal, lab, harsh), a preset set up
    /// again with another calibration (`lab@7`: calibration seed 7), or a configuration file.
    #[arg(long, value_name = "CELL", default_value = "ideal")]
    pub source: String,

    /// The cell adapted to, as --source takes it.
    #[arg(long, value_name = "CELL", default_value = "lab")]
    pub target: String,

    /// Accommodation controller of every collection.
    #[arg(long, value_enum, value_name = "NAME", default_value = "linear")]
    pub controller: Accommodation,

    /// Episodes of the source collection.
    #[arg(long, value_name = "N", default_value_t = 1200)]
    pub source_episodes: u64,

    /// Episodes of the target collection: the reference model learns from all of them, the
    /// adapted ones from blocks of its first ones.
    #[arg(long, value_name = "N", default_value_t = 1200)]
    pub target_episodes: u64,

    /// Episodes of the target cell's held-out collection.
    #[arg(long, value_name = "N", default_value_t = 300)]
    pub heldout: u64,

    /// Numbers of target episodes adapted with, increasing.
    #[arg(
        long,
        value_name = "N,N,...",
        value_delimiter = ',',
        default_value = "10,25,50,100,200"
    )]
    pub sizes: Vec<u64>,

    /// Disjoint blocks of target episodes per size; the curve is their mean.
    #[arg(long, value_name = "R", default_value_t = 3)]
    pub repeats: u64,

    /// Half-width of every collection's misalignments, mm.
    #[arg(long, value_name = "R", default_value_t = 3.0)]
    pub range_mm: f64,

    /// Restarts of each fit's hyper-parameter searches (the fits are `pih train`'s default,
    /// `--kernel auto`, and so is this default).
    #[arg(long, value_name = "R", default_value_t = pih_lab::train::AUTO_RESTARTS)]
    pub restarts: u64,

    /// Seed of the source collection and of the fits (the target's and held-out seeds are
    /// derived from it).
    #[arg(long, value_name = "S", default_value_t = 1)]
    pub seed: u64,

    /// Worker threads (default: one per core). The results do not depend on it.
    #[arg(long, value_name = "T",
          value_parser = clap::value_parser!(u64).range(1..=1024))]
    pub threads: Option<u64>,

    /// Output folder.
    #[arg(long, value_name = "DIR")]
    pub out: PathBuf,
}

/// Arguments of `pih learning-curve`.
#[derive(Debug, Args)]
pub struct LearningCurveArgs {
    /// Accommodation controller of the collections.
    #[arg(long, value_enum, value_name = "NAME", default_value = "linear")]
    pub controller: Accommodation,

    /// Seed of the random and the active collections and of the fits.
    #[arg(long, value_name = "S", default_value_t = 1)]
    pub seed: u64,

    /// Seed of the held-out collection (another than --seed).
    #[arg(long, value_name = "S", default_value_t = 1001)]
    pub heldout_seed: u64,

    /// Episodes of the held-out collection.
    #[arg(long, value_name = "N", default_value_t = 300)]
    pub heldout: u64,

    /// Sizes at which the random collection is scored, increasing; the largest is the
    /// reference the active collection is held against.
    #[arg(
        long,
        value_name = "N,N,...",
        value_delimiter = ',',
        default_value = "25,50,75,100,150,200,400,800,1200"
    )]
    pub random_sizes: Vec<u64>,

    /// Sizes at which the active collection is scored, increasing (multiples of --batch are
    /// what an active collection of that length holds).
    #[arg(
        long,
        value_name = "N,N,...",
        value_delimiter = ',',
        default_value = "25,50,75,100,150,200,300,400"
    )]
    pub active_sizes: Vec<u64>,

    /// Episodes per batch of the active collection.
    #[arg(long, value_name = "B", default_value_t = pih_lab::active::DEFAULT_BATCH)]
    pub batch: u64,

    /// Candidates scored per batch of the active collection.
    #[arg(long, value_name = "M", default_value_t = pih_lab::active::DEFAULT_POOL)]
    pub pool: u64,

    /// Restarts of the active collection's hyper-parameter searches.
    #[arg(long, value_name = "R", default_value_t = pih_lab::active::DEFAULT_RESTARTS)]
    pub active_restarts: u64,

    /// Restarts of each scored fit's hyper-parameter searches (the fits are `pih train`'s
    /// default, `--kernel auto`, and so is this default).
    #[arg(long, value_name = "R", default_value_t = pih_lab::train::AUTO_RESTARTS)]
    pub restarts: u64,

    /// Half-widths of the misalignment ranges, mm, of all three collections.
    #[arg(long, value_name = "X,Y", default_value = "3,3")]
    pub range_mm: String,

    /// The test bed: a configuration file, a preset, or both (see `pih config`).
    #[command(flatten)]
    pub config: ConfigArgs,

    /// Worker threads (default: rayon's). The results do not depend on it.
    #[arg(long, value_name = "T",
          value_parser = clap::value_parser!(u64).range(1..=1024))]
    pub threads: Option<u64>,

    /// Output folder: heldout/, random/, active/ (collection folders, continued if there),
    /// curve.json, curve.csv, learning_curve.png/.svg.
    #[arg(long, value_name = "DIR")]
    pub out: PathBuf,
}

/// Arguments of `pih merge`.
#[derive(Debug, Args)]
pub struct MergeArgs {
    /// Output folder of the joined collection.
    #[arg(long, value_name = "DIR")]
    pub out: PathBuf,

    /// Folders of finished `pih collect --shard` runs of one collection, together holding every
    /// episode exactly once.
    #[arg(value_name = "SHARD_DIR", required = true)]
    pub shards: Vec<PathBuf>,
}

/// Arguments of `pih convergence`.
#[derive(Debug, Args)]
pub struct ConvergenceArgs {
    /// Folder of a finished collection (best collected with --full: otherwise each episode
    /// covers only the time until it stopped).
    #[arg(long, value_name = "DIR")]
    pub data: PathBuf,

    /// Output folder: convergence.json, mean_fz.png/.svg, std_fz.png/.svg.
    #[arg(long, value_name = "DIR")]
    pub out: PathBuf,

    /// Length of a window, s; rounded to whole control periods (at least two).
    #[arg(
        long,
        value_name = "W",
        default_value_t = 1.0,
        allow_hyphen_values = true
    )]
    pub window_s: f64,

    /// η_th, N: largest change of each of the four statistics between windows. Default: three
    /// standard errors of the change of a window mean of the sensor's noise,
    /// 3·√2·σ/√n, with σ the median over episodes of the f_z noise measured in the tare and n
    /// the samples per window (the same rule for every controller).
    #[arg(long, value_name = "N", allow_hyphen_values = true)]
    pub eta: Option<f64>,
}

/// Arguments of `pih train`.
#[derive(Debug, Args)]
pub struct TrainArgs {
    /// Folder of a finished collection (`pih collect`): its signatures.csv and meta.json.
    #[arg(long, value_name = "DIR")]
    pub data: PathBuf,

    /// Output folder: model.json (the four models, versioned) and metrics.json.
    #[arg(long, value_name = "DIR")]
    pub out: PathBuf,

    /// Wrench components the models see.
    #[arg(long, value_enum, value_name = "SET", default_value = "full")]
    pub features: FeatureSet,

    /// Kernel shape of the GPs: one length scale, one per feature, or per model the better of
    /// the two (and of standard and quantile scaling, unless --scaling fixes it) by 5-fold
    /// cross-validation on the training rows (from 600 rows on, screened on 300 of them and
    /// only the winner fitted to all); metrics.json lists every candidate's scores.
    #[arg(long, value_enum, value_name = "KIND", default_value = "auto")]
    pub kernel: KernelChoice,

    /// Input scaling, fitted on the training rows (default: standard for a fixed kernel, chosen
    /// by --kernel auto).
    #[arg(long, value_enum, value_name = "KIND")]
    pub scaling: Option<Scaling>,

    /// Fraction of the episodes held out for the test metrics (stratified by the signs of ex
    /// and ey), in (0, 1).
    #[arg(long, value_name = "F", default_value_t = 0.3)]
    pub test_fraction: f64,

    /// Instead of one split: k-fold cross-validation (2 to 20 folds); the metrics are the mean
    /// and standard deviation over the folds, and model.json is fitted on all episodes.
    #[arg(long, value_name = "K",
          value_parser = clap::value_parser!(u64).range(2..=20))]
    pub folds: Option<u64>,

    /// Seed of the split and of the hyper-parameter restarts.
    #[arg(long, value_name = "N", default_value_t = 1)]
    pub seed: u64,

    /// Random restarts of each hyper-parameter search, after the run from the default start
    /// (default: 2 for a fixed kernel; 0 for --kernel auto, whose ARD searches start from the
    /// isotropic optimum).
    #[arg(long, value_name = "N",
          value_parser = clap::value_parser!(u64).range(0..=50))]
    pub restarts: Option<u64>,

    /// Most rows a GP is fitted on, 10 to 20000: a larger table is subsampled to this many
    /// (seeded by --seed; metrics.json and the summary say so). A GP's time grows as the cube of
    /// its rows.
    #[arg(long, value_name = "N", default_value_t = pih_lab::train::DEFAULT_MAX_ROWS as u64,
          value_parser = clap::value_parser!(u64).range(10..=20_000))]
    pub max_rows: u64,

    /// A model of another cell (its model.json, from `pih train`) to adapt from: the models
    /// then see its predictions beside each signature and learn from --data how far to trust
    /// them, so that a few signatures of this cell suffice. Its feature set must be --features.
    #[arg(long, value_name = "FILE")]
    pub prior_model: Option<PathBuf>,
}

/// Arguments of `pih importance`.
#[derive(Debug, Args)]
pub struct ImportanceArgs {
    /// Folder of a finished collection (`pih collect`).
    #[arg(long, value_name = "DIR")]
    pub data: PathBuf,

    /// Output folder: importance.json, importance.png, importance.svg.
    #[arg(long, value_name = "DIR")]
    pub out: PathBuf,

    /// Wrench components ranked.
    #[arg(long, value_enum, value_name = "SET", default_value = "full")]
    pub features: FeatureSet,

    /// Trees per forest (one forest per axis), 1 to 10000.
    #[arg(long, value_name = "N", default_value_t = 100,
          value_parser = clap::value_parser!(u64).range(1..=10_000))]
    pub trees: u64,

    /// Seed of the bootstrap samples and feature subsets.
    #[arg(long, value_name = "N", default_value_t = 1)]
    pub seed: u64,
}

/// Arguments of `pih predict`.
#[derive(Debug, Args)]
pub struct PredictArgs {
    /// A model file written by `pih train` (model.json).
    #[arg(long, value_name = "FILE")]
    pub model: PathBuf,

    /// The settled sensor wrench: fx,fy,fz in N and mx,my,mz in N·m, sensor frame, comma
    /// separated (six numbers, whatever the model's feature set: it picks its own).
    #[arg(long, value_name = "FX,FY,FZ,MX,MY,MZ", allow_hyphen_values = true)]
    pub wrench: String,

    /// Print one JSON object instead of text.
    #[arg(long)]
    pub json: bool,
}

/// Arguments of `pih reproduce`.
#[derive(Debug, Args)]
pub struct ReproduceArgs {
    /// Output folder (see the README for its layout); rerun on the same folder to continue an
    /// interrupted reproduction.
    #[arg(long, value_name = "DIR")]
    pub out: PathBuf,

    /// A small version for a smoke test: 120 episodes per collection, a few images and trials.
    #[arg(long)]
    pub quick: bool,

    /// Seed of every stage.
    #[arg(long, value_name = "N", default_value_t = 1)]
    pub seed: u64,

    /// The test bed: a configuration file, a preset, or both (see `pih config`).
    #[command(flatten)]
    pub config: ConfigArgs,

    /// Worker threads of the parallel stages (default: one per core); results do not depend on it.
    #[arg(long, value_name = "N",
          value_parser = clap::value_parser!(u64).range(1..=1024))]
    pub threads: Option<u64>,

    /// Another reproduction's folder (e.g. one run with `--preset ideal`): the report shows its
    /// convergence, Tables I and II and insertion figures beside these.
    #[arg(long, value_name = "DIR")]
    pub beside: Option<PathBuf>,
}

/// Arguments of `pih vision`.
#[derive(Debug, Args)]
pub struct VisionArgs {
    /// What to do.
    #[command(subcommand)]
    pub command: VisionCommand,
}

/// The subcommands of `pih vision`.
#[derive(Debug, Subcommand)]
pub enum VisionCommand {
    /// Render a data set of the simulated D435: colour PNGs, 16-bit depth PNGs (mm), camera JSON
    /// (intrinsics, pose, true hole centre in W, mm) and one labelme JSON per image.
    Generate(GenerateArgs),
    /// Train the hole segmenter on a folder of images with labelme annotations (CPU, seeded).
    Train(VisionTrainArgs),
    /// Find the hole in one RGB-D frame; prints its centre in W (mm) and a confidence.
    Detect(DetectArgs),
    /// Detection rate, false positives per image and 3D error of the segmenter and of the Hough
    /// baseline on a generated set; writes vision_eval.json.
    Eval(EvalArgs),
    /// Time inference per frame on one thread (segmenter + localisation, and Hough) and training.
    Bench(VisionBenchArgs),
}

/// Arguments of `pih vision generate`.
#[derive(Debug, Args)]
pub struct GenerateArgs {
    /// Images to render, 1 to 100000.
    #[arg(long, value_name = "N", value_parser = clap::value_parser!(u64).range(1..=100_000))]
    pub images: u64,
    /// Seed: image i draws its scene and noise from its own stream of it.
    #[arg(long, value_name = "S", default_value_t = 1)]
    pub seed: u64,
    /// Distractors on the fixture and the table.
    #[arg(long, value_enum, value_name = "LEVEL", default_value = "normal")]
    pub distractors: DistractorLevel,
    /// Shorthand for --distractors hard.
    #[arg(long, conflicts_with = "distractors")]
    pub hard: bool,
    /// Output folder (created if missing): dataset.json and NNNNNN.png, NNNNNN_depth.png,
    /// NNNNNN_camera.json, NNNNNN.json per image.
    #[arg(long, value_name = "DIR")]
    pub out: PathBuf,
}

/// Arguments of `pih vision train`.
#[derive(Debug, Args)]
pub struct VisionTrainArgs {
    /// Folder of images: STEM_camera.json, STEM_depth.png, the colour PNG and the labelme
    /// STEM.json of each (what `pih vision generate` writes).
    #[arg(long, value_name = "DIR")]
    pub data: PathBuf,
    /// Model file to write.
    #[arg(long, value_name = "MODEL")]
    pub out: PathBuf,
    /// Seed of the initial weights, crops and flips: the same seed and data give the same file.
    #[arg(long, value_name = "S", default_value_t = 1)]
    pub seed: u64,
    /// Passes over the images, 1 to 10000.
    #[arg(long, value_name = "N", default_value_t = 12,
          value_parser = clap::value_parser!(u64).range(1..=10_000))]
    pub epochs: u64,
    /// Stop after this many optimisation steps (for quick runs); default: all epochs.
    #[arg(long, value_name = "N", value_parser = clap::value_parser!(u64).range(1..=10_000_000))]
    pub steps: Option<u64>,
    /// Use only the first N images of the folder.
    #[arg(long, value_name = "N", value_parser = clap::value_parser!(u64).range(1..=10_000_000))]
    pub max_images: Option<u64>,
}

/// Arguments of `pih vision detect`.
#[derive(Debug, Args)]
pub struct DetectArgs {
    /// Colour PNG.
    #[arg(long, value_name = "PNG")]
    pub color: PathBuf,
    /// Depth PNG registered to colour, 16-bit, in the camera JSON's depth unit (1 mm).
    #[arg(long, value_name = "PNG")]
    pub depth: PathBuf,
    /// Camera JSON: intrinsics and pose W ← C (as `pih vision generate` writes it).
    #[arg(long, value_name = "JSON")]
    pub camera: PathBuf,
    /// Segmenter model (`pih vision train`); required by --method learned.
    #[arg(long, value_name = "MODEL")]
    pub model: Option<PathBuf>,
    /// Detector.
    #[arg(long, value_enum, value_name = "METHOD", default_value = "learned")]
    pub method: MethodName,
    /// Print all detections as one JSON object (mm).
    #[arg(long)]
    pub json: bool,
}

/// Arguments of `pih vision eval`.
#[derive(Debug, Args)]
pub struct EvalArgs {
    /// A generated folder (its camera JSONs hold the true hole centres).
    #[arg(long, value_name = "DIR")]
    pub data: PathBuf,
    /// Segmenter model.
    #[arg(long, value_name = "MODEL")]
    pub model: PathBuf,
    /// Output folder: vision_eval.json.
    #[arg(long, value_name = "DIR")]
    pub out: PathBuf,
    /// A detection within this distance of the true centre is the hole, mm; in (0, 50].
    #[arg(
        long,
        value_name = "MM",
        default_value_t = 5.0,
        allow_hyphen_values = true
    )]
    pub match_radius_mm: f64,
}

/// Arguments of `pih vision bench`.
#[derive(Debug, Args)]
pub struct VisionBenchArgs {
    /// Segmenter model to time; without one, a model is trained on the bench's own images.
    #[arg(long, value_name = "MODEL")]
    pub model: Option<PathBuf>,
    /// Frames timed per method, 1 to 1000.
    #[arg(long, value_name = "N", default_value_t = 20,
          value_parser = clap::value_parser!(u64).range(1..=1000))]
    pub frames: u64,
    /// Images of the training measurement (one epoch), 8 to 10000.
    #[arg(long, value_name = "N", default_value_t = 64,
          value_parser = clap::value_parser!(u64).range(8..=10_000))]
    pub train_images: u64,
    /// Print the report as one JSON object on one line.
    #[arg(long)]
    pub json: bool,
}

/// Arguments of `pih insert`.
#[derive(Debug, Args)]
pub struct InsertArgs {
    /// Accommodation controller active during the attempts (the models should be trained on a
    /// collection of the same controller).
    #[arg(long, value_enum, value_name = "NAME")]
    pub controller: Accommodation,

    /// Correction policy.
    #[arg(long, value_enum, value_name = "NAME", default_value = "classifier")]
    pub policy: PolicyKind,

    /// Number of trials, 1 to 100000.
    #[arg(long, value_name = "N",
          value_parser = clap::value_parser!(u64).range(1..=100_000))]
    pub trials: u64,

    /// Folder holding model.json, as written by `pih train`.
    #[arg(long, value_name = "DIR")]
    pub models: PathBuf,

    /// Hole estimator.
    #[arg(long, value_enum, value_name = "NAME", default_value = "vision")]
    pub estimator: EstimatorKind,

    /// Vision estimator: the segmenter model file (`pih vision train --out`).
    #[arg(long, value_name = "FILE")]
    pub vision_model: Option<PathBuf>,

    /// Uniform estimator: half-width of the error's square, mm, in (0, 100] (the paper's
    /// collection probed ±3 mm).
    #[arg(long, value_name = "R", default_value_t = DEFAULT_RANGE_MM, allow_hyphen_values = true)]
    pub range_mm: f64,

    /// Noisy estimator: standard deviation of the error on each axis, mm, in [0, 100].
    #[arg(long, value_name = "S", default_value_t = DEFAULT_SIGMA_MM, allow_hyphen_values = true)]
    pub sigma_mm: f64,

    /// Noisy estimator: constant bias of the estimate, mm, X,Y (each within ±100).
    #[arg(
        long,
        value_name = "X,Y",
        default_value = "0,0",
        allow_hyphen_values = true
    )]
    pub bias_mm: String,

    /// How the reference moves between corrections.
    #[arg(long = "move", value_enum, value_name = "MODE", default_value = "lift")]
    pub move_mode: MoveMode,

    /// Seed: trial i draws its placement, sensor noise and estimator noise from its own stream
    /// of it, so results do not depend on --threads.
    #[arg(long, value_name = "S", default_value_t = 1)]
    pub seed: u64,

    /// The test bed: a configuration file, a preset, or both (see `pih config`).
    #[command(flatten)]
    pub config: ConfigArgs,

    /// Policy and work-area parameters (TOML, SI units): a `[policy]` table with the fields of
    /// `pih_insert::PolicyParams` and an `[area]` table with `x_m`, `y_m`, `yaw_rad` ranges;
    /// missing fields take their defaults. --policy and --move override `policy.kind` and
    /// `policy.move_mode`.
    #[arg(long, value_name = "FILE")]
    pub policy_config: Option<PathBuf>,

    /// Worker threads (default: rayon's). The results do not depend on it.
    #[arg(long, value_name = "T",
          value_parser = clap::value_parser!(u64).range(1..=1024))]
    pub threads: Option<u64>,

    /// Output folder: insert.json, run.json, paths.png, paths.svg.
    #[arg(long, value_name = "DIR")]
    pub out: PathBuf,

    /// A real cell instead of the simulation: the trials one after another in one session,
    /// each from its initial misalignment (the noisy estimator's error; the only estimator
    /// there) from the taught hole.
    #[command(flatten)]
    pub cell: RealCellArgs,
}

/// `pih config`.
#[derive(Debug, Args)]
pub struct ConfigPrintArgs {
    /// The cell to print: ideal (the default), lab or harsh.
    #[arg(long, value_enum, value_name = "NAME", default_value = "ideal")]
    pub preset: Preset,
}

/// Which test bed: a configuration file (TOML, SI units), a named cell, or both.
#[derive(Debug, Args, Clone, Default)]
pub struct ConfigArgs {
    /// Test-bed configuration (TOML, SI units); fields it leaves out take the preset's values
    /// (`pih config --preset NAME` prints them all).
    #[arg(long, value_name = "FILE")]
    pub config: Option<PathBuf>,

    /// The cell the file's fields apply to: ideal (every error source off), lab (a careful
    /// lab's calibration, stiffness, grasp, friction, sensor and link errors) or harsh (the
    /// upper end of what labs report). Default: ideal (lab for `pih reproduce`).
    #[arg(long, value_enum, value_name = "NAME")]
    pub preset: Option<Preset>,
}

/// `pih shift`.
#[derive(Debug, Args)]
pub struct ShiftArgs {
    /// The cell the models are trained on: a preset (ideal, lab, harsh), a preset set up again
    /// with another calibration, grasp and fixture mounting (`lab@7`: calibration seed 7), or a
    /// configuration file (over ideal).
    #[arg(long, value_name = "CELL")]
    pub train: String,

    /// The cells they are evaluated on, comma-separated, each as --train takes it.
    #[arg(long, value_name = "CELL,...")]
    pub test: String,

    /// Accommodation controller of every attempt.
    #[arg(long, value_enum, value_name = "NAME", default_value = "linear")]
    pub controller: Accommodation,

    /// Insertion policy of the trials.
    #[arg(long, value_enum, value_name = "KIND", default_value = "regression")]
    pub policy: PolicyKind,

    /// Episodes of the training collection.
    #[arg(long, value_name = "N", default_value_t = 1200)]
    pub train_episodes: u64,

    /// Episodes of each test collection.
    #[arg(long, value_name = "N", default_value_t = 300)]
    pub test_episodes: u64,

    /// Insertion trials on each test cell.
    #[arg(long, value_name = "N", default_value_t = 100)]
    pub trials: u64,

    /// Half-width of the misalignments and of the trials' start errors, mm.
    #[arg(long, value_name = "R", default_value_t = 3.0)]
    pub range_mm: f64,

    /// Restarts of the GP hyper-parameter search.
    #[arg(long, value_name = "N", default_value_t = 2)]
    pub restarts: u64,

    /// Seed of every stage.
    #[arg(long, value_name = "S", default_value_t = 1)]
    pub seed: u64,

    /// Worker threads (default: one per core). The results do not depend on it.
    #[arg(long, value_name = "T",
          value_parser = clap::value_parser!(u64).range(1..=1024))]
    pub threads: Option<u64>,

    /// Output folder.
    #[arg(long, value_name = "DIR")]
    pub out: PathBuf,
}
