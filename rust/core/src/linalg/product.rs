//! Products of an operator on the shared pattern with a block of vectors.
//!
//! Every volume and boundary operator lives on one symmetric pattern, stored
//! as CSC with both triangles, so column `i` of the storage is also row `i`:
//! `y[i, :] = Σ_k A[k] · x[row_idx[k], :]` needs no scatter and the rows can
//! be computed in parallel. The blocks are row-major (`x[i * k + j]`), so
//! the inner loop runs over the contiguous columns of one row. From eight
//! columns on, the product copies the block's rows into a bandwidth-reducing
//! order ([`crate::linalg::ordering`]) and computes the rows in that order, so that
//! consecutive rows read rows of the block that lie close together in memory.

use std::ops::{AddAssign, Mul};

use rayon::prelude::*;

use crate::error::{CreError, Result};
use crate::linalg::pattern::Pattern;

/// Rows per parallel task: enough work to hide rayon's scheduling.
const ROWS_PER_TASK: usize = 512;

/// Widest block multiplied in one pass; wider blocks go through contiguous
/// panels of this many columns. On the 59k-dof cabin, 200 real columns took
/// 476 ms in one pass and 171 ms in panels of 64 (48: 173 ms, 16: 221 ms):
/// past about a hundred columns the rows of `x` that one row of `A` reads no
/// longer stay in cache. Strided panels of the original block were slower
/// still; the copy into a contiguous panel is what pays (measured).
const PANEL: usize = 64;

/// The rows of the pattern renumbered in a bandwidth-reducing order, for
/// products that read their block in that order (see the module docs).
#[derive(Debug, Clone)]
pub struct Renumbering {
    /// Position → row.
    order: Vec<usize>,
    /// The pattern's row indices as positions, entry by entry.
    rows: Vec<u32>,
}

impl Renumbering {
    /// The reverse Cuthill–McKee order of `pattern`.
    pub fn new(pattern: &Pattern) -> Result<Self> {
        if pattern.n > u32::MAX as usize {
            return Err(CreError::InvalidInput(format!(
                "{} dofs: more than the {} a renumbered product indexes",
                pattern.n,
                u32::MAX
            )));
        }
        let order = crate::linalg::ordering::reverse_cuthill_mckee(pattern);
        let pos = crate::linalg::ordering::positions(&order);
        let rows = pattern.row_idx.iter().map(|&j| pos[j] as u32).collect();
        Ok(Renumbering { order, rows })
    }
}

/// `y = A x` for `A` given by its values on `pattern` (symmetric) and `x`
/// of `k` columns, both row-major `n × k`. `renumbering` must be that of
/// `pattern`.
pub fn symmetric_product<T>(
    pattern: &Pattern,
    renumbering: &Renumbering,
    values: &[T],
    x: &[T],
    k: usize,
) -> Result<Vec<T>>
where
    T: Copy + Default + Send + Sync + Mul<Output = T> + AddAssign,
{
    let n = pattern.n;
    if values.len() != pattern.row_idx.len() {
        return Err(CreError::InvalidInput(format!(
            "{} operator values given for a pattern of {} entries",
            values.len(),
            pattern.row_idx.len()
        )));
    }
    if x.len() != n * k {
        return Err(CreError::InvalidInput(format!(
            "the block has {} entries; expected {n} rows × {k} columns",
            x.len()
        )));
    }
    if renumbering.order.len() != n || renumbering.rows.len() != pattern.row_idx.len() {
        return Err(CreError::InvalidInput(format!(
            "a renumbering of {} rows and {} entries given for a pattern of {n} and {}",
            renumbering.order.len(),
            renumbering.rows.len(),
            pattern.row_idx.len()
        )));
    }
    if k < LANES {
        return Ok(narrow_product(pattern, values, x, k));
    }
    let mut y = vec![T::default(); n * k];
    let out = RowsOut(y.as_mut_ptr());
    let width = PANEL.min(k);
    let mut xp = vec![T::default(); n * width];
    for c0 in (0..k).step_by(PANEL) {
        let w = PANEL.min(k - c0);
        let xp = &mut xp[..n * w];
        // The panel's rows in the new order: the product then reads rows
        // that are close in memory, not only in number.
        xp.par_chunks_mut(ROWS_PER_TASK * w)
            .zip(renumbering.order.par_chunks(ROWS_PER_TASK))
            .for_each(|(dst, rows)| {
                for (d, &i) in dst.chunks_mut(w).zip(rows) {
                    d.copy_from_slice(&x[i * k + c0..i * k + c0 + w]);
                }
            });
        let xp = &*xp;
        renumbering
            .order
            .par_chunks(ROWS_PER_TASK)
            .for_each(|rows| {
                // Each row is summed in scratch and written once: `+=` straight
                // into fresh zeroed memory reads each page before writing it,
                // a copy-on-write fault and a TLB shootdown per page (26
                // columns at 59k dofs: 60 ms, against 12 ms for 13).
                let mut sum = vec![T::default(); w];
                for &i in rows {
                    let entries = pattern.col_ptr[i]..pattern.col_ptr[i + 1];
                    row_sum(
                        &values[entries.clone()],
                        &renumbering.rows[entries],
                        xp,
                        w,
                        &mut sum,
                    );
                    // SAFETY: `order` is a permutation of 0..n (it is built by
                    // `Renumbering::new` and its length checked above), so
                    // each row i < n is written by one task only, and its
                    // columns c0..c0 + w lie inside the n × k block `y`,
                    // which outlives the loop.
                    unsafe { out.write(i * k + c0, &sum) };
                }
            });
    }
    Ok(y)
}

