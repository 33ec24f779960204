//! Path (C) on the dense operators of a reduced basis, in one call.

use cre_core::rom::path_c;
use faer::{c64, MatRef};
use numpy::{IntoPyArray, PyReadonlyArray1, PyReadonlyArray2};
use pyo3::prelude::*;
use pyo3::types::PyDict;

use crate::convert::{row_major, to_numpy};
use crate::errors::OrPyErr;
use crate::symmetric::{combination_terms, DenseBuffers, SymmetricFactor};

/// Path (C) on dense reduced operators in one call (see
/// `cre_core::rom::path_c`). `loads` is r × n_loads, `sensors` n_sensors × r,
/// `measured` n_loads × n_sensors; `less_reliable` and every form matrix are
/// symmetric r × r; `free_gain` flags the loads whose best gain is fitted.
/// Returns `None` when the `LDLᵀ` is refused, else a dict of the fields,
/// `e2`, `noise_floor`, `gain`, `forms` and the factor.
#[pyfunction]
#[pyo3(signature = (matrices, coefficients, loads, sensors, less_reliable, measured, weights,
                    beta, forms, growth_limit, frequency, free_gain = None,
                    buffers = None))]
#[allow(clippy::too_many_arguments)]
pub fn reduced_path_c<'py>(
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
    buffers: Option<&DenseBuffers>,
) -> PyResult<Option<Bound<'py, PyDict>>> {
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
    let pb = path_c::DenseProblem {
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
        spare: buffers.map(|b| &b.inner),
    };
    let Some(sol) = py.detach(|| path_c::solve(&pb)).py()? else {
        return Ok(None);
    };
    let out = PyDict::new(py);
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
