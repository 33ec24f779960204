//! The class `CreEvaluation`: what one `cre_evaluate` returns, as arrays.

use cre_core::cre::CreEvaluation as Evaluation;
use numpy::ndarray::Array2;
use numpy::{IntoPyArray, PyArray1, PyArray2};
use pyo3::prelude::*;

use crate::convert::{pairs, to_numpy};

/// One CRE evaluation at one frequency. Gradients are of the total
/// `Σ_l e²_l`, each in the real and imaginary part of its variable.
#[pyclass(module = "cre._core", frozen, get_all)]
pub struct CreEvaluation {
    /// `e²` per load case.
    e2: Py<PyArray1<f64>>,
    /// `β (ΠP − P̃)ᴴ W (ΠP − P̃)` per load case.
    measurement_part: Py<PyArray1<f64>>,
    /// `Λᴴ B_L Λ` per load case.
    wall_part: Py<PyArray1<f64>>,
    /// Expected `e²` of a correct model under noise of covariance `W⁻¹`
    /// (path C; NaN from paths A and B).
    noise_floor: f64,
    /// The factor applied to each load: the best gain for the loads of
    /// `free_gain`, else 1.
    gain: Py<PyArray1<faer::c64>>,
    /// (n_patches, 2).
    grad_admittance: Py<PyArray2<f64>>,
    /// (n_points, 2).
    grad_point: Py<PyArray2<f64>>,
    /// (2,).
    grad_sound_speed: Py<PyArray1<f64>>,
    /// (n_loads, 2), for each load scaled by `1 + ε`.
    grad_load: Py<PyArray2<f64>>,
    /// `P` (n_dofs × n_loads) when fields were asked for.
    pressure: Option<Py<PyArray2<faer::c64>>>,
    /// `Λ` (n_dofs × n_loads) when fields were asked for.
    multiplier: Option<Py<PyArray2<faer::c64>>>,
    /// The Hessian of `e²` in the real and imaginary parts of the
    /// `hessian_groups` (2 n_groups square), when they were given.
    hessian: Option<Py<PyArray2<f64>>>,
    /// Per patch, the error density of each facet (empty for the reliable
    /// patches), when densities were asked for.
    facet_density: Option<Vec<Py<PyArray1<f64>>>>,
}

impl CreEvaluation {
    /// The arrays of `eval`; `hessian` is its order and row-major entries,
    /// `densities` one list per patch.
    pub(crate) fn new(
        py: Python<'_>,
        eval: Evaluation,
        fields: bool,
        hessian: Option<(usize, Vec<f64>)>,
        densities: Option<Vec<Vec<f64>>>,
    ) -> Self {
        let (pressure, multiplier) = if fields {
            (
                Some(to_numpy(py, &eval.pressure).unbind()),
                Some(to_numpy(py, &eval.multiplier).unbind()),
            )
        } else {
            (None, None)
        };
        CreEvaluation {
            grad_sound_speed: eval.grad_sound_speed.to_vec().into_pyarray(py).unbind(),
            grad_admittance: pairs(py, &eval.grad_admittance).unbind(),
            grad_point: pairs(py, &eval.grad_point).unbind(),
            grad_load: pairs(py, &eval.grad_load).unbind(),
            e2: eval.e2.into_pyarray(py).unbind(),
            measurement_part: eval.measurement_part.into_pyarray(py).unbind(),
            wall_part: eval.wall_part.into_pyarray(py).unbind(),
            noise_floor: eval.noise_floor,
            gain: eval.gain.into_pyarray(py).unbind(),
            pressure,
            multiplier,
            hessian: hessian.map(|(k, h)| {
                Array2::from_shape_fn((k, k), |(i, j)| h[i * k + j])
                    .into_pyarray(py)
                    .unbind()
            }),
            facet_density: densities
                .map(|d| d.into_iter().map(|v| v.into_pyarray(py).unbind()).collect()),
        }
    }
}
