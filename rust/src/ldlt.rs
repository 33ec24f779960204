//! Supernodal `LDLᵀ` of complex *symmetric* (not Hermitian) matrices.
//!
//! The acoustic matrix `Z = K − k²M₀ + jωρ Σ a_m B_m` is complex symmetric:
//! `Zᵀ = Z`, `Zᴴ ≠ Z`. faer's sparse Cholesky factors Hermitian matrices
//! and its sparse LU orders the columns with COLAMD and bounds the fill by
//! the structure of `ZᵀZ`, about twice the fill of a symmetric ordering
//! (measured with SuperLU, docs/performance.md). Here the symmetric pattern
//! is ordered with AMD and analysed by faer's symbolic supernodal Cholesky;
//! the numeric factorization `P Z Pᵀ = L D Lᵀ` (unit lower `L`, diagonal
//! `D`, no transposes conjugated) is ours: left-looking over supernodes,
//! dense updates by faer's matrix products.
//!
//! There is no pivoting: a zero or non-finite pivot is an error, and a
//! small one shows up in the residual check of the caller (`solve.rs`),
//! which then falls back to faer's LU with partial pivoting.

use faer::linalg::matmul::matmul;
use faer::linalg::triangular_solve::{
    solve_unit_lower_triangular_in_place, solve_unit_upper_triangular_in_place,
};
use faer::sparse::linalg::cholesky::supernodal::SymbolicSupernodalCholesky;
use faer::sparse::linalg::cholesky::{
    factorize_symbolic_cholesky, CholeskySymbolicParams, SymbolicCholesky, SymbolicCholeskyRaw,
    SymmetricOrdering,
};
use faer::sparse::linalg::SupernodalThreshold;
use faer::sparse::SymbolicSparseColMatRef;
use faer::{c64, Accum, Mat, MatMut, MatRef, Par, Side};

use rayon::prelude::*;

use crate::assemble::Pattern;

/// Columns per panel of the dense factorization of a supernode: wide enough
/// for the trailing update to run as a matrix product.
const PANEL: usize = 32;

/// The ordering and supernodal structure of one symmetric pattern.
pub struct SymmetricSymbolic {
    n: usize,
    perm_fwd: Vec<usize>,
    symbolic: SymbolicCholesky<usize>,
    /// Lower triangle of `P Z Pᵀ` in CSC, and where each entry comes from in
    /// the pattern's values.
    lower_ptr: Vec<usize>,
    lower_row: Vec<usize>,
    lower_src: Vec<usize>,
    /// For each supernode, the earlier supernodes whose columns update it.
    updaters_ptr: Vec<usize>,
    updaters: Vec<usize>,
    /// Subtrees factorized in parallel, as ranges of supernodes (postorder),
    /// and the supernodes above them, factorized after them in this order.
    subtrees: Vec<(usize, usize)>,
    top: Vec<usize>,
}

/// A subtree is factorized on its own thread when it holds at most this share
/// of the flops: small enough to balance two threads and more, large enough
/// that the top of the tree keeps the big separators (parallel products).
const SUBTREE_SHARE: f64 = 1.0 / 8.0;

/// The numeric factors `L` (supernode by supernode) and `D`.
pub struct LdltFactor<'a> {
    symbolic: &'a SymmetricSymbolic,
    l: Vec<c64>,
    d: Vec<c64>,
}

/// A pivot of `D` that is zero or not finite: the matrix needs pivoting.
#[derive(Debug)]
pub struct ZeroPivot {
    pub column: usize,
}

