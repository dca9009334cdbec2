//! The misalignment model of the insertion policy: the four models of paper V-C/V-D fitted to
//! one table of force signatures and kept together, because they are only meaningful together
//! (same features, same units, same training data).
//!
//! - two classifiers ([`GpcModel`]), one per axis: P(ex > 0 | signature), P(ey > 0 | signature);
//! - two regressors ([`GprModel`]), one per axis: ex and ey in metres, with predictive std.
//!
//! The misalignment is the peg axis' position minus the hole axis' position in the world's x-y
//! plane (docs/CONVENTIONS.md); a positive prediction on x means the peg sits on the +x side of the
//! hole and the correction moves it towards -x. Inputs are sensor wrenches in the sensor frame,
//! N and N·m, in the column order of the model's [`FeatureSet`]. Each model carries its own input
//! scaler, fitted on the training rows only.
//!
//! A model may be adapted from a prior one (`crate::prior`): its four models then see the
//! prior's predictions beside the wrench, and it carries the prior with it.
//!
//! The serialised form carries [`SCHEMA_VERSION`] and the feature names; loading a file of
//! another version, or one whose feature names or counts disagree with its models, is an error.

use std::borrow::Cow;
use std::sync::Arc;

use serde::{Deserialize, Serialize};

use crate::error::LearnError;
use crate::features::FeatureSet;
use crate::gpc::{GpcModel, GpcParams, ValidGpcParams};
use crate::gpr::{GprModel, GprParams, ValidGprParams};
use crate::matrix::Matrix;
use crate::prior::{MAX_PRIOR_DEPTH, PRIOR_COLUMNS, stacked_inputs};

/// Version of the serialised [`MisalignmentModel`]; bumped whenever a field changes meaning
/// (2: an optional `prior`). A model without a prior is written as version 1, the same file as
/// before priors existed, so that older programs still read it.
pub const SCHEMA_VERSION: u32 = 2;

// The error message of a version outside this range names it.
const _: () = assert!(OLDEST_SCHEMA_VERSION == 1 && SCHEMA_VERSION == 2);
const _: () = assert!(MAX_PRIOR_DEPTH == 4);

/// The oldest model-file version this program reads.
pub const OLDEST_SCHEMA_VERSION: u32 = 1;

/// Parameters of a [`MisalignmentModel`] fit.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
#[serde(default)]
pub struct MisalignmentParams {
    /// Which wrench components the models see.
    pub features: FeatureSet,
    /// Parameters of both classifiers (one per axis).
    pub classifier: GpcParams,
    /// Parameters of both regressors (one per axis); targets in metres.
    pub regressor: GprParams,
    /// A model of another cell to adapt from (`crate::prior`): the four models see its
    /// predictions beside the wrench, and their kernels need [`Self::input_width`] dimensions.
    /// It must take the same feature set.
    #[serde(skip)]
    pub prior: Option<Arc<MisalignmentModel>>,
}

/// Checked [`MisalignmentParams`], ready to fit.
#[derive(Debug, Clone, PartialEq)]
pub struct ValidMisalignmentParams {
    features: FeatureSet,
    classifier: ValidGpcParams,
    regressor: ValidGprParams,
    prior: Option<Arc<MisalignmentModel>>,
}

impl MisalignmentParams {
    /// Validates both models' parameters, and that the prior (if any) takes the same features.
    pub fn check(&self) -> Result<ValidMisalignmentParams, LearnError> {
        check_prior(self.features, self.prior.as_deref())?;
        Ok(ValidMisalignmentParams {
            features: self.features,
            classifier: self.classifier.check()?,
            regressor: self.regressor.check()?,
            prior: self.prior.clone(),
        })
    }

    /// Columns of the four models' inputs: the feature set's, and the prior's two predictions
    /// when there is a prior.
    pub fn input_width(&self) -> usize {
        input_width(self.features, self.prior.is_some())
    }

    /// The four models' inputs for signatures `x` (the feature set's columns in order, N and
    /// N·m): `x`, with the prior's predictions appended when there is a prior.
    pub fn inputs<'a>(&self, x: &'a Matrix) -> Result<Cow<'a, Matrix>, LearnError> {
        check_width("misalignment training inputs", self.features, x)?;
        stacked_inputs(self.prior.as_deref(), x)
    }
}

fn input_width(features: FeatureSet, prior: bool) -> usize {
    features.len() + if prior { PRIOR_COLUMNS.len() } else { 0 }
}

