//! The squared-exponential (RBF) covariance function
//!
//! k(x, x') = σ_f² exp(-½ Σ_d ((x_d - x'_d) / ℓ_d)²),
//!
//! with one length scale for all features (isotropic) or one per feature (automatic relevance
//! determination, ARD), its kernel matrices and their derivatives with respect to the
//! log-hyper-parameters θ = [ln σ_f², ln ℓ_1, …]. The white-noise term σ_n² δ(x, x') of the
//! regressor belongs to [`crate::gpr`], which adds it to the diagonal.
//!
//! Units: the length scales are in the units of the (scaled) inputs the kernel sees; σ_f² in the
//! squared units of the latent function.

use serde::{Deserialize, Serialize};

use crate::error::LearnError;
use crate::matrix::Matrix;

/// The length scale(s) of an [`Rbf`] kernel.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum LengthScale {
    /// One length scale shared by all features.
    Isotropic(f64),
    /// One length scale per feature (ARD), in feature order.
    PerFeature(Vec<f64>),
}

/// The shape of an [`Rbf`] kernel's length scales, as a fit is told to use it.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default, Serialize, Deserialize)]
#[cfg_attr(feature = "clap", derive(clap::ValueEnum))]
#[serde(rename_all = "snake_case")]
pub enum KernelKind {
    /// One length scale for every feature.
    #[default]
    Isotropic,
    /// One length scale per feature (automatic relevance determination).
    Ard,
}

impl KernelKind {
    /// The kernel a search of this shape starts from on `n_features` (scaled) features:
    /// σ_f² = 1 and every ℓ = 1, as scikit-learn's `1.0 * RBF(1.0)` and `1.0 * RBF(ones(d))`.
    pub fn initial(self, n_features: usize) -> Rbf {
        match self {
            KernelKind::Isotropic => Rbf::isotropic(1.0, 1.0),
            KernelKind::Ard => Rbf::per_feature(1.0, vec![1.0; n_features]),
        }
    }

    /// The shape of `kernel`.
    pub fn of(kernel: &Rbf) -> KernelKind {
        match kernel.length_scale {
            LengthScale::Isotropic(_) => KernelKind::Isotropic,
            LengthScale::PerFeature(_) => KernelKind::Ard,
        }
    }
}

/// A closed interval `[low, high]` for a positive hyper-parameter (not its logarithm).
/// `low == high` fixes the hyper-parameter at that value.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Interval {
    /// Smallest allowed value (> 0).
    pub low: f64,
    /// Largest allowed value (>= `low`).
    pub high: f64,
}

impl Interval {
    /// `[low, high]`.
    pub const fn new(low: f64, high: f64) -> Self {
        Interval { low, high }
    }

    /// Checks 0 < low <= high < ∞.
    pub(crate) fn check(&self, field: &'static str) -> Result<(), LearnError> {
        if self.low > 0.0 && self.low <= self.high && self.high.is_finite() {
            Ok(())
        } else {
            Err(LearnError::param(
                field,
                format!("[{}, {}]", self.low, self.high),
                "0 < low <= high < infinity",
            ))
        }
    }

    /// The interval of the logarithm.
    pub(crate) fn ln(&self) -> (f64, f64) {
        (self.low.ln(), self.high.ln())
    }
}

/// Search bounds of the RBF hyper-parameters.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct RbfBounds {
    /// Bounds of σ_f², the signal variance.
    pub signal_variance: Interval,
    /// Bounds of every length scale ℓ_d.
    pub length_scale: Interval,
}

impl Default for RbfBounds {
    /// σ_f² in [1e-3, 1e3], ℓ in [1e-2, 1e3]: wide for standardised inputs (unit spread), and
    /// kept off the degenerate extremes (a length scale far below the sample spacing fits noise).
    fn default() -> Self {
        RbfBounds {
            signal_variance: Interval::new(1e-3, 1e3),
            length_scale: Interval::new(1e-2, 1e3),
        }
    }
}

impl RbfBounds {
    pub(crate) fn check(&self) -> Result<(), LearnError> {
        self.signal_variance.check("bounds.signal_variance")?;
        self.length_scale.check("bounds.length_scale")
    }

