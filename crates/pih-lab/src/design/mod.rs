//! Designing the controller (issue 16, the paper's future work): the operating conditions — the
//! approach speed, and γ and K_a of the linear controller or K_a and f_sat of the nonlinear
//! ones — of the fastest insertion whose peak force stays below a limit, over randomized
//! attempts on the simulated test bed.
//!
//! - [`space`]: the search box of each controller and its unit cube;
//! - [`evaluate`]: one point's randomized attempts of the insertion policy and its figures of
//!   merit (times to contact, to convergence and to insertion, success rate, peak force, the
//!   theory's bound);
//! - [`predictor`]: the models those attempts act on, trained for each point from a prior of
//!   its controller (or an oracle);
//! - [`journal`]: the finished evaluations on disk, from which an interrupted design resumes;
//! - [`success`]: whether a design inserts as reliably as the defaults (Fisher's exact test);
//! - [`acquisition`]: expected improvement times probability of feasibility;
//! - [`search`]: the grid (baseline) and the constrained Bayesian optimisation;
//! - [`report`]: `design.json`, `design.toml` and the figures.
//!
//! [`design`] runs both searches for each controller asked for, verifies the configuration's own
//! points on fresh attempts, picks the feasible point with the smallest time per insertion that
//! succeeded at least as often as its controller's own point on the searches' attempts, and
//! verifies it on the same fresh attempts: it is chosen if its peak stays below the limit and its
//! success rate there is not significantly below the configuration's own point's
//! ([`success::not_worse`]). Otherwise the next best is verified, up to [`MAX_VERIFICATIONS`], skipping those
//! whose search peak the verifications' tails would take past the limit. Then it writes the files. Results do not
//! depend on the number of threads. SI units inside; the command line speaks mm/s and N.

pub mod acquisition;
pub mod evaluate;
pub mod journal;
pub mod predictor;
pub mod report;
pub mod search;
pub mod space;
pub mod speeds;
pub mod success;

use std::path::{Path, PathBuf};

use pih_control::ControllerName;
use pih_core::params::ensure;
use pih_core::{InvalidParameter, Valid, Validate, files};
use pih_insert::PolicyParams;
use pih_sim::TestBedConfig;
use serde::{Deserialize, Serialize};

use crate::error::LabError;
use crate::progress::{Progress, Task, TaskKind};
use crate::sweep::SweepRanges;
use crate::threads::thread_pool;
pub use evaluate::{AttemptRecord, Bench, Evaluation, Predictor};
pub use predictor::{PredictorChoice, Training};
pub use report::{ControllerSearch, DesignReport};
pub use space::{DesignPoint, SearchSpace};

/// Which controllers a design searches.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[cfg_attr(feature = "clap", derive(clap::ValueEnum))]
#[serde(rename_all = "kebab-case")]
pub enum DesignChoice {
    /// Linear accommodation, eq. (1): speed, γ, K_a.
    Linear,
    /// Nonlinear accommodation, eq. (2): speed, K_a, f_sat.
    Nonlinear,
    /// The bounded variant of eq. (2): speed, K_a, f_sat (f_stop = f_sat + 2.5/K_a).
    BoundedNonlinear,
    /// Linear and nonlinear, each searched; the faster feasible design wins.
    Both,
}

impl DesignChoice {
    /// The controllers searched.
    pub fn controllers(self) -> Vec<ControllerName> {
        match self {
            Self::Linear => vec![ControllerName::Linear],
            Self::Nonlinear => vec![ControllerName::Nonlinear],
            Self::BoundedNonlinear => vec![ControllerName::BoundedNonlinear],
            Self::Both => vec![ControllerName::Linear, ControllerName::Nonlinear],
        }
    }
}

/// Most points verified before a design gives up on finding one whose verification is feasible.
pub const MAX_VERIFICATIONS: usize = 5;
/// First random stream of the verification attempts (the searches use streams from 0).
pub const VERIFY_STREAM: u64 = 1 << 32;
/// A search reaches the grid's best when its objective is within this fraction above it.
pub const TARGET_FRACTION: f64 = 0.02;
/// Verification attempts whose force traces the figure shows.
pub const TRACES: u64 = 5;

