"""Properties of the CRE that follow from its definition."""

import numpy as np
import scipy.optimize as so
from helpers.cre_cases import RHO_C, make_case

from cre.fem.forward import frequency_response
from cre.fem.geometry import rectangle
from cre.fem.model import AcousticModel
from cre.functional import CreFunctional


def test_zero_at_the_truth():
    for spec in (dict(dim=2, order=2, n_materials=3, n_loads=2), dict(dim=3, order=1)):
        case = make_case(**spec)
        res = case.functional.evaluate(case.frequency, case.measured, case.truth)
        scale = np.linalg.norm(case.measured) ** 2
        assert res.total < 1e-20 * scale
        assert (
            case.functional.evaluate(case.frequency, case.measured, case.start).total > 1e-3 * scale
        )


def test_small_beta_limit_is_weighted_least_squares():
    """As β → 0, e²/β → dᴴ W d with d the misfit of the plain forward model."""
    case = make_case(dim=2, order=1, n_materials=1)
    f = case.functional
    model = f.model
    patches = f.materials["m0"]
    h = frequency_response(
        model, [case.frequency], f.sensors, [{"x0": 1.0}], {patches[0]: case.start["m0"]}
    ).values[0]
    sigma = np.linspace(0.5, 2.0, f.n_sensors)
    d = case.measured - h
    lsq = float(np.sum(np.abs(d) ** 2 / sigma**2))
    ratios = []
    for r in (1e-4, 1e-6, 1e-8):
        g = CreFunctional(model, f.sensors, [{"x0": 1.0}], f.materials, sigma=sigma, r=r)
        ratios.append(g.evaluate(case.frequency, case.measured, case.start).total / g.beta)
    errors = np.abs(np.array(ratios) - lsq) / lsq
    assert errors[-1] < 1e-6
    assert errors[0] > errors[1] > errors[2]  # converges, first order in β


def test_noise_floor_is_the_expected_value_under_noise():
    """Monte Carlo: the mean of e² with noise of covariance W⁻¹ at the truth."""
    case = make_case(dim=2, order=1, n_materials=2, n_sensors=5)
    f = case.functional
    sigma = 0.02 * np.abs(case.measured[0])
    g = CreFunctional(f.model, f.sensors, [{"x0": 1.0}], f.materials, sigma=sigma)
    rng = np.random.default_rng(3)
    samples = []
    for _ in range(400):
        noise = sigma * (rng.standard_normal(5) + 1j * rng.standard_normal(5)) / np.sqrt(2)
        samples.append(g.evaluate(case.frequency, case.measured + noise, case.truth).total)
    floor = g.evaluate(case.frequency, case.measured, case.truth).noise_floor
    # 400 samples of a sum of ≤ 5 scaled χ² terms: standard error below 5 %.
    assert abs(np.mean(samples) / floor - 1) < 0.15
    assert floor <= g.beta * 5


def test_stage_one_minimum_is_the_true_admittance():
    """One absorbing patch, measurements at every node: minimizing e² over
    (Re a, Im a) from a biased start recovers the admittance."""
    model = AcousticModel(rectangle(lx=1.0, ly=0.4, mesh_size=0.1), order=1)
    nodes = model.dof_coordinates
    a_true = 1 / (RHO_C * (1.5 - 2.5j))
    measured = frequency_response(model, [230.0], nodes, {"x0": 1.0}, {"x1": a_true}).values[0]
    f = CreFunctional(model, nodes, {"x0": 1.0}, {"wall": ["x1"]})

    def fun(x):
        a = (x[0] + 1j * x[1]) / RHO_C
        res = f.evaluate(230.0, measured, {"wall": a})
        return res.total, res.grad_material["wall"] / RHO_C

    x0 = np.array([(a_true * RHO_C).real * 1.4, (a_true * RHO_C).imag * 0.6])
    sol = so.minimize(
        fun,
        x0,
        jac=True,
        method="L-BFGS-B",
        bounds=[(0, None), (None, None)],
        options={"ftol": 1e-15, "gtol": 1e-12},
    )
    found = (sol.x[0] + 1j * sol.x[1]) / RHO_C
    assert abs(found - a_true) / abs(a_true) < 1e-5


def test_facet_densities_integrate_to_the_wall_part():
    """Σ_f η_f |f| over the less reliable patches is Λᴴ B_L Λ, summed over loads."""
    case = make_case(dim=3, order=2, n_materials=2, n_loads=2)
    f = case.functional
    res = f.evaluate(case.frequency, case.measured, case.start, densities=True)
    assert set(res.facet_density) == {"x1", "y0"}
    total = 0.0
    for patch, eta in res.facet_density.items():
        areas = f.model.facet_areas(patch)
        assert np.all(eta >= 0)
        total += float(np.sum(eta * areas))
    assert abs(total - res.wall_part.sum()) < 1e-10 * res.wall_part.sum()
