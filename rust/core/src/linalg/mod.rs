//! Linear algebra on the pattern of the finite elements: the supernodal
//! complex-symmetric `LDLᵀ`, the factorization of `Z` with its LU fallback,
//! fill and product orderings, sparse products and small dense kernels.

pub mod dense;
pub mod ldlt;
pub mod ordering;
pub mod pattern;
pub mod product;
pub mod solve;
pub mod threads;
