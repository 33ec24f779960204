"""The 95 % intervals a layout would give: stage 1's admittances and stage 2's parameters.

Three ways to predict stage 1's standard deviations, from the cheapest:

- the information of :mod:`cre.plan.information` (Fisher or CRE) on the
  sampled sensitivities: what drives the selection, and what random layouts
  are scored with;
- the CRE itself (:func:`cre_stage1`): a functional with the layout's
  microphones and σ, data that the nominal model predicts exactly, and
  stage 1's covariance ``βH⁻¹`` from the CRE's exact Hessian at the nominal
  admittances — what ``cre update``'s stage 1 would report if its solution
  sat at the nominal values.

Stage 2's intervals are those :func:`cre.update.fit_stage2` reports for stage-1
values on the nominal model with those standard deviations.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import scipy.stats as st

from cre.plan.information import covariance
from cre.plan.target import MaterialModel, fit_to, relative_scale, stage1_result
from cre.reduced import ReducedCreFunctional
from cre.reduced.pathc import factor_system

#: The standard deviation (in ``ρc·a``) given to a stage-1 value the layout does
#: not identify, so that stage 2 gives it no weight rather than an undefined one.
NO_INFORMATION = 1e3


@dataclass
class Stage2Interval:
    """One stage-2 parameter's predicted interval.

    Attributes
    ----------
    value : float
        The nominal value.
    ci95 : (float, float)
        The interval stage 2 reports (within the parameter's bounds).
    relative_width : float
        ``2 t σ_u`` in relative units (``ln θ`` or ``θ/|θ₀|``), before the bounds
        cut it: what the data determine.
    """

    value: float
    ci95: tuple[float, float]
    relative_width: float


@dataclass
class LayoutPrediction:
    """What a layout predicts.

    Attributes
    ----------
    name : str
    n_microphones : int
    method : str
        How stage 1's deviations were predicted.
    stage1_sigma : dict of str to ndarray of complex, shape (n_f,)
        ``σ_re + jσ_im`` of each unknown's admittance, m/(Pa·s) (inf: not identified).
    stage2 : dict of str to Stage2Interval
        Keyed ``material: parameter``.
    positions : list of str
        The microphones' names.
    """

    name: str
    n_microphones: int
    method: str
    stage1_sigma: dict[str, np.ndarray]
    stage2: dict[str, Stage2Interval] = field(default_factory=dict)
    positions: list[str] = field(default_factory=list)

    def stage1_width(self, nominal: dict[str, np.ndarray], rho_c: float) -> dict[str, float]:
        """Median over frequencies of the 95 % half-width of ``|ρc·a|``, per unknown."""
        out = {}
        for u, s in self.stage1_sigma.items():
            out[u] = float(np.median(1.96 * np.abs(s) * rho_c))
        return out


def stage1_from_information(information: np.ndarray, unknowns, rho_c: float):
    """Stage-1 ``σ_re + jσ_im`` (m/(Pa·s)) per unknown from the per-frequency information
    in ``(Re x, Im x)``, ``x = ρc·a``."""
    cov = covariance(information, shared=False)
    sd = np.sqrt(np.diagonal(cov, axis1=1, axis2=2)) / rho_c
    return {u: sd[:, 2 * q] + 1j * sd[:, 2 * q + 1] for q, u in enumerate(unknowns)}


def stage2_intervals(
    freqs, nominal, sigma, models: list[MaterialModel], fluid
) -> dict[str, Stage2Interval]:
    """Stage 2's intervals for stage-1 values ``nominal`` with deviations ``sigma``."""
    rho_c = fluid.density * fluid.sound_speed
    out = {}
    for mm in models:
        sd = {}
        for u in mm.unknowns:
            s = np.asarray(sigma[u], dtype=complex)
            re = np.where(np.isfinite(s.real), s.real, NO_INFORMATION / rho_c)
            im = np.where(np.isfinite(s.imag), s.imag, NO_INFORMATION / rho_c)
            sd[u] = np.minimum(re, NO_INFORMATION / rho_c) + 1j * np.minimum(
                im, NO_INFORMATION / rho_c
            )
        s1 = stage1_result(freqs, {u: nominal[u] for u in mm.unknowns}, sd)
        fit = fit_to(s1, mm, fluid)
        layout = fit.layout
        x = layout.vector(fit.values, check=False)
        scale = relative_scale(layout, x)
        q = st.t.ppf(0.975, max(fit.n_data - fit.n_params, 1))
        for i, key in enumerate(layout.names):
            se = fit.stderr[key] / scale[i]
            out[f"{mm.material}: {key}"] = Stage2Interval(
                fit.values[key], fit.ci95[key], float(2 * q * se)
            )
    return out


def cre_stage1(functional, freqs, admittance: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
    """Stage-1 ``σ_re + jσ_im`` (m/(Pa·s)) per unknown from the CRE's exact Hessian.

    Parameters
    ----------
    functional : CreFunctional or ReducedCreFunctional
        With the layout's microphones and noise levels.
    freqs : ndarray
        Hz.
    admittance : dict of str to ndarray
        The nominal admittance of each unknown (the functional's materials) at ``freqs``.
    """
    rho_c = functional.model.fluid.density * functional.model.fluid.sound_speed
    names = list(functional.materials)
    out = {u: np.empty(len(freqs), dtype=complex) for u in names}
    for i, f in enumerate(freqs):
        a = {u: complex(admittance[u][i]) for u in names}
        data = nominal_pressures(functional, f, a)
        res = functional.evaluate(f, data, a, hessian=True)
        hess = 0.5 * (res.hessian + res.hessian.T) / rho_c**2
        cov = functional.beta * np.linalg.pinv(hess) if np.isfinite(hess).all() else None
        for q, u in enumerate(names):
            if cov is None or np.linalg.cond(hess) > 1e13:
                out[u][i] = complex(np.inf, np.inf)
            else:
                out[u][i] = (
                    complex(
                        np.sqrt(max(cov[2 * q, 2 * q], 0.0)),
                        np.sqrt(max(cov[2 * q + 1, 2 * q + 1], 0.0)),
                    )
                    / rho_c
                )
    return out


def nominal_pressures(functional, frequency: float, admittance: dict[str, complex]) -> np.ndarray:
    """``p₀ = ΠZ⁻¹F`` of the functional's own model at its sensors, (n_loads, n_sensors),
    for the admittance of each of its materials: data that it explains exactly."""
    a = functional.admittance_vector(admittance)
    c = complex(functional.model.fluid.sound_speed)
    return _pressures(functional, frequency, a, c, np.ones(functional.n_loads))


def state_pressures(functional, freqs, state) -> np.ndarray:
    """``p₀`` of a :class:`cre.diagnosis.ModelState` at the functional's sensors,
    (n_freqs, n_loads, n_sensors)."""
    return np.array(
        [
            _pressures(functional, f, state.admittance[i], state.sound_speed[i], state.load_gain[i])
            for i, f in enumerate(freqs)
        ]
    )


def _pressures(functional, frequency, a, c, gain) -> np.ndarray:
    model = functional.model
    omega = 2 * np.pi * frequency
    rho = model.fluid.density
    if isinstance(functional, ReducedCreFunctional):
        ops = functional.operators
        factor = factor_system(ops, omega, a, complex(c), rho, "lu")
        x = factor.solve((1j * omega * rho) * ops.unit_loads * gain)
        return (ops.sensors @ x).T
    table = dict(zip(model.patch_names, a, strict=True))
    p = model.solve(
        frequency, (1j * omega * rho) * functional.loads.T * gain, table, sound_speed=complex(c)
    )
    return np.asarray(functional.sensor_matrix @ p).T
