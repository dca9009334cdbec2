//! The simulated RGB-D camera: ray casting of the scene's geometry into a colour image and a
//! registered depth image, with a stereo camera's noise and dropouts.
//!
//! Colour: one ray per pixel, and 3×3 rays where a pixel's neighbours show another surface or
//! another brightness (so edges fall between pixels as they do on a real sensor), each shaded
//! with a point light (Lambert and Blinn-Phong, with a shadow ray) and an ambient term scaled by
//! the share of the sky a point sees (dark inside holes); then auto-exposure, gamma 2.2, noise
//! and 8-bit quantisation.
//!
//! Where the processor has AVX2, four neighbouring pixels that see only the table (or only the
//! fixture's top), with nothing but the fixture that may stand between their points and the light
//! or the stereo partner, are cast and shaded together in AVX registers, lane by lane the
//! operations of one pixel: the same frame, byte for byte.
//!
//! Depth: the ray through the pixel's centre. A point that the stereo partner camera (one
//! baseline to the right) cannot see has no depth (inside holes, beside tall objects), as have,
//! at random, pixels at depth discontinuities, dark pixels, points deep in a cavity and any pixel; the rest get Gaussian
//! noise whose standard deviation grows with the square of the depth.

use nalgebra::Vector3;
use rand::Rng;
use rand_distr::{Bernoulli, Distribution, StandardNormal};
use rayon::prelude::*;

use super::gamma::{Gamma, encode_all};
use super::optics::Camera;
#[cfg(target_arch = "x86_64")]
use super::raycast::unit;
use super::raycast::{Hit, PreparedScene};
use super::scene::Scene;
use crate::image::{Frame, RgbImage};
#[cfg(target_arch = "x86_64")]
use pih_sim::lanes::{Avx2, F4, V4};

/// One pixel before noise: linear radiance, depth (0: nothing hit or unseen by the partner),
/// the surface hit, and whether the point lies deep in a cavity.
#[derive(Debug, Clone, Copy, Default)]
struct Raw {
    /// R, G, B along the pixel's own ray, which an edge pixel's supersampling takes for its
    /// centre subsample and then replaces with the 3×3 mean.
    radiance: [f64; 3],
    depth: f32,
    id: u32,
    cavity: bool,
}

impl Raw {
    /// The radiance the rest of the pipeline works with, in single precision.
    fn rgb(&self) -> [f32; 3] {
        self.radiance.map(|c| c as f32)
    }
}

/// Pixels whose colour noise is drawn before their bytes are encoded.
const BLOCK: usize = 256;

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
        radiance: rgb,
        depth,
        id,
        cavity,
    }
}

/// One row `v` of primary rays: four pixels at a time where the processor has AVX2 and the four
/// see only one flat face (the table, the fixture's top or a cylinder's top), one at a time
/// elsewhere. Either way the same bits.
fn trace_row(
    camera: &Camera,
    scene: &PreparedScene,
    v: usize,
    row: &mut [Raw],
    partner: &Vector3<f64>,
    d_ref: f64,
    wide: bool,
) {
    #[cfg(not(target_arch = "x86_64"))]
    let _ = wide;
    #[cfg(target_arch = "x86_64")]
    if let Some(avx2) = Avx2::detect().filter(|_| wide) {
        // SAFETY: `Avx2::detect` found AVX2 on this processor.
        return unsafe { trace_row_avx2(avx2, camera, scene, v, row, partner, d_ref) };
    }
    for (u, px) in row.iter_mut().enumerate() {
        *px = trace_pixel(camera, scene, u as f64, v as f64, partner, d_ref);
    }
}

