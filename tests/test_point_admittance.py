"""Point admittances (holes at a place): ``jωρ Y N(x₀)N(x₀)ᵀ`` in ``Z``, in the
forward solve, the three CRE paths, their gradient, the reduced basis and its
certificate, and openings given to a functional."""

import numpy as np
import pytest
import scipy.sparse as sp
import scipy.sparse.linalg as spla

from cre.admittance import hole_admittance
from cre.admittance.openings import Opening
from cre.fem.fluid import Fluid
from cre.fem.forward import frequency_response
from cre.fem.geometry import box
from cre.fem.model import AcousticModel
from cre.functional import CreFunctional
from cre.reduced import ReducedCreFunctional, build_basis
from cre.update import OperatingPoint, certify

_MODEL = {}


def model(order=1):
    if order not in _MODEL:
        _MODEL[order] = AcousticModel(box(1.0, 0.8, 0.6, mesh_size=0.2), order=order)
    return _MODEL[order]


RNG = np.random.default_rng(4)
SENSORS = RNG.uniform([0.1, 0.1, 0.1], [0.9, 0.7, 0.5], (7, 3))
MEAS = RNG.standard_normal((2, 7)) + 1j * RNG.standard_normal((2, 7))
HOLES = np.array([[1.0, 0.43, 0.31], [0.37, 0.8, 0.22]])  # on x1 and y1
Y = np.array([4e-6 - 2e-5j, 1e-6 - 6e-6j])
LOADS = [{"x0": 1.0}, {"z1": 0.5j}]


def functional(order=1, **kw):
    return CreFunctional(model(order), SENSORS, LOADS, {"floor": ["z0"]}, **kw)


def test_forward_and_solve_are_the_matrix_with_the_rank_one_terms():
    m = model(2)
    f, a = 140.0, {"z0": 2e-4 + 1e-4j}
    omega, rho = 2 * np.pi * f, m.fluid.density
    n = m.sensor_operator(HOLES)
    # The same system assembled here from the model's matrices and the rows N(x₀).
    z = m.system_matrix(f, a) + 1j * omega * rho * (n.T @ sp.diags(Y) @ n)
    rhs = RNG.standard_normal(m.n_dofs) + 0j
    x = m.solve(f, rhs, a, points=HOLES, point_admittance=Y)
    ref = spla.spsolve(z.tocsc(), rhs)
    assert np.linalg.norm(x - ref) < 1e-9 * np.linalg.norm(ref)
    h = frequency_response(
        m, [f], SENSORS, {"x0": 1.0}, a, points=HOLES, point_admittance=Y[None]
    ).values[0, 0]
    load = 1j * omega * rho * m.boundary_load("x0")
    ref_h = m.sensor_operator(SENSORS) @ spla.spsolve(z.tocsc(), load)
    # Two factorizations of one small, well-conditioned system (κ ε ≈ 1e-12): they
    # differ by rounding only, as the solve above.
    assert np.allclose(h, ref_h, rtol=1e-9, atol=0)


@pytest.mark.parametrize("order", [1, 2])
def test_the_three_paths_agree_with_holes(order):
    fx = functional(order)
    kw = dict(points=HOLES, point_admittance=Y)
    results = [fx.evaluate(150.0, MEAS, {"floor": 3e-4 + 1e-4j}, path=p, **kw) for p in "CBA"]
    for r in results[1:]:
        # The three paths solve the same equations exactly: they differ by the
        # rounding of their factorizations (κ ε on this small system), as in the core.
        assert r.total == pytest.approx(results[0].total, rel=1e-9)
        assert np.allclose(r.grad_point, results[0].grad_point, rtol=1e-7, atol=0)
    plain = fx.evaluate(150.0, MEAS, {"floor": 3e-4 + 1e-4j})
    assert abs(plain.total - results[0].total) > 1e-4 * plain.total


def test_the_hole_gradient_is_the_derivative_of_e2():
    fx = functional(2)
    base = fx.evaluate(150.0, MEAS, {"floor": 3e-4}, points=HOLES, point_admittance=Y)
    for k in range(2):
        for part, direction in enumerate((1.0, 1j)):
            # Central differences in Y: O(h²) truncation at h = 1e-4 |Y| is far
            # below the 1e-6 asked.
            h = 1e-4 * abs(Y[k])
            e = []
            for s in (1, -1):
                y = Y.copy()
                y[k] += s * h * direction
                e.append(
                    fx.evaluate(
                        150.0, MEAS, {"floor": 3e-4}, points=HOLES, point_admittance=y
                    ).total
                )
            fd = (e[0] - e[1]) / (2 * h)
            assert fd == pytest.approx(base.grad_point[k, part], rel=1e-6)


