//! Adapting a model of one cell to another with a few signatures of the other: the new models
//! see, beside the wrench, what a prior [`MisalignmentModel`] (fitted on a large collection
//! from another cell, such as the simulation) predicts for it. Each of the four new models is a
//! GP on the stacked input `[wrench features, prior ex, prior ey]`, so its kernel decides from
//! the target cell's signatures how far to trust the prior: an ARD kernel with short length
//! scales on the two prior columns follows the prior where the cells agree, one with long
//! length scales there ignores it and learns from the wrench alone.
//!
//! Why stacking, rather than a GP on the residual of the prior's regressors (the other obvious
//! choice): it serves the classifiers as well as the regressors, with no change to the GP
//! classifier's Laplace approximation, and it does not force the prior's errors into the new
//! model. In a prototype of both (scikit-learn, the default linear collections, 3 blocks per
//! size), the residual GP did worse than stacking from 25 target signatures on when the prior
//! transfers (ideal → lab: 0.21 / 0.32 mm against 0.12 / 0.09 mm at 50) and worse than learning
//! from scratch when it barely does (lab → lab recalibrated: 0.66 / 0.94 mm against 0.48 /
//! 0.82 mm at 50). With this module, `pih adaptation-curve` measures stacking within 7 % of
//! learning from scratch on the recalibrated lab at every size from 25 (0.51 / 0.82 mm against
//! 0.49 / 0.79 mm at 50), and on ideal → lab never worse than it and up to 2.3× better
//! (README).
//!
//! The prior columns are the prior regressors' predictive means, in metres, appended after the
//! wrench features in the order ex, ey.

use std::borrow::Cow;

use crate::error::LearnError;
use crate::matrix::Matrix;
use crate::misalignment::MisalignmentModel;

/// Names of the columns the prior adds to the wrench features.
pub const PRIOR_COLUMNS: [&str; 2] = ["prior_ex_m", "prior_ey_m"];

/// Longest chain of priors a model may carry (a model adapted from a model adapted from …):
/// each link costs a prediction, and a model file is not a place for unbounded recursion.
pub const MAX_PRIOR_DEPTH: usize = 4;

/// The inputs of models stacked on `prior` for signatures `x` (one row each, the prior's
/// feature columns in order, N and N·m): `x` with the prior's predicted ex and ey (m) appended;
/// `x` itself when there is no prior.
pub fn stacked_inputs<'a>(
    prior: Option<&MisalignmentModel>,
    x: &'a Matrix,
) -> Result<Cow<'a, Matrix>, LearnError> {
    let Some(prior) = prior else {
        return Ok(Cow::Borrowed(x));
    };
    let p = prior.predict(x)?;
    let d = x.n_cols();
    let mut data = Vec::with_capacity(x.n_rows() * (d + PRIOR_COLUMNS.len()));
    for (row, q) in x.rows().zip(&p) {
        data.extend_from_slice(row);
        data.extend_from_slice(&q.mean_m);
    }
    Ok(Cow::Owned(Matrix::new(
        x.n_rows(),
        d + PRIOR_COLUMNS.len(),
        data,
    )?))
}

#[cfg(test)]
mod tests {
    use std::sync::Arc;

    use super::*;
    use crate::misalignment::MisalignmentParams;
    use crate::search::SearchParams;

    /// Signatures of a toy cell: lateral forces that saturate with the misalignment,
    /// f ≈ -k·tanh(e/1 mm), moments m ≈ c·e⊥ with the cell's own gains `k`, `c` and a sensor
    /// offset `b` on them (what a recalibration changes); F_z and M_z wander with the attempt
    /// and carry nothing, which a model of a few rows cannot yet tell.
    fn cell(n: usize, k: f64, c: f64, b: f64, phase: f64) -> (Matrix, Vec<f64>, Vec<f64>) {
        let mut rows = Vec::new();
        let (mut ex, mut ey) = (Vec::new(), Vec::new());
        for i in 0..n {
            let a = i as f64 * 0.61 + phase;
            let (x, y) = (2.5e-3 * a.cos(), 2.5e-3 * (1.7 * a + 0.3).sin());
            // Sensor noise, deterministic: a few per cent of each signal.
            let noise = |f: f64, s: f64| s * (f * i as f64 + 3.0 * phase).sin();
            rows.push([
                -k * 1e-3 * (x / 1e-3).tanh() + noise(11.1, 0.02),
                -k * 1e-3 * (y / 1e-3).tanh() + noise(13.7, 0.02),
                11.8 + 0.5 * (7.3 * i as f64 + phase).sin(),
                c * y + b + noise(9.7, 1e-3),
                -c * x - b + noise(8.3, 1e-3),
                0.01 * (5.1 * i as f64 + phase).cos(),
            ]);
            ex.push(x);
            ey.push(y);
        }
        (Matrix::from_rows(&rows).unwrap(), ex, ey)
    }

