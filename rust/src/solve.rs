//! Sparse LU of the complex acoustic matrices with faer: one symbolic
//! analysis per pattern, a numeric factorization per frequency, and solves
//! with `Z`, `Zᵀ` and `Zᴴ` for blocks of right-hand sides.
//!
//! faer reports no zero pivot: a singular matrix shows up as non-finite or
//! inaccurate solutions, so every solve can be checked by its residual.

use faer::linalg::solvers::Solve;
use faer::sparse::linalg::solvers::{Lu, SymbolicLu};
use faer::sparse::{SparseColMat, SparseColMatRef, SymbolicSparseColMatRef, Triplet};
use faer::{c64, MatMut, MatRef};

use crate::assemble::Pattern;
use crate::error::{CreError, Result};

/// Residual `‖Zx − b‖ / ‖b‖` above which a solve is declared singular. A
/// well-posed solve gives about 1e-14; near an exact resonance it grows by the
/// condition number, so this only catches true breakdowns.
const RESIDUAL_TOL: f64 = 1e-6;

/// The symbolic analysis of one pattern, shared by every factorization on it.
pub struct LuSolver {
    pattern: Pattern,
    symbolic: SymbolicLu<usize>,
}

/// A numeric LU of `Z` with its values (kept for residual checks).
pub struct Factor<'a> {
    solver: &'a LuSolver,
    values: &'a [c64],
    lu: Lu<usize, c64>,
}

impl LuSolver {
    pub fn new(pattern: &Pattern) -> Result<Self> {
        let symbolic = SymbolicLu::try_new(symbolic_ref(pattern))
            .map_err(|e| CreError::Factorization(format!("{e:?}")))?;
        Ok(LuSolver {
            pattern: pattern.clone(),
            symbolic,
        })
    }

    pub fn pattern(&self) -> &Pattern {
        &self.pattern
    }

    /// Numeric LU of the matrix with `values` on the pattern.
    pub fn factor<'a>(&'a self, values: &'a [c64], frequency: f64) -> Result<Factor<'a>> {
        let mat = SparseColMatRef::new(symbolic_ref(&self.pattern), values);
        let lu = Lu::try_new_with_symbolic(self.symbolic.clone(), mat).map_err(|e| {
            CreError::Singular {
                frequency,
                detail: format!("LU breakdown: {e:?}"),
            }
        })?;
        Ok(Factor {
            solver: self,
            values,
            lu,
        })
    }
}

fn symbolic_ref(p: &Pattern) -> SymbolicSparseColMatRef<'_, usize> {
    SymbolicSparseColMatRef::new_checked(p.n, p.n, &p.col_ptr, None, &p.row_idx)
}

/// Which system to solve with the factor of `Z`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Op {
    /// `Z x = b`
    Plain,
    /// `Zᵀ x = b`
    Transpose,
    /// `Zᴴ x = b`
    Adjoint,
}

impl Factor<'_> {
    /// Solves in place for every column of `rhs`, then checks the residual of
    /// each column against the right-hand side it replaced.
    pub fn solve_in_place(&self, op: Op, mut rhs: MatMut<'_, c64>, frequency: f64) -> Result<()> {
        let b = rhs.as_ref().to_owned();
        match op {
            Op::Plain => self.lu.solve_in_place(rhs.as_mut()),
            Op::Transpose => self.lu.solve_transpose_in_place(rhs.as_mut()),
            Op::Adjoint => self.lu.solve_adjoint_in_place(rhs.as_mut()),
        }
        self.check(op, rhs.as_ref(), b.as_ref(), frequency)
    }

    fn check(&self, op: Op, x: MatRef<'_, c64>, b: MatRef<'_, c64>, frequency: f64) -> Result<()> {
        let p = &self.solver.pattern;
        check_residual(&p.col_ptr, &p.row_idx, self.values, op, x, b, frequency)
    }
}

/// Checks that every column of `x` is finite and solves the system with the
/// CSC matrix `(col_ptr, row_idx, values)` for the matching column of `b`.
pub fn check_residual(
    col_ptr: &[usize],
    row_idx: &[usize],
    values: &[c64],
    op: Op,
    x: MatRef<'_, c64>,
    b: MatRef<'_, c64>,
    frequency: f64,
) -> Result<()> {
    let n = col_ptr.len() - 1;
    for col in 0..x.ncols() {
        let xc = x.col(col);
        if (0..n).any(|i| !(xc[i].re.is_finite() && xc[i].im.is_finite())) {
            return Err(CreError::Singular {
                frequency,
                detail: "the solution is not finite (zero pivot)".into(),
            });
        }
        let mut r: Vec<c64> = (0..n).map(|i| -b[(i, col)]).collect();
        for j in 0..n {
            for k in col_ptr[j]..col_ptr[j + 1] {
                let (i, z) = (row_idx[k], values[k]);
                match op {
                    Op::Plain => r[i] += z * xc[j],
                    Op::Transpose => r[j] += z * xc[i],
                    Op::Adjoint => r[j] += z.conj() * xc[i],
                }
            }
        }
        let rn = r.iter().map(|z| z.norm_sqr()).sum::<f64>().sqrt();
        let bn = (0..n).map(|i| b[(i, col)].norm_sqr()).sum::<f64>().sqrt();
        if rn > RESIDUAL_TOL * bn.max(f64::MIN_POSITIVE) {
            return Err(CreError::Singular {
                frequency,
                detail: format!("relative residual {:.1e} after the solve", rn / bn),
            });
        }
    }
    Ok(())
}

/// Factorizes the `n × n` matrix given by triplets (duplicates summed) and
/// solves `A x = b` in place for every column of `rhs`: the one-off systems
/// of the reference CRE paths.
pub fn solve_triplets(
    n: usize,
    triplets: &[Triplet<usize, usize, c64>],
    mut rhs: MatMut<'_, c64>,
    frequency: f64,
) -> Result<()> {
    let a = SparseColMat::<usize, c64>::try_new_from_triplets(n, n, triplets)
        .map_err(|e| CreError::Factorization(format!("{e:?}")))?;
    let lu = a.sp_lu().map_err(|e| CreError::Singular {
        frequency,
        detail: format!("LU breakdown: {e:?}"),
    })?;
    let b = rhs.as_ref().to_owned();
    lu.solve_in_place(rhs.as_mut());
    let (sym, values) = a.as_ref().parts();
    check_residual(
        sym.col_ptr(),
        sym.row_idx(),
        values,
        Op::Plain,
        rhs.as_ref(),
        b.as_ref(),
        frequency,
    )
}
