//! Whether the models' uncertainty means what it says.
//!
//! A regressor's predictive standard deviation is calibrated when its central intervals hold the
//! truth as often as their level promises: the 90 % interval mean ± 1.645 σ about nine times in
//! ten ([`interval_coverage`], [`coverage`], [`standard_coverage`]). A classifier's probability is
//! calibrated when, among the samples it gives p ≈ 0.7, about 70 % are positive: the reliability
//! diagram and its expected calibration error ([`reliability`]), with the Brier score
//! ([`brier_score`]) and the log loss ([`log_loss`]) as single-number summaries.
//!
//! The intervals are those of a Gaussian predictive distribution; [`normal_cdf`] and
//! [`normal_quantile`] are [`crate::normal`]'s Φ and Φ⁻¹ with the latter's domain checked.

use serde::{Deserialize, Serialize};

use crate::error::{LearnError, check_finite_vec, check_len};

/// The interval levels reported by default: 50, 90 and 95 %.
pub const STANDARD_LEVELS: [f64; 3] = [0.5, 0.9, 0.95];

/// Largest number of reliability bins accepted.
pub const MAX_BINS: usize = 100;

/// Probabilities are clipped to [1e-15, 1 - 1e-15] in [`log_loss`], so that a certain mistake
/// costs -ln(1e-15) ≈ 34.5 nats instead of infinity.
pub const LOG_LOSS_CLIP: f64 = 1e-15;

/// Φ(x), the standard normal CDF ([`crate::normal::cdf`]).
pub fn normal_cdf(x: f64) -> f64 {
    crate::normal::cdf(x)
}

/// Φ⁻¹(p), the standard normal quantile of a probability 0 < p < 1 (in standard deviations;
/// [`crate::normal::quantile`]), or an error naming `p`.
pub fn normal_quantile(p: f64) -> Result<f64, LearnError> {
    if p.is_finite() && p > 0.0 && p < 1.0 {
        Ok(crate::normal::quantile(p))
    } else {
        Err(LearnError::param(
            "p",
            p,
            "a probability strictly between 0 and 1",
        ))
    }
}

/// How often the central interval of one level held the truth.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Coverage {
    /// Probability content of the interval, in (0, 1): 0.9 for mean ± 1.645 σ.
    pub level: f64,
    /// The fraction of truths the interval should hold if the predictive distribution is right:
    /// equal to `level` (kept beside `observed` so that a table row reads on its own).
    pub nominal: f64,
    /// The fraction of truths that fell inside (bounds included), in [0, 1].
    pub observed: f64,
    /// Number of predictions scored.
    pub n: usize,
}

impl Coverage {
    /// Binomial standard error of `observed` under calibration, √(nominal (1 - nominal) / n):
    /// the spread of the observed fraction that chance alone gives.
    pub fn standard_error(&self) -> f64 {
        (self.nominal * (1.0 - self.nominal) / self.n as f64).sqrt()
    }

    /// (observed - nominal) / standard error: how many binomial standard errors the observed
    /// coverage is from nominal (negative: the intervals are too narrow).
    pub fn z_score(&self) -> f64 {
        (self.observed - self.nominal) / self.standard_error()
    }
}

/// Checks the three per-sample vectors of a coverage computation.
fn check_gaussian(mean: &[f64], std: &[f64], truth: &[f64]) -> Result<(), LearnError> {
    if truth.is_empty() {
        return Err(LearnError::TooFewSamples {
            what: "coverage truths",
            got: 0,
            need: 1,
        });
    }
    check_len("coverage means", truth.len(), mean.len())?;
    check_len("coverage standard deviations", truth.len(), std.len())?;
    check_finite_vec("coverage means", mean)?;
    check_finite_vec("coverage standard deviations", std)?;
    check_finite_vec("coverage truths", truth)?;
    if let Some(&s) = std.iter().find(|s| **s < 0.0) {
        return Err(LearnError::param("std", s, ">= 0 (a standard deviation)"));
    }
    Ok(())
}

