//! Scores of predictions against the truth: accuracy of labels, root-mean-square error, and the
//! direction accuracy of a regressor (how often the sign of the prediction is right).

use crate::error::{LearnError, check_len};

fn check(what: &'static str, pred: usize, truth: usize) -> Result<(), LearnError> {
    if truth == 0 {
        return Err(LearnError::TooFewSamples {
            what,
            got: 0,
            need: 1,
        });
    }
    check_len(what, truth, pred)
}

/// Fraction of labels predicted right, in [0, 1].
pub fn accuracy(pred: &[bool], truth: &[bool]) -> Result<f64, LearnError> {
    check("accuracy predictions", pred.len(), truth.len())?;
    let right = pred.iter().zip(truth).filter(|(p, t)| p == t).count();
    Ok(right as f64 / truth.len() as f64)
}

/// √(mean (pred - truth)²), in the units of the values.
pub fn rmse(pred: &[f64], truth: &[f64]) -> Result<f64, LearnError> {
    check("rmse predictions", pred.len(), truth.len())?;
    let s: f64 = pred.iter().zip(truth).map(|(p, t)| (p - t) * (p - t)).sum();
    Ok((s / truth.len() as f64).sqrt())
}

/// Fraction of samples where the prediction and the truth are on the same side of zero, with
/// "positive" meaning > 0 for both (the convention of the classifiers' labels: ex > 0 is true).
pub fn direction_accuracy(pred: &[f64], truth: &[f64]) -> Result<f64, LearnError> {
    check("direction predictions", pred.len(), truth.len())?;
    let right = pred
        .iter()
        .zip(truth)
        .filter(|(p, t)| (**p > 0.0) == (**t > 0.0))
        .count();
    Ok(right as f64 / truth.len() as f64)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn hand_computed_scores() {
        assert_eq!(
            accuracy(&[true, false, true, true], &[true, true, true, false]).unwrap(),
            0.5
        );
        // Errors 1, -2, 0, 1: mean square 6 / 4.
        let r = rmse(&[1.0, 0.0, 3.0, 5.0], &[0.0, 2.0, 3.0, 4.0]).unwrap();
        assert!((r - 1.5f64.sqrt()).abs() < 1e-15);
        // Signs: (+,+) (-,+) (0 counts as not positive, -) (+,-).
        let d = direction_accuracy(&[1.0, -0.5, 0.0, 2.0], &[0.3, 0.1, -1.0, -2.0]).unwrap();
        assert_eq!(d, 0.5);
    }

    #[test]
    fn empty_or_mismatched_inputs_are_errors() {
        assert!(accuracy(&[], &[]).is_err());
        assert!(matches!(
            rmse(&[1.0], &[1.0, 2.0]),
            Err(LearnError::LengthMismatch { .. })
        ));
    }
}