/// What a design searches and how.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct DesignParams {
    /// The test bed (its speed and gains are the defaults the design is compared with).
    pub config: TestBedConfig,
    /// The controllers searched.
    pub choice: DesignChoice,
    /// The limit the peak sensed force must stay below, N, in (0, 1000].
    pub max_force_n: f64,
    /// The searches keep the peak force of their few attempts below (1 − margin)·max_force,
    /// so that the chosen point's peak over the many more attempts of the verification, whose
    /// tail reaches further, stays below max_force; in [0, 0.9].
    pub margin: f64,
    /// Evaluations of the Bayesian optimisation per controller, 2 to 1000.
    pub budget: usize,
    /// Grid points per axis of the baseline, 1 to 20 (its evaluations: the cube of it).
    pub grid: usize,
    /// Randomized attempts per evaluated point, 1 to 100000.
    pub attempts: u64,
    /// Fresh attempts of the final verification, 1 to 1000000.
    pub verify_attempts: u64,
    /// Seed of every draw.
    pub seed: u64,
    /// The hole estimator's error: each axis of the initial misalignment uniform in ±this, mm,
    /// in [0, 5].
    pub estimator_error_mm: f64,
    /// Approach speeds searched, m/s, 0 < low < high ≤ 0.035.
    pub speed_m_s: [f64; 2],
    /// The insertion policy.
    pub policy: PolicyParams,
    /// What the policy's attempts act on: models trained for each point, or the oracle.
    pub predictor: PredictorChoice,
    /// Episodes each point collects with its own setting and adapts its models with, 4 to
    /// 10000.
    pub model_episodes: u64,
    /// Episodes of each controller's prior collection, at the configuration's own setting, 20
    /// to 100000.
    pub prior_episodes: u64,
}

impl DesignParams {
    /// The defaults for `config`: `margin` 0.1, `budget` 30, `grid` 5, 24 attempts, 1000 verification
    /// attempts, seed 1, 1 mm estimator error, 1 to 20 mm/s, the default policy acting on
    /// trained models (100 episodes per point, a prior of 400).
    pub fn new(config: TestBedConfig, choice: DesignChoice, max_force_n: f64) -> Self {
        Self {
            config,
            choice,
            max_force_n,
            margin: 0.1,
            budget: 30,
            grid: 5,
            attempts: 24,
            verify_attempts: 1000,
            seed: 1,
            estimator_error_mm: 1.0,
            speed_m_s: space::SPEED,
            policy: PolicyParams::default(),
            predictor: PredictorChoice::Trained,
            model_episodes: 100,
            prior_episodes: 400,
        }
    }

    /// How the models are trained: the training misalignments reach one policy step beyond the
    /// estimator's error, where the first correction can take the peg.
    pub fn training(&self) -> Training {
        Training {
            prior_episodes: self.prior_episodes,
            episodes: self.model_episodes,
            range_m: self.estimator_error_mm * 1e-3 + self.policy.unit_step,
            seed: self.seed,
        }
    }

    /// The bench every point of the controllers `names` is evaluated on, its peak force kept
    /// below `max_force_n`, its evaluations kept in `journal`: fits each controller's prior
    /// first when the predictor is trained (on the current rayon pool).
    pub fn bench(
        &self,
        names: &[ControllerName],
        max_force_n: f64,
        journal: Option<journal::Journal>,
        progress: &dyn Task,
    ) -> Result<Bench, LabError> {
        let mut bench = Bench {
            config: self.config,
            ranges: self.ranges(),
            policy: self.policy.check()?,
            seed: self.seed,
            max_force_n,
            predictor: Predictor::Oracle,
            journal,
        };
        if self.predictor == PredictorChoice::Trained {
            let training = self.training();
            let priors = names
                .iter()
                .map(|&name| {
                    progress.message(&format!(
                        "{}: the prior ({} episodes)",
                        name.as_str(),
                        training.prior_episodes
                    ));
                    let defaults = DesignPoint::of_config(&self.config, name);
                    let cell = |i| bench.training_cell(&defaults, predictor::PRIOR_STREAM + i);
                    let prior =
                        predictor::fit_prior(&cell, name, &bench.policy.signature, &training)?;
                    Ok((name, prior))
                })
                .collect::<Result<_, LabError>>()?;
            bench.predictor = Predictor::Trained { training, priors };
        }
        Ok(bench)
    }

