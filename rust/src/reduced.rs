//! The shifted real factorization `K − σ M₀` (σ < 0) that drives the
//! reduced-order basis: shift-invert Lanczos for the rigid-cavity modes, the
//! static corrections of loads, patches and sensors, and the hierarchical
//! error estimate all solve with this one factor.
//!
//! For σ < 0 the matrix is symmetric positive definite (K is positive
//! semi-definite with the constant pressure as its null space, M₀ positive
//! definite), so a sparse Cholesky applies: real, half the fill of an LU and
//! no pivoting. It is factorized once per basis.

use faer::dyn_stack::{MemBuffer, MemStack};
use faer::sparse::linalg::cholesky::{LltRef, SymbolicCholesky};
use faer::sparse::{SparseColMatRef, SymbolicSparseColMatRef};
use faer::{Conj, MatMut, MatRef, Par, Side};

use crate::assemble::Operators;
use crate::error::{CreError, Result};

/// Relative residual above which a solve is declared failed. An SPD solve
/// gives about 1e-13; a larger residual means a broken factorization.
const RESIDUAL_TOL: f64 = 1e-8;

/// A Cholesky factorization of `K − σ M₀` with its values (for residual checks).
pub struct ShiftedFactor {
    sigma: f64,
    col_ptr: Vec<usize>,
    row_idx: Vec<usize>,
    values: Vec<f64>,
    symbolic: SymbolicCholesky<usize>,
    /// The values of `L` on the symbolic structure.
    factor: Vec<f64>,
}

impl ShiftedFactor {
    /// Factorizes `K − σ M₀`; `sigma` (1/m², a squared wavenumber) must be < 0.
    /// `fill`: the fill-reducing order (position → dof), or AMD's if `None`.
    pub fn try_new(ops: &Operators, sigma: f64, fill: Option<&[usize]>) -> Result<Self> {
        if !(sigma.is_finite() && sigma < 0.0) {
            return Err(CreError::InvalidInput(format!(
                "the shift of K - sigma M0 must be finite and < 0 (positive definite), got {sigma}"
            )));
        }
        let p = &ops.pattern;
        let values: Vec<f64> = ops
            .stiffness
            .iter()
            .zip(&ops.mass)
            .map(|(&k, &m)| k - sigma * m)
            .collect();
        let sym = SymbolicSparseColMatRef::new_checked(p.n, p.n, &p.col_ptr, None, &p.row_idx);
        let symbolic = crate::ordering::symbolic_cholesky(p, fill, Default::default())
            .map_err(CreError::Factorization)?;
        let mut factor = Vec::new();
        factor
            .try_reserve_exact(symbolic.len_val())
            .map_err(|_| CreError::Factorization("out of memory for K - sigma M0".into()))?;
        factor.resize(symbolic.len_val(), 0.0);
        let par = faer::get_global_parallelism();
        let scratch = symbolic.factorize_numeric_llt_scratch::<f64>(par, Default::default());
        symbolic
            .factorize_numeric_llt::<f64>(
                &mut factor,
                SparseColMatRef::new(sym, &values),
                Side::Lower,
                Default::default(),
                par,
                MemStack::new(&mut MemBuffer::new(scratch)),
                Default::default(),
            )
            .map_err(|e| {
                CreError::Factorization(format!("K - sigma M0 is not positive definite: {e:?}"))
            })?;
        Ok(ShiftedFactor {
            sigma,
            col_ptr: p.col_ptr.clone(),
            row_idx: p.row_idx.clone(),
            values,
            symbolic,
            factor,
        })
    }

    pub fn sigma(&self) -> f64 {
        self.sigma
    }

    pub fn n(&self) -> usize {
        self.col_ptr.len() - 1
    }

    /// Solves `(K − σ M₀) x = b` in place for every column, then checks each
    /// column's residual against the right-hand side it replaced.
    pub fn solve_in_place(&self, mut rhs: MatMut<'_, f64>) -> Result<()> {
        let b = rhs.as_ref().to_owned();
        let k = rhs.ncols();
        let par = faer::get_global_parallelism();
        // The columns are independent: two halves on two threads beat the
        // parallel products inside the many small supernodes (1.6× on 26
        // columns at 59k dofs).
        if k > 1 && par.degree() > 1 {
            let (left, right) = rhs.as_mut().split_at_col_mut(k / 2);
            rayon::join(
                || self.solve_block(left, Par::Seq),
                || self.solve_block(right, Par::Seq),
            );
        } else {
            self.solve_block(rhs.as_mut(), par);
        }
        self.check(rhs.as_ref(), b.as_ref())
    }

