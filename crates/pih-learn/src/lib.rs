//! Learning the misalignment of a peg from its force signature (paper section V-C, V-D): binary
//! Gaussian process classification of the direction of misalignment along each axis (Laplace
//! approximation), Gaussian process regression of its size, and random-forest feature
//! importances, with the data handling around them (feature selection, scaling, stratified
//! splits, metrics).
//!
//! The crate knows nothing of the simulation: models take plain `f64` feature matrices
//! ([`Matrix`], one sample a row) and boolean labels or real targets, so they work the same on
//! signatures from a real arm.
//!
//! Every model follows one pattern: a `XParams` struct (public fields, `Default`, serde) is
//! checked into a `ValidXParams`, whose `fit(&x, &y)` returns the fitted model or a
//! [`LearnError`] naming what was wrong. Fitted models are serde-serialisable and carry all that
//! prediction needs (input scaler, training inputs, mode or weights, hyper-parameters).
//!
//! ```
//! use pih_learn::{gpc::GpcParams, Matrix};
//! let x = Matrix::from_rows(&[[-2.0, 0.1], [-1.0, 0.3], [1.0, -0.2], [2.0, 0.0]]).unwrap();
//! let y = [false, false, true, true];
//! let model = GpcParams::default().check().unwrap().fit(&x, &y).unwrap();
//! let p = model.predict_proba(&Matrix::from_rows(&[[1.5, 0.0]]).unwrap()).unwrap();
//! assert!(p[0] > 0.5);
//! ```
//!
//! Randomness (restart points, bootstrap samples, feature subsets, splits) comes from seeded
//! ChaCha streams; parallel work (restarts, trees) gives the same result for any thread count.

#![warn(missing_docs)]

pub mod calibration;
pub mod error;
pub mod features;
pub mod forest;
pub mod gpc;
pub mod gpr;
pub mod kernel;
pub mod lbfgs;
mod linalg;
pub mod matrix;
pub mod metrics;
pub mod misalignment;
pub mod normal;
pub mod prior;
pub mod scaling;
pub mod search;
pub mod selection;
pub mod split;
pub mod tree;

pub use error::LearnError;
pub use matrix::Matrix;
pub use misalignment::{MisalignmentModel, MisalignmentParams, MisalignmentPrediction};
