//! Files: colour PNGs, 16-bit depth PNGs in millimetres (as RealSense tools save them), the camera
//! JSON (intrinsics, pose, and for generated images the true hole), labelme JSON. Encoders return
//! bytes (the caller writes them, atomically); readers take a path and name it in their errors.

use std::fs;
use std::path::Path;

use serde::{Deserialize, Serialize};

use super::labelme::Annotation;
use crate::camera::CameraParams;
use crate::error::VisionError;
use crate::image::{Frame, RgbImage};

/// Version of the camera JSON written next to each image.
pub const CAMERA_SCHEMA_VERSION: u32 = 1;

/// Depth unit of 16-bit depth PNGs, m (RealSense's default: 1 mm).
pub const DEPTH_UNIT_M: f64 = 0.001;

/// The camera JSON of one image.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CameraFile {
    /// [`CAMERA_SCHEMA_VERSION`].
    pub schema_version: u32,
    /// Intrinsics, pose W ← C and (for simulated images) the noise model.
    pub camera: CameraParams,
    /// Metres per unit of the depth PNG.
    pub depth_unit_m: f64,
    /// The ground truth of a generated image; absent for a real one.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub truth: Option<HoleTruth>,
}

/// Where the hole really is (generated images).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct HoleTruth {
    /// Hole centre (axis on the fixture's top face) in W, mm.
    pub hole_centre_w_mm: [f64; 3],
    /// Radius of the hole's opening, mm.
    pub hole_top_radius_mm: f64,
    /// Yaw of the fixture about W's z, rad.
    pub fixture_yaw_rad: f64,
}

fn io_err(path: &Path) -> impl FnOnce(std::io::Error) -> VisionError + '_ {
    move |source| VisionError::Io {
        path: path.to_path_buf(),
        source,
    }
}

fn format_err(path: &Path, message: impl Into<String>) -> VisionError {
    VisionError::Format {
        path: path.to_path_buf(),
        message: message.into(),
    }
}

/// The PNG bytes of an 8-bit RGB image.
pub fn encode_color_png(img: &RgbImage) -> Result<Vec<u8>, VisionError> {
    let mut out = Vec::new();
    {
        let mut enc = png::Encoder::new(&mut out, img.width, img.height);
        enc.set_color(png::ColorType::Rgb);
        enc.set_depth(png::BitDepth::Eight);
        let mut w = enc
            .write_header()
            .map_err(|e| VisionError::Model(format!("PNG encoder: {e}")))?;
        w.write_image_data(&img.data)
            .map_err(|e| VisionError::Model(format!("PNG encoder: {e}")))?;
    }
    Ok(out)
}

/// `mm.round() as u16` for `mm` in [0, 65535.5), without the libm call `f64::round` is on
/// x86-64's baseline: the integer part is exact there, and so is the fraction left over. Without
/// a branch, so that the conversion runs several pixels at a time.
#[inline]
fn round_millimetres(mm: f64) -> u16 {
    let whole = mm as u32;
    (whole + u32::from(mm - f64::from(whole) >= 0.5)) as u16
}

/// The big-endian millimetres of `depth_m` (m) into `data`, two bytes a pixel: 0 where the depth
/// is missing or beyond 65.535 m. Compiled for AVX2 too where the processor has it, where the
/// conversion runs four pixels at a time; the same bytes either way.
fn depth_bytes(depth_m: &[f32], data: &mut [u8]) {
    #[inline(always)]
    fn convert(depth_m: &[f32], data: &mut [u8]) {
        // Written in place rather than pushed, so that the conversion runs several pixels at a time.
        for (out, &d) in data.chunks_exact_mut(2).zip(depth_m) {
            let mm = f64::from(d) / DEPTH_UNIT_M;
            let stored = d.is_finite() && d > 0.0 && mm < 65535.5;
            let v = round_millimetres(if stored { mm } else { 0.0 });
            out.copy_from_slice(&v.to_be_bytes());
        }
    }
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2")]
    fn convert_avx2(depth_m: &[f32], data: &mut [u8]) {
        convert(depth_m, data);
    }
    #[cfg(target_arch = "x86_64")]
    if std::is_x86_feature_detected!("avx2") {
        // SAFETY: the processor has AVX2.
        return unsafe { convert_avx2(depth_m, data) };
    }
    convert(depth_m, data);
}

/// The 16-bit grey PNG bytes of a depth image (m; 0 = missing), in units of 1 mm, rounded;
/// depths beyond 65.535 m are stored as missing.
pub fn encode_depth_png(depth_m: &[f32], width: u32, height: u32) -> Result<Vec<u8>, VisionError> {
    if depth_m.len() != width as usize * height as usize {
        return Err(VisionError::ImageSize(format!(
            "{} depth values for {width}x{height}",
            depth_m.len()
        )));
    }
    let mut data = vec![0u8; depth_m.len() * 2];
    depth_bytes(depth_m, &mut data);
    let mut out = Vec::new();
    {
        let mut enc = png::Encoder::new(&mut out, width, height);
        enc.set_color(png::ColorType::Grayscale);
        enc.set_depth(png::BitDepth::Sixteen);
        let mut w = enc
            .write_header()
            .map_err(|e| VisionError::Model(format!("PNG encoder: {e}")))?;
        w.write_image_data(&data)
            .map_err(|e| VisionError::Model(format!("PNG encoder: {e}")))?;
    }
    Ok(out)
}