/// [`trace_row`] compiled for AVX2, with the pixels of flat faces four at a time.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
fn trace_row_avx2(
    avx2: Avx2,
    camera: &Camera,
    scene: &PreparedScene,
    v: usize,
    row: &mut [Raw],
    partner: &Vector3<f64>,
    d_ref: f64,
) {
    for (c, pixels) in row.chunks_mut(4).enumerate() {
        let u: [f64; 4] = std::array::from_fn(|l| (4 * c + l) as f64);
        let four = match pixels.len() {
            4 => flat_pixels::<true>(avx2, camera, scene, u, v as f64, partner, d_ref),
            _ => None,
        };
        match four {
            Some(raw) => pixels.copy_from_slice(&raw),
            None => {
                for (px, &u) in pixels.iter_mut().zip(&u) {
                    *px = trace_pixel(camera, scene, u, v as f64, partner, d_ref);
                }
            }
        }
    }
}

/// [`trace_pixel`] of four pixels (u[l], v) that see one flat face (the table, the fixture's top
/// or a cylinder's top) and nothing else, and whose shadow tests toward the light and the stereo
/// partner the lanes decide, lane by lane its operations in its order (the face's normal
/// is +z); `None` for any other four, which take the scalar path. Without `DEPTH` only the
/// radiance is worked out (the depth is left 0, and the partner's shadow test is not run).
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
#[inline]
fn flat_pixels<const DEPTH: bool>(
    avx2: Avx2,
    camera: &Camera,
    scene: &PreparedScene,
    u: [f64; 4],
    v: f64,
    partner: &Vector3<f64>,
    d_ref: f64,
) -> Option<[Raw; 4]> {
    let s = scene.scene();
    let hit = scene.flat_lanes(avx2, u, v, 100.0)?;
    let material = hit.material;
    let p = &hit.p;
    let dark = scene.occluded_to_light_lanes(p)?;
    let (zero, one) = (avx2.splat(0.0), avx2.splat(1.0));
    // n · a for the face's normal n = (0, 0, 1), as the scalar dot product sums it.
    let up = |a: &V4| zero * a.x + zero * a.y + one * a.z;
    let to = |q: [f64; 3]| V4 {
        x: avx2.splat(q[0]) - p.x,
        y: avx2.splat(q[1]) - p.y,
        z: avx2.splat(q[2]) - p.z,
    };

    let light = &s.light;
    let lv = to(light.position_m);
    let dist = (lv.x * lv.x + lv.y * lv.y + lv.z * lv.z).sqrt();
    let l = V4 {
        x: lv.x / dist,
        y: lv.y / dist,
        z: lv.z / dist,
    };
    let cos = up(&l);
    let near = avx2.splat(d_ref) / dist;
    let falloff = near * near;
    let eye = camera.position().coords;
    let view = unit(&to([eye.x, eye.y, eye.z]));
    let half = unit(&V4 {
        x: l.x + view.x,
        y: l.y + view.y,
        z: l.z + view.z,
    });
    // f64::max(x, 0): 0 for a negative or NaN x.
    let facing = up(&half);
    let facing = F4::select(facing.ge(zero), facing, zero);
    let highlight = power_lanes(facing, material.shininess) * material.specular;
    let lit = cos.gt(zero).and(!avx2.mask(dark));
    let direct = F4::select(lit, cos * falloff, zero);
    let spec = F4::select(lit, highlight * falloff, zero);
    // A flat face's hits see the whole sky.
    let k = avx2.splat(light.ambient * 1.0) + direct * (1.0 - light.ambient);
    let rgb: [[f64; 4]; 3] =
        std::array::from_fn(|c| ((hit.albedo[c] * k + spec) * light.color[c]).to_array());

    if !DEPTH {
        return Some(std::array::from_fn(|l| Raw {
            radiance: [rgb[0][l], rgb[1][l], rgb[2][l]],
            id: hit.id,
            ..Raw::default()
        }));
    }
    let hidden = scene.occluded_to_partner_lanes(p)?;
    let seen = up(&to([partner.x, partner.y, partner.z])).gt(zero).bits() & !hidden;
    let pos = camera.position().coords;
    let rel = V4 {
        x: p.x - pos.x,
        y: p.y - pos.y,
        z: p.z - pos.z,
    };
    let z = V4::transformed(&camera.rotation().transpose(), &rel)
        .z
        .to_array();
    Some(std::array::from_fn(|l| Raw {
        radiance: [rgb[0][l], rgb[1][l], rgb[2][l]],
        depth: if seen & (1 << l) != 0 {
            z[l] as f32
        } else {
            0.0
        },
        id: hit.id,
        cavity: false,
    }))
}

