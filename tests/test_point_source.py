"""A point monopole in a rigid box: the finite elements against the exact series.

The exact pressure is the cross-mode series of ``exact_box`` (exponentially
convergent off the source's plane). Away from the source the pressure is
smooth, so the error at the sensors falls like ``h²`` for P1 and ``h³`` for P2
(local estimates away from a point singularity); the measured rates are fitted
over several unstructured meshes and must be within half an order of those.
"""

import warnings

import numpy as np
import pytest
from helpers.exact_box import point_source_pressure

from cre.fem.fluid import Fluid
from cre.fem.forward import frequency_response
from cre.fem.geometry import box
from cre.fem.model import AcousticModel
from cre.fem.sources import (
    NearSourceWarning,
    PatchVelocity,
    PointSource,
    load_cases,
    load_distribution,
)
from cre.functional import CreFunctional

LENGTHS = (1.0, 0.8, 0.6)
FLUID = Fluid(density=1.2, sound_speed=340.0)
SOURCE = (0.63, 0.41, 0.12)
SENSORS = np.array(
    [
        [0.2, 0.3, 0.45],
        [0.8, 0.6, 0.5],
        [0.45, 0.15, 0.4],
        [0.1, 0.7, 0.55],
        [0.9, 0.1, 0.35],
        [0.3, 0.55, 0.3],
    ]
)
FREQ = 150.0


def _errors(order, sizes, q=1.0):
    exact = point_source_pressure(
        SENSORS, SOURCE, FREQ, LENGTHS, FLUID.density, FLUID.sound_speed, q=q
    )
    out = []
    for h in sizes:
        model = AcousticModel(box(*LENGTHS, mesh_size=h), order=order, fluid=FLUID)
        p = frequency_response(model, [FREQ], SENSORS, PointSource(SOURCE, q)).values[0, 0]
        out.append(np.max(np.abs(p - exact)) / np.max(np.abs(exact)))
    return np.array(out)


@pytest.mark.parametrize(
    "order, sizes, rate, finest",
    [(1, (0.2, 0.1, 0.05), 2, 0.02), (2, (0.3, 0.2, 0.14, 0.1), 3, 1e-3)],
    ids=["P1", "P2"],
)
def test_point_source_converges_to_the_exact_series(order, sizes, rate, finest):
    err = _errors(order, sizes)
    slope = np.polyfit(np.log(sizes), np.log(err), 1)[0]
    assert slope > rate - 0.5, (err, slope)
    assert err[-1] < finest, err


def test_volume_velocity_scales_the_pressure_and_the_exact_sign_holds():
    # The exact low-frequency limit −jρc²Q/(ωV) fixes the sign of the load.
    model = AcousticModel(box(*LENGTHS, mesh_size=0.2), order=2, fluid=FLUID)
    q = 2e-3 * np.exp(0.3j)
    f = 2.0
    p = frequency_response(model, [f], SENSORS, PointSource(SOURCE, q)).values[0, 0]
    limit = -1j * FLUID.density * FLUID.sound_speed**2 * q / (2 * np.pi * f * np.prod(LENGTHS))
    # The (0, 0, 0) mode dominates by (k_1/k)² ≈ 7e3: other modes add below 1 %.
    assert np.max(np.abs(p / limit - 1)) < 1e-2


def test_reciprocity_holds_to_rounding():
    # Z is complex symmetric and a point load is the row N(x₀) of the sensor
    # operator, so swapping source and sensor gives the same pressure exactly.
    model = AcousticModel(box(*LENGTHS, mesh_size=0.2), order=2, fluid=FLUID)
    a, b = np.array(SOURCE), SENSORS[1]
    adm = {"z1": 1e-3 * (1 + 1j)}
    p_ab = frequency_response(model, [FREQ], [b], PointSource(a), adm).values[0, 0, 0]
    p_ba = frequency_response(model, [FREQ], [a], PointSource(b), adm).values[0, 0, 0]
    assert abs(p_ab - p_ba) <= 1e-12 * abs(p_ab)


