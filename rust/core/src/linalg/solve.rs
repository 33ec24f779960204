//! Factorizations of the complex acoustic matrices: one symbolic analysis
//! per pattern, a numeric factorization per frequency, and solves with `Z`,
//! `Zᵀ` and `Zᴴ` for blocks of right-hand sides.
//!
//! `Z` is complex symmetric, so the default is the supernodal `LDLᵀ` of
//! `ldlt.rs` on an AMD ordering (about half the fill of faer's LU, whose
//! COLAMD ordering bounds the fill by `ZᵀZ`). It does not pivot: when a
//! pivot is zero or a solve's residual is not small, the same frequency is
//! factorized again with faer's LU with partial pivoting, which is also what
//! non-symmetric patterns get.
//!
//! faer's LU reports no zero pivot: a singular matrix shows up as non-finite
//! or inaccurate solutions, so every solve is checked by its residual.

use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::OnceLock;

use faer::linalg::solvers::Solve;
use faer::sparse::linalg::solvers::{Lu, SymbolicLu};
use faer::sparse::{SparseColMat, SparseColMatRef, SymbolicSparseColMatRef, Triplet};
use faer::{c64, MatMut, MatRef};

use crate::error::{CreError, Result};
use crate::linalg::ldlt::{is_symmetric, LdltFactor, SymmetricSymbolic};
use crate::linalg::pattern::Pattern;

/// Residual `‖Zx − b‖ / ‖b‖` above which a solve is declared singular. A
/// well-posed solve gives about 1e-14; near an exact resonance it grows by the
/// condition number, so this only catches true breakdowns.
const RESIDUAL_TOL: f64 = 1e-6;

/// Residual above which an `LDLᵀ` solve is redone with the pivoting LU: well
/// above the 1e-14 of a stable factorization, well below `RESIDUAL_TOL`.
const LDLT_RESIDUAL_TOL: f64 = 1e-9;

/// The factorization to use.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Kind {
    /// Complex symmetric supernodal `LDLᵀ` (AMD ordering, no pivoting).
    Ldlt,
    /// faer's LU with partial pivoting (COLAMD ordering).
    Lu,
}

/// The symbolic analysis of one pattern, shared by every factorization on it.
pub struct SystemSolver {
    pattern: Pattern,
    symmetric: Option<SymmetricSymbolic>,
    lu: OnceLock<std::result::Result<SymbolicLu<usize>, String>>,
    /// Every factorization is faer's LU (to compare the two, and as a way
    /// out should the symmetric one misbehave on some model); else `LDLᵀ`
    /// where the pattern is symmetric. Atomic: the solver is shared by the
    /// threads that solve with it, and the choice may change between solves.
    lu_only: AtomicBool,
}

/// A numeric factorization of `Z` with its values (kept for residual checks).
pub struct Factor<'a> {
    solver: &'a SystemSolver,
    values: &'a [c64],
    frequency: f64,
    ldlt: Option<LdltFactor<'a>>,
    lu: OnceLock<std::result::Result<Lu<usize, c64>, CreError>>,
}

impl SystemSolver {
    /// The analysis of `pattern`; `fill` is the fill-reducing order of the
    /// symmetric `LDLᵀ` (position → dof), AMD's if `None`.
    pub fn new(pattern: &Pattern, fill: Option<&[usize]>) -> Result<Self> {
        let symmetric = if is_symmetric(pattern) {
            Some(SymmetricSymbolic::new(pattern, fill).map_err(CreError::Factorization)?)
        } else {
            None
        };
        let solver = SystemSolver {
            pattern: pattern.clone(),
            symmetric,
            lu: OnceLock::new(),
            lu_only: AtomicBool::new(false),
        };
        if solver.symmetric.is_none() {
            solver.symbolic_lu()?;
        }
        Ok(solver)
    }

    /// The factorization of [`Self::factor`]: `Ldlt` (the default) or `Lu`.
    pub fn kind(&self) -> Kind {
        if self.lu_only.load(Ordering::Relaxed) {
            Kind::Lu
        } else {
            Kind::Ldlt
        }
    }

    /// Chooses the factorization of [`Self::factor`]; for `Lu` the symbolic
    /// LU is made now, as the analysis of a non-symmetric pattern is.
    pub fn set_kind(&self, kind: Kind) -> Result<()> {
        if kind == Kind::Lu {
            self.symbolic_lu()?;
        }
        self.lu_only.store(kind == Kind::Lu, Ordering::Relaxed);
        Ok(())
    }

    pub fn pattern(&self) -> &Pattern {
        &self.pattern
    }

    /// Entries of the `LDLᵀ` factor `L` (None for a non-symmetric pattern).
    pub fn ldlt_len(&self) -> Option<usize> {
        self.symmetric.as_ref().map(|s| s.factor_len())
    }

