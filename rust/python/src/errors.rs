//! The exceptions of `cre._core` and the mapping of the core's errors to them.

use cre_core::error::CreError;
use pyo3::create_exception;
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;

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
pub trait OrPyErr<T> {
    fn py(self) -> PyResult<T>;
}

impl<T> OrPyErr<T> for Result<T, CreError> {
    fn py(self) -> PyResult<T> {
        self.map_err(core_error)
    }
}

/// Adds the exceptions to the module.
pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    let py = m.py();
    m.add("CoreError", py.get_type::<CoreError>())?;
    m.add("MeshError", py.get_type::<MeshError>())?;
    m.add("SensorOutsideError", py.get_type::<SensorOutsideError>())?;
    m.add("SingularSystemError", py.get_type::<SingularSystemError>())?;
    Ok(())
}
