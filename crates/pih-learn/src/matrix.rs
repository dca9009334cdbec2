//! A dense, row-major feature matrix: one sample a row, one feature a column. It is the input
//! type of every model; it knows nothing of what the features mean.

use serde::{Deserialize, Serialize};

use crate::error::LearnError;

/// Dense row-major matrix of `f64`, `n_rows` samples by `n_cols` features.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(try_from = "MatrixRepr", into = "MatrixRepr")]
pub struct Matrix {
    n_rows: usize,
    n_cols: usize,
    data: Vec<f64>,
}

/// Serialised form: the shape travels with the data and is checked on load.
#[derive(Serialize, Deserialize)]
struct MatrixRepr {
    n_rows: usize,
    n_cols: usize,
    data: Vec<f64>,
}

impl TryFrom<MatrixRepr> for Matrix {
    type Error = LearnError;
    fn try_from(r: MatrixRepr) -> Result<Self, LearnError> {
        Matrix::new(r.n_rows, r.n_cols, r.data)
    }
}

impl From<Matrix> for MatrixRepr {
    fn from(m: Matrix) -> Self {
        MatrixRepr {
            n_rows: m.n_rows,
            n_cols: m.n_cols,
            data: m.data,
        }
    }
}

impl Matrix {
    /// A matrix from its row-major `data`, which must hold `n_rows * n_cols` values.
    pub fn new(n_rows: usize, n_cols: usize, data: Vec<f64>) -> Result<Self, LearnError> {
        super::error::check_len("matrix data", n_rows * n_cols, data.len())?;
        Ok(Matrix {
            n_rows,
            n_cols,
            data,
        })
    }

    /// An `n_rows` by `n_cols` matrix of zeros.
    pub fn zeros(n_rows: usize, n_cols: usize) -> Self {
        Matrix {
            n_rows,
            n_cols,
            data: vec![0.0; n_rows * n_cols],
        }
    }

    /// A matrix from rows of equal length (an empty slice gives a 0 by 0 matrix).
    pub fn from_rows<R: AsRef<[f64]>>(rows: &[R]) -> Result<Self, LearnError> {
        let n_cols = rows.first().map_or(0, |r| r.as_ref().len());
        let mut data = Vec::with_capacity(rows.len() * n_cols);
        for (row, r) in rows.iter().enumerate() {
            let r = r.as_ref();
            if r.len() != n_cols {
                return Err(LearnError::RaggedRows {
                    row,
                    expected: n_cols,
                    got: r.len(),
                });
            }
            data.extend_from_slice(r);
        }
        Ok(Matrix {
            n_rows: rows.len(),
            n_cols,
            data,
        })
    }

    /// Number of rows (samples).
    pub fn n_rows(&self) -> usize {
        self.n_rows
    }

    /// Number of columns (features).
    pub fn n_cols(&self) -> usize {
        self.n_cols
    }

    /// Row `i` (sample `i`).
    pub fn row(&self, i: usize) -> &[f64] {
        &self.data[i * self.n_cols..(i + 1) * self.n_cols]
    }

    /// Row `i`, mutable.
    pub fn row_mut(&mut self, i: usize) -> &mut [f64] {
        &mut self.data[i * self.n_cols..(i + 1) * self.n_cols]
    }

    /// Iterator over the rows.
    pub fn rows(&self) -> impl ExactSizeIterator<Item = &[f64]> + '_ {
        // `max(1)` keeps `chunks_exact` legal for a matrix with no columns.
        let n = self.n_rows;
        self.data.chunks_exact(self.n_cols.max(1)).take(n)
    }

    /// Value at row `i`, column `j`.
    pub fn get(&self, i: usize, j: usize) -> f64 {
        self.data[i * self.n_cols + j]
    }

    /// Column `j` as a new vector.
    pub fn column(&self, j: usize) -> Vec<f64> {
        (0..self.n_rows).map(|i| self.get(i, j)).collect()
    }

    /// The row-major data.
    pub fn as_slice(&self) -> &[f64] {
        &self.data
    }

    /// The rows whose indices are listed, in that order (indices may repeat).
    pub fn select_rows(&self, indices: &[usize]) -> Matrix {
        let mut data = Vec::with_capacity(indices.len() * self.n_cols);
        for &i in indices {
            data.extend_from_slice(self.row(i));
        }
        Matrix {
            n_rows: indices.len(),
            n_cols: self.n_cols,
            data,
        }
    }

    /// The columns whose indices are listed, in that order.
    pub fn select_columns(&self, columns: &[usize]) -> Matrix {
        let mut data = Vec::with_capacity(self.n_rows * columns.len());
        for r in self.rows() {
            data.extend(columns.iter().map(|&j| r[j]));
        }
        Matrix {
            n_rows: self.n_rows,
            n_cols: columns.len(),
            data,
        }
    }

    /// Fails with [`LearnError::NonFinite`] at the first NaN or infinite entry.
    pub fn check_finite(&self, what: &'static str) -> Result<(), LearnError> {
        match self.data.iter().position(|x| !x.is_finite()) {
            None => Ok(()),
            Some(k) => Err(LearnError::NonFinite {
                what,
                row: k / self.n_cols,
                column: k % self.n_cols,
                value: self.data[k],
            }),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rows_columns_and_selection() {
        let m = Matrix::from_rows(&[[1.0, 2.0], [3.0, 4.0], [5.0, 6.0]]).unwrap();
        assert_eq!((m.n_rows(), m.n_cols()), (3, 2));
        assert_eq!(m.row(1), &[3.0, 4.0]);
        assert_eq!(m.column(1), vec![2.0, 4.0, 6.0]);
        assert_eq!(m.select_rows(&[2, 0]).as_slice(), &[5.0, 6.0, 1.0, 2.0]);
        assert_eq!(m.select_columns(&[1]).as_slice(), &[2.0, 4.0, 6.0]);
        assert_eq!(m.rows().count(), 3);
    }

    #[test]
    fn ragged_rows_and_bad_shape_are_errors() {
        let e = Matrix::from_rows(&[vec![1.0, 2.0], vec![3.0]]).unwrap_err();
        assert_eq!(
            e,
            LearnError::RaggedRows {
                row: 1,
                expected: 2,
                got: 1
            }
        );
        assert!(Matrix::new(2, 2, vec![0.0; 3]).is_err());
    }

    #[test]
    fn non_finite_entry_is_located() {
        let m = Matrix::from_rows(&[[1.0, 2.0], [3.0, f64::NAN]]).unwrap();
        match m.check_finite("x").unwrap_err() {
            LearnError::NonFinite { row, column, .. } => assert_eq!((row, column), (1, 1)),
            e => panic!("wrong error {e:?}"),
        }
    }

    #[test]
    fn serde_round_trip_checks_shape() {
        let m = Matrix::from_rows(&[[1.5, -2.0]]).unwrap();
        let s = serde_json::to_string(&m).unwrap();
        assert_eq!(serde_json::from_str::<Matrix>(&s).unwrap(), m);
        let bad = r#"{"n_rows":2,"n_cols":2,"data":[1.0]}"#;
        assert!(serde_json::from_str::<Matrix>(bad).is_err());
    }
}
