//! The simulated D435: a pinhole colour camera with registered stereo depth ([`Camera`], set up
//! from [`CameraParams`]), the scene it looks at ([`scene`]), and the renderer that ray-casts one
//! into an RGB-D [`Frame`](crate::image::Frame) with the sensor's noise ([`render`]).
//!
//! Frames: the world W (z up, the fixture's top face is the plane z = 0) and the camera C (origin
//! at the optical centre, x right, y down, z along the optical axis). Metres and radians
//! throughout; depth is the z coordinate in C.

pub mod calibration;
mod gamma;
mod optics;
mod raycast;
mod render;
pub mod scene;

pub use optics::{Camera, CameraParams, CameraPose, DepthNoise, Intrinsics};
pub use render::render;
