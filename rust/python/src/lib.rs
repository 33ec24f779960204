//! The Python module `cre._core` over the numerical core `cre-core`: converts
//! arrays, releases the GIL around every assembly and solve, and maps the
//! core's errors to Python exceptions. One file per class.

// pyo3 signatures mirror the Python API: tuples of arrays.
#![allow(clippy::type_complexity)]

use pyo3::prelude::*;

mod convert;
mod discretization;
mod errors;
mod evaluation;
mod path_c;
mod sensor_rows;
mod shifted;
mod symmetric;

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

#[pymodule]
fn _core(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<discretization::Discretization>()?;
    m.add_class::<sensor_rows::SensorRows>()?;
    m.add_class::<evaluation::CreEvaluation>()?;
    m.add_function(wrap_pyfunction!(discretization::facet_densities, m)?)?;
    m.add_function(wrap_pyfunction!(set_num_threads, m)?)?;
    m.add_function(wrap_pyfunction!(num_threads, m)?)?;
    m.add(
        "DENSE_THREADED_FROM",
        cre_core::rom::dense_ldlt::THREADED_FROM,
    )?;
    m.add_function(wrap_pyfunction!(symmetric::complex_combination, m)?)?;
    m.add_class::<symmetric::SymmetricFactor>()?;
    m.add_class::<path_c::ReducedPathC>()?;
    m.add_class::<symmetric::DenseBuffers>()?;
    m.add_function(wrap_pyfunction!(symmetric::symmetric_factor, m)?)?;
    m.add_function(wrap_pyfunction!(path_c::reduced_path_c, m)?)?;
    m.add_class::<shifted::ShiftedFactor>()?;
    m.add_function(wrap_pyfunction!(shifted::factor_shifted, m)?)?;
    errors::register(m)?;
    Ok(())
}
