//! Supernodal `LDLᵀ` of complex *symmetric* (not Hermitian) matrices.
//!
//! The acoustic matrix `Z = K − k²M₀ + jωρ Σ a_m B_m` is complex symmetric:
//! `Zᵀ = Z`, `Zᴴ ≠ Z`. faer's sparse Cholesky factors Hermitian matrices
//! and its sparse LU orders the columns with COLAMD and bounds the fill by
//! the structure of `ZᵀZ`, about twice the fill of a symmetric ordering
//! (measured with SuperLU, docs/performance.md). Here the symmetric pattern
//! is ordered with AMD and analysed by faer's symbolic supernodal Cholesky;
//! the numeric factorization `P Z Pᵀ = L D Lᵀ` (unit lower `L`, diagonal
//! `D`, no transposes conjugated) is ours: left-looking over supernodes,
//! dense updates by faer's matrix products.
//!
//! There is no pivoting: a zero or non-finite pivot is an error, and a
//! small one shows up in the residual check of the caller (`solve.rs`),
//! which then falls back to faer's LU with partial pivoting.
//!
//! `symbolic`: ordering, supernodes and the parallel schedule of a pattern;
//! `numeric`: the factorization over supernodes; `dense`: its kernel on one
//! supernode; `solve`: the triangular solves.

pub(crate) mod dense;
pub(crate) mod numeric;
mod solve;
mod symbolic;
#[cfg(test)]
mod tests;

pub use symbolic::is_symmetric;

use faer::c64;
use faer::sparse::linalg::cholesky::SymbolicCholesky;

/// The ordering and supernodal structure of one symmetric pattern.
pub struct SymmetricSymbolic {
    n: usize,
    perm_fwd: Vec<usize>,
    symbolic: SymbolicCholesky<usize>,
    /// Lower triangle of `P Z Pᵀ` in CSC, and where each entry comes from in
    /// the pattern's values.
    lower_ptr: Vec<usize>,
    lower_row: Vec<usize>,
    lower_src: Vec<usize>,
    /// The supernode of each (permuted) column.
    owner: Vec<usize>,
    /// For each supernode, the earlier supernodes whose columns update it.
    updaters_ptr: Vec<usize>,
    updaters: Vec<usize>,
    /// Subtrees factorized in parallel, as ranges of supernodes (postorder),
    /// and the supernodes above them, factorized after them in this order.
    subtrees: Vec<(usize, usize)>,
    top: Vec<usize>,
}

/// The numeric factors `L` (supernode by supernode) and `D`.
pub struct LdltFactor<'a> {
    symbolic: &'a SymmetricSymbolic,
    l: Vec<c64>,
    d: Vec<c64>,
}

/// A pivot of `D` that is zero or not finite: the matrix needs pivoting.
#[derive(Debug)]
pub struct ZeroPivot {
    pub column: usize,
}
