//! The simulated RGB-D camera: ray casting of the scene's geometry into a colour image and a
//! registered depth image, with a stereo camera's noise and dropouts.
//!
//! Colour: one ray per pixel, and 3×3 rays where a pixel's neighbours show another surface or
//! another brightness (so edges fall between pixels as they do on a real sensor), each shaded with a point light (Lambert and Blinn-Phong, with a
//! shadow ray) and an ambient term scaled by the share of the sky a point sees (dark inside
//! holes); then auto-exposure, gamma 2.2, noise and 8-bit quantisation.
//!
//! Depth: the ray through the pixel's centre. A point that the stereo partner camera (one
//! baseline to the right) cannot see has no depth (inside holes, beside tall objects), as have,
//! at random, pixels at depth discontinuities, dark pixels, points deep in a cavity and any pixel; the rest get Gaussian
//! noise whose standard deviation grows with the square of the depth.

use nalgebra::Vector3;
use rand::Rng;
use rand_distr::{Bernoulli, Distribution, StandardNormal};
use rayon::prelude::*;

use super::gamma::{Gamma, encode};
use super::optics::Camera;
use super::raycast::{Hit, PreparedScene};
use super::scene::Scene;
use crate::image::{Frame, RgbImage};

/// One pixel before noise: linear radiance, depth (0: nothing hit or unseen by the partner),
/// the surface hit, and whether the point lies deep in a cavity.
#[derive(Debug, Clone, Copy, Default)]
struct Raw {
    rgb: [f32; 3],
    depth: f32,
    id: u32,
    cavity: bool,
}

/// Subsample offsets of an edge pixel (3×3, box filter).
const SUBSAMPLES: [f64; 3] = [-1.0 / 3.0, 0.0, 1.0 / 3.0];

// A pixel's chain (`trace_pixel` → `radiance` → `shade` → the shadow tests of
// `PreparedScene::occluded`) is inlined whole into the two pixel loops. Left to itself the
// compiler keeps `radiance` and the shadow test as calls: 4 % more instructions a frame
// (callgrind) and 3–8 % more time. Inlining only part of the chain counts more than none.
#[inline(always)]
fn shade(
    scene: &PreparedScene,
    hit: &Hit,
    p: &Vector3<f64>,
    eye: &Vector3<f64>,
    d_ref: f64,
) -> [f64; 3] {
    let light = &scene.scene().light;
    let lp = Vector3::from(light.position_m);
    let lv = lp - p;
    let dist = lv.norm();
    let l = lv / dist;
    let cos = hit.n.dot(&l);
    let falloff = (d_ref / dist).powi(2);
    let (direct, spec) = if cos > 0.0 && !scene.occluded_to_light(p, &hit.n) {
        let v = (eye - p).normalize();
        let h = (l + v).normalize();
        let s = hit.specular * power(hit.n.dot(&h).max(0.0), hit.shininess);
        (cos * falloff, s * falloff)
    } else {
        (0.0, 0.0)
    };
    let k = light.ambient * hit.sky + (1.0 - light.ambient) * direct;
    [0, 1, 2].map(|c| (hit.albedo[c] * k + spec) * light.color[c])
}

/// x^e for x in [0, 1]: by squarings where e is a whole number up to 64 (the table's and the
/// plastics' exponents; libm's `pow` cost 125 instructions a call, most pixels one), else libm's.
/// The two differ by a few ulps, far below what the f32 radiance keeps.
fn power(x: f64, e: f64) -> f64 {
    // Whole by the cast's round trip (`f64::fract` would be a libm call on the baseline).
    let whole = e as i32;
    if f64::from(whole) == e && (0..=64).contains(&whole) {
        x.powi(whole)
    } else {
        x.powf(e)
    }
}

/// Radiance along the ray through image point (u, v), and the hit.
#[inline(always)]
fn radiance(
    camera: &Camera,
    scene: &PreparedScene,
    u: f64,
    v: f64,
    d_ref: f64,
) -> ([f64; 3], Option<(Hit, Vector3<f64>)>) {
    let eye = camera.position().coords;
    let (ray, hit) = scene.cast_pixel(u, v, 100.0);
    match hit {
        Some(hit) => {
            let p = ray.o + ray.d * hit.t;
            (shade(scene, &hit, &p, &eye, d_ref), Some((hit, p)))
        }
        None => ([0.0; 3], None),
    }
}

#[inline(always)]
fn trace_pixel(
    camera: &Camera,
    scene: &PreparedScene,
    u: f64,
    v: f64,
    partner: &Vector3<f64>,
    d_ref: f64,
) -> Raw {
    let (rgb, hit) = radiance(camera, scene, u, v, d_ref);
    let (depth, id, cavity) = match hit {
        Some((hit, p)) => {
            let seen = hit.n.dot(&(partner - p)) > 0.0 && !scene.occluded_to_partner(&p, &hit.n);
            let z = if seen {
                camera.to_camera(&nalgebra::Point3::from(p)).z as f32
            } else {
                0.0
            };
            (z, hit.id, hit.sky < 0.5)
        }
        None => (0.0, u32::MAX, false),
    };
    Raw {
        rgb: rgb.map(|c| c as f32),
        depth,
        id,
        cavity,
    }
}