/// z = Φ⁻¹((1 + level) / 2), the half-width in standard deviations of the central interval of
/// probability `level`, 0 < level < 1.
fn half_width(level: f64) -> Result<f64, LearnError> {
    if !(level.is_finite() && level > 0.0 && level < 1.0) {
        return Err(LearnError::param(
            "level",
            level,
            "strictly between 0 and 1 (0.9 for a 90 % interval)",
        ));
    }
    Ok(crate::normal::quantile(0.5 * (1.0 + level)))
}

/// The fraction of `truth` inside the central `level` interval mean ± z·std of the Gaussians
/// N(mean_i, std_i²), z = Φ⁻¹((1 + level) / 2); bounds count as inside. `mean`, `std` and `truth`
/// are per sample in the same units; `std` ≥ 0 (an interval of zero width holds only the mean
/// itself). 0 < level < 1.
pub fn interval_coverage(
    mean: &[f64],
    std: &[f64],
    truth: &[f64],
    level: f64,
) -> Result<f64, LearnError> {
    Ok(coverage(mean, std, truth, level)?.observed)
}

/// [`interval_coverage`] with its level, nominal value and sample count.
pub fn coverage(
    mean: &[f64],
    std: &[f64],
    truth: &[f64],
    level: f64,
) -> Result<Coverage, LearnError> {
    let z = half_width(level)?;
    check_gaussian(mean, std, truth)?;
    let inside = mean
        .iter()
        .zip(std)
        .zip(truth)
        .filter(|((m, s), t)| (*t - *m).abs() <= z * *s)
        .count();
    Ok(Coverage {
        level,
        nominal: level,
        observed: inside as f64 / truth.len() as f64,
        n: truth.len(),
    })
}

/// [`coverage`] at each of [`STANDARD_LEVELS`] (50, 90, 95 %), in that order.
pub fn standard_coverage(
    mean: &[f64],
    std: &[f64],
    truth: &[f64],
) -> Result<Vec<Coverage>, LearnError> {
    STANDARD_LEVELS
        .iter()
        .map(|&level| coverage(mean, std, truth, level))
        .collect()
}

/// One bin of a reliability diagram: the samples whose predicted probability fell in it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Bin {
    /// Lower edge (inclusive), a probability.
    pub lower: f64,
    /// Upper edge (exclusive, but inclusive for the last bin, which holds p = 1), a probability.
    pub upper: f64,
    /// Samples in the bin (at least one: empty bins are not listed).
    pub count: usize,
    /// Mean predicted probability of its samples.
    pub mean_predicted: f64,
    /// Fraction of its samples whose label is true.
    pub observed_frequency: f64,
}

/// A reliability diagram: observed frequency against mean predicted probability per bin.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Reliability {
    /// The non-empty bins, in increasing order of probability (scikit-learn's
    /// `calibration_curve` also drops empty bins).
    pub bins: Vec<Bin>,
    /// Expected calibration error Σ_b (n_b / n) |observed_b - mean_predicted_b| over the
    /// non-empty bins, a probability in [0, 1]; 0 for a perfectly calibrated classifier.
    pub ece: f64,
}

/// Checks a classifier's probabilities against its labels: equal length, at least one, each
/// probability finite and in [0, 1].
fn check_probabilities(probabilities: &[f64], labels: &[bool]) -> Result<(), LearnError> {
    if labels.is_empty() {
        return Err(LearnError::TooFewSamples {
            what: "calibration labels",
            got: 0,
            need: 1,
        });
    }
    check_len(
        "calibration probabilities",
        labels.len(),
        probabilities.len(),
    )?;
    check_finite_vec("calibration probabilities", probabilities)?;
    match probabilities.iter().find(|p| !(0.0..=1.0).contains(*p)) {
        Some(&p) => Err(LearnError::param(
            "probabilities",
            p,
            "in [0, 1] (a predicted probability)",
        )),
        None => Ok(()),
    }
}

