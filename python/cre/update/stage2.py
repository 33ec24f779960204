"""Stage 2 of the two-stage CRE updating (paper (14), theory §8).

Fits the physical parameters of an admittance model to the stage-1
admittances of one material, or of a group of materials that share intrinsic
properties (the paper's backrest and cushion), by bounded nonlinear least
squares on ``ρc·(A_stage1 − A_model)``, weighted by the stage-1 uncertainty
when it is known, from several starting points. No finite-element solve.
"""

from __future__ import annotations

import warnings
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field

import numpy as np
import scipy.optimize as so
import scipy.stats as st

from cre.admittance import AdmittanceModel, ValidityRangeWarning
from cre.admittance.passivity import passive_bounds
from cre.fem.fluid import Fluid
from cre.reduced.blas import one_blas_thread
from cre.update.bounds import BoundHit, bounds_hit
from cre.update.layout import ParameterLayout
from cre.update.stage1 import Stage1Result


@dataclass
class ModelFit:
    """An admittance model fitted to stage-1 values.

    Attributes
    ----------
    label : str
        Name of the fit (model name, and the group for tied materials).
    layout : ParameterLayout
        The fitted parameters and the model of each material.
    values : dict of str to float
        Fitted value of each parameter (keys ``material.parameter``).
    ci95 : dict of str to (float, float)
        95 % confidence interval of each parameter.
    stderr : dict of str to float
        Standard error of each parameter.
    rss : float
        Weighted residual sum of squares.
    n_data, n_params : int
        Real residuals and free parameters.
    aic, bic : float
        Information criteria (lower is better).
    converged : bool
    message : str
    fluid : Fluid
    at_bounds : list of BoundHit
        Parameters that ended on a bound (:mod:`cre.update.bounds`).
    """

    label: str
    layout: ParameterLayout
    values: dict[str, float]
    ci95: dict[str, tuple[float, float]]
    stderr: dict[str, float]
    rss: float
    n_data: int
    n_params: int
    aic: float
    bic: float
    converged: bool
    message: str
    fluid: Fluid
    at_bounds: list[BoundHit] = field(default_factory=list)

    def admittance(self, freqs: np.ndarray, material: str | None = None) -> np.ndarray:
        """Smooth admittance of a material (m/(Pa·s)) at any frequency (Hz): the
        paper's frequency interpolation."""
        material = material or next(iter(self.layout.models))
        x = self.layout.vector(self.values)
        return self.layout.admittance(x, material, np.asarray(freqs, dtype=float), self.fluid)

    def to_dict(self) -> dict:
        """JSON-ready record."""
        return {
            "label": self.label,
            "materials": list(self.layout.models),
            "values": self.values,
            "ci95": {k: list(v) for k, v in self.ci95.items()},
            "stderr": self.stderr,
            "rss": self.rss,
            "n_data": self.n_data,
            "n_params": self.n_params,
            "aic": self.aic,
            "bic": self.bic,
            "converged": self.converged,
            "message": self.message,
            "at_bounds": [b.to_dict() for b in self.at_bounds],
        }