    fn solve_block(&self, rhs: MatMut<'_, f64>, par: Par) {
        let scratch = self
            .symbolic
            .solve_in_place_scratch::<f64>(rhs.ncols(), par);
        LltRef::<'_, usize, f64>::new(&self.symbolic, &self.factor).solve_in_place_with_conj(
            Conj::No,
            rhs,
            par,
            MemStack::new(&mut MemBuffer::new(scratch)),
        );
    }

    /// Checks every column's residual, columns in parallel (a block solve of
    /// shift-invert Lanczos has tens of columns; a serial check costs a fifth
    /// of the solve).
    fn check(&self, x: MatRef<'_, f64>, b: MatRef<'_, f64>) -> Result<()> {
        use rayon::prelude::*;
        let worst = (0..x.ncols())
            .into_par_iter()
            .map(|col| self.relative_residual(x, b, col))
            .reduce(
                || 0.0,
                |p, q| {
                    if p.is_nan() || q.is_nan() {
                        f64::NAN
                    } else {
                        p.max(q)
                    }
                },
            );
        if worst.is_nan() {
            return Err(CreError::Factorization(
                "the shifted solve gave a non-finite solution".into(),
            ));
        }
        if worst > RESIDUAL_TOL {
            return Err(CreError::Factorization(format!(
                "relative residual {worst:.1e} after the shifted solve"
            )));
        }
        Ok(())
    }

    /// `‖(K − σM₀) x − b‖ / ‖b‖` of one column; NaN when `x` is not finite.
    fn relative_residual(&self, x: MatRef<'_, f64>, b: MatRef<'_, f64>, col: usize) -> f64 {
        let n = self.n();
        let xc = x.col(col);
        if (0..n).any(|i| !xc[i].is_finite()) {
            return f64::NAN;
        }
        let mut r: Vec<f64> = (0..n).map(|i| -b[(i, col)]).collect();
        for j in 0..n {
            for k in self.col_ptr[j]..self.col_ptr[j + 1] {
                r[self.row_idx[k]] += self.values[k] * xc[j];
            }
        }
        let rn = r.iter().map(|v| v * v).sum::<f64>().sqrt();
        let bn = (0..n).map(|i| b[(i, col)].powi(2)).sum::<f64>().sqrt();
        rn / bn.max(f64::MIN_POSITIVE)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::mesh::Mesh;
    use faer::Mat;

    fn square() -> Operators {
        // Unit square split into two triangles, P1, one boundary patch.
        let points = [0.0, 0.0, 1.0, 0.0, 1.0, 1.0, 0.0, 1.0];
        let cells = [0, 1, 2, 0, 2, 3];
        let mesh = Mesh::new(2, &points, &cells, 3, &[vec![0, 1]], 1).unwrap();
        Operators::assemble(&mesh).unwrap()
    }

    #[test]
    fn solves_shifted_system() {
        let ops = square();
        let sigma = -2.0;
        let f = ShiftedFactor::try_new(&ops, sigma, None).unwrap();
        let n = f.n();
        let b = Mat::from_fn(n, 2, |i, j| (i + 3 * j) as f64 - 1.5);
        let mut x = b.clone();
        f.solve_in_place(x.as_mut()).unwrap();
        // Independent check of (K − σM₀) x = b from the pattern.
        let p = &ops.pattern;
        for col in 0..2 {
            let mut r = vec![0.0; n];
            for j in 0..n {
                for k in p.col_ptr[j]..p.col_ptr[j + 1] {
                    r[p.row_idx[k]] += (ops.stiffness[k] - sigma * ops.mass[k]) * x[(j, col)];
                }
            }
            for i in 0..n {
                assert!((r[i] - b[(i, col)]).abs() < 1e-12);
            }
        }
    }

    #[test]
    fn rejects_a_non_negative_shift() {
        let ops = square();
        assert!(ShiftedFactor::try_new(&ops, 0.0, None).is_err());
        assert!(ShiftedFactor::try_new(&ops, 1.0, None).is_err());
        assert!(ShiftedFactor::try_new(&ops, f64::NAN, None).is_err());
    }
}
