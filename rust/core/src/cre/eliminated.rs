//! Path (B) of theory §4: the wall fields eliminated exactly
//! (`U_m = a_m P_m + (j/ωρ) Λ_m`), leaving the Hermitian indefinite 2N system
//!
//! ```text
//! [ β Πᵀ W Π   Zᴴ  ] [P]   [ β Πᵀ W P̃ ]
//! [ Z         −B_L ] [Λ] = [ F        ]
//! ```
//!
//! solved here by sparse LU as an independent check of path (C).

use faer::sparse::Triplet;
use faer::{c64, Mat};

use super::{finish, CreEvaluation, CreProblem};
use crate::error::Result;
use crate::fem::forward::{load_vectors, system_values};
use crate::linalg::solve::solve_triplets;

/// Triplets of `β Πᵀ W Π` at row/column offset `offset`.
pub fn sensor_block(pb: &CreProblem, offset: usize, out: &mut Vec<Triplet<usize, usize, c64>>) {
    let s = pb.sensors;
    for r in 0..s.n_rows() {
        let w = pb.beta * pb.weights[r];
        for a in s.indptr[r]..s.indptr[r + 1] {
            for b in s.indptr[r]..s.indptr[r + 1] {
                let v = w * s.data[a] * s.data[b];
                out.push(Triplet::new(
                    offset + s.indices[a],
                    offset + s.indices[b],
                    c64::new(v, 0.0),
                ));
            }
        }
    }
}

/// Right-hand side `β Πᵀ W P̃` of load case `l`, added into rows `offset..`.
pub fn sensor_rhs(pb: &CreProblem, l: usize, offset: usize, rhs: &mut Mat<c64>) {
    let s = pb.sensors;
    for r in 0..s.n_rows() {
        let w = pb.beta * pb.weights[r];
        for k in s.indptr[r]..s.indptr[r + 1] {
            rhs[(offset + s.indices[k], l)] += pb.measured[l][r] * (w * s.data[k]);
        }
    }
}

pub fn evaluate(pb: &CreProblem) -> Result<CreEvaluation> {
    pb.validate()?;
    pb.check_fixed_gains("B")?;
    let (f, omega) = (pb.frequency, pb.omega());
    let n = pb.ops.pattern.n;
    let p = &pb.ops.pattern;
    let z = system_values(
        pb.ops,
        omega,
        pb.medium,
        pb.admittances,
        pb.points,
        pb.point_admittances,
    );
    let mut t = Vec::with_capacity(2 * z.len());
    for j in 0..n {
        for k in p.col_ptr[j]..p.col_ptr[j + 1] {
            let i = p.row_idx[k];
            t.push(Triplet::new(n + i, j, z[k]));
            t.push(Triplet::new(j, n + i, z[k].conj()));
        }
    }
    for m in pb.less_reliable_patches() {
        let b = &pb.ops.boundary_mass[m];
        for k in 0..b.values.len() {
            t.push(Triplet::new(
                n + b.rows[k],
                n + b.cols[k],
                c64::new(-b.values[k], 0.0),
            ));
        }
    }
    sensor_block(pb, 0, &mut t);
    let loads = load_vectors(pb.ops.pattern.n, omega, pb.medium.density, pb.loads);
    let nl = pb.n_loads();
    let mut x = Mat::<c64>::zeros(2 * n, nl);
    for l in 0..nl {
        sensor_rhs(pb, l, 0, &mut x);
        for i in 0..n {
            x[(n + i, l)] = loads[(i, l)];
        }
    }
    solve_triplets(2 * n, &t, x.as_mut(), f)?;
    let pressure = Mat::from_fn(n, nl, |i, l| x[(i, l)]);
    let multiplier = Mat::from_fn(n, nl, |i, l| x[(n + i, l)]);
    Ok(finish(pb, pressure, multiplier, &loads))
}
