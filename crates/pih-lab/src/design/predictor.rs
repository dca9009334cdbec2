//! What the policy's attempts of a design point act on at each settled signature: models trained
//! for the point, or an oracle.
//!
//! A signature depends on the gains and the approach speed (how hard and where the peg settles
//! against the fixture), so a model trained with one controller setting misleads the policy at
//! another. Training each candidate from scratch would cost a large collection per point; instead
//! each controller gets one **prior**, `pih train`'s default models fitted on a collection at the
//! configuration's own setting of that controller, and each point then collects a few episodes
//! with its own setting and adapts from the prior (`pih train --prior-model`,
//! [`crate::train::Fitter::with_prior`]). The point's attempts act on the adapted models: their
//! times and success rates are what a user who trains this way would get.
//!
//! The collections are `pih collect`'s episodes (a misalignment uniform in the training range,
//! the policy's signature settings, stopping at convergence), kept in memory, each on a cell
//! drawn as the design's attempts draw theirs (robot and contact stiffness, damping, sensor
//! noise, delays: the models learn the spread of cells they will act on) but from streams of
//! its own. Every point collects on the same streams (common random numbers), the prior on
//! others. Everything is a function of the seed and the point, so an evaluation repeats exactly
//! whatever the number of threads.

use std::sync::Arc;

use nalgebra::Vector2;
use pih_control::{ControllerName, SignatureParams, record_signature};
use pih_core::{Valid, Validate};
use pih_learn::MisalignmentModel;
use pih_learn::features::FeatureSet;
use pih_learn::matrix::Matrix;
use pih_sim::{TestBedConfig, controller, plan_episode, start_episode};
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use super::space::DesignPoint;
use crate::error::LabError;
use crate::train::{self, Fitter, KernelChoice};

/// Which predictor the design's attempts act on.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[cfg_attr(feature = "clap", derive(clap::ValueEnum))]
#[serde(rename_all = "kebab-case")]
pub enum PredictorChoice {
    /// Models trained for each point, adapted from a prior of its controller (the default).
    #[default]
    Trained,
    /// An oracle that answers the true side of the hole: the times then measure the controller
    /// and the speed alone, a lower bound on what trained models give.
    Oracle,
}

impl PredictorChoice {
    /// The name on the command line and in the files.
    pub fn as_str(self) -> &'static str {
        match self {
            Self::Trained => "trained",
            Self::Oracle => "oracle",
        }
    }
}

/// Keeps the collections' misalignments and fits apart from each other.
const PRIOR_SALT: u64 = 0x0050_5249_4f52; // "PRIOR"
const POINT_SALT: u64 = 0x0050_4f49_4e54; // "POINT"
/// First random stream of the prior's cells (the attempts use streams from 0, the
/// verification from `super::VERIFY_STREAM` = 2^32).
pub const PRIOR_STREAM: u64 = 1 << 40;
/// First random stream of each point's cells.
pub const POINT_STREAM: u64 = 1 << 41;

/// The cell of episode i of a collection (None: refused, the episode is left out).
pub type CellOf<'a> = &'a (dyn Fn(u64) -> Option<Valid<TestBedConfig>> + Sync);

/// How the models of a design are trained.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Training {
    /// Episodes of each controller's prior collection (at the configuration's own setting).
    pub prior_episodes: u64,
    /// Episodes each point collects with its own setting and adapts with.
    pub episodes: u64,
    /// Half-width of the training misalignments on each axis, m: the estimator's error plus
    /// one policy step, the farthest the policy's first correction can take the peg.
    pub range_m: f64,
    /// Seed of the collections and of the fits.
    pub seed: u64,
}

