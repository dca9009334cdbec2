//! Per-feature input scaling, fitted on the training split only and stored with each model so
//! that prediction applies exactly the transformation the model was trained with.
//!
//! - [`Scaling::Standard`]: (x - mean) / std, with the population std (ddof 0), as scikit-learn's
//!   `StandardScaler`, so that the comparison with it sees identical inputs.
//! - [`Scaling::Robust`]: (x - median) / IQR, the inter-quartile range with linear interpolation
//!   between order statistics (numpy's default percentile), as `RobustScaler`. Rare contact spikes
//!   move the mean and inflate the std; they barely move the median and quartiles.
//! - [`Scaling::Quantile`]: each feature through its empirical CDF on the training rows, then
//!   through Φ⁻¹, so that every feature is standard normal on the training rows whatever its
//!   distribution, like scikit-learn's `QuantileTransformer(output_distribution="normal")`. The
//!   CDF is kept as m ≤ [`MAX_QUANTILES`] reference values, the training quantiles at the
//!   probabilities (i + ½)/m, and interpolated linearly between them; a value inside a run of
//!   equal reference values gets the middle of the run's probabilities, and a value beyond the
//!   training range gets the nearest end's. Unlike scikit-learn, whose reference probabilities
//!   run from 0 to 1 and are clipped to 1e-7 before Φ⁻¹, the training extremes map to
//!   ±Φ⁻¹(1 − 1/2m) (±3.0 for 757 rows) instead of ±5.2: a GP's kernel would otherwise see the
//!   two most extreme rows of every feature as outliers far from all the others. The map is
//!   monotone (non-decreasing) but not affine: kernel length scales are in its output units.
//!
//! A feature whose spread is (numerically) zero keeps scale 1, so that a constant column maps to
//! zero instead of dividing by zero.

use serde::{Deserialize, Serialize};

use crate::error::LearnError;
use crate::matrix::Matrix;

/// Which scaling to fit.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[cfg_attr(feature = "clap", derive(clap::ValueEnum))]
#[serde(rename_all = "snake_case")]
pub enum Scaling {
    /// Leave the inputs as they are.
    None,
    /// Mean and population standard deviation.
    #[default]
    Standard,
    /// Median and inter-quartile range.
    Robust,
    /// Empirical CDF, then the standard normal quantile function.
    Quantile,
}

/// A fitted per-feature affine map x ↦ (x - center) / scale.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Scaler {
    /// The kind of scaling that was fitted.
    pub kind: Scaling,
    /// Subtracted from each feature (mean or median; 0 for `None`), in input units.
    pub center: Vec<f64>,
    /// Each feature is divided by this after centring (std or IQR; 1 for `None` and
    /// `Quantile`), in input units.
    pub scale: Vec<f64>,
    /// `Quantile` only: per feature, the training values at probabilities (i + ½)/m for
    /// i = 0 … m−1 (non-decreasing, input units); empty for the affine kinds.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub quantiles: Vec<Vec<f64>>,
}

/// Most reference values a quantile scaler keeps per feature (as scikit-learn's default).
pub const MAX_QUANTILES: usize = 1000;

/// Spreads below this are treated as zero (scikit-learn uses the same 10 ε threshold).
const ZERO_SPREAD: f64 = 10.0 * f64::EPSILON;