/// [`power`] lane by lane: the squarings in the lanes, libm's `powf` one lane at a time.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
#[inline]
fn power_lanes(x: F4, e: f64) -> F4 {
    let whole = e as i32;
    if f64::from(whole) == e && (0..=64).contains(&whole) {
        powi_lanes(x, whole)
    } else {
        x.avx2().lanes(x.to_array().map(|x| x.powf(e)))
    }
}

/// `x.powi(n)` lane by lane, as the compiler's runtime library computes it (squarings, the odd
/// bits' factors multiplied in from the lowest).
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
#[inline]
fn powi_lanes(x: F4, n: i32) -> F4 {
    let (mut x, mut bits, mut product) = (x, n.unsigned_abs(), x.splat(1.0));
    loop {
        if bits & 1 != 0 {
            product = product * x;
        }
        bits >>= 1;
        if bits == 0 {
            break;
        }
        x = x * x;
    }
    if n < 0 { 1.0 / product } else { product }
}

/// The edge pixels (`marks`) of row `v`, each set to the mean of its 3×3 subsamples' radiance:
/// its own ray at the centre and eight more, added in the same order for every pixel. Where the
/// processor has AVX2 (and `wide`), the subsamples at one offset of four edge pixels are cast
/// together where they are likely to see one flat face: the pixel and its neighbours toward the
/// offset all see it (`ids`: the image's surface ids, row by row).
#[allow(clippy::too_many_arguments)]
fn supersample_row(
    camera: &Camera,
    scene: &PreparedScene,
    v: usize,
    row: &mut [Raw],
    marks: &[bool],
    ids: &[u32],
    partner: &Vector3<f64>,
    d_ref: f64,
    wide: bool,
) {
    let w = row.len();
    let at: Vec<usize> = (0..w).filter(|&u| marks[u]).collect();
    let mut acc = vec![[0.0f64; 3]; at.len()];
    let add = |sum: &mut [f64; 3], c: [f64; 3]| {
        for k in 0..3 {
            sum[k] += c[k] / 9.0;
        }
    };
    // The surface all four pixel centres around a subsample see, if one flat face (0 the table,
    // 1 the fixture's top): (u, v) and its neighbours a step `du`, `dv` (-1, 0 or 1) away.
    let face = |u: usize, du: isize, dv: isize| {
        let (x, y) = (u.checked_add_signed(du)?, v.checked_add_signed(dv)?);
        let id = |x: usize, y: usize| ids.get(y * w + x).filter(|_| x < w).copied();
        let here = id(u, v)?;
        let same = [id(x, v), id(u, y), id(x, y)]
            .iter()
            .all(|&i| i == Some(here));
        (same && here <= 1).then_some(here as usize)
    };
    let mut faces: [Vec<usize>; 2] = Default::default();
    let step = |d: f64| (d > 0.0) as isize - (d < 0.0) as isize;
    let v_at = v as f64;
    for dv in SUBSAMPLES {
        for du in SUBSAMPLES {
            if du == 0.0 && dv == 0.0 {
                for (sum, &u) in acc.iter_mut().zip(&at) {
                    add(sum, row[u].radiance);
                }
                continue;
            }
            let one = |u: usize| radiance(camera, scene, u as f64 + du, v_at + dv, d_ref).0;
            faces.iter_mut().for_each(Vec::clear);
            for (i, &u) in at.iter().enumerate() {
                match face(u, step(du), step(dv)).filter(|_| wide) {
                    Some(f) => faces[f].push(i),
                    None => add(&mut acc[i], one(u)),
                }
            }
            for chunk in faces.iter().flat_map(|f| f.chunks(4)) {
                let four = match chunk {
                    &[a, b, c, d] => {
                        let u = [a, b, c, d].map(|i| at[i] as f64 + du);
                        flat_subsamples(camera, scene, u, v_at + dv, partner, d_ref)
                    }
                    _ => None,
                };
                for (l, &i) in chunk.iter().enumerate() {
                    let c = four.map_or_else(|| one(at[i]), |four| four[l].radiance);
                    add(&mut acc[i], c);
                }
            }
        }
    }
    for (&u, sum) in at.iter().zip(acc) {
        row[u].radiance = sum;
    }
}

