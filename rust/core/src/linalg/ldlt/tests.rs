//! The `LDLᵀ` against a dense LU, through the solver, its fallback and its schedule.

use faer::linalg::solvers::Solve;
use faer::{c64, Mat, MatRef};

use super::*;
use crate::linalg::pattern::Pattern;
use crate::linalg::solve::{Op, SystemSolver};

/// A deterministic pseudo-random number in [−1, 1).
fn noise(seed: &mut u64) -> f64 {
    *seed = seed
        .wrapping_mul(6364136223846793005)
        .wrapping_add(1442695040888963407);
    ((*seed >> 11) as f64 / (1u64 << 53) as f64) * 2.0 - 1.0
}

/// A complex symmetric matrix on the pattern of `mask` (symmetric), as a
/// pattern, its values and the same matrix dense.
fn symmetric_matrix(mask: &[Vec<bool>], seed: u64) -> (Pattern, Vec<c64>, Mat<c64>) {
    let n = mask.len();
    let mut s = seed;
    let mut dense = Mat::<c64>::zeros(n, n);
    for j in 0..n {
        for i in j..n {
            if mask[i][j] {
                let mut v = c64::new(noise(&mut s), noise(&mut s));
                if i == j {
                    // Indefinite real part, as K − k²M₀ between modes.
                    v += c64::new(if j % 3 == 0 { -6.0 } else { 6.0 }, 0.5);
                }
                dense[(i, j)] = v;
                dense[(j, i)] = v;
            }
        }
    }
    let mut col_ptr = vec![0];
    let mut row_idx = Vec::new();
    let mut values = Vec::new();
    for j in 0..n {
        for i in 0..n {
            if mask[i][j] {
                row_idx.push(i);
                values.push(dense[(i, j)]);
            }
        }
        col_ptr.push(row_idx.len());
    }
    (
        Pattern {
            n,
            col_ptr,
            row_idx,
        },
        values,
        dense,
    )
}

/// A 2D grid's 9-point stencil plus a dense block: small supernodes and
/// one wider than a panel.
fn grid_mask(side: usize, block: usize) -> Vec<Vec<bool>> {
    let n = side * side + block;
    let mut mask = vec![vec![false; n]; n];
    for a in 0..side * side {
        let (ax, ay) = (a % side, a / side);
        for b in 0..side * side {
            let (bx, by) = (b % side, b / side);
            if ax.abs_diff(bx) <= 1 && ay.abs_diff(by) <= 1 {
                mask[a][b] = true;
            }
        }
    }
    for i in side * side..n {
        for j in side * side..n {
            mask[i][j] = true;
        }
        // The block couples to a few grid points, as a patch to its wall.
        for g in (0..side * side).step_by(7) {
            mask[i][g] = true;
            mask[g][i] = true;
        }
    }
    mask
}

fn relative_error(x: MatRef<'_, c64>, y: MatRef<'_, c64>) -> f64 {
    (x - y).norm_l2() / y.norm_l2()
}

#[test]
fn solves_like_a_dense_lu() {
    let (p, values, dense) = symmetric_matrix(&grid_mask(14, 90), 7);
    assert!(is_symmetric(&p));
    let sym = SymmetricSymbolic::new(&p, None).unwrap();
    let factor = sym.factor(&values).unwrap();
    let b = Mat::<c64>::from_fn(p.n, 3, |i, j| c64::new((i + j) as f64, 1.0 - j as f64));
    let mut x = b.clone();
    factor.solve_in_place(x.as_mut());
    let reference = dense.partial_piv_lu().solve(&b);
    assert!(relative_error(x.as_ref(), reference.as_ref()) < 1e-11);
}

#[test]
fn the_parallel_schedule_gives_the_sequential_factors_exactly() {
    let (p, values, _) = symmetric_matrix(&grid_mask(16, 40), 11);
    let mut sym = SymmetricSymbolic::new(&p, None).unwrap();
    assert!(
        sym.subtrees.len() > 1,
        "the grid's tree splits into subtrees"
    );
    let covered: usize = sym.subtrees.iter().map(|(lo, hi)| hi + 1 - lo).sum();
    assert_eq!(covered + sym.top.len(), sym.supernodal().n_supernodes());
    let split = sym.factor(&values).unwrap();
    let (l, d) = (split.l.clone(), split.d.clone());
    sym.sequential(sym.supernodal().n_supernodes());
    let one = sym.factor(&values).unwrap();
    assert!(l == one.l && d == one.d);
}

#[test]
fn every_operation_through_the_system_solver() {
    let (p, values, dense) = symmetric_matrix(&grid_mask(9, 40), 3);
    let solver = SystemSolver::new(&p, None).unwrap();
    let factor = solver.factor(&values, 1.0).unwrap();
    assert!(factor.is_ldlt());
    let b = Mat::<c64>::from_fn(p.n, 2, |i, j| c64::new(1.0, (i * (j + 1)) as f64 * 0.1));
    let lu = dense.partial_piv_lu();
    for (op, reference) in [
        (Op::Plain, lu.solve(&b)),
        (Op::Transpose, lu.solve_transpose(&b)),
        (Op::Adjoint, lu.solve_adjoint(&b)),
    ] {
        let mut x = b.clone();
        factor.solve_in_place(op, x.as_mut(), 1.0).unwrap();
        assert!(
            relative_error(x.as_ref(), reference.as_ref()) < 1e-11,
            "{op:?}"
        );
    }
}

#[test]
fn a_zero_pivot_falls_back_to_the_pivoting_lu() {
    // [[0, 1], [1, 0]]: symmetric, nonsingular, and no LDLᵀ without pivoting.
    let p = Pattern {
        n: 2,
        col_ptr: vec![0, 2, 4],
        row_idx: vec![0, 1, 0, 1],
    };
    let one = c64::new(1.0, 0.0);
    let zero = c64::new(0.0, 0.0);
    let values = vec![zero, one, one, zero];
    assert!(SymmetricSymbolic::new(&p, None)
        .unwrap()
        .factor(&values)
        .is_err());
    let solver = SystemSolver::new(&p, None).unwrap();
    let factor = solver.factor(&values, 1.0).unwrap();
    assert!(!factor.is_ldlt());
    let mut x = Mat::<c64>::from_fn(2, 1, |i, _| c64::new(i as f64 + 1.0, 0.0));
    factor.solve_in_place(Op::Plain, x.as_mut(), 1.0).unwrap();
    assert_eq!((x[(0, 0)], x[(1, 0)]), (c64::new(2.0, 0.0), one));
}

#[test]
fn a_non_symmetric_pattern_is_recognized() {
    let p = Pattern {
        n: 2,
        col_ptr: vec![0, 2, 3],
        row_idx: vec![0, 1, 1],
    };
    assert!(!is_symmetric(&p));
    let (q, _, _) = symmetric_matrix(&grid_mask(4, 3), 1);
    assert!(is_symmetric(&q));
}
