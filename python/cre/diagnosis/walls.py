"""Wall effects: an absorber, a flexible panel or a leak on a patch, or a richer
admittance model for an existing material.

Each sets the admittance of its patches from a model ``A(f; θ)`` and hands
the fitter ``∂A/∂θ``. A fit starts from the free per-frequency admittance of
the patches (:func:`cre.diagnosis.free_wall.free_admittance`): the model is
first fitted to those values (no FE solve, many starts), which puts resonant
models (a panel) near the right resonance before the CRE refinement.
"""

from __future__ import annotations

import warnings
from collections.abc import Mapping, Sequence

import numpy as np
import scipy.optimize as so

from cre.admittance import AdmittanceModel, ValidityRangeWarning, get_model, panel_model
from cre.diagnosis.effects import Effect, EffectParameter, StateDerivative, _ratio
from cre.diagnosis.forms import leak_edit, material_edit, number
from cre.diagnosis.free_wall import free_admittance
from cre.diagnosis.leak import leak_admittance_and_derivative
from cre.diagnosis.leak_effect import Leak
from cre.diagnosis.problem import Problem
from cre.reduced.blas import one_blas_thread

_N_STARTS = 12


def _from_model_parameter(p, overrides: Mapping[str, tuple] | None = None) -> EffectParameter:
    lo, hi = p.lower, p.upper
    if overrides and p.name in overrides:
        lo, hi = overrides[p.name]
    positive = lo > 0 or p.lower_open
    lo = lo if lo > 0 else (1e-6 * hi if positive else lo)
    return EffectParameter(
        p.name,
        p.unit,
        float(np.clip(p.default, lo, hi)),
        lo,
        hi,
        log=bool(positive),
        scale=max(abs(p.default), 1e-12),
        description=p.description,
    )


