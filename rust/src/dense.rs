//! Dense kernels of the reduced evaluation: the complex system matrix
//! `Z_r = Σ_t c_t A_t` from real reduced operators (stiffness, mass, the
//! boundary masses of the loaded patches) and complex coefficients.
//!
//! In numpy each term costs two passes with temporaries and the interleaving
//! into a complex array a third; at r = 400 that took longer than half the
//! LU. Here every output entry is written once, from one read of each term.

use faer::linalg::matmul::matmul;
use faer::{Accum, Mat, MatRef, Par};
use num_complex::Complex64;
use rayon::prelude::*;

/// Entries per parallel task: below this a second thread costs more than it
/// saves (a task is a few hundred microseconds of streaming at this size).
const CHUNK: usize = 1 << 15;

/// `out[i] = Σ_t coefficients[t] · matrices[t][i]`, element by element.
///
/// # Panics
/// If the matrices and coefficients differ in number or the matrices in
/// length (the caller checks shapes first).
pub fn complex_combination(matrices: &[&[f64]], coefficients: &[Complex64]) -> Vec<Complex64> {
    assert_eq!(matrices.len(), coefficients.len());
    let len = matrices.first().map_or(0, |m| m.len());
    assert!(matrices.iter().all(|m| m.len() == len));
    // Not zero-filled: a zeroed allocation of this size is fresh pages from
    // the kernel, one fault per page on the first write (a third of the time).
    let mut out: Vec<Complex64> = Vec::with_capacity(len);
    out.spare_capacity_mut()
        .par_chunks_mut(CHUNK)
        .enumerate()
        .for_each(|(k, chunk)| {
            let (lo, n) = (k * CHUNK, chunk.len());
            let (first, c0) = (&matrices[0][lo..lo + n], coefficients[0]);
            for (o, &v) in chunk.iter_mut().zip(first) {
                o.write(Complex64::new(c0.re * v, c0.im * v));
            }
            // SAFETY: every entry of the chunk was written just above.
            let chunk = unsafe { &mut *(chunk as *mut [_] as *mut [Complex64]) };
            for (m, &c) in matrices.iter().zip(coefficients).skip(1) {
                for (o, &v) in chunk.iter_mut().zip(&m[lo..lo + n]) {
                    o.re += c.re * v;
                    o.im += c.im * v;
                }
            }
        });
    // SAFETY: the chunks cover the whole capacity and each was initialized.
    unsafe { out.set_len(len) };
    out
}

/// `a · x` for a real `a` (m × n) and a complex `x` (n × k), as one real
/// product with `[Re x, Im x]`: a complex product would need `a` copied to
/// complex and four times the flops.
pub fn real_times(a: MatRef<'_, f64>, x: MatRef<'_, Complex64>, par: Par) -> Mat<Complex64> {
    let k = x.ncols();
    let parts = Mat::from_fn(x.nrows(), 2 * k, |i, j| {
        if j < k {
            x[(i, j)].re
        } else {
            x[(i, j - k)].im
        }
    });
    let mut out = Mat::<f64>::zeros(a.nrows(), 2 * k);
    matmul(out.as_mut(), Accum::Replace, a, parts.as_ref(), 1.0, par);
    Mat::from_fn(a.nrows(), k, |i, j| {
        Complex64::new(out[(i, j)], out[(i, j + k)])
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn combination_equals_the_sum_of_scaled_terms() {
        let n = 3 * CHUNK + 17; // several tasks and a ragged last one
        let a: Vec<f64> = (0..n).map(|i| (i as f64 * 0.37).sin()).collect();
        let b: Vec<f64> = (0..n).map(|i| (i as f64 * 0.11).cos()).collect();
        let (ca, cb) = (Complex64::new(2.0, -0.5), Complex64::new(-1.25, 3.0));
        let out = complex_combination(&[&a, &b], &[ca, cb]);
        for i in 0..n {
            let want = ca * a[i] + cb * b[i];
            assert!((out[i] - want).norm() <= 4.0 * f64::EPSILON * (ca.norm() + cb.norm()));
        }
        assert!(complex_combination(&[], &[]).is_empty());
    }

    #[test]
    fn real_times_equals_the_complex_product() {
        let a = Mat::from_fn(5, 4, |i, j| (i as f64 * 0.7 + j as f64 * 1.3).sin());
        let x = Mat::from_fn(4, 3, |i, j| {
            Complex64::new((i + j) as f64 - 2.5, (i * j) as f64 * 0.5)
        });
        let ac = Mat::from_fn(5, 4, |i, j| Complex64::new(a[(i, j)], 0.0));
        let want = &ac * &x;
        let got = real_times(a.as_ref(), x.as_ref(), Par::Seq);
        // Both are dot products of length 4 (real times complex: each part a
        // real dot product; the complex product adds zero terms exactly), so
        // each is within γ_4 Σ|a||x| of the exact value: twice that apart.
        let gamma = 4.0 * f64::EPSILON / (1.0 - 4.0 * f64::EPSILON);
        for i in 0..5 {
            for j in 0..3 {
                let scale: f64 = (0..4).map(|k| a[(i, k)].abs() * x[(k, j)].norm()).sum();
                assert!((got[(i, j)] - want[(i, j)]).norm() <= 2.0 * gamma * scale);
            }
        }
    }
}
