//! The only module that knows Python: converts arrays, releases the GIL
//! around every assembly and solve, and maps `CreError` to Python exceptions.

// pyo3 signatures mirror the Python API: tuples of arrays and many arguments.
#![allow(clippy::type_complexity, clippy::too_many_arguments)]

use numpy::ndarray::{Array2, Array3};
use numpy::{
    IntoPyArray, PyArray1, PyArray2, PyArray3, PyReadonlyArray1, PyReadonlyArray2,
    PyUntypedArrayMethods,
};
use pyo3::create_exception;
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use pyo3::types::PyDict;
use std::sync::OnceLock;

use faer::{c64, Mat, MatMut};

use cre_core::cre::{self, CreProblem};
use cre_core::error::CreError;
use cre_core::fem::assemble::Operators;
use cre_core::fem::forward::{self, Medium, PointTerms, RowOperator};
use cre_core::fem::mesh::Mesh;
use cre_core::fem::sensors;
use cre_core::linalg::solve::{self, Op, SystemSolver};

mod reduced;

create_exception!(
    _core,
    CoreError,
    PyValueError,
    "Invalid input to the numerical core."
);
create_exception!(
    _core,
    MeshError,
    CoreError,
    "A mesh the finite elements cannot use."
);
create_exception!(
    _core,
    SensorOutsideError,
    CoreError,
    "A sensor outside the mesh."
);
create_exception!(
    _core,
    SingularSystemError,
    CoreError,
    "A singular acoustic system."
);

/// The Python exception of an error of the core, with the indices it names.
fn core_error(e: CreError) -> PyErr {
    let msg = e.to_string();
    match e {
        CreError::DegenerateCell { cell, .. } => MeshError::new_err((msg, cell)),
        CreError::FacetNotInMesh { patch, facet } => MeshError::new_err((msg, patch, facet)),
        CreError::SensorOutside { sensor, .. } => SensorOutsideError::new_err((msg, sensor)),
        CreError::Singular { frequency, .. } => SingularSystemError::new_err((msg, frequency)),
        _ => CoreError::new_err(msg),
    }
}

/// `?` on a result of the core inside a binding: `.py()?` (the error types
/// of both crates are foreign here, so `From` cannot join them).
trait OrPyErr<T> {
    fn py(self) -> PyResult<T>;
}

impl<T> OrPyErr<T> for Result<T, CreError> {
    fn py(self) -> PyResult<T> {
        self.map_err(core_error)
    }
}

/// The mesh, its dofs and its operators, built once and shared by every
/// solve. The symbolic LU is made on first use.
#[pyclass(module = "cre._core", frozen)]
pub struct Discretization {
    mesh: Mesh,
    ops: Operators,
    solver: OnceLock<SystemSolver>,
    /// Order in which block products compute their rows (see `ordering`).
    product_order: OnceLock<cre_core::linalg::product::Renumbering>,
    /// Fill-reducing order of every factorization on the pattern (position →
    /// dof), when one was given; AMD's otherwise.
    fill_ordering: OnceLock<Vec<usize>>,
}

impl Discretization {
    fn solver(&self) -> PyResult<&SystemSolver> {
        if let Some(s) = self.solver.get() {
            return Ok(s);
        }
        let s = SystemSolver::new(&self.ops.pattern, self.fill_ordering()).py()?;
        Ok(self.solver.get_or_init(|| s))
    }

    pub(crate) fn fill_ordering(&self) -> Option<&[usize]> {
        self.fill_ordering.get().map(|v| v.as_slice())
    }

    /// The terms `n_k n_kᵀ` of point admittances at the rows `N(x_k)` (none
    /// without rows).
    fn point_terms(&self, points: Option<CsrArrays<'_>>) -> PyResult<PointTerms> {
        match points {
            None => Ok(PointTerms::default()),
            Some((indptr, indices, data)) => {
                let rows = row_operator(indptr, indices, data);
                check_row_operator(&rows, "the point rows")?;
                PointTerms::new(&self.ops.pattern, &rows).py()
            }
        }
    }

