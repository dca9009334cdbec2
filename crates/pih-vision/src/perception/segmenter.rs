//! The learned segmenter of the hole class: a small U-Net-like fully convolutional network on the
//! quarter-resolution RGB-D input of [`features`](super::features), trained on the CPU (the
//! arithmetic is in [`net`](super::net)).
//!
//! Architecture (c1, c2, c3 channels, ReLU after every convolution but the last): a 3×3
//! encoder down to a quarter of the input's resolution, where two more 3×3 convolutions gather
//! context, and a decoder of cheap 1×1 convolutions that fuses the context with the finer
//! features through skip connections (a U-Net whose up-path is 1×1, so that a 160×120 input
//! costs about 70 MFLOP):
//!
//! ```text
//! input 5×H×W ─ e1 3×3 (c1) ─ e2 3×3/2 (c2) ─ e3 3×3/2 (c3) ─ e4 3×3 (c3) ─ e5 3×3 (c3)
//!                 │              │                                           │
//!                 │              └───── cat ─ d2 1×1 (c2, H/2) ◄── up×2 ─────┘
//!                 └──────────────────── cat ─ d1 1×1 (c1, H) ◄── up×2 ─┘
//!                                              └─ out 1×1 → logit of "hole" per cell
//! ```
//!
//! Training: weighted binary cross-entropy (hole cells weigh `pos_weight`) on random crops (most
//! of them containing the hole), random flips, AdamW with a cosine learning-rate decay. The
//! weights are initialised and the crops drawn from a ChaCha generator of the seed, so the same
//! seed and data give the same model bytes.
//!
//! Model file: the 8 bytes `PIHVSEG\0`, a u32 (little-endian) length L, L bytes of JSON header
//! (`schema_version`, architecture, tensor names and shapes, training summary), then the tensors'
//! values as little-endian f32 in header order.

use pih_core::InvalidParameter;
use std::path::Path;

use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, StandardNormal};
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use super::features::{CHANNELS, NetInput, TrainSample};
use super::net::{self, AdamW};
use crate::error::{VisionError, in_range, positive};

/// Version of the model file.
pub const MODEL_SCHEMA_VERSION: u32 = 1;
const MAGIC: &[u8; 8] = b"PIHVSEG\0";

/// Channel widths of the network.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Arch {
    /// Channels at full (input) resolution.
    pub c1: usize,
    /// Channels at half resolution.
    pub c2: usize,
    /// Channels at quarter resolution.
    pub c3: usize,
}

impl Default for Arch {
    fn default() -> Self {
        Self {
            c1: 8,
            c2: 16,
            c3: 24,
        }
    }
}

impl Arch {
    /// Names and shapes of the weights, in file order.
    fn shapes(&self) -> Vec<(&'static str, Vec<usize>)> {
        let (c1, c2, c3) = (self.c1, self.c2, self.c3);
        vec![
            ("e1.weight", vec![c1, CHANNELS, 3, 3]),
            ("e1.bias", vec![c1]),
            ("e2.weight", vec![c2, c1, 3, 3]),
            ("e2.bias", vec![c2]),
            ("e3.weight", vec![c3, c2, 3, 3]),
            ("e3.bias", vec![c3]),
            ("e4.weight", vec![c3, c3, 3, 3]),
            ("e4.bias", vec![c3]),
            ("e5.weight", vec![c3, c3, 3, 3]),
            ("e5.bias", vec![c3]),
            ("d2.weight", vec![c2, c3 + c2, 1, 1]),
            ("d2.bias", vec![c2]),
            ("d1.weight", vec![c1, c2 + c1, 1, 1]),
            ("d1.bias", vec![c1]),
            ("out.weight", vec![1, c1, 1, 1]),
            ("out.bias", vec![1]),
        ]
    }

    fn validate(&self) -> Result<(), VisionError> {
        for (field, v) in [
            ("arch.c1", self.c1),
            ("arch.c2", self.c2),
            ("arch.c3", self.c3),
        ] {
            if !(1..=256).contains(&v) {
                return Err(VisionError::from(InvalidParameter::new(
                    field,
                    v.to_string(),
                    "an integer in [1, 256]",
                )));
            }
        }
        Ok(())
    }
}