    fn symbolic_lu(&self) -> Result<&SymbolicLu<usize>> {
        self.lu
            .get_or_init(|| {
                SymbolicLu::try_new(symbolic_ref(&self.pattern)).map_err(|e| format!("{e:?}"))
            })
            .as_ref()
            .map_err(|e| CreError::Factorization(e.clone()))
    }

    /// Numeric factorization of the matrix with `values` on the pattern: `LDLᵀ`
    /// where the pattern is symmetric (unless [`Self::set_kind`] chose `Lu`),
    /// else LU.
    pub fn factor<'a>(&'a self, values: &'a [c64], frequency: f64) -> Result<Factor<'a>> {
        self.factor_as(values, frequency, self.kind())
    }

    /// Numeric factorization of the given kind (`Ldlt` falls back to LU on a
    /// zero pivot or a non-symmetric pattern).
    pub fn factor_as<'a>(
        &'a self,
        values: &'a [c64],
        frequency: f64,
        kind: Kind,
    ) -> Result<Factor<'a>> {
        let ldlt = match (&self.symmetric, kind) {
            (Some(sym), Kind::Ldlt) => sym.factor(values).ok(),
            _ => None,
        };
        let factor = Factor {
            solver: self,
            values,
            frequency,
            ldlt,
            lu: OnceLock::new(),
        };
        if factor.ldlt.is_none() {
            factor.lu()?;
        }
        Ok(factor)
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
    /// Whether this factorization is the symmetric `LDLᵀ` (else faer's LU).
    pub fn is_ldlt(&self) -> bool {
        self.ldlt.is_some()
    }

    fn lu(&self) -> Result<&Lu<usize, c64>> {
        self.lu
            .get_or_init(|| {
                let symbolic = self.solver.symbolic_lu()?.clone();
                let mat = SparseColMatRef::new(symbolic_ref(&self.solver.pattern), self.values);
                Lu::try_new_with_symbolic(symbolic, mat).map_err(|e| CreError::Singular {
                    frequency: self.frequency,
                    detail: format!("LU breakdown: {e:?}"),
                })
            })
            .as_ref()
            .map_err(Clone::clone)
    }

    /// Solves in place for every column of `rhs`, then checks the residual of
    /// each column against the right-hand side it replaced.
    pub fn solve_in_place(&self, op: Op, mut rhs: MatMut<'_, c64>, frequency: f64) -> Result<()> {
        let b = rhs.as_ref().to_owned();
        if let Some(ldlt) = &self.ldlt {
            // Zᵀ = Z, and Zᴴ x = b is conj(Z conj(x)) = b.
            if op == Op::Adjoint {
                conjugate(rhs.as_mut());
            }
            ldlt.solve_in_place(rhs.as_mut());
            if op == Op::Adjoint {
                conjugate(rhs.as_mut());
            }
            let p = &self.solver.pattern;
            let (cp, ri, v) = (&p.col_ptr, &p.row_idx, self.values);
            let x = rhs.as_ref();
            if check_residual(cp, ri, v, op, x, b.as_ref(), frequency, LDLT_RESIDUAL_TOL).is_ok() {
                return Ok(());
            }
            rhs.copy_from(&b);
        }
        let lu = self.lu()?;
        match op {
            Op::Plain => lu.solve_in_place(rhs.as_mut()),
            Op::Transpose => lu.solve_transpose_in_place(rhs.as_mut()),
            Op::Adjoint => lu.solve_adjoint_in_place(rhs.as_mut()),
        }
        self.check(op, rhs.as_ref(), b.as_ref(), frequency)
    }

    fn check(&self, op: Op, x: MatRef<'_, c64>, b: MatRef<'_, c64>, frequency: f64) -> Result<()> {
        let p = &self.solver.pattern;
        check_residual(
            &p.col_ptr,
            &p.row_idx,
            self.values,
            op,
            x,
            b,
            frequency,
            RESIDUAL_TOL,
        )
    }
}

fn conjugate(mut m: MatMut<'_, c64>) {
    for j in 0..m.ncols() {
        for i in 0..m.nrows() {
            m[(i, j)] = m[(i, j)].conj();
        }
    }
}

