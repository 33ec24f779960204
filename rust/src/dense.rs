//! Dense kernels of the reduced evaluation: the complex system matrix
//! `Z_r = Σ_t c_t A_t` from real reduced operators (stiffness, mass, the
//! boundary masses of the loaded patches) and complex coefficients.
//!
//! In numpy each term costs two passes with temporaries and the interleaving
//! into a complex array a third; at r = 400 that took longer than half the
//! LU. Here every output entry is written once, from one read of each term.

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
}
