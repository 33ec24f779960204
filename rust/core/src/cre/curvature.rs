//! The exact Hessian of `e²` in the material admittances, from the factor of
//! path (C).
//!
//! The gradient of §5 is `∂e²/∂(Re a_m, Im a_m) = −2ωρ (Im s_m, Re s_m)` with
//! `s_m = Σ_l Λ_lᴴ B_m P_l` at the optimal fields. Differentiating it along a
//! change `δa_m` (1 for the real part, `j` for the imaginary one), with
//! `δZ = jωρ δa_m B_m`, needs the fields' sensitivities, and every one of them
//! is a solve with the factor already made:
//!
//! - `δP₀ = −δa Z⁻¹E P₀` and `δG = −conj(δa) Z⁻ᴴEᴴG` with `E = jωρ B_m`
//!   (holomorphic in `δa`: one set of solves per material serves both parts);
//! - `δd = −Π δP₀`, `δA = β(δGᴴB_L G + Gᴴ B_L δG)`, `δy = A⁻¹(δd − δA y)`;
//! - `δΛ = β(δG y + G δy)` and `δP = Z⁻¹(B_L δΛ) − δa Z⁻¹E P` (from
//!   `Z P = F + B_L Λ`);
//! - `δs_n = Σ_l δΛ_lᴴ B_n P_l + (B_n Λ_l)ᴴ δP_l`.
//!
//! So `2M` directions cost `M(2 n_loads + n_sensors) + 2M n_loads` solves and
//! no factorization, where central differences of the gradient cost `4M`
//! evaluations, each with its own factorization.

use faer::{c64, Col, Mat};

use super::{column, CreProblem};
use crate::error::Result;
use crate::linalg::solve::{Factor, Op};

/// What path (C) has computed at the optimum, borrowed for the Hessian.
pub struct PathCFields<'a> {
    pub factor: &'a Factor<'a>,
    /// `G = Z⁻ᴴ Πᵀ`, `n × n_sensors`.
    pub g: &'a Mat<c64>,
    /// `B_L G`.
    pub bg: &'a Mat<c64>,
    /// `(W⁻¹ + βS)⁻¹`.
    pub a_inv: &'a Mat<c64>,
    /// `P₀ = Z⁻¹ F`, `n × n_loads`.
    pub p0: &'a Mat<c64>,
    /// `y_l = (W⁻¹ + βS)⁻¹ d_l` per load case.
    pub y: &'a [Col<c64>],
    /// The optimal `Λ` and `P`, `n × n_loads`.
    pub lam: &'a Mat<c64>,
    pub p: &'a Mat<c64>,
}

/// `Σ_{m ∈ group} B_m x`.
fn apply_group(pb: &CreProblem, group: &[usize], x: &[c64]) -> Vec<c64> {
    let mut out = vec![c64::new(0.0, 0.0); x.len()];
    for &m in group {
        pb.ops.boundary_mass[m].mul_add(x, &mut out);
    }
    out
}

fn dot_conj(a: &[c64], b: &[c64]) -> c64 {
    a.iter().zip(b).map(|(x, y)| x.conj() * y).sum()
}

