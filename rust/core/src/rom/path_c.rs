//! Path (C) of theory §4 on the dense operators of a reduced
//! basis, in one call: `Z_r` assembled and factorized (`LDLᵀ`), the forward
//! and adjoint fields, the sensor-space system `W⁻¹ + βS`, the multiplier,
//! the pressure, `e²` and the bilinear forms `Σ_l λ_lᴴ B x_l` of the
//! gradients.
//!
//! The algebra is that of [`crate::cre::sensor_space`] with `Z` replaced by the
//! r × r matrix `Z_r` and `Π` by `Π_r`. At r = 400 the factorization is about
//! half of an evaluation; done step by step from Python, the products and
//! small solves around it (a dozen calls into numpy, each with its
//! temporaries) cost nearly as much again. Here they run on the core's
//! threads without leaving them.
//!
//! The `LDLᵀ` has no pivoting. When a pivot vanishes or its growth exceeds
//! the caller's limit, [`solve`] returns `None` and the caller takes a
//! pivoted LU instead.

use faer::linalg::solvers::Solve;
use faer::{c64, Col, Mat, MatRef, Par};

use crate::cre::sensor_space::{best_gain, sensor_system, SensorSystem};
use crate::error::{CreError, Result};
use crate::linalg::dense::{real_times, symmetric_form, SplitColumns};
use crate::linalg::threads;
use std::sync::Arc;

use crate::rom::dense_ldlt::{DenseLdlt, SpareBuffers};

/// One reduced evaluation at one frequency.
pub struct DenseProblem<'a> {
    /// Real symmetric terms `A_t` (r × r, either storage order) of
    /// `Z_r = Σ_t c_t A_t`, and their coefficients.
    pub terms: &'a [&'a [f64]],
    pub coefficients: &'a [c64],
    /// `F_r`, r × n_loads (the loads with `jωρ`).
    pub loads: MatRef<'a, c64>,
    /// `Π_r`, n_sensors × r.
    pub sensors: MatRef<'a, f64>,
    /// `B_{L,r}`, r × r, symmetric.
    pub less_reliable: MatRef<'a, f64>,
    /// Measured pressures, n_sensors × n_loads (Pa).
    pub measured: MatRef<'a, c64>,
    /// Diagonal of `W` (1/Pa²).
    pub weights: &'a [f64],
    /// `β = r/(1 − r)`.
    pub beta: f64,
    /// Symmetric r × r matrices `B` whose forms `Σ_l λ_lᴴ B x_l` are wanted
    /// (their lower triangles are read, column by column: the columns must
    /// be contiguous).
    pub forms: &'a [MatRef<'a, f64>],
    /// Loads whose gain is fitted (see `CreProblem::free_gain`); empty: none.
    pub free_gain: &'a [bool],
    /// Largest growth of the `LDLᵀ` accepted (see `DenseLdlt::growth`).
    pub growth_limit: f64,
    /// Hz, for the messages.
    pub frequency: f64,
    /// Where the factor takes its storage and gives it back (none: allocated).
    pub spare: Option<&'a Arc<SpareBuffers>>,
}

/// What [`solve`] returns (`r × k` matrices, `k` loads or sensors).
pub struct DenseSolution {
    pub factor: DenseLdlt,
    /// `Z_r⁻¹ F_r`, the plain forward field.
    pub x0: Mat<c64>,
    /// `Z_r⁻¹ Π_rᵀ`; the adjoint fields are its conjugate `G_r`.
    pub g_plain: Mat<c64>,
    /// `B_{L,r} G_r`.
    pub blg: Mat<c64>,
    /// The lower Cholesky factor of `W⁻¹ + βS` (n_sensors × n_sensors).
    pub chol_lower: Mat<c64>,
    /// `Π_r x0`, n_sensors × n_loads.
    pub p0: Mat<c64>,
    /// `(W⁻¹ + βS)⁻¹ (P̃ − p0)`, n_sensors × n_loads.
    pub y: Mat<c64>,
    /// The multiplier `λ = β G_r y` and `B_{L,r} λ`.
    pub lam: Mat<c64>,
    pub bl_lam: Mat<c64>,
    /// The pressure `x = Z_r⁻¹ (F_r + B_{L,r} λ)`.
    pub x: Mat<c64>,
    /// `e²` per load.
    pub e2: Vec<f64>,
    pub noise_floor: f64,
    /// The factor applied to each load (its best gain if free, else 1);
    /// `x0` and `p0` are those of the loads so scaled.
    pub gain: Vec<c64>,
    /// `Σ_l λ_lᴴ B x_l` for every matrix of `DenseProblem::forms`.
    pub forms: Vec<c64>,
}

