//! Path (A) of theory §4: the paper's enlarged saddle-point
//! system, with one wall pressure field `Q_m` per less reliable material on
//! its patch dofs (`U_m = a_m Q_m`). Unknowns `(P, Q_m…, Λ)`, size
//! `2N + Σ N_m`. Kept as the reference the paper describes; it needs
//! `a_m ≠ 0` on every less reliable patch.

use faer::sparse::Triplet;
use faer::{c64, Mat};

use super::eliminated::{sensor_block, sensor_rhs};
use super::{finish, CreEvaluation, CreProblem};
use crate::error::{CreError, Result};
use crate::fem::forward::{load_vectors, system_values};
use crate::linalg::solve::solve_triplets;

pub fn evaluate(pb: &CreProblem) -> Result<CreEvaluation> {
    pb.validate()?;
    pb.check_fixed_gains("A")?;
    let (f, omega) = (pb.frequency, pb.omega());
    let rho = pb.medium.density;
    let n = pb.ops.pattern.n;
    let p = &pb.ops.pattern;
    let set = pb.less_reliable_patches();
    if let Some(&m) = set
        .iter()
        .find(|&&m| pb.admittances[m] == c64::new(0.0, 0.0))
    {
        return Err(CreError::InvalidInput(format!(
            "the enlarged system (path A) needs a nonzero admittance on every less reliable \
             patch; patch {m} has 0"
        )));
    }
    // Z₀: the forward matrix with only the reliable patches' admittances (and
    // the point admittances, which are always reliable).
    let reliable_a: Vec<c64> = (0..pb.admittances.len())
        .map(|m| {
            if pb.less_reliable[m] {
                c64::new(0.0, 0.0)
            } else {
                pb.admittances[m]
            }
        })
        .collect();
    let z0 = system_values(
        pb.ops,
        omega,
        pb.medium,
        &reliable_a,
        pb.points,
        pb.point_admittances,
    );

    // Offsets: P at 0, Q_m after, Λ last.
    let mut offsets = Vec::new();
    let mut size = n;
    for &m in &set {
        offsets.push(size);
        size += pb.mesh.patches[m].dofs.len();
    }
    let lam_off = size;
    size += n;

    let mut t = Vec::new();
    for j in 0..n {
        for k in p.col_ptr[j]..p.col_ptr[j + 1] {
            let i = p.row_idx[k];
            t.push(Triplet::new(lam_off + i, j, z0[k]));
            t.push(Triplet::new(j, lam_off + i, z0[k].conj()));
        }
    }
    sensor_block(pb, 0, &mut t);
    for (q, &m) in set.iter().enumerate() {
        let a = pb.admittances[m];
        let dofs = &pb.mesh.patches[m].dofs;
        let local = |d: usize| offsets[q] + dofs.binary_search(&d).expect("patch dof");
        let b = &pb.ops.boundary_mass[m];
        let dscale = omega * omega * rho * rho * a.norm_sqr();
        let couple = c64::new(0.0, omega * rho) * a;
        for k in 0..b.values.len() {
            let (i, j, v) = (b.rows[k], b.cols[k], b.values[k]);
            let d = c64::new(dscale * v, 0.0);
            t.push(Triplet::new(i, j, d));
            t.push(Triplet::new(i, local(j), -d));
            t.push(Triplet::new(local(i), j, -d));
            t.push(Triplet::new(local(i), local(j), d));
            t.push(Triplet::new(lam_off + i, local(j), couple * v));
            t.push(Triplet::new(local(i), lam_off + j, couple.conj() * v));
        }
    }
    let loads = load_vectors(pb.ops.pattern.n, omega, rho, pb.loads);
    let nl = pb.n_loads();
    let mut x = Mat::<c64>::zeros(size, nl);
    for l in 0..nl {
        sensor_rhs(pb, l, 0, &mut x);
        for i in 0..n {
            x[(lam_off + i, l)] = loads[(i, l)];
        }
    }
    solve_triplets(size, &t, x.as_mut(), f)?;
    let pressure = Mat::from_fn(n, nl, |i, l| x[(i, l)]);
    let multiplier = Mat::from_fn(n, nl, |i, l| x[(lam_off + i, l)]);
    // The wall part from the paper's own unknowns, ω²ρ²|a|² (Q − P)ᴴ B (Q − P),
    // so that this path checks the others independently of Λ.
    let mut wall = vec![0.0; nl];
    for (q, &m) in set.iter().enumerate() {
        let dofs = &pb.mesh.patches[m].dofs;
        let b = &pb.ops.boundary_mass[m];
        let dscale = omega * omega * rho * rho * pb.admittances[m].norm_sqr();
        for (l, w) in wall.iter_mut().enumerate() {
            let diff = |d: usize| x[(offsets[q] + dofs.binary_search(&d).unwrap(), l)] - x[(d, l)];
            *w += dscale
                * b.rows
                    .iter()
                    .zip(&b.cols)
                    .zip(&b.values)
                    .map(|((&i, &j), &v)| (diff(i).conj() * diff(j)).re * v)
                    .sum::<f64>();
        }
    }
    let mut eval = finish(pb, pressure, multiplier, &loads);
    for l in 0..nl {
        eval.e2[l] = wall[l] + eval.measurement_part[l];
        eval.wall_part[l] = wall[l];
    }
    Ok(eval)
}