impl Scaling {
    /// Fits the scaling to the rows of `x` (the training split).
    pub fn fit(self, x: &Matrix) -> Result<Scaler, LearnError> {
        if x.n_rows() == 0 {
            return Err(LearnError::TooFewSamples {
                what: "scaler training inputs",
                got: 0,
                need: 1,
            });
        }
        x.check_finite("scaler training inputs")?;
        let d = x.n_cols();
        let n = x.n_rows() as f64;
        let mut quantiles = Vec::new();
        let (center, scale) = match self {
            Scaling::None => (vec![0.0; d], vec![1.0; d]),
            Scaling::Quantile => {
                let m = x.n_rows().min(MAX_QUANTILES);
                let mut col = Vec::with_capacity(x.n_rows());
                for j in 0..d {
                    col.clear();
                    col.extend(x.rows().map(|r| r[j]));
                    col.sort_by(f64::total_cmp);
                    // The order statistic at position p n − ½ (interpolated), so that with every
                    // row kept (m = n) the reference values are the sorted column itself.
                    let n = col.len();
                    quantiles.push(
                        (0..m)
                            .map(|i| {
                                // (i + ½) n / m exactly when m = n.
                                let pos = (i as f64 + 0.5) * n as f64 / m as f64 - 0.5;
                                interpolate(&col, pos.clamp(0.0, (n - 1) as f64))
                            })
                            .collect(),
                    );
                }
                (vec![0.0; d], vec![1.0; d])
            }
            Scaling::Standard => {
                let mut mean = vec![0.0; d];
                for r in x.rows() {
                    for (m, v) in mean.iter_mut().zip(r) {
                        *m += v;
                    }
                }
                mean.iter_mut().for_each(|m| *m /= n);
                let mut var = vec![0.0; d];
                for r in x.rows() {
                    for ((s, v), m) in var.iter_mut().zip(r).zip(&mean) {
                        *s += (v - m) * (v - m);
                    }
                }
                let std = var.iter().map(|s| nonzero((s / n).sqrt())).collect();
                (mean, std)
            }
            Scaling::Robust => {
                let mut col = Vec::with_capacity(x.n_rows());
                let (mut med, mut iqr) = (Vec::with_capacity(d), Vec::with_capacity(d));
                for j in 0..d {
                    col.clear();
                    col.extend(x.rows().map(|r| r[j]));
                    col.sort_by(f64::total_cmp);
                    med.push(quantile_sorted(&col, 0.5));
                    iqr.push(nonzero(
                        quantile_sorted(&col, 0.75) - quantile_sorted(&col, 0.25),
                    ));
                }
                (med, iqr)
            }
        };
        Ok(Scaler {
            kind: self,
            center,
            scale,
            quantiles,
        })
    }
}

/// The probability of reference value `i` of `m`: (i + ½)/m.
fn probability(i: usize, m: usize) -> f64 {
    (i as f64 + 0.5) / m as f64
}

/// The empirical CDF of the reference values `q` at `v`, held at the ends, through Φ⁻¹.
fn to_normal(q: &[f64], v: f64) -> f64 {
    let m = q.len();
    // First reference value >= v, and one past the last <= v.
    let lo = q.partition_point(|&r| r < v);
    let hi = q.partition_point(|&r| r <= v);
    let p = if lo < hi {
        // v equals the run q[lo..hi]: the middle of its probabilities.
        0.5 * (probability(lo, m) + probability(hi - 1, m))
    } else if lo == 0 {
        probability(0, m)
    } else if lo == m {
        probability(m - 1, m)
    } else {
        // q[lo - 1] < v < q[lo].
        let t = (v - q[lo - 1]) / (q[lo] - q[lo - 1]);
        probability(lo - 1, m) + t * (probability(lo, m) - probability(lo - 1, m))
    };
    crate::normal::quantile(p)
}

/// The inverse of [`to_normal`] within the training range (and within runs of equal values).
fn from_normal(q: &[f64], z: f64) -> f64 {
    let m = q.len();
    if m < 2 {
        return q[0];
    }
    let pos = (crate::normal::cdf(z) * m as f64 - 0.5).clamp(0.0, (m - 1) as f64);
    let i = (pos.floor() as usize).min(m - 2);
    q[i] + (pos - i as f64) * (q[i + 1] - q[i])
}

fn nonzero(s: f64) -> f64 {
    if s < ZERO_SPREAD { 1.0 } else { s }
}

/// The q-quantile of sorted data, interpolating linearly between order statistics at position
/// q (n - 1).
pub(crate) fn quantile_sorted(v: &[f64], q: f64) -> f64 {
    interpolate(v, q * (v.len() - 1) as f64)
}

/// `v` at the fractional index `pos` in [0, len − 1], linearly between neighbours.
fn interpolate(v: &[f64], pos: f64) -> f64 {
    let lo = pos.floor() as usize;
    let hi = (lo + 1).min(v.len() - 1);
    let frac = pos - lo as f64;
    v[lo] + frac * (v[hi] - v[lo])
}

impl Scaler {
    /// Number of features the scaler was fitted on.
    pub fn n_features(&self) -> usize {
        self.center.len()
    }

    /// Checks a scaler read from a file: one scale per centre, every centre finite, every scale
    /// finite and > 0 (a zero or negative scale would turn every prediction into NaN or flip it).
    pub(crate) fn check_fitted(&self, what: &'static str) -> Result<(), LearnError> {
        crate::error::check_len(what, self.center.len(), self.scale.len())?;
        crate::error::check_finite_vec(what, &self.center)?;
        let n_quantiles = if self.kind == Scaling::Quantile {
            self.center.len()
        } else {
            0
        };
        crate::error::check_len(what, n_quantiles, self.quantiles.len())?;
        for q in &self.quantiles {
            crate::error::check_finite_vec(what, q)?;
            if q.is_empty() || q.len() > MAX_QUANTILES || q.windows(2).any(|w| w[1] < w[0]) {
                return Err(LearnError::param(
                    "scaler.quantiles",
                    format!("{} values", q.len()),
                    "1 to 1000 non-decreasing reference values per feature",
                ));
            }
        }
        match self.scale.iter().find(|s| !(s.is_finite() && **s > 0.0)) {
            Some(&s) => Err(LearnError::param("scaler.scale", s, "finite and > 0")),
            None => Ok(()),
        }
    }

