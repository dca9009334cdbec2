//! Thin wrappers over faer for the dense n x n algebra of the Gaussian processes: Cholesky
//! factorisation, triangular solves, the inverse from a factor, symmetric products.
//!
//! Matrices are plain `Vec<f64>` buffers in column-major order (for the symmetric kernel matrices
//! row- and column-major coincide), viewed as faer matrices without copying, so that the kernel
//! code can fill them with its own fused loops. Everything runs sequentially (`Par::Seq`): the
//! crate parallelises over restarts and trees instead, which keeps results independent of the
//! thread count.

use faer::dyn_stack::{MemBuffer, MemStack, StackReq};
use faer::linalg::cholesky::llt;
use faer::{MatMut, MatRef, Par};

/// Reusable scratch memory for faer's factorisation and inverse of an `n` x `n` matrix, so that
/// repeated evaluations during hyper-parameter search do not allocate it again.
pub(crate) struct Scratch {
    buf: MemBuffer,
}

impl Scratch {
    /// Scratch for matrices of order `n`.
    pub(crate) fn new(n: usize) -> Self {
        let req = StackReq::any_of(&[
            llt::factor::cholesky_in_place_scratch::<f64>(n, Par::Seq, Default::default()),
            llt::inverse::inverse_scratch::<f64>(n, Par::Seq),
        ]);
        Scratch {
            buf: MemBuffer::new(req),
        }
    }
}

fn view(a: &[f64], n: usize) -> MatRef<'_, f64> {
    MatRef::from_column_major_slice(a, n, n)
}

fn view_mut(a: &mut [f64], n: usize) -> MatMut<'_, f64> {
    MatMut::from_column_major_slice_mut(a, n, n)
}

/// Overwrites the lower triangle of the symmetric positive definite `a` (order `n`) with its
/// Cholesky factor L (A = L Lᵀ); the strict upper triangle is left as it was. Returns the index
/// of the failing pivot if `a` is not numerically positive definite.
pub(crate) fn cholesky_in_place(
    a: &mut [f64],
    n: usize,
    scratch: &mut Scratch,
) -> Result<(), usize> {
    let stack = MemStack::new(&mut scratch.buf);
    llt::factor::cholesky_in_place(
        view_mut(a, n),
        Default::default(),
        Par::Seq,
        stack,
        Default::default(),
    )
    .map(|_| ())
    .map_err(|e| match e {
        llt::factor::LltError::NonPositivePivot { index } => index,
    })
}

/// Solves L X = B in place for the lower-triangular factor `l` (order `n`); `b` holds the
/// right-hand sides column-major, `b.len() / n` of them.
pub(crate) fn solve_lower_in_place(l: &[f64], n: usize, b: &mut [f64]) {
    let m = b.len() / n;
    faer::linalg::triangular_solve::solve_lower_triangular_in_place(
        view(l, n),
        MatMut::from_column_major_slice_mut(b, n, m),
        Par::Seq,
    );
}

/// Solves Lᵀ X = B in place (see [`solve_lower_in_place`]).
pub(crate) fn solve_lower_transpose_in_place(l: &[f64], n: usize, b: &mut [f64]) {
    let m = b.len() / n;
    faer::linalg::triangular_solve::solve_upper_triangular_in_place(
        view(l, n).transpose(),
        MatMut::from_column_major_slice_mut(b, n, m),
        Par::Seq,
    );
}

/// Solves (L Lᵀ) X = B in place.
pub(crate) fn cholesky_solve_in_place(l: &[f64], n: usize, b: &mut [f64]) {
    solve_lower_in_place(l, n, b);
    solve_lower_transpose_in_place(l, n, b);
}

/// Writes the lower triangle of the symmetric inverse (L Lᵀ)⁻¹ into `out` (order `n`); the
/// strict upper triangle of `out` is left as it was. The gradient passes read only the lower
/// triangle, which saves mirroring n²/2 entries with a cache-hostile stride.
pub(crate) fn inverse_lower_from_cholesky(
    l: &[f64],
    n: usize,
    out: &mut [f64],
    scratch: &mut Scratch,
) {
    let stack = MemStack::new(&mut scratch.buf);
    llt::inverse::inverse(view_mut(out, n), view(l, n), Par::Seq, stack);
}

/// Copies the lower triangle of the column-major `a` (order `n`) onto its upper triangle.
pub(crate) fn mirror_lower(a: &mut [f64], n: usize) {
    for j in 0..n {
        for i in j + 1..n {
            a[i * n + j] = a[j * n + i];
        }
    }
}