class WallEffect(Effect):
    """An effect that sets the admittance of ``patches`` from a model."""

    patches: tuple[str, ...] = ()

    def admittance(self, problem: Problem, x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Admittance per frequency and patch (n_f, n_t), and ``∂A/∂θ`` (n_f, n_t, k)."""
        raise NotImplementedError

    def relative_size(self, problem, state, values, resolution):
        # The largest normalized admittance the law gives over the band.
        a = self.admittance(problem, self.vector(values))[0]
        return _ratio(float(np.max(np.abs(a))) * problem.rho_c, resolution.admittance)

    def applicable(self, problem, state):
        # A new wall law belongs on a rigid, undriven patch.
        idx = [problem.patch_names.index(p) for p in self.patches]
        rigid = np.all(state.admittance[:, idx] == 0)
        return bool(rigid) and not set(self.patches) & set(problem.driven_patches())

    def apply(self, problem, state, x):
        a, jac = self.admittance(problem, x)
        idx = [problem.patch_names.index(p) for p in self.patches]
        new = state.copy()
        d = np.zeros(state.admittance.shape + (self.n_params,), dtype=complex)
        # After a temperature change every wall admittance carries the density
        # ratio ρ'/ρ (see SoundSpeed); a new wall carries it too.
        g = state.density_ratio[:, None]
        new.admittance[:, idx] = a * g
        d[:, idx, :] = jac * g[..., None]
        return new, StateDerivative(admittance=d)

    def starts(self, problem, state):
        free = free_admittance(problem, state, self.patches)
        target = free.admittance * problem.rho_c
        lo = np.array([p.internal_bounds()[0] for p in self.parameters])
        hi = np.array([p.internal_bounds()[1] for p in self.parameters])

        def to_x(u):
            return np.array([p.to_physical(v) for p, v in zip(self.parameters, u, strict=True)])

        def residual(u):
            a = self.admittance(problem, to_x(u))[0].mean(axis=1) * problem.rho_c
            r = a - target
            return np.concatenate([r.real, r.imag])

        def jacobian(u):
            x = to_x(u)
            j = self.admittance(problem, x)[1].mean(axis=1) * problem.rho_c
            j = j * np.array([p.dphys(v) for p, v in zip(self.parameters, x, strict=True)])
            return np.concatenate([j.real, j.imag])

        rng = np.random.default_rng(12345)
        u0 = [np.array([p.to_internal(p.default) for p in self.parameters])]
        u0 += [lo + (hi - lo) * rng.uniform(0.05, 0.95, len(lo)) for _ in range(_N_STARTS)]
        found = []
        for u in u0:
            try:
                with one_blas_thread():  # a few parameters: threads only slow it
                    sol = so.least_squares(residual, u, jac=jacobian, bounds=(lo, hi), max_nfev=100)
            except (ValueError, FloatingPointError):
                continue
            found.append((float(np.sum(sol.fun**2)), sol.x))
        found.sort(key=lambda t: t[0])
        out = [
            np.array([p.to_physical(v) for p, v in zip(self.parameters, u, strict=True)])
            for _, u in found[:3]
        ] or [self.default()]
        return out + [self._quietest(problem)]

    def _quietest(self, problem) -> np.ndarray:
        """The corner of the parameter bounds with the smallest admittance: a law that
        cannot vanish (a panel, an absorber) gets a start that is nearly rigid."""
        import itertools

        corners = [
            np.array(c) for c in itertools.product(*[(p.lower, p.upper) for p in self.parameters])
        ]
        if len(corners) > 64:
            return self.default()
        sizes = []
        for c in corners:
            try:
                sizes.append(float(np.max(np.abs(self.admittance(problem, c)[0]))))
            except (ValueError, FloatingPointError, ZeroDivisionError):
                sizes.append(np.inf)
        return corners[int(np.argmin(sizes))]


class ModelWall(WallEffect):
    """A wall effect whose admittance comes from :class:`AdmittanceModel` objects
    (one per patch, sharing their free parameters)."""

    def __init__(self, models: Mapping[str, AdmittanceModel], overrides=None):
        self.models = dict(models)
        self.patches = tuple(self.models)
        first = next(iter(self.models.values()))
        self.model_name = first.name
        self.parameters = tuple(_from_model_parameter(p, overrides) for p in first.parameters)

    def admittance(self, problem, x):
        values = self.values(x)
        fluid = problem.model.fluid
        n_f = len(problem.freqs)
        a = np.zeros((n_f, len(self.patches)), dtype=complex)
        jac = np.zeros((n_f, len(self.patches), self.n_params), dtype=complex)
        for t, p in enumerate(self.patches):
            model = self.models[p]
            with warnings.catch_warnings():
                # A fitter explores outside empirical validity ranges on its way.
                warnings.simplefilter("ignore", ValidityRangeWarning)
                av, jv = model.admittance_and_gradient(problem.freqs, fluid, **values)
            a[:, t] = av
            names = model.parameter_names
            for k, par in enumerate(self.parameters):
                jac[:, t, k] = jv[:, names.index(par.name)]
        return a, jac

    def _material_values(self, name: str, values) -> dict:
        """The keys of the ``[[material]]`` table of this wall at ``values``."""
        fixed = next(iter(self.models.values())).fixed
        thick = {p: m.fixed.get("thickness") for p, m in self.models.items()}
        table = {"name": name, "patches": list(self.patches), "models": [self.model_name]}
        if "thickness" in values:
            table["thickness"] = number(values["thickness"])
        elif all(v is not None for v in thick.values()):
            table["thickness"] = {p: number(v) for p, v in thick.items()}
        if "air_gap_thickness" in fixed:
            table["air_gap"] = number(fixed["air_gap_thickness"])
        free = {
            k: number(v) for k, v in values.items() if k not in ("thickness", "air_gap_thickness")
        }
        if free:
            table["parameters"] = free
        return table

    def study_edits(self, values):
        table = self._material_values(f"{self.target}_{self.kind}", values)
        return [{"op": "append", "table": "material", "values": table}]


class Absorber(ModelWall):
    """Absorption on a patch the model treats as rigid, with a named admittance model.

    Parameters
    ----------
    patch : str
    model : str or AdmittanceModel
        Default Miki (flow resistivity and thickness free; passive at every
        frequency, unlike Delany–Bazley below its validity range).
    fixed : mapping, optional
        Model parameters held fixed (e.g. ``thickness``), m, N·s/m⁴, ….
    """

    kind = "absorber"

    def __init__(
        self,
        patch: str,
        model: str | AdmittanceModel = "miki",
        fixed: Mapping[str, float] | None = None,
    ):
        m = get_model(model) if isinstance(model, str) else model
        if fixed:
            m = m.fix(**fixed)
        super().__init__({patch: m}, overrides={"thickness": (0.002, 0.3)})
        self.target = patch


class Panel(ModelWall):
    """A flexible wall panel, ``Z = jωm + r + k/(jω)`` (cre.admittance.panel_model)."""

    kind = "panel"

    def __init__(self, patch: str):
        bounds = {"mass": (0.1, 100.0), "resistance": (1.0, 1e5), "stiffness": (1e2, 1e9)}
        super().__init__({patch: panel_model()}, overrides=bounds)
        self.target = patch


class AdmittanceModelFor(ModelWall):
    """A different or richer admittance model for an existing material.

    Parameters
    ----------
    material : str
    models : mapping of str to AdmittanceModel
        The new model of each of the material's patches (thicknesses fixed per
        patch, the free parameters shared).
    """

    kind = "admittance_model"

    def __init__(self, material: str, models: Mapping[str, AdmittanceModel], overrides=None):
        super().__init__(models, overrides=overrides)
        self.target = material

    @property
    def label(self):
        return f"model {self.model_name} for {self.target}"

    def applicable(self, problem, state):
        return set(self.patches) == set(problem.functional.materials.get(self.target, ()))

    def study_edits(self, values):
        free = {k: v for k, v in values.items() if k not in ("thickness", "air_gap_thickness")}
        return [material_edit(self.target, self.model_name, free)]

    def api_call(self, values):
        return (
            f"history.add(cre.diagnosis.AdmittanceModelFor({self.target!r}, models), "
            f"{ {k: number(v) for k, v in values.items()} })"
        )

    def relative_size(self, problem, state, values, resolution):
        # How far the new law moves the material's admittance from what it is.
        a = self.admittance(problem, self.vector(values))[0]
        idx = [problem.patch_names.index(p) for p in self.patches]
        change = np.abs(a * state.density_ratio[:, None] - state.admittance[:, idx])
        return _ratio(float(np.max(change)) * problem.rho_c, resolution.admittance)


class SpreadLeak(WallEffect):
    """A leak spread over a patch (along its seams): the mean admittance of one
    circular hole of area ``area`` shared out over the patch (cre.diagnosis.leak).
    A hole at a place is :class:`cre.diagnosis.Leak`.

    Parameters
    ----------
    patch : str
    length : float
        Wall thickness at the hole, m (default 1 mm of sheet metal).
    """

    kind = "leak"

    def __init__(self, patch: str, length: float = 1e-3):
        self.target = patch
        self.patches = (patch,)
        self.length = float(length)
        self.parameters = (
            EffectParameter(
                "area", "m²", 1e-3, 1e-6, 0.05, log=True, description="area of the hole"
            ),
        )

    @property
    def label(self) -> str:
        return f"leak spread over {self.target}"

    def admittance(self, problem, x):
        s = problem.model.patch_area(self.target)
        a, da = leak_admittance_and_derivative(
            problem.freqs, x[0], self.length, s, problem.model.fluid
        )
        return a[:, None], da[:, None, None]

    def study_edits(self, values):
        return [leak_edit(self.target, values["area"], self.length)]

    def api_call(self, values):
        return (
            f"history.add(cre.diagnosis.SpreadLeak({self.target!r}, length={self.length:g}),"
            f" {{'area': {number(values['area'])!r}}})"
        )


class SmoothWall(WallEffect):
    """A generic wall law for screening: ``ρc·a(f) = c₀ + c₁ f/f_c + c₂ f_c/f``.

    Three complex coefficients (six real parameters) cover a resistive
    absorber (``c₀``), a mass-like leak (``−j f_c/f``) and a stiffness-like
    panel below resonance (``+j f/f_c``), with one parameter set for all
    frequencies. Fitting it to every rigid patch is the screening step: unlike
    a free admittance per frequency, it cannot explain each frequency
    separately, so the right patch stands out. It is not offered as an effect.
    """

    kind = "absorber"

    def __init__(self, patches: Sequence[str], f_c: float, base: np.ndarray | None = None):
        self.patches = tuple(patches)
        self.target = "+".join(patches)
        self.f_c = float(f_c)
        #: The admittance the law corrects (m/(Pa·s) per diagnosis frequency; 0: rigid).
        self.base = None if base is None else np.asarray(base, dtype=complex)
        self.parameters = tuple(
            EffectParameter(f"{part}{b}", "", 0.0, -20.0, 20.0, scale=0.05)
            for b in range(3)
            for part in ("re", "im")
        )

    def applicable(self, problem, state):
        # Any undriven wall: a rigid one gets a law, a material's is corrected.
        return not set(self.patches) & set(problem.driven_patches())

    def basis(self, freqs):
        f = np.asarray(freqs) / self.f_c
        return np.stack([np.ones_like(f), f, 1.0 / f], axis=1)

    def admittance(self, problem, x):
        phi = self.basis(problem.freqs) / problem.rho_c
        c = x[0::2] + 1j * x[1::2]
        jac = np.zeros((len(problem.freqs), 1, 6), dtype=complex)
        jac[:, 0, 0::2] = phi
        jac[:, 0, 1::2] = 1j * phi
        a = phi @ c
        if self.base is not None:
            a = a + self.base
        return a[:, None], jac


def wall_candidates(problem: Problem, patches: Sequence[str]) -> list[Effect]:
    """Absorber, panel, a hole at a place and a leak spread over the patch, on each
    of ``patches``."""
    out: list[Effect] = []
    for p in patches:
        out += [Absorber(p), Panel(p), Leak(p), SpreadLeak(p)]
    return out