/// The settled signatures of one in-memory collection: features (the full wrench, sensor frame,
/// N and N·m) and misalignments (m).
#[derive(Debug, Clone)]
pub struct Signatures {
    /// One row per settled episode: [fx, fy, fz, mx, my, mz].
    pub features: Matrix,
    /// ex of each row, m.
    pub ex_m: Vec<f64>,
    /// ey of each row, m.
    pub ey_m: Vec<f64>,
    /// Episodes collected (the rows are those that settled without going in).
    pub episodes: u64,
    /// Of those, episodes whose cell validation refused (not run).
    pub refused: u64,
}

/// The models a point's attempts act on, and how they came about.
#[derive(Debug, Clone)]
pub struct PointModels {
    /// The models (None: the oracle).
    pub model: Option<Arc<MisalignmentModel>>,
    /// What `design.json` records of them.
    pub summary: ModelSummary,
}

/// What `design.json` records of a point's models.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ModelSummary {
    /// `trained` or `oracle`.
    pub predictor: String,
    /// Settled signatures the point's models adapted with (0 for the oracle).
    pub rows: usize,
    /// Why the point's own rows could not be fitted (one sign only, too few), in which case its
    /// attempts act on the prior alone.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub fallback: Option<String>,
}

impl ModelSummary {
    /// The oracle's.
    pub fn oracle() -> Self {
        Self {
            predictor: PredictorChoice::Oracle.as_str().into(),
            rows: 0,
            fallback: None,
        }
    }
}

/// The length of a collection's attempt at `speed` (m/s): the approach from `config`'s start
/// height, then as long in contact as `config`'s own attempt, s (the design's attempts are
/// shorter: the policy, not the trajectory, ends them).
pub fn collection_duration(config: &TestBedConfig, speed: f64) -> f64 {
    let t = &config.trajectory;
    let contact_time = (t.duration - t.start_height / t.speed).max(1.0);
    (t.start_height / speed + contact_time).min(3600.0)
}

/// Runs `episodes` episodes of `name`, episode i on `cell(i)` from a misalignment uniform in
/// ±`range_m` (stream i of `seed`), in parallel on the current rayon pool, and keeps the
/// signatures that settled without the peg going in.
pub fn collect_signatures(
    cell: CellOf<'_>,
    name: ControllerName,
    signature: &SignatureParams,
    episodes: u64,
    seed: u64,
    range_m: f64,
) -> Result<Signatures, LabError> {
    let signature = SignatureParams {
        stop_at_convergence: true,
        ..*signature
    }
    .check()?;
    // Per episode: None when its cell is refused, Some(None) when it did not settle.
    type Row = Option<Option<([f64; 6], [f64; 2])>>;
    let rows: Vec<Row> = (0..episodes)
        .into_par_iter()
        .map(|i| {
            let Some(cfg) = cell(i) else {
                return Ok(None);
            };
            let cfg = &cfg;
            let plan = plan_episode(seed, i, Vector2::new(range_m, range_m));
            let episode_error = |e: pih_control::CellError| LabError::Episode {
                index: i,
                source: e.into(),
            };
            let episode =
                start_episode(cfg, controller(cfg, name), &plan.scenario, plan.sensor_seed)
                    .map_err(episode_error)?;
            let sig =
                record_signature(episode, &signature, |_| {}).map_err(|e| LabError::Episode {
                    index: i,
                    source: e,
                })?;
            let settled = sig.converged_at.is_some() && !sig.outcome.inserted;
            let w = sig.wrench;
            let e = plan.scenario.misalignment;
            Ok(Some(
                (settled && w.iter().all(|v| v.is_finite()))
                    .then(|| (std::array::from_fn(|c| w[c]), [e.x, e.y])),
            ))
        })
        .collect::<Result<_, LabError>>()?;
    let refused = rows.iter().filter(|r| r.is_none()).count() as u64;
    let kept: Vec<&([f64; 6], [f64; 2])> = rows.iter().flatten().flatten().collect();
    let features = Matrix::from_rows(&kept.iter().map(|(w, _)| *w).collect::<Vec<_>>())
        .map_err(|e| LabError::failed("design's training signatures", e))?;
    Ok(Signatures {
        features,
        ex_m: kept.iter().map(|(_, e)| e[0]).collect(),
        ey_m: kept.iter().map(|(_, e)| e[1]).collect(),
        episodes,
        refused,
    })
}