/// How to train.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct TrainParams {
    /// Seed of the initial weights, crops and flips.
    pub seed: u64,
    /// Passes over the training images (one crop of each per pass).
    pub epochs: usize,
    /// Crops per optimisation step.
    pub batch_size: usize,
    /// Peak learning rate of AdamW (cosine decay to 5 % of it).
    pub learning_rate: f64,
    /// Side of the square crops, cells (a multiple of 4; 0 for whole images).
    pub crop: usize,
    /// Share of crops placed so that they contain the hole.
    pub positive_fraction: f64,
    /// Weight of hole cells in the loss (they are a small share of the image).
    pub pos_weight: f64,
    /// Stop after this many steps (0: no limit); for quick tests.
    pub max_steps: usize,
    /// The network's widths.
    pub arch: Arch,
}

impl Default for TrainParams {
    fn default() -> Self {
        Self {
            seed: 1,
            epochs: 12,
            batch_size: 8,
            learning_rate: 4e-3,
            crop: 48,
            positive_fraction: 0.6,
            pos_weight: 3.0,
            max_steps: 0,
            arch: Arch::default(),
        }
    }
}

impl TrainParams {
    /// Checks every field.
    pub fn validate(&self) -> Result<(), VisionError> {
        if !(1..=100_000).contains(&self.epochs) {
            return Err(VisionError::from(InvalidParameter::new(
                "train.epochs",
                self.epochs.to_string(),
                "an integer in [1, 100000]",
            )));
        }
        if !(1..=1024).contains(&self.batch_size) {
            return Err(VisionError::from(InvalidParameter::new(
                "train.batch_size",
                self.batch_size.to_string(),
                "an integer in [1, 1024]",
            )));
        }
        positive("train.learning_rate", self.learning_rate)?;
        if !self.crop.is_multiple_of(4) || self.crop > 4096 {
            return Err(VisionError::from(InvalidParameter::new(
                "train.crop",
                self.crop.to_string(),
                "0 or a multiple of 4 up to 4096",
            )));
        }
        in_range(
            "train.positive_fraction",
            self.positive_fraction,
            0.0,
            1.0,
            "in [0, 1]",
        )?;
        positive("train.pos_weight", self.pos_weight)?;
        self.arch.validate()
    }
}

/// Where training is, for a progress display.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TrainProgress {
    /// Steps done.
    pub step: usize,
    /// Steps in all.
    pub steps: usize,
    /// Loss of the last step.
    pub loss: f64,
    /// Exponential moving average of the loss.
    pub loss_avg: f64,
}

/// What a training run did.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct TrainSummary {
    /// The parameters.
    pub params: TrainParams,
    /// Training images.
    pub images: usize,
    /// Optimisation steps.
    pub steps: usize,
    /// Moving average of the loss over the first steps.
    pub first_loss: f64,
    /// Moving average of the loss at the end.
    pub final_loss: f64,
}

#[derive(Debug, Serialize, Deserialize)]
struct Header {
    schema_version: u32,
    format: String,
    arch: Arch,
    input_channels: usize,
    input_scale: usize,
    tensors: Vec<(String, Vec<usize>)>,
    train: Option<TrainSummary>,
}

/// A trained segmenter (weights on the CPU).
#[derive(Debug, Clone)]
pub struct Segmenter {
    arch: Arch,
    /// The tensors' values in [`Arch`]'s file order, each row-major in its shape.
    weights: Vec<Vec<f32>>,
    /// How it was trained (`None` if unknown).
    pub summary: Option<TrainSummary>,
}

fn init_weights(arch: &Arch, rng: &mut ChaCha8Rng) -> Vec<Vec<f32>> {
    let mut out = Vec::new();
    for (name, shape) in arch.shapes() {
        let n: usize = shape.iter().product();
        let data: Vec<f32> = if name.ends_with("weight") {
            let fan_in: usize = shape[1..].iter().product();
            let std = (2.0 / fan_in as f64).sqrt();
            (0..n)
                .map(|_| {
                    let z: f64 = StandardNormal.sample(rng);
                    (z * std) as f32
                })
                .collect()
        } else if name == "out.bias" {
            // Holes are rare: start near a probability of 2 %.
            vec![-4.0; n]
        } else {
            vec![0.0; n]
        };
        out.push(data);
    }
    out
}