    /// The speeds searched, m/s: `speed_m_s` with its upper end cut to [`fastest_speed`].
    pub fn speeds(&self) -> [f64; 2] {
        let [lo, hi] = self.speed_m_s;
        [
            lo,
            fastest_speed(&self.config, &self.ranges(), lo, hi).unwrap_or(lo),
        ]
    }

    /// The ranges of the draws around the configuration: robot stiffness on z × [0.8, 1.25],
    /// its damping ratio × [0.8, 1.25], the contact's foundation modulus × [0.5, 2], the
    /// sensor's f_z noise in [0, 2×] the configured one, link delays up to one cycle more than
    /// the configured ones, the misalignment within ±`estimator_error_mm`.
    pub fn ranges(&self) -> SweepRanges {
        let c = &self.config;
        let k = c.stiffness.translational[2];
        let zeta = c.stiffness.translational_damping[2] / (2.0 * (k * c.body.mass).sqrt());
        let kf = c.contact.foundation_modulus;
        SweepRanges {
            stiffness: [0.8 * k, 1.25 * k],
            damping_ratio: [0.8 * zeta, 1.25 * zeta],
            foundation_modulus: [0.5 * kf, 2.0 * kf],
            speed: self.speed_m_s,
            misalignment: self.estimator_error_mm * 1e-3,
            noise_fz: [0.0, 2.0 * c.sensor.noise_std[2]],
            max_delay: c.timing.sensor_delay.max(c.timing.command_delay) + 1,
            contact_time: [5.0, 5.0],
        }
    }
}

impl Validate for DesignParams {
    fn validate(&self) -> Result<(), InvalidParameter> {
        self.config.validate()?;
        let f = self.max_force_n;
        ensure(
            f.is_finite() && f > 0.0 && f <= 1000.0,
            "max_force",
            f,
            "a force in (0, 1000] N",
        )?;
        let m = self.margin;
        ensure(
            m.is_finite() && (0.0..=0.9).contains(&m),
            "margin",
            m,
            "a fraction in [0, 0.9]",
        )?;
        let b = self.budget;
        ensure(
            (2..=1000).contains(&b),
            "budget",
            b,
            "2 to 1000 evaluations",
        )?;
        let g = self.grid;
        ensure((1..=20).contains(&g), "grid", g, "1 to 20 points per axis")?;
        let a = self.attempts;
        ensure((1..=100_000).contains(&a), "attempts", a, "1 to 100000")?;
        let v = self.verify_attempts;
        ensure(
            (1..=1_000_000).contains(&v),
            "verify_attempts",
            v,
            "1 to 1000000",
        )?;
        let e = self.estimator_error_mm;
        ensure(
            e.is_finite() && (0.0..=5.0).contains(&e),
            "estimator_error",
            e,
            "an error in [0, 5] mm",
        )?;
        let [lo, hi] = self.speed_m_s;
        ensure(
            lo.is_finite() && hi.is_finite() && 0.0 < lo && lo < hi && hi <= 0.035,
            "speed",
            format!("[{}, {}] mm/s", lo * 1e3, hi * 1e3),
            "0 < low < high ≤ 35 mm/s",
        )?;
        ensure(
            (4..=10_000).contains(&self.model_episodes),
            "model_episodes",
            self.model_episodes,
            "4 to 10000 episodes per point",
        )?;
        ensure(
            (20..=100_000).contains(&self.prior_episodes),
            "prior_episodes",
            self.prior_episodes,
            "20 to 100000 episodes",
        )?;
        self.policy.validate()?;
        self.policy.signature.check_period(self.config.timing.dt)?;
        let ranges = self.ranges();
        check_ranges(&ranges)?;
        ensure(
            fastest_speed(&self.config, &ranges, lo, hi).is_some(),
            "speed",
            format!("[{}, {}] mm/s", lo * 1e3, hi * 1e3),
            "a slowest speed the test bed accepts on its stiffest contact and robot (lower \
             --min-speed-mm-s, or soften the contact)",
        )
    }
}

