"""Reduced and full-order CRE agree to the certified tolerance over a band."""

import numpy as np
import pytest
import scipy.sparse as sp
from helpers.reduced_cases import band_case, true_errors
from scipy.optimize import minimize

from cre.update import OperatingPoint, Stage1Options, certify, enrich, stage1, verify
from cre.update.certificate import E2_TOLERANCE

TOL_E2, TOL_P = 0.01, 1e-3
EPS = np.finfo(float).eps


@pytest.fixture(scope="module", params=["cabin_2d", "box"])
def enriched(request):
    band = (50.0, 400.0) if request.param == "cabin_2d" else (60.0, 300.0)
    case = band_case(request.param, band=band, n_loads=2)
    out = enrich(case.reduced, OperatingPoint(case.freqs, case.measured, case.start))
    return case, out


def test_enrichment_meets_the_tolerance(enriched):
    case, out = enriched
    assert out.converged and out.certificate.holds(TOL_E2, TOL_P)
    e2_err, p_err = true_errors(case, case.start)
    assert e2_err.max() < TOL_E2
    assert p_err.max() < TOL_P  # the CRE field P = Z⁻¹(F + B_L Λ) at the sensors
    # A case where the tolerance is not trivially met by the initial basis.
    assert out.history[0].e2_error > TOL_E2 or out.history[0].pressure_error > TOL_P


def test_certificate_bounds_the_true_error_within_2x():
    case = band_case("cabin_2d", band=(50.0, 400.0), n_freqs=9)
    cert = certify(case.reduced, OperatingPoint(case.freqs, case.measured, case.start))
    e2_err, _ = true_errors(case, case.start)
    assert e2_err.max() > TOL_E2  # the initial basis is not yet good enough
    assert np.all(cert.e2_error >= 0.5 * e2_err)
    # and not uselessly pessimistic
    assert np.all(cert.e2_error <= 2.0 * e2_err + 1e-8)
    assert np.all(cert.forward_residual > 0) and np.all(cert.adjoint_residual > 0)


def test_certificate_away_from_the_enrichment_state(enriched):
    """At other parameters the estimate still tracks the true error."""
    case, _ = enriched
    other = {k: v * (0.6 + 0.3j) for k, v in case.truth.items()}
    cert = certify(case.reduced, OperatingPoint(case.freqs, case.measured, other))
    e2_err, _ = true_errors(case, other)
    big = e2_err > 1e-9
    assert np.all(cert.e2_error[big] >= 0.5 * e2_err[big])


def test_verify_reports_the_weakest_frequencies(enriched):
    case, out = enriched
    v = verify(case.reduced, OperatingPoint(case.freqs, case.measured, case.start), n=1)
    assert len(v.freqs) == 2  # at least two, whatever is asked
    weakest = case.freqs[out.certificate.weakest(2)]
    assert set(v.freqs) == set(weakest)
    assert np.all(v.e2_error < TOL_E2)
    assert np.allclose(v.e2_estimate, v.e2_error, rtol=1.0, atol=1e-9)
    assert "| f (Hz) |" in v.table()


#: Stage 1 run well below the changes these tests compare. From two starts 3 %
#: apart, the full-order minimizers of the 2D cabin agree to 2.0e-7 in the
#: admittances and 3.2e-8 in their uncertainties with these options (8.3e-7
#: and 1.3e-7 with the defaults): 30 times below the smallest uncertainty
#: change checked (1e-6), so the floor is at most 3 % of it.
TIGHT = {"ftol": 1e-15, "gtol": 1e-12, "maxiter": 500}


def _stage1(functional, f, meas, x0):
    """Stage 1 at one frequency in normalized units ρc·a, with the CRE gradient."""
    scale = 1 / (1.204 * 343.2)

    def fun(x):
        adm = {"roof": scale * (x[0] + 1j * x[1]), "floor": scale * (x[2] + 1j * x[3])}
        res = functional.evaluate(f, meas, adm)
        g = np.concatenate([res.grad_material["roof"], res.grad_material["floor"]]) * scale
        return res.total, g

    bounds = [(0, None), (None, None)] * 2
    out = minimize(fun, x0, jac=True, method="L-BFGS-B", bounds=bounds, options=TIGHT)
    return out.x


