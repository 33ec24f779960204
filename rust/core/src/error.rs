//! The one error type of the crate. Messages are written for the user of the
//! Python package: they say what was wrong and what is allowed.

use std::fmt;

#[derive(Debug, Clone, PartialEq)]
pub enum CreError {
    /// Input arrays with inconsistent shapes or values.
    InvalidInput(String),
    /// A cell with zero (or numerically zero) volume.
    DegenerateCell { cell: usize, measure: f64 },
    /// A boundary facet whose vertices do not form a facet of any cell.
    FacetNotInMesh { patch: usize, facet: usize },
    /// A sensor that lies in no cell of the mesh.
    SensorOutside { sensor: usize, position: [f64; 3] },
    /// The factorization or a solve produced non-finite or inaccurate values.
    Singular { frequency: f64, detail: String },
    /// The sparse factorization itself failed (memory, structure).
    Factorization(String),
}

impl fmt::Display for CreError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            CreError::InvalidInput(msg) => write!(f, "{msg}"),
            CreError::DegenerateCell { cell, measure } => {
                write!(
                    f,
                    "cell {cell} has zero or negative measure ({measure:.3e})"
                )
            }
            CreError::FacetNotInMesh { patch, facet } => write!(
                f,
                "facet {facet} of patch {patch} is not a facet of any volume cell"
            ),
            CreError::SensorOutside { sensor, position } => write!(
                f,
                "sensor {sensor} at ({:.6}, {:.6}, {:.6}) m lies outside the mesh",
                position[0], position[1], position[2]
            ),
            CreError::Singular { frequency, detail } => write!(
                f,
                "the acoustic system is singular at {} Hz ({detail}); an undamped \
                 cavity driven exactly at one of its resonances is the usual cause: add \
                 damping or move the frequency",
                format_g(*frequency)
            ),
            CreError::Factorization(msg) => write!(f, "sparse LU factorization failed: {msg}"),
        }
    }
}

impl std::error::Error for CreError {}

/// A number as a person writes it: `250`, `172.5`, `1e-15`.
pub fn format_g(x: f64) -> String {
    if x != 0.0 && (x.abs() < 1e-3 || x.abs() >= 1e7) {
        format!("{x:e}")
    } else {
        let s = format!("{x:.6}");
        s.trim_end_matches('0').trim_end_matches('.').to_string()
    }
}

pub type Result<T> = std::result::Result<T, CreError>;