/// Why `rows` cannot train the four models, if they cannot: fewer than 4, or one sign only on
/// an axis (a classifier needs both).
fn unfit(rows: &Signatures) -> Option<String> {
    let both = |v: &[f64]| v.iter().any(|&e| e > 0.0) && v.iter().any(|&e| e <= 0.0);
    if rows.ex_m.len() < 4 {
        let refused = match rows.refused {
            0 => String::new(),
            n => format!(", {n} of them on cells validation refused"),
        };
        return Some(format!(
            "{} settled signatures of {} episodes{refused} (4 needed)",
            rows.ex_m.len(),
            rows.episodes
        ));
    }
    if !both(&rows.ex_m) || !both(&rows.ey_m) {
        return Some(format!(
            "{} settled signatures with one sign only on an axis",
            rows.ex_m.len()
        ));
    }
    None
}

/// `pih train`'s default fitter (automatic kernel and scaling) with `seed`.
fn fitter(seed: u64) -> Fitter {
    Fitter::new(
        FeatureSet::Full,
        KernelChoice::Auto,
        None,
        seed,
        train::AUTO_RESTARTS,
    )
}

/// The prior of controller `name`: `pih train`'s default models on `training.prior_episodes`
/// episodes at the configuration's own setting of it, episode i on `cell(i)`.
pub fn fit_prior(
    cell: CellOf<'_>,
    name: ControllerName,
    signature: &SignatureParams,
    training: &Training,
) -> Result<Arc<MisalignmentModel>, LabError> {
    let seed = training.seed ^ PRIOR_SALT;
    let rows = collect_signatures(
        cell,
        name,
        signature,
        training.prior_episodes,
        seed,
        training.range_m,
    )?;
    if let Some(why) = unfit(&rows) {
        return Err(LabError::failed(
            "the design's prior",
            format!(
                "{why} at the configuration's own {} setting; raise --prior-episodes",
                name.as_str()
            ),
        ));
    }
    let (model, _) = fitter(seed)
        .fit(&rows.features, &rows.ex_m, &rows.ey_m)
        .map_err(|e| LabError::failed("the design's prior", e))?;
    Ok(Arc::new(model))
}

