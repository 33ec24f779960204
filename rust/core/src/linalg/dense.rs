//! Dense kernels of the reduced evaluation: the complex system matrix
//! `Z_r = Σ_t c_t A_t` from real reduced operators (stiffness, mass, the
//! boundary masses of the loaded patches) and complex coefficients, real
//! times complex products, and the bilinear forms of the gradients.
//!
//! In numpy each term costs two passes with temporaries and the interleaving
//! into a complex array a third; at r = 400 that took longer than half the
//! LU. Here every output entry is written once, from one read of each term.

use std::mem::MaybeUninit;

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
            combine_into(chunk, matrices, coefficients, k * CHUNK);
        });
    // SAFETY: the chunks cover the whole capacity and each was initialized.
    unsafe { out.set_len(len) };
    out
}

/// `out[i] = Σ_t coefficients[t] · matrices[t][offset + i]` for every `i` of
/// `out`, which may be uninitialized: the first term writes each entry, the
/// others add to it. Returns `out`, now initialized. The one loop behind
/// [`complex_combination`] and the assembly of a dense `LDLᵀ`
/// ([`crate::rom::dense_ldlt`]), which runs it on the lower part of each column.
///
/// # Panics
/// If `coefficients` is empty or shorter than `matrices`, or a matrix ends
/// before `offset + out.len()`.
pub fn combine_into<'a>(
    out: &'a mut [MaybeUninit<Complex64>],
    matrices: &[&[f64]],
    coefficients: &[Complex64],
    offset: usize,
) -> &'a mut [Complex64] {
    let range = offset..offset + out.len();
    let (first, c0) = (&matrices[0][range.clone()], coefficients[0]);
    for (o, &v) in out.iter_mut().zip(first) {
        o.write(Complex64::new(c0.re * v, c0.im * v));
    }
    // SAFETY: every entry of `out` was written just above (`first` is as long).
    let out = unsafe { &mut *(out as *mut [_] as *mut [Complex64]) };
    for (m, &c) in matrices.iter().zip(coefficients).skip(1) {
        for (o, &v) in out.iter_mut().zip(&m[range.clone()]) {
            o.re += c.re * v;
            o.im += c.im * v;
        }
    }
    out
}

/// `a · x` for a real `a` (m × n) and a complex `x` (n × k), as one real
/// product with `[Re x, Im x]`: a complex product would need `a` copied to
/// complex and four times the flops.
pub fn real_times(a: MatRef<'_, f64>, x: MatRef<'_, Complex64>, par: Par) -> Mat<Complex64> {
    let k = x.ncols();
    let parts = SplitColumns::new(x);
    let mut out = Mat::<f64>::zeros(a.nrows(), 2 * k);
    matmul(out.as_mut(), Accum::Replace, a, parts.as_real(), 1.0, par);
    Mat::from_fn(a.nrows(), k, |i, j| {
        Complex64::new(out[(i, j)], out[(i, j + k)])
    })
}

/// Complex columns (n × k) held as the real matrix `[Re x, Im x]` (n × 2k),
/// column-major and contiguous: the layout of a real product with them, and
/// that in which real dot products with them run on vector registers.
pub struct SplitColumns {
    nrows: usize,
    ncols: usize,
    parts: Vec<f64>,
}

impl SplitColumns {
    pub fn new(x: MatRef<'_, Complex64>) -> Self {
        let (nrows, ncols) = (x.nrows(), x.ncols());
        let parts = (0..2 * ncols)
            .flat_map(|j| {
                (0..nrows).map(move |i| {
                    if j < ncols {
                        x[(i, j)].re
                    } else {
                        x[(i, j - ncols)].im
                    }
                })
            })
            .collect();
        SplitColumns {
            nrows,
            ncols,
            parts,
        }
    }

    pub fn ncols(&self) -> usize {
        self.ncols
    }

    /// `[Re x, Im x]`, n × 2k.
    pub fn as_real(&self) -> MatRef<'_, f64> {
        MatRef::from_column_major_slice(&self.parts, self.nrows, 2 * self.ncols)
    }

    /// Rows `from..` of column `j`: its real and imaginary parts.
    fn tail(&self, j: usize, from: usize) -> (&[f64], &[f64]) {
        let n = self.nrows;
        let (re, im) = (j * n, (self.ncols + j) * n);
        (
            &self.parts[re + from..re + n],
            &self.parts[im + from..im + n],
        )
    }

    /// Entry `i` of column `j`.
    fn at(&self, i: usize, j: usize) -> Complex64 {
        let n = self.nrows;
        Complex64::new(self.parts[j * n + i], self.parts[(self.ncols + j) * n + i])
    }
}

