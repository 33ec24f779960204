//! Products of an operator on the shared pattern with a block of vectors.
//!
//! Every volume and boundary operator lives on one symmetric pattern, stored
//! as CSC with both triangles, so column `i` of the storage is also row `i`:
//! `y[i, :] = Σ_k A[k] · x[row_idx[k], :]` needs no scatter and the rows can
//! be computed in parallel. The blocks are row-major (`x[i * k + j]`), so
//! the inner loop runs over the contiguous columns of one row.

use std::ops::{AddAssign, Mul};

use rayon::prelude::*;

use crate::assemble::Pattern;
use crate::error::{CreError, Result};

/// Rows per parallel task: enough work to hide rayon's scheduling.
const ROWS_PER_TASK: usize = 512;

/// Widest block multiplied in one pass; wider blocks go through contiguous
/// panels of this many columns. On the 59k-dof cabin, 200 real columns took
/// 476 ms in one pass and 171 ms in panels of 64 (48: 173 ms, 16: 221 ms):
/// past about a hundred columns the rows of `x` that one row of `A` reads no
/// longer stay in cache. Strided panels of the original block were slower
/// still; the copy into a contiguous panel is what pays (measured).
const PANEL: usize = 64;

/// `y = A x` for `A` given by its values on `pattern` (symmetric) and `x`
/// of `k` columns, both row-major `n × k`.
pub fn symmetric_product<T>(pattern: &Pattern, values: &[T], x: &[T], k: usize) -> Result<Vec<T>>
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
    if k <= PANEL {
        return Ok(product_block(pattern, values, x, k));
    }
    let mut y = vec![T::default(); n * k];
    let mut xp = vec![T::default(); n * PANEL];
    for c0 in (0..k).step_by(PANEL) {
        let w = PANEL.min(k - c0);
        for i in 0..n {
            xp[i * w..(i + 1) * w].copy_from_slice(&x[i * k + c0..i * k + c0 + w]);
        }
        let yp = product_block(pattern, values, &xp[..n * w], w);
        for i in 0..n {
            y[i * k + c0..i * k + c0 + w].copy_from_slice(&yp[i * w..(i + 1) * w]);
        }
    }
    Ok(y)
}

/// `A x` for a contiguous row-major block of `k` columns, rows in parallel.
fn product_block<T>(pattern: &Pattern, values: &[T], x: &[T], k: usize) -> Vec<T>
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
            // Each row is summed in scratch and written once: `+=` straight
            // into fresh zeroed memory reads each page before writing it, a
            // copy-on-write fault and a TLB shootdown per page (26 columns
            // at 59k dofs: 60 ms, against 12 ms for 13).
            let mut sum = vec![T::default(); k];
            for (local, yi) in rows.chunks_mut(k).enumerate() {
                let i = first + local;
                sum.fill(T::default());
                for p in pattern.col_ptr[i]..pattern.col_ptr[i + 1] {
                    let a = values[p];
                    let j = pattern.row_idx[p];
                    for (out, &xv) in sum.iter_mut().zip(&x[j * k..(j + 1) * k]) {
                        *out += a * xv;
                    }
                }
                yi.copy_from_slice(&sum);
            }
        });
    y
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
        let y = symmetric_product(&p, &v, &x, k).unwrap();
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
        let y = symmetric_product(&p, &vc, &x, 1).unwrap();
        // Real values on the real and imaginary parts separately.
        let re: Vec<f64> = x.iter().map(|z| z.re).collect();
        let im: Vec<f64> = x.iter().map(|z| z.im).collect();
        let (yr, yi) = (
            symmetric_product(&p, &v, &re, 1).unwrap(),
            symmetric_product(&p, &v, &im, 1).unwrap(),
        );
        for i in 0..3 {
            let want = c64::new(yr[i], yi[i]) * c64::new(1.0, -0.5);
            assert!((y[i] - want).norm() < 1e-14);
        }
    }

    #[test]
    fn sizes_that_do_not_match_are_refused() {
        let (p, v) = pattern();
        assert!(symmetric_product(&p, &v[..6], &[0.0; 3], 1).is_err());
        assert!(symmetric_product(&p, &v, &[0.0; 4], 1).is_err());
    }
}