/// Largest image side read, pixels (as the camera's intrinsics allow).
pub const MAX_IMAGE_SIDE: u32 = 8192;
/// Largest input file read, bytes: a 8192×8192 16-bit PNG is at most 128 MB.
pub const MAX_FILE_BYTES: u64 = 256 << 20;

fn read(path: &Path) -> Result<Vec<u8>, VisionError> {
    let len = fs::metadata(path).map_err(io_err(path))?.len();
    if len > MAX_FILE_BYTES {
        let msg = format!("{len} bytes: larger than any input of a frame ({MAX_FILE_BYTES})");
        return Err(format_err(path, msg));
    }
    fs::read(path).map_err(io_err(path))
}

/// Most bytes deflate can expand one compressed byte into (its longest match, 258 bytes, costs at
/// least two bits), rounded up.
const MAX_INFLATE_RATIO: usize = 1032;

/// Refuses a PNG whose header claims a size beyond [`MAX_IMAGE_SIDE`], or more pixels than its
/// `file_len` bytes could hold compressed, before any pixel buffer is allocated.
fn check_size(
    path: &Path,
    reader: &png::Reader<&[u8]>,
    file_len: usize,
) -> Result<(), VisionError> {
    let info = reader.info();
    let (w, h) = (info.width, info.height);
    if w == 0 || h == 0 || w > MAX_IMAGE_SIDE || h > MAX_IMAGE_SIDE {
        return Err(format_err(
            path,
            format!("{w}×{h} pixels: each side must be 1 to {MAX_IMAGE_SIDE}"),
        ));
    }
    let decoded = reader.output_buffer_size();
    if decoded > MAX_INFLATE_RATIO * file_len + 4096 {
        return Err(format_err(
            path,
            format!(
                "{w}×{h} pixels need {decoded} bytes, more than a {file_len}-byte file can hold \
                 (deflate expands a byte at most {MAX_INFLATE_RATIO} times)"
            ),
        ));
    }
    Ok(())
}

/// Reads a colour PNG (RGB or RGBA, 8 or 16 bits; alpha is dropped).
pub fn read_color_png(path: &Path) -> Result<RgbImage, VisionError> {
    let bytes = read(path)?;
    let mut dec = png::Decoder::new(bytes.as_slice());
    dec.set_transformations(png::Transformations::EXPAND | png::Transformations::STRIP_16);
    let mut reader = dec
        .read_info()
        .map_err(|e| format_err(path, format!("not a readable PNG: {e}")))?;
    check_size(path, &reader, bytes.len())?;
    let mut buf = vec![0; reader.output_buffer_size()];
    let info = reader
        .next_frame(&mut buf)
        .map_err(|e| format_err(path, format!("not a readable PNG: {e}")))?;
    buf.truncate(info.buffer_size());
    let data = match info.color_type {
        png::ColorType::Rgb => buf,
        png::ColorType::Rgba => buf
            .chunks_exact(4)
            .flat_map(|p| [p[0], p[1], p[2]])
            .collect(),
        png::ColorType::Grayscale => buf.iter().flat_map(|&g| [g, g, g]).collect(),
        png::ColorType::GrayscaleAlpha => buf
            .chunks_exact(2)
            .flat_map(|p| [p[0], p[0], p[0]])
            .collect(),
        other => {
            return Err(format_err(
                path,
                format!("colour type {other:?}: must be RGB, RGBA or grey"),
            ));
        }
    };
    RgbImage::from_raw(info.width, info.height, data).map_err(|e| format_err(path, e.to_string()))
}

/// Reads a 16-bit grey depth PNG in units of `unit_m` (0 = missing); returns width, height and
/// depth in metres.
pub fn read_depth_png(path: &Path, unit_m: f64) -> Result<(u32, u32, Vec<f32>), VisionError> {
    let bytes = read(path)?;
    let mut dec = png::Decoder::new(bytes.as_slice());
    dec.set_transformations(png::Transformations::IDENTITY);
    let mut reader = dec
        .read_info()
        .map_err(|e| format_err(path, format!("not a readable PNG: {e}")))?;
    check_size(path, &reader, bytes.len())?;
    let mut buf = vec![0; reader.output_buffer_size()];
    let info = reader
        .next_frame(&mut buf)
        .map_err(|e| format_err(path, format!("not a readable PNG: {e}")))?;
    if info.color_type != png::ColorType::Grayscale || info.bit_depth != png::BitDepth::Sixteen {
        return Err(format_err(
            path,
            format!(
                "{:?} {:?}-bit: a depth image must be 16-bit grey (millimetres)",
                info.color_type, info.bit_depth as u8
            ),
        ));
    }
    let n = info.width as usize * info.height as usize;
    let depth = buf[..n * 2]
        .chunks_exact(2)
        .map(|b| (f64::from(u16::from_be_bytes([b[0], b[1]])) * unit_m) as f32)
        .collect();
    Ok((info.width, info.height, depth))
}

