//! The class `ShiftedFactor`: the real factor that builds and checks a
//! reduced basis.

use cre_core::rom::shifted;
use numpy::{PyArray2, PyReadonlyArray2};
use pyo3::prelude::*;

use crate::convert::solve_columns;
use crate::discretization::Discretization;
use crate::errors::OrPyErr;

/// A Cholesky factor of `K − σ M₀` (σ < 0), kept alive between solves so that
/// shift-invert Lanczos and the static corrections share one factorization.
#[pyclass(module = "cre._core", frozen)]
pub struct ShiftedFactor {
    inner: shifted::ShiftedFactor,
}

#[pymethods]
impl ShiftedFactor {
    #[getter]
    fn sigma(&self) -> f64 {
        self.inner.sigma()
    }

    /// Solves `(K − σ M₀) x = b` for the columns of `rhs` (n_dofs × k, real).
    fn solve<'py>(
        &self,
        py: Python<'py>,
        rhs: PyReadonlyArray2<'_, f64>,
    ) -> PyResult<Bound<'py, PyArray2<f64>>> {
        solve_columns(py, rhs, "the factor", self.inner.n(), |x| {
            self.inner.solve_in_place(x).py()
        })
    }
}

/// Factorizes `K − σ M₀` of a discretization (σ in 1/m², < 0).
#[pyfunction]
pub fn factor_shifted(
    py: Python<'_>,
    disc: &Discretization,
    sigma: f64,
) -> PyResult<ShiftedFactor> {
    let model = &disc.inner;
    let fill = model.fill_ordering();
    let inner = py
        .detach(|| shifted::ShiftedFactor::try_new(&model.ops, sigma, fill))
        .py()?;
    Ok(ShiftedFactor { inner })
}