/// The reliability diagram of `probabilities` (predicted P(label = true), each in [0, 1])
/// against `labels`, with `n_bins` equal-width bins on [0, 1] (1 ≤ n_bins ≤ [`MAX_BINS`]).
///
/// Bin b covers [b / n_bins, (b + 1) / n_bins): a probability on an inner edge goes to the bin
/// above it, and p = 1 goes to the last bin. The bins and the ECE are those of scikit-learn's
/// `calibration_curve(strategy="uniform")` for probabilities off the edges.
pub fn reliability(
    probabilities: &[f64],
    labels: &[bool],
    n_bins: usize,
) -> Result<Reliability, LearnError> {
    if !(1..=MAX_BINS).contains(&n_bins) {
        return Err(LearnError::param("n_bins", n_bins, "in 1..=100"));
    }
    check_probabilities(probabilities, labels)?;
    let edge = |b: usize| b as f64 / n_bins as f64;
    let mut count = vec![0usize; n_bins];
    let mut sum_p = vec![0.0; n_bins];
    let mut positives = vec![0usize; n_bins];
    for (&p, &y) in probabilities.iter().zip(labels) {
        // floor(p n) can be one off from the edges b / n by rounding: settle it on the edges.
        let mut b = ((p * n_bins as f64) as usize).min(n_bins - 1);
        while b > 0 && p < edge(b) {
            b -= 1;
        }
        while b + 1 < n_bins && p >= edge(b + 1) {
            b += 1;
        }
        count[b] += 1;
        sum_p[b] += p;
        positives[b] += usize::from(y);
    }
    let n = labels.len() as f64;
    let bins: Vec<Bin> = (0..n_bins)
        .filter(|&b| count[b] > 0)
        .map(|b| Bin {
            lower: edge(b),
            upper: edge(b + 1),
            count: count[b],
            mean_predicted: sum_p[b] / count[b] as f64,
            observed_frequency: positives[b] as f64 / count[b] as f64,
        })
        .collect();
    let ece = bins
        .iter()
        .map(|b| b.count as f64 / n * (b.observed_frequency - b.mean_predicted).abs())
        .sum();
    Ok(Reliability { bins, ece })
}

/// The Brier score mean (p_i - y_i)², with y_i = 1 for a true label and 0 otherwise: a
/// probability-squared in [0, 1], 0 for certain and right predictions, 0.25 for p = ½ always.
pub fn brier_score(probabilities: &[f64], labels: &[bool]) -> Result<f64, LearnError> {
    check_probabilities(probabilities, labels)?;
    let s: f64 = probabilities
        .iter()
        .zip(labels)
        .map(|(&p, &y)| {
            let d = p - f64::from(u8::from(y));
            d * d
        })
        .sum();
    Ok(s / labels.len() as f64)
}

/// The log loss -mean(y_i ln p_i + (1 - y_i) ln(1 - p_i)) in nats per sample, with each
/// probability first clipped to within [`LOG_LOSS_CLIP`] of 0 and 1 (as scikit-learn did):
/// ln 2 ≈ 0.693 for p = ½ always, at most -ln(1e-15) ≈ 34.5 for a certain mistake.
pub fn log_loss(probabilities: &[f64], labels: &[bool]) -> Result<f64, LearnError> {
    check_probabilities(probabilities, labels)?;
    let s: f64 = probabilities
        .iter()
        .zip(labels)
        .map(|(&p, &y)| {
            let p = p.clamp(LOG_LOSS_CLIP, 1.0 - LOG_LOSS_CLIP);
            -(if y { p } else { 1.0 - p }).ln()
        })
        .sum();
    Ok(s / labels.len() as f64)
}