fn check_width(what: &'static str, features: FeatureSet, x: &Matrix) -> Result<(), LearnError> {
    if x.n_cols() != features.len() {
        return Err(LearnError::FeatureCount {
            what,
            expected: features.len(),
            got: x.n_cols(),
        });
    }
    Ok(())
}

/// A prior must take the model's features and be no deeper than [`MAX_PRIOR_DEPTH`].
fn check_prior(features: FeatureSet, prior: Option<&MisalignmentModel>) -> Result<(), LearnError> {
    let Some(prior) = prior else {
        return Ok(());
    };
    if prior.features != features {
        return Err(LearnError::param(
            "prior.features",
            format!("{:?}", prior.features),
            "the feature set of the model adapted from it",
        ));
    }
    let depth = prior.prior_depth() + 1;
    if depth > MAX_PRIOR_DEPTH {
        return Err(LearnError::param(
            "prior",
            format!("a chain of {depth} priors"),
            "at most 4 priors in a chain (pih_learn::prior::MAX_PRIOR_DEPTH)",
        ));
    }
    Ok(())
}

impl ValidMisalignmentParams {
    /// The feature set the models will see.
    pub fn features(&self) -> FeatureSet {
        self.features
    }

    /// Fits the four models to signatures `x` (one row per episode, the feature set's columns in
    /// order, N and N·m) and the misalignments `ex_m`, `ey_m` (metres); with a prior, to `x`
    /// stacked with the prior's predictions. The four fits are independent and run in
    /// parallel; each is deterministic, so the result is too.
    pub fn fit(
        &self,
        x: &Matrix,
        ex_m: &[f64],
        ey_m: &[f64],
    ) -> Result<MisalignmentModel, LearnError> {
        check_width("misalignment training inputs", self.features, x)?;
        let x = &*stacked_inputs(self.prior.as_deref(), x)?;
        crate::error::check_len("ex training targets", x.n_rows(), ex_m.len())?;
        crate::error::check_len("ey training targets", x.n_rows(), ey_m.len())?;
        let sign = |e: &[f64]| e.iter().map(|&v| v > 0.0).collect::<Vec<_>>();
        let (sx, sy) = (sign(ex_m), sign(ey_m));
        let ((cx, cy), (rx, ry)) = rayon::join(
            || {
                rayon::join(
                    || self.classifier.fit(x, &sx),
                    || self.classifier.fit(x, &sy),
                )
            },
            || {
                rayon::join(
                    || self.regressor.fit(x, ex_m),
                    || self.regressor.fit(x, ey_m),
                )
            },
        );
        MisalignmentModel::with_prior(self.features, self.prior.clone(), [cx?, cy?], [rx?, ry?])
    }
}

/// What the models say about one signature.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct MisalignmentPrediction {
    /// P(ex > 0), P(ey > 0) from the classifiers, in [0, 1].
    pub p_positive: [f64; 2],
    /// Predictive mean of (ex, ey) from the regressors, m.
    pub mean_m: [f64; 2],
    /// Predictive standard deviation of (ex, ey), m: of the misalignment itself, the latent
    /// function's variance plus the fitted noise variance (the part of the misalignment the
    /// signature does not determine). The latent part alone is far too narrow: on held-out rows
    /// its 95 % interval holds the true misalignment about 40 % of the time, this one about 95 %
    /// (`metrics.json`'s `calibration`).
    pub std_m: [f64; 2],
}

/// The fitted classifiers and regressors of both axes, with their feature set.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(try_from = "ModelFile", into = "ModelFile")]
pub struct MisalignmentModel {
    features: FeatureSet,
    classifiers: [GpcModel; 2],
    regressors: [GprModel; 2],
    prior: Option<Arc<MisalignmentModel>>,
}

/// The serialised form: what a model file holds.
#[derive(Serialize, Deserialize)]
struct ModelFile {
    schema_version: u32,
    features: FeatureSet,
    feature_names: Vec<String>,
    classifier_x: GpcModel,
    classifier_y: GpcModel,
    regressor_x: GprModel,
    regressor_y: GprModel,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    prior: Option<Box<MisalignmentModel>>,
}

impl From<MisalignmentModel> for ModelFile {
    fn from(m: MisalignmentModel) -> Self {
        let [classifier_x, classifier_y] = m.classifiers;
        let [regressor_x, regressor_y] = m.regressors;
        ModelFile {
            schema_version: if m.prior.is_some() {
                SCHEMA_VERSION
            } else {
                OLDEST_SCHEMA_VERSION
            },
            features: m.features,
            feature_names: m.features.columns().iter().map(|s| s.to_string()).collect(),
            classifier_x,
            classifier_y,
            regressor_x,
            regressor_y,
            prior: m.prior.map(|p| Box::new(Arc::unwrap_or_clone(p))),
        }
    }
}

