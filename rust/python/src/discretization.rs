//! The class `Discretization`: a mesh, its operators and the analyses made
//! once on them, with the forward solves and the CRE evaluation.

use cre_core::cre::{self, CreProblem};
use cre_core::fem::discretization::Discretization as Model;
use cre_core::fem::forward::{self, Medium};
use cre_core::fem::mesh::Mesh;
use cre_core::fem::sensors;
use cre_core::linalg::product::symmetric_product;
use cre_core::linalg::solve::{Kind, Op};
use cre_core::linalg::threads;
use faer::c64;
use numpy::ndarray::{Array2, Array3};
use numpy::{
    IntoPyArray, PyArray1, PyArray2, PyArray3, PyReadonlyArray1, PyReadonlyArray2,
    PyUntypedArrayMethods,
};
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;

use crate::convert::{
    check_rows, complex_rows, patch_item, point_terms, row_operator, solve_columns, usize_array,
    CsrArrays,
};
use crate::errors::{CoreError, OrPyErr};
use crate::evaluation::CreEvaluation;
use crate::sensor_rows::SensorRows;

/// The mesh, its dofs and its operators, built once and shared by every
/// solve. The symbolic LU is made on first use.
#[pyclass(module = "cre._core", frozen)]
pub struct Discretization {
    pub(crate) inner: Model,
}

#[pymethods]
impl Discretization {
    #[new]
    #[pyo3(signature = (points, cells, patches, order))]
    fn new(
        py: Python<'_>,
        points: PyReadonlyArray2<'_, f64>,
        cells: PyReadonlyArray2<'_, i64>,
        patches: Vec<PyReadonlyArray2<'_, i64>>,
        order: usize,
    ) -> PyResult<Self> {
        let dim = points.shape()[1];
        let npc = cells.shape()[1];
        let pts = points.as_array().iter().copied().collect::<Vec<_>>();
        let cl = cells.as_array().iter().copied().collect::<Vec<_>>();
        let pf: Vec<Vec<i64>> = patches
            .iter()
            .map(|p| p.as_array().iter().copied().collect())
            .collect();
        let inner = py
            .detach(|| Model::new(Mesh::new(dim, &pts, &cl, npc, &pf, order)?))
            .py()?;
        Ok(Discretization { inner })
    }

    #[getter]
    fn n_dofs(&self) -> usize {
        self.inner.mesh.n_dofs()
    }
    #[getter]
    fn n_vertices(&self) -> usize {
        self.inner.mesh.n_vertices
    }
    #[getter]
    fn dim(&self) -> usize {
        self.inner.mesh.dim
    }
    #[getter]
    fn order(&self) -> usize {
        self.inner.mesh.order
    }
    #[getter]
    fn nnz(&self) -> usize {
        self.inner.ops.pattern.nnz()
    }

    /// Entries of the `L` factor of the symmetric `LDLᵀ` of `Z` (its fill;
    /// runs the symbolic analysis), None if the pattern is not symmetric.
    fn ldlt_factor_entries(&self, py: Python<'_>) -> PyResult<Option<usize>> {
        py.detach(|| Ok(self.inner.solver().py()?.ldlt_len()))
    }

    /// Whether a solve or CRE evaluation on this model runs on the calling
    /// thread alone (below `threads::SEQUENTIAL_BELOW` factor entries; runs the
    /// symbolic analysis): several such calls may then run at once, one per
    /// Python thread, as the GIL is released inside.
    fn calls_on_one_thread(&self, py: Python<'_>) -> PyResult<bool> {
        py.detach(|| {
            self.inner.solver().py()?;
            Ok(self.inner.factor_work() < threads::SEQUENTIAL_BELOW)
        })
    }

    /// Dof coordinates, shape (n_dofs, 3).
    fn dof_coordinates<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray2<f64>> {
        let c = &self.inner.mesh.coords;
        Array2::from_shape_fn((c.len(), 3), |(i, j)| c[i][j]).into_pyarray(py)
    }

    /// Cells as dof indices, shape (n_cells, n_cell_nodes), VTK node order.
    fn cells<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray2<i64>> {
        let mesh = &self.inner.mesh;
        let k = mesh.n_cell_nodes();
        let v: Vec<i64> = mesh.cells.iter().map(|&i| i as i64).collect();
        Array2::from_shape_vec((v.len() / k, k), v)
            .unwrap()
            .into_pyarray(py)
    }

