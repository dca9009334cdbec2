//! Vision front end of the peg-in-hole toolkit (paper VI-A): a simulated RGB-D camera standing in
//! for the D435, generated data sets annotated in labelme's format, a learned segmenter of the
//! hole class (feature `learned`, on the CPU), a Hough-circle baseline, and the 3D
//! localisation of a hole from its mask and the registered depth.
//!
//! Units are SI inside (metres, radians); files and people get millimetres where they say so.
//! Frames: W (z up, fixture top at z = 0, docs/CONVENTIONS.md), camera C (x right, y down, z along the
//! optical axis), fixture F (origin at the hole centre). The numeric core (render, network,
//! fits) does no I/O; [`dataset`] reads and encodes files.
//!
//! The crate has three parts, and the main types of each are re-exported here:
//!
//! - [`camera`]: the simulated D435 (optics, the scene it looks at, ray casting, rendering);
//! - [`perception`]: the network input, the segmenter, the Hough baseline, 3D localisation,
//!   the detector that puts them together, and the evaluation of detectors;
//! - [`dataset`]: generated and hand-annotated sets on disk (names, loading, writing, the file
//!   formats and labelme's annotations).
//!
//! ```no_run
//! use pih_vision::{CameraParams, DetectParams, HoleDetector, Scene, SceneParams, render};
//! use rand::SeedableRng;
//! let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(1);
//! let camera = CameraParams::default().camera().unwrap();
//! let scene = Scene::with_hole_at(&SceneParams::default(), [0.02, -0.01], &mut rng).unwrap();
//! let frame = render(&camera, &scene, &mut rng);
//! let hole = HoleDetector::hough(DetectParams::default()).best(&frame);
//! ```

pub mod camera;
pub mod dataset;
pub mod error;
pub mod image;
pub mod perception;

pub use camera::scene::{DistractorLevel, DistractorParams, Scene, SceneParams};
pub use camera::{Camera, CameraParams, CameraPose, DepthNoise, Intrinsics, render};
pub use dataset::labelme::Annotation;
pub use error::VisionError;
pub use image::{Frame, RgbImage};
pub use perception::{
    Candidate, DetectParams, Detection, Evaluation, HoleDetector, LocaliseParams, Method,
    MethodName, MethodReport, TrainSample,
};
#[cfg(feature = "learned")]
pub use perception::{Segmenter, TrainParams, TrainProgress, train};