def test_openings_are_the_default_holes_and_spread_leaks():
    at = Opening("x1", 2e-3, position=tuple(HOLES[0]))
    seam = Opening("y1", 1e-3, thickness=2e-3)
    fx = functional(1, openings=[at, seam])
    f = 120.0
    y = hole_admittance([f], 2e-3, 1e-3, fx.model.fluid)
    spread = hole_admittance([f], 1e-3, 2e-3, fx.model.fluid)[0] / fx.model.patch_area("y1")
    ref = functional(1).evaluate(
        f, MEAS, {"floor": 1e-4}, fixed={"y1": spread}, points=HOLES[:1], point_admittance=y
    )
    assert fx.evaluate(f, MEAS, {"floor": 1e-4}).total == pytest.approx(ref.total, rel=1e-12)
    # An evaluation's own points and fixed patches replace the openings.
    bare = functional(1).evaluate(f, MEAS, {"floor": 1e-4})
    mine = fx.evaluate(
        f, MEAS, {"floor": 1e-4}, fixed={"y1": 0.0}, points=np.zeros((0, 3)), point_admittance=[]
    )
    assert mine.total == pytest.approx(bare.total, rel=1e-12)


def test_openings_off_their_patch_or_on_a_fitted_patch_are_refused():
    with pytest.raises(ValueError, match="m from patch 'x1'; a hole must be on its patch"):
        functional(1, openings=[Opening("x1", 1e-3, position=(0.9, 0.4, 0.3))])
    with pytest.raises(ValueError, match="cannot share it with a material"):
        functional(1, openings=[Opening("z0", 1e-3)])
    with pytest.raises(ValueError, match="area of a hole must be > 0"):
        Opening("x1", 0.0)


def test_reduced_holes_match_the_full_order_and_are_certified():
    m = model(1)
    fx = functional(1)
    basis = build_basis(m, (60.0, 220.0), sensors=SENSORS)
    red = ReducedCreFunctional(m, SENSORS, LOADS, {"floor": ["z0"]}, basis=basis)
    size = basis.size
    r = red.evaluate(150.0, MEAS, {"floor": 3e-4}, points=HOLES, point_admittance=Y)
    # The holes' static corrections (those of sensors there) were added.
    assert basis.size == size + 2 and basis.covers_sensors(HOLES)
    full = fx.evaluate(150.0, MEAS, {"floor": 3e-4}, points=HOLES, point_admittance=Y)
    assert r.total == pytest.approx(full.total, rel=1e-3)
    assert np.allclose(r.grad_point, full.grad_point, rtol=2e-2)
    # With the holes as openings, the certificate sees them: its estimate of
    # the error of e² is of the size of the true error.
    openings = [Opening("x1", 2e-3, position=tuple(HOLES[0]))]
    red_o = ReducedCreFunctional(
        m,
        SENSORS,
        LOADS,
        {"floor": ["z0"]},
        openings=openings,
        basis=build_basis(m, (60.0, 220.0), sensors=SENSORS),
    )
    full_o = functional(1, openings=openings)
    freqs = [90.0, 150.0]
    cert = certify(red_o, OperatingPoint(freqs, np.stack([MEAS, MEAS]), {"floor": 3e-4}))
    for f, err in zip(freqs, cert.e2_error, strict=True):
        true = abs(
            red_o.evaluate(f, MEAS, {"floor": 3e-4}).total
            - full_o.evaluate(f, MEAS, {"floor": 3e-4}).total
        )
        rel = true / full_o.evaluate(f, MEAS, {"floor": 3e-4}).total
        assert 0.1 * rel <= err <= 10 * rel + 1e-12


def test_bulk_losses_of_the_fluid_are_its_wave_speed():
    lossy = Fluid.air(20.0)
    lossy = Fluid(lossy.density, lossy.sound_speed, loss_factor=0.02)
    assert lossy.wave_speed == pytest.approx(lossy.sound_speed * np.sqrt(1 + 0.02j))
    m = AcousticModel(model(1).mesh, order=1, fluid=lossy)
    fx = CreFunctional(m, SENSORS, LOADS, {"floor": ["z0"]})
    ref = CreFunctional(
        AcousticModel(model(1).mesh, order=1, fluid=Fluid(lossy.density, lossy.sound_speed)),
        SENSORS,
        LOADS,
        {"floor": ["z0"]},
    )
    e = fx.evaluate(100.0, MEAS, {"floor": 1e-4}).total
    assert e == pytest.approx(
        ref.evaluate(100.0, MEAS, {"floor": 1e-4}, sound_speed=lossy.wave_speed).total, rel=1e-12
    )
    with pytest.raises(ValueError, match="loss_factor"):
        Fluid(loss_factor=-0.1)
