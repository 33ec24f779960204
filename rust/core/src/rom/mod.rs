//! The reduced-order CRE: the shifted real factor that builds a reduced
//! basis, the dense complex-symmetric `LDLᵀ` of the reduced system and
//! path (C) on the dense reduced operators.

pub mod dense_ldlt;
pub mod path_c;
pub mod shifted;
