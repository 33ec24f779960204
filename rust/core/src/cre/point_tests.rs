//! Point admittances in the CRE: the three paths agree with them, their
//! gradient is the envelope-theorem one, and `n nᵀ` sits where it should.

use faer::c64;

use super::{eliminated, enlarged, sensor_space, CreEvaluation, CreProblem};
use crate::fem::assemble::Operators;
use crate::fem::forward::{Medium, PointTerms, RowOperator};
use crate::fem::mesh::Mesh;
use crate::fem::sensors::sensor_operator;
use crate::linalg::solve::SystemSolver;

/// A 1.2 m × 0.8 m rectangle in `nx × ny` squares split in two triangles;
/// patch 0 is the bottom edge (y = 0), patch 1 the right edge (x = 1.2).
fn rectangle(nx: usize, ny: usize, order: usize) -> Mesh {
    let (lx, ly) = (1.2, 0.8);
    let mut pts = Vec::new();
    for j in 0..=ny {
        for i in 0..=nx {
            pts.push(lx * i as f64 / nx as f64);
            pts.push(ly * j as f64 / ny as f64);
        }
    }
    let id = |i: usize, j: usize| (j * (nx + 1) + i) as i64;
    let mut cells = Vec::new();
    for j in 0..ny {
        for i in 0..nx {
            cells.extend([id(i, j), id(i + 1, j), id(i + 1, j + 1)]);
            cells.extend([id(i, j), id(i + 1, j + 1), id(i, j + 1)]);
        }
    }
    let bottom = (0..nx).flat_map(|i| [id(i, 0), id(i + 1, 0)]).collect();
    let right = (0..ny).flat_map(|j| [id(nx, j), id(nx, j + 1)]).collect();
    Mesh::new(2, &pts, &cells, 3, &[bottom, right], order).unwrap()
}

fn rows(mesh: &Mesh, points: &[f64]) -> RowOperator {
    let (indptr, indices, data) = sensor_operator(mesh, points).unwrap();
    RowOperator {
        indptr,
        indices,
        data,
    }
}

struct Case {
    mesh: Mesh,
    ops: Operators,
    sensors: RowOperator,
    points: PointTerms,
    loads: Vec<Vec<c64>>,
    measured: Vec<Vec<c64>>,
    weights: Vec<f64>,
}

impl Case {
    fn new(order: usize) -> Self {
        let mesh = rectangle(6, 4, order);
        let ops = Operators::assemble(&mesh).unwrap();
        let sensor_xy = [0.2, 0.3, 0.7, 0.5, 1.0, 0.2, 0.5, 0.7, 0.9, 0.65];
        let sensors = rows(&mesh, &sensor_xy);
        // Two holes: one on the bottom edge, one on the right edge between nodes.
        let points = PointTerms::new(&ops.pattern, &rows(&mesh, &[0.43, 0.0, 1.2, 0.37])).unwrap();
        // Load case 0: the bottom edge vibrates; case 1: a monopole inside.
        let n = ops.pattern.n;
        let mut monopole = vec![c64::new(0.0, 0.0); n];
        let m = rows(&mesh, &[0.31, 0.52]);
        for k in m.indptr[0]..m.indptr[1] {
            monopole[m.indices[k]] = c64::new(0.0, 2e-3) * m.data[k];
        }
        let panel = ops.boundary_load[0]
            .iter()
            .map(|&v| c64::new(v, 0.0))
            .collect();
        let ns = sensors.n_rows();
        let measured = (0..2)
            .map(|l| {
                (0..ns)
                    .map(|s| c64::new(0.3 + 0.1 * s as f64, -0.2 * l as f64 + 0.05 * s as f64))
                    .collect()
            })
            .collect();
        let weights = (0..ns).map(|s| 1.0 + 0.5 * s as f64).collect();
        Case {
            mesh,
            ops,
            sensors,
            points,
            loads: vec![panel, monopole],
            measured,
            weights,
        }
    }

    fn problem<'a>(&'a self, a: &'a [c64], y: &'a [c64], less: &'a [bool]) -> CreProblem<'a> {
        CreProblem {
            mesh: &self.mesh,
            ops: &self.ops,
            sensors: &self.sensors,
            medium: Medium {
                density: 1.2,
                sound_speed: c64::new(343.0, 0.0),
            },
            frequency: 160.0,
            admittances: a,
            points: &self.points,
            point_admittances: y,
            less_reliable: less,
            loads: &self.loads,
            measured: &self.measured,
            weights: &self.weights,
            beta: 1.0,
            free_gain: &[],
        }
    }
}

fn total(e: &CreEvaluation) -> f64 {
    e.e2.iter().sum()
}