#[cfg(test)]
/// y = A x for the full (both triangles stored) matrix `a` of order `n`.
pub(crate) fn matvec(a: &[f64], n: usize, x: &[f64], y: &mut [f64]) {
    faer::linalg::matmul::matmul(
        MatMut::from_column_major_slice_mut(y, n, 1),
        faer::Accum::Replace,
        view(a, n),
        MatRef::from_column_major_slice(x, n, 1),
        1.0,
        Par::Seq,
    );
}

/// y = A x for the symmetric `a` of order `n` of which only the lower triangle (column-major) is
/// read: each column is read once, as an axpy below the diagonal and a dot product for the
/// mirrored row, so a kernel matrix never needs its upper triangle filled.
pub(crate) fn sym_lower_matvec(a: &[f64], n: usize, x: &[f64], y: &mut [f64]) {
    y[..n].fill(0.0);
    for j in 0..n {
        let col = &a[j * n + j..(j + 1) * n];
        let xj = x[j];
        let mut acc = col[0] * xj;
        for ((c, xi), yi) in col[1..].iter().zip(&x[j + 1..n]).zip(&mut y[j + 1..n]) {
            *yi += c * xj;
            acc += c * xi;
        }
        y[j] += acc;
    }
}

/// Σ ln L_ii: half the log-determinant of L Lᵀ.
pub(crate) fn half_log_det(l: &[f64], n: usize) -> f64 {
    (0..n).map(|i| l[i * n + i].ln()).sum()
}

/// Dot product.
pub(crate) fn dot(a: &[f64], b: &[f64]) -> f64 {
    a.iter().zip(b).map(|(x, y)| x * y).sum()
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A = [[4, 2, 0.4], [2, 5, 1], [0.4, 1, 3]], positive definite.
    fn spd() -> Vec<f64> {
        vec![4.0, 2.0, 0.4, 2.0, 5.0, 1.0, 0.4, 1.0, 3.0]
    }

    #[test]
    fn cholesky_reconstructs_and_solves() {
        let a = spd();
        let mut l = a.clone();
        let mut s = Scratch::new(3);
        cholesky_in_place(&mut l, 3, &mut s).unwrap();
        // L Lᵀ == A on every entry, reading only the lower triangle of L.
        for i in 0..3 {
            for j in 0..3 {
                let v: f64 = (0..=i.min(j)).map(|k| l[k * 3 + i] * l[k * 3 + j]).sum();
                assert!((v - a[j * 3 + i]).abs() < 1e-12);
            }
        }
        let x = [1.0, -2.0, 0.5];
        let mut b = vec![0.0; 3];
        matvec(&a, 3, &x, &mut b);
        cholesky_solve_in_place(&l, 3, &mut b);
        for i in 0..3 {
            assert!((b[i] - x[i]).abs() < 1e-12);
        }
        let mut inv = vec![0.0; 9];
        inverse_lower_from_cholesky(&l, 3, &mut inv, &mut s);
        mirror_lower(&mut inv, 3);
        for i in 0..3 {
            for j in 0..3 {
                let v: f64 = (0..3).map(|k| a[k * 3 + i] * inv[j * 3 + k]).sum();
                assert!((v - f64::from(u8::from(i == j))).abs() < 1e-12);
            }
        }
        // det A = 4(15-1) - 2(6-0.4) + 0.4(2-2) = 44.8
        assert!((2.0 * half_log_det(&l, 3) - 44.8f64.ln()).abs() < 1e-12);
    }

    #[test]
    fn lower_triangle_matvec_matches_full() {
        let a = spd();
        let mut lower = a.clone();
        // Garbage in the strict upper triangle must not be read.
        lower[3] = f64::NAN;
        lower[6] = f64::NAN;
        lower[7] = f64::NAN;
        let x = [0.3, -1.0, 2.0];
        let (mut y1, mut y2) = (vec![0.0; 3], vec![0.0; 3]);
        matvec(&a, 3, &x, &mut y1);
        sym_lower_matvec(&lower, 3, &x, &mut y2);
        for i in 0..3 {
            assert!((y1[i] - y2[i]).abs() < 1e-14);
        }
    }

    #[test]
    fn indefinite_matrix_reports_pivot() {
        let mut a = vec![1.0, 2.0, 2.0, 1.0];
        let mut s = Scratch::new(2);
        assert_eq!(cholesky_in_place(&mut a, 2, &mut s), Err(1));
    }
}
