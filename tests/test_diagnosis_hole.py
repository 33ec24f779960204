"""A hidden hole at a place, from an independent truth: scikit-fem P2 on its own
structured mesh with a square vent through the back wall (:mod:`skfem_hole`, its
load spread over the vent's facets), 12 microphones, 2 % noise. cre's model (gmsh
mesh, its own solver) has no hole; ``suggest`` must name a leak on that wall, place
it within 10 cm of the vent's centre and bring the misfit within 2× the noise floor.
The fitted area is printed, not checked: a point admittance on cre's mesh and a
vent spread over facets of another need not give one hole the same area."""

import warnings

import numpy as np
import pytest
from helpers.skfem_hole import HoleBoxTruth, hole_impedance

from cre.admittance import ValidityRangeWarning, get_model
from cre.diagnosis.problem import Problem
from cre.diagnosis.suggest import suggest
from cre.fem.fluid import Fluid
from cre.fem.geometry import box
from cre.fem.model import AcousticModel
from cre.fem.sources import NearSourceWarning, PointSource
from cre.functional import CreFunctional

FLUID = Fluid.air(20.0)
LENGTHS = (1.0, 0.8, 0.6)
NOISE = 0.02
#: The vent: on the back wall y = 0.8 m, centred at x = 0.7 m, z = 0.35 m, 11 cm square.
FACE, CENTRE, SIDE = "y1", (0.7, 0.35), 0.11
SOURCE = (0.05, 0.05, 0.05)


@pytest.fixture(autouse=True)
def _quiet():
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", ValidityRangeWarning)
        warnings.simplefilter("ignore", NearSourceWarning)
        yield


def test_a_hidden_hole_is_found_at_its_place():
    freqs = np.linspace(60.0, 200.0, 6)
    floor_model = get_model("miki").fix(thickness=0.05)

    def floor(f):
        return floor_model.admittance(f, FLUID, flow_resistivity=15000.0)

    rng = np.random.default_rng(7)
    sensors = rng.uniform([0.08] * 3, [0.92, 0.72, 0.52], (60, 3))
    # Microphones away from the monopole, whose singular field neither mesh resolves.
    sensors = sensors[np.linalg.norm(sensors - np.array(SOURCE), axis=1) > 0.4][:12]
    truth = HoleBoxTruth(LENGTHS, 0.15, FACE, CENTRE, SIDE)
    radius = np.sqrt(truth.vent_area / np.pi)

    def vent(f):
        # Per unit area of the vent: the volume velocity through it is S_h p / Z_h.
        return 1.0 / hole_impedance(
            f, radius, 1e-3, FLUID.density, FLUID.sound_speed, FLUID.viscosity
        )

    h = truth.pressures(
        freqs,
        sensors,
        [(SOURCE, 1e-3)],
        {"z0": floor, "vent": vent},
        FLUID.density,
        FLUID.sound_speed,
    )
    sigma = NOISE * np.sqrt(np.mean(np.abs(h) ** 2, axis=(0, 1)))
    n = (rng.standard_normal(h.shape) + 1j * rng.standard_normal(h.shape)) / np.sqrt(2)
    measured = h + sigma * n

    model = AcousticModel(box(*LENGTHS, mesh_size=0.2), order=2, fluid=FLUID)
    fx = CreFunctional(
        model, sensors, [PointSource(SOURCE, 1e-3)], {"floor_mat": ["z0"]}, sigma=sigma
    )
    pb = Problem(fx, freqs, measured)
    res = suggest(pb, pb.nominal_state({"z0": floor}))
    best = res.best
    ranked = [(c.effect.label, round(c.normalized, 2)) for c in res.candidates[:4]]
    assert best is not None, res.text
    where = np.asarray(best.effect.position)
    miss = float(np.linalg.norm(where - truth.vent_centre))
    area = best.fit.values["area"]
    print(
        f"misfit {res.normalized:.3g} × floor without the hole, {best.normalized:.3g} with it;"
        f" hole placed {100 * miss:.3g} cm from the vent's centre; area {area:.3g} m² (vent "
        f"{truth.vent_area:.3g} m²); {ranked}"
    )
    # The hole must matter, or the test would test nothing.
    assert res.normalized > 2.0
    assert (best.effect.kind, best.effect.target) == ("leak", FACE), ranked
    assert best.normalized < 2.0
    assert miss < 0.10
