//! Path (C) on the dense operators of a reduced basis, in one call.

use cre_core::rom::path_c;
use faer::{c64, MatRef};
use numpy::{IntoPyArray, PyArray1, PyArray2, PyReadonlyArray1, PyReadonlyArray2};
use pyo3::prelude::*;

use crate::convert::{row_major, to_numpy};
use crate::errors::OrPyErr;
use crate::symmetric::{combination_terms, DenseBuffers, SymmetricFactor};

/// Path (C) on dense reduced operators in one call (see
/// `cre_core::rom::path_c`). `loads` is r × n_loads, `sensors` n_sensors × r,
/// `measured` n_loads × n_sensors; `less_reliable` and every form matrix are
/// symmetric r × r; `free_gain` flags the loads whose best gain is fitted.
/// Returns `None` when the `LDLᵀ` is refused, else a `ReducedPathC`.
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
) -> PyResult<Option<ReducedPathC>> {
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
    let array = |m: &faer::Mat<c64>| to_numpy(py, m).unbind();
    Ok(Some(ReducedPathC {
        x0: array(&sol.x0),
        g_plain: array(&sol.g_plain),
        blg: array(&sol.blg),
        chol_lower: array(&sol.chol_lower),
        p0: array(&sol.p0),
        y: array(&sol.y),
        lam: array(&sol.lam),
        bl_lam: array(&sol.bl_lam),
        x: array(&sol.x),
        e2: sol.e2.into_pyarray(py).unbind(),
        noise_floor: sol.noise_floor,
        gain: sol.gain.into_pyarray(py).unbind(),
        forms: sol.forms.into_pyarray(py).unbind(),
        factor: Py::new(py, SymmetricFactor { inner: sol.factor })?,
    }))
}

/// What one `reduced_path_c` returns: the reduced fields (r × n_loads unless
/// said), the sensor quantities and the factor of `Z_r`.
#[pyclass(module = "cre._core", frozen, get_all)]
pub struct ReducedPathC {
    /// The plain forward field of the scaled loads.
    x0: Py<PyArray2<c64>>,
    /// The non-conjugated adjoint solve `Z_r⁻¹ Π_rᵀ` (r × n_sensors).
    g_plain: Py<PyArray2<c64>>,
    /// `B_{L,r} G_r` (r × n_sensors).
    blg: Py<PyArray2<c64>>,
    /// The lower Cholesky factor of `W⁻¹ + βS` (n_sensors square).
    chol_lower: Py<PyArray2<c64>>,
    /// The forward sensor pressures (n_sensors × n_loads).
    p0: Py<PyArray2<c64>>,
    /// The sensor weights of the multiplier, `Λ = β G_r y` (n_sensors × n_loads).
    y: Py<PyArray2<c64>>,
    /// The multiplier `Λ`.
    lam: Py<PyArray2<c64>>,
    /// `B_{L,r} Λ`.
    bl_lam: Py<PyArray2<c64>>,
    /// The pressure `P`.
    x: Py<PyArray2<c64>>,
    /// `e²` per load.
    e2: Py<PyArray1<f64>>,
    /// The expected `e²` of a right model under the noise of `W⁻¹`.
    noise_floor: f64,
    /// The factor applied to each load (the best gain for `free_gain`, else 1).
    gain: Py<PyArray1<c64>>,
    /// `Σ_l λ_lᴴ B x_l` for each form matrix `B`.
    forms: Py<PyArray1<c64>>,
    /// The `LDLᵀ` of `Z_r`.
    factor: Py<SymmetricFactor>,
}