/// The radiance of [`flat_pixels`] at four image points (in the `radiance` of its pixels), where
/// the processor has AVX2.
#[inline]
fn flat_subsamples(
    camera: &Camera,
    scene: &PreparedScene,
    u: [f64; 4],
    v: f64,
    partner: &Vector3<f64>,
    d_ref: f64,
) -> Option<[Raw; 4]> {
    #[cfg(target_arch = "x86_64")]
    if let Some(avx2) = Avx2::detect() {
        // SAFETY: `Avx2::detect` found AVX2 on this processor.
        return unsafe { flat_pixels::<false>(avx2, camera, scene, u, v, partner, d_ref) };
    }
    let _ = (camera, scene, u, v, partner, d_ref);
    None
}

/// Which pixels sit on an edge (`id`: the surface id of each pixel of `raw`): a 4-neighbour shows
/// another surface or a clearly different radiance. The test of a pair of neighbours is symmetric
/// (bit for bit: a − b = −(b − a) and a + b = b + a), so each pair is tested once and marks both. Each test runs over a whole row
/// (the pairs along it, then the pairs down to the next), which the compiler can do several
/// pixels at a time.
fn edges(raw: &[Raw], id: &[u32], w: usize, h: usize) -> Vec<bool> {
    let lum: Vec<f32> = raw
        .iter()
        .map(|q| {
            let c = q.rgb();
            c[0] + c[1] + c[2]
        })
        .collect();
    // Pixel a against the pixel b after it (to its right or below it).
    let differs = |(ia, la): (&u32, &f32), (ib, lb): (&u32, &f32)| {
        (ib != ia) | ((lb - la).abs() > 0.03 * (lb + la).max(0.05))
    };
    let mut edge = vec![false; w * h];
    let mut along = vec![false; w.saturating_sub(1)];
    for v in 0..h {
        let row = v * w..(v + 1) * w;
        let (id_row, lum_row) = (&id[row.clone()], &lum[row.clone()]);
        let pixels = || id_row.iter().zip(lum_row);
        for (d, (a, b)) in along.iter_mut().zip(pixels().zip(pixels().skip(1))) {
            *d = differs(a, b);
        }
        let (this, below) = edge[v * w..].split_at_mut(w);
        if let (Some(first), Some(last)) = (along.first(), along.last()) {
            this[0] |= first;
            this[w - 1] |= last;
            for (e, (left, right)) in this[1..w - 1].iter_mut().zip(along.iter().zip(&along[1..])) {
                *e |= left | right;
            }
        }
        if v + 1 < h {
            let next = (v + 1) * w..(v + 2) * w;
            let lower = id[next.clone()].iter().zip(&lum[next]);
            for ((up, down), (a, b)) in this
                .iter_mut()
                .zip(below.iter_mut())
                .zip(pixels().zip(lower))
            {
                let d = differs(a, b);
                *up |= d;
                *down |= d;
            }
        }
    }
    edge
}

