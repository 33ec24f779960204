"""Small CRE problems shared by the CRE tests: a model, sensors, loads, and
synthetic measurements from known admittances."""

from dataclasses import dataclass

import numpy as np

from cre.fem.forward import frequency_response
from cre.fem.geometry import box, rectangle
from cre.fem.model import AcousticModel
from cre.functional import CreFunctional

RHO_C = 1.204 * 343.2


@dataclass
class Case:
    functional: CreFunctional
    frequency: float
    truth: dict
    measured: np.ndarray
    start: dict


def make_case(dim=3, order=1, n_materials=2, n_loads=1, n_sensors=6, seed=0, frequency=180.0):
    """Materials ``m0``, ``m1`` on walls x1, y0 (3D: + z1 for a third); loads
    on x0 and (second case) y1."""
    rng = np.random.default_rng(seed)
    if dim == 3:
        mesh, lo, hi = box(mesh_size=0.25), [0.05, 0.05, 0.05], [0.95, 0.75, 0.55]
        patches = ["x1", "y0", "z1"][:n_materials]
    else:
        mesh, lo, hi = rectangle(lx=1.0, ly=0.5, mesh_size=0.12), [0.05, 0.05], [0.95, 0.45]
        patches = ["x1", "y0", "y1"][:n_materials]
    model = AcousticModel(mesh, order=order)
    impedances = [2.0 - 1.0j, 1.0 + 2.0j, 0.7 - 0.3j]
    truth = {f"m{i}": 1.0 / (RHO_C * impedances[i]) for i in range(n_materials)}
    materials = {f"m{i}": [p] for i, p in enumerate(patches)}
    loads = [{"x0": 1.0}, {"y1": 0.4 - 0.2j}][:n_loads]
    sensors = rng.uniform(lo, hi, (n_sensors, dim))
    admittance = {patches[i]: truth[f"m{i}"] for i in range(n_materials)}
    measured = frequency_response(model, [frequency], sensors, loads, admittance).values[0]
    functional = CreFunctional(model, sensors, loads, materials)
    start = {k: v * (1.3 - 0.2j) for k, v in truth.items()}
    return Case(functional, frequency, truth, measured, start)
