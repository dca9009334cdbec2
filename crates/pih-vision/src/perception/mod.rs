//! Perception: finding the hole in an RGB-D frame and locating it in 3D.
//!
//! - [`features`]: the network's input (a quarter-resolution RGB-D grid) and training samples;
//! - [`segmenter`]: the learned segmenter of the hole class (feature `learned`, on the CPU);
//! - `net`: its network's arithmetic (forward pass, gradients, AdamW) on plain slices;
//! - [`hough`]: the classical Hough-circle baseline;
//! - [`localise`]: a candidate (mask component or circle) and the depth → the hole's centre in W;
//! - [`detector`]: either method end to end, the public entry point ([`HoleDetector`]);
//! - [`eval`]: detection rate, false positives and 3D error over a set of frames.
//!
//! Frames and units as in the camera model: pixels in the image, metres in W and C.

pub mod detector;
pub mod eval;
pub mod features;
pub mod hough;
pub mod localise;
#[cfg(feature = "learned")]
mod net;
#[cfg(feature = "learned")]
pub mod segmenter;

pub use detector::{DetectParams, HoleDetector, Method, MethodName};
pub use eval::{Evaluation, MethodReport};
pub use features::TrainSample;
pub use localise::{Candidate, Detection, LocaliseParams};
#[cfg(feature = "learned")]
pub use segmenter::{Segmenter, TrainParams, TrainProgress, train};