def fit_stage2(
    stage1: Stage1Result,
    models: Mapping[str, AdmittanceModel],
    tie: Sequence[Sequence[str]] = (),
    fluid: Fluid | None = None,
    start: Mapping[str, float] | None = None,
    n_starts: int = 8,
    seed: int = 0,
    weighted: bool = True,
    label: str | None = None,
) -> ModelFit:
    """Fit admittance models to the stage-1 values of one or several materials.

    Parameters
    ----------
    stage1 : Stage1Result
        Identified admittances (and uncertainties) per frequency.
    models : mapping of str to AdmittanceModel
        The model of each material to fit.
    tie : sequence of sequences of str
        Materials that share their parameters of the same name.
    fluid : Fluid, optional
        Fluid of the cavity and the pores (default air at 20 °C).
    start : mapping, optional
        First starting point (keys ``material.parameter``; defaults otherwise).
    n_starts : int
        Starting points in all: the given/default one, then random points
        drawn uniformly in the internal (log for σ) variables within bounds.
    seed : int
        Seed of those random points.
    weighted : bool
        Weight residuals by the stage-1 uncertainties where they are finite.
    label : str, optional
        Name of the fit in tables.

    Raises
    ------
    NotPassive
        If a model is passive over the band for none of its allowed values.

    Notes
    -----
    The fit stays where every model is passive over the stage-1 band
    (:func:`cre.admittance.passivity.passive_bounds`: the empirical models'
    flow resistivity is bounded by the band's lowest frequency), so that the
    fitted wall never gives energy to the cavity.
    """
    fluid = fluid or Fluid()
    unknown = [m for m in models if m not in stage1.materials]
    if unknown:
        raise ValueError(
            f"stage 1 has no values for material(s) {', '.join(unknown)}; "
            f"it identified {', '.join(stage1.materials)}"
        )
    passive = {m: passive_bounds(model, stage1.freqs, fluid) for m, model in models.items()}
    layout = ParameterLayout(models, tie, passive)
    empty = [p for p in layout.parameters if p.upper < p.lower]
    if empty:
        raise NotPassive(
            f"{label or _label(models, tie)} is not passive over "
            f"{stage1.freqs.min():g}-{stage1.freqs.max():g} Hz for any {empty[0].key} at or "
            f"above its lower bound {empty[0].lower:g} ({empty[0].passive.describe()})"
        )
    problem = _Residuals(layout, stage1, fluid, weighted)
    residual, residual_and_jac = problem.residual, problem.residual_and_jac

    lo, hi = layout.internal_bounds()
    starts = [layout.to_internal(layout.start(start or {}))]
    rng = np.random.default_rng(seed)
    finite_lo = np.where(np.isfinite(lo), lo, -10.0)
    finite_hi = np.where(np.isfinite(hi), hi, 10.0)
    for _ in range(max(n_starts - 1, 0)):
        starts.append(rng.uniform(finite_lo, finite_hi))
    # Empirical models warn outside their validity range at every evaluation;
    # record the warning once for the fit instead.
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always", ValidityRangeWarning)
        best = _best_start(starts, lo, hi, residual, lambda u: residual_and_jac(u)[1])
    x = layout.to_physical(best.x)
    r, jac = residual_and_jac(best.x)
    n, p = len(r), layout.size
    rss = float(r @ r)
    fit = _summarize(
        label or _label(models, tie), layout, x, best, jac, rss, n, p, problem.known_noise, fluid
    )
    validity = [w for w in caught if issubclass(w.category, ValidityRangeWarning)]
    if validity:
        fit.message += f"; note: {validity[-1].message}"
    fit.at_bounds = bounds_hit(layout, best.x)
    return fit


class NotPassive(ValueError):
    """A model that is active over the whole band for every allowed parameter value."""