    fn product_order(&self) -> cre_core::error::Result<&cre_core::linalg::product::Renumbering> {
        if let Some(r) = self.product_order.get() {
            return Ok(r);
        }
        let r = cre_core::linalg::product::Renumbering::new(&self.ops.pattern)?;
        Ok(self.product_order.get_or_init(|| r))
    }
}

/// Rejects CSR arrays whose pointers do not index their entries.
fn check_row_operator(rows: &RowOperator, what: &str) -> PyResult<()> {
    let n = rows.indices.len();
    let ok = !rows.indptr.is_empty()
        && rows.indptr[0] == 0
        && rows.indptr.windows(2).all(|w| w[0] <= w[1])
        && *rows.indptr.last().unwrap() == n
        && rows.data.len() == n;
    if ok {
        Ok(())
    } else {
        Err(CoreError::new_err(format!(
            "{what}: indptr, indices and data do not form a CSR matrix"
        )))
    }
}

fn complex_rows(a: &PyReadonlyArray2<'_, c64>) -> Vec<Vec<c64>> {
    a.as_array()
        .rows()
        .into_iter()
        .map(|r| r.to_vec())
        .collect()
}

fn row_operator(
    indptr: PyReadonlyArray1<'_, i64>,
    indices: PyReadonlyArray1<'_, i64>,
    data: PyReadonlyArray1<'_, f64>,
) -> RowOperator {
    RowOperator {
        indptr: indptr.as_array().iter().map(|&i| i as usize).collect(),
        indices: indices.as_array().iter().map(|&i| i as usize).collect(),
        data: data.as_array().to_vec(),
    }
}

/// The CSR arrays `(indptr, indices, data)` of a row operator, as numpy gives them.
type CsrArrays<'a> = (
    PyReadonlyArray1<'a, i64>,
    PyReadonlyArray1<'a, i64>,
    PyReadonlyArray1<'a, f64>,
);

/// An array with one row per dof must have as many rows as there are dofs.
fn check_rows(what: &str, rows: usize, owner: &str, dofs: usize) -> PyResult<()> {
    if rows == dofs {
        return Ok(());
    }
    Err(CoreError::new_err(format!(
        "{what} has {rows} rows, {owner} has {dofs} dofs"
    )))
}

/// Solves a system for the columns of `rhs` (n × k): the rows are checked
/// against the order `n` of `owner` (named in the error), the columns copied into faer's
/// storage, solved in place by `solve` with the GIL released, and copied back.
fn solve_columns<'py, T>(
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

