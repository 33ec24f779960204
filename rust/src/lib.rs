//! Numerical core of `cre`: simplex finite elements for the Helmholtz
//! equation, sparse LDLᵀ and LU on faer, and the constitutive relation error.
//! Everything here is free of Python except `py`, the one glue module.

// Small dense kernels index several arrays with one loop variable; iterator
// chains would hide the formula.
#![allow(clippy::needless_range_loop)]

pub mod assemble;
pub mod cre;
pub mod dense;
pub mod dense_ldlt;
pub mod element;
pub mod error;
pub mod forward;
pub mod gather;
pub mod ldlt;
pub mod mesh;
pub mod ordering;
pub mod product;
pub mod reduced;
pub mod sensors;
pub mod solve;

mod py;
