"""Where the model fails: error densities on every wall, residuals per sensor, and the
first-order sensitivity of ``e²`` to giving each patch an admittance (theory §6).

Every wall is declared less reliable, so the constitutive-error density
``η_f = ω²ρ² ‖U − aP‖²`` of each facet shows where the wall law is violated.
With few sensors the map is smeared (the multiplier lies in the span of the
sensors' adjoint fields): it shows where to look; fitted candidates decide
(:func:`cre.diagnosis.suggest`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from cre.diagnosis.problem import ModelState, Problem
from cre.functional import CreFunctional
from cre.reduced import ReducedCreFunctional


@dataclass
class Localization:
    """Error maps and tables of one model state.

    Attributes
    ----------
    facet_density : dict of str to ndarray
        Per facet of each patch, the error density per unit area summed over
        the frequencies (units of ``e²`` per m²).
    band_density : dict of str to ndarray, shape (n_freqs,)
        Per patch and frequency, the density per unit area (patch mean).
    density : dict of str to float
        Per patch, the density per unit area summed over frequencies.
    share : dict of str to float
        Per patch, its fraction of the total wall error (sums to 1).
    sensitivity : dict of str to float
        ``Σ_f |∂e²/∂(ρc a_k)|`` of the user's functional at the state: the
        first-order effect of giving patch ``k`` an admittance.
    sensor_residual : ndarray, shape (n_sensors,)
        RMS over frequencies and loads of ``|ΠP − P̃|/σ`` with every wall less reliable.
    """

    facet_density: dict[str, np.ndarray]
    band_density: dict[str, np.ndarray]
    density: dict[str, float]
    share: dict[str, float]
    sensitivity: dict[str, float]
    sensor_residual: np.ndarray

    def table(self) -> list[dict]:
        """Rows ``{patch, share, density, sensitivity}``, largest share first."""
        rows = [{"patch": p, "share": self.share[p], "density": self.density[p],
                 "sensitivity": self.sensitivity[p]} for p in self.share]  # fmt: skip
        return sorted(rows, key=lambda r: -r["share"])


def all_walls_functional(functional: CreFunctional) -> CreFunctional:
    """The same CRE with every wall less reliable (on the same reduced basis, if any)."""
    kind, extra = CreFunctional, {}
    if isinstance(functional, ReducedCreFunctional):
        kind, extra = ReducedCreFunctional, {"basis": functional.basis}
    out = kind(functional.model, functional.sensors, functional.load_cases, functional.materials,
                sigma=1.0 / np.sqrt(functional.weights), r=functional.r,
                less_reliable="all", sensor_names=functional.sensor_names,
                free_gain=functional.free_gain, **extra)  # fmt: skip
    out.data_level = dict(functional.data_level)
    return out


def localize(problem: Problem, state: ModelState,
             functional: CreFunctional | None = None) -> Localization:  # fmt: skip
    """Error maps of ``state`` over the diagnosis frequencies.

    Parameters
    ----------
    problem : Problem
    state : ModelState
    functional : CreFunctional or compatible, optional
        The CRE with every wall less reliable (e.g. a reduced one); built from
        the problem's functional by default.
    """
    fx = functional or all_walls_functional(problem.functional)
    model = problem.model
    names = problem.patch_names
    areas = {p: model.facet_areas(p) for p in names}
    facet = {p: np.zeros(len(areas[p])) for p in names}
    band = {p: np.zeros(len(problem.freqs)) for p in names}
    residual = np.zeros(problem.functional.n_sensors)
    sens = dict.fromkeys(names, 0.0)
    sigma = 1.0 / np.sqrt(problem.functional.weights)
    for i in range(len(problem.freqs)):
        r = problem.evaluate_at(i, state, fields=True, densities=True, functional=fx)
        for p, d in r.facet_density.items():
            facet[p] += d
            band[p][i] = float(d @ areas[p] / areas[p].sum())
        at_sensors = (fx._pi @ r.pressure).T  # (n_loads, n_s)
        residual += np.mean(np.abs(at_sensors - problem.measured[i]) ** 2, axis=0) / sigma**2
        g = problem.evaluate_at(i, state)
        for p in names:
            sens[p] += float(np.hypot(*g.grad_patch[p])) / problem.rho_c
    total = {p: float(facet[p] @ areas[p]) for p in names}
    whole = max(sum(total.values()), 1e-300)
    return Localization(
        facet_density=facet,
        band_density=band,
        density={p: total[p] / areas[p].sum() for p in names},
        share={p: total[p] / whole for p in names},
        sensitivity=sens,
        sensor_residual=np.sqrt(residual / len(problem.freqs)),
    )
