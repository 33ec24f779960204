"""Agreement with independent implementations: acoustipy (DB, Miki, JCA) and pymls (JCA).

Both are test-only dependencies. Both use e^{+jωt}. Each test builds a
``Fluid`` with the package's own air constants, so that the formulas, not the
air data, are compared; agreement is then limited by rounding only, so 1e-6
relative is a generous bound (observed: 1e-15).
"""

import numpy as np
import pytest

import cre.admittance as ad
from cre.fem.fluid import Fluid

FREQS = np.geomspace(50.0, 5000.0, 40)
RTOL = 1e-6
JCA_FOAM = dict(
    porosity=0.97,
    tortuosity=1.3,
    flow_resistivity=1.8e4,
    viscous_length=8e-5,
    thermal_length=2.4e-4,
)
JCA_FELT = dict(
    porosity=0.92, tortuosity=1.05, flow_resistivity=6e4, viscous_length=3e-5, thermal_length=9e-5
)


def _relative_error(a, b):
    return np.max(np.abs(a - b) / np.abs(b))


# --------------------------------------------------------------------------- acoustipy


class _NumpyWithComplexUnderscore:
    def __getattr__(self, name):
        return getattr(np, name)

    @staticmethod
    def zeros(shape, dtype=float, **kwargs):
        return np.zeros(shape, dtype=np.complex128 if dtype == "complex_" else dtype, **kwargs)


@pytest.fixture
def acoustipy_tmm(monkeypatch):
    tmm_module = pytest.importorskip(
        "acoustipy.TMM", reason="acoustipy (test-only) gives an independent DB/Miki/JCA TMM"
    )
    # acoustipy 0.1.0 still spells numpy's complex dtype 'complex_' (removed in numpy 2):
    # give its module a numpy whose zeros() understands that name.
    monkeypatch.setattr(tmm_module, "np", _NumpyWithComplexUnderscore())
    tmm = tmm_module.AcousticTMM(incidence="Normal")
    tmm.frequency = FREQS
    fluid = Fluid(
        density=tmm.density_temp,
        sound_speed=tmm.soundspeed_temp,
        gamma=tmm.gamma_temp,
        prandtl=tmm.Pr_temp,
        viscosity=tmm.viscosity_temp,
        pressure=tmm.P0,
    )
    return tmm, fluid


def _acoustipy_impedance(tmm, *layers):
    total, _ = tmm.assemble_structure(*layers)
    return total[0][0] / total[1][0]  # Z = p/v at the face of a rigid-backed stack


def _acoustipy_layer(tmm, spec):
    kind, thickness, params = spec  # thickness in m; acoustipy takes mm
    mm = thickness * 1000.0
    if kind == "delany-bazley":
        return tmm.Add_DB_Layer(thickness=mm, flow_resistivity=params["flow_resistivity"])
    if kind == "miki":
        # acoustipy 0.1.0's Add_DBM_Layer evaluates model='DB' (a bug: it returns
        # Delany-Bazley), so build the layer from its Miki branch of _calc_dynamics.
        rho, bulk = tmm._calc_dynamics(params["flow_resistivity"], 0, 0, 0, 0, 0, 0, 0, model="DBM")
        zc, k = np.sqrt(rho * bulk), tmm.ang_freq * np.sqrt(rho / bulk)
        return [tmm._create_layer_TM(zc, k, thickness), thickness, None]
    if kind == "jca":
        return tmm.Add_JCA_Layer(
            thickness=mm,
            flow_resistivity=params["flow_resistivity"],
            porosity=params["porosity"],
            tortuosity=params["tortuosity"],
            viscous_characteristic_length=params["viscous_length"] * 1e6,  # μm
            thermal_characteristic_length=params["thermal_length"] * 1e6,
        )
    if kind == "air":
        return tmm.Add_Air_Layer(thickness=mm)
    raise AssertionError(kind)


def _ours(spec):
    kind, thickness, params = spec
    if kind == "air":
        return ad.AirGap(thickness)
    return ad.PorousLayer(thickness, kind, params)


STACKS = {
    "db-single": [("delany-bazley", 0.05, {"flow_resistivity": 2e4})],
    "miki-single": [("miki", 0.03, {"flow_resistivity": 1.2e4})],
    "jca-single": [("jca", 0.04, JCA_FOAM)],
    "db-two-layer": [
        ("delany-bazley", 0.01, {"flow_resistivity": 8e4}),
        ("delany-bazley", 0.05, {"flow_resistivity": 1.5e4}),
    ],
    "miki-two-layer": [
        ("miki", 0.00825, {"flow_resistivity": 6e4}),
        ("miki", 0.05175, {"flow_resistivity": 1e4}),
    ],
    "jca-two-layer": [("jca", 0.00825, JCA_FELT), ("jca", 0.05175, JCA_FOAM)],
    "jca-miki-air": [
        ("jca", 0.02, JCA_FOAM),
        ("miki", 0.01, {"flow_resistivity": 3e4}),
        ("air", 0.03, {}),
    ],
}


@pytest.mark.filterwarnings("ignore::cre.admittance.ValidityRangeWarning")
@pytest.mark.parametrize("stack", sorted(STACKS))
def test_surface_impedance_matches_acoustipy(acoustipy_tmm, stack):
    tmm, fluid = acoustipy_tmm
    specs = STACKS[stack]
    reference = _acoustipy_impedance(tmm, *[_acoustipy_layer(tmm, s) for s in specs])
    ours = ad.surface_impedance(FREQS, [_ours(s) for s in specs], fluid=fluid)
    assert _relative_error(ours, reference) < RTOL


# ------------------------------------------------------------------------------- pymls


@pytest.fixture
def pymls_solver():
    pymls = pytest.importorskip("pymls", reason="pymls (test-only) gives an independent JCA solver")
    mediapack = pytest.importorskip("mediapack", reason="installed with pymls")
    air = mediapack.Air
    fluid = Fluid(
        density=air.rho,
        sound_speed=air.c,
        gamma=air.gamma,
        prandtl=air.Pr,
        viscosity=air.mu,
        pressure=air.P,
    )

    def solve(specs):
        layers = []
        for kind, thickness, p in specs:
            if kind == "jca":
                medium = mediapack.EqFluidJCA(
                    phi=p["porosity"],
                    alpha=p["tortuosity"],
                    sigma=p["flow_resistivity"],
                    Lambda=p["viscous_length"],
                    Lambda_prime=p["thermal_length"],
                )
            else:
                medium = mediapack.Fluid(rho=air.rho, c=air.c)
            layers.append(pymls.Layer(medium, thickness))
        result = pymls.Solver(layers=layers, backing=pymls.backing.rigid).solve(
            frequencies=list(FREQS), angles=0
        )
        r = np.asarray(result["R"])
        return fluid.impedance * (1 + r) / (1 - r)

    return solve, fluid


@pytest.mark.parametrize("stack", ["jca-single", "jca-two-layer", "jca-air"])
def test_surface_impedance_matches_pymls(pymls_solver, stack):
    solve, fluid = pymls_solver
    specs = {
        "jca-single": STACKS["jca-single"],
        "jca-two-layer": STACKS["jca-two-layer"],
        "jca-air": [("jca", 0.03, JCA_FOAM), ("air", 0.02, {})],
    }[stack]
    ours = ad.surface_impedance(FREQS, [_ours(s) for s in specs], fluid=fluid)
    assert _relative_error(ours, solve(specs)) < RTOL