/// A crop of a sample (channels, then target), flipped as asked.
#[allow(clippy::too_many_arguments)]
fn crop_into(
    s: &TrainSample,
    x0: usize,
    y0: usize,
    size_w: usize,
    size_h: usize,
    flip: (bool, bool),
    input: &mut Vec<f32>,
    target: &mut Vec<f32>,
) {
    let w = s.input.width;
    let cells = w * s.input.height;
    let src = |x: usize, y: usize| -> usize {
        let xs = if flip.0 { x0 + size_w - 1 - x } else { x0 + x };
        let ys = if flip.1 { y0 + size_h - 1 - y } else { y0 + y };
        ys * w + xs
    };
    for c in 0..CHANNELS {
        for y in 0..size_h {
            for x in 0..size_w {
                input.push(s.input.data[c * cells + src(x, y)]);
            }
        }
    }
    for y in 0..size_h {
        for x in 0..size_w {
            target.push(s.target[src(x, y)]);
        }
    }
}

/// Trains a segmenter on `samples` (all of the same size). `progress` is called after every step.
pub fn train(
    samples: &[TrainSample],
    params: &TrainParams,
    progress: &mut dyn FnMut(&TrainProgress),
) -> Result<Segmenter, VisionError> {
    params.validate()?;
    let Some(first) = samples.first() else {
        return Err(VisionError::Model("no training images".into()));
    };
    let (w, h) = (first.input.width, first.input.height);
    for s in samples {
        if s.input.width != w
            || s.input.height != h
            || s.input.data.len() != CHANNELS * w * h
            || s.target.len() != w * h
        {
            return Err(VisionError::ImageSize(format!(
                "training images must all have the same size ({}x{} cells, the first one's)",
                w, h
            )));
        }
    }
    let (cw, ch) = if params.crop == 0 {
        (w, h)
    } else {
        (params.crop.min(w), params.crop.min(h))
    };
    if cw % 4 != 0 || ch % 4 != 0 {
        return Err(VisionError::ImageSize(format!(
            "crops of {cw}x{ch} cells: need multiples of 4"
        )));
    }
    let mut rng = ChaCha8Rng::seed_from_u64(params.seed);
    let mut weights = init_weights(&params.arch, &mut rng);
    let mut opt = AdamW::new(&weights, 1e-4);
    let per_epoch = samples.len().div_ceil(params.batch_size);
    let mut steps = per_epoch * params.epochs;
    if params.max_steps > 0 {
        steps = steps.min(params.max_steps);
    }
    // Cells with hole, per sample, for positive crops.
    let positives: Vec<Vec<usize>> = samples
        .iter()
        .map(|s| {
            s.target
                .iter()
                .enumerate()
                .filter_map(|(i, t)| (*t >= 0.5).then_some(i))
                .collect()
        })
        .collect();
    let mut order: Vec<usize> = (0..samples.len()).collect();
    let (mut avg, mut first_loss) = (f64::NAN, f64::NAN);
    let mut step = 0;
    'epochs: for _ in 0..params.epochs {
        // Fisher-Yates with the run's generator.
        for i in (1..order.len()).rev() {
            let j = rng.random_range(0..=i);
            order.swap(i, j);
        }
        for batch in order.chunks(params.batch_size) {
            if step >= steps {
                break 'epochs;
            }
            let mut input = Vec::with_capacity(batch.len() * CHANNELS * cw * ch);
            let mut target = Vec::with_capacity(batch.len() * cw * ch);
            for &i in batch {
                let pos = &positives[i];
                let (x0, y0) = if !pos.is_empty() && rng.random_bool(params.positive_fraction) {
                    let c = pos[rng.random_range(0..pos.len())];
                    let (cx, cy) = (c % w, c / w);
                    let lo_x = (cx + 3).saturating_sub(cw).min(w - cw);
                    let hi_x = cx.saturating_sub(3).min(w - cw).max(lo_x);
                    let lo_y = (cy + 3).saturating_sub(ch).min(h - ch);
                    let hi_y = cy.saturating_sub(3).min(h - ch).max(lo_y);
                    (rng.random_range(lo_x..=hi_x), rng.random_range(lo_y..=hi_y))
                } else {
                    (rng.random_range(0..=w - cw), rng.random_range(0..=h - ch))
                };
                let flip = (rng.random_bool(0.5), rng.random_bool(0.5));
                crop_into(&samples[i], x0, y0, cw, ch, flip, &mut input, &mut target);
            }
            let n = batch.len();
            let (arch, wt) = (&params.arch, &weights);
            let count = n * ch * cw;
            // Each crop's loss and gradients on their own (on any thread), then summed in the
            // batch's order: the same model whatever the number of threads.
            let per_crop: Vec<(f64, Vec<Vec<f32>>)> = (0..n)
                .into_par_iter()
                .map(|k| {
                    let x = &input[k * CHANNELS * cw * ch..(k + 1) * CHANNELS * cw * ch];
                    let y = &target[k * cw * ch..(k + 1) * cw * ch];
                    let f = net::forward(arch, wt, x, ch, cw);
                    let (l, g) = net::loss_and_grad(&f.logits, y, params.pos_weight, count);
                    (l, net::backward(arch, wt, &f, &g))
                })
                .collect();
            let mut total = 0.0;
            let mut grads: Vec<Vec<f32>> = weights.iter().map(|t| vec![0.0; t.len()]).collect();
            for (l, g) in &per_crop {
                total += l;
                for (a, b) in grads.iter_mut().zip(g) {
                    for (x, y) in a.iter_mut().zip(b) {
                        *x += *y;
                    }
                }
            }
            let lr = params.learning_rate
                * (0.05
                    + 0.95
                        * 0.5
                        * (1.0 + (std::f64::consts::PI * step as f64 / steps as f64).cos()));
            opt.step(&mut weights, &grads, lr);
            let lv = total / count as f64;
            avg = if avg.is_nan() {
                lv
            } else {
                0.95 * avg + 0.05 * lv
            };
            step += 1;
            if step == 10.min(steps) {
                first_loss = avg;
            }
            progress(&TrainProgress {
                step,
                steps,
                loss: lv,
                loss_avg: avg,
            });
        }
    }
    Ok(Segmenter {
        arch: params.arch,
        weights,
        summary: Some(TrainSummary {
            params: *params,
            images: samples.len(),
            steps: step,
            first_loss,
            final_loss: avg,
        }),
    })
}

