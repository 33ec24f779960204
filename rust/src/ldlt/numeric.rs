//! The numeric factorization `P Z Pᵀ = L D Lᵀ`: left-looking over
//! supernodes, subtrees in parallel, dense blocked panels.

use faer::linalg::matmul::matmul;
use faer::linalg::matmul::triangular::{self, BlockStructure};
use faer::linalg::triangular_solve::solve_unit_lower_triangular_in_place;
use faer::{c64, Accum, MatMut, MatRef, Par};
use rayon::prelude::*;

use super::{LdltFactor, SymmetricSymbolic, ZeroPivot};

/// Widest block whose square part is factorized entry by entry (its rows
/// below go through a triangular solve): narrower blocks would spend more in
/// the set-up of small products than they save.
const UNBLOCKED: usize = 32;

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
        let par = faer::get_global_parallelism();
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
        jobs.into_par_iter()
            .try_for_each(|(lo, hi, ls, l0, ds, d0)| {
                let mut scratch = Scratch::new(self.n);
                (lo..=hi).try_for_each(|s| {
                    self.factor_supernode(s, values, ls, l0, ds, d0, &mut scratch, Par::Seq)
                })
            })?;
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

/// `A = L D Lᵀ` of a dense supernode in place: `a` is its columns (the square
/// diagonal block on top, the rows of its pattern below); on return the
/// strictly lower part holds `L` and `d` the pivots (the strictly upper part of
/// the square block is neither read nor updated). Recursive: the left half of
/// the columns, one matrix product updating the right half, then the right
/// half, so that nearly all flops run in products; narrow blocks unblocked.
/// Returns the local column of a zero pivot.
pub(crate) fn factor_dense(mut a: MatMut<'_, c64>, d: &mut [c64], par: Par) -> Result<(), usize> {
    let (nrows, ncols) = (a.nrows(), a.ncols());
    if ncols <= UNBLOCKED {
        // The square block entry by entry, the rows below it by one
        // triangular solve, `L₂₁ D = A₂₁ L₁₁⁻ᵀ`, on faer's vector kernels.
        let (mut square, mut below) = a.split_at_row_mut(ncols);
        factor_unblocked(square.as_mut(), d)?;
        solve_unit_lower_triangular_in_place(
            square.as_ref(),
            below.as_mut().transpose_mut(),
            Par::Seq,
        );
        for (j, dj) in d.iter().enumerate() {
            let inv = c64::new(1.0, 0.0) / dj;
            below.as_mut().col_mut(j).iter_mut().for_each(|v| *v *= inv);
        }
        return Ok(());
    }
    let w = ncols / 2;
    let t = ncols - w;
    factor_dense(a.as_mut().subcols_mut(0, w), &mut d[..w], par)?;
    {
        // A[w.., w..ncols] −= L[w.., ..w] D L[w..ncols, ..w]ᵀ
        let mut scaled = Vec::new();
        let q = times_pivots(&mut scaled, a.as_ref().subcols(0, w).subrows(w, t), &d[..w]);
        let (left, right) = a.as_mut().split_at_col_mut(w);
        let panel = left.as_ref().subrows(w, nrows - w);
        let trailing = right.subrows_mut(w, nrows - w);
        // Only the lower triangle of the square block is ever read again:
        // updating it alone halves the flops of a dense factorization.
        let (square, below) = trailing.split_at_row_mut(t);
        let (panel_square, panel_below) = panel.split_at_row(t);
        triangular::matmul(
            square,
            BlockStructure::TriangularLower,
            Accum::Add,
            panel_square,
            BlockStructure::Rectangular,
            q.transpose(),
            BlockStructure::Rectangular,
            c64::new(-1.0, 0.0),
            par,
        );
        matmul(
            below,
            Accum::Add,
            panel_below,
            q.transpose(),
            c64::new(-1.0, 0.0),
            par,
        );
    }
    factor_dense(
        a.subrows_mut(w, nrows - w).subcols_mut(w, t),
        &mut d[w..],
        par,
    )
    .map_err(|k| k + w)
}

/// Right-looking `LDLᵀ` of at most [`UNBLOCKED`] columns, entry by entry,
/// on the column slices (indexing through the view costs several times the
/// arithmetic here).
fn factor_unblocked(mut a: MatMut<'_, c64>, d: &mut [c64]) -> Result<(), usize> {
    let (nrows, ncols) = (a.nrows(), a.ncols());
    assert_eq!(
        a.row_stride(),
        1,
        "the factor works on column-major storage"
    );
    for k in 0..ncols {
        let (left, mut right) = a.as_mut().split_at_col_mut(k + 1);
        let lk = column(left, k);
        let dk = lk[k];
        if !(dk.re.is_finite() && dk.im.is_finite()) || dk.norm_sqr() == 0.0 {
            return Err(k);
        }
        d[k] = dk;
        let inv = c64::new(1.0, 0.0) / dk;
        lk[k + 1..].iter_mut().for_each(|v| *v *= inv);
        for jj in 0..ncols - k - 1 {
            let j = k + 1 + jj;
            let f = lk[j] * dk;
            let aj = column(right.as_mut(), jj);
            axpy_sub(&mut aj[j..], &lk[j..nrows], f);
        }
    }
    Ok(())
}

/// `v −= f·l`, element by element, in real arithmetic on the interleaved
/// parts so that the compiler vectorizes it.
#[inline]
fn axpy_sub(v: &mut [c64], l: &[c64], f: c64) {
    for (v, l) in v.iter_mut().zip(l) {
        let (lr, li) = (l.re, l.im);
        v.re -= lr * f.re - li * f.im;
        v.im -= lr * f.im + li * f.re;
    }
}

/// Column `j` of a view with unit row stride, as a slice.
fn column<'a>(a: MatMut<'a, c64>, j: usize) -> &'a mut [c64] {
    let n = a.nrows();
    a.col_mut(j)
        .try_as_col_major_mut()
        .expect("unit row stride")
        .as_slice_mut()
        .get_mut(..n)
        .unwrap()
}

/// `src · diag(d)` into `buf` (reused between calls), as a matrix.
fn times_pivots<'a>(buf: &'a mut Vec<c64>, src: MatRef<'_, c64>, d: &[c64]) -> MatRef<'a, c64> {
    let (m, k) = (src.nrows(), src.ncols());
    buf.clear();
    for j in 0..k {
        buf.extend((0..m).map(|i| src[(i, j)] * d[j]));
    }
    MatRef::from_column_major_slice(buf, m, k)
}