fn usize_array<'py>(py: Python<'py>, v: &[usize]) -> Bound<'py, PyArray1<i64>> {
    v.iter()
        .map(|&i| i as i64)
        .collect::<Vec<_>>()
        .into_pyarray(py)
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
        let (mesh, ops) = py
            .detach(|| -> Result<_, CreError> {
                let mesh = Mesh::new(dim, &pts, &cl, npc, &pf, order)?;
                let ops = Operators::assemble(&mesh)?;
                Ok((mesh, ops))
            })
            .py()?;
        Ok(Discretization {
            mesh,
            ops,
            solver: OnceLock::new(),
            product_order: OnceLock::new(),
            fill_ordering: OnceLock::new(),
        })
    }

    #[getter]
    fn n_dofs(&self) -> usize {
        self.mesh.n_dofs()
    }
    #[getter]
    fn n_vertices(&self) -> usize {
        self.mesh.n_vertices
    }
    #[getter]
    fn dim(&self) -> usize {
        self.mesh.dim
    }
    #[getter]
    fn order(&self) -> usize {
        self.mesh.order
    }
    #[getter]
    fn nnz(&self) -> usize {
        self.ops.pattern.nnz()
    }

    /// Entries of the `L` factor of the symmetric `LDLᵀ` of `Z` (its fill;
    /// runs the symbolic analysis), None if the pattern is not symmetric.
    fn ldlt_factor_entries(&self, py: Python<'_>) -> PyResult<Option<usize>> {
        py.detach(|| Ok(self.solver()?.ldlt_len()))
    }

    /// Dof coordinates, shape (n_dofs, 3).
    fn dof_coordinates<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray2<f64>> {
        let c = &self.mesh.coords;
        Array2::from_shape_fn((c.len(), 3), |(i, j)| c[i][j]).into_pyarray(py)
    }

    /// Cells as dof indices, shape (n_cells, n_cell_nodes), VTK node order.
    fn cells<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray2<i64>> {
        let k = self.mesh.n_cell_nodes();
        let v: Vec<i64> = self.mesh.cells.iter().map(|&i| i as i64).collect();
        Array2::from_shape_vec((v.len() / k, k), v)
            .unwrap()
            .into_pyarray(py)
    }

    /// CSC pattern `(indptr, indices)` shared by every volume operator.
    fn pattern<'py>(
        &self,
        py: Python<'py>,
    ) -> (Bound<'py, PyArray1<i64>>, Bound<'py, PyArray1<i64>>) {
        let p = &self.ops.pattern;
        (usize_array(py, &p.col_ptr), usize_array(py, &p.row_idx))
    }

    /// `A x` for real values of `A` on the pattern and a real block `x` (n × k).
    fn product_real<'py>(
        &self,
        py: Python<'py>,
        values: PyReadonlyArray1<'_, f64>,
        x: PyReadonlyArray2<'_, f64>,
    ) -> PyResult<Bound<'py, PyArray2<f64>>> {
        self.product(py, values, x)
    }

    /// `A x` for complex values of `A` on the pattern and a complex block `x` (n × k).
    fn product_complex<'py>(
        &self,
        py: Python<'py>,
        values: PyReadonlyArray1<'_, c64>,
        x: PyReadonlyArray2<'_, c64>,
    ) -> PyResult<Bound<'py, PyArray2<c64>>> {
        self.product(py, values, x)
    }

    /// Values of `K` on the pattern.
    fn stiffness<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        self.ops.stiffness.clone().into_pyarray(py)
    }

    /// Values of `M₀ = ∫NᵀN` on the pattern (the mass matrix is `M₀/c²`).
    fn unit_mass<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        self.ops.mass.clone().into_pyarray(py)
    }

    /// Boundary mass of patch `m` as `(positions, values)` on the pattern.
    fn boundary_mass<'py>(
        &self,
        py: Python<'py>,
        m: usize,
    ) -> PyResult<(Bound<'py, PyArray1<i64>>, Bound<'py, PyArray1<f64>>)> {
        let b = self.patch_item(&self.ops.boundary_mass, m)?;
        Ok((
            usize_array(py, &b.positions),
            b.values.clone().into_pyarray(py),
        ))
    }

    /// `∫_{Γ_m} N dΓ` over all dofs.
    fn boundary_load<'py>(&self, py: Python<'py>, m: usize) -> PyResult<Bound<'py, PyArray1<f64>>> {
        Ok(self
            .patch_item(&self.ops.boundary_load, m)?
            .clone()
            .into_pyarray(py))
    }

    /// Facets of patch `m` as dofs, shape (n_facets, n_facet_nodes).
    fn patch_facets<'py>(&self, py: Python<'py>, m: usize) -> PyResult<Bound<'py, PyArray2<i64>>> {
        let p = self.patch_item(&self.mesh.patches, m)?;
        let k = self.mesh.n_facet_nodes();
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
        Ok(self
            .patch_item(&self.ops.facet_measures, m)?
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
        let pts: Vec<f64> = points.as_array().iter().copied().collect();
        if points.shape()[1] != self.mesh.dim {
            return Err(CoreError::new_err(format!(
                "sensor coordinates have {} columns, the mesh is {}D",
                points.shape()[1],
                self.mesh.dim
            )));
        }
        let (ip, ix, d) = py
            .detach(|| sensors::sensor_operator(&self.mesh, &pts))
            .py()?;
        Ok((
            usize_array(py, &ip),
            usize_array(py, &ix),
            d.into_pyarray(py),
        ))
    }

    /// Makes the symbolic LU analysis now (otherwise done on first solve).
    fn analyze(&self, py: Python<'_>) -> PyResult<()> {
        py.detach(|| self.solver().map(|_| ()))
    }

    /// Sets the fill-reducing order of every later factorization on the
    /// pattern (`order[p]` is the dof eliminated at position `p`), a
    /// nested dissection computed outside the core. Refused once a
    /// factorization's analysis has been made, or if `order` is not a
    /// permutation of the dofs.
    fn set_fill_ordering(&self, order: PyReadonlyArray1<'_, i64>) -> PyResult<()> {
        let n = self.mesh.n_dofs();
        let order: Vec<usize> = order
            .as_array()
            .iter()
            .map(|&i| usize::try_from(i).unwrap_or(usize::MAX))
            .collect();
        cre_core::linalg::ordering::check_permutation(&order, n)
            .map_err(|e| PyValueError::new_err(e.replace(&usize::MAX.to_string(), "negative")))?;
        if self.fill_ordering.get().is_some() {
            return Err(PyValueError::new_err(
                "the fill ordering of this model is already set",
            ));
        }
        if self.solver.get().is_some() {
            return Err(PyValueError::new_err(
                "the fill ordering must be set before the first factorization of this model",
            ));
        }
        self.fill_ordering
            .set(order)
            .map_err(|_| PyValueError::new_err("the fill ordering of this model is already set"))
    }

    /// Whether a fill ordering was set (else factorizations use AMD's).
    #[getter]
    fn has_fill_ordering(&self) -> bool {
        self.fill_ordering.get().is_some()
    }

    /// Pressure at the sensors, shape (n_freqs, n_loads, n_sensors), for the
    /// load cases `loads` (n_loads × n_dofs, the volume-velocity distribution
    /// of each, m³/s per shape function; the load is `jωρ` times it). With
    /// `points` (CSR arrays of the rows `N(x_k)`), `point_admittances`
    /// (n_freqs × n_points, m³/(Pa·s)) enter `Z` at those points.
    #[pyo3(signature = (frequencies, density, sound_speed, admittances, loads, indptr, indices, data,
                        points = None, point_admittances = None))]
    fn sensor_pressures<'py>(
        &self,
        py: Python<'py>,
        frequencies: PyReadonlyArray1<'_, f64>,
        density: f64,
        sound_speed: c64,
        admittances: PyReadonlyArray2<'_, c64>,
        loads: PyReadonlyArray2<'_, c64>,
        indptr: PyReadonlyArray1<'_, i64>,
        indices: PyReadonlyArray1<'_, i64>,
        data: PyReadonlyArray1<'_, f64>,
        points: Option<CsrArrays<'_>>,
        point_admittances: Option<PyReadonlyArray2<'_, c64>>,
    ) -> PyResult<Bound<'py, PyArray3<c64>>> {
        let freqs = frequencies.as_array().to_vec();
        let a = complex_rows(&admittances);
        let u = complex_rows(&loads);
        let pi = row_operator(indptr, indices, data);
        let terms = self.point_terms(points)?;
        let y = match &point_admittances {
            Some(y) => complex_rows(y),
            None => vec![Vec::new(); freqs.len()],
        };
        let medium = Medium {
            density,
            sound_speed,
        };
        let out = py.detach(|| {
            let solver = self.solver()?;
            forward::sweep(&self.ops, solver, &pi, medium, &freqs, &a, &u, &terms, &y).py()
        })?;
        let (nf, nl, ns) = (out.len(), u.len(), pi.n_rows());
        Ok(Array3::from_shape_fn((nf, nl, ns), |(f, l, s)| out[f][l][s]).into_pyarray(py))
    }

    /// Solves `Z x = b` (op "N"), `Zᵀ x = b` ("T") or `Zᴴ x = b` ("H") for the
    /// columns of `rhs` (n_dofs × k); `points` and `point_admittances` as in
    /// `sensor_pressures` (one admittance per point).
    #[pyo3(signature = (frequency, density, sound_speed, admittances, rhs, op = "N",
                        points = None, point_admittances = None))]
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
        let a = admittances.as_array().to_vec();
        let terms = self.point_terms(points)?;
        let y = point_admittances.map_or_else(Vec::new, |y| y.as_array().to_vec());
        terms.check(&y).py()?;
        let medium = Medium {
            density,
            sound_speed,
        };
        solve_columns(py, rhs, "the model", self.mesh.n_dofs(), |x| {
            let solver = self.solver()?;
            let omega = 2.0 * std::f64::consts::PI * frequency;
            let z = forward::system_values(&self.ops, omega, medium, &a, &terms, &y);
            let factor = solver.factor(&z, frequency).py()?;
            factor.solve_in_place(op, x, frequency).py()?;
            Ok(())
        })
    }

    /// One CRE evaluation at one frequency by path "C" (sensor space), "B"
    /// (eliminated 2N system) or "A" (the paper's enlarged system). Returns a
    /// dict of arrays; fields and densities on request, and with
    /// `hessian_groups` (lists of patch indices, one admittance each; path
    /// "C" only) the exact Hessian of `e²` in their real and imaginary parts.
    /// `points` and `point_admittances` as in `solve`; `grad_point` holds
    /// the gradient in each point admittance.
    #[pyo3(signature = (frequency, density, sound_speed, admittances, less_reliable, loads,
                        measured, weights, beta, indptr, indices, data, path = "C",
                        fields = false, densities = false, hessian_groups = None,
                        free_gain = None, points = None, point_admittances = None))]
    fn cre_evaluate<'py>(
        &self,
        py: Python<'py>,
        frequency: f64,
        density: f64,
        sound_speed: c64,
        admittances: PyReadonlyArray1<'_, c64>,
        less_reliable: Vec<bool>,
        loads: PyReadonlyArray2<'_, c64>,
        measured: PyReadonlyArray2<'_, c64>,
        weights: PyReadonlyArray1<'_, f64>,
        beta: f64,
        indptr: PyReadonlyArray1<'_, i64>,
        indices: PyReadonlyArray1<'_, i64>,
        data: PyReadonlyArray1<'_, f64>,
        path: &str,
        fields: bool,
        densities: bool,
        hessian_groups: Option<Vec<Vec<usize>>>,
        free_gain: Option<Vec<bool>>,
        points: Option<CsrArrays<'_>>,
        point_admittances: Option<PyReadonlyArray1<'_, c64>>,
    ) -> PyResult<Bound<'py, PyDict>> {
        let free_gain = free_gain.unwrap_or_default();
        let terms = self.point_terms(points)?;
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
        let pi = row_operator(indptr, indices, data);
        let medium = Medium {
            density,
            sound_speed,
        };
        if !matches!(path, "A" | "B" | "C") {
            return Err(CoreError::new_err(format!(
                "path must be 'A', 'B' or 'C', got {path:?}"
            )));
        }
        let (eval, hess, dens) = py.detach(|| -> PyResult<_> {
            let pb = CreProblem {
                mesh: &self.mesh,
                ops: &self.ops,
                sensors: &pi,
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
                "A" => (cre::enlarged::evaluate(&pb).py()?, Vec::new()),
                "B" => (cre::eliminated::evaluate(&pb).py()?, Vec::new()),
                _ => cre::sensor_space::evaluate_with_hessian(&pb, self.solver()?, &groups).py()?,
            };
            let dens: Vec<Vec<f64>> = if densities {
                (0..a.len())
                    .map(|m| {
                        if less_reliable[m] {
                            cre::facet_densities(&self.mesh, &eval.multiplier, m)
                        } else {
                            Vec::new()
                        }
                    })
                    .collect()
            } else {
                Vec::new()
            };
            Ok((eval, hess, dens))
        })?;
        let out = PyDict::new(py);
        out.set_item("e2", eval.e2.clone().into_pyarray(py))?;
        out.set_item(
            "measurement_part",
            eval.measurement_part.clone().into_pyarray(py),
        )?;
        out.set_item("wall_part", eval.wall_part.clone().into_pyarray(py))?;
        out.set_item("noise_floor", eval.noise_floor)?;
        out.set_item("gain", eval.gain.clone().into_pyarray(py))?;
        let ga = &eval.grad_admittance;
        out.set_item(
            "grad_admittance",
            Array2::from_shape_fn((ga.len(), 2), |(m, k)| ga[m][k]).into_pyarray(py),
        )?;
        let gp = &eval.grad_point;
        out.set_item(
            "grad_point",
            Array2::from_shape_fn((gp.len(), 2), |(k, i)| gp[k][i]).into_pyarray(py),
        )?;
        out.set_item(
            "grad_sound_speed",
            eval.grad_sound_speed.to_vec().into_pyarray(py),
        )?;
        let gl = &eval.grad_load;
        out.set_item(
            "grad_load",
            Array2::from_shape_fn((gl.len(), 2), |(l, k)| gl[l][k]).into_pyarray(py),
        )?;
        if fields {
            let to_np =
                |m: &Mat<c64>| Array2::from_shape_fn((m.nrows(), m.ncols()), |(i, j)| m[(i, j)]);
            out.set_item("pressure", to_np(&eval.pressure).into_pyarray(py))?;
            out.set_item("multiplier", to_np(&eval.multiplier).into_pyarray(py))?;
        }
        if !groups.is_empty() {
            let k = 2 * groups.len();
            out.set_item(
                "hessian",
                Array2::from_shape_fn((k, k), |(i, j)| hess[i * k + j]).into_pyarray(py),
            )?;
        }
        if densities {
            let list: Vec<Bound<'py, PyArray1<f64>>> =
                dens.into_iter().map(|d| d.into_pyarray(py)).collect();
            out.set_item("facet_density", list)?;
        }
        Ok(out)
    }
}

