//! `Z = L D Lᵀ` of the dense complex-symmetric reduced system, assembled
//! from its real operators, with a bound on its backward error.
//!
//! `Z_r = K_r − k²M_r + jωρ Σ a_m B_{m,r}` is complex symmetric, so half of
//! it and half of an LU's flops suffice. There is no pivoting: the factor
//! reports the growth `max_i (|L||D||Lᵀ|)_ii / max |Z|`, which bounds the
//! entries of `|L||D||Lᵀ|` (Cauchy–Schwarz puts the largest on the diagonal)
//! and so the backward error `|ΔZ| ≤ γ (|Z| + |L||D||Lᵀ|)` of a solve. The
//! caller compares it with what a pivoted LU guarantees and falls back to
//! the LU when it is larger.

use std::mem::MaybeUninit;
use std::sync::{Arc, Mutex};

use faer::linalg::triangular_solve::{
    solve_unit_lower_triangular_in_place, solve_unit_upper_triangular_in_place,
};
use faer::{c64, MatMut, MatRef, Par};
use rayon::prelude::*;

use crate::linalg::dense::combine_into;
use crate::linalg::ldlt::dense::{factor_dense, factor_look_ahead};
use crate::linalg::threads;

/// Order from which the factorization uses the core's threads (the
/// look-ahead kernel) when it has more than one: below it a second thread
/// saves nothing. On this 2-core machine, one and two threads alternating
/// (medians of 90): equal at 150 and 200, 1.16× faster at 300, 1.5× at
/// 400, 1.6× at 600 and 1.75× at 1000.
pub const THREADED_FROM: usize = 256;

/// Order from which the columns of a solve are shared between two threads:
/// the halves are independent, so a second thread pays where it does not in
/// the factorization (9 columns at order 400: minima 0.50–0.71 ms against
/// 0.66–0.99 ms on one thread, three alternating runs).
pub const SOLVE_THREADED_FROM: usize = 320;

/// The factors of one dense complex-symmetric matrix of order `n`.
pub struct DenseLdlt {
    n: usize,
    /// Column-major: `D` on the diagonal, `L` (unit) strictly below; above
    /// the diagonal whatever the buffer held before (never read).
    ld: Vec<c64>,
    /// `1 / D`: the solves multiply by it (a complex division per entry of
    /// the right-hand sides cost more than the rest of the scaling).
    inv_pivots: Vec<c64>,
    growth: f64,
    /// Where the buffer `ld` goes back when the factor is dropped.
    spare: Option<Arc<SpareBuffers>>,
}

impl DenseLdlt {
    /// Factorizes `Σ_t c_t A_t` for real symmetric `A_t` of order `n`
    /// (row- or column-major alike, only their lower triangles are read).
    /// `None` if a pivot is zero or not finite. The factor's storage is
    /// taken from `spare` and given back to it when the factor is dropped;
    /// without, it is allocated and freed.
    ///
    /// # Panics
    /// If the matrices and coefficients differ in number or a matrix is not
    /// `n × n` (the caller checks shapes first).
    pub fn factor(
        matrices: &[&[f64]],
        coefficients: &[c64],
        n: usize,
        spare: Option<&Arc<SpareBuffers>>,
    ) -> Option<Self> {
        assert_eq!(matrices.len(), coefficients.len());
        assert!(matrices.iter().all(|m| m.len() == n * n));
        let spare = spare.cloned();
        let take = |spare: &Option<Arc<SpareBuffers>>| match spare {
            Some(s) => s.take(n * n),
            None => vec![c64::new(0.0, 0.0); n * n],
        };
        if Self::threaded(n) {
            // Inside the pool: every fork from outside it would hand its job
            // to a worker and wait (a join took 30–60 µs instead of ~20).
            rayon::scope(|_| Self::factor_in(take(&spare), matrices, coefficients, true, spare))
        } else {
            Self::factor_in(take(&spare), matrices, coefficients, false, spare)
        }
    }