impl TryFrom<ModelFile> for MisalignmentModel {
    type Error = LearnError;
    fn try_from(f: ModelFile) -> Result<Self, LearnError> {
        if !(OLDEST_SCHEMA_VERSION..=SCHEMA_VERSION).contains(&f.schema_version) {
            return Err(LearnError::param(
                "schema_version",
                f.schema_version.to_string(),
                "1 or 2, the versions this program reads",
            ));
        }
        if f.schema_version < 2 && f.prior.is_some() {
            return Err(LearnError::param(
                "prior",
                "a prior model",
                "none in a version-1 file (priors came with version 2)",
            ));
        }
        let names = f.features.columns();
        if f.feature_names.len() != names.len()
            || f.feature_names.iter().zip(names).any(|(a, b)| a != b)
        {
            return Err(LearnError::param(
                "feature_names",
                f.feature_names.join(","),
                "the columns of the file's feature set: fx_n,fy_n,fz_n,mx_nm,my_nm,mz_nm (full) or fx_n,fy_n,mx_nm,my_nm (reduced)",
            ));
        }
        let model = MisalignmentModel::with_prior(
            f.features,
            f.prior.map(|p| Arc::new(*p)),
            [f.classifier_x, f.classifier_y],
            [f.regressor_x, f.regressor_y],
        )?;
        model.check_plausible()?;
        Ok(model)
    }
}

/// Largest misalignment a model may predict at its own training signatures, m: a collection
/// samples a few millimetres (at most ±20 mm), so a model that answers more there is not a model
/// of misalignments.
pub const MAX_PREDICTION_M: f64 = 0.1;

impl MisalignmentModel {
    /// Assembles fitted models, checking that each takes the feature set's inputs.
    pub fn new(
        features: FeatureSet,
        classifiers: [GpcModel; 2],
        regressors: [GprModel; 2],
    ) -> Result<Self, LearnError> {
        Self::with_prior(features, None, classifiers, regressors)
    }

    /// Assembles fitted models adapted from `prior` (none: as [`Self::new`]), checking that each
    /// takes the feature set's inputs stacked with the prior's predictions.
    pub fn with_prior(
        features: FeatureSet,
        prior: Option<Arc<MisalignmentModel>>,
        classifiers: [GpcModel; 2],
        regressors: [GprModel; 2],
    ) -> Result<Self, LearnError> {
        check_prior(features, prior.as_deref())?;
        let d = input_width(features, prior.is_some());
        let counts = [
            ("classifier_x", classifiers[0].n_features()),
            ("classifier_y", classifiers[1].n_features()),
            ("regressor_x", regressors[0].n_features()),
            ("regressor_y", regressors[1].n_features()),
        ];
        for (what, got) in counts {
            if got != d {
                return Err(LearnError::FeatureCount {
                    what,
                    expected: d,
                    got,
                });
            }
        }
        Ok(MisalignmentModel {
            features,
            classifiers,
            regressors,
            prior,
        })
    }

    /// The model this one was adapted from, if any.
    pub fn prior(&self) -> Option<&MisalignmentModel> {
        self.prior.as_deref()
    }

    /// How many priors stand behind this model (0: none).
    pub fn prior_depth(&self) -> usize {
        self.prior.as_ref().map_or(0, |p| 1 + p.prior_depth())
    }

