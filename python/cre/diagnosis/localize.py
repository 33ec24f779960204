"""Where the model fails: what each wall can explain, error densities on every wall,
residuals per sensor and per frequency, and the first-order sensitivity of ``e²``
to giving each patch an admittance (theory §6).

The primary map ranks the walls by what a wall law there could explain: the
drop of ``Σe²`` (in noise floors) when that wall alone is given a smooth free
admittance (the screening of :func:`cre.diagnosis.screening.screen_smooth`).
The constitutive-error density ``η_f = ω²ρ² ‖U − aP‖²`` of each facet, with
every wall declared less reliable, is the second view: with few sensors it is
smeared (the multiplier lies in the span of the sensors' adjoint fields) and
often points to the wrong wall, so it shows where the wall law is violated,
not which wall to change.
"""

from __future__ import annotations

from dataclasses import dataclass, field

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
    explained : dict of str to float
        Per patch, the drop of ``Σe²`` (× noise floor) a smooth wall law on it alone
        achieves (empty when not screened; driven patches are absent).
    frequency_misfit : ndarray, shape (n_freqs,)
        ``e²/floor`` of the model at each frequency.
    sensor_misfit : ndarray, shape (n_sensors,)
        ``|H − H̃|²/σ²`` of the model's CRE pressures, mean over frequencies and loads
        (the user's functional: only the materials' walls less reliable).
    normalized : float or None
        ``Σe²/floor`` of the model (``Σe²`` itself without noise levels, the unit of
        ``explained`` then).
    """

    facet_density: dict[str, np.ndarray]
    band_density: dict[str, np.ndarray]
    density: dict[str, float]
    share: dict[str, float]
    sensitivity: dict[str, float]
    sensor_residual: np.ndarray
    explained: dict[str, float] = field(default_factory=dict)
    frequency_misfit: np.ndarray | None = None
    sensor_misfit: np.ndarray | None = None
    normalized: float | None = None

    @property
    def left(self) -> dict[str, float]:
        """Per screened patch, the misfit (× floor) that remains with a smooth wall law
        there: the lower, the more that wall explains."""
        if self.normalized is None:
            return {}
        return {p: max(self.normalized - v, 0.0) for p, v in self.explained.items()}

    def table(self) -> list[dict]:
        """Rows ``{patch, explained, share, density, sensitivity}``: walls that explain
        most first (by density share when nothing was screened)."""
        rows = [
            {
                "patch": p,
                "explained": self.explained.get(p),
                "share": self.share[p],
                "density": self.density[p],
                "sensitivity": self.sensitivity[p],
            }
            for p in self.share
        ]
        if self.explained:
            return sorted(rows, key=lambda r: -(r["explained"] or 0.0))
        return sorted(rows, key=lambda r: -r["share"])

    def explained_facets(self, which: str = "explained") -> dict[str, np.ndarray]:
        """Per patch, one value per facet, for maps: what the wall explains
        (``"explained"``, 0 where not screened) or the misfit left with a wall law
        there (``"left"``, NaN where not screened), × floor."""
        values = self.explained if which == "explained" else self.left
        missing = 0.0 if which == "explained" else np.nan
        return {
            p: np.full(len(d), float(values.get(p, missing))) for p, d in self.facet_density.items()
        }


def all_walls_functional(functional: CreFunctional) -> CreFunctional:
    """The same CRE with every wall less reliable (on the same reduced basis, if any)."""
    kind, extra = CreFunctional, {}
    if isinstance(functional, ReducedCreFunctional):
        kind, extra = ReducedCreFunctional, {"basis": functional.basis}
    out = kind(
        functional.model,
        functional.sensors,
        functional.load_cases,
        functional.materials,
        sigma=1.0 / np.sqrt(functional.weights),
        r=functional.r,
        less_reliable="all",
        sensor_names=functional.sensor_names,
        free_gain=functional.free_gain,
        **extra,
    )
    out.data_level = dict(functional.data_level)
    return out


def localize(
    problem: Problem, state: ModelState, functional: CreFunctional | None = None, walls=None
) -> Localization:
    """Error maps of ``state`` over the diagnosis frequencies.

    Parameters
    ----------
    problem : Problem
    state : ModelState
    functional : CreFunctional or compatible, optional
        The CRE with every wall less reliable (e.g. a reduced one); built from
        the problem's functional by default.
    walls : sequence of Screen, optional
        What a smooth wall law on each wall explains (``Suggestion.wall_screens``).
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
    e2, floor = np.zeros(len(problem.freqs)), np.zeros(len(problem.freqs))
    misfit = np.zeros(problem.functional.n_sensors)
    for i in range(len(problem.freqs)):
        r = problem.evaluate_at(i, state, fields=True, densities=True, functional=fx)
        for p, d in r.facet_density.items():
            facet[p] += d
            band[p][i] = float(d @ areas[p] / areas[p].sum())
        at_sensors = (fx.sensor_matrix @ r.pressure).T  # (n_loads, n_s)
        residual += np.mean(np.abs(at_sensors - problem.measured[i]) ** 2, axis=0) / sigma**2
        g = problem.evaluate_at(i, state, fields=True)
        for p in names:
            sens[p] += float(np.hypot(*g.grad_patch[p])) / problem.rho_c
        e2[i], floor[i] = g.total, g.noise_floor * len(g.e2)
        own = (problem.functional_for(state).sensor_matrix @ g.pressure).T
        misfit += (
            np.mean(np.abs(own - problem.measured[i] / _level(problem, i)) ** 2, axis=0)
            / sigma**2
            * _level(problem, i) ** 2
        )
    total = {p: float(facet[p] @ areas[p]) for p in names}
    whole = max(sum(total.values()), 1e-300)
    unit = float(np.nansum(floor)) if problem.noise_known else 1.0
    explained = {s.name: float(s.predicted_drop) / unit for s in (walls or ())}
    return Localization(
        facet_density=facet,
        band_density=band,
        density={p: total[p] / areas[p].sum() for p in names},
        share={p: total[p] / whole for p in names},
        sensitivity=sens,
        sensor_residual=np.sqrt(residual / len(problem.freqs)),
        explained=explained,
        frequency_misfit=e2 / floor if problem.noise_known else e2,
        sensor_misfit=misfit / len(problem.freqs),
        normalized=float(e2.sum() / unit),
    )


def _level(problem: Problem, i: int) -> float:
    return problem.functional.data_level.get(float(problem.freqs[i]), 1.0)
