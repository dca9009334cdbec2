//! What the policy asks of the models: a prediction of the misalignment from one settled
//! signature. A small trait so that tests (and a real cell) can put any predictor behind the
//! policy; [`pih_learn::MisalignmentModel`] implements it.

use pih_learn::MisalignmentModel;
pub use pih_learn::MisalignmentPrediction;

use crate::error::InsertError;

/// Predicts the misalignment (peg axis minus hole axis, W's x-y plane) from a settled signature.
pub trait MisalignmentPredictor: Send + Sync {
    /// The prediction for the mean compensated wrench `[fx, fy, fz, mx, my, mz]` over the
    /// converged window (sensor frame S; N and N·m), as `pih_sim::record_signature` computes it.
    fn predict(&self, wrench: &[f64; 6]) -> Result<MisalignmentPrediction, InsertError>;
}

impl MisalignmentPredictor for MisalignmentModel {
    fn predict(&self, wrench: &[f64; 6]) -> Result<MisalignmentPrediction, InsertError> {
        Ok(self.predict_wrench(wrench)?)
    }
}

impl<P: MisalignmentPredictor + ?Sized> MisalignmentPredictor for &P {
    fn predict(&self, wrench: &[f64; 6]) -> Result<MisalignmentPrediction, InsertError> {
        (**self).predict(wrench)
    }
}