/// Which pixels sit on an edge: a 4-neighbour shows another surface or a clearly different
/// radiance. The test of a pair of neighbours is symmetric (bit for bit: a − b = −(b − a) and
/// a + b = b + a), so each pair is tested once and marks both.
fn edges(raw: &[Raw], w: usize, h: usize) -> Vec<bool> {
    let lum: Vec<f32> = raw.iter().map(|q| q.rgb[0] + q.rgb[1] + q.rgb[2]).collect();
    let differs = |i: usize, j: usize| {
        raw[j].id != raw[i].id || (lum[j] - lum[i]).abs() > 0.03 * (lum[j] + lum[i]).max(0.05)
    };
    let mut edge = vec![false; w * h];
    for v in 0..h {
        for u in 0..w {
            let i = v * w + u;
            if u + 1 < w && differs(i, i + 1) {
                edge[i] = true;
                edge[i + 1] = true;
            }
            if v + 1 < h && differs(i, i + w) {
                edge[i] = true;
                edge[i + w] = true;
            }
        }
    }
    edge
}

/// Renders `scene` as `camera` sees it, with the camera's noise drawn from `rng`.
///
/// The same scene, camera and generator state give the same frame, for any number of threads
/// (rows are ray-cast in parallel; all random draws happen afterwards, in pixel order).
pub fn render<R: Rng + ?Sized>(camera: &Camera, scene: &Scene, rng: &mut R) -> Frame {
    let k = *camera.intrinsics();
    let (w, h) = (k.width as usize, k.height as usize);
    let noise = camera.params.noise;
    let partner =
        camera.position().coords + camera.rotation() * Vector3::new(noise.baseline_m, 0.0, 0.0);
    // The light's fall-off is referenced to its height above the fixture's top plane (z = 0 of
    // W), which a cell knows without knowing where the hole is.
    let d_ref = scene.light.position_m[2].max(1e-3);
    let scene = &PreparedScene::new(scene, camera, partner);
    let mut raw = vec![Raw::default(); w * h];
    raw.par_chunks_mut(w).enumerate().for_each(|(v, row)| {
        for (u, px) in row.iter_mut().enumerate() {
            *px = trace_pixel(camera, scene, u as f64, v as f64, &partner, d_ref);
        }
    });
    // Edge pixels (other surface or contrast beside them) average 3×3 rays instead of one, in
    // place: a subsample casts its own ray and reads no other pixel.
    let edge = edges(&raw, w, h);
    raw.par_chunks_mut(w).enumerate().for_each(|(v, row)| {
        let marks = &edge[v * w..(v + 1) * w];
        for (u, (px, _)) in row
            .iter_mut()
            .zip(marks)
            .enumerate()
            .filter(|(_, (_, e))| **e)
        {
            let mut acc = [0.0f64; 3];
            for dv in SUBSAMPLES {
                for du in SUBSAMPLES {
                    let (c, _) = radiance(camera, scene, u as f64 + du, v as f64 + dv, d_ref);
                    for k in 0..3 {
                        acc[k] += c[k] / 9.0;
                    }
                }
            }
            px.rgb = acc.map(|c| c as f32);
        }
    });

    // Auto-exposure: the mean luminance maps to about 0.3 before gamma.
    let mean: f64 = raw
        .iter()
        .map(|p| f64::from(0.299 * p.rgb[0] + 0.587 * p.rgb[1] + 0.114 * p.rgb[2]))
        .sum::<f64>()
        / (w * h) as f64;
    let exposure = (0.3 / mean.max(1e-6)).clamp(0.2, 20.0);
    let mut color = RgbImage::new(k.width, k.height);
    let gamma = Gamma::new();
    for (px, out) in raw.iter().zip(color.data.chunks_exact_mut(3)) {
        for (c, o) in out.iter_mut().enumerate() {
            let lin = (f64::from(px.rgb[c]) * exposure).clamp(0.0, 1.0);
            let n: f64 = StandardNormal.sample(rng);
            *o = encode(&gamma, lin, n * noise.color_noise);
        }
    }

    // Depth: discontinuities on the clean map, then noise and dropouts in pixel order. The
    // dropouts' distributions are built once: `random_bool` would build the same one at every
    // draw (and panic where `CameraParams::validate` would have refused the probability).
    let dropout = |p: f64| {
        Bernoulli::new(p)
            .unwrap_or_else(|_| panic!("a dropout probability of {p} is not in [0, 1]"))
    };
    let (drop_at_edge, drop_if_dark) = (dropout(noise.edge_dropout), dropout(noise.dark_dropout));
    let (drop_anywhere, drop_in_cavity) =
        (dropout(noise.random_dropout), dropout(noise.cavity_dropout));
    let clean: Vec<f32> = raw.iter().map(|p| p.depth).collect();
    let jump = noise.edge_jump_m as f32;
    let mut depth = clean.clone();
    for v in 0..h {
        for u in 0..w {
            let i = v * w + u;
            let z = clean[i];
            let far = |j: usize| clean[j] <= 0.0 || (clean[j] - z).abs() > jump;
            let edge = z > 0.0
                && ((u + 1 < w && far(i + 1))
                    || (u > 0 && far(i - 1))
                    || (v + 1 < h && far(i + w))
                    || (v > 0 && far(i - w)));
            let gray = {
                let c = &color.data[i * 3..i * 3 + 3];
                0.299 * f64::from(c[0]) + 0.587 * f64::from(c[1]) + 0.114 * f64::from(c[2])
            };
            let n: f64 = StandardNormal.sample(rng);
            let drop_edge = edge && drop_at_edge.sample(rng);
            let drop_dark = gray < 30.0 && drop_if_dark.sample(rng);
            let drop_any = drop_anywhere.sample(rng);
            let drop_cavity = raw[i].cavity && drop_in_cavity.sample(rng);
            let zf = f64::from(z);
            if z <= 0.0
                || drop_edge
                || drop_dark
                || drop_any
                || drop_cavity
                || zf < noise.min_depth_m
                || zf > noise.max_depth_m
            {
                depth[i] = 0.0;
            } else {
                depth[i] = (zf + n * noise.sigma(zf)) as f32;
            }
        }
    }
    Frame {
        color,
        depth_m: depth,
        camera: camera.params,
    }
}
