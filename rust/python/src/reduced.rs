//! Bindings of the reduced-order CRE: the shifted factor that builds and
//! checks a reduced basis, the facet densities of a multiplier computed
//! elsewhere, and the dense kernels of a reduced evaluation (`Z_r` and its
//! complex-symmetric `LDLᵀ`).

use faer::{c64, Mat, MatRef};
use numpy::ndarray::Array2;
use numpy::{
    IntoPyArray, PyArray1, PyArray2, PyReadonlyArray1, PyReadonlyArray2, PyUntypedArrayMethods,
};
use pyo3::prelude::*;

use super::{check_rows, solve_columns, CoreError, Discretization, OrPyErr};
use cre_core::cre;

/// A Cholesky factor of `K − σ M₀` (σ < 0), kept alive between solves so that
/// shift-invert Lanczos and the static corrections share one factorization.
#[pyclass(module = "cre._core", frozen)]
pub struct ShiftedFactor {
    inner: cre_core::rom::shifted::ShiftedFactor,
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
fn factor_shifted(py: Python<'_>, disc: &Discretization, sigma: f64) -> PyResult<ShiftedFactor> {
    let fill = disc.fill_ordering();
    let inner = py
        .detach(|| cre_core::rom::shifted::ShiftedFactor::try_new(&disc.ops, sigma, fill))
        .py()?;
    Ok(ShiftedFactor { inner })
}

/// Constitutive error density per facet of patch `m` for a multiplier
/// `Λ` (n_dofs × n_loads) obtained outside the core (a reduced solution).
#[pyfunction]
fn facet_densities<'py>(
    py: Python<'py>,
    disc: &Discretization,
    multiplier: PyReadonlyArray2<'_, c64>,
    m: usize,
) -> PyResult<Bound<'py, PyArray1<f64>>> {
    disc.patch_item(&disc.mesh.patches, m)?;
    let lam = multiplier.as_array();
    check_rows(
        "the multiplier",
        lam.shape()[0],
        "the model",
        disc.mesh.n_dofs(),
    )?;
    let lam = Mat::from_fn(lam.shape()[0], lam.shape()[1], |i, j| lam[(i, j)]);
    let out = py.detach(|| cre::facet_densities(&disc.mesh, &lam, m));
    Ok(out.into_pyarray(py))
}

/// The terms of `Σ_t c_t A_t` as contiguous slices of one shape, checked.
fn combination_terms<'a>(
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
fn complex_combination<'py>(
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
    inner: cre_core::rom::dense_ldlt::DenseLdlt,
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

/// `LDLᵀ` of `Σ_t c_t A_t` for real symmetric `A_t` (only their lower
/// triangles are read); `None` when a pivot is zero or not finite.
#[pyfunction]
fn symmetric_factor(
    py: Python<'_>,
    matrices: Vec<PyReadonlyArray2<'_, f64>>,
    coefficients: PyReadonlyArray1<'_, c64>,
) -> PyResult<Option<SymmetricFactor>> {
    let c = coefficients.as_slice()?;
    let (slices, [n, m]) = combination_terms("symmetric_factor", &matrices, c)?;
    if n != m {
        return Err(CoreError::new_err(format!(
            "symmetric_factor needs square matrices, got {n} × {m}"
        )));
    }
    let inner = py.detach(|| cre_core::rom::dense_ldlt::DenseLdlt::factor(&slices, c, n));
    Ok(inner.map(|inner| SymmetricFactor { inner }))
}

/// A complex matrix as a numpy array.
fn to_numpy<'py>(py: Python<'py>, m: &Mat<c64>) -> Bound<'py, PyArray2<c64>> {
    Array2::from_shape_fn((m.nrows(), m.ncols()), |(i, j)| m[(i, j)]).into_pyarray(py)
}

/// A C-contiguous 2-D array as a row-major slice with its shape, or an error
/// naming it.
fn row_major<'a, T: numpy::Element>(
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

/// Path (C) on dense reduced operators in one call (see
/// `cre_core::rom::path_c`). `loads` is r × n_loads, `sensors` n_sensors × r,
/// `measured` n_loads × n_sensors; `less_reliable` and every form matrix are
/// symmetric r × r; `free_gain` flags the loads whose best gain is fitted.
/// Returns `None` when the `LDLᵀ` is refused, else a dict of the fields,
/// `e2`, `noise_floor`, `gain`, `forms` and the factor.
#[pyfunction]
#[pyo3(signature = (matrices, coefficients, loads, sensors, less_reliable, measured, weights,
                    beta, forms, growth_limit, frequency, free_gain = None))]
