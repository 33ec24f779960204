//! Numerical core of `cre`: simplex finite elements for the Helmholtz
//! equation, sparse LDLᵀ and LU on faer, and the constitutive relation error.
//! Free of Python: the module `cre._core` is the crate `cre-python`.
//!
//! Layers, each using only those listed before it: [`error`]; [`linalg`]
//! (sparse and dense factorizations and products); [`fem`] (mesh, elements,
//! assembly, sensors, forward solves); [`cre`] (the three paths of the
//! constitutive relation error); [`rom`] (the same on a reduced basis).

// Small dense kernels index several arrays with one loop variable; iterator
// chains would hide the formula.
#![allow(clippy::needless_range_loop)]

pub mod cre;
pub mod error;
pub mod fem;
pub mod linalg;
pub mod rom;
