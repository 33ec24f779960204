"""Synthetic measurements with a hidden effect, for the diagnosis tests.

The reference ("true") FRFs are computed with :func:`cre.fem.forward.frequency_response`
from admittances, fluid, sound speed and loads written out explicitly, not
through the diagnosis' own state machinery, so a test of an effect compares
two independent routes to the same physics.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from cre.admittance import get_model
from cre.diagnosis.problem import Problem
from cre.fem.fluid import Fluid
from cre.fem.forward import frequency_response
from cre.fem.geometry import box, cabin_3d, cabin_3d_microphones
from cre.fem.model import AcousticModel
from cre.functional import CreFunctional
from cre.update import certified_functional

FLUID = Fluid.air(20.0)
_MESHES = {}


def mesh(name: str):
    if name not in _MESHES:
        _MESHES[name] = box(mesh_size=0.25) if name == "box" else cabin_3d(mesh_size=0.25)
    return _MESHES[name]


@dataclass
class Setup:
    """The user's model: geometry, sensors, loads, one absorbing material."""

    geometry: str
    model: AcousticModel
    sensors: np.ndarray
    loads: list
    material: str
    material_patches: list
    material_model: object
    material_values: dict
    freqs: np.ndarray
    rigid: list = field(default_factory=list)

    def nominal(self, fluid=FLUID):
        m = self.material_model
        return {
            p: (lambda f, fl=fluid: m.admittance(f, fl, **self.material_values))
            for p in self.material_patches
        }


def setup(geometry: str = "box", seed: int = 0, n_sensors: int = 10, n_freqs: int = 8) -> Setup:
    rng = np.random.default_rng(seed)
    if geometry == "box":
        model = AcousticModel(mesh("box"), order=1, fluid=FLUID)
        sensors = rng.uniform([0.08, 0.08, 0.08], [0.92, 0.72, 0.52], (n_sensors, 3))
        loads, mat = [{"x0": 1.0}], ["z0"]
        freqs = np.linspace(60.0, 300.0, n_freqs)
    else:
        model = AcousticModel(mesh("cabin"), order=1, fluid=FLUID)
        sensors = cabin_3d_microphones(n_sensors, seed=seed)
        loads, mat = [{"dashboard": 1.0}], ["seat_cushion", "seat_backrest"]
        freqs = np.linspace(50.0, 220.0, n_freqs)
    dm = get_model("miki").fix(thickness=0.05)
    rigid = [p for p in model.patch_names if p not in mat and p not in loads[0]]
    return Setup(
        geometry,
        model,
        sensors,
        loads,
        "seat" if len(mat) > 1 else "floor_mat",
        mat,
        dm,
        {"flow_resistivity": 15000.0},
        freqs,
        rigid,
    )


def measure(s: Setup, admittance, noise: float, seed: int, fluid=None, sound_speed=None, gain=None):
    """FRFs of the reference model with complex Gaussian noise of ``noise`` × the
    rms level of each sensor; returns (measured, sigma per sensor)."""
    model = s.model if fluid is None else AcousticModel(s.model.mesh, order=1, fluid=fluid)
    loads = s.loads if gain is None else [{k: v * gain for k, v in c.items()} for c in s.loads]
    h = frequency_response(
        model, s.freqs, s.sensors, loads, admittance, sound_speed=sound_speed
    ).values
    sigma = noise * np.sqrt(np.mean(np.abs(h) ** 2, axis=(0, 1)))
    rng = np.random.default_rng(1000 + seed)
    n = (rng.standard_normal(h.shape) + 1j * rng.standard_normal(h.shape)) / np.sqrt(2)
    return h + sigma * n, sigma


def problem(s: Setup, measured, sigma, reduced: bool = False) -> Problem:
    """The diagnosis problem; ``reduced``: on a basis with every patch as a
    candidate, enriched until certified at the nominal state."""
    args = (s.model, s.sensors, s.loads, {s.material: s.material_patches})
    if not reduced:
        return Problem(CreFunctional(*args, sigma=sigma), s.freqs, measured)
    fx, _ = certified_functional(*args, s.freqs, measured, fixed=s.nominal(), sigma=sigma)
    return Problem(fx, s.freqs, measured)
