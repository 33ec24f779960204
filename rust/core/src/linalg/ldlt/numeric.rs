//! The numeric factorization `P Z Pᵀ = L D Lᵀ`: left-looking over
//! supernodes, subtrees in parallel, dense blocked panels.

use faer::linalg::matmul::matmul;
use faer::{c64, Accum, MatMut, MatRef, Par};
use rayon::prelude::*;

use crate::linalg::threads;

use super::dense::{factor_dense, times_pivots};
use super::{LdltFactor, SymmetricSymbolic, ZeroPivot};

impl SymmetricSymbolic {
    /// Numeric `LDLᵀ` of the matrix with `values` on the pattern.
    ///
    /// A supernode needs only the supernodes of its own subtree, which in
    /// postorder are a contiguous range of supernodes, of `L` values and of
    /// pivots. So the subtrees below the heavy top of the tree are factorized
    /// in parallel, each on its own slices with sequential dense products, and
    /// the top (the large separators) after them with parallel products. The
    /// split depends only on the pattern, and every supernode does the same
    /// operations in either schedule; only faer's dense products may sum in
    /// another order on one thread than on several (rounding level).
    pub fn factor(&self, values: &[c64]) -> Result<LdltFactor<'_>, ZeroPivot> {
        let sn = self.supernodal();
        let par = threads::parallelism();
        let mut l = vec![c64::new(0.0, 0.0); sn.len_val()];
        let mut d = vec![c64::new(0.0, 0.0); self.n];
        let ptr_val = sn.col_ptr_for_val();
        let begin = sn.supernode_begin();
        // Carve the subtrees' slices out of L and D, in order.
        let mut jobs = Vec::with_capacity(self.subtrees.len());
        let (mut l_rest, mut d_rest, mut at_l, mut at_d) = (&mut l[..], &mut d[..], 0, 0);
        for &(lo, hi) in &self.subtrees {
            let (l0, l1) = (ptr_val[lo], ptr_val[hi + 1]);
            let (d0, d1) = (begin[lo], sn.supernode_end()[hi]);
            let (_, tail) = std::mem::take(&mut l_rest).split_at_mut(l0 - at_l);
            let (mine, tail) = tail.split_at_mut(l1 - l0);
            l_rest = tail;
            at_l = l1;
            let (_, dtail) = std::mem::take(&mut d_rest).split_at_mut(d0 - at_d);
            let (dmine, dtail) = dtail.split_at_mut(d1 - d0);
            d_rest = dtail;
            at_d = d1;
            jobs.push((lo, hi, mine, l0, dmine, d0));
        }
        let subtree =
            |(lo, hi, ls, l0, ds, d0): (usize, usize, &mut [c64], usize, &mut [c64], usize)| {
                let mut scratch = Scratch::new(self.n);
                (lo..=hi).try_for_each(|s| {
                    self.factor_supernode(s, values, ls, l0, ds, d0, &mut scratch, Par::Seq)
                })
            };
        if par.degree() > 1 {
            jobs.into_par_iter().try_for_each(subtree)?;
        } else {
            jobs.into_iter().try_for_each(subtree)?;
        }
        let mut scratch = Scratch::new(self.n);
        for &s in &self.top {
            self.factor_supernode(s, values, &mut l, 0, &mut d, 0, &mut scratch, par)?;
        }
        Ok(LdltFactor {
            symbolic: self,
            l,
            d,
        })
    }

    /// One supernode, left-looking: its columns of `P Z Pᵀ`, the updates of
    /// its descendants, then its dense `LDLᵀ`. `l` and `d` hold the values
    /// from positions `l_base` and `d_base` on, the supernode's subtree included.
    #[allow(clippy::too_many_arguments)]
    fn factor_supernode(
        &self,
        s: usize,
        values: &[c64],
        l: &mut [c64],
        l_base: usize,
        d: &mut [c64],
        d_base: usize,
        scratch: &mut Scratch,
        par: Par,
    ) -> Result<(), ZeroPivot> {
        let sn = self.supernodal();
        let ptr_val = sn.col_ptr_for_val();
        let Scratch {
            local,
            work,
            scaled,
        } = scratch;
        let (s_start, s_end) = (sn.supernode_begin()[s], sn.supernode_end()[s]);
        let s_pattern = sn.supernode(s).pattern();
        let s_ncols = s_end - s_start;
        let s_nrows = s_ncols + s_pattern.len();
        for (q, &row) in s_pattern.iter().enumerate() {
            local[row] = s_ncols + q;
        }
        let (done, rest) = l.split_at_mut(ptr_val[s] - l_base);
        let ls = &mut rest[..ptr_val[s + 1] - ptr_val[s]];
        // This supernode's columns of the permuted matrix ...
        for c in s_start..s_end {
            let col = &mut ls[(c - s_start) * s_nrows..][..s_nrows];
            for e in self.lower_ptr[c]..self.lower_ptr[c + 1] {
                let r = self.lower_row[e];
                let lr = if r < s_end { r - s_start } else { local[r] };
                col[lr] += values[self.lower_src[e]];
            }
        }
        // ... minus L_d D_d L_dᵀ of every supernode below it in the tree.
        for &dn in &self.updaters[self.updaters_ptr[s]..self.updaters_ptr[s + 1]] {
            let (d_start, d_end) = (sn.supernode_begin()[dn], sn.supernode_end()[dn]);
            let d_pattern = sn.supernode(dn).pattern();
            let d_ncols = d_end - d_start;
            let d_nrows = d_ncols + d_pattern.len();
            let ld = MatRef::from_column_major_slice(
                &done[ptr_val[dn] - l_base..ptr_val[dn + 1] - l_base],
                d_nrows,
                d_ncols,
            );
            let first = d_pattern.partition_point(|&r| r < s_start);
            let mid = d_pattern[first..].partition_point(|&r| r < s_end);
            let below = d_pattern.len() - first;
            let rows = ld.subrows(d_ncols + first, below);
            // W = L_d[mid rows] D_d, then T = L_d[rows ≥ s_start] Wᵀ.
            let w = times_pivots(
                scaled,
                rows.subrows(0, mid),
                &d[d_start - d_base..d_end - d_base],
            );
            work.clear();
            work.resize(below * mid, c64::new(0.0, 0.0));
            let mut t = MatMut::from_column_major_slice_mut(work, below, mid);
            matmul(
                t.as_mut(),
                Accum::Replace,
                rows,
                w.transpose(),
                c64::new(1.0, 0.0),
                par,
            );
            let t = t.as_ref();
            for jj in 0..mid {
                let col = d_pattern[first + jj] - s_start;
                let dst = &mut ls[col * s_nrows..][..s_nrows];
                for ii in jj..below {
                    let row = d_pattern[first + ii];
                    let lr = if ii < mid { row - s_start } else { local[row] };
                    dst[lr] -= t[(ii, jj)];
                }
            }
        }
        let ls = MatMut::from_column_major_slice_mut(ls, s_nrows, s_ncols);
        factor_dense(ls, &mut d[s_start - d_base..s_end - d_base], par).map_err(|k| ZeroPivot {
            column: self.perm_fwd[s_start + k],
        })?;
        for &row in s_pattern {
            local[row] = usize::MAX;
        }
        Ok(())
    }
}

/// Work arrays of one thread of the factorization.
struct Scratch {
    /// Row → its position in the current supernode (`usize::MAX` elsewhere).
    local: Vec<usize>,
    work: Vec<c64>,
    scaled: Vec<c64>,
}

impl Scratch {
    fn new(n: usize) -> Self {
        Scratch {
            local: vec![usize::MAX; n],
            work: Vec::new(),
            scaled: Vec::new(),
        }
    }
}
