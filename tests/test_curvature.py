"""The exact Hessian of e² in the materials' admittances, on the full-order
path (C) of the core and on the reduced model, against central differences
of the exact gradient; and the stage-1 uncertainty that is built from it."""

import numpy as np
import pytest
from helpers.cre_cases import RHO_C, make_case
from helpers.reduced_cases import band_case

from cre.functional import CreFunctional
from cre.reduced import ReducedCreFunctional
from cre.update import OperatingPoint, Stage1Options, stage1


def _difference(fn, f, meas, adm, h_rel, **kw):
    """Central differences of the gradient, one column per (Re a, Im a) of each material."""
    names = list(fn.materials)
    cols = []
    for name in names:
        a, h = adm[name], h_rel * abs(adm[name])
        for unit in (1.0, 1j):
            up = fn.evaluate(f, meas, {**adm, name: a + h * unit}, **kw).grad_material
            down = fn.evaluate(f, meas, {**adm, name: a - h * unit}, **kw).grad_material
            cols.append(np.concatenate([(up[n] - down[n]) / (2 * h) for n in names]))
    return np.array(cols).T


def _check_against_differences(fn, f, meas, adm, **kw):
    hess = fn.evaluate(f, meas, adm, hessian=True, **kw).hessian
    assert hess.shape == (2 * len(fn.materials),) * 2
    # A central difference errs by c h² while h is large against rounding, so
    # D(2h) − D(h) ≈ 3 c h² and |D(h) − H| ≤ |D(2h) − D(h)| with a factor 3
    # to spare, column by column. At h = 1e-3 |a| the truncation is ~1e-7 of
    # the Hessian and the rounding of the gradient (~1e-13 of it, divided by
    # h) ~1e-10: a thousandth of the bound. A missing term of the
    # derivative is of the order of the Hessian itself.
    d1 = _difference(fn, f, meas, adm, 1e-3, **kw)
    d2 = _difference(fn, f, meas, adm, 2e-3, **kw)
    err = np.abs(d1 - hess).max(axis=0)
    bound = np.abs(d2 - d1).max(axis=0)
    assert np.all(err <= bound), (err, bound)
    assert np.all(bound <= 1e-5 * np.abs(hess).max(axis=0))  # the bound is tight
    # Symmetric though never symmetrized: both entries are within the bound
    # of the one true second derivative.
    assert np.abs(hess - hess.T).max() <= 2 * bound.max()
    return hess


def test_full_order_hessian_matches_differences_with_two_loads_and_a_lossy_fluid():
    case = make_case(dim=2, order=2, n_materials=2, n_loads=2, n_sensors=10)
    fn, f = case.functional, case.frequency
    _check_against_differences(fn, f, case.measured, case.start, sound_speed=343.2 * (1 + 0.01j))


def test_full_order_hessian_of_a_material_on_two_patches_with_noise_levels_and_a_fixed_wall():
    case = make_case(dim=2, order=2, n_materials=3, n_loads=1, n_sensors=10)
    base = case.functional
    fn = CreFunctional(
        base.model,
        base.sensors,
        {"x0": 1.0},
        {"walls": ["x1", "y0"], "top": ["y1"]},
        sigma=0.05,
        less_reliable="all",
    )
    adm = {"walls": case.start["m0"], "top": case.start["m2"]}
    fixed = {"x0": 1 / (RHO_C * (5 - 1j))}
    _check_against_differences(fn, case.frequency, case.measured, adm, fixed=fixed)


@pytest.fixture(scope="module")
def box():
    return band_case("box", band=(60.0, 300.0), n_freqs=8, n_loads=2)


def test_reduced_hessian_matches_differences_and_the_full_order_one(box):
    i = 3
    f, meas, rf = box.freqs[i], box.measured[i], box.reduced
    hess = _check_against_differences(rf, f, meas, box.start)
    # The basis is not certified here, so the two models differ; but both
    # Hessians are of one e² to the basis' accuracy (measured ~1e-5 apart).
    full = box.full.evaluate(f, meas, box.start, hessian=True).hessian
    assert np.abs(hess - full).max() <= 1e-2 * np.abs(full).max()


def test_reduced_hessian_of_a_material_on_two_patches(box):
    rf = box.reduced
    walls = ReducedCreFunctional(
        box.model,
        rf.sensors,
        [{"x0": 1.0}, {"y1": 0.5j}],
        {"walls": ["z1", "x1"], "floor": ["z0"]},
        basis=rf.basis,
    )
    adm = {"walls": box.start["roof"], "floor": box.start["floor"]}
    _check_against_differences(walls, box.freqs[5], box.measured[5], adm)


def test_the_hessian_is_refused_off_path_c():
    case = make_case(dim=2, order=1, n_materials=1)
    with pytest.raises(ValueError, match="path 'C' only"):
        case.functional.evaluate(case.frequency, case.measured, case.start, path="B", hessian=True)


def test_stage1_uncertainty_is_that_of_the_exact_curvature():
    case = make_case(dim=2, order=2, n_materials=2, n_sensors=10, frequency=150.0)
    base = case.functional
    sigma = 2e-3
    fn = CreFunctional(base.model, base.sensors, {"x0": 1.0}, base.materials, sigma=sigma)
    rng = np.random.default_rng(3)
    meas = case.measured + sigma * (rng.standard_normal(10) + 1j * rng.standard_normal(10))
    res = stage1(fn, OperatingPoint([case.frequency], meas[None], case.start))
    point = res.points[0]
    # With W = 1/σ² the covariance is β H⁻¹ (in a); its inversion in ρc·a
    # units by stage 1 and here differ by rounding, κ(H) ε per entry.
    hess = fn.evaluate(case.frequency, meas, point.admittance, hessian=True).hessian
    cov = fn.beta * np.linalg.inv(0.5 * (hess + hess.T))
    expected = np.sqrt(np.diag(cov))
    got = np.ravel([[point.uncertainty[m].real, point.uncertainty[m].imag] for m in fn.materials])
    kappa = np.linalg.cond(hess)
    assert np.all(np.abs(got - expected) <= 16 * kappa * np.finfo(float).eps * expected)
    # No evaluation beyond the optimizer's (central differences took four per material).
    plain = stage1(
        fn,
        OperatingPoint([case.frequency], meas[None], case.start),
        options=Stage1Options(uncertainty=False),
    ).points[0]
    assert point.evaluations == plain.evaluations
    assert all(np.isnan(complex(u).real) for u in plain.uncertainty.values())
