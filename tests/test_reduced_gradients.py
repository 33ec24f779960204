"""Gradients of the reduced e²: exact for the reduced functional (central finite
differences) and close to the full-order gradients once the basis is certified."""

import numpy as np
import pytest
from helpers.reduced_cases import band_case

from cre.update import OperatingPoint, enrich

LOADS = [{"x0": 1.0}, {"y1": 0.5j}]
MATS = {"roof": ["z1"], "floor": ["z0"]}


@pytest.fixture(scope="module")
def case():
    c = band_case("box", band=(60.0, 300.0), n_freqs=8, n_loads=2)
    enrich(c.reduced, OperatingPoint(c.freqs, c.measured, c.start))
    return c


def _fd(fun, h):
    return (fun(h) - fun(-h)) / (2 * h)


@pytest.mark.parametrize("i", [1, 6])
def test_gradients_match_finite_differences_of_the_reduced_e2(case, i):
    f, meas, rf = case.freqs[i], case.measured[i], case.reduced
    gain = np.array([1.0, 0.9 + 0.1j])
    c0 = 343.2 * (1 + 0.004j)
    base = rf.evaluate(f, meas, case.start, sound_speed=c0, load_gain=gain)

    def e2(adm=case.start, c=c0, g=gain):
        return rf.evaluate(f, meas, adm, sound_speed=c, load_gain=g).total

    for name in ("roof", "floor"):
        a = case.start[name]
        for k, unit in enumerate((1.0, 1j)):
            h = 1e-5 * abs(a)
            fd = _fd(lambda t, u=unit, n=name, a=a: e2({**case.start, n: a + t * u}), h)
            assert fd == pytest.approx(base.grad_material[name][k], rel=1e-6)
    for k, unit in enumerate((1.0, 1j)):
        fd = _fd(lambda t, u=unit: e2(c=c0 + t * u), 1e-4)
        assert fd == pytest.approx(base.grad_sound_speed[k], rel=1e-6)
    for load in range(2):
        for k, unit in enumerate((1.0, 1j)):

            def at(t, u=unit, ld=load):
                g = gain.copy()
                g[ld] *= 1 + t * u
                return e2(g=g)

            assert _fd(at, 1e-6) == pytest.approx(base.grad_load[load, k], rel=1e-6)
    # The patch gradient at zero admittance (diagnosis) for a rigid wall in the basis.
    x0 = rf.evaluate(f, meas, case.start, fixed={"x1": 0.0})
    h = 1e-7
    fd = _fd(
        lambda t: (
            rf.evaluate(f, meas, case.start, fixed={"x1": t + 1e-3}).total
            - rf.evaluate(f, meas, case.start, fixed={"x1": 1e-3}).total
        ),
        h,
    )
    assert np.isfinite(x0.grad_patch["x1"]).all()
    assert fd == pytest.approx(
        rf.evaluate(f, meas, case.start, fixed={"x1": 1e-3}).grad_patch["x1"][0], rel=1e-5
    )


def test_a_material_on_two_patches_has_the_gradient_of_its_one_admittance(case):
    # The gradient of a material on several patches comes from one product with
    # the sum of their boundary masses; it is the derivative of e² for the one
    # admittance they share, and the sum of the patch gradients.
    from cre.reduced import ReducedCreFunctional

    rf = case.reduced
    walls = ReducedCreFunctional(
        case.model, rf.sensors, LOADS, {"walls": ["z1", "x1"]}, basis=rf.basis
    )
    f, meas = case.freqs[3], case.measured[3]
    a = case.start["roof"]
    base = walls.evaluate(f, meas, {"walls": a})
    # A central difference errs by c h² (truncation) while h is large against
    # rounding: then D(2h) − D(h) ≈ 3 c h², so |D(h) − ∂e²| ≤ |D(2h) − D(h)|
    # bounds its error with a factor 3 to spare. At h = 1e-4 |a| the rounding
    # of e² (about 1e-14 relative here) moves D(h) by ~1e-9 of the gradient,
    # a hundredth of that bound (measured: truncation 2e-7 and 5e-9 relative).
    h = 1e-4 * abs(a)
    for k, unit in enumerate((1.0, 1j)):

        def e2(t, u=unit):
            return walls.evaluate(f, meas, {"walls": a + t * u}).total

        d1, d2 = _fd(e2, h), _fd(e2, 2 * h)
        assert abs(d1 - base.grad_material["walls"][k]) <= abs(d2 - d1)
    by_patch = base.grad_patch["z1"] + base.grad_patch["x1"]
    # Both are 2ωρ Σ_l λ_lᴴ (B_z1 + B_x1) x_l rounded along other paths: the
    # sum of the two masses (1 rounding), the real products (dot products of
    # length r), the complex products with λ (2), the sum over the r × n_loads
    # entries and the factor 2ωρ (2); the sum of the patch gradients adds one.
    # Each is within γ_n of the moduli of the products, n = r(1 + n_loads) + 5,
    # so their difference within twice that.
    lam, x = np.abs(base.grad_patch._lam), np.abs(base.grad_patch._x)
    b = rf.basis.boundary_mass_r
    moduli = np.sum(lam * ((np.abs(b["z1"]) + np.abs(b["x1"])) @ x))
    r, n_loads = lam.shape
    n = r * (1 + n_loads) + 5
    eps = np.finfo(float).eps
    scale = 2 * (2 * np.pi * f) * case.model.fluid.density * moduli
    tol = 2 * (n * eps / (1 - n * eps)) * scale
    assert np.all(np.abs(base.grad_material["walls"] - by_patch) <= tol)


def test_gradients_agree_with_the_full_order_path(case):
    """e² within 1% gives gradients close to the full-order ones (same tolerance scale)."""
    for i in (0, 3, 7):
        f, meas = case.freqs[i], case.measured[i]
        full = case.full.evaluate(f, meas, case.start)
        red = case.reduced.evaluate(f, meas, case.start)
        gf = np.concatenate([full.grad_material[k] for k in ("roof", "floor")])
        gr = np.concatenate([red.grad_material[k] for k in ("roof", "floor")])
        assert np.linalg.norm(gr - gf) <= 0.01 * np.linalg.norm(gf)
        gc = np.abs(full.grad_sound_speed).max()
        assert red.grad_sound_speed == pytest.approx(full.grad_sound_speed, abs=0.01 * gc)
        assert np.isnan(red.noise_floor) == np.isnan(full.noise_floor)
        # With noise levels given, the floors agree.
        kw = dict(sigma=0.3, basis=case.reduced.basis)
        noisy = type(case.reduced)(case.model, case.full.sensors, LOADS, MATS, **kw)
        noisy_full = type(case.full)(case.model, case.full.sensors, LOADS, MATS, sigma=0.3)
        floor = noisy.evaluate(f, meas, case.start).noise_floor
        floor_full = noisy_full.evaluate(f, meas, case.start).noise_floor
        assert floor == pytest.approx(floor_full, rel=0.01)


def test_fields_and_densities_integrate_to_the_wall_part(case):
    f, meas = case.freqs[4], case.measured[4]
    red = case.reduced.evaluate(f, meas, case.start, fields=True, densities=True)
    assert red.pressure.shape == (case.model.n_dofs, 2)
    total = sum((d * case.model.facet_areas(p)).sum() for p, d in red.facet_density.items())
    assert total == pytest.approx(red.wall_part.sum(), rel=1e-10)
