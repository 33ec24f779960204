"""Plane waves in a duct driven by a piston, against the closed form.

Piston of normal velocity u_s (into the duct) at x = 0, end impedance Z_e at
x = L: p(x) = ρc u_s [Z_e cos k(L−x) + jρc sin k(L−x)] / [ρc cos kL + jZ_e sin kL].
P2 at six elements per wavelength must be within 0.5 %.
"""

import numpy as np
import pytest

from cre.fem.fluid import Fluid
from cre.fem.forward import frequency_response
from cre.fem.geometry import duct, rectangle
from cre.fem.model import AcousticModel

FLUID = Fluid(density=1.2, sound_speed=340.0)
RHO_C = FLUID.density * FLUID.sound_speed
LENGTH = 1.0
FREQ = 400.0
WAVELENGTH = FLUID.sound_speed / FREQ


def closed_form(x, z_end, u=1.0):
    k = 2 * np.pi * FREQ / FLUID.sound_speed
    num = z_end * np.cos(k * (LENGTH - x)) + 1j * RHO_C * np.sin(k * (LENGTH - x))
    den = RHO_C * np.cos(k * LENGTH) + 1j * z_end * np.sin(k * LENGTH)
    return RHO_C * u * num / den


def closed_form_rigid(x, u=1.0):
    k = 2 * np.pi * FREQ / FLUID.sound_speed
    return -1j * RHO_C * u * np.cos(k * (LENGTH - x)) / np.sin(k * LENGTH)


@pytest.fixture(scope="module", params=[2, 3])
def duct_model(request):
    size = WAVELENGTH / 6
    if request.param == 2:
        mesh = rectangle(lx=LENGTH, ly=0.1, mesh_size=size)
    else:
        mesh = duct(length=LENGTH, width=0.1, height=0.08, mesh_size=size)
    return AcousticModel(mesh, order=2, fluid=FLUID)


@pytest.mark.parametrize(
    "z_end", [None, RHO_C, RHO_C * (1.5 - 2.0j)], ids=["rigid", "rhoc", "general"]
)
def test_piston_driven_duct(duct_model, z_end):
    x = np.linspace(0.0, LENGTH, 21)
    sensors = np.zeros((len(x), duct_model.dim))
    sensors[:, 0] = x
    sensors[:, 1] = 0.03
    if duct_model.dim == 3:
        sensors[:, 2] = 0.05
    admittance = {} if z_end is None else {"x1": 1.0 / z_end}
    h = frequency_response(duct_model, [FREQ], sensors, {"x0": 1.0}, admittance)
    p = h.values[0, 0]
    exact = closed_form_rigid(x) if z_end is None else closed_form(x, z_end)
    assert np.max(np.abs(p - exact)) / np.max(np.abs(exact)) < 5e-3


def test_matched_end_is_a_travelling_wave(duct_model):
    """With Z_e = ρc there is no reflection: |p| = ρc u_s everywhere."""
    x = np.linspace(0.1, 0.9, 9)
    sensors = np.full((len(x), duct_model.dim), 0.04)
    sensors[:, 0] = x
    h = frequency_response(duct_model, [FREQ], sensors, {"x0": 1.0}, {"x1": 1 / RHO_C})
    assert np.allclose(np.abs(h.values[0, 0]), RHO_C, rtol=5e-3)
