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
