//! Path (C) of theory §4: everything from one LU of the forward
//! matrix `Z`. With `G = Z⁻ᴴ Πᵀ` (one adjoint field per sensor) and
//! `S = Gᴴ B_L G`, the CRE is `e² = β dᴴ (W⁻¹ + βS)⁻¹ d` with `d = P̃ − Π Z⁻¹ F`:
//! a generalized least-squares misfit of the plain forward model.

use faer::linalg::matmul::matmul;
use faer::linalg::solvers::{DenseSolveCore, Llt, Solve};
use faer::{c64, Accum, Col, Mat, MatRef, Side};

use super::curvature::{hessian, PathCFields};
use super::{column, finish, CreEvaluation, CreProblem};
use crate::error::{CreError, Result};
use crate::fem::forward::{load_vectors, system_values};
use crate::linalg::solve::{Op, SystemSolver};
use crate::linalg::threads;

pub fn evaluate(pb: &CreProblem, solver: &SystemSolver) -> Result<CreEvaluation> {
    evaluate_with_hessian(pb, solver, &[]).map(|(eval, _)| eval)
}

/// [`evaluate`], and the Hessian of `e²` in one admittance per group of
/// patches (see [`super::curvature`]; empty without groups) from the same
/// factor.
pub fn evaluate_with_hessian(
    pb: &CreProblem,
    solver: &SystemSolver,
    groups: &[Vec<usize>],
) -> Result<(CreEvaluation, Vec<f64>)> {
    pb.validate()?;
    let (f, omega) = (pb.frequency, pb.omega());
    let n = pb.ops.pattern.n;
    let ns = pb.sensors.n_rows();
    let z = system_values(
        pb.ops,
        omega,
        pb.medium,
        pb.admittances,
        pb.points,
        pb.point_admittances,
    );
    let factor = solver.factor(&z, f)?;
    let loads = load_vectors(pb.ops.pattern.n, omega, pb.medium.density, pb.loads);

    // Forward fields and adjoint fields from the same factor.
    let mut p0 = loads.clone();
    factor.solve_in_place(Op::Plain, p0.as_mut(), f)?;
    let mut g = Mat::<c64>::zeros(n, ns);
    for s in 0..ns {
        for k in pb.sensors.indptr[s]..pb.sensors.indptr[s + 1] {
            g[(pb.sensors.indices[k], s)] += c64::new(pb.sensors.data[k], 0.0);
        }
    }
    factor.solve_in_place(Op::Adjoint, g.as_mut(), f)?;

    // S = Gᴴ B_L G, Hermitian positive semi-definite.
    let mut bg = Mat::<c64>::zeros(n, ns);
    for s in 0..ns {
        let gs = column(&g, s);
        let mut out = vec![c64::new(0.0, 0.0); n];
        pb.apply_less_reliable(&gs, &mut out);
        for i in 0..n {
            bg[(i, s)] = out[i];
        }
    }
    // Not faer's `*`, which forks on its global parallelism even inside
    // `threads::sequential`.
    let mut s_mat = Mat::<c64>::zeros(ns, ns);
    matmul(
        s_mat.as_mut(),
        Accum::Replace,
        g.adjoint(),
        bg.as_ref(),
        c64::new(1.0, 0.0),
        threads::parallelism(),
    );
    let SensorSystem {
        chol,
        a_inv,
        noise_floor,
    } = sensor_system(s_mat.as_ref(), pb.weights, pb.beta, f)?;

    let nl = pb.n_loads();
    let mut loads = loads;
    let mut gain = vec![c64::new(1.0, 0.0); nl];
    let mut floor_total = 0.0;
    for l in 0..nl {
        let pp = pb.sensors.apply(p0.col(l));
        let pp = Col::from_fn(ns, |i| pp[i]);
        let meas = Col::from_fn(ns, |i| pb.measured[l][i]);
        floor_total += noise_floor;
        if pb.gain_is_free(l) {
            let best = best_gain(&chol, &pp, &meas, pb.weights, pb.beta, f, l)?;
            gain[l] = best.gain;
            floor_total -= best.floor_drop;
            for i in 0..n {
                loads[(i, l)] *= best.gain;
                p0[(i, l)] *= best.gain;
            }
        }
    }
    let noise_floor = floor_total / nl as f64;
    let mut lam = Mat::<c64>::zeros(n, nl);
    let mut ys = Vec::with_capacity(nl);
    for l in 0..nl {
        let pp = pb.sensors.apply(p0.col(l));
        let d = Col::from_fn(ns, |i| pb.measured[l][i] - pp[i]);
        let y = chol.solve(&d);
        for s in 0..ns {
            let coef = y[s] * pb.beta;
            for i in 0..n {
                lam[(i, l)] += g[(i, s)] * coef;
            }
        }
        ys.push(y);
    }

    // P = Z⁻¹ (F + B_L Λ): one more solve with the same factor.
    let mut p = loads.clone();
    for l in 0..nl {
        let mut out = vec![c64::new(0.0, 0.0); n];
        pb.apply_less_reliable(&column(&lam, l), &mut out);
        for i in 0..n {
            p[(i, l)] += out[i];
        }
    }
    factor.solve_in_place(Op::Plain, p.as_mut(), f)?;
    let h = if groups.is_empty() {
        Vec::new()
    } else {
        let fields = PathCFields {
            factor: &factor,
            g: &g,
            bg: &bg,
            a_inv: &a_inv,
            p0: &p0,
            y: &ys,
            lam: &lam,
            p: &p,
        };
        hessian(pb, &fields, groups)?
    };
    let mut eval = finish(pb, p, lam, &loads);
    eval.noise_floor = noise_floor;
    eval.gain = gain;
    Ok((eval, h))
}