    /// CSC pattern `(indptr, indices)` shared by every volume operator.
    fn pattern<'py>(
        &self,
        py: Python<'py>,
    ) -> (Bound<'py, PyArray1<i64>>, Bound<'py, PyArray1<i64>>) {
        let p = &self.inner.ops.pattern;
        (usize_array(py, &p.col_ptr), usize_array(py, &p.row_idx))
    }

    /// `A x` for real values of `A` on the pattern and a real block `x` (n × k).
    fn product_real<'py>(
        &self,
        py: Python<'py>,
        values: PyReadonlyArray1<'_, f64>,
        x: PyReadonlyArray2<'_, f64>,
    ) -> PyResult<Bound<'py, PyArray2<f64>>> {
        pattern_product(py, &self.inner, values, x)
    }

    /// `A x` for complex values of `A` on the pattern and a complex block `x` (n × k).
    fn product_complex<'py>(
        &self,
        py: Python<'py>,
        values: PyReadonlyArray1<'_, c64>,
        x: PyReadonlyArray2<'_, c64>,
    ) -> PyResult<Bound<'py, PyArray2<c64>>> {
        pattern_product(py, &self.inner, values, x)
    }

    /// Values of `K` on the pattern.
    fn stiffness<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        self.inner.ops.stiffness.clone().into_pyarray(py)
    }

    /// Values of `M₀ = ∫NᵀN` on the pattern (the mass matrix is `M₀/c²`).
    fn unit_mass<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        self.inner.ops.mass.clone().into_pyarray(py)
    }

    /// Boundary mass of patch `m` as `(positions, values)` on the pattern.
    fn boundary_mass<'py>(
        &self,
        py: Python<'py>,
        m: usize,
    ) -> PyResult<(Bound<'py, PyArray1<i64>>, Bound<'py, PyArray1<f64>>)> {
        let b = patch_item(&self.inner.ops.boundary_mass, m)?;
        Ok((
            usize_array(py, &b.positions),
            b.values.clone().into_pyarray(py),
        ))
    }

    /// `∫_{Γ_m} N dΓ` over all dofs.
    fn boundary_load<'py>(&self, py: Python<'py>, m: usize) -> PyResult<Bound<'py, PyArray1<f64>>> {
        Ok(patch_item(&self.inner.ops.boundary_load, m)?
            .clone()
            .into_pyarray(py))
    }

    /// Facets of patch `m` as dofs, shape (n_facets, n_facet_nodes).
    fn patch_facets<'py>(&self, py: Python<'py>, m: usize) -> PyResult<Bound<'py, PyArray2<i64>>> {
        let mesh = &self.inner.mesh;
        let p = patch_item(&mesh.patches, m)?;
        let k = mesh.n_facet_nodes();
        let v: Vec<i64> = p.facets.iter().map(|&i| i as i64).collect();
        Ok(Array2::from_shape_vec((v.len() / k, k), v)
            .unwrap()
            .into_pyarray(py))
    }

    /// Length or area (m or m²) of every facet of patch `m`.
    fn facet_measures<'py>(
        &self,
        py: Python<'py>,
        m: usize,
    ) -> PyResult<Bound<'py, PyArray1<f64>>> {
        Ok(patch_item(&self.inner.ops.facet_measures, m)?
            .clone()
            .into_pyarray(py))
    }

    /// Sensor operator `Π` as CSR arrays `(indptr, indices, data)`.
    fn sensor_operator<'py>(
        &self,
        py: Python<'py>,
        points: PyReadonlyArray2<'_, f64>,
    ) -> PyResult<(
        Bound<'py, PyArray1<i64>>,
        Bound<'py, PyArray1<i64>>,
        Bound<'py, PyArray1<f64>>,
    )> {
        let mesh = &self.inner.mesh;
        let pts: Vec<f64> = points.as_array().iter().copied().collect();
        if points.shape()[1] != mesh.dim {
            return Err(CoreError::new_err(format!(
                "sensor coordinates have {} columns, the mesh is {}D",
                points.shape()[1],
                mesh.dim
            )));
        }
        let (ip, ix, d) = py.detach(|| sensors::sensor_operator(mesh, &pts)).py()?;
        Ok((
            usize_array(py, &ip),
            usize_array(py, &ix),
            d.into_pyarray(py),
        ))
    }

    /// The sensor operator `Π` (CSR arrays, as `sensor_operator` gives them)
    /// checked and kept in the core for every later `cre_evaluate`.
    fn sensor_rows(
        &self,
        indptr: PyReadonlyArray1<'_, i64>,
        indices: PyReadonlyArray1<'_, i64>,
        data: PyReadonlyArray1<'_, f64>,
    ) -> PyResult<SensorRows> {
        let n = self.inner.mesh.n_dofs();
        let rows = row_operator((indptr, indices, data), n, "the sensor operator")?;
        Ok(SensorRows::new(rows, n))
    }

    /// Makes the symbolic analysis now (otherwise done on first solve).
    fn analyze(&self, py: Python<'_>) -> PyResult<()> {
        py.detach(|| self.inner.solver().map(|_| ())).py()
    }

    /// Sets the fill-reducing order of every later factorization on the
    /// pattern (`order[p]` is the dof eliminated at position `p`), a
    /// nested dissection computed outside the core. Refused once a
    /// factorization's analysis has been made, or if `order` is not a
    /// permutation of the dofs.
    fn set_fill_ordering(&self, order: PyReadonlyArray1<'_, i64>) -> PyResult<()> {
        let order: Vec<usize> = order
            .as_array()
            .iter()
            .map(|&i| usize::try_from(i).unwrap_or(usize::MAX))
            .collect();
        self.inner
            .set_fill_ordering(order)
            .map_err(|e| PyValueError::new_err(e.replace(&usize::MAX.to_string(), "negative")))
    }

    /// Whether a fill ordering was set (else factorizations use AMD's).
    #[getter]
    fn has_fill_ordering(&self) -> bool {
        self.inner.fill_ordering().is_some()
    }

    /// Chooses the sparse factorization of `Z` for every later solve on this
    /// discretization: "ldlt" (complex symmetric supernodal LDLᵀ, with a
    /// fallback to LU; the default) or "lu" (faer's LU with partial
    /// pivoting, every time).
    fn set_factorization(&self, py: Python<'_>, kind: &str) -> PyResult<()> {
        let kind = match kind {
            "ldlt" => Kind::Ldlt,
            "lu" => Kind::Lu,
            other => {
                return Err(PyValueError::new_err(format!(
                    "unknown factorization {other:?}: use \"ldlt\" or \"lu\""
                )))
            }
        };
        py.detach(|| self.inner.set_factorization(kind)).py()
    }

    /// The factorization chosen by `set_factorization`: "ldlt" or "lu".
    #[getter]
    fn factorization(&self) -> &'static str {
        match self.inner.factorization() {
            Kind::Ldlt => "ldlt",
            Kind::Lu => "lu",
        }
    }

    /// Pressure at the sensors, shape (n_freqs, n_loads, n_sensors), for the
    /// load cases `loads` (n_loads × n_dofs, the volume-velocity distribution
    /// of each, m³/s per shape function; the load is `jωρ` times it). With
    /// `points` (CSR arrays of the rows `N(x_k)`), `point_admittances`
    /// (n_freqs × n_points, m³/(Pa·s)) enter `Z` at those points.
    #[pyo3(signature = (frequencies, density, sound_speed, admittances, loads, sensors,
                        points = None, point_admittances = None))]
    #[allow(clippy::too_many_arguments)]
    fn sensor_pressures<'py>(
        &self,
        py: Python<'py>,
        frequencies: PyReadonlyArray1<'_, f64>,
        density: f64,
        sound_speed: c64,
        admittances: PyReadonlyArray2<'_, c64>,
        loads: PyReadonlyArray2<'_, c64>,
        sensors: &SensorRows,
        points: Option<CsrArrays<'_>>,
        point_admittances: Option<PyReadonlyArray2<'_, c64>>,
    ) -> PyResult<Bound<'py, PyArray3<c64>>> {
        let model = &self.inner;
        let pi = sensors.rows_for(model.mesh.n_dofs())?;
        let freqs = frequencies.as_array().to_vec();
        let a = complex_rows(&admittances);
        let u = complex_rows(&loads);
        let terms = point_terms(&model.ops.pattern, points)?;
        let y = match &point_admittances {
            Some(y) => complex_rows(y),
            None => vec![Vec::new(); freqs.len()],
        };
        let medium = Medium {
            density,
            sound_speed,
        };
        let out = py
            .detach(|| {
                let solver = model.solver()?;
                threads::sized(model.factor_work(), || {
                    forward::sweep(&model.ops, solver, pi, medium, &freqs, &a, &u, &terms, &y)
                })
            })
            .py()?;
        let (nf, nl, ns) = (out.len(), u.len(), pi.n_rows());
        Ok(Array3::from_shape_fn((nf, nl, ns), |(f, l, s)| out[f][l][s]).into_pyarray(py))
    }

    /// Solves `Z x = b` (op "N"), `Zᵀ x = b` ("T") or `Zᴴ x = b` ("H") for the
    /// columns of `rhs` (n_dofs × k); `points` and `point_admittances` as in
    /// `sensor_pressures` (one admittance per point).
    #[pyo3(signature = (frequency, density, sound_speed, admittances, rhs, op = "N",
                        points = None, point_admittances = None))]
    #[allow(clippy::too_many_arguments)]
    fn solve<'py>(
        &self,
        py: Python<'py>,
        frequency: f64,
        density: f64,
        sound_speed: c64,
        admittances: PyReadonlyArray1<'_, c64>,
        rhs: PyReadonlyArray2<'_, c64>,
        op: &str,
        points: Option<CsrArrays<'_>>,
        point_admittances: Option<PyReadonlyArray1<'_, c64>>,
    ) -> PyResult<Bound<'py, PyArray2<c64>>> {
        let op = match op {
            "N" => Op::Plain,
            "T" => Op::Transpose,
            "H" => Op::Adjoint,
            _ => {
                return Err(CoreError::new_err(format!(
                    "op must be 'N', 'T' or 'H', got {op:?}"
                )))
            }
        };
        let model = &self.inner;
        let a = admittances.as_array().to_vec();
        let terms = point_terms(&model.ops.pattern, points)?;
        let y = point_admittances.map_or_else(Vec::new, |y| y.as_array().to_vec());
        terms.check(&y).py()?;
        let medium = Medium {
            density,
            sound_speed,
        };
        solve_columns(py, rhs, "the model", model.mesh.n_dofs(), |x| {
            let solver = model.solver().py()?;
            let omega = 2.0 * std::f64::consts::PI * frequency;
            let z = forward::system_values(&model.ops, omega, medium, &a, &terms, &y);
            threads::sized(model.factor_work(), || {
                let factor = solver.factor(&z, frequency)?;
                factor.solve_in_place(op, x, frequency)
            })
            .py()
        })
    }

    /// One CRE evaluation at one frequency by path "C" (sensor space), "B"
    /// (eliminated 2N system) or "A" (the paper's enlarged system), with the
    /// sensor operator `sensors` (from `sensor_rows`). Fields and densities
    /// on request, and with `hessian_groups` (lists of patch indices, one
    /// admittance each; path "C" only) the exact Hessian of `e²` in their
    /// real and imaginary parts. `points` and `point_admittances` as in
    /// `solve`; `grad_point` holds the gradient in each point admittance.
    #[pyo3(signature = (sensors, frequency, density, sound_speed, admittances, less_reliable,
                        loads, measured, weights, beta, path = "C", fields = false,
                        densities = false, hessian_groups = None, free_gain = None,
                        points = None, point_admittances = None))]
    #[allow(clippy::too_many_arguments)]
    fn cre_evaluate(
        &self,
        py: Python<'_>,
        sensors: &SensorRows,
        frequency: f64,
        density: f64,
        sound_speed: c64,
        admittances: PyReadonlyArray1<'_, c64>,
        less_reliable: Vec<bool>,
        loads: PyReadonlyArray2<'_, c64>,
        measured: PyReadonlyArray2<'_, c64>,
        weights: PyReadonlyArray1<'_, f64>,
        beta: f64,
        path: &str,
        fields: bool,
        densities: bool,
        hessian_groups: Option<Vec<Vec<usize>>>,
        free_gain: Option<Vec<bool>>,
        points: Option<CsrArrays<'_>>,
        point_admittances: Option<PyReadonlyArray1<'_, c64>>,
    ) -> PyResult<CreEvaluation> {
        let model = &self.inner;
        let pi = sensors.rows_for(model.mesh.n_dofs())?;
        let free_gain = free_gain.unwrap_or_default();
        let terms = point_terms(&model.ops.pattern, points)?;
        let y = point_admittances.map_or_else(Vec::new, |y| y.as_array().to_vec());
        let a = admittances.as_array().to_vec();
        let groups = hessian_groups.unwrap_or_default();
        if !groups.is_empty() && path != "C" {
            return Err(CoreError::new_err(format!(
                "the Hessian is computed on path 'C' only, got path {path:?}"
            )));
        }
        if let Some(m) = groups.iter().flatten().find(|&&m| m >= a.len()) {
            return Err(CoreError::new_err(format!(
                "patch index {m} in hessian_groups is out of range 0..{}",
                a.len()
            )));
        }
        let u = complex_rows(&loads);
        let meas = complex_rows(&measured);
        let w = weights.as_array().to_vec();
        let medium = Medium {
            density,
            sound_speed,
        };
        if !matches!(path, "A" | "B" | "C") {
            return Err(CoreError::new_err(format!(
                "path must be 'A', 'B' or 'C', got {path:?}"
            )));
        }
        let (eval, hess, dens) = py
            .detach(|| {
                model.solver()?;
                threads::sized(model.factor_work(), || {
                    let pb = CreProblem {
                        mesh: &model.mesh,
                        ops: &model.ops,
                        sensors: pi,
                        medium,
                        frequency,
                        admittances: &a,
                        points: &terms,
                        point_admittances: &y,
                        less_reliable: &less_reliable,
                        loads: &u,
                        measured: &meas,
                        weights: &w,
                        beta,
                        free_gain: &free_gain,
                    };
                    let (eval, hess) = match path {
                        "A" => (cre::enlarged::evaluate(&pb)?, Vec::new()),
                        "B" => (cre::eliminated::evaluate(&pb)?, Vec::new()),
                        _ => {
                            cre::sensor_space::evaluate_with_hessian(&pb, model.solver()?, &groups)?
                        }
                    };
                    let dens: Vec<Vec<f64>> = if densities {
                        (0..a.len())
                            .map(|m| {
                                if less_reliable[m] {
                                    cre::facet_densities(&model.mesh, &eval.multiplier, m)
                                } else {
                                    Vec::new()
                                }
                            })
                            .collect()
                    } else {
                        Vec::new()
                    };
                    Ok((eval, hess, dens))
                })
            })
            .py()?;
        let hessian = (!groups.is_empty()).then_some((2 * groups.len(), hess));
        Ok(CreEvaluation::new(
            py,
            eval,
            fields,
            hessian,
            densities.then_some(dens),
        ))
    }
}