/// The fastest approach speed, m/s, at most `high`, that validation accepts on the hardest cell of
/// `ranges` around `config` (its stiffest robot and contact, its longest delays): the impact of
/// the body on the contact and the rise the safety monitor cannot see must stay under its force
/// limit. None when even `low` is refused.
pub fn fastest_speed(
    config: &TestBedConfig,
    ranges: &SweepRanges,
    low: f64,
    high: f64,
) -> Option<f64> {
    let mut cfg = *config;
    let k = ranges.stiffness[1];
    cfg.stiffness.translational = [k; 3];
    let zeta = ranges.damping_ratio[1];
    cfg.stiffness.translational_damping = [2.0 * zeta * (k * cfg.body.mass).sqrt(); 3];
    cfg.contact.foundation_modulus = ranges.foundation_modulus[1];
    cfg.timing.sensor_delay = ranges.max_delay;
    cfg.timing.command_delay = ranges.max_delay;
    // Only the speed's own refusals count: another field's is not the speed's to fix.
    let accepts = |v: f64| {
        let mut c = cfg;
        c.trajectory.speed = v;
        c.trajectory.duration = (c.trajectory.start_height / v + 5.0).min(3600.0);
        c.check()
            .map_or_else(|e| e.field != "trajectory.speed", |_| true)
    };
    if accepts(high) {
        return Some(high);
    }
    if !accepts(low) {
        return None;
    }
    let (mut lo, mut hi) = (low, high);
    for _ in 0..60 {
        let mid = 0.5 * (lo + hi);
        if accepts(mid) { lo = mid } else { hi = mid }
    }
    Some(lo)
}

/// The ranges as the sweep checks them.
fn check_ranges(ranges: &SweepRanges) -> Result<(), InvalidParameter> {
    crate::sweep::SweepParams {
        config: TestBedConfig::default(),
        attempts: 1,
        seed: 0,
        ranges: *ranges,
    }
    .validate()
}