    /// A row of scaled inputs back in input units.
    pub(crate) fn unscale(&self, row: &[f64]) -> Vec<f64> {
        let affine = row
            .iter()
            .zip(&self.center)
            .zip(&self.scale)
            .map(|((v, c), s)| c + s * v);
        if self.quantiles.is_empty() {
            affine.collect()
        } else {
            affine
                .zip(&self.quantiles)
                .map(|(z, q)| from_normal(q, z))
                .collect()
        }
    }

    /// The scaled copy of `x`; fails on a wrong feature count or non-finite values.
    pub fn transform(&self, x: &Matrix) -> Result<Matrix, LearnError> {
        self.check_input(x, "inputs")?;
        let mut out = x.clone();
        for i in 0..out.n_rows() {
            let r = out.row_mut(i);
            if !self.quantiles.is_empty() {
                for (v, q) in r.iter_mut().zip(&self.quantiles) {
                    *v = to_normal(q, *v);
                }
            }
            for ((v, c), s) in r.iter_mut().zip(&self.center).zip(&self.scale) {
                *v = (*v - c) / s;
            }
        }
        Ok(out)
    }

    /// Checks feature count and finiteness of inputs to be transformed.
    pub(crate) fn check_input(&self, x: &Matrix, what: &'static str) -> Result<(), LearnError> {
        if x.n_cols() != self.n_features() {
            return Err(LearnError::FeatureCount {
                what,
                expected: self.n_features(),
                got: x.n_cols(),
            });
        }
        x.check_finite(what)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn x() -> Matrix {
        Matrix::from_rows(&[
            [1.0, 5.0, 2.0],
            [2.0, 5.0, 4.0],
            [3.0, 5.0, 6.0],
            [10.0, 5.0, 8.0],
        ])
        .unwrap()
    }

    #[test]
    fn standard_uses_population_std_and_guards_constant_columns() {
        let s = Scaling::Standard.fit(&x()).unwrap();
        assert_eq!(s.center, vec![4.0, 5.0, 5.0]);
        // Column 0: deviations -3, -2, -1, 6: variance 50 / 4.
        assert!((s.scale[0] - 12.5f64.sqrt()).abs() < 1e-15);
        assert_eq!(s.scale[1], 1.0);
        let t = s.transform(&x()).unwrap();
        let mean: f64 = t.column(2).iter().sum::<f64>() / 4.0;
        let var: f64 = t.column(2).iter().map(|v| v * v).sum::<f64>() / 4.0;
        assert!(mean.abs() < 1e-15 && (var - 1.0).abs() < 1e-14);
        assert!(t.column(1).iter().all(|&v| v == 0.0));
    }

    #[test]
    fn robust_uses_median_and_interpolated_quartiles() {
        let s = Scaling::Robust.fit(&x()).unwrap();
        // Column 0 sorted 1 2 3 10: median 2.5, q25 at 0.75 -> 1.75, q75 at 2.25 -> 4.75.
        assert!((s.center[0] - 2.5).abs() < 1e-15);
        assert!((s.scale[0] - 3.0).abs() < 1e-15);
        // The outlier 10 moves neither the centre nor the scale much, unlike the std.
        let std = Scaling::Standard.fit(&x()).unwrap();
        assert!(std.center[0] > s.center[0]);
        assert_eq!(s.scale[1], 1.0);
    }

    /// 200 rows of a skewed feature (exponential-like, with a spike) and a tied one.
    fn skewed() -> Matrix {
        let rows: Vec<[f64; 2]> = (0..200)
            .map(|i| {
                let u = (i as f64 + 0.5) / 200.0;
                let spike = if i == 7 { 40.0 } else { 0.0 };
                [-(1.0 - u).ln() + spike, (i % 4) as f64]
            })
            .collect();
        Matrix::from_rows(&rows).unwrap()
    }

    #[test]
    fn quantile_is_monotone_and_standard_normal_on_the_training_rows() {
        let x = skewed();
        let s = Scaling::Quantile.fit(&x).unwrap();
        let t = s.transform(&x).unwrap();
        // Standard normal on its own rows: mean 0, std near 1 (a little under: the normal
        // quantiles at (i + ½)/n stop short of the tails), whatever the input's skew.
        let z = t.column(0);
        let mean = z.iter().sum::<f64>() / 200.0;
        let std = (z.iter().map(|v| v * v).sum::<f64>() / 200.0).sqrt();
        assert!(
            mean.abs() < 1e-12 && (std - 1.0).abs() < 0.03,
            "{mean} {std}"
        );
        // The spike (about 45) lands at the top, Φ⁻¹(1 - 1/400), not 20 standard deviations out.
        let top = crate::normal::quantile(399.0 / 400.0);
        assert!(z.iter().all(|v| v.abs() <= top + 1e-12));
        assert!(z.contains(&top));
        // Monotone on a fine sweep across and beyond the training range.
        let sweep: Vec<[f64; 2]> = (0..4000).map(|i| [-1.0 + i as f64 * 0.0125, 0.0]).collect();
        let out = s.transform(&Matrix::from_rows(&sweep).unwrap()).unwrap();
        let c = out.column(0);
        assert!(c.windows(2).all(|w| w[1] >= w[0]), "not monotone");
        assert!(
            c.windows(2).filter(|w| w[1] > w[0]).count() > 1000,
            "not increasing"
        );
        // Beyond the training range: held at the ends.
        assert!((c[0] + top).abs() < 1e-12 && c[c.len() - 1] == top);
        // Ties: every 0 of the tied column maps to one value, the middle of its run's
        // probabilities: the run is reference values 0..50, p = (0.5 + 49.5) / 2 / 200 = 1/8.
        let zeros: Vec<f64> = (0..200).step_by(4).map(|i| t.row(i)[1]).collect();
        assert!(zeros.iter().all(|&v| v == zeros[0]));
        assert!((zeros[0] - crate::normal::quantile(0.125)).abs() < 1e-12);
        // unscale inverts transform away from the clipped ends.
        for i in [3, 50, 100, 180] {
            let back = s.unscale(t.row(i));
            assert!((back[0] - x.row(i)[0]).abs() < 1e-9 * x.row(i)[0].abs().max(1.0));
        }
    }

    #[test]
    fn quantile_is_fitted_on_the_given_rows_only_and_round_trips() {
        let x = skewed();
        let train_rows: Vec<usize> = (0..200).filter(|i| i % 3 != 0).collect();
        let train = x.select_rows(&train_rows);
        let s = Scaling::Quantile.fit(&train).unwrap();
        // The reference values are the training rows' order statistics, nothing else: every
        // reference value lies within the training range, and with fewer than 1000 rows they
        // are exactly the sorted training column.
        let mut col = train.column(0);
        col.sort_by(f64::total_cmp);
        assert_eq!(s.quantiles[0], col);
        // A held-out value below every training value maps to the lowest reference value's z.
        let low = Matrix::from_rows(&[[col[0] - 1e-3, 0.0]]).unwrap();
        let z = s.transform(&low).unwrap().row(0)[0];
        assert_eq!(z, crate::normal::quantile(0.5 / col.len() as f64));
        // Serialised and read back, the scaler maps every row to the same bits.
        let json = serde_json::to_string(&s).unwrap();
        let back: Scaler = serde_json::from_str(&json).unwrap();
        back.check_fitted("scaler").unwrap();
        assert_eq!(back.transform(&x).unwrap(), s.transform(&x).unwrap());
        // An affine scaler's file has no quantiles field.
        let std_json = serde_json::to_string(&Scaling::Standard.fit(&train).unwrap()).unwrap();
        assert!(!std_json.contains("quantiles"));
        // A corrupted file is refused: decreasing reference values.
        let mut bad = back.clone();
        bad.quantiles[0].swap(0, 5);
        assert!(bad.check_fitted("scaler").is_err());
    }

    #[test]
    fn none_is_identity_and_inputs_are_checked() {
        let s = Scaling::None.fit(&x()).unwrap();
        assert_eq!(s.transform(&x()).unwrap(), x());
        let wrong = Matrix::from_rows(&[[1.0, 2.0]]).unwrap();
        assert!(matches!(
            s.transform(&wrong),
            Err(LearnError::FeatureCount {
                expected: 3,
                got: 2,
                ..
            })
        ));
        let nan = Matrix::from_rows(&[[1.0, f64::NAN, 2.0]]).unwrap();
        assert!(matches!(
            Scaling::Standard.fit(&nan),
            Err(LearnError::NonFinite { .. })
        ));
        assert!(Scaling::Standard.fit(&Matrix::zeros(0, 3)).is_err());
    }
}