/// `Σ_l u_lᴴ B v_l` for a real symmetric `B`, reading its lower triangle
/// only, column by column.
///
/// Column `j` contributes `B_jj ū_j v_j + v_j Σ_{i>j} B_ij ū_i + ū_j Σ_{i>j}
/// B_ij v_i`: four real dot products over one read of the column. The
/// reduced evaluation streams each boundary mass (r² entries) once per
/// form; half of it is half the memory traffic, which is what these forms
/// cost.
///
/// # Panics
/// If the columns of `b` are not contiguous, or `b` is not square of the
/// order of `u` and `v`, or they differ in columns.
pub fn symmetric_form(b: MatRef<'_, f64>, u: &SplitColumns, v: &SplitColumns) -> Complex64 {
    let n = b.nrows();
    assert!(b.ncols() == n && u.nrows == n && v.nrows == n && u.ncols() == v.ncols());
    #[cfg(target_arch = "x86_64")]
    if std::arch::is_x86_feature_detected!("avx2") && std::arch::is_x86_feature_detected!("fma") {
        // SAFETY: the processor has the instructions the function is compiled for.
        return unsafe { symmetric_form_avx2(b, u, v) };
    }
    symmetric_form_body(b, u, v, dots4)
}

/// [`symmetric_form_body`] with its dot products on 256-bit vectors. The
/// portable build targets 128-bit ones, and the compiler kept them even in a
/// function allowed the wider ones; that took twice as long as faer's
/// product over the whole matrix (which picks its kernels when it runs):
/// 76 µs against 37 µs at order 400, and 40 µs this way.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
unsafe fn symmetric_form_avx2(b: MatRef<'_, f64>, u: &SplitColumns, v: &SplitColumns) -> Complex64 {
    symmetric_form_body(b, u, v, |a, x| unsafe { dots4_avx2(a, x) })
}

/// [`dots4`] on 256-bit vectors with fused multiply-adds, four entries per step.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
unsafe fn dots4_avx2(a: &[f64], x: [&[f64]; 4]) -> [f64; 4] {
    use std::arch::x86_64::*;
    let len = a.len();
    assert!(x.iter().all(|x| x.len() == len));
    let split = len - len % 4;
    let mut acc = [_mm256_setzero_pd(); 4];
    let mut i = 0;
    while i < split {
        // SAFETY: i + 4 <= len for a and every x (checked above).
        let av = unsafe { _mm256_loadu_pd(a.as_ptr().add(i)) };
        for (acc, x) in acc.iter_mut().zip(&x) {
            let xv = unsafe { _mm256_loadu_pd(x.as_ptr().add(i)) };
            *acc = _mm256_fmadd_pd(av, xv, *acc);
        }
        i += 4;
    }
    let mut out = [0.0; 4];
    for ((o, acc), x) in out.iter_mut().zip(&acc).zip(&x) {
        let mut lanes = [0.0; 4];
        // SAFETY: four doubles written into a four-double array.
        unsafe { _mm256_storeu_pd(lanes.as_mut_ptr(), *acc) };
        *o = lanes.iter().sum::<f64>() + (split..len).map(|i| a[i] * x[i]).sum::<f64>();
    }
    out
}

#[inline(always)]
fn symmetric_form_body(
    b: MatRef<'_, f64>,
    u: &SplitColumns,
    v: &SplitColumns,
    dots4: impl Fn(&[f64], [&[f64]; 4]) -> [f64; 4],
) -> Complex64 {
    let n = b.nrows();
    let b = b
        .try_as_col_major()
        .expect("a matrix with contiguous columns");
    let mut total = Complex64::new(0.0, 0.0);
    for j in 0..n {
        let col = b.col(j).as_slice();
        let (diag, below) = (col[j], &col[j + 1..]);
        for l in 0..u.ncols() {
            let (ur, ui) = u.tail(l, j + 1);
            let (vr, vi) = v.tail(l, j + 1);
            let [sur, sui, svr, svi] = dots4(below, [ur, ui, vr, vi]);
            let (uj, vj) = (u.at(j, l).conj(), v.at(j, l)); // ū_j, v_j
                                                            // Σ B_ij ū_i = conj(Σ B_ij u_i) for a real B.
            total +=
                uj * vj * diag + vj * Complex64::new(sur, -sui) + uj * Complex64::new(svr, svi);
        }
    }
    total
}