/// Checks that every column of `x` is finite and solves the system with the
/// CSC matrix `(col_ptr, row_idx, values)` for the matching column of `b` to
/// the relative residual `tol`.
#[allow(clippy::too_many_arguments)]
pub fn check_residual(
    col_ptr: &[usize],
    row_idx: &[usize],
    values: &[c64],
    op: Op,
    x: MatRef<'_, c64>,
    b: MatRef<'_, c64>,
    frequency: f64,
    tol: f64,
) -> Result<()> {
    let (n, k) = (col_ptr.len() - 1, x.ncols());
    // All columns in one pass over the matrix, on row-major copies: the check
    // runs after every solve, and a pass per column cost more than the solve
    // of a block of them.
    let mut xt = vec![c64::new(0.0, 0.0); n * k];
    let mut r = vec![c64::new(0.0, 0.0); n * k];
    for c in 0..k {
        for i in 0..n {
            let xi = x[(i, c)];
            if !(xi.re.is_finite() && xi.im.is_finite()) {
                return Err(CreError::Singular {
                    frequency,
                    detail: "the solution is not finite (zero pivot)".into(),
                });
            }
            xt[i * k + c] = xi;
            r[i * k + c] = -b[(i, c)];
        }
    }
    for j in 0..n {
        let (lo, hi) = (col_ptr[j], col_ptr[j + 1]);
        for (&i, &z) in row_idx[lo..hi].iter().zip(&values[lo..hi]) {
            // Plain: r_i += z x_j; Transpose: r_j += z x_i; Adjoint: r_j += z̄ x_i.
            let (to, from, z) = match op {
                Op::Plain => (i, j, z),
                Op::Transpose => (j, i, z),
                Op::Adjoint => (j, i, z.conj()),
            };
            let (rt, xf) = (&mut r[to * k..to * k + k], &xt[from * k..from * k + k]);
            for (rc, &xc) in rt.iter_mut().zip(xf) {
                *rc += z * xc;
            }
        }
    }
    for c in 0..k {
        let rn = (0..n).map(|i| r[i * k + c].norm_sqr()).sum::<f64>().sqrt();
        let bn = (0..n).map(|i| b[(i, c)].norm_sqr()).sum::<f64>().sqrt();
        if rn > tol * bn.max(f64::MIN_POSITIVE) {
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
        RESIDUAL_TOL,
    )
}

#[cfg(test)]
mod tests {
    use super::*;
    use faer::Mat;

    /// A non-symmetric 4 × 4 complex matrix: its CSC arrays and the dense copy.
    fn matrix() -> (Vec<usize>, Vec<usize>, Vec<c64>, Mat<c64>) {
        let dense = Mat::<c64>::from_fn(4, 4, |i, j| {
            if (i + 2 * j) % 3 == 1 && i != j {
                c64::new(0.0, 0.0)
            } else {
                c64::new(
                    1.0 + i as f64 + 3.0 * (i == j) as u8 as f64,
                    0.5 * j as f64 - 0.2 * i as f64,
                )
            }
        });
        let (mut col_ptr, mut row_idx, mut values) = (vec![0], Vec::new(), Vec::new());
        for j in 0..4 {
            for i in 0..4 {
                if dense[(i, j)] != c64::new(0.0, 0.0) {
                    row_idx.push(i);
                    values.push(dense[(i, j)]);
                }
            }
            col_ptr.push(row_idx.len());
        }
        (col_ptr, row_idx, values, dense)
    }

    #[test]
    fn the_residual_check_passes_every_exact_solve_and_names_a_wrong_column() {
        let (cp, ri, v, dense) = matrix();
        let b = Mat::<c64>::from_fn(4, 3, |i, j| {
            c64::new(1.0 + (i * j) as f64, i as f64 - j as f64)
        });
        let lu = dense.partial_piv_lu();
        for (op, x) in [
            (Op::Plain, lu.solve(&b)),
            (Op::Transpose, lu.solve_transpose(&b)),
            (Op::Adjoint, lu.solve_adjoint(&b)),
        ] {
            assert!(check_residual(&cp, &ri, &v, op, x.as_ref(), b.as_ref(), 1.0, 1e-12).is_ok());
            // One entry of the last column off by 1e-6 of the solution's size.
            let mut wrong = x.clone();
            wrong[(1, 2)] += c64::new(1e-6 * x.norm_l2(), 0.0);
            let err = check_residual(&cp, &ri, &v, op, wrong.as_ref(), b.as_ref(), 1.0, 1e-9);
            assert!(
                format!("{:?}", err.unwrap_err()).contains("relative residual"),
                "{op:?}"
            );
            // The transposed operation's solution is not the plain one's.
            if op != Op::Plain {
                let plain = lu.solve(&b);
                assert!(
                    check_residual(&cp, &ri, &v, op, plain.as_ref(), b.as_ref(), 1.0, 1e-9)
                        .is_err()
                );
            }
            let mut nan = x.clone();
            nan[(3, 0)] = c64::new(f64::NAN, 0.0);
            let err = check_residual(&cp, &ri, &v, op, nan.as_ref(), b.as_ref(), 1.0, 1e-9);
            assert!(format!("{:?}", err.unwrap_err()).contains("not finite"));
        }
    }
}