/// Whether the pattern is structurally symmetric (the case `LDLᵀ` handles):
/// each column's rows, sorted, equal the same row's columns.
pub fn is_symmetric(p: &Pattern) -> bool {
    let n = p.n;
    let mut ptr = vec![0usize; n + 1];
    for &i in &p.row_idx {
        ptr[i + 1] += 1;
    }
    for i in 0..n {
        ptr[i + 1] += ptr[i];
    }
    // Columns of the transpose, filled in increasing j: already sorted.
    let mut next = ptr.clone();
    let mut cols = vec![0usize; p.row_idx.len()];
    for j in 0..n {
        for &i in &p.row_idx[p.col_ptr[j]..p.col_ptr[j + 1]] {
            cols[next[i]] = j;
            next[i] += 1;
        }
    }
    (0..n).all(|j| {
        let mut rows = p.row_idx[p.col_ptr[j]..p.col_ptr[j + 1]].to_vec();
        rows.sort_unstable();
        rows == cols[ptr[j]..ptr[j + 1]]
    })
}

impl SymmetricSymbolic {
    /// AMD ordering and supernodal analysis of a structurally symmetric pattern.
    pub fn new(p: &Pattern) -> Result<Self, String> {
        let n = p.n;
        let a = SymbolicSparseColMatRef::new_checked(n, n, &p.col_ptr, None, &p.row_idx);
        let params = CholeskySymbolicParams {
            supernodal_flop_ratio_threshold: SupernodalThreshold::FORCE_SUPERNODAL,
            ..Default::default()
        };
        let symbolic = factorize_symbolic_cholesky(a, Side::Lower, SymmetricOrdering::Amd, params)
            .map_err(|e| format!("{e:?}"))?;
        let (perm_fwd, perm_inv) = match symbolic.perm() {
            Some(perm) => {
                let (fwd, inv) = perm.arrays();
                (fwd.to_vec(), inv.to_vec())
            }
            None => ((0..n).collect(), (0..n).collect()),
        };
        let (lower_ptr, lower_row, lower_src) = permuted_lower(p, &perm_inv);
        let mut this = SymmetricSymbolic {
            n,
            perm_fwd,
            symbolic,
            lower_ptr,
            lower_row,
            lower_src,
            updaters_ptr: Vec::new(),
            updaters: Vec::new(),
            subtrees: Vec::new(),
            top: Vec::new(),
        };
        this.find_updaters();
        this.split_tree();
        Ok(this)
    }

    /// The parallel schedule: maximal subtrees with at most `SUBTREE_SHARE` of
    /// the flops, and the rest (their ancestors) on top. Falls back to one
    /// sequential sweep if the supernodes are not in postorder.
    fn split_tree(&mut self) {
        let sn = self.supernodal();
        let ns = sn.n_supernodes();
        let mut owner = vec![0usize; self.n];
        for s in 0..ns {
            for o in &mut owner[sn.supernode_begin()[s]..sn.supernode_end()[s]] {
                *o = s;
            }
        }
        let parent: Vec<Option<usize>> = (0..ns)
            .map(|s| sn.supernode(s).pattern().first().map(|&r| owner[r]))
            .collect();
        let mut size = vec![1usize; ns];
        let mut weight: Vec<f64> = (0..ns)
            .map(|s| {
                let nc = (sn.supernode_end()[s] - sn.supernode_begin()[s]) as f64;
                let nr = nc + sn.supernode(s).pattern().len() as f64;
                nc * nr * nr
            })
            .collect();
        for s in 0..ns {
            if let Some(p) = parent[s] {
                if p <= s {
                    self.sequential(ns);
                    return;
                }
                size[p] += size[s];
                weight[p] += weight[s];
            }
        }
        let total: f64 = (0..ns)
            .filter(|&s| parent[s].is_none())
            .map(|s| weight[s])
            .sum();
        let limit = SUBTREE_SHARE * total;
        for s in 0..ns {
            if weight[s] > limit {
                self.top.push(s);
            } else if parent[s].is_none_or(|p| weight[p] > limit) {
                // In postorder the subtree of s is the range [s + 1 − size(s), s]:
                // checked, since the tasks may only read their own range.
                let Some(lo) = (s + 1).checked_sub(size[s]) else {
                    self.sequential(ns);
                    return;
                };
                let mut inside = vec![false; s + 1 - lo];
                inside[s - lo] = true;
                for x in (lo..s).rev() {
                    inside[x - lo] = parent[x].is_some_and(|p| p <= s && inside[p - lo]);
                }
                if !inside.iter().all(|&b| b) {
                    self.sequential(ns);
                    return;
                }
                self.subtrees.push((lo, s));
            }
        }
    }