/// The Hessian of `Σ_l e²_l` in `(Re a_0, Im a_0, Re a_1, …)`, one admittance
/// per group of patches (a material), row-major `2M × 2M`.
pub fn hessian(pb: &CreProblem, st: &PathCFields, groups: &[Vec<usize>]) -> Result<Vec<f64>> {
    let f = pb.frequency;
    let (n, ns, nl, nm) = (st.g.nrows(), st.g.ncols(), pb.n_loads(), groups.len());
    let wr = pb.omega() * pb.medium.density;
    let j = c64::new(0.0, 1.0);
    let e1 = j * wr;

    // The holomorphic sensitivities: Z⁻¹E P₀ and Z⁻¹E P (plain), Z⁻ᴴEᴴG
    // (adjoint), one batched solve each; B_n P and B_n Λ for the last step.
    let mut plain = Mat::<c64>::zeros(n, nm * 2 * nl);
    let mut adj = Mat::<c64>::zeros(n, nm * ns);
    let (mut bp, mut blam) = (Vec::new(), Vec::new());
    for (m, group) in groups.iter().enumerate() {
        for l in 0..nl {
            let b0 = apply_group(pb, group, &column(st.p0, l));
            let b1 = apply_group(pb, group, &column(st.p, l));
            for i in 0..n {
                plain[(i, 2 * nl * m + l)] = e1 * b0[i];
                plain[(i, 2 * nl * m + nl + l)] = e1 * b1[i];
            }
            bp.push(b1);
            blam.push(apply_group(pb, group, &column(st.lam, l)));
        }
        for s in 0..ns {
            let b = apply_group(pb, group, &column(st.g, s));
            for i in 0..n {
                adj[(i, ns * m + s)] = e1.conj() * b[i];
            }
        }
    }
    st.factor.solve_in_place(Op::Plain, plain.as_mut(), f)?;
    st.factor.solve_in_place(Op::Adjoint, adj.as_mut(), f)?;

    // δΛ for every real direction k = 2m + part and load l, and B_L δΛ.
    let (g, bg) = (st.g, st.bg);
    let mut dlam = Mat::<c64>::zeros(n, 2 * nm * nl);
    let mut rhs = Mat::<c64>::zeros(n, 2 * nm * nl);
    for m in 0..nm {
        let ug = adj.subcols(ns * m, ns);
        let t = ug.adjoint() * bg;
        for part in 0..2 {
            let da = if part == 0 { c64::new(1.0, 0.0) } else { j };
            let d_a = Mat::from_fn(ns, ns, |r, s| {
                (t[(r, s)] * da + t[(s, r)].conj() * da.conj()) * c64::new(-pb.beta, 0.0)
            });
            for l in 0..nl {
                let pu0 = pb.sensors.apply(plain.col(2 * nl * m + l));
                let d_y = &d_a * &st.y[l];
                let rhs_y = Col::from_fn(ns, |s| da * pu0[s] - d_y[s]);
                let dy = st.a_inv * &rhs_y;
                let y_conj = Col::from_fn(ns, |s| st.y[l][s] * da.conj());
                let (g_dy, ug_y) = (g * &dy, ug * &y_conj);
                let dl: Vec<c64> = (0..n)
                    .map(|i| (g_dy[i] - ug_y[i]) * c64::new(pb.beta, 0.0))
                    .collect();
                let col = (2 * m + part) * nl + l;
                let mut out = vec![c64::new(0.0, 0.0); n];
                pb.apply_less_reliable(&dl, &mut out);
                for i in 0..n {
                    dlam[(i, col)] = dl[i];
                    rhs[(i, col)] = out[i];
                }
            }
        }
    }
    st.factor.solve_in_place(Op::Plain, rhs.as_mut(), f)?;

    let size = 2 * nm;
    let mut h = vec![0.0; size * size];
    for m in 0..nm {
        for part in 0..2 {
            let da = if part == 0 { c64::new(1.0, 0.0) } else { j };
            let k = 2 * m + part;
            let mut ds = vec![c64::new(0.0, 0.0); nm];
            for l in 0..nl {
                let col = k * nl + l;
                let dl = column(&dlam, col);
                let dp: Vec<c64> = (0..n)
                    .map(|i| rhs[(i, col)] - da * plain[(i, 2 * nl * m + nl + l)])
                    .collect();
                for (q, dsq) in ds.iter_mut().enumerate() {
                    *dsq += dot_conj(&dl, &bp[q * nl + l]) + dot_conj(&blam[q * nl + l], &dp);
                }
            }
            for (q, dsq) in ds.iter().enumerate() {
                h[(2 * q) * size + k] = -2.0 * wr * dsq.im;
                h[(2 * q + 1) * size + k] = -2.0 * wr * dsq.re;
            }
        }
    }
    Ok(h)
}
