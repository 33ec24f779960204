"""Problems shared by the reduced-order CRE tests: a model, sensors, synthetic
noisy measurements over a band, and a starting point away from the truth."""

from dataclasses import dataclass

import numpy as np

from cre.fem.forward import frequency_response
from cre.fem.geometry import box, cabin_2d
from cre.fem.model import AcousticModel
from cre.functional import CreFunctional
from cre.reduced import ReducedCreFunctional, build_basis
from cre.reduced.pathc import ReducedOperators

RHO_C = 1.204 * 343.2


@dataclass
class BandCase:
    model: AcousticModel
    full: CreFunctional
    reduced: ReducedCreFunctional
    freqs: np.ndarray
    measured: np.ndarray
    truth: dict
    start: dict


def random_operators(r, n_sensors=6, seed=0, n_loads=1):
    """Well-conditioned reduced operators of order r (stiffness eigenvalues in [1, 2])."""
    rng = np.random.default_rng(seed)
    q, _ = np.linalg.qr(rng.standard_normal((r, r)))
    stiffness = (q * rng.uniform(1.0, 2.0, r)) @ q.T
    half = rng.standard_normal((r, r // 4)) / np.sqrt(r)
    boundary = {0: half @ half.T, 3: np.abs(rng.standard_normal()) * np.eye(r) * 1e-2}
    return ReducedOperators(
        stiffness=stiffness,
        mass=np.eye(r),
        boundary_mass=boundary,
        less_reliable=boundary[0],
        unit_loads=rng.standard_normal((r, n_loads)),
        sensors=rng.standard_normal((n_sensors, r)),
    )


def _inside_points(model, n, rng, lo, hi):
    pts = []
    while len(pts) < n:
        p = rng.uniform(lo, hi)
        try:
            model.sensor_operator(p[None])
        except ValueError:
            continue
        pts.append(p)
    return np.array(pts)


def band_case(
    geometry="cabin_2d",
    band=(50.0, 400.0),
    n_freqs=15,
    n_sensors=8,
    seed=0,
    noise=0.02,
    n_loads=1,
    **basis_kw,
):
    """Two absorbing materials, noisy measurements from the truth, start 20% off."""
    rng = np.random.default_rng(seed)
    if geometry == "cabin_2d":
        model = AcousticModel(cabin_2d(0.09), order=2)
        mats = {"roof": ["roof"], "floor": ["floor"]}
        loads = [{"firewall": 1.0}, {"rear": 0.5j}][:n_loads]
    elif geometry == "box":
        model = AcousticModel(box(1.0, 0.8, 0.6, mesh_size=0.22), order=2)
        mats = {"roof": ["z1"], "floor": ["z0"]}
        loads = [{"x0": 1.0}, {"y1": 0.5j}][:n_loads]
    else:
        raise ValueError(geometry)
    xyz = model.dof_coordinates
    span = xyz.max(0) - xyz.min(0)
    sensors = _inside_points(
        model, n_sensors, rng, xyz.min(0) + 0.1 * span, xyz.max(0) - 0.1 * span
    )
    truth = {"roof": 1 / (RHO_C * (3 - 2j)), "floor": 1 / (RHO_C * (2 + 1j))}
    start = {k: v * (1.2 - 0.1j) for k, v in truth.items()}
    freqs = np.linspace(band[0], band[1], n_freqs)
    adm = {mats[k][0]: v for k, v in truth.items()}
    clean = frequency_response(model, freqs, sensors, loads, adm).values
    scale = noise * np.sqrt(np.mean(np.abs(clean) ** 2))
    measured = clean + scale * (
        rng.standard_normal(clean.shape) + 1j * rng.standard_normal(clean.shape)
    ) / np.sqrt(2)
    basis = build_basis(model, band, **basis_kw)
    reduced = ReducedCreFunctional(model, sensors, loads, mats, basis=basis)
    full = CreFunctional(model, sensors, loads, mats)
    return BandCase(model, full, reduced, freqs, measured, truth, start)


def true_errors(case, admittance):
    """Relative error of the reduced e² and of the CRE sensor pressures, per frequency."""
    e2, pres = [], []
    for i, f in enumerate(case.freqs):
        full = case.full.evaluate(f, case.measured[i], admittance, fields=True)
        red = case.reduced.evaluate(f, case.measured[i], admittance, fields=True)
        e2.append(abs(red.total - full.total) / full.total)
        pf, pr = case.full.sensor_matrix @ full.pressure, case.full.sensor_matrix @ red.pressure
        pres.append(np.max(np.linalg.norm(pr - pf, axis=0) / np.linalg.norm(pf, axis=0)))
    return np.array(e2), np.array(pres)