impl Discretization {
    fn patch_item<'a, T>(&self, items: &'a [T], m: usize) -> PyResult<&'a T> {
        items.get(m).ok_or_else(|| {
            CoreError::new_err(format!(
                "patch index {m} is out of range 0..{}",
                items.len()
            ))
        })
    }
}

/// Sets the number of threads of faer's factorizations and of assembly.
#[pyfunction]
fn set_num_threads(n: usize) {
    let n = n.max(1);
    faer::set_global_parallelism(match std::num::NonZeroUsize::new(n) {
        Some(k) if n > 1 => faer::Par::Rayon(k),
        _ => faer::Par::Seq,
    });
}

/// The threads the core works with (set by `set_num_threads`).
#[pyfunction]
fn num_threads() -> usize {
    faer::get_global_parallelism().degree().max(1)
}

/// Chooses the sparse factorization of `Z`: "ldlt" (complex symmetric
/// supernodal LDLᵀ on an AMD ordering, with a fallback to LU; the default) or
/// "lu" (faer's LU with partial pivoting, every time).
#[pyfunction]
fn set_factorization(kind: &str) -> PyResult<()> {
    match kind {
        "ldlt" => solve::set_lu_only(false),
        "lu" => solve::set_lu_only(true),
        other => {
            return Err(PyValueError::new_err(format!(
                "unknown factorization {other:?}: use \"ldlt\" or \"lu\""
            )))
        }
    }
    Ok(())
}