/// Path (C) on `pb`; `None` when the `LDLᵀ` of `Z_r` is refused (a zero pivot
/// or a growth above the limit), an error when `Z_r` or `W⁻¹ + βS` is
/// singular.
///
/// With more than one thread the work runs inside the thread pool: the
/// factorization and the solves split their work many times, and each split
/// from outside the pool would hand its job over and wait for a worker.
pub fn solve(pb: &DenseProblem<'_>) -> Result<Option<DenseSolution>> {
    check(pb)?;
    threads::in_pool(|| solve_on(pb, threads::parallelism()))
}

fn check(pb: &DenseProblem<'_>) -> Result<()> {
    let n = pb.loads.nrows();
    let (ns, nl) = (pb.sensors.nrows(), pb.loads.ncols());
    let bad = |what: &str, got: String| {
        Err(CreError::InvalidInput(format!(
            "the reduced problem's {what} does not match {n} basis vectors, \
             {ns} sensors and {nl} loads: got {got}"
        )))
    };
    if pb.terms.is_empty() || pb.terms.len() != pb.coefficients.len() {
        return bad(
            "terms of Z_r",
            format!(
                "{} terms, {} coefficients",
                pb.terms.len(),
                pb.coefficients.len()
            ),
        );
    }
    if let Some(t) = pb.terms.iter().find(|t| t.len() != n * n) {
        return bad("terms of Z_r", format!("a term of {} entries", t.len()));
    }
    if pb.sensors.ncols() != n {
        return bad("sensor operator", format!("{} columns", pb.sensors.ncols()));
    }
    if pb.less_reliable.nrows() != n || pb.less_reliable.ncols() != n {
        return bad("less reliable boundary mass", shape(pb.less_reliable));
    }
    if pb.measured.nrows() != ns || pb.measured.ncols() != nl {
        return bad("measured pressures", shape(pb.measured));
    }
    if pb.weights.len() != ns {
        return bad("weights", format!("{} weights", pb.weights.len()));
    }
    if let Some(b) = pb.forms.iter().find(|b| b.nrows() != n || b.ncols() != n) {
        return bad("form matrices", shape(*b));
    }
    if !pb.free_gain.is_empty() && pb.free_gain.len() != nl {
        return bad("free-gain flags", format!("{} flags", pb.free_gain.len()));
    }
    Ok(())
}

/// `rows × columns`, for the messages.
fn shape<T>(m: MatRef<'_, T>) -> String {
    format!("{} × {}", m.nrows(), m.ncols())
}