#[allow(clippy::too_many_arguments)]
fn reduced_path_c<'py>(
    py: Python<'py>,
    matrices: Vec<PyReadonlyArray2<'py, f64>>,
    coefficients: PyReadonlyArray1<'py, c64>,
    loads: PyReadonlyArray2<'py, c64>,
    sensors: PyReadonlyArray2<'py, f64>,
    less_reliable: PyReadonlyArray2<'py, f64>,
    measured: PyReadonlyArray2<'py, c64>,
    weights: PyReadonlyArray1<'py, f64>,
    beta: f64,
    forms: Vec<PyReadonlyArray2<'py, f64>>,
    growth_limit: f64,
    frequency: f64,
    free_gain: Option<Vec<bool>>,
) -> PyResult<Option<Bound<'py, pyo3::types::PyDict>>> {
    let free_gain = free_gain.unwrap_or_default();
    let c = coefficients.as_slice()?;
    let (slices, _) = combination_terms("reduced_path_c", &matrices, c)?;
    let (f, r, nl) = row_major("the reduced loads", &loads)?;
    let (p, ns, pc) = row_major("the reduced sensor operator", &sensors)?;
    let (bl, br, bc) = row_major("the less reliable boundary mass", &less_reliable)?;
    let (m, ml, ms) = row_major("the measured pressures", &measured)?;
    let form_slices = forms
        .iter()
        .map(|b| row_major("a form matrix", b))
        .collect::<PyResult<Vec<_>>>()?;
    // The symmetric matrices are read column by column (faster products):
    // for them the two storage orders are the same matrix.
    let form_refs: Vec<MatRef<'_, f64>> = form_slices
        .iter()
        .map(|&(s, rows, cols)| MatRef::from_column_major_slice(s, rows, cols))
        .collect();
    let pb = cre_core::rom::path_c::DenseProblem {
        terms: &slices,
        coefficients: c,
        loads: MatRef::from_row_major_slice(f, r, nl),
        sensors: MatRef::from_row_major_slice(p, ns, pc),
        less_reliable: MatRef::from_column_major_slice(bl, br, bc),
        measured: MatRef::from_row_major_slice(m, ml, ms).transpose(),
        weights: weights.as_slice()?,
        beta,
        forms: &form_refs,
        free_gain: &free_gain,
        growth_limit,
        frequency,
    };
    let Some(sol) = py.detach(|| cre_core::rom::path_c::solve(&pb)).py()? else {
        return Ok(None);
    };
    let out = pyo3::types::PyDict::new(py);
    for (key, m) in [
        ("x0", &sol.x0),
        ("g_plain", &sol.g_plain),
        ("blg", &sol.blg),
        ("chol_lower", &sol.chol_lower),
        ("p0", &sol.p0),
        ("y", &sol.y),
        ("lam", &sol.lam),
        ("bl_lam", &sol.bl_lam),
        ("x", &sol.x),
    ] {
        out.set_item(key, to_numpy(py, m))?;
    }
    out.set_item("e2", sol.e2.into_pyarray(py))?;
    out.set_item("noise_floor", sol.noise_floor)?;
    out.set_item("gain", sol.gain.into_pyarray(py))?;
    out.set_item("forms", sol.forms.into_pyarray(py))?;
    out.set_item("factor", SymmetricFactor { inner: sol.factor })?;
    Ok(Some(out))
}

/// Adds the reduced-order bindings to the module.
pub(super) fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add(
        "DENSE_THREADED_FROM",
        cre_core::rom::dense_ldlt::THREADED_FROM,
    )?;
    m.add_function(wrap_pyfunction!(complex_combination, m)?)?;
    m.add_class::<SymmetricFactor>()?;
    m.add_function(wrap_pyfunction!(symmetric_factor, m)?)?;
    m.add_function(wrap_pyfunction!(reduced_path_c, m)?)?;
    m.add_class::<ShiftedFactor>()?;
    m.add_function(wrap_pyfunction!(factor_shifted, m)?)?;
    m.add_function(wrap_pyfunction!(facet_densities, m)?)?;
    Ok(())
}
