//! Images and frames: an 8-bit RGB image, and a frame (colour, registered depth, camera).

use crate::camera::{Camera, CameraParams};
use crate::error::VisionError;

/// An 8-bit RGB image, row-major, 3 bytes a pixel.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct RgbImage {
    /// Width, pixels.
    pub width: u32,
    /// Height, pixels.
    pub height: u32,
    /// `width * height * 3` bytes: R, G, B of pixel (0, 0), then (1, 0), …
    pub data: Vec<u8>,
}

impl RgbImage {
    /// A black image.
    pub fn new(width: u32, height: u32) -> Self {
        Self {
            width,
            height,
            data: vec![0; width as usize * height as usize * 3],
        }
    }

    /// The image from raw bytes; an error if their number does not fit the size.
    pub fn from_raw(width: u32, height: u32, data: Vec<u8>) -> Result<Self, VisionError> {
        if data.len() != width as usize * height as usize * 3 {
            return Err(VisionError::ImageSize(format!(
                "{} bytes for a {width}x{height} RGB image (needs {})",
                data.len(),
                width as usize * height as usize * 3
            )));
        }
        Ok(Self {
            width,
            height,
            data,
        })
    }

    /// Colour of pixel (u, v).
    pub fn get(&self, u: u32, v: u32) -> [u8; 3] {
        let i = (v as usize * self.width as usize + u as usize) * 3;
        [self.data[i], self.data[i + 1], self.data[i + 2]]
    }

    /// Luminance (Rec. 601 weights, 0-255) of every pixel, row-major.
    pub fn gray(&self) -> Vec<f32> {
        self.data
            .chunks_exact(3)
            .map(|p| 0.299 * f32::from(p[0]) + 0.587 * f32::from(p[1]) + 0.114 * f32::from(p[2]))
            .collect()
    }
}

/// A single-channel f32 image (luminance, gradients, probabilities), row-major.
#[derive(Debug, Clone, PartialEq)]
pub struct GrayImage {
    /// Width, pixels.
    pub width: usize,
    /// Height, pixels.
    pub height: usize,
    /// `width * height` values.
    pub data: Vec<f32>,
}

impl GrayImage {
    /// Value at pixel (x, y), clamped to the border.
    pub fn at_clamped(&self, x: isize, y: isize) -> f32 {
        let x = x.clamp(0, self.width as isize - 1) as usize;
        let y = y.clamp(0, self.height as isize - 1) as usize;
        self.data[y * self.width + x]
    }

    /// Bilinear interpolation at (u, v) (pixel centres at integers); `None` outside the image.
    pub fn bilinear(&self, u: f64, v: f64) -> Option<f32> {
        if !(u >= 0.0 && v >= 0.0 && u <= (self.width - 1) as f64 && v <= (self.height - 1) as f64)
        {
            return None;
        }
        let (x0, y0) = (u.floor() as usize, v.floor() as usize);
        let (x1, y1) = ((x0 + 1).min(self.width - 1), (y0 + 1).min(self.height - 1));
        let (fx, fy) = ((u - x0 as f64) as f32, (v - y0 as f64) as f32);
        let w = self.width;
        let a = self.data[y0 * w + x0] * (1.0 - fx) + self.data[y0 * w + x1] * fx;
        let b = self.data[y1 * w + x0] * (1.0 - fx) + self.data[y1 * w + x1] * fx;
        Some(a * (1.0 - fy) + b * fy)
    }
}

/// One RGB-D frame: colour, depth registered to it, and the camera that took it.
#[derive(Debug, Clone, PartialEq)]
pub struct Frame {
    /// The colour image.
    pub color: RgbImage,
    /// Depth (C's z) of every pixel, m, row-major, registered to `color`; 0 where missing.
    pub depth_m: Vec<f32>,
    /// The camera (intrinsics and pose in W).
    pub camera: CameraParams,
}

impl Frame {
    /// Checks that colour, depth and intrinsics have the same size and the camera is valid;
    /// returns the camera ready for use.
    pub fn check(&self) -> Result<Camera, VisionError> {
        let cam = self.camera.camera()?;
        let k = cam.intrinsics();
        if self.color.width != k.width || self.color.height != k.height {
            return Err(VisionError::ImageSize(format!(
                "colour image is {}x{}, camera intrinsics say {}x{}",
                self.color.width, self.color.height, k.width, k.height
            )));
        }
        if self.color.data.len() != k.pixels() * 3 {
            return Err(VisionError::ImageSize(format!(
                "colour image has {} bytes, {}x{} RGB needs {}",
                self.color.data.len(),
                k.width,
                k.height,
                k.pixels() * 3
            )));
        }
        if self.depth_m.len() != k.pixels() {
            return Err(VisionError::ImageSize(format!(
                "depth image has {} pixels, the colour image {}",
                self.depth_m.len(),
                k.pixels()
            )));
        }
        Ok(cam)
    }

    /// Depth at pixel (u, v), m, if valid (finite and > 0).
    pub fn depth_at(&self, u: usize, v: usize) -> Option<f64> {
        let d = self.depth_m[v * self.color.width as usize + u];
        (d.is_finite() && d > 0.0).then_some(f64::from(d))
    }

    /// Number of pixels with valid depth.
    pub fn valid_depth(&self) -> usize {
        self.depth_m
            .iter()
            .filter(|d| d.is_finite() && **d > 0.0)
            .count()
    }
}