/// The pattern product of [`symmetric_product`] on numpy arrays
/// (C-contiguous), the GIL released.
fn pattern_product<'py, T>(
    py: Python<'py>,
    model: &Model,
    values: PyReadonlyArray1<'_, T>,
    x: PyReadonlyArray2<'_, T>,
) -> PyResult<Bound<'py, PyArray2<T>>>
where
    T: numpy::Element
        + Copy
        + Default
        + Send
        + Sync
        + std::ops::Mul<Output = T>
        + std::ops::AddAssign,
{
    let (v, xs) = (values.as_slice()?, x.as_slice()?);
    let k = x.shape()[1];
    let y = py
        .detach(|| {
            let order = model.product_order()?;
            symmetric_product(&model.ops.pattern, order, v, xs, k)
        })
        .py()?;
    Ok(Array2::from_shape_vec((x.shape()[0], k), y)
        .unwrap()
        .into_pyarray(py))
}

/// Constitutive error density per facet of patch `m` for a multiplier
/// `Λ` (n_dofs × n_loads) obtained outside the core (a reduced solution).
#[pyfunction]
pub fn facet_densities<'py>(
    py: Python<'py>,
    disc: &Discretization,
    multiplier: PyReadonlyArray2<'_, c64>,
    m: usize,
) -> PyResult<Bound<'py, PyArray1<f64>>> {
    let mesh = &disc.inner.mesh;
    patch_item(&mesh.patches, m)?;
    let lam = multiplier.as_array();
    check_rows("the multiplier", lam.shape()[0], "the model", mesh.n_dofs())?;
    let lam = faer::Mat::from_fn(lam.shape()[0], lam.shape()[1], |i, j| lam[(i, j)]);
    let out = py.detach(|| cre::facet_densities(mesh, &lam, m));
    Ok(out.into_pyarray(py))
}