def test_admittance_shift_estimates_the_stage1_error_within_2x():
    """At a stage-1 result on a basis that is not yet enriched, the certificate's
    admittance shift is the full-order minimizer minus the reduced one, within
    a factor 2 (measured: within 8 % wherever the error exceeds the optimizer's
    1e-7 floor)."""
    case = band_case("cabin_2d", band=(50.0, 400.0), n_freqs=9)
    rc = 1.204 * 343.2
    x0 = np.array(
        [
            rc * case.start["roof"].real,
            rc * case.start["roof"].imag,
            rc * case.start["floor"].real,
            rc * case.start["floor"].imag,
        ]
    )
    checked = 0
    for i in (2, 4, 6, 8):
        f, meas = case.freqs[i], case.measured[i]
        xf, xr = _stage1(case.full, f, meas, x0), _stage1(case.reduced, f, meas, x0)
        a_full = np.array([xf[0] + 1j * xf[1], xf[2] + 1j * xf[3]]) / rc
        a_red = np.array([xr[0] + 1j * xr[1], xr[2] + 1j * xr[3]]) / rc
        cert = certify(
            case.reduced, OperatingPoint([f], meas[None], {"roof": a_red[0], "floor": a_red[1]})
        )
        true, est = a_full - a_red, cert.admittance_shift[0]
        big = np.abs(true) > 1e-5 * np.abs(a_full)
        assert np.all(np.abs(est[big] - true[big]) <= 0.5 * np.abs(true[big]))
        checked += big.sum()
    assert checked >= 6


def test_uncertainty_shift_estimates_the_change_of_the_stage1_uncertainties_within_2x():
    """At every frequency's stage-1 result on a basis that is not yet enriched, the
    change of the stage-1 uncertainties (stage 2's weights) that completing the
    basis causes is estimated within a factor 2 for the material whose
    uncertainty moves most (measured: 0.64–1.31 of the truth, for changes from
    1.2e-6 to 3.2e-2 of the value). The other material's can be worse where its
    change is several times smaller (268.8 Hz: the roof's moved 2.4e-4 against
    the floor's 1.2e-3, and its real part came out -2.2 times the truth) and at
    the band's top edge (400 Hz, admittances 1.4 % off, the floor's at 0.36)."""
    case = band_case("cabin_2d", band=(50.0, 400.0), n_freqs=9)
    tight = Stage1Options(gtol=TIGHT["gtol"], ftol=TIGHT["ftol"], max_iterations=TIGHT["maxiter"])
    for i, f in enumerate(case.freqs):
        meas = case.measured[i][None]
        start = OperatingPoint([f], meas, case.start)
        full = stage1(case.full, start, options=tight).points[0]
        red = stage1(case.reduced, start, options=tight).points[0]
        cert = certify(case.reduced, start.with_admittance(red.admittance))
        materials = list(case.reduced.materials)
        true = np.array([full.uncertainty[m] - red.uncertainty[m] for m in materials])
        rel = np.abs(true) / np.array([abs(full.uncertainty[m]) for m in materials])
        k = int(np.argmax(rel))
        assert rel[k] > 1e-6  # 30 times the optimizer's floor (TIGHT)
        est = cert.uncertainty_shift[0, k]
        assert 0.5 <= est.real / true[k].real <= 2.0 and 0.5 <= est.imag / true[k].imag <= 2.0, f


def test_admittance_shift_is_nan_for_a_material_without_admittance():
    # A rigid material has no boundary term in Z: the shifts, coupled through
    # the Hessian, cannot be estimated, and say so instead of giving numbers.
    case = band_case("cabin_2d", band=(50.0, 400.0), n_freqs=3)
    state = {"roof": 0.0, "floor": case.start["floor"]}
    cert = certify(case.reduced, OperatingPoint(case.freqs, case.measured, state))
    shift = cert.admittance_shift
    assert shift.shape == (3, 2) and np.all(np.isnan(shift))
    assert cert.uncertainty_shift.shape == (3, 2) and np.all(np.isnan(cert.uncertainty_shift))