    /// Bounds of θ = [ln σ_f², ln ℓ…] for a kernel with `n_length_scales` length scales.
    pub(crate) fn log_bounds(&self, n_length_scales: usize) -> Vec<(f64, f64)> {
        let mut b = vec![self.signal_variance.ln()];
        b.extend(std::iter::repeat_n(self.length_scale.ln(), n_length_scales));
        b
    }
}

/// The RBF kernel σ_f² exp(-½ Σ_d ((x_d - x'_d) / ℓ_d)²).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Rbf {
    /// σ_f², the prior variance of the latent function (> 0).
    pub signal_variance: f64,
    /// ℓ, in input units (each > 0).
    pub length_scale: LengthScale,
}

impl Default for Rbf {
    /// σ_f² = 1, isotropic ℓ = 1 (sklearn's `1.0 * RBF(1.0)`).
    fn default() -> Self {
        Rbf::isotropic(1.0, 1.0)
    }
}

impl Rbf {
    /// An isotropic kernel.
    pub fn isotropic(signal_variance: f64, length_scale: f64) -> Self {
        Rbf {
            signal_variance,
            length_scale: LengthScale::Isotropic(length_scale),
        }
    }

    /// An ARD kernel with one length scale per feature.
    pub fn per_feature(signal_variance: f64, length_scales: Vec<f64>) -> Self {
        Rbf {
            signal_variance,
            length_scale: LengthScale::PerFeature(length_scales),
        }
    }

    /// The length scales as a slice (one entry when isotropic).
    pub fn length_scales(&self) -> &[f64] {
        match &self.length_scale {
            LengthScale::Isotropic(l) => std::slice::from_ref(l),
            LengthScale::PerFeature(l) => l,
        }
    }

    /// Number of log-hyper-parameters: 1 + number of length scales.
    pub fn n_hyper(&self) -> usize {
        1 + self.length_scales().len()
    }

    /// Checks positivity and, when `n_features` is given, that an ARD kernel has one length
    /// scale per feature.
    pub fn check(&self, n_features: Option<usize>) -> Result<(), LearnError> {
        let ok = |v: f64| v.is_finite() && v > 0.0;
        if !ok(self.signal_variance) {
            return Err(LearnError::param(
                "kernel.signal_variance",
                self.signal_variance,
                "finite and > 0",
            ));
        }
        if let Some(&l) = self.length_scales().iter().find(|&&l| !ok(l)) {
            return Err(LearnError::param(
                "kernel.length_scale",
                l,
                "finite and > 0",
            ));
        }
        if let (LengthScale::PerFeature(l), Some(d)) = (&self.length_scale, n_features)
            && l.len() != d
        {
            return Err(LearnError::FeatureCount {
                what: "kernel.length_scale (per feature)",
                expected: d,
                got: l.len(),
            });
        }
        if let LengthScale::PerFeature(l) = &self.length_scale
            && l.is_empty()
        {
            return Err(LearnError::param(
                "kernel.length_scale",
                "[]",
                "at least one length scale",
            ));
        }
        Ok(())
    }

    /// θ = [ln σ_f², ln ℓ_1, …].
    pub fn log_hyper(&self) -> Vec<f64> {
        let mut t = vec![self.signal_variance.ln()];
        t.extend(self.length_scales().iter().map(|l| l.ln()));
        t
    }

    /// The kernel of the same shape with θ = `theta` (see [`Rbf::log_hyper`]).
    pub fn with_log_hyper(&self, theta: &[f64]) -> Rbf {
        assert_eq!(theta.len(), self.n_hyper(), "θ length");
        let signal_variance = theta[0].exp();
        let length_scale = match self.length_scale {
            LengthScale::Isotropic(_) => LengthScale::Isotropic(theta[1].exp()),
            LengthScale::PerFeature(_) => {
                LengthScale::PerFeature(theta[1..].iter().map(|t| t.exp()).collect())
            }
        };
        Rbf {
            signal_variance,
            length_scale,
        }
    }

