//! The sensor operator `Π` (theory §2): one row per sensor
//! holding the shape-function values of the cell that contains it, so that
//! `Π P` interpolates nodal pressures at the microphones.

use rayon::prelude::*;

use crate::error::{CreError, Result};
use crate::fem::element::shape;
use crate::fem::mesh::Mesh;

/// A point is inside a cell when its smallest barycentric coordinate is at
/// least `-INSIDE_TOL` (relative; tolerates sensors on faces and walls).
const INSIDE_TOL: f64 = 1e-9;

/// Reference coordinates of `x` in the affine map of cell `c` and the smallest
/// barycentric coordinate (≥ 0 inside).
fn affine_coordinates(mesh: &Mesh, c: usize, x: &[f64; 3]) -> ([f64; 3], f64) {
    let d = mesh.dim;
    let cell = mesh.cell(c);
    let x0 = mesh.coords[cell[0]];
    let mut j = [[0.0; 3]; 3];
    for b in 0..d {
        let xb = mesh.coords[cell[b + 1]];
        for a in 0..d {
            j[a][b] = xb[a] - x0[a];
        }
    }
    let r: Vec<f64> = (0..d).map(|a| x[a] - x0[a]).collect();
    let xi = solve_small(&j, &r, d);
    let lam0 = 1.0 - xi[..d].iter().sum::<f64>();
    let min = xi[..d].iter().copied().fold(lam0, f64::min);
    (xi, min)
}

/// Cramer's rule for the 2×2 or 3×3 system `j ξ = r`.
fn solve_small(j: &[[f64; 3]; 3], r: &[f64], d: usize) -> [f64; 3] {
    let mut xi = [0.0; 3];
    if d == 2 {
        let det = j[0][0] * j[1][1] - j[0][1] * j[1][0];
        xi[0] = (r[0] * j[1][1] - j[0][1] * r[1]) / det;
        xi[1] = (j[0][0] * r[1] - r[0] * j[1][0]) / det;
        return xi;
    }
    let det3 = |m: &[[f64; 3]; 3]| {
        m[0][0] * (m[1][1] * m[2][2] - m[1][2] * m[2][1])
            - m[0][1] * (m[1][0] * m[2][2] - m[1][2] * m[2][0])
            + m[0][2] * (m[1][0] * m[2][1] - m[1][1] * m[2][0])
    };
    let det = det3(j);
    for (col, out) in xi.iter_mut().enumerate() {
        let mut m = *j;
        for a in 0..3 {
            m[a][col] = r[a];
        }
        *out = det3(&m) / det;
    }
    xi
}

/// Newton steps on the isoparametric map, for curved P2 cells.
fn refine(mesh: &Mesh, c: usize, x: &[f64; 3], mut xi: [f64; 3]) -> [f64; 3] {
    let d = mesh.dim;
    let xs = mesh.cell_coords(c);
    let xs = &xs[..mesh.n_cell_nodes()];
    for _ in 0..8 {
        let (n, g) = shape(d, mesh.order, &xi);
        let mut res = [0.0; 3];
        let mut j = [[0.0; 3]; 3];
        for (i, xn) in xs.iter().enumerate() {
            for a in 0..d {
                res[a] += n[i] * xn[a];
                for b in 0..d {
                    j[a][b] += xn[a] * g[i][b];
                }
            }
        }
        let r: Vec<f64> = (0..d).map(|a| x[a] - res[a]).collect();
        let step = solve_small(&j, &r, d);
        for a in 0..d {
            xi[a] += step[a];
        }
        if step[..d].iter().map(|s| s.abs()).fold(0.0, f64::max) < 1e-14 {
            break;
        }
    }
    xi
}

/// CSR arrays `(indptr, indices, data)` of `Π` for `points` (`n × dim`, flat).
pub fn sensor_operator(mesh: &Mesh, points: &[f64]) -> Result<(Vec<usize>, Vec<usize>, Vec<f64>)> {
    let d = mesh.dim;
    if !points.len().is_multiple_of(d) {
        return Err(CreError::InvalidInput(format!(
            "sensor coordinates must have {d} columns for a {d}D mesh"
        )));
    }
    let rows: Vec<(Vec<usize>, Vec<f64>)> = points
        .par_chunks(d)
        .enumerate()
        .map(|(s, p)| {
            let mut x = [0.0; 3];
            x[..d].copy_from_slice(p);
            let (mut best, mut best_xi, mut best_min) = (usize::MAX, [0.0; 3], f64::NEG_INFINITY);
            for c in 0..mesh.n_cells() {
                let (xi, min) = affine_coordinates(mesh, c, &x);
                if min > best_min {
                    (best, best_xi, best_min) = (c, xi, min);
                    if min >= 0.0 {
                        break;
                    }
                }
            }
            if best == usize::MAX || best_min.is_nan() || best_min < -INSIDE_TOL {
                return Err(CreError::SensorOutside {
                    sensor: s,
                    position: x,
                });
            }
            let xi = if mesh.order == 2 {
                refine(mesh, best, &x, best_xi)
            } else {
                best_xi
            };
            let (n, _) = shape(d, mesh.order, &xi);
            let cell = mesh.cell(best);
            Ok((cell.to_vec(), n[..cell.len()].to_vec()))
        })
        .collect::<Result<_>>()?;
    let mut indptr = vec![0];
    let (mut indices, mut data) = (Vec::new(), Vec::new());
    for (cols, vals) in rows {
        indices.extend(cols);
        data.extend(vals);
        indptr.push(indices.len());
    }
    Ok((indptr, indices, data))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::fem::mesh::tests::square;

    #[test]
    fn interpolates_quadratics_exactly_with_p2() {
        let (p, c, f) = square();
        let mesh = Mesh::new(2, &p, &c, 3, &f, 2).unwrap();
        let field: Vec<f64> = mesh
            .coords
            .iter()
            .map(|x| x[0] * x[0] + 2.0 * x[0] * x[1])
            .collect();
        let pts = [0.3, 0.2, 0.9, 0.7, 0.0, 1.0];
        let (ptr, idx, val) = sensor_operator(&mesh, &pts).unwrap();
        for s in 0..3 {
            let v: f64 = (ptr[s]..ptr[s + 1]).map(|k| val[k] * field[idx[k]]).sum();
            let (x, y) = (pts[2 * s], pts[2 * s + 1]);
            assert!((v - (x * x + 2.0 * x * y)).abs() < 1e-13);
        }
    }

    #[test]
    fn sensor_outside_is_named() {
        let (p, c, f) = square();
        let mesh = Mesh::new(2, &p, &c, 3, &f, 1).unwrap();
        let err = sensor_operator(&mesh, &[0.5, 0.5, 1.5, 0.5]).unwrap_err();
        assert_eq!(
            err,
            CreError::SensorOutside {
                sensor: 1,
                position: [1.5, 0.5, 0.0]
            }
        );
    }
}