    /// The inputs of the four models for signatures `x` (the feature set's columns in order,
    /// N and N·m): `x`, with the prior's predictions appended when there is a prior. What
    /// [`Self::classifier`] and [`Self::regressor`] take.
    pub fn inputs<'a>(&self, x: &'a Matrix) -> Result<Cow<'a, Matrix>, LearnError> {
        check_width("misalignment model inputs", self.features, x)?;
        stacked_inputs(self.prior(), x)
    }

    /// The feature set the models take.
    pub fn features(&self) -> FeatureSet {
        self.features
    }

    /// The classifier of the sign of ex (axis 0) or ey (axis 1); it takes [`Self::inputs`].
    pub fn classifier(&self, axis: usize) -> &GpcModel {
        &self.classifiers[axis.min(1)]
    }

    /// The regressor of ex (axis 0) or ey (axis 1), metres; it takes [`Self::inputs`].
    pub fn regressor(&self, axis: usize) -> &GprModel {
        &self.regressors[axis.min(1)]
    }

    /// Predictions for signatures `x` (one row each, the feature set's columns in order).
    pub fn predict(&self, x: &Matrix) -> Result<Vec<MisalignmentPrediction>, LearnError> {
        let x = &*self.inputs(x)?;
        let px = self.classifiers[0].predict_proba(x)?;
        let py = self.classifiers[1].predict_proba(x)?;
        let rx = self.regressors[0].predict(x)?;
        let ry = self.regressors[1].predict(x)?;
        Ok((0..x.n_rows())
            .map(|i| MisalignmentPrediction {
                p_positive: [px[i], py[i]],
                mean_m: [rx.mean[i], ry.mean[i]],
                std_m: [
                    rx.variance[i].max(0.0).sqrt(),
                    ry.variance[i].max(0.0).sqrt(),
                ],
            })
            .collect())
    }

    /// Checks that the models answer sensibly at their own training signatures: probabilities in
    /// [0, 1], misalignments within ±[`MAX_PREDICTION_M`], standard deviations finite. A model
    /// file whose numbers were damaged or edited fails here rather than steering a robot.
    pub fn check_plausible(&self) -> Result<(), LearnError> {
        let d: Vec<usize> = (0..self.features.len()).collect();
        for r in &self.regressors {
            // The probe rows are the regressor's inputs: the signatures are their first columns.
            let x = r.probe_inputs()?.select_columns(&d);
            for p in self.predict(&x)? {
                let ok = p.p_positive.iter().all(|q| (0.0..=1.0).contains(q))
                    && p.mean_m.iter().all(|m| m.abs() <= MAX_PREDICTION_M)
                    && p.std_m.iter().all(|s| s.is_finite());
                if !ok {
                    return Err(LearnError::param(
                        "misalignment model",
                        format!(
                            "P(e > 0) {:?}, e {:?} m, std {:?} m at a training signature",
                            p.p_positive, p.mean_m, p.std_m
                        ),
                        "probabilities in [0, 1] and misalignments within ±0.1 m at the model's own training signatures",
                    ));
                }
            }
        }
        Ok(())
    }

    /// The prediction for one full sensor wrench [fx, fy, fz, mx, my, mz] (N, N·m, sensor
    /// frame): the model's features are picked from it.
    pub fn predict_wrench(&self, wrench: &[f64; 6]) -> Result<MisalignmentPrediction, LearnError> {
        let row: Vec<f64> = match self.features {
            FeatureSet::Full => wrench.to_vec(),
            FeatureSet::Reduced => vec![wrench[0], wrench[1], wrench[3], wrench[4]],
        };
        let x = Matrix::new(1, row.len(), row)?;
        x.check_finite("wrench")?;
        let mut p = self.predict(&x)?;
        p.pop().ok_or(LearnError::TooFewSamples {
            what: "misalignment model inputs",
            got: 0,
            need: 1,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::search::SearchParams;

    /// Signatures of a peg resting on the hole's edge: the lateral force and the moment point
    /// away from the side the peg overhangs (a toy of the physics: f ≈ -k e, m ≈ c e⊥).
    fn toy() -> (Matrix, Vec<f64>, Vec<f64>) {
        let mut rows = Vec::new();
        let (mut ex, mut ey) = (Vec::new(), Vec::new());
        for i in 0..40 {
            let a = i as f64 * 0.7;
            let (x, y) = (2e-3 * a.cos(), 2e-3 * (1.3 * a).sin());
            rows.push([
                -300.0 * x,
                -300.0 * y,
                11.8,
                10.0 * y,
                -10.0 * x,
                1e-4 * (i % 3) as f64,
            ]);
            ex.push(x);
            ey.push(y);
        }
        (Matrix::from_rows(&rows).unwrap(), ex, ey)
    }

    fn quick() -> MisalignmentParams {
        let mut p = MisalignmentParams::default();
        p.classifier.search = SearchParams {
            n_restarts: 0,
            ..SearchParams::default()
        };
        p.regressor.search = p.classifier.search.clone();
        p
    }

    #[test]
    fn predicts_the_side_and_size_of_the_misalignment() {
        let (x, ex, ey) = toy();
        let model = quick().check().unwrap().fit(&x, &ex, &ey).unwrap();
        // A peg 1.5 mm on +x, 1 mm on -y of the hole.
        let p = model
            .predict_wrench(&[-0.45, 0.3, 11.8, -0.01, -0.015, 0.0])
            .unwrap();
        assert!(p.p_positive[0] > 0.7 && p.p_positive[1] < 0.3, "{p:?}");
        assert!((p.mean_m[0] - 1.5e-3).abs() < 0.3e-3, "{p:?}");
        assert!((p.mean_m[1] + 1.0e-3).abs() < 0.3e-3, "{p:?}");
        assert!(p.std_m.iter().all(|s| s.is_finite() && *s >= 0.0));
    }

    #[test]
    fn round_trips_and_refuses_other_versions_and_features() {
        let (x, ex, ey) = toy();
        let model = quick().check().unwrap().fit(&x, &ex, &ey).unwrap();
        let json = serde_json::to_string(&model).unwrap();
        let back: MisalignmentModel = serde_json::from_str(&json).unwrap();
        let w = [-0.2, 0.1, 11.0, 0.0, 0.01, 0.0];
        assert_eq!(
            model.predict_wrench(&w).unwrap(),
            back.predict_wrench(&w).unwrap()
        );

        // Without a prior, the file is a version-1 file (as before priors); version 2 reads too.
        assert!(json.contains("\"schema_version\":1"), "{json}");
        let v2 = json.replace("\"schema_version\":1", "\"schema_version\":2");
        assert_eq!(
            serde_json::from_str::<MisalignmentModel>(&v2).unwrap(),
            model
        );
        for bad in ["0", "3"] {
            let other = json.replace("\"schema_version\":1", &format!("\"schema_version\":{bad}"));
            let e = serde_json::from_str::<MisalignmentModel>(&other).unwrap_err();
            assert!(e.to_string().contains("schema_version"), "{e}");
        }
        let renamed = json.replace("\"mz_nm\"", "\"tz_nm\"");
        let e = serde_json::from_str::<MisalignmentModel>(&renamed).unwrap_err();
        assert!(e.to_string().contains("feature_names"), "{e}");
        let reduced = json.replace("\"features\":\"full\"", "\"features\":\"reduced\"");
        assert!(serde_json::from_str::<MisalignmentModel>(&reduced).is_err());
    }

    #[test]
    fn numerically_invalid_model_files_are_refused_on_load() {
        let (x, ex, ey) = toy();
        let model = quick().check().unwrap().fit(&x, &ex, &ey).unwrap();
        let good = serde_json::to_value(&model).unwrap();
        let refused = |what: &str, edit: &dyn Fn(&mut serde_json::Value)| {
            let mut v = good.clone();
            edit(&mut v);
            let e = serde_json::from_value::<MisalignmentModel>(v).unwrap_err();
            assert!(!e.to_string().is_empty(), "{what}");
            e.to_string()
        };
        let e = refused("no training rows", &|v| {
            v["regressor_x"]["x_train_scaled"] =
                serde_json::json!({"n_rows": 0, "n_cols": 6, "data": []});
            v["regressor_x"]["alpha"] = serde_json::json!([]);
        });
        assert!(e.contains("samples"), "{e}");
        for scale in [0.0, -1.0] {
            let e = refused("a scale of 0 or < 0", &|v| {
                v["classifier_x"]["scaler"]["scale"][0] = serde_json::json!(scale);
            });
            assert!(e.contains("scaler.scale"), "{e}");
        }
        let e = refused("y_std of 0", &|v| {
            v["regressor_y"]["y_std"] = serde_json::json!(0.0)
        });
        assert!(e.contains("y_std"), "{e}");
        let e = refused("a huge weight", &|v| {
            v["regressor_x"]["alpha"][0] = serde_json::json!(1e308);
        });
        assert!(
            e.contains("non-finite") || e.contains("misalignment model"),
            "{e}"
        );
        let e = refused("a huge input", &|v| {
            v["classifier_y"]["x_train_scaled"]["data"][3] = serde_json::json!(1e300);
        });
        assert!(e.contains("x_train_scaled"), "{e}");
        let e = refused("a confident 293 mm", &|v| {
            v["regressor_x"]["y_mean"] = serde_json::json!(0.293);
        });
        assert!(e.contains("misalignment model"), "{e}");
        // The untouched file still loads.
        serde_json::from_value::<MisalignmentModel>(good).unwrap();
    }

    #[test]
    fn wrong_input_width_is_an_error() {
        let (x, ex, ey) = toy();
        let narrow = x.select_columns(&[0, 1, 3, 4]);
        let e = quick().check().unwrap().fit(&narrow, &ex, &ey).unwrap_err();
        assert!(matches!(e, LearnError::FeatureCount { .. }), "{e}");
        let w = [0.0, 0.0, 1.0, f64::NAN, 0.0, 0.0];
        let model = quick().check().unwrap().fit(&x, &ex, &ey).unwrap();
        assert!(model.predict_wrench(&w).is_err());
    }
}