    /// k(a, b) for two samples of equal length.
    pub fn eval(&self, a: &[f64], b: &[f64]) -> f64 {
        let ls = self.length_scales();
        let r2: f64 = a
            .iter()
            .zip(b)
            .enumerate()
            .map(|(d, (x, y))| {
                let l = if ls.len() == 1 { ls[0] } else { ls[d] };
                let t = (x - y) / l;
                t * t
            })
            .sum();
        self.signal_variance * (-0.5 * r2).exp()
    }

    /// The n x n kernel matrix of the rows of `x`, column-major (it is symmetric).
    pub fn gram(&self, x: &Matrix) -> Vec<f64> {
        let z = self.scale(x);
        let n = x.n_rows();
        let mut k = vec![0.0; n * n];
        gram_scaled(self.signal_variance, &z, x.n_cols(), &mut k);
        crate::linalg::mirror_lower(&mut k, n);
        k
    }

    /// The cross-covariance matrix k(a_i, b_j): `a.n_rows()` rows by `b.n_rows()` columns.
    pub fn cross(&self, a: &Matrix, b: &Matrix) -> Matrix {
        let d = a.n_cols();
        let (za, zb) = (self.scale(a), self.scale(b));
        let mut out = Matrix::zeros(a.n_rows(), b.n_rows());
        for i in 0..a.n_rows() {
            let zi = &za[i * d..(i + 1) * d];
            for (j, o) in out.row_mut(i).iter_mut().enumerate() {
                *o = self.signal_variance * (-0.5 * sq_dist(zi, &zb[j * d..(j + 1) * d])).exp();
            }
        }
        out
    }

    /// ∂K/∂θ_p, the derivative of the kernel matrix of the rows of `x` with respect to the
    /// log-hyper-parameter `p` (0: ln σ_f²; 1…: ln ℓ), column-major n x n. For tests and
    /// inspection; the fitting code contracts the derivatives on the fly without forming them.
    pub fn gram_derivative(&self, x: &Matrix, p: usize) -> Vec<f64> {
        assert!(p < self.n_hyper(), "hyper-parameter index");
        let n = x.n_rows();
        let d = x.n_cols();
        let z = self.scale(x);
        let mut k = vec![0.0; n * n];
        gram_scaled(self.signal_variance, &z, d, &mut k);
        let iso = self.length_scales().len() == 1;
        for j in 0..n {
            for i in j..n {
                let kij = k[j * n + i];
                let (zi, zj) = (&z[i * d..(i + 1) * d], &z[j * d..(j + 1) * d]);
                let v = match p {
                    0 => kij,
                    _ if iso => kij * sq_dist(zi, zj),
                    _ => {
                        let t = zi[p - 1] - zj[p - 1];
                        kij * t * t
                    }
                };
                k[j * n + i] = v;
                k[i * n + j] = v;
            }
        }
        k
    }

    /// The inputs divided by their length scales, row-major like `x`.
    pub(crate) fn scale(&self, x: &Matrix) -> Vec<f64> {
        let ls = self.length_scales();
        let d = x.n_cols();
        let inv: Vec<f64> = (0..d)
            .map(|j| 1.0 / if ls.len() == 1 { ls[0] } else { ls[j] })
            .collect();
        x.as_slice()
            .iter()
            .enumerate()
            .map(|(k, v)| v * inv[k % d])
            .collect()
    }

