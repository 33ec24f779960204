//! The class `SensorRows`: a sensor operator `Π` checked once and kept in
//! the core, so that repeated evaluations neither copy nor check it again.

use cre_core::fem::forward::RowOperator;
use pyo3::prelude::*;

use crate::errors::CoreError;

/// The rows `N(x_s)` of the sensors of one discretization (made by
/// `Discretization.sensor_rows`).
#[pyclass(module = "cre._core", frozen)]
pub struct SensorRows {
    rows: RowOperator,
    n_dofs: usize,
}

#[pymethods]
impl SensorRows {
    /// Number of sensors (rows).
    #[getter]
    fn n_sensors(&self) -> usize {
        self.rows.n_rows()
    }
}

impl SensorRows {
    /// Rows already checked against a model of `n_dofs` dofs.
    pub(crate) fn new(rows: RowOperator, n_dofs: usize) -> Self {
        SensorRows { rows, n_dofs }
    }

    /// The rows, if they were made for a model of `n_dofs` dofs.
    pub(crate) fn rows_for(&self, n_dofs: usize) -> PyResult<&RowOperator> {
        if self.n_dofs == n_dofs {
            Ok(&self.rows)
        } else {
            Err(CoreError::new_err(format!(
                "the sensor rows were made for a model of {} dofs, this one has {n_dofs}",
                self.n_dofs
            )))
        }
    }
}