    fn sequential(&mut self, ns: usize) {
        self.subtrees.clear();
        self.top = (0..ns).collect();
    }

    fn supernodal(&self) -> &SymbolicSupernodalCholesky<usize> {
        match self.symbolic.raw() {
            SymbolicCholeskyRaw::Supernodal(s) => s,
            SymbolicCholeskyRaw::Simplicial(_) => unreachable!("supernodal analysis was forced"),
        }
    }

    /// Entries of the factor `L` (a measure of fill).
    pub fn factor_len(&self) -> usize {
        self.supernodal().len_val()
    }

    /// Supernode `d` updates supernode `s` when a row of `d`'s pattern falls in `s`.
    fn find_updaters(&mut self) {
        let sn = self.supernodal();
        let ns = sn.n_supernodes();
        let mut owner = vec![0usize; self.n];
        for s in 0..ns {
            for o in &mut owner[sn.supernode_begin()[s]..sn.supernode_end()[s]] {
                *o = s;
            }
        }
        let mut lists: Vec<Vec<usize>> = vec![Vec::new(); ns];
        for d in 0..ns {
            let mut last = usize::MAX;
            for &row in sn.supernode(d).pattern() {
                let s = owner[row];
                if s != last {
                    lists[s].push(d);
                    last = s;
                }
            }
        }
        let mut ptr = vec![0usize; ns + 1];
        for s in 0..ns {
            ptr[s + 1] = ptr[s] + lists[s].len();
        }
        self.updaters = lists.concat();
        self.updaters_ptr = ptr;
    }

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

/// Lower triangle of `P A Pᵀ` (CSC) for `A` on the pattern, with the index of
/// each entry in the pattern's values; `perm_inv[i]` is the new index of `i`.
fn permuted_lower(p: &Pattern, perm_inv: &[usize]) -> (Vec<usize>, Vec<usize>, Vec<usize>) {
    let n = p.n;
    let mut ptr = vec![0usize; n + 1];
    for j in 0..n {
        for &i in &p.row_idx[p.col_ptr[j]..p.col_ptr[j + 1]] {
            let (r, c) = (perm_inv[i], perm_inv[j]);
            if r >= c {
                ptr[c + 1] += 1;
            }
        }
    }
    for c in 0..n {
        ptr[c + 1] += ptr[c];
    }
    let mut next = ptr.clone();
    let mut row = vec![0usize; ptr[n]];
    let mut src = vec![0usize; ptr[n]];
    for j in 0..n {
        for k in p.col_ptr[j]..p.col_ptr[j + 1] {
            let (r, c) = (perm_inv[p.row_idx[k]], perm_inv[j]);
            if r >= c {
                row[next[c]] = r;
                src[next[c]] = k;
                next[c] += 1;
            }
        }
    }
    (ptr, row, src)
}

/// `A = L D Lᵀ` of a dense supernode in place: `a` is its columns (the square
/// diagonal block on top, the rows of its pattern below); on return the
/// strictly lower part holds `L` and `d` the pivots. Blocked by panels: an
/// unblocked factorization of `PANEL` columns, then one matrix product for
/// the columns to their right. Returns the local column of a zero pivot.
fn factor_dense(mut a: MatMut<'_, c64>, d: &mut [c64], par: Par) -> Result<(), usize> {
    let (nrows, ncols) = (a.nrows(), a.ncols());
    let mut scaled = Vec::<c64>::new();
    let mut k0 = 0;
    while k0 < ncols {
        let w = PANEL.min(ncols - k0);
        for k in k0..k0 + w {
            let dk = a[(k, k)];
            if !(dk.re.is_finite() && dk.im.is_finite()) || dk.norm_sqr() == 0.0 {
                return Err(k);
            }
            d[k] = dk;
            let inv = c64::new(1.0, 0.0) / dk;
            for i in k + 1..nrows {
                a[(i, k)] *= inv;
            }
            for j in k + 1..k0 + w {
                let f = a[(j, k)] * dk;
                for i in j..nrows {
                    let lik = a[(i, k)];
                    a[(i, j)] -= lik * f;
                }
            }
        }
        let next = k0 + w;
        if next < ncols {
            let t = ncols - next;
            // A[next.., next..ncols] −= L[next.., panel] D_panel L[next..ncols, panel]ᵀ
            let q = times_pivots(
                &mut scaled,
                a.as_ref().subcols(k0, w).subrows(next, t),
                &d[k0..k0 + w],
            );
            let (left, right) = a.as_mut().split_at_col_mut(next);
            let panel = left.as_ref().subcols(k0, w).subrows(next, nrows - next);
            let trailing = right.subrows_mut(next, nrows - next);
            matmul(
                trailing,
                Accum::Add,
                panel,
                q.transpose(),
                c64::new(-1.0, 0.0),
                par,
            );
        }
        k0 = next;
    }
    Ok(())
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

impl LdltFactor<'_> {
    /// Solves `Z x = b` in place for every column of `rhs` (`Zᵀ = Z`).
    pub fn solve_in_place(&self, rhs: MatMut<'_, c64>) {
        let par = faer::get_global_parallelism();
        let k = rhs.ncols();
        // The columns are independent: two halves on two threads beat parallel
        // products on the many small supernodes.
        if k > 1 && par.degree() > 1 {
            let (left, right) = rhs.split_at_col_mut(k / 2);
            rayon::join(
                || self.solve_block(left, Par::Seq),
                || self.solve_block(right, Par::Seq),
            );
        } else {
            self.solve_block(rhs, par);
        }
    }

    fn solve_block(&self, mut rhs: MatMut<'_, c64>, par: Par) {
        let sy = self.symbolic;
        let sn = sy.supernodal();
        let k = rhs.ncols();
        let mut y = Mat::<c64>::zeros(sy.n, k);
        for r in 0..sy.n {
            for c in 0..k {
                y[(r, c)] = rhs[(sy.perm_fwd[r], c)];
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
                for (q, &row) in pattern.iter().enumerate() {
                    for c in 0..k {
                        let v = tmp[(q, c)];
                        y[(row, c)] -= v;
                    }
                }
            }
        }
        // D⁻¹
        for r in 0..sy.n {
            let inv = c64::new(1.0, 0.0) / self.d[r];
            for c in 0..k {
                y[(r, c)] *= inv;
            }
        }
        // Lᵀ x = z
        for s in (0..sn.n_supernodes()).rev() {
            let (start, end, pattern, ls) = blocks(s);
            let nc = end - start;
            let (top, bot) = ls.split_at_row(nc);
            if !pattern.is_empty() {
                tmp.resize_with(pattern.len(), k, |_, _| c64::new(0.0, 0.0));
                for (q, &row) in pattern.iter().enumerate() {
                    for c in 0..k {
                        tmp[(q, c)] = y[(row, c)];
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
        for r in 0..sy.n {
            for c in 0..k {
                rhs[(sy.perm_fwd[r], c)] = y[(r, c)];
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::solve::{Op, SystemSolver};
    use faer::linalg::solvers::Solve;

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
        let sym = SymmetricSymbolic::new(&p).unwrap();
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
        let mut sym = SymmetricSymbolic::new(&p).unwrap();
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
        let solver = SystemSolver::new(&p).unwrap();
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
        assert!(SymmetricSymbolic::new(&p).unwrap().factor(&values).is_err());
        let solver = SystemSolver::new(&p).unwrap();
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
}
