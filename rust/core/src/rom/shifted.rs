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

use crate::error::{CreError, Result};
use crate::fem::assemble::Operators;
use crate::linalg::pattern::Pattern;
use crate::linalg::product::narrow_product;
use crate::linalg::threads;

/// Relative residual above which a solve is declared failed. An SPD solve
/// gives about 1e-13; a larger residual means a broken factorization.
const RESIDUAL_TOL: f64 = 1e-8;

/// Rows per parallel task of the residual check.
const CHECK_ROWS: usize = 1024;

/// Random combinations of a solve's columns whose residuals are checked.
const PROBES: usize = 2;

/// A Cholesky factorization of `K − σ M₀` with its values (for residual checks).
pub struct ShiftedFactor {
    sigma: f64,
    pattern: Pattern,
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
        let symbolic = crate::linalg::ordering::symbolic_cholesky(p, fill, Default::default())
            .map_err(CreError::Factorization)?;
        let mut factor = Vec::new();
        factor
            .try_reserve_exact(symbolic.len_val())
            .map_err(|_| CreError::Factorization("out of memory for K - sigma M0".into()))?;
        factor.resize(symbolic.len_val(), 0.0);
        let par = threads::parallelism();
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
            pattern: p.clone(),
            values,
            symbolic,
            factor,
        })
    }

    pub fn sigma(&self) -> f64 {
        self.sigma
    }

    pub fn n(&self) -> usize {
        self.pattern.n
    }

    /// Solves `(K − σ M₀) x = b` in place for every column, then checks the
    /// residuals against the right-hand sides it replaced (see `check`).
    pub fn solve_in_place(&self, mut rhs: MatMut<'_, f64>) -> Result<()> {
        let b = rhs.as_ref().to_owned();
        let k = rhs.ncols();
        let par = threads::parallelism();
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

    /// Checks the solve through the residuals of random combinations of
    /// its columns (Freivalds' check of a product, here of `A X = B`).
    ///
    /// With `ρ_j = ‖r_j‖/‖b_j‖` and weights `c_j = g_j/‖b_j‖`, `|g_j| ∈ [1, 2)`
    /// of random sign, `‖R c‖ ≤ Σ_j |g_j| ρ_j ≤ ‖g‖₁ max_j ρ_j`: the estimate
    /// `‖R c‖/‖g‖₁` never exceeds the worst column's residual, so a good solve
    /// always passes; and when the other columns are within the tolerance, a
    /// column with `ρ_j > 4k` times it fails whatever the signs
    /// (`‖R c‖ ≥ ρ_j − 2k·tol` and `‖g‖₁ < 2k`). A stable
    /// Cholesky solve leaves about 1e-13, so the margin is wide. It costs a
    /// product of two columns: checking each column (a product of all of
    /// them) cost a fifth to a third of a 16-column solve at 59k dofs.
    fn check(&self, x: MatRef<'_, f64>, b: MatRef<'_, f64>) -> Result<()> {
        use rayon::prelude::*;
        let (n, k) = (x.nrows(), x.ncols());
        let finite = (0..k)
            .into_par_iter()
            .all(|j| (0..n).all(|i| x[(i, j)].is_finite()));
        if !finite {
            return Err(CreError::Factorization(
                "the shifted solve gave a non-finite solution".into(),
            ));
        }
        let b_norms: Vec<f64> = (0..k)
            .into_par_iter()
            .map(|j| (0..n).map(|i| b[(i, j)].powi(2)).sum::<f64>().sqrt())
            .collect();
        let g = probe_signs(k);
        // A zero right-hand side has the zero solution exactly: its column
        // gets no weight (1/‖b_j‖ would overflow) and is compared directly.
        if (0..k).any(|j| b_norms[j] == 0.0 && (0..n).any(|i| x[(i, j)] != 0.0)) {
            return Err(CreError::Factorization(
                "the shifted solve of a zero right-hand side is not zero".into(),
            ));
        }
        let c: Vec<f64> = (0..PROBES * k)
            .map(|t| {
                let bn = b_norms[t % k];
                if bn > 0.0 {
                    g[t] / bn
                } else {
                    0.0
                }
            })
            .collect();
        let combine = |m: MatRef<'_, f64>| {
            let mut out = vec![0.0; n * PROBES];
            out.par_chunks_mut(CHECK_ROWS * PROBES)
                .enumerate()
                .for_each(|(chunk, rows)| {
                    for (l, row) in rows.chunks_mut(PROBES).enumerate() {
                        let i = chunk * CHECK_ROWS + l;
                        for (p, v) in row.iter_mut().enumerate() {
                            *v = (0..k).map(|j| c[p * k + j] * m[(i, j)]).sum();
                        }
                    }
                });
            out
        };
        let (xc, bc) = (combine(x), combine(b));
        // Two columns: rows in their own order (no renumbering pays below eight).
        let axc = narrow_product(&self.pattern, &self.values, &xc, PROBES);
        let mut worst: f64 = 0.0;
        for p in 0..PROBES {
            let rn = (0..n)
                .map(|i| (axc[i * PROBES + p] - bc[i * PROBES + p]).powi(2))
                .sum::<f64>()
                .sqrt();
            let g1: f64 = g[p * k..(p + 1) * k].iter().map(|v| v.abs()).sum();
            let est = rn / g1.max(f64::MIN_POSITIVE);
            // NaN (a right-hand side that was not finite) must fail.
            worst = if est.is_nan() || worst.is_nan() {
                f64::NAN
            } else {
                worst.max(est)
            };
        }
        if worst.is_nan() || worst > RESIDUAL_TOL {
            return Err(CreError::Factorization(format!(
                "relative residual {worst:.1e} after the shifted solve"
            )));
        }
        Ok(())
    }
}

