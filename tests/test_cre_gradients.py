"""Every CRE gradient against central finite differences (theory §5)."""

import numpy as np
import pytest
from helpers.cre_cases import make_case

from cre.functional import CreFunctional


def central(fun, x, h):
    return (fun(x + h) - fun(x - h)) / (2 * h)


def _close(analytic, numeric):
    return abs(analytic - numeric) <= 1e-6 * max(abs(analytic), abs(numeric))


@pytest.mark.parametrize(
    "spec", [dict(dim=2, order=2, n_materials=2, n_loads=2), dict(dim=3, order=1)]
)
def test_admittance_gradient(spec):
    case = make_case(**spec)
    f, freq = case.functional, case.frequency
    base = f.evaluate(freq, case.measured, case.start)
    for m, a in case.start.items():
        h = 1e-5 * abs(a)
        for k, unit in enumerate((1.0, 1j)):

            def e2(t, m=m, unit=unit):
                return f.evaluate(
                    freq, case.measured, {**case.start, m: case.start[m] + t * unit}
                ).total

            assert _close(base.grad_material[m][k], central(e2, 0.0, h))


def test_gradient_at_a_rigid_patch_in_the_less_reliable_set():
    """∂e²/∂a_k at a_k = 0 on a rigid wall declared less reliable (theory §6)."""
    case = make_case(dim=3, order=1, n_materials=1)
    f0 = case.functional
    f = CreFunctional(
        f0.model, f0.sensors, {"x0": 1.0}, {**f0.materials, "ceiling": ["z1"]}, less_reliable="all"
    )
    base = f.evaluate(case.frequency, case.measured, {**case.start, "ceiling": 0.0})
    assert np.all(np.abs(base.grad_patch["z1"]) > 0)
    h = 1e-5 * abs(case.start["m0"])
    for k, unit in enumerate((1.0, 1j)):

        def e2(t, unit=unit):
            return f.evaluate(
                case.frequency, case.measured, {**case.start, "ceiling": t * unit}
            ).total

        assert _close(base.grad_patch["z1"][k], central(e2, 0.0, h))


def test_gradient_at_a_rigid_patch_outside_the_less_reliable_set():
    """Giving a reliable rigid wall an admittance changes Z itself."""
    case = make_case(dim=2, order=2, n_materials=1)
    f, freq = case.functional, case.frequency
    base = f.evaluate(freq, case.measured, case.start)
    h = 1e-5 * abs(case.start["m0"])
    for k, unit in enumerate((1.0, 1j)):

        def e2(t, unit=unit):
            return f.evaluate(freq, case.measured, case.start, fixed={"y1": t * unit}).total

        assert _close(base.grad_patch["y1"][k], central(e2, 0.0, h))


def test_sound_speed_gradient_complex():
    case = make_case(dim=2, order=1, n_materials=2)
    f, freq = case.functional, case.frequency
    c0 = 340.0 + 3.0j
    base = f.evaluate(freq, case.measured, case.start, sound_speed=c0)
    for k, unit in enumerate((1.0, 1j)):

        def e2(t, unit=unit):
            return f.evaluate(freq, case.measured, case.start, sound_speed=c0 + t * unit).total

        assert _close(base.grad_sound_speed[k], central(e2, 0.0, 1e-3))


def test_load_gain_gradient():
    case = make_case(dim=2, order=2, n_materials=1, n_loads=2)
    f, freq = case.functional, case.frequency
    gain = np.array([1.1 - 0.2j, 0.9 + 0.1j])
    base = f.evaluate(freq, case.measured, case.start, load_gain=gain)
    for load in range(2):
        for k, unit in enumerate((1.0, 1j)):

            def e2(t, load=load, unit=unit):
                g = gain.copy()
                g[load] *= 1 + t * unit
                return f.evaluate(freq, case.measured, case.start, load_gain=g).total

            assert _close(base.grad_load[load, k], central(e2, 0.0, 1e-5))


@pytest.mark.parametrize("path", ["A", "B"])
def test_reference_paths_give_the_same_gradient(path):
    case = make_case(dim=3, order=2, n_materials=2, n_loads=2)
    f, freq = case.functional, case.frequency
    ref = f.evaluate(freq, case.measured, case.start, path="C", sound_speed=341.0 + 1j)
    res = f.evaluate(freq, case.measured, case.start, path=path, sound_speed=341.0 + 1j)
    assert np.allclose(res.grad_sound_speed, ref.grad_sound_speed, rtol=1e-8)
    assert np.allclose(res.grad_load, ref.grad_load, rtol=1e-8)
