//! Finite elements of the Helmholtz equation: the mesh and its dofs, the
//! element matrices, their assembly on one sparse pattern, the sensor rows
//! and the forward solves.

pub mod assemble;
pub mod discretization;
pub mod element;
pub mod forward;
pub mod gather;
pub mod mesh;
pub mod sensors;