/// `A x` for fewer than [`LANES`] columns, rows in their own order: there
/// the copy into the new order costs more than it saves (59k-dof cabin: 1
/// column 10 ms in this order, 15 ms renumbered; from 8 columns renumbering
/// is 1.4–2× faster).
pub(crate) fn narrow_product<T>(pattern: &Pattern, values: &[T], x: &[T], k: usize) -> Vec<T>
where
    T: Copy + Default + Send + Sync + Mul<Output = T> + AddAssign,
{
    let mut y = vec![T::default(); pattern.n * k];
    if k == 0 {
        return y;
    }
    y.par_chunks_mut(ROWS_PER_TASK * k)
        .enumerate()
        .for_each(|(task, rows)| {
            let first = task * ROWS_PER_TASK;
            for (local, yi) in rows.chunks_mut(k).enumerate() {
                let i = first + local;
                let entries = pattern.col_ptr[i]..pattern.col_ptr[i + 1];
                row_sum(
                    &values[entries.clone()],
                    &pattern.row_idx[entries],
                    x,
                    k,
                    yi,
                );
            }
        });
    y
}

/// Columns summed together in registers by [`row_sum`].
const LANES: usize = 8;

/// A row index as stored: `usize` in the pattern, `u32` in a renumbering.
trait RowIndex: Copy {
    fn at(self) -> usize;
}

impl RowIndex for usize {
    fn at(self) -> usize {
        self
    }
}

impl RowIndex for u32 {
    fn at(self) -> usize {
        self as usize
    }
}

/// `sum = Σ_p a_p · x[q_p, :]` over one row's entries, for `x` row-major
/// with `w` columns.
///
/// Up to eight columns at a time are accumulated in registers over all the
/// row's entries, then stored: a sum kept in memory is loaded and stored
/// again for every entry (on one column at 21k dofs that made the product
/// three times slower than scipy's).
fn row_sum<T, I: RowIndex>(a: &[T], q: &[I], x: &[T], w: usize, sum: &mut [T])
where
    T: Copy + Default + Mul<Output = T> + AddAssign,
{
    let mut c = 0;
    while c + LANES <= w {
        lanes::<T, I, LANES>(a, q, x, w, c, &mut sum[c..]);
        c += LANES;
    }
    let rest = &mut sum[c..];
    match w - c {
        0 => {}
        1 => lanes::<T, I, 1>(a, q, x, w, c, rest),
        2 => lanes::<T, I, 2>(a, q, x, w, c, rest),
        3 => lanes::<T, I, 3>(a, q, x, w, c, rest),
        4 => lanes::<T, I, 4>(a, q, x, w, c, rest),
        5 => lanes::<T, I, 5>(a, q, x, w, c, rest),
        6 => lanes::<T, I, 6>(a, q, x, w, c, rest),
        _ => lanes::<T, I, 7>(a, q, x, w, c, rest),
    }
}