#[test]
fn point_terms_are_n_n_transposed_on_the_pattern() {
    for order in [1, 2] {
        let case = Case::new(order);
        let r = rows(&case.mesh, &[0.43, 0.0, 1.2, 0.37]);
        for (k, t) in case.points.terms.iter().enumerate() {
            let span = r.indptr[k]..r.indptr[k + 1];
            assert_eq!(t.values.len(), span.len() * span.len());
            for q in 0..t.values.len() {
                assert_eq!(case.ops.pattern.row_idx[t.positions[q]], t.rows[q]);
                let a = span.clone().find(|&a| r.indices[a] == t.rows[q]).unwrap();
                let b = span.clone().find(|&b| r.indices[b] == t.cols[q]).unwrap();
                assert_eq!(t.values[q], r.data[a] * r.data[b]);
            }
            // The shape functions sum to one: the entries of n nᵀ sum to one.
            let sum: f64 = t.values.iter().sum();
            assert!((sum - 1.0).abs() < 1e-13, "order {order}, point {k}: {sum}");
        }
    }
}

#[test]
fn the_three_paths_agree_with_point_admittances() {
    for order in [1, 2] {
        let case = Case::new(order);
        let a = [c64::new(2e-4, -1e-4), c64::new(1e-4, 3e-4)];
        let y = [c64::new(3e-6, -8e-6), c64::new(1e-6, 2e-6)];
        let less = [true, false];
        let pb = case.problem(&a, &y, &less);
        let solver = SystemSolver::new(&case.ops.pattern, None).unwrap();
        let c = sensor_space::evaluate(&pb, &solver).unwrap();
        let b = eliminated::evaluate(&pb).unwrap();
        let e = enlarged::evaluate(&pb).unwrap();
        for other in [&b, &e] {
            let rel = (total(other) - total(&c)).abs() / total(&c);
            // The three paths solve the same equations exactly: they differ by the
            // rounding of their factorizations only (κ ε on these small systems).
            assert!(rel < 1e-9, "order {order}: e² differs by {rel:e}");
            for k in 0..2 {
                for i in 0..2 {
                    let (g, h) = (c.grad_point[k][i], other.grad_point[k][i]);
                    assert!((g - h).abs() <= 1e-7 * g.abs().max(1e-300), "{g} vs {h}");
                }
            }
        }
        // The points change the answer: without them e² differs.
        let none = [c64::new(0.0, 0.0); 2];
        let without = sensor_space::evaluate(&case.problem(&a, &none, &less), &solver).unwrap();
        assert!((total(&without) - total(&c)).abs() > 1e-3 * total(&c));
    }
}

#[test]
fn the_point_gradient_is_the_derivative_of_e2() {
    let case = Case::new(2);
    let a = [c64::new(2e-4, -1e-4), c64::new(0.0, 0.0)];
    let less = [true, true];
    let solver = SystemSolver::new(&case.ops.pattern, None).unwrap();
    let y0 = [c64::new(3e-6, -8e-6), c64::new(1e-6, 2e-6)];
    let base = sensor_space::evaluate(&case.problem(&a, &y0, &less), &solver).unwrap();
    for k in 0..2 {
        for (i, dir) in [c64::new(1.0, 0.0), c64::new(0.0, 1.0)].iter().enumerate() {
            // e² (about 7e5 here) changes by only g·h over a step, so the
            // step cannot be small: at h = 1e-3 |Y| the rounding of e² alone
            // moves the difference quotient by about 1e-6 (measured: 1.3e-6
            // for point 1, 4e-6 at 1e-4 |Y|). At 3e-2 |Y| rounding gives
            // about 1e-8 and the O(h²) truncation (1.3e-7 measured at 0.1 |Y|)
            // about 1e-8: the gradient must match to 1e-6.
            let h = 3e-2 * y0[k].norm();
            let at = |s: f64| {
                let mut y = y0;
                y[k] += *dir * (s * h);
                total(&sensor_space::evaluate(&case.problem(&a, &y, &less), &solver).unwrap())
            };
            let fd = (at(1.0) - at(-1.0)) / (2.0 * h);
            let g = base.grad_point[k][i];
            assert!(
                (fd - g).abs() < 1e-6 * g.abs(),
                "point {k}, part {i}: {g} vs {fd}"
            );
        }
    }
}

#[test]
fn wrong_point_input_is_refused() {
    let case = Case::new(1);
    let a = [c64::new(0.0, 0.0); 2];
    let less = [false, false];
    let solver = SystemSolver::new(&case.ops.pattern, None).unwrap();
    let one = [c64::new(1e-6, 0.0)];
    let err = sensor_space::evaluate(&case.problem(&a, &one, &less), &solver).unwrap_err();
    assert!(err.to_string().contains("1 point admittances for 2 points"));
    let nan = [c64::new(f64::NAN, 0.0), c64::new(0.0, 0.0)];
    let err = sensor_space::evaluate(&case.problem(&a, &nan, &less), &solver).unwrap_err();
    assert!(err.to_string().contains("point 0 is not finite"));
}