impl Segmenter {
    /// The network's widths.
    pub fn arch(&self) -> Arch {
        self.arch
    }

    /// Per-cell probability of "hole" for `input`, row-major `height * width`.
    pub fn probabilities(&self, input: &NetInput) -> Result<Vec<f32>, VisionError> {
        let (w, h) = (input.width, input.height);
        if w % 4 != 0 || h % 4 != 0 || input.data.len() != CHANNELS * w * h {
            return Err(VisionError::ImageSize(format!(
                "network input of {w}x{h} cells with {} values: needs multiples of 4 and {CHANNELS} channels",
                input.data.len()
            )));
        }
        let f = net::forward(&self.arch, &self.weights, &input.data, h, w);
        Ok(f.logits.iter().map(|x| 1.0 / ((-x).exp() + 1.0)).collect())
    }

    /// Mean loss of the network on `samples` (whole images), as in training.
    pub fn loss(&self, samples: &[TrainSample], pos_weight: f64) -> Result<f64, VisionError> {
        let mut total = 0.0;
        for s in samples {
            let (w, h) = (s.input.width, s.input.height);
            let f = net::forward(&self.arch, &self.weights, &s.input.data, h, w);
            let (l, _) = net::loss_and_grad(&f.logits, &s.target, pos_weight, h * w);
            total += l / (h * w) as f64;
        }
        Ok(total / samples.len().max(1) as f64)
    }

    /// The model file's bytes.
    pub fn to_bytes(&self) -> Result<Vec<u8>, VisionError> {
        let header = Header {
            schema_version: MODEL_SCHEMA_VERSION,
            format: "pih-vision segmenter".into(),
            arch: self.arch,
            input_channels: CHANNELS,
            input_scale: super::features::SCALE,
            tensors: self
                .arch
                .shapes()
                .into_iter()
                .map(|(n, s)| (n.to_string(), s))
                .collect(),
            train: self.summary,
        };
        let json = serde_json::to_vec(&header).map_err(|e| VisionError::Model(e.to_string()))?;
        let mut out = Vec::new();
        out.extend_from_slice(MAGIC);
        out.extend_from_slice(&(json.len() as u32).to_le_bytes());
        out.extend_from_slice(&json);
        for v in self.weights.iter().flatten() {
            out.extend_from_slice(&v.to_le_bytes());
        }
        Ok(out)
    }