    /// [`Self::factor`] in `ld` (n² entries, whatever they hold).
    fn factor_in(
        mut ld: Vec<c64>,
        matrices: &[&[f64]],
        coefficients: &[c64],
        threaded: bool,
        spare: Option<Arc<SpareBuffers>>,
    ) -> Option<Self> {
        let n = ld.len().isqrt();
        let z_max = assemble_lower(&mut ld, matrices, coefficients, n);
        let mut d = vec![c64::new(0.0, 0.0); n];
        let z = MatMut::from_column_major_slice_mut(&mut ld, n, n);
        let factored = if threaded {
            factor_look_ahead(z, &mut d)
        } else {
            factor_dense(z, &mut d, Par::Seq)
        };
        if factored.is_err() {
            if let Some(s) = spare {
                s.give(ld);
            }
            return None;
        }
        let growth = growth(&ld, &d, n) / z_max;
        let inv_pivots = d.iter().map(|&dk| c64::new(1.0, 0.0) / dk).collect();
        Some(DenseLdlt {
            n,
            ld,
            inv_pivots,
            growth,
            spare,
        })
    }

    fn threaded(n: usize) -> bool {
        n >= THREADED_FROM && threads::is_parallel()
    }

    pub fn n(&self) -> usize {
        self.n
    }

    /// `max_i (|L||D||Lᵀ|)_ii / max_ij |Z_ij|`: 1 for a diagonal matrix, and
    /// the factor's backward error is at most about `(1 + growth)` times
    /// `n ε max |Z|` per entry.
    pub fn growth(&self) -> f64 {
        self.growth
    }

    /// Solves `Z x = b` in place for every column of `rhs` (n × k).
    pub fn solve_in_place(&self, mut rhs: MatMut<'_, c64>) {
        // The columns are independent: halves of them go to two threads.
        // faer's threaded triangular solves were slower up to n = 1000 with
        // the few right-hand sides of an evaluation (measured with 1, 9, 25).
        let k = rhs.ncols();
        if k > 1 && self.n >= SOLVE_THREADED_FROM && threads::is_parallel() {
            let (left, right) = rhs.as_mut().split_at_col_mut(k / 2);
            // In the pool (a no-op when called from it): see `factor`.
            rayon::scope(|_| rayon::join(|| self.solve_block(left), || self.solve_block(right)));
        } else {
            self.solve_block(rhs);
        }
    }

    /// `L D Lᵀ x = b` for the columns of `rhs` on one thread.
    fn solve_block(&self, mut rhs: MatMut<'_, c64>) {
        let n = self.n;
        let par = Par::Seq;
        let l = MatRef::from_column_major_slice(&self.ld, n, n);
        solve_unit_lower_triangular_in_place(l, rhs.as_mut(), par);
        for j in 0..rhs.ncols() {
            for (i, &inv) in self.inv_pivots.iter().enumerate() {
                rhs[(i, j)] *= inv;
            }
        }
        solve_unit_upper_triangular_in_place(l.transpose(), rhs, par);
    }
}

/// The lower triangle of `Σ_t c_t A_t` column by column into `out` (above
/// the diagonal is left as it was); returns the largest modulus of its
/// entries. For symmetric `A_t` the lower part of
/// column `j` is the contiguous run `A_t[j·n + j .. j·n + n]` in either order.
fn assemble_lower(out: &mut [c64], matrices: &[&[f64]], coefficients: &[c64], n: usize) -> f64 {
    let z_max = out
        .par_chunks_mut(n.max(1))
        .enumerate()
        .with_min_len(16)
        .map(|(j, col)| {
            // SAFETY: `combine_into` writes every entry it is given and never
            // an uninitialized value, so the column stays initialized.
            let col = unsafe { &mut *(&mut col[j..] as *mut [c64] as *mut [MaybeUninit<c64>]) };
            let col = combine_into(col, matrices, coefficients, j * n + j);
            col.iter().map(|v| v.norm_sqr()).fold(0.0, f64::max)
        })
        .reduce(|| 0.0, f64::max);
    z_max.sqrt()
}

/// The buffers of dropped factors, for the next factorization of the same
/// order. The assembly then writes the lower triangle alone into memory the
/// process already holds, where a fresh buffer is either new pages from the
/// kernel (a fault per page on the first write) or a pass of zeros first.
/// Paired blocks of evaluations at r = 400 ran 6 % faster back to back, 2 %
/// with other dense work between the blocks. Nothing reads
/// above the diagonal, so what earlier factors left there does not matter.
///
/// Owned by what factorizes many systems of one order (the operators of one
/// reduced basis) and shared with its factors, which give their buffer back
/// when dropped. Not one per thread: a threaded factorization takes its
/// buffer on a worker of the pool, and the factor is dropped on whichever
/// thread held it last.
#[derive(Default)]
pub struct SpareBuffers {
    kept: Mutex<Vec<Vec<c64>>>,
}