#[cfg(test)]
mod tests {
    use rand::{RngExt, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    use super::*;
    use crate::gpr::GprParams;
    use crate::kernel::Rbf;
    use crate::linalg::{self, Scratch};
    use crate::matrix::Matrix;
    use crate::scaling::Scaling;
    use crate::search::SearchParams;

    #[test]
    fn normal_quantile_matches_known_values() {
        // Reference values of Φ⁻¹ to 16 digits (tables; Φ⁻¹(0.975) is the familiar 1.96).
        for (p, want) in [
            (0.5, 0.0),
            (0.75, 0.674_489_750_196_081_7),
            (0.95, 1.644_853_626_951_472_2),
            (0.975, 1.959_963_984_540_054),
            (0.995, 2.575_829_303_548_900_4),
            (0.025, -1.959_963_984_540_054),
            (1e-10, -6.361_340_902_404_056),
        ] {
            let got = normal_quantile(p).unwrap();
            assert!(
                (got - want).abs() <= 2e-15 * want.abs().max(1.0),
                "Φ⁻¹({p}) = {got}, want {want}"
            );
        }
    }

    #[test]
    fn normal_quantile_is_symmetric_and_inverts_the_cdf() {
        // Through all three branches: centre, near tail (r ≤ 5) and far tail (p < e^-25). A
        // relative error ε in z moves Φ(z) by about z² ε relative, hence the z² in the bound.
        let mut ps: Vec<f64> = (1..1000).map(|i| i as f64 / 1000.0).collect();
        let mut p = 1e-300;
        while p < 0.5 {
            ps.push(p);
            if 1.0 - p < 1.0 {
                ps.push(1.0 - p);
            }
            p *= 1.37;
        }
        for p in ps {
            let z = normal_quantile(p).unwrap();
            let back = normal_cdf(z);
            let rel = (back - p).abs() / p.min(1.0 - p);
            assert!(
                rel <= 1e-14 * z.abs().max(1.0).powi(2),
                "Φ(Φ⁻¹({p})) = {back}, relative error {rel}"
            );
            if (1e-15..=0.5).contains(&p) {
                // 1 - p is rounded to ε / 2, which moves the quantile by up to ε / (2 φ(z)).
                let mirror = normal_quantile(1.0 - p).unwrap();
                let density = (-0.5 * z * z).exp() / (2.0 * std::f64::consts::PI).sqrt();
                let tol = 1e-15 * z.abs().max(1.0) + f64::EPSILON / density;
                assert!(
                    (z + mirror).abs() <= tol,
                    "symmetry at {p}: {z} vs {mirror}"
                );
            }
        }
        for bad in [0.0, 1.0, -0.1, f64::NAN] {
            let e = normal_quantile(bad).unwrap_err().to_string();
            assert!(e.starts_with("p = "), "{e}");
        }
    }

    #[test]
    fn coverage_of_known_points() {
        // Standard normal predictions; |truth| against z = 0.674 (50 %), 1.645 (90 %),
        // 1.960 (95 %): 0.5 | 0.7, 1.0 | 1.7 | -2.0, 3.0 outside all.
        let truth = [0.5, 0.7, 1.0, 1.7, -2.0, 3.0];
        let mean = [0.0; 6];
        let std = [1.0; 6];
        let c = standard_coverage(&mean, &std, &truth).unwrap();
        let observed: Vec<f64> = c.iter().map(|c| c.observed).collect();
        assert_eq!(observed, [1.0 / 6.0, 3.0 / 6.0, 4.0 / 6.0]);
        assert_eq!(c[1].level, 0.9);
        assert_eq!(c[1].nominal, 0.9);
        assert_eq!(c[1].n, 6);
        // Scale and shift: truth 10 + 2 × 1.9 is inside the 95 % interval of N(10, 2²).
        assert_eq!(
            interval_coverage(&[10.0, 10.0], &[2.0, 2.0], &[13.8, 14.0], 0.95).unwrap(),
            0.5
        );
        // A zero-width interval holds only its mean.
        assert_eq!(
            interval_coverage(&[1.0, 1.0], &[0.0, 0.0], &[1.0, 1.1], 0.5).unwrap(),
            0.5
        );
        // 90 % nominal, 100 samples: standard error √(0.09 / 100) = 0.03.
        let c = Coverage {
            level: 0.9,
            nominal: 0.9,
            observed: 0.84,
            n: 100,
        };
        assert!((c.standard_error() - 0.03).abs() < 1e-15);
        assert!((c.z_score() + 2.0).abs() < 1e-12);
    }

    #[test]
    fn bad_coverage_inputs_are_one_line_errors() {
        let e = interval_coverage(&[0.0], &[-1.0], &[0.0], 0.9).unwrap_err();
        assert_eq!(
            e.to_string(),
            "std = -1: must be >= 0 (a standard deviation)"
        );
        for level in [0.0, 1.0, 1.5, f64::NAN] {
            let e = interval_coverage(&[0.0], &[1.0], &[0.0], level).unwrap_err();
            assert!(e.to_string().starts_with("level = "), "{e}");
        }
        assert!(matches!(
            interval_coverage(&[0.0, 1.0], &[1.0], &[0.0, 1.0], 0.9),
            Err(LearnError::LengthMismatch { .. })
        ));
        assert!(matches!(
            interval_coverage(&[0.0], &[1.0], &[f64::INFINITY], 0.9),
            Err(LearnError::NonFinite { .. })
        ));
        assert!(matches!(
            interval_coverage(&[], &[], &[], 0.9),
            Err(LearnError::TooFewSamples { .. })
        ));
    }

    #[test]
    fn four_point_ece_by_hand() {
        // Two bins [0, 0.5), [0.5, 1]: {0.1 F, 0.4 T} predicts 0.25 and sees 0.5; {0.6 T, 0.9 T}
        // predicts 0.75 and sees 1. ECE = ½ · 0.25 + ½ · 0.25 = 0.25.
        let r = reliability(&[0.1, 0.4, 0.6, 0.9], &[false, true, true, true], 2).unwrap();
        assert_eq!(r.bins.len(), 2);
        assert_eq!((r.bins[0].lower, r.bins[0].upper), (0.0, 0.5));
        assert_eq!(r.bins[0].count, 2);
        assert!((r.bins[0].mean_predicted - 0.25).abs() < 1e-15);
        assert_eq!(r.bins[0].observed_frequency, 0.5);
        assert!((r.bins[1].mean_predicted - 0.75).abs() < 1e-15);
        assert_eq!(r.bins[1].observed_frequency, 1.0);
        assert!((r.ece - 0.25).abs() < 1e-15);
        // A classifier that says ½ to a balanced set is calibrated: ECE 0, Brier ¼, log loss ln 2.
        let (p, y) = ([0.5; 4], [true, false, true, false]);
        assert_eq!(reliability(&p, &y, 10).unwrap().ece, 0.0);
        assert_eq!(brier_score(&p, &y).unwrap(), 0.25);
        assert!((log_loss(&p, &y).unwrap() - std::f64::consts::LN_2).abs() < 1e-15);
    }

    #[test]
    fn edges_go_to_the_bin_above_and_one_to_the_last() {
        // Ten bins: 0.3 (= 3/10 exactly as doubles) starts bin 3; 0.7 starts bin 7; 1 is in bin 9;
        // 0 in bin 0.
        let r = reliability(&[0.0, 0.3, 0.7, 1.0], &[false; 4], 10).unwrap();
        let lower: Vec<f64> = r.bins.iter().map(|b| b.lower).collect();
        assert_eq!(lower, [0.0, 0.3, 0.7, 0.9]);
        assert_eq!(r.bins[3].upper, 1.0);
        // Every bin count adds up, whatever the bin count.
        let p: Vec<f64> = (0..=1000).map(|i| i as f64 / 1000.0).collect();
        let y = vec![true; p.len()];
        for n_bins in [1, 3, 7, 10, 100] {
            let r = reliability(&p, &y, n_bins).unwrap();
            assert_eq!(r.bins.iter().map(|b| b.count).sum::<usize>(), p.len());
            assert!(
                r.bins
                    .iter()
                    .all(|b| { b.lower <= b.mean_predicted && b.mean_predicted <= b.upper })
            );
        }
    }

    #[test]
    fn scores_agree_with_scikit_learn_by_hand() {
        // sklearn.calibration.calibration_curve(y, p, n_bins=5, strategy="uniform") on these ten
        // samples (none on an edge) returns the non-empty bins
        //   prob_pred = [0.10, 0.30, 0.45, 0.665, 0.90333…] (bin means of p),
        //   prob_true = [0.0,  0.5,  0.0,  0.5,   1.0]      (fraction true),
        // with counts 2, 2, 1, 2, 3. ECE = (2·0.1 + 2·0.2 + 1·0.45 + 2·0.165 + 3·0.09666…) / 10
        //     = (0.2 + 0.4 + 0.45 + 0.33 + 0.29) / 10 = 0.167.
        // brier_score_loss: squares 0.0025 0.0225 0.5625 0.1225 0.2025 0.1444 0.5041 0.0289
        //     0.0081 0.0009, sum 1.5989, mean 0.15989.
        // log_loss: -ln(0.95·0.85·0.25·0.65·0.55·0.62·0.29·0.83·0.91·0.97) / 10 ≈ 0.4655736.
        let p = [0.05, 0.15, 0.25, 0.35, 0.45, 0.62, 0.71, 0.83, 0.91, 0.97];
        let y = [
            false, false, true, false, false, true, false, true, true, true,
        ];
        let r = reliability(&p, &y, 5).unwrap();
        let want_pred = [0.10, 0.30, 0.45, 0.665, 2.71 / 3.0];
        let want_true = [0.0, 0.5, 0.0, 0.5, 1.0];
        let want_count = [2, 2, 1, 2, 3];
        assert_eq!(r.bins.len(), 5);
        for (i, b) in r.bins.iter().enumerate() {
            assert!((b.mean_predicted - want_pred[i]).abs() < 1e-12, "bin {i}");
            assert_eq!(b.observed_frequency, want_true[i], "bin {i}");
            assert_eq!(b.count, want_count[i], "bin {i}");
        }
        assert!((r.ece - 0.167).abs() < 1e-12, "ECE {}", r.ece);
        assert!((brier_score(&p, &y).unwrap() - 0.15989).abs() < 1e-12);
        let product: f64 = [0.95, 0.85, 0.25, 0.65, 0.55, 0.62, 0.29, 0.83, 0.91, 0.97]
            .iter()
            .product();
        let ll = log_loss(&p, &y).unwrap();
        assert!((ll + product.ln() / 10.0).abs() < 1e-12);
        assert!((ll - 0.465_573_6).abs() < 1e-6, "{ll}");
        // Clipping: a certain mistake costs -ln(1e-15), not infinity.
        let worst = log_loss(&[0.0], &[true]).unwrap();
        assert!((worst - 15.0 * std::f64::consts::LN_10).abs() < 1e-3);
    }

    #[test]
    fn bad_classifier_inputs_are_one_line_errors() {
        let e = reliability(&[0.2, 1.2], &[true, false], 10).unwrap_err();
        assert_eq!(
            e.to_string(),
            "probabilities = 1.2: must be in [0, 1] (a predicted probability)"
        );
        for n_bins in [0, 101] {
            let e = reliability(&[0.5], &[true], n_bins).unwrap_err();
            assert_eq!(
                e.to_string(),
                format!("n_bins = {n_bins}: must be in 1..=100")
            );
        }
        assert!(matches!(
            brier_score(&[0.5], &[true, false]),
            Err(LearnError::LengthMismatch { .. })
        ));
        assert!(matches!(
            log_loss(&[f64::NAN], &[true]),
            Err(LearnError::NonFinite { .. })
        ));
        assert!(matches!(
            reliability(&[], &[], 10),
            Err(LearnError::TooFewSamples { .. })
        ));
    }

    /// A standard normal draw (Box-Muller; independent of [`normal_quantile`]).
    fn gaussian(rng: &mut ChaCha8Rng) -> f64 {
        let u: f64 = 1.0 - rng.random::<f64>();
        let v: f64 = rng.random();
        (-2.0 * u.ln()).sqrt() * (2.0 * std::f64::consts::PI * v).cos()
    }

    /// Noisy observations y = f(x) + ε of one draw of f ~ GP(0, k) at the rows of `x`, with
    /// ε ~ N(0, noise): the Cholesky factor of K + noise I times a standard normal vector.
    fn draw_observations(x: &Matrix, k: &Rbf, noise: f64, rng: &mut ChaCha8Rng) -> Vec<f64> {
        let n = x.n_rows();
        let mut l = k.gram(x);
        for i in 0..n {
            l[i * n + i] += noise;
        }
        linalg::cholesky_in_place(&mut l, n, &mut Scratch::new(n)).unwrap();
        let z: Vec<f64> = (0..n).map(|_| gaussian(rng)).collect();
        // y_i = Σ_{j ≤ i} L_ij z_j, L column-major.
        (0..n)
            .map(|i| (0..=i).map(|j| l[j * n + i] * z[j]).sum())
            .collect()
    }

    #[test]
    fn interval_coverage_on_a_synthetic_gp_sample_is_nominal() {
        // Known prior: σ_f² = 1.5, ℓ = 0.8 on 1-D inputs uniform in [0, 10], σ_n² = 0.1. Each of
        // 6 independent functions is drawn at 150 training and 500 test inputs jointly, so there
        // are 3,000 held-out noisy observations. Given the training data and the true
        // hyper-parameters, each is exactly N(mean, variance) of the GP's prediction, so the
        // fraction inside the level-q interval is a binomial proportion with mean q. The
        // indicators of one function share its posterior error, but with 150 points per 10
        // input units the latent posterior variance is a small part of the noise, so they are
        // close to independent and the binomial standard error √(q (1 - q) / 3000) is the scale:
        // 0.0091, 0.0055 and 0.0040 at 50, 90 and 95 %. The test allows 4 standard errors.
        let (sf2, ell, noise) = (1.5, 0.8, 0.1);
        let (n_train, n_test, functions) = (150, 500, 6);
        let truth = Rbf::isotropic(sf2, ell);
        let mut rng = ChaCha8Rng::seed_from_u64(20_251_220);
        let fixed = GprParams {
            kernel: truth.clone(),
            noise_variance: noise,
            normalize_y: false,
            scaling: Scaling::None,
            search: SearchParams {
                optimise: false,
                ..Default::default()
            },
            ..Default::default()
        }
        .check()
        .unwrap();
        // Optimised from the library's defaults (standardised inputs and targets, 3 runs).
        let optimised = GprParams::default().check().unwrap();
        let mut held_out = Vec::new();
        let (mut fixed_mean, mut fixed_std, mut fixed_latent_std) = (vec![], vec![], vec![]);
        let (mut opt_mean, mut opt_std) = (vec![], vec![]);
        for _ in 0..functions {
            let xs: Vec<[f64; 1]> = (0..n_train + n_test)
                .map(|_| [10.0 * rng.random::<f64>()])
                .collect();
            let x = Matrix::from_rows(&xs).unwrap();
            let y = draw_observations(&x, &truth, noise, &mut rng);
            let train: Vec<usize> = (0..n_train).collect();
            let test: Vec<usize> = (n_train..n_train + n_test).collect();
            let (xt, xq) = (x.select_rows(&train), x.select_rows(&test));
            let p = fixed.fit(&xt, &y[..n_train]).unwrap().predict(&xq).unwrap();
            fixed_mean.extend(&p.mean);
            fixed_std.extend(p.variance.iter().map(|v| v.sqrt()));
            fixed_latent_std.extend(p.latent_variance.iter().map(|v| v.sqrt()));
            let p = optimised
                .fit(&xt, &y[..n_train])
                .unwrap()
                .predict(&xq)
                .unwrap();
            opt_mean.extend(&p.mean);
            opt_std.extend(p.variance.iter().map(|v| v.sqrt()));
            held_out.extend(&y[n_train..]);
        }
        for (name, mean, std) in [
            ("true hyper-parameters", &fixed_mean, &fixed_std),
            ("optimised hyper-parameters", &opt_mean, &opt_std),
        ] {
            for c in standard_coverage(mean, std, &held_out).unwrap() {
                assert_eq!(c.n, functions * n_test);
                println!(
                    "{name}: {:.0} % interval holds {:.4} (z = {:+.2})",
                    100.0 * c.level,
                    c.observed,
                    c.z_score()
                );
                assert!(
                    c.z_score().abs() < 4.0,
                    "{name}: {} % interval holds {}, {:.1} standard errors from nominal",
                    100.0 * c.level,
                    c.observed,
                    c.z_score()
                );
            }
        }
        // The test can fail: intervals of the latent f alone (no noise) miss noisy observations
        // far more often than 5 %, and so do intervals half as wide.
        let latent = coverage(&fixed_mean, &fixed_latent_std, &held_out, 0.95).unwrap();
        println!("latent-only 95 % interval holds {:.4}", latent.observed);
        assert!(latent.z_score() < -20.0, "{latent:?}");
        let half: Vec<f64> = fixed_std.iter().map(|s| 0.5 * s).collect();
        assert!(
            coverage(&fixed_mean, &half, &held_out, 0.95)
                .unwrap()
                .z_score()
                < -20.0
        );
    }
}