def test_a_patch_is_its_volume_velocity_spread_over_its_area():
    model = AcousticModel(box(*LENGTHS, mesh_size=0.2), order=1, fluid=FLUID)
    area = model.patch_area("x0")
    f = load_distribution(model, load_cases(PatchVelocity("x0", 2.0)))[0]
    assert f.sum() == pytest.approx(2.0 * area, rel=1e-12)
    g = load_distribution(model, load_cases(PointSource(SOURCE, 3.0 - 1j)))[0]
    # The shape functions at a point sum to one: the volume velocity is conserved.
    assert g.sum() == pytest.approx(3.0 - 1j, rel=1e-12)


def test_several_sources_in_one_case_add_and_cases_stay_apart():
    model = AcousticModel(box(*LENGTHS, mesh_size=0.2), order=1, fluid=FLUID)
    s1, s2 = PointSource(SOURCE, 1.0), PointSource((0.2, 0.6, 0.3), 0.5j)
    both = frequency_response(model, [FREQ], SENSORS, [(s1, s2)]).values[0, 0]
    each = frequency_response(model, [FREQ], SENSORS, [s1, s2]).values[0]
    np.testing.assert_allclose(both, each.sum(axis=0), rtol=1e-12)


def test_the_cre_of_point_sources_agrees_on_its_three_paths_and_gradients():
    model = AcousticModel(box(*LENGTHS, mesh_size=0.25), order=1, fluid=FLUID)
    cases = [PointSource(SOURCE, 1e-3), PointSource((0.2, 0.6, 0.3), 2e-3j)]
    a_true = {"z1": 2e-3 * (1 + 0.5j)}
    measured = frequency_response(model, [FREQ], SENSORS, cases, a_true).values[0]
    fx = CreFunctional(model, SENSORS, cases, {"ceiling": ["z1"]})
    a = {"ceiling": 1e-3 * (1 + 1j)}
    e2 = [fx.evaluate(FREQ, measured, a, path=p).total for p in "ABC"]
    np.testing.assert_allclose(e2, e2[2], rtol=1e-9)
    assert fx.evaluate(FREQ, measured, {"ceiling": a_true["z1"]}).total < 1e-20 * e2[2]
    res = fx.evaluate(FREQ, measured, a, load_gain=np.array([1.1, 0.9j]))
    step = 1e-7
    for k, (d_re, d_im) in enumerate(res.grad_load):
        for grad, dir_ in ((d_re, 1.0), (d_im, 1j)):
            g = np.array([1.1, 0.9j])
            lo, hi = g.copy(), g.copy()
            lo[k] *= 1 - step * dir_
            hi[k] *= 1 + step * dir_
            fd = (
                fx.evaluate(FREQ, measured, a, load_gain=hi).total
                - fx.evaluate(FREQ, measured, a, load_gain=lo).total
            ) / (2 * step)
            assert fd == pytest.approx(grad, rel=1e-6)


def test_a_point_source_outside_the_mesh_is_named():
    model = AcousticModel(box(*LENGTHS, mesh_size=0.3), order=1, fluid=FLUID)
    with pytest.raises(
        ValueError,
        match=r"point source 'speaker' at \(1.5, 0.4, 0.3\) m lies "
        "outside the mesh",
    ):
        load_distribution(model, load_cases(PointSource((1.5, 0.4, 0.3), name="speaker")))


def test_a_sensor_within_one_element_of_a_point_source_is_warned_about():
    model = AcousticModel(box(*LENGTHS, mesh_size=0.2), order=1, fluid=FLUID)
    near = np.array(SOURCE) + [0.05, 0.0, 0.0]
    with pytest.warns(NearSourceWarning, match=r"sensor 'close' is 0.05 m from point source"):
        # The element holding the source is about 0.3 m across at this mesh size.
        CreFunctional(
            model,
            np.vstack([SENSORS, near]),
            PointSource(SOURCE),
            {"c": ["z1"]},
            sensor_names=[f"s{i}" for i in range(len(SENSORS))] + ["close"],
        )
    fine = AcousticModel(box(*LENGTHS, mesh_size=0.1), order=1, fluid=FLUID)
    with warnings.catch_warnings():
        # Elements of about 0.18 m: every sensor is more than two away.
        warnings.simplefilter("error", NearSourceWarning)
        CreFunctional(fine, SENSORS, PointSource(SOURCE), {"c": ["z1"]})