/// Which pixels of the clean depth map sit at a depth discontinuity: they have a depth, and a
/// 4-neighbour has none or one more than `jump` (m) away. Row by row, as [`edges`].
fn depth_jumps(clean: &[f32], w: usize, h: usize, jump: f32) -> Vec<bool> {
    // From depth z, does the neighbour's depth a count as far?
    let far = |z: &f32, a: &f32| (*a <= 0.0) | ((a - z).abs() > jump);
    let mut out = vec![false; w * h];
    for (v, (o, row)) in out
        .chunks_exact_mut(w)
        .zip(clean.chunks_exact(w))
        .enumerate()
    {
        for (o, (z, right)) in o.iter_mut().zip(row.iter().zip(&row[1..])) {
            *o |= far(z, right);
        }
        for (o, (z, left)) in o.iter_mut().skip(1).zip(row[1..].iter().zip(row)) {
            *o |= far(z, left);
        }
        if v + 1 < h {
            let below = &clean[(v + 1) * w..(v + 2) * w];
            for (o, (z, b)) in o.iter_mut().zip(row.iter().zip(below)) {
                *o |= far(z, b);
            }
        }
        if v > 0 {
            let above = &clean[(v - 1) * w..v * w];
            for (o, (z, a)) in o.iter_mut().zip(row.iter().zip(above)) {
                *o |= far(z, a);
            }
        }
        for (o, z) in o.iter_mut().zip(row) {
            *o &= *z > 0.0;
        }
    }
    out
}

/// Renders `scene` as `camera` sees it, with the camera's noise drawn from `rng`.
///
/// The same scene, camera and generator state give the same frame, for any number of threads
/// (rows are ray-cast in parallel; all random draws happen afterwards, in pixel order).
pub fn render<R: Rng + ?Sized>(camera: &Camera, scene: &Scene, rng: &mut R) -> Frame {
    render_with(camera, scene, rng, true)
}