    fn params(prior: Option<Arc<MisalignmentModel>>) -> MisalignmentParams {
        let mut p = MisalignmentParams {
            prior,
            ..MisalignmentParams::default()
        };
        p.classifier.search = SearchParams {
            n_restarts: 0,
            ..SearchParams::default()
        };
        p.regressor.search = p.classifier.search.clone();
        p
    }

    fn rmse(model: &MisalignmentModel, x: &Matrix, ex: &[f64], ey: &[f64]) -> f64 {
        let p = model.predict(x).unwrap();
        let s: f64 = p
            .iter()
            .zip(ex.iter().zip(ey))
            .map(|(q, (a, b))| (q.mean_m[0] - a).powi(2) + (q.mean_m[1] - b).powi(2))
            .sum();
        (s / (2 * p.len()) as f64).sqrt()
    }

    #[test]
    fn the_stacked_columns_are_the_prior_regressors_means_after_the_wrench() {
        let (x, ex, ey) = cell(60, 300.0, 10.0, 0.0, 0.0);
        let prior = params(None).check().unwrap().fit(&x, &ex, &ey).unwrap();
        let z = stacked_inputs(Some(&prior), &x).unwrap();
        assert_eq!((z.n_rows(), z.n_cols()), (60, 8));
        let p = prior.predict(&x).unwrap();
        for i in [0, 17, 59] {
            assert_eq!(&z.row(i)[..6], x.row(i));
            assert_eq!(&z.row(i)[6..], &p[i].mean_m);
        }
        assert!(matches!(
            stacked_inputs(None, &x).unwrap(),
            Cow::Borrowed(_)
        ));
    }

    #[test]
    fn a_prior_from_a_related_cell_beats_learning_from_the_few_target_rows_alone() {
        // Source: many rows of one cell. Target: another cell (stiffer contact, another moment
        // gain, a sensor offset), of which only 12 rows are labelled.
        let (xs, exs, eys) = cell(200, 300.0, 10.0, 0.0, 0.0);
        let (xt, ext, eyt) = cell(10, 330.0, 9.5, 0.0015, 1.3);
        let (xh, exh, eyh) = cell(80, 330.0, 9.5, 0.0015, 2.9);
        let prior = Arc::new(params(None).check().unwrap().fit(&xs, &exs, &eys).unwrap());
        let scratch = params(None).check().unwrap().fit(&xt, &ext, &eyt).unwrap();
        let adapted = params(Some(prior.clone()))
            .check()
            .unwrap()
            .fit(&xt, &ext, &eyt)
            .unwrap();
        let (e_prior, e_scratch, e_adapted) = (
            rmse(&prior, &xh, &exh, &eyh),
            rmse(&scratch, &xh, &exh, &eyh),
            rmse(&adapted, &xh, &exh, &eyh),
        );
        // Measured: adapted 0.166 mm, scratch 0.181 mm, the prior alone 0.193 mm.
        assert!(
            e_adapted < e_scratch && e_adapted < e_prior,
            "adapted {e_adapted:e} m, scratch {e_scratch:e} m, prior alone {e_prior:e} m"
        );
        // The adapted model carries its prior through a model file (of version 2: version 1
        // knew no priors).
        let json = serde_json::to_string(&adapted).unwrap();
        assert!(json.contains("\"schema_version\":2"), "{}", &json[..40]);
        let back: MisalignmentModel = serde_json::from_str(&json).unwrap();
        assert_eq!(back.prior(), Some(&*prior));
        assert_eq!(back.prior_depth(), 1);
        assert_eq!(back.predict(&xh).unwrap(), adapted.predict(&xh).unwrap());
        let v1 = json.replacen("\"schema_version\":2", "\"schema_version\":1", 1);
        let e = serde_json::from_str::<MisalignmentModel>(&v1).unwrap_err();
        assert!(e.to_string().contains("prior"), "{e}");
    }

    #[test]
    fn a_prior_of_another_feature_set_is_refused() {
        let (x, ex, ey) = cell(40, 300.0, 10.0, 0.0, 0.0);
        let reduced = x.select_columns(&[0, 1, 3, 4]);
        let mut p = params(None);
        p.features = crate::features::FeatureSet::Reduced;
        let prior = p.check().unwrap().fit(&reduced, &ex, &ey).unwrap();
        let e = params(Some(Arc::new(prior))).check().unwrap_err();
        assert!(e.to_string().contains("prior.features"), "{e}");
    }
}