/// Columns `c..c + W` of [`row_sum`], into `out[..W]`.
fn lanes<T, I: RowIndex, const W: usize>(
    a: &[T],
    q: &[I],
    x: &[T],
    w: usize,
    c: usize,
    out: &mut [T],
) where
    T: Copy + Default + Mul<Output = T> + AddAssign,
{
    let mut acc = [T::default(); W];
    for (&ap, &qp) in a.iter().zip(q) {
        let at = qp.at() * w + c;
        let xs: &[T; W] = x[at..at + W].try_into().unwrap();
        for l in 0..W {
            acc[l] += ap * xs[l];
        }
    }
    out[..W].copy_from_slice(&acc);
}

/// The output block shared by the tasks, each writing its own rows.
struct RowsOut<T>(*mut T);

// SAFETY: the tasks write disjoint rows (see `symmetric_product`).
unsafe impl<T: Send> Sync for RowsOut<T> {}

impl<T: Copy> RowsOut<T> {
    /// # Safety
    /// `at..at + part.len()` must lie inside the block, and no other task may
    /// touch it.
    unsafe fn write(&self, at: usize, part: &[T]) {
        std::ptr::copy_nonoverlapping(part.as_ptr(), self.0.add(at), part.len());
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use faer::c64;

    /// The 3 × 3 symmetric matrix [[2, 1, 0], [1, 3, 4], [0, 4, 5]].
    fn pattern() -> (Pattern, Vec<f64>) {
        let p = Pattern {
            n: 3,
            col_ptr: vec![0, 2, 5, 7],
            row_idx: vec![0, 1, 0, 1, 2, 1, 2],
        };
        (p, vec![2.0, 1.0, 1.0, 3.0, 4.0, 4.0, 5.0])
    }

    #[test]
    fn real_product_matches_the_dense_matrix() {
        let (p, v) = pattern();
        // Wider than one panel, so the panel path is exercised.
        let k = PANEL + 5;
        let x: Vec<f64> = (0..3 * k).map(|i| ((i * 7) % 11) as f64 - 5.0).collect();
        let y = symmetric_product(&p, &Renumbering::new(&p).unwrap(), &v, &x, k).unwrap();
        let dense = [[2.0, 1.0, 0.0], [1.0, 3.0, 4.0], [0.0, 4.0, 5.0]];
        for i in 0..3 {
            for c in 0..k {
                let want: f64 = (0..3).map(|j| dense[i][j] * x[j * k + c]).sum();
                assert!((y[i * k + c] - want).abs() < 1e-14);
            }
        }
    }

    #[test]
    fn complex_product_is_linear_in_the_values() {
        let (p, v) = pattern();
        let vc: Vec<c64> = v.iter().map(|&a| c64::new(a, -0.5 * a)).collect();
        let x: Vec<c64> = (0..3).map(|i| c64::new(i as f64, 1.0)).collect();
        let y = symmetric_product(&p, &Renumbering::new(&p).unwrap(), &vc, &x, 1).unwrap();
        // Real values on the real and imaginary parts separately.
        let re: Vec<f64> = x.iter().map(|z| z.re).collect();
        let im: Vec<f64> = x.iter().map(|z| z.im).collect();
        let (yr, yi) = (
            symmetric_product(&p, &Renumbering::new(&p).unwrap(), &v, &re, 1).unwrap(),
            symmetric_product(&p, &Renumbering::new(&p).unwrap(), &v, &im, 1).unwrap(),
        );
        for i in 0..3 {
            let want = c64::new(yr[i], yi[i]) * c64::new(1.0, -0.5);
            assert!((y[i] - want).norm() < 1e-14);
        }
    }

    #[test]
    fn sizes_that_do_not_match_are_refused() {
        let (p, v) = pattern();
        assert!(
            symmetric_product(&p, &Renumbering::new(&p).unwrap(), &v[..6], &[0.0; 3], 1).is_err()
        );
        assert!(symmetric_product(&p, &Renumbering::new(&p).unwrap(), &v, &[0.0; 4], 1).is_err());
        let other = Pattern {
            n: 2,
            col_ptr: vec![0, 1, 2],
            row_idx: vec![0, 1],
        };
        let wrong = Renumbering::new(&other).unwrap();
        assert!(symmetric_product(&p, &wrong, &v, &[0.0; 3], 1).is_err());
    }
}
