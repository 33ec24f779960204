//! Solves with the factors: `L z = P b`, `D`, `Lᵀ x = z`, supernode by
//! supernode, the right-hand sides split over two threads.

use faer::linalg::matmul::matmul;
use faer::linalg::triangular_solve::{
    solve_unit_lower_triangular_in_place, solve_unit_upper_triangular_in_place,
};
use faer::{c64, Accum, Mat, MatMut, MatRef, Par};

use super::LdltFactor;

use crate::linalg::threads;

impl LdltFactor<'_> {
    /// Solves `Z x = b` in place for every column of `rhs` (`Zᵀ = Z`).
    pub fn solve_in_place(&self, rhs: MatMut<'_, c64>) {
        let par = threads::parallelism();
        let k = rhs.ncols();
        let inv: Vec<c64> = self.d.iter().map(|&d| c64::new(1.0, 0.0) / d).collect();
        // The columns are independent: two halves on two threads beat parallel
        // products on the many small supernodes.
        if k > 1 && par.degree() > 1 {
            let (left, right) = rhs.split_at_col_mut(k / 2);
            rayon::join(
                || self.solve_block(left, &inv, Par::Seq),
                || self.solve_block(right, &inv, Par::Seq),
            );
        } else {
            self.solve_block(rhs, &inv, par);
        }
    }

    /// The solve of a block of columns; `inv` holds `D⁻¹` (made once for both halves).
    fn solve_block(&self, mut rhs: MatMut<'_, c64>, inv: &[c64], par: Par) {
        let sy = self.symbolic;
        let sn = sy.supernodal();
        let k = rhs.ncols();
        // Every loop over entries runs down the columns of `y` (column-major):
        // across a row they would stride by n, one cache miss per entry.
        let mut y = Mat::<c64>::zeros(sy.n, k);
        for c in 0..k {
            for (r, v) in y.col_as_slice_mut(c).iter_mut().enumerate() {
                *v = rhs[(sy.perm_fwd[r], c)];
            }
        }
        let ptr_val = sn.col_ptr_for_val();
        let mut tmp = Mat::<c64>::zeros(0, 0);
        let blocks = |s: usize| {
            let (start, end) = (sn.supernode_begin()[s], sn.supernode_end()[s]);
            let pattern = sn.supernode(s).pattern();
            let ls = MatRef::from_column_major_slice(
                &self.l[ptr_val[s]..ptr_val[s + 1]],
                end - start + pattern.len(),
                end - start,
            );
            (start, end, pattern, ls)
        };
        // L z = P b
        for s in 0..sn.n_supernodes() {
            let (start, end, pattern, ls) = blocks(s);
            let nc = end - start;
            let (top, bot) = ls.split_at_row(nc);
            solve_unit_lower_triangular_in_place(top, y.as_mut().subrows_mut(start, nc), par);
            if !pattern.is_empty() {
                tmp.resize_with(pattern.len(), k, |_, _| c64::new(0.0, 0.0));
                matmul(
                    tmp.as_mut(),
                    Accum::Replace,
                    bot,
                    y.as_ref().subrows(start, nc),
                    c64::new(1.0, 0.0),
                    par,
                );
                for c in 0..k {
                    let (t, yc) = (tmp.col_as_slice(c), y.col_as_slice_mut(c));
                    for (&v, &row) in t.iter().zip(pattern) {
                        yc[row] -= v;
                    }
                }
            }
        }
        // D⁻¹
        for c in 0..k {
            for (v, &s) in y.col_as_slice_mut(c).iter_mut().zip(inv) {
                *v *= s;
            }
        }
        // Lᵀ x = z
        for s in (0..sn.n_supernodes()).rev() {
            let (start, end, pattern, ls) = blocks(s);
            let nc = end - start;
            let (top, bot) = ls.split_at_row(nc);
            if !pattern.is_empty() {
                tmp.resize_with(pattern.len(), k, |_, _| c64::new(0.0, 0.0));
                for c in 0..k {
                    let (yc, t) = (y.col_as_slice(c), tmp.col_as_slice_mut(c));
                    for (v, &row) in t.iter_mut().zip(pattern) {
                        *v = yc[row];
                    }
                }
                matmul(
                    y.as_mut().subrows_mut(start, nc),
                    Accum::Add,
                    bot.transpose(),
                    tmp.as_ref(),
                    c64::new(-1.0, 0.0),
                    par,
                );
            }
            solve_unit_upper_triangular_in_place(
                top.transpose(),
                y.as_mut().subrows_mut(start, nc),
                par,
            );
        }
        for c in 0..k {
            for (r, &v) in y.col_as_slice(c).iter().enumerate() {
                rhs[(sy.perm_fwd[r], c)] = v;
            }
        }
    }
}
