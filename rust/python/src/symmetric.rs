//! The class `SymmetricFactor`: the dense complex-symmetric `LDLᵀ` of a
//! reduced system `Σ_t c_t A_t`, with the combination itself.

use std::sync::Arc;

use cre_core::rom::dense_ldlt::{DenseLdlt, SpareBuffers};
use faer::c64;
use numpy::ndarray::Array2;
use numpy::{IntoPyArray, PyArray2, PyReadonlyArray1, PyReadonlyArray2, PyUntypedArrayMethods};
use pyo3::prelude::*;

use crate::convert::solve_columns;
use crate::errors::CoreError;

/// The terms of `Σ_t c_t A_t` as contiguous slices of one shape, checked.
pub(crate) fn combination_terms<'a>(
    what: &str,
    matrices: &'a [PyReadonlyArray2<'_, f64>],
    c: &[c64],
) -> PyResult<(Vec<&'a [f64]>, [usize; 2])> {
    if matrices.len() != c.len() || matrices.is_empty() {
        return Err(CoreError::new_err(format!(
            "{what} needs one coefficient per matrix and at least one matrix, \
             got {} matrices and {} coefficients",
            matrices.len(),
            c.len()
        )));
    }
    let shape = [matrices[0].shape()[0], matrices[0].shape()[1]];
    if let Some(bad) = matrices.iter().position(|m| m.shape() != shape) {
        return Err(CoreError::new_err(format!(
            "{what}: matrix {bad} has shape {:?}, the first {shape:?}",
            matrices[bad].shape()
        )));
    }
    let slices = matrices
        .iter()
        .map(|m| m.as_slice())
        .collect::<Result<Vec<_>, _>>()?;
    Ok((slices, shape))
}

/// `Σ_t c_t A_t` for real matrices `A_t` of one shape and complex `c_t`.
#[pyfunction]
pub fn complex_combination<'py>(
    py: Python<'py>,
    matrices: Vec<PyReadonlyArray2<'py, f64>>,
    coefficients: PyReadonlyArray1<'py, c64>,
) -> PyResult<Bound<'py, PyArray2<c64>>> {
    let c = coefficients.as_slice()?;
    let (slices, shape) = combination_terms("complex_combination", &matrices, c)?;
    let out = py.detach(|| cre_core::linalg::dense::complex_combination(&slices, c));
    Ok(Array2::from_shape_vec((shape[0], shape[1]), out)
        .unwrap()
        .into_pyarray(py))
}

/// `L D Lᵀ` of a dense complex-symmetric `Σ_t c_t A_t` (see `dense_ldlt`).
#[pyclass(module = "cre._core", frozen)]
pub struct SymmetricFactor {
    pub(crate) inner: DenseLdlt,
}

#[pymethods]
impl SymmetricFactor {
    /// `max_i (|L||D||Lᵀ|)_ii / max |Z|`, the bound of the backward error.
    #[getter]
    fn growth(&self) -> f64 {
        self.inner.growth()
    }

    /// Solves `Z x = b` for the columns of `rhs` (n × k, complex).
    fn solve<'py>(
        &self,
        py: Python<'py>,
        rhs: PyReadonlyArray2<'_, c64>,
    ) -> PyResult<Bound<'py, PyArray2<c64>>> {
        solve_columns(py, rhs, "the factor", self.inner.n(), |x| {
            self.inner.solve_in_place(x);
            Ok(())
        })
    }
}

/// The storage that factors of one order leave behind for the next (held by
/// the operators of a reduced basis, see `rom::dense_ldlt::SpareBuffers`).
#[pyclass(module = "cre._core", frozen)]
pub struct DenseBuffers {
    pub(crate) inner: Arc<SpareBuffers>,
}

#[pymethods]
impl DenseBuffers {
    #[new]
    fn new() -> Self {
        DenseBuffers {
            inner: Arc::default(),
        }
    }
}

/// `LDLᵀ` of `Σ_t c_t A_t` for real symmetric `A_t` (only their lower
/// triangles are read); `None` when a pivot is zero or not finite. With
/// `buffers`, the factor's storage comes from them and returns to them.
#[pyfunction]
#[pyo3(signature = (matrices, coefficients, buffers = None))]
pub fn symmetric_factor(
    py: Python<'_>,
    matrices: Vec<PyReadonlyArray2<'_, f64>>,
    coefficients: PyReadonlyArray1<'_, c64>,
    buffers: Option<&DenseBuffers>,
) -> PyResult<Option<SymmetricFactor>> {
    let c = coefficients.as_slice()?;
    let (slices, [n, m]) = combination_terms("symmetric_factor", &matrices, c)?;
    if n != m {
        return Err(CoreError::new_err(format!(
            "symmetric_factor needs square matrices, got {n} × {m}"
        )));
    }
    let inner = py.detach(|| DenseLdlt::factor(&slices, c, n, buffers.map(|b| &b.inner)));
    Ok(inner.map(|inner| SymmetricFactor { inner }))
}