/// `[a·x₀, a·x₁, a·x₂, a·x₃]`, with four partial sums per product so that
/// the loop runs on vector registers (a sum in one accumulator cannot be
/// reordered by the compiler).
#[inline(always)]
fn dots4(a: &[f64], x: [&[f64]; 4]) -> [f64; 4] {
    const W: usize = 4;
    let mut acc = [[0.0f64; W]; 4];
    let [x0, x1, x2, x3] = x;
    for ((((a, x0), x1), x2), x3) in a
        .chunks_exact(W)
        .zip(x0.chunks_exact(W))
        .zip(x1.chunks_exact(W))
        .zip(x2.chunks_exact(W))
        .zip(x3.chunks_exact(W))
    {
        for k in 0..W {
            acc[0][k] += a[k] * x0[k];
            acc[1][k] += a[k] * x1[k];
            acc[2][k] += a[k] * x2[k];
            acc[3][k] += a[k] * x3[k];
        }
    }
    let split = a.len() - a.len() % W;
    let mut out = [0.0; 4];
    for ((o, acc), x) in out.iter_mut().zip(&acc).zip(&x) {
        *o = acc.iter().sum::<f64>() + (split..a.len()).map(|i| a[i] * x[i]).sum::<f64>();
    }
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

    /// A deterministic pseudo-random number in [−1, 1).
    fn noise(seed: &mut u64) -> f64 {
        *seed = seed
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        ((*seed >> 11) as f64 / (1u64 << 53) as f64) * 2.0 - 1.0
    }

    #[test]
    fn symmetric_form_equals_the_dense_form() {
        // Orders below, at and across the four-entry steps, two loads; on
        // this processor both the vector kernel and the portable one.
        for n in [1, 2, 4, 5, 7, 64, 203] {
            let mut seed = n as u64 + 7;
            let mut b = Mat::<f64>::zeros(n, n);
            for j in 0..n {
                for i in j..n {
                    let v = noise(&mut seed);
                    b[(i, j)] = v;
                    b[(j, i)] = v;
                }
            }
            let mut rand = |_, _| Complex64::new(noise(&mut seed), noise(&mut seed));
            let u = Mat::from_fn(n, 2, &mut rand);
            let v = Mat::from_fn(n, 2, &mut rand);
            let bc = Mat::from_fn(n, n, |i, j| Complex64::new(b[(i, j)], 0.0));
            let bv = &bc * &v;
            let want: Complex64 = (0..2)
                .flat_map(|l| (0..n).map(move |i| (i, l)))
                .map(|(i, l)| u[(i, l)].conj() * bv[(i, l)])
                .sum();
            // Each way is a sum of the products ū_i B_ij v_j, through dot
            // products of at most n terms, a complex product and a sum of
            // at most 3n terms: within γ_(4n+3) Σ|u||B||v| of the exact form
            // (√2 γ_2 ≤ γ_3 for the complex product), twice that apart.
            let scale: f64 = (0..2)
                .flat_map(|l| (0..n).flat_map(move |i| (0..n).map(move |j| (i, j, l))))
                .map(|(i, j, l)| u[(i, l)].norm() * b[(i, j)].abs() * v[(j, l)].norm())
                .sum();
            let k = (4 * n + 3) as f64 * f64::EPSILON;
            let bound = 2.0 * k / (1.0 - k) * scale;
            let (us, vs) = (SplitColumns::new(u.as_ref()), SplitColumns::new(v.as_ref()));
            let got = symmetric_form(b.as_ref(), &us, &vs);
            let portable = symmetric_form_body(b.as_ref(), &us, &vs, dots4);
            for (what, got) in [("dispatched", got), ("portable", portable)] {
                let err = (got - want).norm();
                assert!(err <= bound, "n = {n}, {what}: {err:e} > {bound:e}");
            }
        }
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