    /// One pass over the pairs i >= j of the n training points that contracts the derivative
    /// matrices ∂K/∂θ_p with a symmetric weight matrix and, optionally, multiplies them by a
    /// vector, without forming any ∂K/∂θ_p:
    ///
    /// - `traces[p] = Σ_ij W_ij (∂K/∂θ_p)_ij`, W read from the lower triangle of `w` (column-
    ///   major, order n);
    /// - if `u` is given, `products[p * n .. (p + 1) * n] = (∂K/∂θ_p) u`.
    ///
    /// `z` are the scaled inputs ([`Rbf::scale`]) and `k` the kernel matrix (lower triangle read)
    /// of the same hyper-parameters. Cost O(n² d), against the O(n³) factorisations around it.
    // The inputs belong together (one pass, one set of buffers); a struct for them would only
    // rename the arguments.
    #[allow(clippy::too_many_arguments)]
    pub(crate) fn gradient_pass(
        &self,
        z: &[f64],
        d: usize,
        k: &[f64],
        w: &[f64],
        u: Option<&[f64]>,
        traces: &mut [f64],
        products: &mut [f64],
    ) {
        let iso = self.length_scales().len() == 1;
        // As in `gram_scaled`: constant point lengths (and so constant hyper-parameter counts)
        // for the toolkit's feature sets, the same arithmetic in the same order.
        match (d, iso) {
            (4, true) => self.gradient_rows::<4, 2>(z, d, k, w, u, traces, products),
            (4, false) => self.gradient_rows::<4, 5>(z, d, k, w, u, traces, products),
            (6, true) => self.gradient_rows::<6, 2>(z, d, k, w, u, traces, products),
            (6, false) => self.gradient_rows::<6, 7>(z, d, k, w, u, traces, products),
            _ => self.gradient_rows::<0, 0>(z, d, k, w, u, traces, products),
        }
    }

    /// [`Self::gradient_pass`] for points of `D` coordinates and `NP` hyper-parameters (0: of
    /// `d`, and as many as the kernel has).
    #[allow(clippy::too_many_arguments)]
    #[inline(always)]
    fn gradient_rows<const D: usize, const NP: usize>(
        &self,
        z: &[f64],
        d: usize,
        k: &[f64],
        w: &[f64],
        u: Option<&[f64]>,
        traces: &mut [f64],
        products: &mut [f64],
    ) {
        let d = if D > 0 { D } else { d };
        let n = z.len() / d;
        let np = if NP > 0 { NP } else { self.n_hyper() };
        let iso = self.length_scales().len() == 1;
        let traces = &mut traces[..np];
        traces.fill(0.0);
        if u.is_some() {
            products[..np * n].fill(0.0);
        }
        // Per-pair derivative factors D_p / K_ij: 1 for p = 0, squared scaled distances after;
        // on the stack where their number is a constant.
        let (mut on_stack, mut on_heap) = ([0.0; 8], Vec::new());
        let factor: &mut [f64] = if NP > 0 && NP <= on_stack.len() {
            &mut on_stack[..NP]
        } else {
            on_heap.resize(np, 0.0);
            &mut on_heap
        };
        factor[0] = 1.0;
        for (j, zj) in z.chunks_exact(d).enumerate() {
            // Diagonal: only ∂K_ii/∂ln σ_f² = σ_f² is non-zero.
            let kjj = k[j * n + j];
            traces[0] += w[j * n + j] * kjj;
            if let Some(u) = u {
                products[j] += kjj * u[j];
            }
            for (i, zi) in (j + 1..n).zip(z[(j + 1) * d..].chunks_exact(d)) {
                let kij = k[j * n + i];
                if iso {
                    factor[1] = sq_dist(zi, zj);
                } else {
                    for (f, (a, b)) in factor[1..].iter_mut().zip(zi.iter().zip(zj)) {
                        let t = a - b;
                        *f = t * t;
                    }
                }
                // Off-diagonal pairs count twice in the symmetric contraction.
                let wk = 2.0 * w[j * n + i] * kij;
                for (t, f) in traces.iter_mut().zip(&*factor) {
                    *t += wk * f;
                }
                if let Some(u) = u {
                    let (ui, uj) = (kij * u[i], kij * u[j]);
                    for (p, f) in factor.iter().enumerate() {
                        products[p * n + i] += f * uj;
                        products[p * n + j] += f * ui;
                    }
                }
            }
        }
    }
}

/// Squared Euclidean distance.
#[inline]
pub(crate) fn sq_dist(a: &[f64], b: &[f64]) -> f64 {
    a.iter()
        .zip(b)
        .map(|(x, y)| {
            let t = x - y;
            t * t
        })
        .sum()
}