fn solve_on(pb: &DenseProblem<'_>, par: Par) -> Result<Option<DenseSolution>> {
    let n = pb.loads.nrows();
    let (ns, nl) = (pb.sensors.nrows(), pb.loads.ncols());
    let factor = match DenseLdlt::factor(pb.terms, pb.coefficients, n, pb.spare) {
        Some(f) if f.growth() <= pb.growth_limit => f,
        _ => return Ok(None),
    };
    let singular = |detail: &str| CreError::Singular {
        frequency: pb.frequency,
        detail: detail.into(),
    };

    // Forward and adjoint fields from one solve: Z_r is complex symmetric
    // and Π_r real, so Z_r⁻ᴴ Π_rᵀ = conj(Z_r⁻¹ Π_rᵀ).
    let mut sol = Mat::from_fn(n, nl + ns, |i, j| {
        if j < nl {
            pb.loads[(i, j)]
        } else {
            c64::new(pb.sensors[(j - nl, i)], 0.0)
        }
    });
    factor.solve_in_place(sol.as_mut());
    if !all_finite(sol.as_ref()) {
        return Err(singular("the reduced system gave a non-finite solution"));
    }
    let mut x0 = sol.subcols(0, nl).to_owned();
    let g_plain = sol.subcols(nl, ns).to_owned();
    let g = Mat::from_fn(n, ns, |i, j| g_plain[(i, j)].conj());
    let blg = real_times(pb.less_reliable, g.as_ref(), par);
    let s_mat = g.adjoint() * &blg;
    let SensorSystem {
        chol, noise_floor, ..
    } = sensor_system(s_mat.as_ref(), pb.weights, pb.beta, pb.frequency)?;
    let mut p0 = real_times(pb.sensors, x0.as_ref(), par);
    let mut gain = vec![c64::new(1.0, 0.0); nl];
    let mut floor_total = noise_floor * nl as f64;
    for l in (0..nl).filter(|&l| pb.free_gain.get(l).copied().unwrap_or(false)) {
        let pl = Col::from_fn(ns, |i| p0[(i, l)]);
        let ml = Col::from_fn(ns, |i| pb.measured[(i, l)]);
        let best = best_gain(&chol, &pl, &ml, pb.weights, pb.beta, pb.frequency, l)?;
        gain[l] = best.gain;
        floor_total -= best.floor_drop;
        for i in 0..n {
            x0[(i, l)] *= best.gain;
        }
        for i in 0..ns {
            p0[(i, l)] *= best.gain;
        }
    }
    let noise_floor = floor_total / nl as f64;
    let mut y = Mat::<c64>::zeros(ns, nl);
    let mut e2 = Vec::with_capacity(nl);
    for l in 0..nl {
        let d = Col::from_fn(ns, |i| pb.measured[(i, l)] - p0[(i, l)]);
        let yl = chol.solve(&d);
        e2.push(pb.beta * (0..ns).map(|i| (d[i].conj() * yl[i]).re).sum::<f64>());
        for i in 0..ns {
            y[(i, l)] = yl[i];
        }
    }
    let beta_y = Mat::from_fn(ns, nl, |i, l| y[(i, l)] * pb.beta);
    let lam = &g * &beta_y;
    let bl_lam = &blg * &beta_y; // B_L λ without another pass over B_L
    let mut x = Mat::from_fn(n, nl, |i, l| pb.loads[(i, l)] * gain[l] + bl_lam[(i, l)]);
    factor.solve_in_place(x.as_mut());
    if !all_finite(x.as_ref()) {
        return Err(singular("the reduced system gave a non-finite solution"));
    }
    let forms = bilinear_forms(pb.forms, lam.as_ref(), x.as_ref(), par);
    let l = chol.L();
    let chol_lower = Mat::from_fn(ns, ns, |i, j| l[(i, j)]);
    Ok(Some(DenseSolution {
        factor,
        x0,
        g_plain,
        blg,
        chol_lower,
        p0,
        y,
        lam,
        bl_lam,
        x,
        e2,
        noise_floor,
        gain,
        forms,
    }))
}

fn all_finite(m: MatRef<'_, c64>) -> bool {
    (0..m.ncols())
        .all(|j| (0..m.nrows()).all(|i| m[(i, j)].re.is_finite() && m[(i, j)].im.is_finite()))
}

/// `Σ_l λ_lᴴ B x_l` for each `B`, the matrices shared between two threads
/// when there are two (each form streams its `B` once, so they run side by
/// side rather than split).
///
/// Each form reads the lower triangle of its `B` once ([`symmetric_form`]):
/// at r = 400 these reads, 1.3 MB per matrix in full, come from beyond the
/// core's own caches. One real product `B x` over the whole of `B` (faer's
/// kernels) read twice as much: paired blocks of evaluations at r = 400 ran
/// 3.6 % faster this way.
fn bilinear_forms(
    matrices: &[MatRef<'_, f64>],
    lam: MatRef<'_, c64>,
    x: MatRef<'_, c64>,
    par: Par,
) -> Vec<c64> {
    let (lam, x) = (SplitColumns::new(lam), SplitColumns::new(x));
    let form = |b: &MatRef<'_, f64>| symmetric_form(*b, &lam, &x);
    if par.degree() > 1 && matrices.len() > 1 {
        let h = matrices.len() / 2;
        let (a, b) = rayon::join(
            || matrices[..h].iter().map(form).collect::<Vec<_>>(),
            || matrices[h..].iter().map(form).collect::<Vec<_>>(),
        );
        a.into_iter().chain(b).collect()
    } else {
        matrices.iter().map(form).collect()
    }
}