def test_stage1_parameters_match_the_full_model(enriched):
    case, _ = enriched
    rc = 1.204 * 343.2
    x0 = np.array(
        [
            rc * case.start["roof"].real,
            rc * case.start["roof"].imag,
            rc * case.start["floor"].real,
            rc * case.start["floor"].imag,
        ]
    )
    for i in (2, 9):
        f, meas = case.freqs[i], case.measured[i]
        xf = _stage1(case.full, f, meas, x0)
        xr = _stage1(case.reduced, f, meas, x0)
        assert np.linalg.norm(xr - xf) <= 1e-3 * np.linalg.norm(xf)


def test_certified_stage1_holds_at_its_own_result():
    from cre.update import certified_stage1

    # Nearly rigid walls at the start: a basis certified there is not
    # certified at the absorbing walls stage 1 finds, so it must be enriched
    # at the result and stage 1 run again.
    case = band_case("cabin_2d", n_freqs=6)
    far = {k: v * 0.05 for k, v in case.truth.items()}
    point = OperatingPoint(case.freqs, case.measured, far)
    assert enrich(case.reduced, point).converged
    r_start = case.reduced.basis.size
    result, rounds = certified_stage1(case.reduced, point)
    # Enriched at the first result, and not certified again at that state.
    assert len(rounds) >= 2 and not rounds[0].converged and rounds[0].rounds == 1
    assert rounds[0].history[0].enriched_at
    assert case.reduced.basis.size > r_start
    assert rounds[-1].rounds == 1 and rounds[-1].converged
    found = {p.frequency: p.admittance for p in result.points}
    for i, f in enumerate(case.freqs):
        a = found[float(f)]
        e_red = case.reduced.evaluate(f, case.measured[i], a).total
        e_full = case.full.evaluate(f, case.measured[i], a).total
        assert e_red == pytest.approx(e_full, rel=E2_TOLERANCE)  # what was certified


def test_residual_directions_solve_the_full_order_residual_of_every_field():
    """The enrichment directions are (K − σM₀)⁻¹ [Re R, Im R] for every load's forward
    field and every sensor's adjoint field, R built here from the full-order Z."""
    from cre.reduced.pathc import solve_path_c
    from cre.update.certificate import residual_directions

    case = band_case("cabin_2d", band=(50.0, 400.0), n_freqs=3)
    fn, model, f = case.reduced, case.model, float(case.freqs[1])
    adm = case.start
    got = residual_directions(fn, OperatingPoint([f], case.measured[1:2], adm))[f]
    n_loads, n_sensors = fn.n_loads, fn.sensor_matrix.shape[0]
    assert got.shape == (model.n_dofs, 2 * (n_loads + n_sensors))

    a = fn.admittance_vector(adm, {})
    rho, c, omega = model.fluid.density, model.fluid.sound_speed, 2 * np.pi * f
    out = solve_path_c(
        fn.operators,
        f,
        a,
        c,
        rho,
        np.ones(n_loads),
        fn.checked_measured(f, case.measured[1]),
        fn.beta,
        fn.weights,
    )
    v = fn.basis.vectors
    fields = v @ np.hstack([out.x0, out.g_plain])
    z = model.system_matrix(f, {p: adm[m] for m, ps in fn.materials.items() for p in ps})
    rhs = np.hstack([(1j * omega * rho) * fn.full_unit_loads, fn.sensor_matrix.T.toarray()])
    resid = z @ fields - rhs
    want = np.hstack([resid.real, resid.imag])
    shifted = model.stiffness() - fn.basis.solver.sigma * model.unit_mass()
    # Two roundings separate the core's residual from this one: the products with Z
    # (at most one rounding per stored entry of a row, on the magnitudes) and the
    # shifted solve, a stable Cholesky solve whose residual (about 1e-13 of the
    # right-hand side) the core's check holds to its tolerance of 1e-8.
    nnz_row = int(np.diff(sp.csr_matrix(z).indptr).max())
    rounding = nnz_row * EPS * (abs(z) @ np.abs(fields) + np.abs(rhs))
    bound = np.linalg.norm(np.hstack([rounding, rounding]), axis=0) + 1e-8 * np.linalg.norm(
        want, axis=0
    )
    assert np.all(np.linalg.norm(shifted @ got - want, axis=0) <= bound)