/// `PROBES × k` weights of magnitude in `[1, 2)` and random sign, the same
/// at every call (a fixed-seed SplitMix64), probe-major.
fn probe_signs(k: usize) -> Vec<f64> {
    let mut state: u64 = 0x5eed_cafe_f00d_0001;
    (0..PROBES * k)
        .map(|_| {
            state = state.wrapping_add(0x9e37_79b9_7f4a_7c15);
            let mut z = state;
            z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
            z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
            z ^= z >> 31;
            let magnitude = 1.0 + (z >> 11) as f64 / (1u64 << 53) as f64;
            if z & 1 == 0 {
                magnitude
            } else {
                -magnitude
            }
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::fem::mesh::Mesh;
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
    fn check_finds_the_one_bad_column() {
        let ops = square();
        let f = ShiftedFactor::try_new(&ops, -2.0, None).unwrap();
        let n = f.n();
        let b = Mat::from_fn(n, 9, |i, j| ((i * 7 + j * 3) % 5) as f64 - 2.0 + j as f64);
        let mut x = b.clone();
        f.solve_in_place(x.as_mut()).unwrap();
        assert!(f.check(x.as_ref(), b.as_ref()).is_ok());
        // One entry of the last column off by a part in a thousand: that
        // column's residual is about 1e-4 of its right-hand side, above the
        // 4k × 1e-8 that the check is sure to catch whatever its signs.
        x[(n - 1, 8)] *= 1.0 + 1e-3;
        assert!(f.check(x.as_ref(), b.as_ref()).is_err());
        x[(n - 1, 8)] = f64::NAN;
        assert!(f.check(x.as_ref(), b.as_ref()).is_err());
        // A zero right-hand side: its exact solution passes, anything else fails.
        let mut b0 = b.clone();
        b0.col_mut(3).fill(0.0);
        let mut x0 = b0.clone();
        f.solve_in_place(x0.as_mut()).unwrap();
        x0[(0, 3)] = 1e-300;
        assert!(f.check(x0.as_ref(), b0.as_ref()).is_err());
    }

    #[test]
    fn rejects_a_non_negative_shift() {
        let ops = square();
        assert!(ShiftedFactor::try_new(&ops, 0.0, None).is_err());
        assert!(ShiftedFactor::try_new(&ops, 1.0, None).is_err());
        assert!(ShiftedFactor::try_new(&ops, f64::NAN, None).is_err());
    }
}
