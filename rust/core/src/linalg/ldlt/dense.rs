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

/// Columns per panel of [`factor_look_ahead`]: narrower panels make the
/// updates rank-`k` products too thin to run at speed, wider ones lengthen
/// the chain of panel factorizations that one thread must run in order
/// (alternating runs at orders 150–1000: 48 against 24, 32 and 64).
pub(crate) const PANEL: usize = 48;

/// Narrowest column block of a trailing update shared between threads.
const SHARED_COLUMNS: usize = 32;

/// `A = L D Lᵀ` of a whole dense matrix on several threads, right-looking
/// over panels of [`PANEL`] columns with a look-ahead of one: while one
/// thread updates the next panel and factorizes it, the others update the
/// rest of the matrix with the current panel, and the first joins them when
/// it is done (the update is split by columns into blocks of equal work
/// that idle threads take). Each panel costs one fork and one join, where
/// the recursive [`factor_dense`] forks in every trailing update, waits for
/// the narrow factorizations between them and runs them on one thread: at
/// order 400 this took 1.6 ms against 2.5 ms on one thread, where the
/// recursive kernel on two threads saved 0–20 %. Same arithmetic as
/// [`factor_dense`] (the panels are factorized by it); `a` must be square.
pub(crate) fn factor_look_ahead(mut a: MatMut<'_, c64>, d: &mut [c64]) -> Result<(), usize> {
    let n = a.nrows();
    assert_eq!(
        n,
        a.ncols(),
        "the look-ahead factorization is of a square matrix"
    );
    let first = PANEL.min(n);
    factor_dense(a.as_mut().subcols_mut(0, first), &mut d[..first], Par::Seq)?;
    let mut k0 = 0;
    // The scaled panel, one buffer for all of them (the first is the largest).
    let mut scaled = Vec::new();
    while k0 + PANEL < n {
        // Panel [k0, k1) is factorized; panel [k1, k2) is next.
        let (k1, k2) = (k0 + PANEL, (k0 + 2 * PANEL).min(n));
        let (done, rest) = a.as_mut().split_at_col_mut(k1);
        let panel = done.as_ref().subcols(k0, PANEL).subrows(k1, n - k1);
        let q = times_pivots(&mut scaled, panel, &d[k0..k1]);
        let (next, later) = rest.split_at_col_mut(k2 - k1);
        let d_next = &mut d[k1..k2];
        let (factored, ()) = rayon::join(
            || {
                let mut next = next.subrows_mut(k1, n - k1);
                update_trailing(next.as_mut(), panel, q.subrows(0, k2 - k1), Par::Seq);
                factor_dense(next, d_next, Par::Seq).map_err(|j| j + k1)
            },
            || {
                if k2 < n {
                    let (later_panel, later_q) =
                        (panel.subrows(k2 - k1, n - k2), q.subrows(k2 - k1, n - k2));
                    update_shared(later.subrows_mut(k2, n - k2), later_panel, later_q);
                }
            },
        );
        factored?;
        k0 = k1;
    }
    Ok(())
}

/// [`update_trailing`] split by columns into two parts of equal work (the
/// top square is a triangle, so the left part is narrower) down to
/// [`SHARED_COLUMNS`], each part on whichever thread takes it.
fn update_shared(trailing: MatMut<'_, c64>, panel: MatRef<'_, c64>, q: MatRef<'_, c64>) {
    let (m, t) = (trailing.nrows(), trailing.ncols());
    if t < 2 * SHARED_COLUMNS {
        update_trailing(trailing, panel, q, Par::Seq);
        return;
    }
    // Columns [0, h) hold Σ_{c<h} (m − c) ≈ h m − h²/2 entries: half of all at
    // h = m − √(m² − W), W = t m − t²/2.
    let (mf, tf) = (m as f64, t as f64);
    let half = mf - (mf * mf - (tf * mf - tf * tf / 2.0)).max(0.0).sqrt();
    let h = (half.round() as usize).clamp(1, t - 1);
    let (first, second) = trailing.split_at_col_mut(h);
    rayon::join(
        || update_shared(first, panel, q.subrows(0, h)),
        || {
            update_shared(
                second.subrows_mut(h, m - h),
                panel.subrows(h, m - h),
                q.subrows(h, t - h),
            )
        },
    );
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