/// Reads a camera JSON.
pub fn read_camera(path: &Path) -> Result<CameraFile, VisionError> {
    let text = fs::read_to_string(path).map_err(io_err(path))?;
    let file: CameraFile = serde_json::from_str(&text)
        .map_err(|e| format_err(path, format!("not a camera JSON: {e}")))?;
    if file.schema_version != CAMERA_SCHEMA_VERSION {
        return Err(format_err(
            path,
            format!(
                "schema_version {}: this program reads version {CAMERA_SCHEMA_VERSION}",
                file.schema_version
            ),
        ));
    }
    file.camera
        .validate()
        .map_err(|e| format_err(path, e.to_string()))?;
    if !(file.depth_unit_m.is_finite() && file.depth_unit_m > 0.0) {
        return Err(format_err(
            path,
            format!("depth_unit_m = {}: must be > 0", file.depth_unit_m),
        ));
    }
    Ok(file)
}

/// Reads a labelme JSON.
pub fn read_annotation(path: &Path) -> Result<Annotation, VisionError> {
    let bytes = read(path)?;
    let ann: Annotation = serde_json::from_slice(&bytes)
        .map_err(|e| format_err(path, format!("not a labelme JSON: {e}")))?;
    ann.check(super::labelme::HOLE_LABEL)
        .map_err(|m| format_err(path, m))?;
    Ok(ann)
}

/// Reads a frame from its colour PNG, depth PNG and camera JSON; checks that they fit.
pub fn read_frame(
    color: &Path,
    depth: &Path,
    camera: &Path,
) -> Result<(Frame, CameraFile), VisionError> {
    let cam = read_camera(camera)?;
    let img = read_color_png(color)?;
    let (w, h, d) = read_depth_png(depth, cam.depth_unit_m)?;
    let k = &cam.camera.intrinsics;
    if (img.width, img.height) != (k.width, k.height) {
        return Err(format_err(
            color,
            format!(
                "{}x{} pixels, the camera JSON says {}x{}",
                img.width, img.height, k.width, k.height
            ),
        ));
    }
    if (w, h) != (k.width, k.height) {
        return Err(format_err(
            depth,
            format!(
                "{w}x{h} pixels, the camera JSON says {}x{} (depth must be registered to colour)",
                k.width, k.height
            ),
        ));
    }
    Ok((
        Frame {
            color: img,
            depth_m: d,
            camera: cam.camera,
        },
        cam,
    ))
}

#[cfg(test)]
mod tests {
    use rand::{RngExt, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    use super::{DEPTH_UNIT_M, depth_bytes, round_millimetres};

    #[test]
    fn millimetres_round_as_f64_round_does() {
        let mut rng = ChaCha8Rng::seed_from_u64(2);
        let halves = (0..65535u32).map(|k| f64::from(k) + 0.5);
        let edges = halves.flat_map(|x| [x, x.next_down(), x.next_up()]);
        let random = (0..1_000_000).map(|_| rng.random_range(0.0..65535.5));
        let small = [
            f64::MIN_POSITIVE,
            1e-300,
            0.49999999999999994,
            0.5,
            65535.49999999999,
        ];
        for mm in edges.chain(random).chain(small) {
            if mm > 0.0 && mm < 65535.5 {
                assert_eq!(round_millimetres(mm), mm.round() as u16, "{mm}");
            }
        }
    }

    #[test]
    fn depth_bytes_are_the_rounded_millimetres_or_zero() {
        let mut rng = ChaCha8Rng::seed_from_u64(3);
        let halves = (0..65536u32).map(|k| ((f64::from(k) + 0.5) * DEPTH_UNIT_M) as f32);
        let edges = halves.flat_map(|x| [x, x.next_down(), x.next_up()]);
        let random = (0..100_000).map(|_| rng.random_range(-1.0f32..70.0));
        let odd = [
            0.0,
            -0.0,
            f32::NAN,
            f32::INFINITY,
            -f32::INFINITY,
            f32::MIN_POSITIVE,
            1e-30,
        ];
        // An odd length, so that the wide build's remainder is covered too.
        let depth: Vec<f32> = edges.chain(random).chain(odd).collect();
        assert_eq!(depth.len() % 4, 3);
        let mut data = vec![0u8; depth.len() * 2];
        depth_bytes(&depth, &mut data);
        for (&d, out) in depth.iter().zip(data.chunks_exact(2)) {
            let mm = f64::from(d) / DEPTH_UNIT_M;
            let want = if d > 0.0 && mm < 65535.5 {
                mm.round() as u16
            } else {
                0
            };
            assert_eq!(u16::from_be_bytes([out[0], out[1]]), want, "{d}");
        }
    }
}
