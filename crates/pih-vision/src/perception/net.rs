//! The segmenter's network (see [`segmenter`](super::segmenter)) computed directly on `f32`
//! slices: the forward pass, the gradients of the loss and AdamW, one sample at a time in a
//! channel-major (C, H, W) layout.
//!
//! Why not the tensor library: at these sizes (5 to 40 channels, 12 to 160 cells a row) its
//! convolution gradients run a naive loop, and its element-wise operations hand work to a
//! spinning pool of all cores even inside a one-thread rayon pool; a few loops over contiguous
//! planes that the compiler vectorises cost a fraction of that.
//!
//! A 3×3 convolution runs on zero-padded copies of its input planes: an output cell and its nine
//! taps are then fixed offsets in one flat plane, so each (output channel, input channel, tap)
//! is one long `y += a·x` over the whole plane (the padding columns in between receive values
//! that are thrown away). A stride-2 convolution splits its input into its four phases (even or
//! odd rows × even or odd columns) first, which turns it into the same kind of loop.
//!
//! Every sum runs in a fixed order that depends on the shapes alone, so the results are the same
//! whatever the number of threads.

use super::features::CHANNELS;
use super::segmenter::Arch;

/// Cells of the output plane accumulated at a time: the accumulator and its sources stay in the
/// first-level cache.
const CHUNK: usize = 1024;
/// Partial sums of a dot product (the compiler turns them into vector registers).
const LANES: usize = 8;