/// [`render`], with the flat faces' pixels four at a time where `wide` (and the processor has AVX2),
/// else one at a time: the same frame either way.
fn render_with<R: Rng + ?Sized>(camera: &Camera, scene: &Scene, rng: &mut R, wide: bool) -> Frame {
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
    raw.par_chunks_mut(w)
        .enumerate()
        .for_each(|(v, row)| trace_row(camera, scene, v, row, &partner, d_ref, wide));
    // Edge pixels (other surface or contrast beside them) average 3×3 rays instead of one, in
    // place: a subsample casts its own ray and reads no other pixel; the centre one's ray is the
    // pixel's own, already cast.
    let ids: Vec<u32> = raw.iter().map(|q| q.id).collect();
    let edge = edges(&raw, &ids, w, h);
    raw.par_chunks_mut(w).enumerate().for_each(|(v, row)| {
        let marks = &edge[v * w..(v + 1) * w];
        supersample_row(camera, scene, v, row, marks, &ids, &partner, d_ref, wide);
    });

    // Auto-exposure: the mean luminance maps to about 0.3 before gamma.
    let mean: f64 = raw
        .iter()
        .map(|p| {
            let c = p.rgb();
            f64::from(0.299 * c[0] + 0.587 * c[1] + 0.114 * c[2])
        })
        .sum::<f64>()
        / (w * h) as f64;
    let exposure = (0.3 / mean.max(1e-6)).clamp(0.2, 20.0);
    let mut color = RgbImage::new(k.width, k.height);
    let gamma = Gamma::new();
    // The draws in pixel order, a block of pixels at a time; then the block's bytes, four at a
    // time where the processor allows.
    let (mut lin, mut shake) = ([0.0; 3 * BLOCK], [0.0; 3 * BLOCK]);
    for (pixels, out) in raw.chunks(BLOCK).zip(color.data.chunks_mut(3 * BLOCK)) {
        let values = lin.chunks_exact_mut(3).zip(shake.chunks_exact_mut(3));
        for (px, (lin, shake)) in pixels.iter().zip(values) {
            let rgb = px.rgb();
            for c in 0..3 {
                lin[c] = (f64::from(rgb[c]) * exposure).clamp(0.0, 1.0);
                let n: f64 = StandardNormal.sample(rng);
                shake[c] = n * noise.color_noise;
            }
        }
        let m = out.len();
        encode_all(&gamma, &lin[..m], &shake[..m], out);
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
    let jumps = depth_jumps(&clean, w, h, noise.edge_jump_m as f32);
    let dark: Vec<bool> = color
        .data
        .chunks_exact(3)
        .map(|c| 0.299 * f64::from(c[0]) + 0.587 * f64::from(c[1]) + 0.114 * f64::from(c[2]) < 30.0)
        .collect();
    let mut depth = vec![0.0f32; w * h];
    for (i, (out, &z)) in depth.iter_mut().zip(&clean).enumerate() {
        let n: f64 = StandardNormal.sample(rng);
        let drop_edge = jumps[i] && drop_at_edge.sample(rng);
        let drop_dark = dark[i] && drop_if_dark.sample(rng);
        let drop_any = drop_anywhere.sample(rng);
        let drop_cavity = raw[i].cavity && drop_in_cavity.sample(rng);
        let zf = f64::from(z);
        let dropped = drop_edge || drop_dark || drop_any || drop_cavity;
        if !(z <= 0.0 || dropped || zf < noise.min_depth_m || zf > noise.max_depth_m) {
            *out = (zf + n * noise.sigma(zf)) as f32;
        }
    }
    Frame {
        color,
        depth_m: depth,
        camera: camera.params,
    }
}

#[cfg(test)]
mod tests {
    use rand::SeedableRng;
    use rand_chacha::ChaCha8Rng;

    use super::*;
    use crate::camera::CameraParams;
    use crate::camera::scene::SceneParams;

    /// The row-wise edge and depth-jump maps are their definitions, pixel by pixel, on images
    /// of many sizes (one pixel wide or high included) with ties, steps and missing depths.
    #[test]
    fn edges_and_depth_jumps_follow_their_definitions() {
        use rand::RngExt;
        let mut rng = ChaCha8Rng::seed_from_u64(4);
        let jump = 0.01f32;
        for (w, h) in [(1, 1), (1, 9), (9, 1), (2, 2), (37, 23), (64, 5)] {
            for _ in 0..10 {
                let raw: Vec<Raw> = (0..w * h)
                    .map(|_| Raw {
                        radiance: std::array::from_fn(|_| {
                            [0.0, 0.01, 0.2, 0.203][rng.random_range(0..4)]
                        }),
                        depth: [0.0, -0.1, 0.5, 0.5 + jump, 0.52, f32::NAN][rng.random_range(0..6)],
                        id: rng.random_range(0..3),
                        cavity: false,
                    })
                    .collect();
                let neighbours = |i: usize| {
                    let (u, v) = (i % w, i / w);
                    [
                        (u + 1 < w).then(|| i + 1),
                        (u > 0).then(|| i - 1),
                        (v + 1 < h).then(|| i + w),
                        (v > 0).then(|| i - w),
                    ]
                    .into_iter()
                    .flatten()
                };
                let lum = |i: usize| {
                    let c = raw[i].rgb();
                    c[0] + c[1] + c[2]
                };
                let differs = |i: usize, j: usize| {
                    let (i, j) = (i.min(j), i.max(j));
                    raw[j].id != raw[i].id
                        || (lum(j) - lum(i)).abs() > 0.03 * (lum(j) + lum(i)).max(0.05)
                };
                let ids: Vec<u32> = raw.iter().map(|q| q.id).collect();
                let edge = edges(&raw, &ids, w, h);
                let clean: Vec<f32> = raw.iter().map(|p| p.depth).collect();
                let jumps = depth_jumps(&clean, w, h, jump);
                for i in 0..w * h {
                    assert_eq!(
                        edge[i],
                        neighbours(i).any(|j| differs(i, j)),
                        "edge {i} of {w}x{h}"
                    );
                    let z = clean[i];
                    let far = |j: usize| clean[j] <= 0.0 || (clean[j] - z).abs() > jump;
                    assert_eq!(
                        jumps[i],
                        z > 0.0 && neighbours(i).any(far),
                        "jump {i} of {w}x{h}"
                    );
                }
            }
        }
    }

    /// The flat faces' pixels four at a time give the frame of one at a time, byte for byte and
    /// bit for bit, in plain and cluttered scenes; each group of four gives the four pixels' own
    /// values, on the table, the fixture's top and the cylinders' tops, in light and in the
    /// fixture's shadow; and most of a frame does go four at a time.
    #[test]
    fn the_wide_flat_pixels_give_the_same_frames() {
        let camera = CameraParams::default().camera().unwrap();
        let mut scenes = ChaCha8Rng::seed_from_u64(21);
        for params in [SceneParams::default(), SceneParams::hard()] {
            for i in 0..2 {
                let scene = Scene::random(&params, &mut scenes).unwrap();
                let draw = |wide| {
                    let mut rng = ChaCha8Rng::seed_from_u64(i);
                    render_with(&camera, &scene, &mut rng, wide)
                };
                let (wide, narrow) = (draw(true), draw(false));
                assert_eq!(wide.color.data, narrow.color.data, "colour, scene {i}");
                let bits = |f: &Frame| f.depth_m.iter().map(|d| d.to_bits()).collect::<Vec<_>>();
                assert_eq!(bits(&wide), bits(&narrow), "depth, scene {i}");
            }
        }
        #[cfg(target_arch = "x86_64")]
        if let Some(avx2) = Avx2::detect() {
            let k = *camera.intrinsics();
            let noise = camera.params.noise;
            let partner = camera.position().coords
                + camera.rotation() * Vector3::new(noise.baseline_m, 0.0, 0.0);
            let (mut wide, mut groups, mut tops, mut dark, mut hidden) = (0, 0, 0, 0, 0);
            let mut raised = 0;
            for params in [SceneParams::default(), SceneParams::hard()] {
                for _ in 0..2 {
                    let scene = Scene::random(&params, &mut scenes).unwrap();
                    let prepared = PreparedScene::new(&scene, &camera, partner);
                    let d_ref = scene.light.position_m[2].max(1e-3);
                    for v in (0..k.height).step_by(7) {
                        for u0 in (0..k.width - 3).step_by(4) {
                            // Off the pixel centres too, as the edge subsamples are.
                            let shift = f64::from(v % 3) / 3.0;
                            let u = std::array::from_fn(|l| f64::from(u0) + l as f64 + shift);
                            let v = f64::from(v) - shift;
                            // SAFETY: `Avx2::detect` found AVX2.
                            let four = unsafe {
                                flat_pixels::<true>(avx2, &camera, &prepared, u, v, &partner, d_ref)
                            };
                            groups += 1;
                            let Some(four) = four else { continue };
                            wide += 1;
                            tops += usize::from(four[0].id == 1);
                            raised += usize::from(four[0].id > 1000);
                            for (px, &u) in four.iter().zip(&u) {
                                let one = trace_pixel(&camera, &prepared, u, v, &partner, d_ref);
                                let key = |r: &Raw| {
                                    let rgb = r.radiance.map(f64::to_bits);
                                    (rgb, r.depth.to_bits(), r.id, r.cavity)
                                };
                                assert_eq!(key(px), key(&one), "({u}, {v})");
                                let (ray, hit) = prepared.cast_pixel(u, v, 100.0);
                                let hit = hit.expect("a flat face");
                                let p = ray.o + ray.d * hit.t;
                                dark += usize::from(prepared.occluded_to_light(&p, &hit.n));
                                hidden += usize::from(prepared.occluded_to_partner(&p, &hit.n));
                            }
                        }
                    }
                }
            }
            // The fixture's top fills about a twentieth of the image; the fixture's shadow and
            // the partner's hidden side fall on the table.
            assert!(tops * 40 > groups, "{tops} of {groups} groups on the top");
            // The cylinders' tops (screw heads, coins, cans) are smaller.
            assert!(
                raised * 100 > groups,
                "{raised} of {groups} groups on cylinders' tops"
            );
            assert!(dark > 100 && hidden > 100, "{dark} dark, {hidden} hidden");
            assert!(
                wide * 2 > groups,
                "{wide} of {groups} groups four at a time"
            );
        }
    }
}