/// Runs the design `params` and writes its files into `out`. `base` is the configuration file
/// the test bed came from (None: the preset alone), whose table `design.toml` extends.
pub fn design(
    params: &Valid<DesignParams>,
    base: Option<&Path>,
    out: &Path,
    threads: Option<usize>,
    progress: &dyn Progress,
) -> Result<DesignReport, LabError> {
    let base_table = report::read_table(base)?;
    let pool = thread_pool(threads)?;
    files::create_dir(out)?;
    let controllers = params.choice.controllers();
    let per_controller = params.grid.pow(space::DIM as u32) as u64 + params.budget as u64 + 1;
    let total = controllers.len() as u64 * per_controller * params.attempts
        + (1 + controllers.len() as u64) * params.verify_attempts;
    let bar = progress.task(TaskKind::Items("attempts"), Some(total), 0);
    let task = bar.as_ref();
    let journal = journal::Journal::open(out)?;
    let bench = pool.install(|| {
        params.bench(
            &controllers,
            params.max_force_n * (1.0 - params.margin),
            Some(journal),
            task,
        )
    })?;
    let verifier = Bench {
        max_force_n: params.max_force_n,
        ..bench.clone()
    };

    let mut searches = Vec::new();
    for (c, &name) in controllers.iter().enumerate() {
        task.message(&format!(
            "{}: grid and Bayesian optimisation",
            name.as_str()
        ));
        let space = SearchSpace::new(name, params.speeds());
        let defaults_point = DesignPoint::of_config(&params.config, name);
        let (defaults, grid, bayes) = pool.install(|| {
            let d = evaluate::evaluate(&bench, &defaults_point, 0..params.attempts, task)?;
            let g = search::grid(&bench, &space, params.grid, params.attempts, task)?;
            let seed = params.seed ^ (0xB0 + c as u64).wrapping_mul(0x9E37_79B9_7F4A_7C15);
            let b = search::bayes(&bench, &space, params.budget, params.attempts, seed, task)?;
            Ok::<_, LabError>((d, g, b))
        })?;
        searches.push(ControllerSearch::new(space, defaults, grid, bayes));
    }

    let verify = VERIFY_STREAM..VERIFY_STREAM + params.verify_attempts;
    task.message("verifying the defaults");
    let defaults_verified: Vec<Evaluation> = controllers
        .iter()
        .map(|&name| {
            let p = DesignPoint::of_config(&params.config, name);
            pool.install(|| evaluate::evaluate(&verifier, &p, verify.clone(), task))
        })
        .collect::<Result<_, _>>()?;
    // A design must insert as reliably as the configuration's own point of its controller: on
    // the searches' few attempts at least as often (a cheap screen that spares verifications),
    // on the verification's many not significantly less often.
    let success_of = |evals: &[&Evaluation], name: ControllerName| {
        evals
            .iter()
            .find(|d| d.point.controller == name)
            .map_or(0.0, |d| d.success_rate)
    };
    let defaults_searched: Vec<&Evaluation> = searches.iter().map(|s| &s.defaults).collect();
    let defaults_checked = &defaults_verified;

    // The candidates, fastest feasible first; ties keep the search order.
    let mut candidates: Vec<&Evaluation> = searches
        .iter()
        .flat_map(|s| s.grid.iter().chain(&s.bayes))
        .filter(|e| {
            e.feasible && e.success_rate >= success_of(&defaults_searched, e.point.controller)
        })
        .collect();
    candidates.sort_by(|a, b| a.objective().total_cmp(&b.objective()));
    let mut verifications = Vec::new();
    let mut chosen = None;
    // How far a verification's peak went past its search's: candidates whose search peak times
    // this reaches the limit are skipped.
    let mut tail = 1.0f64;
    for e in candidates {
        if verifications.len() >= MAX_VERIFICATIONS {
            break;
        }
        if e.peak_force_n * tail >= params.max_force_n {
            continue;
        }
        task.message(&format!("verifying {}", e.point.describe()));
        // The total counted one verification; each further one adds its attempts.
        task.set_total(total + verifications.len() as u64 * params.verify_attempts);
        let v = pool.install(|| evaluate::evaluate(&verifier, &e.point, verify.clone(), task))?;
        let ok = v.feasible
            && defaults_checked
                .iter()
                .find(|d| d.point.controller == v.point.controller)
                .is_none_or(|d| {
                    success::not_worse(v.successes, v.attempts, d.successes, d.attempts)
                });
        if e.peak_force_n > 0.0 {
            tail = tail.max(v.peak_force_n / e.peak_force_n);
        }
        verifications.push(v);
        if ok {
            chosen = Some(verifications.len() - 1);
            break;
        }
    }
    let traces = match chosen {
        Some(i) => {
            task.message("the chosen point's traces");
            let point = verifications[i].point;
            pool.install(|| {
                use rayon::prelude::*;
                let models = bench.models(&point)?;
                Ok::<_, LabError>(
                    (VERIFY_STREAM..VERIFY_STREAM + TRACES.min(params.verify_attempts))
                        .into_par_iter()
                        .map(|j| evaluate::run_attempt(&bench, &point, &models, j, true).1)
                        .collect(),
                )
            })?
        }
        None => Vec::new(),
    };
    drop(bar);
    let report = DesignReport::new(params, searches, verifications, chosen, defaults_verified);
    let written = report::write(&report, &traces, base_table, base, out)?;
    Ok(DesignReport { written, ..report })
}

/// The files a design writes into its folder.
pub fn files_of(out: &Path) -> Vec<PathBuf> {
    [
        "design.json",
        "design.toml",
        "design_pareto.png",
        "design_pareto.svg",
        "design_traces.png",
        "design_traces.svg",
    ]
    .iter()
    .map(|f| out.join(f))
    .collect()
}