/// The gain of a load case that minimizes `e²`, and what it takes from the
/// noise floor.
pub(crate) struct BestGain {
    pub gain: c64,
    /// `β uᴴ W⁻¹ u / (p0ᴴ A⁻¹ p0)` with `u = A⁻¹ p0`: one complex unknown
    /// fitted to the noise removes that much of its expected `e²`.
    pub floor_drop: f64,
}

/// The load gain `g` that minimizes `e²(g) = β (P̃ − g p0)ᴴ A⁻¹ (P̃ − g p0)`,
/// `A = W⁻¹ + βS` (factorized in `chol`) and `p0` the sensor pressures of the
/// load as given: `S` does not depend on the load, so `e²` is a quadratic form
/// in `g` and its minimum is `g = p0ᴴ A⁻¹ P̃ / p0ᴴ A⁻¹ p0` exactly. The
/// gradients at that `g` are those of `min_g e²` (envelope theorem).
pub(crate) fn best_gain(
    chol: &Llt<c64>,
    p0: &Col<c64>,
    measured: &Col<c64>,
    weights: &[f64],
    beta: f64,
    frequency: f64,
    load: usize,
) -> Result<BestGain> {
    let u = chol.solve(p0);
    let dotc = |a: &Col<c64>, b: &Col<c64>| (0..a.nrows()).map(|i| a[i].conj() * b[i]).sum::<c64>();
    let den = dotc(p0, &u).re;
    if !(den.is_finite() && den > 0.0) {
        return Err(CreError::InvalidInput(format!(
            "load case {load} gives no pressure at the sensors at {frequency} Hz: its gain \
             cannot be fitted"
        )));
    }
    let gain = dotc(&u, measured) / den;
    let uwu: f64 = weights
        .iter()
        .enumerate()
        .map(|(i, w)| u[i].norm_sqr() / w)
        .sum();
    Ok(BestGain {
        gain,
        floor_drop: beta * uwu / den,
    })
}

/// `A = W⁻¹ + βS` of the sensor space, factorized: what turns the misfit
/// `d` of the plain forward model into the multiplier's sensor weights
/// `y = A⁻¹ d`, `e² = β dᴴ y`.
pub(crate) struct SensorSystem {
    /// The Cholesky factor of `A` (Hermitian positive definite).
    pub chol: Llt<c64>,
    pub a_inv: Mat<c64>,
    /// `β Σ_i (A⁻¹)_ii / w_i`: the expected `e²` of a correct model under
    /// noise of covariance `W⁻¹`.
    pub noise_floor: f64,
}

/// Factorizes `W⁻¹ + βS` for `S = Gᴴ B_L G` (ns × ns) and the diagonal of
/// `W` in `weights`; an error at `frequency` (Hz) if it is not positive
/// definite.
pub(crate) fn sensor_system(
    s_mat: MatRef<'_, c64>,
    weights: &[f64],
    beta: f64,
    frequency: f64,
) -> Result<SensorSystem> {
    let ns = weights.len();
    let a = Mat::from_fn(ns, ns, |i, j| {
        let w_inv = if i == j { 1.0 / weights[i] } else { 0.0 };
        // Symmetrize: rounding leaves S Hermitian only to ~1e-16.
        c64::new(w_inv, 0.0) + (s_mat[(i, j)] + s_mat[(j, i)].conj()) * (0.5 * beta)
    });
    let chol = a.llt(Side::Lower).map_err(|_| CreError::Singular {
        frequency,
        detail: "W⁻¹ + βS is not positive definite".into(),
    })?;
    let a_inv = chol.inverse();
    let noise_floor = beta * (0..ns).map(|i| a_inv[(i, i)].re / weights[i]).sum::<f64>();
    Ok(SensorSystem {
        chol,
        a_inv,
        noise_floor,
    })
}
