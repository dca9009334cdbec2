//! The command line: clap types only. Values whose checks clap cannot express in one line naming
//! the flag, the value and what is allowed (the misalignment) stay strings here and are checked in
//! [`crate::input`].

use std::path::PathBuf;

use clap::{ArgGroup, Args, Parser, Subcommand, ValueEnum};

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
    /// summary and force plots.
    Simulate(SimulateArgs),
    /// Time the closed loop (linear controller holding the peg on the fixture's edge, one thread).
    Bench(BenchArgs),
    /// Print the default configuration as TOML (SI units), to start a configuration file from.
    Config,
    /// Run a collection of insertion attempts with random misalignments (paper V-A) and record
    /// each one's force signature and sensor trace; resumable, shardable, parallel.
    Collect(CollectArgs),
    /// Join the folders of `pih collect --shard I/N` runs into one collection.
    Merge(MergeArgs),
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
    Vision(crate::vision::VisionArgs),
    /// Insertion experiments with the force policy of paper VI-B: random fixture placements, a
    /// hole estimate, corrections from the models of `pih train`; insert.json and the corrective
    /// paths (paths.png/.svg).
    Insert(crate::insert::InsertArgs),
}

/// A controller, by the name used on the command line and in configuration files.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum ControllerName {
    /// The stock compliant position controller: the reference as is; contact force keeps rising.
    Stock,
    /// Linear accommodation, eq. (1): a discounted sum of past forces backs the command off.
    Linear,
    /// Nonlinear accommodation, eq. (2): a sigmoid of the force cancels the reference increment.
    Nonlinear,
}

impl ControllerName {
    /// All controllers, in the order `--compare` runs them.
    pub const ALL: [Self; 3] = [Self::Stock, Self::Linear, Self::Nonlinear];

    /// The name as `TestBedConfig::controllers.kind` and the output files spell it.
    pub fn as_str(self) -> &'static str {
        match self {
            Self::Stock => "stock",
            Self::Linear => "linear",
            Self::Nonlinear => "nonlinear",
        }
    }
}

/// A controller a collection can run: only the accommodation controllers settle the force, which
/// the signature needs.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum CollectController {
    /// Linear accommodation, eq. (1).
    Linear,
    /// Nonlinear accommodation, eq. (2).
    Nonlinear,
}

impl CollectController {
    /// The name as configuration files and the collection's files spell it.
    pub fn as_str(self) -> &'static str {
        match self {
            Self::Linear => "linear",
            Self::Nonlinear => "nonlinear",
        }
    }
}

/// Arguments of `pih simulate`.
#[derive(Debug, Args)]
#[command(group(ArgGroup::new("which").required(true).args(["controller", "compare"])))]
pub struct SimulateArgs {
    /// Controller to run.
    #[arg(long, value_enum, value_name = "NAME")]
    pub controller: Option<ControllerName>,

    /// Run stock, linear and nonlinear on the same scenario and seed; write one subfolder each
    /// and force_compare.png/.svg (F_z in N against t in s).
    #[arg(long)]
    pub compare: bool,

    /// Misalignment e = (ex, ey) at the start, mm: the peg axis' position minus the hole axis'
    /// position in the world's x-y plane; two numbers separated by a comma, each within ±50,
    /// e.g. 1.5,-0.5 (the paper samples each in [-3, 3]).
    #[arg(long, value_name = "X,Y", allow_hyphen_values = true)]
    pub misalignment_mm: String,

    /// Test-bed configuration (TOML, SI units; missing fields take their defaults, see
    /// `pih config`).
    #[arg(long, value_name = "FILE")]
    pub config: Option<PathBuf>,

    /// Seed of the random generator (sensor noise).
    #[arg(long, value_name = "N", default_value_t = 1)]
    pub seed: u64,

    /// Output folder, created if missing: trace.csv (t_s, positions in mm, rotations in mrad,
    /// wrench in N and N·m), summary.json, force.png, force.svg.
    #[arg(long, value_name = "DIR")]
    pub out: PathBuf,
}

/// Arguments of `pih bench`.
#[derive(Debug, Args)]
pub struct BenchArgs {
    /// Print the report as one JSON object on one line (contact resolution in m and mm).
    #[arg(long)]
    pub json: bool,

    /// Test-bed configuration (TOML, SI units; missing fields take their defaults).
    #[arg(long, value_name = "FILE")]
    pub config: Option<PathBuf>,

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
    pub controller: CollectController,

    /// Episodes of the whole collection (all shards together), 1 to 1000000.
    #[arg(long, value_name = "N",
          value_parser = clap::value_parser!(u64).range(1..=1_000_000))]
    pub episodes: u64,

    /// Seed of the collection: episode i draws its misalignment and sensor noise from its own
    /// stream of it, so results do not depend on threads or shards.
    #[arg(long, value_name = "S", default_value_t = 1)]
    pub seed: u64,

    /// Test-bed configuration (TOML, SI units; missing fields take their defaults, see
    /// `pih config`).
    #[arg(long, value_name = "FILE")]
    pub config: Option<PathBuf>,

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

/// Which wrench components the models see.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum FeaturesName {
    /// [fx, fy, fz, mx, my, mz].
    Full,
    /// The paper's reduced set [fx, fy, mx, my].
    Reduced,
}

/// How the model inputs are scaled (fitted on the training rows only).
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum ScalingName {
    /// (x - mean) / standard deviation.
    Standard,
    /// (x - median) / inter-quartile range: barely moved by rare contact spikes.
    Robust,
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
    pub features: FeaturesName,

    /// Input scaling.
    #[arg(long, value_enum, value_name = "KIND", default_value = "standard")]
    pub scaling: ScalingName,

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

    /// Random restarts of each hyper-parameter search, after the run from the default start.
    #[arg(long, value_name = "N", default_value_t = 2,
          value_parser = clap::value_parser!(u64).range(0..=50))]
    pub restarts: u64,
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
    pub features: FeaturesName,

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

    /// Test-bed configuration (TOML, SI units; missing fields take their defaults).
    #[arg(long, value_name = "FILE")]
    pub config: Option<PathBuf>,

    /// Worker threads of the parallel stages (default: one per core); results do not depend on it.
    #[arg(long, value_name = "N",
          value_parser = clap::value_parser!(u64).range(1..=1024))]
    pub threads: Option<u64>,
}