/// The models of `point`: `training.episodes` episodes with its setting, episode i on
/// `cell(i)`, adapted from `prior`; the prior alone when they cannot be fitted (recorded in the
/// summary).
pub fn train_point(
    cell: CellOf<'_>,
    point: &DesignPoint,
    signature: &SignatureParams,
    training: &Training,
    prior: &Arc<MisalignmentModel>,
) -> Result<PointModels, LabError> {
    let seed = training.seed ^ POINT_SALT;
    let rows = collect_signatures(
        cell,
        point.controller,
        signature,
        training.episodes,
        seed,
        training.range_m,
    )?;
    let summary = |fallback| ModelSummary {
        predictor: PredictorChoice::Trained.as_str().into(),
        rows: rows.ex_m.len(),
        fallback,
    };
    if let Some(why) = unfit(&rows) {
        return Ok(PointModels {
            model: Some(prior.clone()),
            summary: summary(Some(why)),
        });
    }
    match fitter(seed)
        .with_prior(Some(prior.clone()))
        .fit(&rows.features, &rows.ex_m, &rows.ey_m)
    {
        Ok((model, _)) => Ok(PointModels {
            model: Some(Arc::new(model)),
            summary: summary(None),
        }),
        Err(e) => Ok(PointModels {
            model: Some(prior.clone()),
            summary: summary(Some(crate::error::one_line(&e.to_string()))),
        }),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use pih_insert::PolicyParams;

    /// The fraction of `rows`' signs (both axes) that `model`'s classifiers get right.
    fn accuracy(model: &MisalignmentModel, rows: &Signatures) -> f64 {
        let predictions = model.predict(&rows.features).unwrap();
        let right: usize = predictions
            .iter()
            .zip(rows.ex_m.iter().zip(&rows.ey_m))
            .map(|(p, (&ex, &ey))| {
                usize::from((p.p_positive[0] > 0.5) == (ex > 0.0))
                    + usize::from((p.p_positive[1] > 0.5) == (ey > 0.0))
            })
            .sum();
        right as f64 / (2 * rows.ex_m.len()) as f64
    }

    /// A point of the design far from the configuration's own linear setting: the fastest
    /// approach and the largest γ, a gain a fifth of the default's.
    fn far_point(config: &TestBedConfig) -> DesignPoint {
        let mut p = DesignPoint::of_config(config, ControllerName::Linear);
        p.speed_m_s = 4e-3;
        p.gamma = Some(0.9);
        p.gain /= 5.0;
        p
    }

    #[test]
    fn a_point_adapts_from_its_prior_and_reads_its_own_signatures_better() {
        let config = TestBedConfig::default();
        let signature = PolicyParams::default().signature;
        let training = Training {
            prior_episodes: 150,
            episodes: 30,
            range_m: 1.5e-3,
            seed: 3,
        };
        // The nominal cell throughout, each collection as long as the configuration's.
        let nominal = |point: &DesignPoint| {
            let mut c = config;
            point.apply(&mut c);
            c.trajectory.duration = collection_duration(&config, point.speed_m_s);
            c.check().unwrap()
        };
        let defaults = nominal(&DesignPoint::of_config(&config, ControllerName::Linear));
        let prior_cell = move |_: u64| Some(defaults);
        let prior = fit_prior(&prior_cell, ControllerName::Linear, &signature, &training).unwrap();
        let point = far_point(&config);
        let cfg = nominal(&point);
        let cell = move |_: u64| Some(cfg);
        let models = train_point(&cell, &point, &signature, &training, &prior).unwrap();
        assert_eq!(models.summary.fallback, None);
        assert!(models.summary.rows >= 10, "{:?}", models.summary);
        let adapted = models.model.unwrap();
        assert!(adapted.prior().is_some());

        // Fresh signatures of the point (another seed): the adapted models read them at least
        // as well as the prior, which never saw this setting.
        let heldout =
            collect_signatures(&cell, ControllerName::Linear, &signature, 120, 99, 1.5e-3).unwrap();
        let (a, p) = (accuracy(&adapted, &heldout), accuracy(&prior, &heldout));
        assert!(a >= p && a >= 0.9, "adapted {a}, prior {p}");

        // The same seed and point give the same models.
        let again = train_point(&cell, &point, &signature, &training, &prior).unwrap();
        assert_eq!(
            serde_json::to_string(&*again.model.unwrap()).unwrap(),
            serde_json::to_string(&*adapted).unwrap()
        );
    }

    #[test]
    fn a_point_without_both_signs_falls_back_to_the_prior() {
        let rows = Signatures {
            features: Matrix::zeros(5, 6),
            ex_m: vec![1e-3; 5],
            ey_m: vec![-1e-3, 1e-3, -1e-3, 1e-3, 1e-3],
            episodes: 8,
            refused: 0,
        };
        assert!(unfit(&rows).unwrap().contains("one sign only"));
        let few = Signatures {
            features: Matrix::zeros(2, 6),
            ex_m: vec![1e-3, -1e-3],
            ey_m: vec![1e-3, -1e-3],
            episodes: 8,
            refused: 3,
        };
        let why = unfit(&few).unwrap();
        assert!(
            why.contains(
                "2 settled signatures of 8 episodes, 3 of them on cells validation refused"
            ),
            "{why}"
        );
    }
}