class _Residuals:
    """The weighted residuals ``ρc·(A_model − A_stage1)`` of a fit and their Jacobian
    in the internal variables, real and imaginary parts per material in turn."""

    def __init__(self, layout: ParameterLayout, stage1: Stage1Result, fluid: Fluid, weighted: bool):
        self.layout, self.fluid = layout, fluid
        self.freqs = stage1.freqs
        self.rho_c = fluid.density * fluid.sound_speed
        self.targets, self.weights, self.sigma = {}, {}, {}
        self.known_noise = weighted
        for m in layout.models:
            self.targets[m] = stage1.admittance(m)
            sig = stage1.uncertainty(m) * self.rho_c
            ok = weighted and np.all(np.isfinite(sig)) and np.all(np.abs(sig) > 0)
            ones = np.ones(len(self.freqs))
            self.weights[m] = (1 / sig.real, 1 / sig.imag) if ok else (ones, ones)
            # The uncertainties the weights come from (m/(Pa·s)), None if unweighted.
            self.sigma[m] = sig / self.rho_c if ok else None
            self.known_noise = self.known_noise and ok

    def _weighted(self, m: str, difference: np.ndarray) -> list[np.ndarray]:
        """``ρc`` times an admittance difference of material ``m``, split into
        weighted real and imaginary parts: the residuals' layout."""
        wr, wi = self.weights[m]
        d = difference * self.rho_c
        return [wr * d.real, wi * d.imag]

    def residual(self, u: np.ndarray) -> np.ndarray:
        # Plain arithmetic: the optimizer asks for residuals at trial points
        # more often than for Jacobians, which only the dual numbers give.
        x = self.layout.to_physical(u)
        res = []
        for m in self.layout.models:
            a = self.layout.admittance(x, m, self.freqs, self.fluid)
            res += self._weighted(m, a - self.targets[m])
        return np.concatenate(res)

    def residual_and_jac(self, u: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        x = self.layout.to_physical(u)
        res, jac = [], []
        dx = self.layout.dphys_dinternal(x)
        rc = self.rho_c
        for m in self.layout.models:
            a, j = self.layout.admittance_and_jacobian(x, m, self.freqs, self.fluid)
            res += self._weighted(m, a - self.targets[m])
            wr, wi = self.weights[m]
            jac += [wr[:, None] * j.real * rc * dx, wi[:, None] * j.imag * rc * dx]
        return np.concatenate(res), np.vstack(jac)

    def target_change(self, shift: Mapping[str, np.ndarray]) -> np.ndarray:
        """The change of the residuals when the stage-1 admittances move by ``shift``."""
        out = []
        for m in self.layout.models:
            out += self._weighted(m, -np.asarray(shift[m], dtype=complex))
        return np.concatenate(out)

    def weight_change(self, r: np.ndarray, sigma_shift: Mapping[str, np.ndarray]) -> np.ndarray:
        """What moves the gradient ``Jᵀr`` as the residuals' change would, when the
        stage-1 uncertainties the weights come from change by ``sigma_shift``.

        ``r = w·d`` and ``J = w·∂d``, so relative weight changes ``ε = δw/w``
        change ``Jᵀr`` by ``Jᵀ(2ε·r)`` to first order; ``ε = −δσ/σ`` per part.
        Zero for a material fitted without weights. ``r``: the residuals at the fit.
        """
        eps = []
        n = len(self.freqs)
        for m in self.layout.models:
            sig = self.sigma[m]
            if sig is None:
                eps += [np.zeros(n), np.zeros(n)]
            else:
                ds = np.asarray(sigma_shift[m], dtype=complex)
                eps += [-ds.real / sig.real, -ds.imag / sig.imag]
        return 2.0 * np.concatenate(eps) * r


def parameter_shift(
    fit: ModelFit,
    stage1: Stage1Result,
    shift: Mapping[str, np.ndarray],
    weighted: bool = True,
    by_frequency: bool = False,
    uncertainty_shift: Mapping[str, np.ndarray] | None = None,
) -> dict[str, float] | dict[str, np.ndarray]:
    """First-order change of fitted parameters when the stage-1 admittances move.

    At the fit the gradient ``Jᵀr`` of ``½‖r‖²`` is zero. Moving the targets
    changes the residuals by ``δr`` (``J`` does not depend on them), so the
    parameters move by ``δu = −H⁻¹Jᵀδr`` with ``H`` the Hessian of ``½‖r‖²``,
    over the parameters not held at a bound. ``H`` is the central difference
    of the analytic gradient, not Gauss–Newton's ``JᵀJ``: a fit to noisy
    values has residuals whose curvature term is not negligible. This is how
    an error that the reduced basis leaves in the stage-1 admittances
    (:attr:`cre.update.Certificate.admittance_shift`) reaches the parameters.
    The basis also changes the stage-1 uncertainties, which weight a fit's
    residuals; changed weights change ``J`` too, and move the gradient as
    ``Jᵀ(2ε·r)`` does, with ``ε`` the relative weight changes
    (``uncertainty_shift``).

    Parameters
    ----------
    fit : ModelFit
        A fit made by :func:`fit_stage2` on ``stage1``.
    stage1 : Stage1Result
        The stage-1 values it was fitted to.
    shift : mapping of str to ndarray, shape (n_freqs,)
        Move of each fitted material's admittance, m/(Pa·s), at the stage-1 frequencies.
    weighted : bool
        As given to :func:`fit_stage2`.
    by_frequency : bool
        Return each frequency's part of the change instead of their sum (the
        change is linear in the shift): where a basis must improve.
    uncertainty_shift : mapping of str to ndarray, shape (n_freqs,), optional
        Change of each material's stage-1 uncertainties (complex, real and
        imaginary parts as in :attr:`Stage1Point.uncertainty`), which a
        weighted fit's weights come from
        (:attr:`cre.update.Certificate.uncertainty_shift`).

    Returns
    -------
    dict of str to float, or of str to ndarray, shape (n_freqs,)
        Change of each parameter, in its unit (keys ``material.parameter``).
    """
    layout = fit.layout
    missing = [m for m in layout.models if m not in shift]
    if missing:
        raise ValueError(f"no admittance shift for material(s) {', '.join(missing)}")
    problem = _Residuals(layout, stage1, fit.fluid, weighted)
    x = layout.vector(fit.values)
    u = layout.to_internal(x)
    lo, hi = layout.internal_bounds()
    free = ~(np.isclose(u, lo, rtol=0, atol=1e-10) | np.isclose(u, hi, rtol=0, atol=1e-10))

    def gradient(v):
        r, jac = problem.residual_and_jac(v)
        return jac[:, free].T @ r

    with warnings.catch_warnings():
        warnings.simplefilter("ignore", ValidityRangeWarning)  # the fit reported it
        residual, jac = problem.residual_and_jac(u)
        steps = 1e-6 * np.maximum(1.0, np.abs(u[free]))
        hess = np.empty((free.sum(), free.sum()))
        for k, (j, h) in enumerate(zip(np.flatnonzero(free), steps, strict=True)):
            e = np.zeros_like(u)
            e[j] = h
            hess[:, k] = (gradient(u + e) - gradient(u - e)) / (2 * h)
    # One column per frequency: each block of the residuals (a material's real
    # or imaginary parts) runs over the frequencies in order.
    change = problem.target_change(shift)
    if uncertainty_shift is not None:
        missing = [m for m in layout.models if m not in uncertainty_shift]
        if missing:
            raise ValueError(f"no uncertainty shift for material(s) {', '.join(missing)}")
        change = change + problem.weight_change(residual, uncertainty_shift)
    n = len(problem.freqs)
    parts = np.zeros((len(change), n))
    parts[np.arange(len(change)), np.arange(len(change)) % n] = change
    du = np.zeros((layout.size, n))
    du[free] = -np.linalg.lstsq(0.5 * (hess + hess.T), jac[:, free].T @ parts, rcond=None)[0]
    dx = layout.dphys_dinternal(x)[:, None] * du
    if by_frequency:
        return {p.key: dx[i] for i, p in enumerate(layout.parameters)}
    return layout.as_dict(dx.sum(axis=1))


def _best_start(starts, lo, hi, residual, jacobian):
    """The least-squares solution with the lowest cost over the starting points."""
    best = None
    with one_blas_thread():  # a few parameters: OpenBLAS's threads only slow it
        for u0 in starts:
            u0 = np.clip(u0, lo, hi)
            sol = so.least_squares(
                residual,
                u0,
                jac=jacobian,
                bounds=(lo, hi),
                method="trf",
                x_scale="jac",
                xtol=1e-14,
                ftol=1e-14,
                gtol=1e-14,
                max_nfev=2000,
            )
            if best is None or sol.cost < best.cost:
                best = sol
    return best


def _summarize(label, layout, x, sol, jac, rss, n, p, known_noise, fluid):
    """Confidence intervals from the Jacobian in internal variables."""
    dof = max(n - p, 1)
    # With stage-1 uncertainties as weights the residuals are in units of their
    # standard deviation; otherwise the variance is estimated from the fit.
    s2 = 1.0 if known_noise else rss / dof
    try:
        cov = s2 * np.linalg.pinv(jac.T @ jac)
        se_u = np.sqrt(np.maximum(np.diag(cov), 0.0))
    except np.linalg.LinAlgError:
        se_u = np.full(p, np.inf)
    q = st.t.ppf(0.975, dof)
    lo_u, hi_u = sol.x - q * se_u, sol.x + q * se_u
    ci, se = {}, {}
    for i, prm in enumerate(layout.parameters):
        if prm.log_scale:
            # An unconstrained parameter can have a log-interval too wide for exp.
            lo_i, hi_i = np.exp(np.clip([lo_u[i], hi_u[i]], -700.0, 700.0))
            se[prm.key] = float(x[i] * se_u[i])
        else:
            lo_i, hi_i = lo_u[i], hi_u[i]
            se[prm.key] = float(se_u[i])
        # An interval beyond a physical bound says the data do not constrain
        # the parameter there; report it within the bounds.
        ci[prm.key] = (float(max(lo_i, prm.lower)), float(min(hi_i, prm.upper)))
    loglik_term = n * np.log(max(rss, 1e-300) / n)
    return ModelFit(
        label=label,
        layout=layout,
        values=layout.as_dict(x),
        ci95=ci,
        stderr=se,
        rss=rss,
        n_data=n,
        n_params=p,
        aic=float(loglik_term + 2 * p),
        bic=float(loglik_term + p * np.log(n)),
        converged=bool(sol.success),
        message=str(sol.message),
        fluid=fluid,
    )


def _label(models, tie):
    names = sorted({m.name for m in models.values()})
    return "/".join(names) + (" (tied: " + "; ".join("+".join(g) for g in tie) + ")" if tie else "")
