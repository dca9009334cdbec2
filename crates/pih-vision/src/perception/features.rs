//! The segmenter's input: the frame at a quarter of its resolution (640×480 → 160×120), five
//! channels per cell of 4×4 pixels:
//!
//! 0-2. colour (R, G, B), standardised over the image (mean 0, unit spread), so exposure and
//!      white balance do not matter;
//! 3. height in W of the cell's valid depth points, clamped to ±30 mm, in centimetres (the
//!    fixture's top is 0, the table below, screw heads above, the hole's inside below);
//! 4. the share of the cell's pixels with valid depth, mapped to [−1, 1].
//!
//! Missing depth gives height 0 and is told apart by channel 4.

use crate::camera::Camera;
use crate::error::VisionError;
use crate::image::Frame;

/// Pixels per cell along each axis.
pub const SCALE: usize = 4;
/// Channels of the input.
pub const CHANNELS: usize = 5;
/// The cell grid's width and height must be multiples of this (two stride-2 levels).
pub const GRID_MULTIPLE: usize = 4;

/// A network input: `CHANNELS` planes of `width`×`height` cells, channel-major.
#[derive(Debug, Clone, PartialEq)]
pub struct NetInput {
    /// Cells along x.
    pub width: usize,
    /// Cells along y.
    pub height: usize,
    /// `CHANNELS * height * width` values.
    pub data: Vec<f32>,
}

/// The cell grid of an image of `width`×`height` pixels, or an error if the network cannot take
/// it.
pub fn grid(width: u32, height: u32) -> Result<(usize, usize), VisionError> {
    let m = SCALE * GRID_MULTIPLE;
    if !(width as usize).is_multiple_of(m) || !(height as usize).is_multiple_of(m) {
        return Err(VisionError::ImageSize(format!(
            "{width}x{height}: the segmenter needs width and height that are multiples of {m}"
        )));
    }
    Ok((width as usize / SCALE, height as usize / SCALE))
}

/// The input of `frame` (whose camera is `cam`).
pub fn network_input(frame: &Frame, cam: &Camera) -> Result<NetInput, VisionError> {
    let k = cam.intrinsics();
    let (gw, gh) = grid(k.width, k.height)?;
    let w = k.width as usize;
    let cells = gw * gh;
    let mut data = vec![0.0f32; CHANNELS * cells];
    let r = cam.rotation();
    let (r20, r21, r22) = (r[(2, 0)], r[(2, 1)], r[(2, 2)]);
    let tz = cam.position().z;
    let mut sum = [0.0f64; 3];
    let mut sq = 0.0f64;
    // The column's and the row's terms of the height, computed once rather than per pixel (the
    // same products, added in the same order, so the same values).
    let col: Vec<f64> = (0..w).map(|u| r20 * ((u as f64 - k.cx) / k.fx)).collect();
    for j in 0..gh {
        for i in 0..gw {
            // Integer sums of the 8-bit colours are exact, as the sums in f64 were.
            let mut rgb = [0u32; 3];
            let (mut hsum, mut valid) = (0.0f64, 0usize);
            for dy in 0..SCALE {
                let v = j * SCALE + dy;
                let row = r21 * ((v as f64 - k.cy) / k.fy);
                let u0 = i * SCALE;
                let px = &frame.color.data[(v * w + u0) * 3..(v * w + u0 + SCALE) * 3];
                for p in px.chunks_exact(3) {
                    for (acc, c) in rgb.iter_mut().zip(p) {
                        *acc += u32::from(*c);
                    }
                }
                let depth = &frame.depth_m[v * w + u0..v * w + u0 + SCALE];
                for (&z, &cu) in depth.iter().zip(&col[u0..u0 + SCALE]) {
                    if z.is_finite() && z > 0.0 {
                        hsum += tz + f64::from(z) * (cu + row + r22);
                        valid += 1;
                    }
                }
            }
            let rgb = rgb.map(f64::from);
            let n = (SCALE * SCALE) as f64;
            let cell = j * gw + i;
            for c in 0..3 {
                let m = rgb[c] / n / 255.0;
                data[c * cells + cell] = m as f32;
                sum[c] += m;
                sq += m * m;
            }
            let height = if valid > 0 {
                (hsum / valid as f64).clamp(-0.03, 0.03) * 100.0
            } else {
                0.0
            };
            data[3 * cells + cell] = height as f32;
            data[4 * cells + cell] = (2.0 * valid as f64 / n - 1.0) as f32;
        }
    }
    let mean = sum.map(|s| s / cells as f64);
    let var = sq / (3 * cells) as f64 - mean.iter().map(|m| m * m).sum::<f64>() / 3.0;
    let scale = 1.0 / (var.max(0.0).sqrt() + 0.02);
    for c in 0..3 {
        for v in &mut data[c * cells..(c + 1) * cells] {
            *v = ((f64::from(*v) - mean[c]) * scale) as f32;
        }
    }
    Ok(NetInput {
        width: gw,
        height: gh,
        data,
    })
}

/// One training image: its input and the share of each cell covered by the hole.
#[derive(Debug, Clone, PartialEq)]
pub struct TrainSample {
    /// The network input.
    pub input: NetInput,
    /// Target in [0, 1] per cell, `input.height * input.width` values.
    pub target: Vec<f32>,
}

/// The training sample of a frame and its labelme annotation (shapes labelled
/// [`crate::dataset::labelme::HOLE_LABEL`]).
pub fn training_sample(
    frame: &Frame,
    annotation: &crate::dataset::labelme::Annotation,
) -> Result<TrainSample, VisionError> {
    let cam = frame.check()?;
    let input = network_input(frame, &cam)?;
    let target = annotation.coverage(
        crate::dataset::labelme::HOLE_LABEL,
        input.width,
        input.height,
        SCALE,
    );
    Ok(TrainSample { input, target })
}