/// Defines `$name`, which runs `$body` (an `#[inline(always)]` function of the same signature)
/// compiled for AVX2 where the processor has it, and for the baseline elsewhere. The bodies'
/// loops are element by element or keep `LANES` partial sums, and no multiplication and addition
/// are fused, so AVX2's eight lanes give the baseline's four lanes' bits.
macro_rules! eight_lanes {
    ($(#[$doc:meta])* fn $name:ident = $body:ident($($arg:ident: $ty:ty),*) $(-> $ret:ty)?) => {
        $(#[$doc])*
        #[inline]
        fn $name($($arg: $ty),*) $(-> $ret)? {
            #[cfg(target_arch = "x86_64")]
            #[target_feature(enable = "avx2")]
            fn wide($($arg: $ty),*) $(-> $ret)? {
                $body($($arg),*)
            }
            #[cfg(target_arch = "x86_64")]
            if std::is_x86_feature_detected!("avx2") {
                // SAFETY: the processor has AVX2.
                return unsafe { wide($($arg),*) };
            }
            $body($($arg),*)
        }
    };
}

eight_lanes!(
    /// `y += a·x` element by element.
    fn axpy = axpy_body(y: &mut [f32], a: f32, x: &[f32])
);
eight_lanes!(
    /// `a += Σ_t w[t]·x[t]` element by element, the nine terms added one after the other (the
    /// order of nine separate `axpy`s, with one load and store of `a` instead of nine).
    fn taps9 = taps9_body(a: &mut [f32], w: &[f32], x: [&[f32]; 9])
);
eight_lanes!(
    /// `Σ x·y` over the shorter slice's length, in `LANES` interleaved partial sums.
    fn dot = dot_body(x: &[f32], y: &[f32]) -> f32
);
eight_lanes!(
    /// `Σ x`, in `LANES` interleaved partial sums.
    fn sum = sum_body(x: &[f32]) -> f32
);

#[inline(always)]
fn axpy_body(y: &mut [f32], a: f32, x: &[f32]) {
    for (yi, xi) in y.iter_mut().zip(x) {
        *yi += a * *xi;
    }
}

#[inline(always)]
fn taps9_body(a: &mut [f32], w: &[f32], x: [&[f32]; 9]) {
    let n = a.len();
    let [x0, x1, x2, x3, x4, x5, x6, x7, x8] = x.map(|s| &s[..n]);
    let [w0, w1, w2, w3, w4, w5, w6, w7, w8] =
        [w[0], w[1], w[2], w[3], w[4], w[5], w[6], w[7], w[8]];
    for i in 0..n {
        let mut s = a[i];
        s += w0 * x0[i];
        s += w1 * x1[i];
        s += w2 * x2[i];
        s += w3 * x3[i];
        s += w4 * x4[i];
        s += w5 * x5[i];
        s += w6 * x6[i];
        s += w7 * x7[i];
        s += w8 * x8[i];
        a[i] = s;
    }
}

/// Reduces the lanes of a dot product or sum in a fixed tree.
#[inline(always)]
fn reduce(acc: [f32; LANES], tail: f32) -> f32 {
    ((acc[0] + acc[4]) + (acc[1] + acc[5])) + ((acc[2] + acc[6]) + (acc[3] + acc[7])) + tail
}

#[inline(always)]
fn dot_body(x: &[f32], y: &[f32]) -> f32 {
    let n = x.len().min(y.len());
    let split = n / LANES * LANES;
    let mut acc = [0.0f32; LANES];
    for (a, b) in x[..split]
        .chunks_exact(LANES)
        .zip(y[..split].chunks_exact(LANES))
    {
        for l in 0..LANES {
            acc[l] += a[l] * b[l];
        }
    }
    let tail = x[split..n]
        .iter()
        .zip(&y[split..n])
        .fold(0.0f32, |s, (a, b)| s + a * b);
    reduce(acc, tail)
}

#[inline(always)]
fn sum_body(x: &[f32]) -> f32 {
    let split = x.len() / LANES * LANES;
    let mut acc = [0.0f32; LANES];
    for a in x[..split].chunks_exact(LANES) {
        for l in 0..LANES {
            acc[l] += a[l];
        }
    }
    reduce(acc, x[split..].iter().sum())
}

/// The zero-padded input planes of a 3×3 convolution (padding 1) of stride 1 or 2, laid out on
/// the grid of its output.
#[derive(Debug, Clone)]
pub(crate) struct Padded {
    /// `channels * phases` planes of `plane` values.
    data: Vec<f32>,
    /// Input channels.
    channels: usize,
    /// 1 (stride 1) or 4 (stride 2: row parity × column parity).
    phases: usize,
    /// Output rows and columns.
    h: usize,
    w: usize,
}

impl Padded {
    /// Row stride of a padded plane.
    fn ws(&self) -> usize {
        self.w + 2
    }

    /// Values per padded plane.
    fn plane(&self) -> usize {
        (self.h + 2) * (self.w + 2)
    }

    /// The flat range, in a padded output plane, from the first to the last interior cell.
    fn span(&self) -> (usize, usize) {
        let ws = self.ws();
        (ws + 1, self.h * ws + self.w + 1)
    }

    /// Pads `x` (`channels`×`h_in`×`w_in`) for a convolution of `stride`.
    fn new(x: &[f32], channels: usize, h_in: usize, w_in: usize, stride: usize) -> Self {
        let (phases, h, w) = if stride == 1 {
            (1, h_in, w_in)
        } else {
            (4, h_in / 2, w_in / 2)
        };
        let mut p = Self {
            data: Vec::new(),
            channels,
            phases,
            h,
            w,
        };
        let (ws, plane) = (p.ws(), p.plane());
        let mut data = vec![0.0f32; channels * phases * plane];
        for c in 0..channels {
            let src = &x[c * h_in * w_in..(c + 1) * h_in * w_in];
            if stride == 1 {
                let dst = &mut data[c * plane..(c + 1) * plane];
                for y in 0..h {
                    dst[(y + 1) * ws + 1..(y + 1) * ws + 1 + w]
                        .copy_from_slice(&src[y * w_in..y * w_in + w]);
                }
            } else {
                for (ph, dst) in data[c * 4 * plane..(c + 1) * 4 * plane]
                    .chunks_exact_mut(plane)
                    .enumerate()
                {
                    let (py, px) = (ph / 2, ph % 2);
                    for i in 0..h {
                        let row = &src[(2 * i + py) * w_in..(2 * i + py + 1) * w_in];
                        for (j, d) in dst[(i + 1) * ws + 1..(i + 1) * ws + 1 + w]
                            .iter_mut()
                            .enumerate()
                        {
                            *d = row[2 * j + px];
                        }
                    }
                }
            }
        }
        p.data = data;
        p
    }

    /// For each of the 9 taps (row-major in the kernel), its phase and its offset in the padded
    /// plane from the output cell.
    fn taps(&self) -> [(usize, isize); 9] {
        let ws = self.ws() as isize;
        let mut out = [(0, 0); 9];
        for ky in 0..3 {
            for kx in 0..3 {
                out[ky * 3 + kx] = if self.phases == 1 {
                    (0, (ky as isize - 1) * ws + kx as isize - 1)
                } else {
                    // Input row 2·oy + ky − 1: the odd phase one row up, the even phase, or the
                    // odd phase on the same row.
                    let (py, dy) = [(1, -1), (0, 0), (1, 0)][ky];
                    let (px, dx) = [(1, -1), (0, 0), (1, 0)][kx];
                    (py * 2 + px, dy * ws + dx)
                };
            }
        }
        out
    }

    /// The start in `data` of plane (`c`, `phase`) shifted by `off` from padded cell `q`.
    fn at(&self, c: usize, phase: usize, q: usize, off: isize) -> usize {
        (c * self.phases + phase) * self.plane() + q.checked_add_signed(off).unwrap_or(0)
    }
}

/// 3×3 convolution of `src` with `w` (`c_out`×`channels`×3×3) and `b`, ReLU if `relu`:
/// `c_out`×h×w.
fn conv3x3(src: &Padded, w: &[f32], b: &[f32], c_out: usize, relu: bool) -> Vec<f32> {
    let (plane, ws) = (src.plane(), src.ws());
    let (lo, hi) = src.span();
    let taps = src.taps();
    let c_in = src.channels;
    let mut acc = vec![0.0f32; c_out * plane];
    let mut q0 = lo;
    while q0 < hi {
        let len = CHUNK.min(hi - q0);
        for co in 0..c_out {
            let a = &mut acc[co * plane + q0..co * plane + q0 + len];
            for ci in 0..c_in {
                let wk = &w[(co * c_in + ci) * 9..(co * c_in + ci + 1) * 9];
                let x = taps.map(|(ph, off)| {
                    let s = src.at(ci, ph, q0, off);
                    &src.data[s..s + len]
                });
                taps9(a, wk, x);
            }
        }
        q0 += len;
    }
    let (h, wd) = (src.h, src.w);
    let mut out = vec![0.0f32; c_out * h * wd];
    for co in 0..c_out {
        for y in 0..h {
            let a = &acc[co * plane + (y + 1) * ws + 1..co * plane + (y + 1) * ws + 1 + wd];
            for (o, v) in out[(co * h + y) * wd..(co * h + y + 1) * wd]
                .iter_mut()
                .zip(a)
            {
                let z = v + b[co];
                *o = if relu { z.max(0.0) } else { z };
            }
        }
    }
    out
}

/// Gradients of [`conv3x3`] given `gout` (`c_out`×h×w, after the ReLU's mask): added to `gw` and
/// `gb`; the gradient of the input (`channels`×h_in×w_in) when `want_input`.
fn conv3x3_back(
    src: &Padded,
    w: &[f32],
    c_out: usize,
    gout: &[f32],
    gw: &mut [f32],
    gb: &mut [f32],
    want_input: bool,
) -> Option<Vec<f32>> {
    let (plane, ws, h, wd) = (src.plane(), src.ws(), src.h, src.w);
    let (lo, hi) = src.span();
    let n = hi - lo;
    let taps = src.taps();
    let c_in = src.channels;
    // The output gradient on the padded grid, zero outside the interior, so that the padding
    // columns inside the flat range contribute nothing.
    let mut gpad = vec![0.0f32; c_out * plane];
    for co in 0..c_out {
        let g = &gout[co * h * wd..(co + 1) * h * wd];
        gb[co] += sum(g);
        for y in 0..h {
            gpad[co * plane + (y + 1) * ws + 1..co * plane + (y + 1) * ws + 1 + wd]
                .copy_from_slice(&g[y * wd..(y + 1) * wd]);
        }
    }
    for co in 0..c_out {
        let g = &gpad[co * plane + lo..co * plane + hi];
        for ci in 0..c_in {
            for (t, &(ph, off)) in taps.iter().enumerate() {
                let s = src.at(ci, ph, lo, off);
                gw[(co * c_in + ci) * 9 + t] += dot(g, &src.data[s..s + n]);
            }
        }
    }
    if !want_input {
        return None;
    }
    let mut gsrc = vec![0.0f32; c_in * src.phases * plane];
    for ci in 0..c_in {
        for co in 0..c_out {
            let g = &gpad[co * plane + lo..co * plane + hi];
            let wk = &w[(co * c_in + ci) * 9..(co * c_in + ci + 1) * 9];
            for (t, &(ph, off)) in taps.iter().enumerate() {
                let s = src.at(ci, ph, lo, off);
                axpy(&mut gsrc[s..s + n], wk[t], g);
            }
        }
    }
    // Back from the padded (phase) planes to the input's layout; what fell on the padding is
    // the gradient of the zeros outside the image.
    let (h_in, w_in) = if src.phases == 1 {
        (h, wd)
    } else {
        (2 * h, 2 * wd)
    };
    let mut gin = vec![0.0f32; c_in * h_in * w_in];
    for ci in 0..c_in {
        for ph in 0..src.phases {
            let (py, px) = (ph / 2, ph % 2);
            let p = &gsrc[(ci * src.phases + ph) * plane..(ci * src.phases + ph + 1) * plane];
            for i in 0..h {
                let row = &p[(i + 1) * ws + 1..(i + 1) * ws + 1 + wd];
                if src.phases == 1 {
                    gin[(ci * h_in + i) * w_in..(ci * h_in + i + 1) * w_in].copy_from_slice(row);
                } else {
                    let dst = &mut gin
                        [(ci * h_in + 2 * i + py) * w_in..(ci * h_in + 2 * i + py + 1) * w_in];
                    for (j, v) in row.iter().enumerate() {
                        dst[2 * j + px] = *v;
                    }
                }
            }
        }
    }
    Some(gin)
}

/// Adds to `acc` (`c_out`×`n`) a 1×1 convolution of the channels of `inputs` in turn (each a
/// `channels`×`n` block) with columns `col0..` of `w` (`c_out` rows of `w_cols`), one channel
/// after the other.
fn conv1x1_acc(
    acc: &mut [f32],
    inputs: &[(&[f32], usize)],
    n: usize,
    w: &[f32],
    w_cols: usize,
    col0: usize,
) {
    let c_out = acc.len() / n;
    let mut q0 = 0;
    while q0 < n {
        let len = CHUNK.min(n - q0);
        for co in 0..c_out {
            let a = &mut acc[co * n + q0..co * n + q0 + len];
            let mut ci = col0;
            for &(x, c) in inputs {
                for k in 0..c {
                    axpy(a, w[co * w_cols + ci], &x[k * n + q0..k * n + q0 + len]);
                    ci += 1;
                }
            }
        }
        q0 += len;
    }
}

/// Adds the bias `b` (one per `n` cells) to `acc`, then the ReLU if `relu`.
fn finish(mut acc: Vec<f32>, n: usize, b: &[f32], relu: bool) -> Vec<f32> {
    for (a, bc) in acc.chunks_exact_mut(n).zip(b) {
        for v in a {
            let z = *v + bc;
            *v = if relu { z.max(0.0) } else { z };
        }
    }
    acc
}

/// The 1×1 convolution, ReLU, of the channels of `up2(low)` (`c_low`×`h`/2×`w`/2) then those of
/// `skip` (`c_skip`×`h`×`w`) with `w` (`c_out`×(`c_low` + `c_skip`)) and `b`. The first channels'
/// share is computed on the coarse grid and then upsampled: the same sums in the same order as
/// on the fine grid, on a quarter of the cells.
#[allow(clippy::too_many_arguments)]
fn decode(
    low: &[f32],
    c_low: usize,
    skip: &[f32],
    c_skip: usize,
    h: usize,
    w_: usize,
    w: &[f32],
    b: &[f32],
) -> Vec<f32> {
    let c_out = b.len();
    let cols = c_low + c_skip;
    let n_low = (h / 2) * (w_ / 2);
    let mut coarse = vec![0.0f32; c_out * n_low];
    conv1x1_acc(&mut coarse, &[(low, c_low)], n_low, w, cols, 0);
    let mut acc = up2(&coarse, c_out, h / 2, w_ / 2);
    conv1x1_acc(&mut acc, &[(skip, c_skip)], h * w_, w, cols, c_low);
    finish(acc, h * w_, b, true)
}

/// Gradients of a 1×1 convolution ([`conv1x1_acc`], [`finish`]) given `gout` (after the ReLU's mask): added to `gw` and `gb`; the
/// gradient of each input block.
fn conv1x1_back(
    inputs: &[(&[f32], usize)],
    n: usize,
    w: &[f32],
    c_out: usize,
    gout: &[f32],
    gw: &mut [f32],
    gb: &mut [f32],
) -> Vec<Vec<f32>> {
    let c_in: usize = inputs.iter().map(|(_, c)| c).sum();
    let mut grads = Vec::with_capacity(inputs.len());
    let mut ci = 0;
    for (co, g) in gout.chunks_exact(n).enumerate().take(c_out) {
        gb[co] += sum(g);
    }
    for &(x, c) in inputs {
        let mut gx = vec![0.0f32; c * n];
        for k in 0..c {
            let xk = &x[k * n..(k + 1) * n];
            let gk = &mut gx[k * n..(k + 1) * n];
            for co in 0..c_out {
                let g = &gout[co * n..(co + 1) * n];
                gw[co * c_in + ci] += dot(g, xk);
                axpy(gk, w[co * c_in + ci], g);
            }
            ci += 1;
        }
        grads.push(gx);
    }
    grads
}

/// Nearest-neighbour ×2 upsampling of `c`×`h`×`w`.
fn up2(x: &[f32], c: usize, h: usize, w: usize) -> Vec<f32> {
    let mut out = vec![0.0f32; c * 4 * h * w];
    for ch in 0..c {
        for y in 0..2 * h {
            let src = &x[(ch * h + y / 2) * w..(ch * h + y / 2 + 1) * w];
            let dst = &mut out[(ch * 2 * h + y) * 2 * w..(ch * 2 * h + y + 1) * 2 * w];
            for (j, d) in dst.iter_mut().enumerate() {
                *d = src[j / 2];
            }
        }
    }
    out
}

/// The gradient through [`up2`]: each cell's four copies summed, `c`×`h`/2×`w`/2.
fn up2_back(g: &[f32], c: usize, h: usize, w: usize) -> Vec<f32> {
    let (h2, w2) = (h / 2, w / 2);
    let mut out = vec![0.0f32; c * h2 * w2];
    for ch in 0..c {
        for i in 0..h2 {
            let r0 = &g[(ch * h + 2 * i) * w..(ch * h + 2 * i + 1) * w];
            let r1 = &g[(ch * h + 2 * i + 1) * w..(ch * h + 2 * i + 2) * w];
            for (j, o) in out[(ch * h2 + i) * w2..(ch * h2 + i + 1) * w2]
                .iter_mut()
                .enumerate()
            {
                *o = (r0[2 * j] + r0[2 * j + 1]) + (r1[2 * j] + r1[2 * j + 1]);
            }
        }
    }
    out
}

/// Zeroes `g` where the ReLU's output `y` is not positive.
fn relu_mask(g: &mut [f32], y: &[f32]) {
    for (gi, yi) in g.iter_mut().zip(y) {
        if *yi <= 0.0 {
            *gi = 0.0;
        }
    }
}

/// Adds `b` to `a` element by element.
fn add_into(a: &mut [f32], b: &[f32]) {
    for (x, y) in a.iter_mut().zip(b) {
        *x += *y;
    }
}

/// What the forward pass of one sample keeps for the gradients.
#[derive(Debug, Clone)]
pub(crate) struct Forward {
    h: usize,
    w: usize,
    x: Padded,
    e1: Vec<f32>,
    p1: Padded,
    e2: Vec<f32>,
    p2: Padded,
    e3: Vec<f32>,
    p3: Padded,
    e4: Vec<f32>,
    p4: Padded,
    e5: Vec<f32>,
    d2: Vec<f32>,
    d1: Vec<f32>,
    /// Logit of "hole" per cell, `h`×`w`.
    pub(crate) logits: Vec<f32>,
}

/// The forward pass of one input `x` (`CHANNELS`×`h`×`w`, `h` and `w` multiples of 4) with the
/// weights `wt` in [`Arch`]'s file order.
pub(crate) fn forward(arch: &Arch, wt: &[Vec<f32>], x: &[f32], h: usize, w: usize) -> Forward {
    let (c1, c2, c3) = (arch.c1, arch.c2, arch.c3);
    let (h2, w2, h4, w4) = (h / 2, w / 2, h / 4, w / 4);
    let px = Padded::new(x, CHANNELS, h, w, 1);
    let e1 = conv3x3(&px, &wt[0], &wt[1], c1, true);
    let p1 = Padded::new(&e1, c1, h, w, 2);
    let e2 = conv3x3(&p1, &wt[2], &wt[3], c2, true);
    let p2 = Padded::new(&e2, c2, h2, w2, 2);
    let e3 = conv3x3(&p2, &wt[4], &wt[5], c3, true);
    let p3 = Padded::new(&e3, c3, h4, w4, 1);
    let e4 = conv3x3(&p3, &wt[6], &wt[7], c3, true);
    let p4 = Padded::new(&e4, c3, h4, w4, 1);
    let e5 = conv3x3(&p4, &wt[8], &wt[9], c3, true);
    let d2 = decode(&e5, c3, &e2, c2, h2, w2, &wt[10], &wt[11]);
    let d1 = decode(&d2, c2, &e1, c1, h, w, &wt[12], &wt[13]);
    let mut logits = vec![0.0f32; h * w];
    conv1x1_acc(&mut logits, &[(&d1, c1)], h * w, &wt[14], c1, 0);
    let logits = finish(logits, h * w, &wt[15], false);
    Forward {
        h,
        w,
        x: px,
        e1,
        p1,
        e2,
        p2,
        e3,
        p3,
        e4,
        p4,
        e5,
        d2,
        d1,
        logits,
    }
}

/// The gradients of the weights (in [`Arch`]'s file order) given `g_logits`, the loss's gradient
/// at `f.logits`.
pub(crate) fn backward(
    arch: &Arch,
    wt: &[Vec<f32>],
    f: &Forward,
    g_logits: &[f32],
) -> Vec<Vec<f32>> {
    let (c1, c2, c3) = (arch.c1, arch.c2, arch.c3);
    let (h, w) = (f.h, f.w);
    let (h2, w2) = (h / 2, w / 2);
    let u2 = up2(&f.e5, c3, h / 4, w / 4);
    let u1 = up2(&f.d2, c2, h2, w2);
    let mut g: Vec<Vec<f32>> = wt.iter().map(|t| vec![0.0f32; t.len()]).collect();
    let (gw, rest) = g.split_at_mut(15);
    let mut gd1 = conv1x1_back(
        &[(&f.d1, c1)],
        h * w,
        &wt[14],
        1,
        g_logits,
        &mut gw[14],
        &mut rest[0],
    )
    .remove(0);
    relu_mask(&mut gd1, &f.d1);
    let (gw12, gb13) = split2(&mut g, 12);
    let mut gs = conv1x1_back(
        &[(&u1, c2), (&f.e1, c1)],
        h * w,
        &wt[12],
        c1,
        &gd1,
        gw12,
        gb13,
    );
    let ge1_skip = gs.pop().unwrap_or_default();
    let gu1 = gs.pop().unwrap_or_default();
    let mut gd2 = up2_back(&gu1, c2, h, w);
    relu_mask(&mut gd2, &f.d2);
    let (gw10, gb11) = split2(&mut g, 10);
    let mut gs = conv1x1_back(
        &[(&u2, c3), (&f.e2, c2)],
        h2 * w2,
        &wt[10],
        c2,
        &gd2,
        gw10,
        gb11,
    );
    let ge2_skip = gs.pop().unwrap_or_default();
    let gu2 = gs.pop().unwrap_or_default();
    let mut ge5 = up2_back(&gu2, c3, h2, w2);
    relu_mask(&mut ge5, &f.e5);
    let (gw8, gb9) = split2(&mut g, 8);
    let mut ge4 = conv3x3_back(&f.p4, &wt[8], c3, &ge5, gw8, gb9, true).unwrap_or_default();
    relu_mask(&mut ge4, &f.e4);
    let (gw6, gb7) = split2(&mut g, 6);
    let mut ge3 = conv3x3_back(&f.p3, &wt[6], c3, &ge4, gw6, gb7, true).unwrap_or_default();
    relu_mask(&mut ge3, &f.e3);
    let (gw4, gb5) = split2(&mut g, 4);
    let mut ge2 = conv3x3_back(&f.p2, &wt[4], c3, &ge3, gw4, gb5, true).unwrap_or_default();
    add_into(&mut ge2, &ge2_skip);
    relu_mask(&mut ge2, &f.e2);
    let (gw2, gb3) = split2(&mut g, 2);
    let mut ge1 = conv3x3_back(&f.p1, &wt[2], c2, &ge2, gw2, gb3, true).unwrap_or_default();
    add_into(&mut ge1, &ge1_skip);
    relu_mask(&mut ge1, &f.e1);
    let (gw0, gb1) = split2(&mut g, 0);
    conv3x3_back(&f.x, &wt[0], c1, &ge1, gw0, gb1, false);
    g
}

/// Mutable references to tensors `i` (a weight) and `i + 1` (its bias).
fn split2(g: &mut [Vec<f32>], i: usize) -> (&mut [f32], &mut [f32]) {
    let (a, b) = g[i..].split_at_mut(1);
    (&mut a[0], &mut b[0])
}

/// The weighted binary cross-entropy of `logits` against `target` summed over the cells, and its
/// gradient divided by `count` (the cells of the batch, whose mean is the loss).
pub(crate) fn loss_and_grad(
    logits: &[f32],
    target: &[f32],
    pos_weight: f64,
    count: usize,
) -> (f64, Vec<f32>) {
    let mut total = 0.0f64;
    let grad = logits
        .iter()
        .zip(target)
        .map(|(&x, &y)| {
            let (x, y) = (f64::from(x), f64::from(y));
            // max(x, 0) − x·y + log(1 + exp(−|x|)), weighted by 1 + (w − 1)·y.
            let weight = 1.0 + (pos_weight - 1.0) * y;
            total += weight * (x.max(0.0) - x * y + (-x.abs()).exp().ln_1p());
            let p = 1.0 / (1.0 + (-x).exp());
            (weight * (p - y) / count as f64) as f32
        })
        .collect();
    (total, grad)
}

/// AdamW as candle-nn's (β₁ 0.9, β₂ 0.999, ε 1e-8, decoupled weight decay).
#[derive(Debug, Clone)]
pub(crate) struct AdamW {
    m: Vec<Vec<f32>>,
    v: Vec<Vec<f32>>,
    t: i32,
    weight_decay: f64,
}

impl AdamW {
    /// Zero moments for weights shaped as `wt`.
    pub(crate) fn new(wt: &[Vec<f32>], weight_decay: f64) -> Self {
        Self {
            m: wt.iter().map(|t| vec![0.0; t.len()]).collect(),
            v: wt.iter().map(|t| vec![0.0; t.len()]).collect(),
            t: 0,
            weight_decay,
        }
    }

    /// One step of learning rate `lr` along the gradients `g`.
    pub(crate) fn step(&mut self, wt: &mut [Vec<f32>], g: &[Vec<f32>], lr: f64) {
        let (b1, b2, eps) = (0.9f64, 0.999f64, 1e-8f64);
        self.t += 1;
        let scale_m = (1.0 / (1.0 - b1.powi(self.t))) as f32;
        let scale_v = (1.0 / (1.0 - b2.powi(self.t))) as f32;
        let decay = (1.0 - lr * self.weight_decay) as f32;
        let (b1, b2, eps, lr) = (b1 as f32, b2 as f32, eps as f32, lr as f32);
        for (((w, g), m), v) in wt.iter_mut().zip(g).zip(&mut self.m).zip(&mut self.v) {
            for (((w, g), m), v) in w.iter_mut().zip(g).zip(m.iter_mut()).zip(v.iter_mut()) {
                *m = *m * b1 + *g * (1.0 - b1);
                *v = *v * b2 + *g * *g * (1.0 - b2);
                let (mh, vh) = (*m * scale_m, *v * scale_v);
                *w = *w * decay - lr * (mh / (vh.sqrt() + eps));
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use candle_core::{Device, Tensor, Var};
    use rand::{RngExt, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    fn conv(x: &Tensor, w: &Tensor, b: &Tensor, stride: usize) -> candle_core::Result<Tensor> {
        let pad = w.dim(2)? / 2;
        let c = w.dim(0)?;
        x.conv2d(w, pad, stride, 1, 1)?
            .broadcast_add(&b.reshape((1, c, 1, 1))?)
    }

    /// The network in candle, as the segmenter computed it before `net`.
    fn reference(w: &[Tensor], x: &Tensor) -> candle_core::Result<Tensor> {
        let (_, _, h, wd) = x.dims4()?;
        let e1 = conv(x, &w[0], &w[1], 1)?.relu()?;
        let e2 = conv(&e1, &w[2], &w[3], 2)?.relu()?;
        let e3 = conv(&e2, &w[4], &w[5], 2)?.relu()?;
        let e4 = conv(&e3, &w[6], &w[7], 1)?.relu()?;
        let e5 = conv(&e4, &w[8], &w[9], 1)?.relu()?;
        let u2 = e5.upsample_nearest2d(h / 2, wd / 2)?;
        let d2 = conv(&Tensor::cat(&[&u2, &e2], 1)?, &w[10], &w[11], 1)?.relu()?;
        let u1 = d2.upsample_nearest2d(h, wd)?;
        let d1 = conv(&Tensor::cat(&[&u1, &e1], 1)?, &w[12], &w[13], 1)?.relu()?;
        conv(&d1, &w[14], &w[15], 1)
    }

    /// The kernels as called (AVX2 where the processor has it) give their baseline build's bits,
    /// on lengths that leave a remainder of every size.
    #[test]
    fn the_kernels_give_the_baseline_bits() {
        let mut rng = ChaCha8Rng::seed_from_u64(11);
        let mut draw =
            |n: usize| -> Vec<f32> { (0..n).map(|_| rng.random_range(-3.0..3.0)).collect() };
        for n in (0..=17).chain([1023, 1024]) {
            let (x, y, w) = (draw(n), draw(n), draw(9));
            let taps: Vec<Vec<f32>> = (0..9).map(|_| draw(n)).collect();
            let taps = std::array::from_fn(|t| taps[t].as_slice());
            let bits = |v: &[f32]| v.iter().map(|f| f.to_bits()).collect::<Vec<_>>();
            let (mut a, mut b) = (y.clone(), y.clone());
            axpy(&mut a, 0.37, &x);
            axpy_body(&mut b, 0.37, &x);
            assert_eq!(bits(&a), bits(&b), "axpy, n = {n}");
            let (mut a, mut b) = (y.clone(), y.clone());
            taps9(&mut a, &w, taps);
            taps9_body(&mut b, &w, taps);
            assert_eq!(bits(&a), bits(&b), "taps9, n = {n}");
            assert_eq!(
                dot(&x, &y).to_bits(),
                dot_body(&x, &y).to_bits(),
                "dot, n = {n}"
            );
            assert_eq!(sum(&x).to_bits(), sum_body(&x).to_bits(), "sum, n = {n}");
        }
    }

    fn close(a: &[f32], b: &[f32], tol: f32, what: &str) {
        assert_eq!(a.len(), b.len(), "{what}");
        let scale = b.iter().fold(0.0f32, |m, v| m.max(v.abs())).max(1e-3);
        for (i, (x, y)) in a.iter().zip(b).enumerate() {
            assert!((x - y).abs() <= tol * scale, "{what}[{i}]: {x} vs {y}");
        }
    }

    #[test]
    fn logits_and_gradients_match_the_tensor_library() {
        let arch = Arch {
            c1: 3,
            c2: 5,
            c3: 6,
        };
        let (h, w) = (12, 16);
        let mut rng = ChaCha8Rng::seed_from_u64(3);
        let mut draw =
            |n: usize| -> Vec<f32> { (0..n).map(|_| rng.random_range(-0.6f32..0.6)).collect() };
        let shapes = [
            vec![arch.c1, CHANNELS, 3, 3],
            vec![arch.c1],
            vec![arch.c2, arch.c1, 3, 3],
            vec![arch.c2],
            vec![arch.c3, arch.c2, 3, 3],
            vec![arch.c3],
            vec![arch.c3, arch.c3, 3, 3],
            vec![arch.c3],
            vec![arch.c3, arch.c3, 3, 3],
            vec![arch.c3],
            vec![arch.c2, arch.c3 + arch.c2, 1, 1],
            vec![arch.c2],
            vec![arch.c1, arch.c2 + arch.c1, 1, 1],
            vec![arch.c1],
            vec![1, arch.c1, 1, 1],
            vec![1],
        ];
        let wt: Vec<Vec<f32>> = shapes.iter().map(|s| draw(s.iter().product())).collect();
        let x = draw(CHANNELS * h * w);
        let y: Vec<f32> = draw(h * w).iter().map(|v| f32::from(*v > 0.3)).collect();
        let pos_weight = 3.0;

        let f = forward(&arch, &wt, &x, h, w);
        let (loss, g) = loss_and_grad(&f.logits, &y, pos_weight, h * w);
        let grads = backward(&arch, &wt, &f, &g);

        let dev = Device::Cpu;
        let vars: Vec<Var> = wt
            .iter()
            .zip(&shapes)
            .map(|(v, s)| Var::from_tensor(&Tensor::from_vec(v.clone(), s.clone(), &dev)?))
            .collect::<candle_core::Result<_>>()
            .unwrap();
        let ts: Vec<Tensor> = vars.iter().map(|v| v.as_tensor().clone()).collect();
        let xt = Tensor::from_vec(x.clone(), (1, CHANNELS, h, w), &dev).unwrap();
        let yt = Tensor::from_vec(y.clone(), (1, 1, h, w), &dev).unwrap();
        let logits = reference(&ts, &xt).unwrap();
        let bce = ((logits.relu().unwrap() - (&logits * &yt).unwrap()).unwrap()
            + (logits.abs().unwrap().neg().unwrap().exp().unwrap() + 1.0)
                .unwrap()
                .log()
                .unwrap())
        .unwrap();
        let l = (bce * yt.affine(pos_weight - 1.0, 1.0).unwrap())
            .unwrap()
            .mean_all()
            .unwrap();
        let store = l.backward().unwrap();

        close(
            &f.logits,
            &logits.flatten_all().unwrap().to_vec1::<f32>().unwrap(),
            1e-5,
            "logits",
        );
        let lc = f64::from(l.to_scalar::<f32>().unwrap());
        assert!((loss / (h * w) as f64 - lc).abs() < 1e-5, "{loss} vs {lc}");
        for (k, v) in vars.iter().enumerate() {
            let gc = store.get(v.as_tensor()).unwrap();
            close(
                &grads[k],
                &gc.flatten_all().unwrap().to_vec1::<f32>().unwrap(),
                1e-4,
                &format!("gradient {k}"),
            );
        }
    }
}