    /// Reads a model from its bytes.
    pub fn from_bytes(bytes: &[u8]) -> Result<Self, VisionError> {
        let bad = |m: &str| VisionError::Model(format!("not a pih-vision segmenter model: {m}"));
        if bytes.len() < 12 || &bytes[..8] != MAGIC {
            return Err(bad("it does not start with PIHVSEG"));
        }
        let len = u32::from_le_bytes([bytes[8], bytes[9], bytes[10], bytes[11]]) as usize;
        let body = bytes
            .get(12..12 + len)
            .ok_or_else(|| bad("truncated header"))?;
        let value: serde_json::Value =
            serde_json::from_slice(body).map_err(|e| bad(&format!("header: {e}")))?;
        let version = value
            .get("schema_version")
            .and_then(serde_json::Value::as_u64);
        if version != Some(u64::from(MODEL_SCHEMA_VERSION)) {
            return Err(VisionError::Model(format!(
                "model schema_version {}: this program reads version {MODEL_SCHEMA_VERSION}",
                version.map_or("missing".to_string(), |v| v.to_string())
            )));
        }
        let header: Header =
            serde_json::from_value(value).map_err(|e| bad(&format!("header: {e}")))?;
        header.arch.validate()?;
        if header.input_channels != CHANNELS || header.input_scale != super::features::SCALE {
            return Err(bad("input channels or scale differ from this program's"));
        }
        let expected = header.arch.shapes();
        if header.tensors.len() != expected.len()
            || header
                .tensors
                .iter()
                .zip(&expected)
                .any(|((n, s), (en, es))| n != en || s != es)
        {
            return Err(bad("tensor list does not match its architecture"));
        }
        let mut at = 12 + len;
        let mut weights = Vec::new();
        for (_, shape) in &expected {
            let n: usize = shape.iter().product();
            let raw = bytes
                .get(at..at + 4 * n)
                .ok_or_else(|| bad("truncated weights"))?;
            let data: Vec<f32> = raw
                .chunks_exact(4)
                .map(|b| f32::from_le_bytes([b[0], b[1], b[2], b[3]]))
                .collect();
            if data.iter().any(|v| !v.is_finite()) {
                return Err(bad("non-finite weight"));
            }
            weights.push(data);
            at += 4 * n;
        }
        if at != bytes.len() {
            return Err(bad("trailing bytes after the weights"));
        }
        Ok(Self {
            arch: header.arch,
            weights,
            summary: header.train,
        })
    }

    /// Reads a model file.
    pub fn load(path: &Path) -> Result<Self, VisionError> {
        let bytes = std::fs::read(path).map_err(|source| VisionError::Io {
            path: path.to_path_buf(),
            source,
        })?;
        Self::from_bytes(&bytes).map_err(|e| VisionError::Format {
            path: path.to_path_buf(),
            message: e.to_string(),
        })
    }

    /// Writes the model file atomically (a synced temporary file beside it, renamed into place).
    pub fn save(&self, path: &Path) -> Result<(), VisionError> {
        let bytes = self.to_bytes()?;
        pih_core::files::write_bytes(path, &bytes)?;
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::dataset::{GenerateParams, generate};
    use crate::perception::features::training_sample;

    #[test]
    fn a_saved_model_loads_back_with_the_same_bytes_and_leaves_no_temporary_file() {
        let g = generate(&GenerateParams::default(), 0).unwrap();
        let data = [training_sample(&g.frame, &g.annotation).unwrap()];
        let params = TrainParams {
            max_steps: 1,
            crop: 32,
            arch: Arch {
                c1: 4,
                c2: 4,
                c3: 4,
            },
            ..Default::default()
        };
        let seg = train(&data, &params, &mut |_| {}).unwrap();
        let dir = std::env::temp_dir().join(format!("pih-vision-save-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("seg.bin");
        seg.save(&path).unwrap();
        let back = Segmenter::load(&path).unwrap();
        assert_eq!(back.to_bytes().unwrap(), seg.to_bytes().unwrap());
        assert_eq!(std::fs::read_dir(&dir).unwrap().count(), 1);
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