/// The factorization chosen by `set_factorization`.
#[pyfunction]
fn factorization() -> &'static str {
    if solve::lu_only() {
        "lu"
    } else {
        "ldlt"
    }
}

#[pymodule]
fn _core(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<Discretization>()?;
    m.add_function(wrap_pyfunction!(set_num_threads, m)?)?;
    m.add_function(wrap_pyfunction!(num_threads, m)?)?;
    m.add_function(wrap_pyfunction!(set_factorization, m)?)?;
    m.add_function(wrap_pyfunction!(factorization, m)?)?;
    reduced::register(m)?;
    let py = m.py();
    m.add("CoreError", py.get_type::<CoreError>())?;
    m.add("MeshError", py.get_type::<MeshError>())?;
    m.add("SensorOutsideError", py.get_type::<SensorOutsideError>())?;
    m.add("SingularSystemError", py.get_type::<SingularSystemError>())?;
    Ok(())
}

// The discretization's pattern product, shared by its operator products.
impl Discretization {
    /// The pattern product of [`cre_core::linalg::product::symmetric_product`] on numpy
    /// arrays (C-contiguous), the GIL released.
    fn product<'py, T>(
        &self,
        py: Python<'py>,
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
                let order = self.product_order()?;
                cre_core::linalg::product::symmetric_product(&self.ops.pattern, order, v, xs, k)
            })
            .py()?;
        Ok(Array2::from_shape_vec((x.shape()[0], k), y)
            .unwrap()
            .into_pyarray(py))
    }
}
