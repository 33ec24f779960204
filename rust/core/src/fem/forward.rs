//! The forward Helmholtz problem `Z(ω, a) P = F` (theory §2):
//! `Z = K − (ω/c)² M₀ + jωρ Σ_m a_m B_m + jωρ Σ_k Y_k n_k n_kᵀ`, assembled as
//! values on the fixed pattern, factorized, solved and sampled at the sensors.
//!
//! The last sum holds admittances concentrated at points (a hole through a
//! wall): `Y_k` is the volume velocity out of the cavity per unit pressure,
//! m³/(Pa·s), and `n_k = N(x_k)` the shape functions at the point, a row of
//! the sensor operator. The weak form's wall term `jωρ ∫ w a p dΓ` with
//! `a = Y δ(x − x_k)` gives exactly `jωρ Y w(x_k) p(x_k)`.

use faer::{c64, Mat};

use crate::error::{CreError, Result};
use crate::fem::assemble::{Operators, SparseValues};
use crate::linalg::pattern::Pattern;
use crate::linalg::solve::{Op, SystemSolver};

/// The fluid and frequency of one system matrix. A complex `sound_speed`
/// models bulk damping.
#[derive(Clone, Copy, Debug)]
pub struct Medium {
    pub density: f64,
    pub sound_speed: c64,
}

/// The rank-one matrices `n_k n_kᵀ` of point admittances, on the pattern.
#[derive(Debug, Clone, Default)]
pub struct PointTerms {
    pub terms: Vec<SparseValues>,
}

impl PointTerms {
    /// `n_k n_kᵀ` for every row `n_k` of `rows` (shape functions at points, as
    /// the sensor operator gives them). The dofs of one row belong to one
    /// cell, so every product falls on the pattern.
    pub fn new(pattern: &Pattern, rows: &RowOperator) -> Result<Self> {
        let mut terms = Vec::with_capacity(rows.n_rows());
        for k in 0..rows.n_rows() {
            let span = rows.indptr[k]..rows.indptr[k + 1];
            let mut t = SparseValues::default();
            for a in span.clone() {
                for b in span.clone() {
                    let (i, j) = (rows.indices[a], rows.indices[b]);
                    if i >= pattern.n || j >= pattern.n {
                        return Err(CreError::InvalidInput(format!(
                            "point {k} refers to dof {} of a model with {} dofs",
                            i.max(j),
                            pattern.n
                        )));
                    }
                    let col = &pattern.row_idx[pattern.col_ptr[j]..pattern.col_ptr[j + 1]];
                    let at = col.binary_search(&i).map_err(|_| {
                        CreError::InvalidInput(format!(
                            "the shape functions of point {k} couple dofs {i} and {j}, which \
                             share no cell"
                        ))
                    })?;
                    t.positions.push(pattern.col_ptr[j] + at);
                    t.values.push(rows.data[a] * rows.data[b]);
                    t.rows.push(i);
                    t.cols.push(j);
                }
            }
            terms.push(t);
        }
        Ok(PointTerms { terms })
    }

    pub fn len(&self) -> usize {
        self.terms.len()
    }

    pub fn is_empty(&self) -> bool {
        self.terms.is_empty()
    }

    /// Rejects admittances of the wrong number or not finite.
    pub fn check(&self, admittances: &[c64]) -> Result<()> {
        if admittances.len() != self.len() {
            return Err(CreError::InvalidInput(format!(
                "{} point admittances for {} points",
                admittances.len(),
                self.len()
            )));
        }
        if let Some(k) = admittances
            .iter()
            .position(|y| !(y.re.is_finite() && y.im.is_finite()))
        {
            return Err(CreError::InvalidInput(format!(
                "the admittance of point {k} is not finite"
            )));
        }
        Ok(())
    }
}

