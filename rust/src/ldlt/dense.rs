//! The dense kernel of the complex-symmetric `LDLᵀ`: the factorization of
//! one supernode of the sparse `LDLᵀ`, and of the whole dense reduced
//! system (`dense_ldlt`).

use faer::linalg::matmul::matmul;
use faer::linalg::matmul::triangular::{self, BlockStructure};
use faer::linalg::triangular_solve::solve_unit_lower_triangular_in_place;
use faer::{c64, Accum, MatMut, MatRef, Par};

/// Widest block whose square part is factorized entry by entry (its rows
/// below go through a triangular solve): narrower blocks would spend more in
/// the set-up of small products than they save.
const UNBLOCKED: usize = 32;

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
        let (mut square, below) = a.split_at_row_mut(ncols);
        factor_unblocked(square.as_mut(), d)?;
        let inv: Vec<c64> = d.iter().map(|&dj| c64::new(1.0, 0.0) / dj).collect();
        rows_below(square.as_ref(), below, &inv, par);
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
        update_trailing(
            right.subrows_mut(w, nrows - w),
            left.as_ref().subrows(w, nrows - w),
            q,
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

/// A trailing update of at most `SPLIT_UP_TO` columns and
/// `SPLIT_ROWS_UP_TO` rows is split between threads by us, down to parts of
/// `SPLIT_COLUMNS` columns; larger ones go to faer's threaded products,
/// which share small products poorly but large ones well (alternating runs
/// at orders 200–1000 set these bounds).
const SPLIT_COLUMNS: usize = 48;
const SPLIT_UP_TO: usize = 160;
const SPLIT_ROWS_UP_TO: usize = 400;

/// `trailing −= panel · qᵀ` on the lower triangle of its top square (the
/// rest of the square is never read again) and on all rows below. A small
/// update with several threads is split by columns in two: the first part
/// updates its own square and every row below it, the second its square and
/// the rows below that; the parts touch disjoint entries, so they run side
/// by side, each with its share of the threads.
fn update_trailing(
    trailing: MatMut<'_, c64>,
    panel: MatRef<'_, c64>,
    q: MatRef<'_, c64>,
    par: Par,
) {
    let t = trailing.ncols();
    let small = t <= SPLIT_UP_TO && trailing.nrows() <= SPLIT_ROWS_UP_TO;
    if par.degree() > 1 && small && t >= 2 * SPLIT_COLUMNS {
        let h = t / 2;
        let (first, second) = trailing.split_at_col_mut(h);
        let sub = halved(par);
        let rows = panel.nrows();
        rayon::join(
            || update_trailing(first, panel, q.subrows(0, h), sub),
            || {
                update_trailing(
                    second.subrows_mut(h, rows - h),
                    panel.subrows(h, rows - h),
                    q.subrows(h, t - h),
                    sub,
                )
            },
        );
        return;
    }
    let leaf_par = if small { Par::Seq } else { par };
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
        leaf_par,
    );
    matmul(
        below,
        Accum::Add,
        panel_below,
        q.transpose(),
        c64::new(-1.0, 0.0),
        leaf_par,
    );
}

/// Rows at which the rows below a narrow block are split between threads:
/// a thread gets at least this many.
const ROWS_PER_THREAD: usize = 96;

/// `L₂₁ = A₂₁ L₁₁⁻ᵀ D⁻¹` in place (`inv` = `D⁻¹`): rows are independent, so
/// halves of the rows run on separate threads while each keeps enough.
fn rows_below(square: MatRef<'_, c64>, mut below: MatMut<'_, c64>, inv: &[c64], par: Par) {
    let threads = par.degree();
    if threads > 1 && below.nrows() >= 2 * ROWS_PER_THREAD {
        let half = below.nrows() / 2;
        let (top, bottom) = below.split_at_row_mut(half);
        let sub = halved(par);
        rayon::join(
            || rows_below(square, top, inv, sub),
            || rows_below(square, bottom, inv, sub),
        );
        return;
    }
    solve_unit_lower_triangular_in_place(square, below.as_mut().transpose_mut(), Par::Seq);
    for (j, &s) in inv.iter().enumerate() {
        below.as_mut().col_mut(j).iter_mut().for_each(|v| *v *= s);
    }
}

/// The share of `par`'s threads each of two parallel halves gets.
fn halved(par: Par) -> Par {
    match par {
        Par::Rayon(n) => Par::rayon((n.get() / 2).max(1)),
        Par::Seq => Par::Seq,
    }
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
pub(crate) fn times_pivots<'a>(
    buf: &'a mut Vec<c64>,
    src: MatRef<'_, c64>,
    d: &[c64],
) -> MatRef<'a, c64> {
    let (m, k) = (src.nrows(), src.ncols());
    buf.clear();
    for j in 0..k {
        buf.extend((0..m).map(|i| src[(i, j)] * d[j]));
    }
    MatRef::from_column_major_slice(buf, m, k)
}