/// Fills the lower triangle (column-major, order n) of the kernel matrix of the scaled inputs
/// `z` (row-major, `d` columns); the strict upper triangle is left alone.
pub(crate) fn gram_scaled(signal_variance: f64, z: &[f64], d: usize, k: &mut [f64]) {
    // The toolkit's feature sets (4 and 6 wrench components) get loops whose point length is a
    // constant, so that each distance unrolls: the same arithmetic in the same order.
    match d {
        4 => gram_rows::<4>(signal_variance, z, d, k),
        6 => gram_rows::<6>(signal_variance, z, d, k),
        _ => gram_rows::<0>(signal_variance, z, d, k),
    }
}

/// [`gram_scaled`] for points of `D` coordinates (`D` = 0: of `d`).
#[inline(always)]
fn gram_rows<const D: usize>(signal_variance: f64, z: &[f64], d: usize, k: &mut [f64]) {
    let d = if D > 0 { D } else { d };
    let n = z.len() / d;
    for (j, zj) in z.chunks_exact(d).enumerate() {
        let col = &mut k[j * n..(j + 1) * n];
        col[j] = signal_variance;
        for (c, zi) in col[j + 1..]
            .iter_mut()
            .zip(z[(j + 1) * d..].chunks_exact(d))
        {
            *c = signal_variance * (-0.5 * sq_dist(zi, zj)).exp();
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn x3() -> Matrix {
        Matrix::from_rows(&[[0.0, 1.0], [1.0, -0.5], [2.5, 0.3]]).unwrap()
    }

    #[test]
    fn eval_matches_formula_by_hand() {
        let k = Rbf::per_feature(2.0, vec![0.5, 2.0]);
        // ((1-0)/0.5)² + ((-0.5-1)/2)² = 4 + 0.5625
        let want = 2.0 * (-0.5f64 * 4.5625).exp();
        assert!((k.eval(&[0.0, 1.0], &[1.0, -0.5]) - want).abs() < 1e-15);
        let iso = Rbf::isotropic(1.5, 0.7);
        let want = 1.5 * (-0.5f64 * (1.0 + 2.25) / 0.49).exp();
        assert!((iso.eval(&[0.0, 1.0], &[1.0, -0.5]) - want).abs() < 1e-15);
    }

    #[test]
    fn gram_and_cross_agree_with_eval() {
        let x = x3();
        let k = Rbf::per_feature(1.3, vec![0.8, 1.7]);
        let g = k.gram(&x);
        let c = k.cross(&x, &x);
        for i in 0..3 {
            for j in 0..3 {
                let e = k.eval(x.row(i), x.row(j));
                assert!((g[j * 3 + i] - e).abs() < 1e-15);
                assert!((c.get(i, j) - e).abs() < 1e-15);
            }
        }
    }

    #[test]
    fn derivatives_match_finite_differences() {
        let x = x3();
        for k in [
            Rbf::per_feature(1.3, vec![0.8, 1.7]),
            Rbf::isotropic(0.6, 1.1),
        ] {
            let theta = k.log_hyper();
            for p in 0..k.n_hyper() {
                let h = 1e-6;
                let mut tp = theta.clone();
                tp[p] += h;
                let mut tm = theta.clone();
                tm[p] -= h;
                let (gp, gm) = (
                    k.with_log_hyper(&tp).gram(&x),
                    k.with_log_hyper(&tm).gram(&x),
                );
                let dk = k.gram_derivative(&x, p);
                for e in 0..9 {
                    let fd = (gp[e] - gm[e]) / (2.0 * h);
                    assert!(
                        (fd - dk[e]).abs() < 1e-8,
                        "p {p} entry {e}: {fd} vs {}",
                        dk[e]
                    );
                }
            }
        }
    }

    #[test]
    fn gradient_pass_equals_dense_contraction() {
        let x = Matrix::from_rows(&[[0.0, 1.0], [1.0, -0.5], [2.5, 0.3], [-1.0, 0.2]]).unwrap();
        let n = 4;
        let w_full: Vec<f64> = (0..16)
            .map(|e| {
                let (i, j) = (e % 4, e / 4);
                ((i + j) as f64 * 0.3).sin() + 0.1 * (i * j) as f64
            })
            .collect();
        let u = [0.3, -1.2, 0.7, 2.0];
        for k in [
            Rbf::per_feature(1.3, vec![0.8, 1.7]),
            Rbf::isotropic(0.6, 1.1),
        ] {
            let z = k.scale(&x);
            let g = k.gram(&x);
            let np = k.n_hyper();
            let mut traces = vec![0.0; np];
            let mut prods = vec![0.0; np * n];
            k.gradient_pass(&z, 2, &g, &w_full, Some(&u), &mut traces, &mut prods);
            for p in 0..np {
                let dk = k.gram_derivative(&x, p);
                let want: f64 = (0..16).map(|e| w_full[e] * dk[e]).sum();
                assert!((traces[p] - want).abs() < 1e-12, "trace {p}");
                for i in 0..n {
                    let want: f64 = (0..n).map(|j| dk[j * n + i] * u[j]).sum();
                    assert!((prods[p * n + i] - want).abs() < 1e-12, "product {p} {i}");
                }
            }
        }
    }

    #[test]
    fn constant_point_lengths_give_the_general_loops_bits() {
        use rand::{RngExt, SeedableRng};
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(3);
        for d in [4, 6] {
            let n = 23;
            let data: Vec<f64> = (0..n * d).map(|_| rng.random_range(-2.0..2.0)).collect();
            let x = Matrix::new(n, d, data).unwrap();
            let w: Vec<f64> = (0..n * n).map(|_| rng.random_range(-1.0..1.0)).collect();
            let u: Vec<f64> = (0..n).map(|_| rng.random_range(-1.0..1.0)).collect();
            let ard = (0..d).map(|i| 0.5 + 0.3 * i as f64).collect();
            for k in [Rbf::isotropic(1.7, 0.9), Rbf::per_feature(0.8, ard)] {
                let z = k.scale(&x);
                let (mut fast, mut general) = (vec![0.0; n * n], vec![0.0; n * n]);
                gram_scaled(k.signal_variance, &z, d, &mut fast);
                gram_rows::<0>(k.signal_variance, &z, d, &mut general);
                assert_eq!(fast, general, "gram, d = {d}");
                let np = k.n_hyper();
                let g = general_gram(&k, &z, d);
                let mut fast = (vec![0.0; np], vec![0.0; np * n]);
                let mut general = (vec![0.0; np], vec![0.0; np * n]);
                k.gradient_pass(&z, d, &g, &w, Some(&u), &mut fast.0, &mut fast.1);
                k.gradient_rows::<0, 0>(&z, d, &g, &w, Some(&u), &mut general.0, &mut general.1);
                assert_eq!(
                    fast, general,
                    "gradient pass, d = {d}, {} hyper-parameters",
                    np
                );
            }
        }
    }

    fn general_gram(k: &Rbf, z: &[f64], d: usize) -> Vec<f64> {
        let n = z.len() / d;
        let mut g = vec![0.0; n * n];
        gram_rows::<0>(k.signal_variance, z, d, &mut g);
        g
    }

    #[test]
    fn check_rejects_bad_values() {
        assert!(Rbf::isotropic(0.0, 1.0).check(None).is_err());
        assert!(Rbf::isotropic(1.0, f64::NAN).check(None).is_err());
        assert!(matches!(
            Rbf::per_feature(1.0, vec![1.0; 3]).check(Some(4)),
            Err(LearnError::FeatureCount {
                expected: 4,
                got: 3,
                ..
            })
        ));
        assert!(Rbf::per_feature(1.0, vec![1.0; 4]).check(Some(4)).is_ok());
        assert!(Interval::new(2.0, 1.0).check("b").is_err());
    }

    #[test]
    fn log_hyper_round_trip() {
        let k = Rbf::per_feature(2.5, vec![0.3, 4.0]);
        let back = k.with_log_hyper(&k.log_hyper());
        assert!((back.signal_variance - 2.5).abs() < 1e-14);
        assert!((back.length_scales()[1] - 4.0).abs() < 1e-14);
    }
}