/// Values of `Z(ω, a)` on the pattern; `admittances[m]` (m/(Pa·s)) applies to
/// patch `m`, `point_admittances[k]` (m³/(Pa·s)) to the point of `points.terms[k]`.
pub fn system_values(
    ops: &Operators,
    omega: f64,
    medium: Medium,
    admittances: &[c64],
    points: &PointTerms,
    point_admittances: &[c64],
) -> Vec<c64> {
    let k2 = (c64::new(omega, 0.0) / medium.sound_speed).powi(2);
    let mut z: Vec<c64> = ops
        .stiffness
        .iter()
        .zip(&ops.mass)
        .map(|(&k, &m)| c64::new(k, 0.0) - k2 * m)
        .collect();
    let jwr = c64::new(0.0, omega * medium.density);
    for (b, &a) in ops.boundary_mass.iter().zip(admittances) {
        if a != c64::new(0.0, 0.0) {
            b.add_scaled_to(jwr * a, &mut z);
        }
    }
    for (t, &y) in points.terms.iter().zip(point_admittances) {
        if y != c64::new(0.0, 0.0) {
            t.add_scaled_to(jwr * y, &mut z);
        }
    }
    z
}

/// Load vectors `F = jωρ f_l`, one column per load case. `loads[l]` is the
/// volume-velocity distribution of load case `l` on the dofs (m³/s per shape
/// function): `∫_{Γ_v} N u_s dΓ` for a vibrating patch and `Q N(x₀)` for a
/// monopole of volume velocity `Q` at `x₀`, summed over the sources.
pub fn load_vectors(n_dofs: usize, omega: f64, density: f64, loads: &[Vec<c64>]) -> Mat<c64> {
    let jwr = c64::new(0.0, omega * density);
    Mat::from_fn(n_dofs, loads.len(), |i, l| jwr * loads[l][i])
}

/// A sparse row-major operator (the sensor operator `Π`).
#[derive(Debug, Clone)]
pub struct RowOperator {
    pub indptr: Vec<usize>,
    pub indices: Vec<usize>,
    pub data: Vec<f64>,
}

impl RowOperator {
    pub fn n_rows(&self) -> usize {
        self.indptr.len() - 1
    }

    /// `Π x` for one column of `x`.
    pub fn apply(&self, x: faer::ColRef<'_, c64>) -> Vec<c64> {
        (0..self.n_rows())
            .map(|s| {
                (self.indptr[s]..self.indptr[s + 1])
                    .map(|k| x[self.indices[k]] * self.data[k])
                    .sum()
            })
            .collect()
    }
}

/// Pressures at the sensors, `out[f][l][s]`, for each frequency (Hz) with its
/// row of admittances and of point admittances, and each load case.
#[allow(clippy::too_many_arguments)]
pub fn sweep(
    ops: &Operators,
    solver: &SystemSolver,
    sensors: &RowOperator,
    medium: Medium,
    frequencies: &[f64],
    admittances: &[Vec<c64>],
    loads: &[Vec<c64>],
    points: &PointTerms,
    point_admittances: &[Vec<c64>],
) -> Result<Vec<Vec<Vec<c64>>>> {
    if admittances.len() != frequencies.len() || point_admittances.len() != frequencies.len() {
        return Err(CreError::InvalidInput(
            "one row of admittances and of point admittances per frequency is needed".into(),
        ));
    }
    check_loads(loads, ops.pattern.n)?;
    for y in point_admittances {
        points.check(y)?;
    }
    let mut out = Vec::with_capacity(frequencies.len());
    for ((&f, a), y) in frequencies.iter().zip(admittances).zip(point_admittances) {
        let omega = 2.0 * std::f64::consts::PI * f;
        let z = system_values(ops, omega, medium, a, points, y);
        let factor = solver.factor(&z, f)?;
        let mut x = load_vectors(ops.pattern.n, omega, medium.density, loads);
        factor.solve_in_place(Op::Plain, x.as_mut(), f)?;
        out.push((0..x.ncols()).map(|l| sensors.apply(x.col(l))).collect());
    }
    Ok(out)
}

/// Rejects load distributions of the wrong length or with non-finite entries.
pub fn check_loads(loads: &[Vec<c64>], n_dofs: usize) -> Result<()> {
    if loads.is_empty() {
        return Err(CreError::InvalidInput(
            "at least one load case is needed".into(),
        ));
    }
    for (l, f) in loads.iter().enumerate() {
        if f.len() != n_dofs {
            return Err(CreError::InvalidInput(format!(
                "load case {l} has {} entries for {n_dofs} dofs",
                f.len()
            )));
        }
        if f.iter().any(|v| !(v.re.is_finite() && v.im.is_finite())) {
            return Err(CreError::InvalidInput(format!(
                "load case {l} is not finite"
            )));
        }
    }
    Ok(())
}