impl SpareBuffers {
    /// Buffers kept: a fit holds one factor at a time, and an enrichment
    /// that grows the basis leaves a buffer of each old order behind.
    const KEPT: usize = 2;

    fn lock(&self) -> std::sync::MutexGuard<'_, Vec<Vec<c64>>> {
        self.kept.lock().unwrap_or_else(|e| e.into_inner())
    }

    /// A buffer of `len` entries, reused if one was given back.
    fn take(&self, len: usize) -> Vec<c64> {
        let mut kept = self.lock();
        match kept.iter().position(|b| b.len() == len) {
            Some(k) => kept.swap_remove(k),
            None => vec![c64::new(0.0, 0.0); len],
        }
    }

    /// Keeps `buf` for a later [`Self::take`], dropping the oldest beyond [`Self::KEPT`].
    fn give(&self, buf: Vec<c64>) {
        let mut kept = self.lock();
        if kept.len() >= Self::KEPT {
            kept.remove(0);
        }
        kept.push(buf);
    }
}

impl Drop for DenseLdlt {
    fn drop(&mut self) {
        if let Some(spare) = &self.spare {
            spare.give(std::mem::take(&mut self.ld));
        }
    }
}

/// `max_i (|d_i| + Σ_{k<i} |l_ik|² |d_k|)`, the largest diagonal entry of
/// `|L||D||Lᵀ|` (also its largest entry).
fn growth(ld: &[c64], d: &[c64], n: usize) -> f64 {
    let mut s: Vec<f64> = d.iter().map(|v| v.norm()).collect();
    for k in 0..n {
        let dk = d[k].norm();
        for (s, l) in s[k + 1..].iter_mut().zip(&ld[k * n + k + 1..(k + 1) * n]) {
            *s += l.norm_sqr() * dk;
        }
    }
    s.into_iter().fold(0.0, f64::max)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::linalg::ldlt::dense::factor_look_ahead;
    use faer::Mat;

    /// A deterministic pseudo-random number in [−1, 1).
    fn noise(seed: &mut u64) -> f64 {
        *seed = seed
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        ((*seed >> 11) as f64 / (1u64 << 53) as f64) * 2.0 - 1.0
    }

    /// Real symmetric terms of a reduced system, row-major: an indefinite
    /// diagonal (as `K − k²M` between modes) with a dense coupling, and two
    /// dense boundary terms; and their complex coefficients.
    fn terms(n: usize) -> (Vec<Vec<f64>>, Vec<c64>) {
        let mut seed = n as u64;
        let mut sym = |diag: bool| {
            let mut a = vec![0.0; n * n];
            for i in 0..n {
                for j in 0..=i {
                    let mut v = 0.3 * noise(&mut seed);
                    if diag && i == j {
                        v += if i % 3 == 0 { -4.0 } else { 4.0 } + i as f64 * 0.01;
                    }
                    a[i * n + j] = v;
                    a[j * n + i] = v;
                }
            }
            a
        };
        let m = vec![sym(true), sym(false), sym(false)];
        let c = vec![c64::new(1.0, 0.0), c64::new(0.0, 0.4), c64::new(-0.2, 0.3)];
        (m, c)
    }

    fn dense(m: &[Vec<f64>], c: &[c64], n: usize) -> Mat<c64> {
        Mat::from_fn(n, n, |i, j| {
            m.iter().zip(c).map(|(a, &c)| c * a[i * n + j]).sum()
        })
    }

    #[test]
    fn solves_meet_the_backward_error_bound_of_the_factor() {
        // Orders below, at and across the unblocked width, above the
        // threaded threshold, and with trailing updates split between
        // threads (at 400: 100 columns over 300 rows).
        for n in [1, 5, 32, 33, 70, THREADED_FROM + 10, 400] {
            let (m, c) = terms(n);
            let slices: Vec<&[f64]> = m.iter().map(|v| v.as_slice()).collect();
            let f = DenseLdlt::factor(&slices, &c, n, None).expect("nonzero pivots");
            let z = dense(&m, &c, n);
            let mut seed = 99;
            let b = Mat::from_fn(n, 3, |_, _| c64::new(noise(&mut seed), noise(&mut seed)));
            let mut x = b.clone();
            f.solve_in_place(x.as_mut());
            // |b − Z x̂| ≤ γ (|Z| + |L||D||Lᵀ|) |x̂| row by row, with the
            // entries of |L||D||Lᵀ| at most `growth · max |Z|` and γ = 3nε.
            let z_max = (0..n)
                .flat_map(|i| (0..n).map(move |j| (i, j)))
                .map(|(i, j)| z[(i, j)].norm())
                .fold(0.0, f64::max);
            let gamma = 3.0 * n as f64 * f64::EPSILON;
            let r = &b - &z * &x;
            for k in 0..3 {
                let x_sum: f64 = (0..n).map(|i| x[(i, k)].norm()).sum();
                let bound = gamma * z_max * (1.0 + f.growth()) * x_sum;
                for i in 0..n {
                    assert!(
                        r[(i, k)].norm() <= bound,
                        "n = {n}: residual {} > {bound}",
                        r[(i, k)].norm()
                    );
                }
            }
        }
    }

    /// The lower triangle of `Σ c_t A_t`, column-major, zeros above.
    fn lower(m: &[Vec<f64>], c: &[c64], n: usize) -> Vec<c64> {
        let z = dense(m, c, n);
        (0..n * n)
            .map(|k| {
                let (i, j) = (k % n, k / n);
                if i >= j {
                    z[(i, j)]
                } else {
                    c64::new(0.0, 0.0)
                }
            })
            .collect()
    }

    #[test]
    fn look_ahead_factors_meet_the_ldlt_backward_error_bound() {
        // Orders within one panel, at and across its edge, several panels
        // and a ragged last one. Whatever the order of its operations, an
        // LDLᵀ computed in floating point satisfies |Z − L̂D̂L̂ᵀ| ≤ γ_n |L̂||D̂||L̂ᵀ|
        // entry by entry, with γ_n = nε/(1 − nε) for real arithmetic; in complex
        // arithmetic √2 γ_(n+2), which 2nε/(1 − 2nε) covers from n = 5 (n = 1
        // is exact: d = z).
        for n in [1, 47, 48, 49, 97, 150, 301] {
            let (m, c) = terms(n);
            let mut ld = lower(&m, &c, n);
            let mut d = vec![c64::new(0.0, 0.0); n];
            rayon::scope(|_| {
                factor_look_ahead(MatMut::from_column_major_slice_mut(&mut ld, n, n), &mut d)
            })
            .expect("nonzero pivots");
            let l = Mat::from_fn(n, n, |i, j| match i.cmp(&j) {
                std::cmp::Ordering::Greater => ld[j * n + i],
                std::cmp::Ordering::Equal => c64::new(1.0, 0.0),
                std::cmp::Ordering::Less => c64::new(0.0, 0.0),
            });
            let ldl = Mat::from_fn(n, n, |i, j| {
                (0..=i.min(j))
                    .map(|k| l[(i, k)] * d[k] * l[(j, k)])
                    .sum::<c64>()
            });
            let abs = Mat::from_fn(n, n, |i, j| {
                (0..=i.min(j))
                    .map(|k| l[(i, k)].norm() * d[k].norm() * l[(j, k)].norm())
                    .sum::<f64>()
            });
            let z = dense(&m, &c, n);
            let gamma = 2.0 * n as f64 * f64::EPSILON / (1.0 - 2.0 * n as f64 * f64::EPSILON);
            for j in 0..n {
                for i in j..n {
                    let err = (z[(i, j)] - ldl[(i, j)]).norm();
                    assert!(
                        err <= gamma * abs[(i, j)],
                        "n = {n}, ({i}, {j}): {err:e} > {:e}",
                        gamma * abs[(i, j)]
                    );
                }
            }
        }
    }

    #[test]
    fn look_ahead_reports_a_zero_pivot_in_a_later_panel() {
        // A diagonal matrix with a zero at 60 (the second panel): no other
        // pivot is zero, so the factorization must stop exactly there.
        let n = 130;
        let mut ld = vec![c64::new(0.0, 0.0); n * n];
        for i in 0..n {
            ld[i * n + i] = c64::new(if i == 60 { 0.0 } else { 1.0 + i as f64 }, 0.5);
        }
        ld[60 * n + 60] = c64::new(0.0, 0.0);
        let mut d = vec![c64::new(0.0, 0.0); n];
        let got = rayon::scope(|_| {
            factor_look_ahead(MatMut::from_column_major_slice_mut(&mut ld, n, n), &mut d)
        });
        assert_eq!(got, Err(60));
    }

    #[test]
    fn a_dropped_factor_gives_its_buffer_back_to_its_own_spares() {
        let n = 40;
        let (m, c) = terms(n);
        let slices: Vec<&[f64]> = m.iter().map(|v| v.as_slice()).collect();
        let (spare, other) = (Arc::default(), Arc::<SpareBuffers>::default());
        let f = DenseLdlt::factor(&slices, &c, n, Some(&spare)).expect("nonzero pivots");
        let first = f.ld.as_ptr();
        drop(f);
        assert_eq!(spare.lock().len(), 1);
        assert!(other.lock().is_empty());
        let again = DenseLdlt::factor(&slices, &c, n, Some(&spare)).expect("nonzero pivots");
        assert_eq!(again.ld.as_ptr(), first, "the spare buffer was not reused");
        assert!(spare.lock().is_empty());
        let fresh = DenseLdlt::factor(&slices, &c, n, Some(&other)).expect("nonzero pivots");
        assert_ne!(fresh.ld.as_ptr(), first);
    }

    #[test]
    fn what_a_reused_buffer_holds_does_not_reach_the_factor() {
        // Buffers of huge values and of NaNs against one of zeros, on one
        // thread and on two: the solves and the growth agree to the bit.
        for n in [70, THREADED_FROM + 10] {
            let (m, c) = terms(n);
            let slices: Vec<&[f64]> = m.iter().map(|v| v.as_slice()).collect();
            let b = Mat::from_fn(n, 2, |i, j| c64::new(i as f64 + 1.0, j as f64 - 0.5));
            for threaded in [false, true] {
                let factor = |fill: f64| {
                    let buffer = vec![c64::new(fill, fill); n * n];
                    let f =
                        rayon::scope(|_| DenseLdlt::factor_in(buffer, &slices, &c, threaded, None));
                    let f = f.expect("nonzero pivots");
                    let mut x = b.clone();
                    f.solve_in_place(x.as_mut());
                    (x, f.growth())
                };
                let zeros = factor(0.0);
                for fill in [1e30, f64::NAN] {
                    assert!(
                        zeros == factor(fill),
                        "n = {n}, threaded: {threaded}, {fill}"
                    );
                }
            }
        }
    }

    #[test]
    fn growth_is_one_for_a_diagonal_matrix() {
        let n = 40;
        let diag: Vec<f64> = (0..n)
            .flat_map(|i| (0..n).map(move |j| if i == j { i as f64 - 20.5 } else { 0.0 }))
            .collect();
        let f = DenseLdlt::factor(&[&diag], &[c64::new(2.0, 1.0)], n, None).unwrap();
        assert_eq!(f.growth(), 1.0);
        let mut x = Mat::from_fn(n, 1, |_, _| c64::new(1.0, 0.0));
        f.solve_in_place(x.as_mut());
        for i in 0..n {
            assert_eq!(
                x[(i, 0)],
                c64::new(1.0, 0.0) / (c64::new(2.0, 1.0) * (i as f64 - 20.5))
            );
        }
    }

    #[test]
    fn a_matrix_that_needs_pivoting_is_refused_or_flagged() {
        // A zero first pivot: no factor.
        let swap = [0.0, 1.0, 1.0, 0.0];
        assert!(DenseLdlt::factor(&[&swap], &[c64::new(1.0, 0.0)], 2, None).is_none());
        // A tiny one: L = [1 0; 1/δ 1], D = (δ, −1/δ), so |L||D||Lᵀ| has
        // 2/δ on its diagonal against max |Z| = 1.
        let delta = 1e-10;
        let tiny = [delta, 1.0, 1.0, 0.0];
        let f = DenseLdlt::factor(&[&tiny], &[c64::new(1.0, 0.0)], 2, None).unwrap();
        assert!(
            (f.growth() - 2.0 / delta).abs() <= 1e-6 * f.growth(),
            "{}",
            f.growth()
        );
    }
}
