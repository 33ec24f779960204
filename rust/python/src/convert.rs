//! numpy arrays to and from the core's types, with the checks of their
//! shapes that the core leaves to its caller.

use cre_core::fem::forward::{PointTerms, RowOperator};
use cre_core::linalg::pattern::Pattern;
use faer::{c64, Mat, MatMut};
use numpy::ndarray::Array2;
use numpy::{
    IntoPyArray, PyArray1, PyArray2, PyReadonlyArray1, PyReadonlyArray2, PyUntypedArrayMethods,
};
use pyo3::prelude::*;

use crate::errors::{CoreError, OrPyErr};

/// The CSR arrays `(indptr, indices, data)` of a row operator, as numpy gives them.
pub type CsrArrays<'a> = (
    PyReadonlyArray1<'a, i64>,
    PyReadonlyArray1<'a, i64>,
    PyReadonlyArray1<'a, f64>,
);

/// A row operator from its CSR arrays, checked to be one with columns in
/// `0..n_cols` (`what` names it in the error).
pub fn row_operator(
    (indptr, indices, data): CsrArrays<'_>,
    n_cols: usize,
    what: &str,
) -> PyResult<RowOperator> {
    let rows = RowOperator {
        indptr: indptr.as_array().iter().map(|&i| i as usize).collect(),
        indices: indices.as_array().iter().map(|&i| i as usize).collect(),
        data: data.as_array().to_vec(),
    };
    check_row_operator(&rows, n_cols, what)?;
    Ok(rows)
}

/// Rejects CSR arrays whose pointers do not index their entries or whose
/// columns are not dofs.
fn check_row_operator(rows: &RowOperator, n_cols: usize, what: &str) -> PyResult<()> {
    let n = rows.indices.len();
    let ok = !rows.indptr.is_empty()
        && rows.indptr[0] == 0
        && rows.indptr.windows(2).all(|w| w[0] <= w[1])
        && *rows.indptr.last().unwrap() == n
        && rows.data.len() == n;
    if !ok {
        return Err(CoreError::new_err(format!(
            "{what}: indptr, indices and data do not form a CSR matrix"
        )));
    }
    if let Some(&j) = rows.indices.iter().find(|&&j| j >= n_cols) {
        return Err(CoreError::new_err(format!(
            "{what}: column {} is not a dof of the model (0..{n_cols})",
            j as i64
        )));
    }
    Ok(())
}

/// The terms `n_k n_kᵀ` of point admittances at the rows `N(x_k)` (none
/// without rows).
pub fn point_terms(pattern: &Pattern, points: Option<CsrArrays<'_>>) -> PyResult<PointTerms> {
    match points {
        None => Ok(PointTerms::default()),
        Some(arrays) => {
            let rows = row_operator(arrays, pattern.n, "the point rows")?;
            PointTerms::new(pattern, &rows).py()
        }
    }
}

/// The rows of a 2-D complex array.
pub fn complex_rows(a: &PyReadonlyArray2<'_, c64>) -> Vec<Vec<c64>> {
    a.as_array()
        .rows()
        .into_iter()
        .map(|r| r.to_vec())
        .collect()
}

/// An array with one row per dof must have as many rows as there are dofs.
pub fn check_rows(what: &str, rows: usize, owner: &str, dofs: usize) -> PyResult<()> {
    if rows == dofs {
        return Ok(());
    }
    Err(CoreError::new_err(format!(
        "{what} has {rows} rows, {owner} has {dofs} dofs"
    )))
}

/// Item `m` of a list with one item per patch, or an error naming the range.
pub fn patch_item<T>(items: &[T], m: usize) -> PyResult<&T> {
    items.get(m).ok_or_else(|| {
        CoreError::new_err(format!(
            "patch index {m} is out of range 0..{}",
            items.len()
        ))
    })
}

/// Solves a system for the columns of `rhs` (n × k): the rows are checked
/// against the order `n` of `owner` (named in the error), the columns copied into faer's
/// storage, solved in place by `solve` with the GIL released, and copied back.
pub fn solve_columns<'py, T>(
    py: Python<'py>,
    rhs: PyReadonlyArray2<'_, T>,
    owner: &str,
    n: usize,
    solve: impl FnOnce(MatMut<'_, T>) -> PyResult<()> + Send,
) -> PyResult<Bound<'py, PyArray2<T>>>
where
    T: numpy::Element + Copy + Send,
{
    let b = rhs.as_array();
    check_rows("the right-hand side", b.shape()[0], owner, n)?;
    let mut x = Mat::from_fn(b.shape()[0], b.shape()[1], |i, j| b[(i, j)]);
    py.detach(|| solve(x.as_mut()))?;
    Ok(Array2::from_shape_fn((x.nrows(), x.ncols()), |(i, j)| x[(i, j)]).into_pyarray(py))
}

/// Indices as an int64 array.
pub fn usize_array<'py>(py: Python<'py>, v: &[usize]) -> Bound<'py, PyArray1<i64>> {
    v.iter()
        .map(|&i| i as i64)
        .collect::<Vec<_>>()
        .into_pyarray(py)
}

/// A complex matrix as a numpy array.
pub fn to_numpy<'py>(py: Python<'py>, m: &Mat<c64>) -> Bound<'py, PyArray2<c64>> {
    Array2::from_shape_fn((m.nrows(), m.ncols()), |(i, j)| m[(i, j)]).into_pyarray(py)
}

/// Pairs `[re, im]` (gradients in the real and imaginary parts) as an
/// array of shape (n, 2).
pub fn pairs<'py>(py: Python<'py>, v: &[[f64; 2]]) -> Bound<'py, PyArray2<f64>> {
    Array2::from_shape_fn((v.len(), 2), |(i, k)| v[i][k]).into_pyarray(py)
}

/// A C-contiguous 2-D array as a row-major slice with its shape, or an error
/// naming it.
pub fn row_major<'a, T: numpy::Element>(
    what: &str,
    a: &'a PyReadonlyArray2<'_, T>,
) -> PyResult<(&'a [T], usize, usize)> {
    let [rows, cols] = [a.shape()[0], a.shape()[1]];
    // `as_slice` also takes Fortran order, which would read the transpose.
    let s = a
        .as_slice()
        .ok()
        .filter(|_| a.is_c_contiguous())
        .ok_or_else(|| CoreError::new_err(format!("{what} must be a C-contiguous array")))?;
    Ok((s, rows, cols))
}
