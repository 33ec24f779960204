"""Stage 1 of the two-stage CRE updating (paper section 2.1, theory §8).

At each updating frequency, the complex admittance of every material that
minimizes ``e²``, with no admittance model: two real unknowns per material,
``Re a ≥ 0``, in normalized units ``ρc·a``. Frequencies are solved in order,
each warm-started from its neighbour's solution.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field

import numpy as np
import scipy.optimize as so

from cre.functional import CreFunctional
from cre.reduced.blas import one_blas_thread
from cre.update.operating_point import OperatingPoint, values_at


@dataclass
class Stage1Point:
    """The stage-1 result at one frequency.

    Attributes
    ----------
    frequency : float
        Hz.
    admittance : dict of str to complex
        Identified admittance per material, m/(Pa·s).
    uncertainty : dict of str to complex
        Standard deviation of the real and imaginary parts (as ``σ_re + jσ_im``),
        m/(Pa·s), from the exact curvature of ``e²`` at the solution; NaN when
        it could not be estimated (singular curvature).
    e2 : float
        ``e²`` at the solution (summed over load cases).
    e2_start : float
        ``e²`` at the starting point.
    noise_floor : float
        Expected ``e²`` of a correct model (per load case × load cases).
    iterations, evaluations : int
        Optimizer iterations and CRE evaluations (each one factorization).
    seconds : float
        Wall-clock time.
    converged : bool
        Whether the optimizer met its convergence criterion.
    message : str
        The optimizer's own words.
    gain : tuple of complex
        Per load case, the gain fitted with the admittances for a load of
        unknown gain (``functional.free_gain``), 1 for the others; empty when
        every gain is known. For FRFs per volt it is the source's volume
        velocity (or patch velocity) per volt.
    gain_uncertainty : tuple of complex
        Per load case, the standard deviations of ``ln|g|`` (real part) and of
        the phase of ``g`` in radians (imaginary part) of a fitted gain, NaN
        for a known one (empty with the gains).
    data_level : float
        The level the measurements were divided by (see
        :meth:`cre.functional.CreFunctional.set_data_level`; 1: as measured):
        ``e2`` and ``noise_floor`` are of the data so expressed.
    """

    frequency: float
    admittance: dict[str, complex]
    uncertainty: dict[str, complex]
    e2: float
    e2_start: float
    noise_floor: float
    iterations: int
    evaluations: int
    seconds: float
    converged: bool
    message: str
    gain: tuple[complex, ...] = ()
    gain_uncertainty: tuple[complex, ...] = ()
    data_level: float = 1.0

    def to_dict(self) -> dict:
        """JSON-ready record (complex numbers as [re, im])."""

        def c(z):
            return [_finite_or_none(np.real(z)), _finite_or_none(np.imag(z))]

        return {
            "frequency": self.frequency,
            "admittance": {k: c(v) for k, v in self.admittance.items()},
            "uncertainty": {k: c(v) for k, v in self.uncertainty.items()},
            "e2": self.e2,
            "e2_start": self.e2_start,
            "noise_floor": _finite_or_none(self.noise_floor),
            "iterations": self.iterations,
            "evaluations": self.evaluations,
            "seconds": self.seconds,
            "converged": self.converged,
            "message": self.message,
            "gain": [c(g) for g in self.gain],
            "gain_uncertainty": [c(g) for g in self.gain_uncertainty],
            "data_level": self.data_level,
        }

    @classmethod
    def from_dict(cls, d: Mapping) -> Stage1Point:
        def z(v):
            return complex(*(np.nan if x is None else x for x in v))

        return cls(
            frequency=float(d["frequency"]),
            admittance={k: z(v) for k, v in d["admittance"].items()},
            uncertainty={k: z(v) for k, v in d["uncertainty"].items()},
            noise_floor=np.nan if d["noise_floor"] is None else float(d["noise_floor"]),
            gain=tuple(z(g) for g in d.get("gain", ())),
            gain_uncertainty=tuple(z(g) for g in d.get("gain_uncertainty", ())),
            data_level=float(d.get("data_level", 1.0)),
            **{
                k: d[k]
                for k in (
                    "e2",
                    "e2_start",
                    "iterations",
                    "evaluations",
                    "seconds",
                    "converged",
                    "message",
                )
            },
        )


def _finite_or_none(x) -> float | None:
    """JSON has no NaN: an unknown value is written as null."""
    x = float(x)
    return x if np.isfinite(x) else None


@dataclass
class Stage1Result:
    """Stage-1 admittances over the updating frequencies."""

    points: list[Stage1Point]
    materials: list[str] = field(default_factory=list)

    @property
    def freqs(self) -> np.ndarray:
        return np.array([p.frequency for p in self.points])

    def admittance(self, material: str) -> np.ndarray:
        """Identified admittance of a material at every frequency, m/(Pa·s)."""
        return np.array([p.admittance[material] for p in self.points])

    def uncertainty(self, material: str) -> np.ndarray:
        """``σ_re + jσ_im`` of a material's admittance at every frequency."""
        return np.array([p.uncertainty[material] for p in self.points])

    def gains(self) -> np.ndarray:
        """The fitted gains, (n_freqs, n_loads) (empty columns when all are known)."""
        return np.array([p.gain for p in self.points], dtype=complex)

    @property
    def all_converged(self) -> bool:
        return all(p.converged for p in self.points)


@dataclass(frozen=True)
class Stage1Options:
    """Convergence criterion and limits of the stage-1 optimizer.

    ``gtol`` applies to the projected gradient of ``e²/e²_start`` with respect
    to ``ρc·a``; ``ftol`` to its relative decrease per iteration.
    """

    gtol: float = 1e-10
    ftol: float = 1e-14
    max_iterations: int = 200
    uncertainty: bool = True


def stage1(
    functional: CreFunctional,
    point: OperatingPoint,
    options: Stage1Options | None = None,
    done: Mapping[float, Stage1Point] | None = None,
    on_point: Callable[[Stage1Point], None] | None = None,
    starts: Mapping[float, Mapping[str, complex]] | None = None,
) -> Stage1Result:
    """Identify one complex admittance per material at every frequency.

    Parameters
    ----------
    functional : CreFunctional
        The CRE of the model (its materials are the unknowns).
    point : OperatingPoint
        The updating frequencies (Hz, in the order they are solved), the
        measured FRFs there, shape (n_freqs, n_loads, n_sensors), and the
        start: the admittance of each material at the first frequency
        (m/(Pa·s); later frequencies start from the previous solution), the
        admittances of the patches that are not updated (``fixed``) and the
        sound speed (default: the fluid's). Its ``load_gain`` must be None:
        stage 1 fits or keeps the gains as the functional says.
    options : Stage1Options, optional
        Convergence criterion.
    done : mapping of float to Stage1Point, optional
        Points already computed (from checkpoints): reused, not recomputed.
    on_point : callable, optional
        Called with each new point (to checkpoint it, or to drive a progress bar).
    starts : mapping of float to mapping of str to complex, optional
        Starting admittances per frequency (Hz), e.g. an earlier run's result
        on a slightly different model; they replace the neighbour's solution
        at the frequencies they cover.
    """
    options = options or Stage1Options()
    freqs, measured, sound_speed = point.freqs, point.measured, point.sound_speed
    if point.load_gain is not None:
        raise ValueError("stage 1 takes no load gains: the functional fits or keeps them")
    if measured.ndim != 3 or measured.shape[0] != len(freqs):
        raise ValueError(
            f"measurements have shape {measured.shape}; expected ({len(freqs)} frequencies, "
            f"{functional.n_loads} load cases, {functional.n_sensors} sensors)"
        )
    materials = list(functional.materials)
    missing = [m for m in materials if m not in point.admittance]
    if missing:
        raise ValueError(f"no starting admittance for material(s) {', '.join(missing)}")
    for f, given in (starts or {}).items():
        missing = [m for m in materials if m not in given]
        if missing:
            raise ValueError(
                f"the start at {f:g} Hz has no admittance for material(s) {', '.join(missing)}"
            )
    start = {m: point.admittance[m] for m in materials}
    current = values_at(start, freqs[0]) if len(freqs) else {}
    points = []
    for i, f in enumerate(freqs):
        if done and float(f) in done:
            solved = done[float(f)]
        else:
            if starts and float(f) in starts:
                current = {m: complex(starts[float(f)][m]) for m in materials}
            solved = _solve_one(
                functional, f, measured[i], current, point.fixed_at(f), options, sound_speed
            )
            if on_point is not None:
                on_point(solved)
        points.append(solved)
        current = dict(solved.admittance)
    return Stage1Result(points, materials)


def _solve_one(functional, frequency, measured, start, fixed, options, sound_speed):
    rho_c = functional.model.fluid.density * functional.model.fluid.sound_speed
    # The functional's order: that of its gradients and Hessian.
    materials = list(functional.materials)
    t0 = time.perf_counter()
    count = {"n": 0}

    def unpack(x):
        return {m: (x[2 * k] + 1j * x[2 * k + 1]) / rho_c for k, m in enumerate(materials)}

    def evaluate(x, hessian=False):
        count["n"] += 1
        return functional.evaluate(
            frequency, measured, unpack(x), fixed=fixed, sound_speed=sound_speed, hessian=hessian
        )

    x0 = np.ravel([[start[m].real * rho_c, start[m].imag * rho_c] for m in materials])
    x0[0::2] = np.maximum(x0[0::2], 0.0)
    if functional.free_gain and all(functional.free_gain):
        # FRFs per volt: expressed per unit source at the gains of the start.
        count["n"] += 1
        functional.set_data_level(frequency, measured, unpack(x0), fixed, sound_speed)
    first = evaluate(x0)
    # Scale by the weighted energy of the data, not by e²(start): a warm start
    # can already sit at the rounding floor of e², and dividing by it would
    # turn rounding noise into an objective of order one.
    meas = np.asarray(measured)
    scale = functional.beta * float(np.sum(functional.weights * np.abs(meas) ** 2))
    scale = scale if scale > 0 else max(first.total, 1.0)

    def fun(x):
        res = evaluate(x)
        grad = np.ravel([res.grad_material[m] for m in materials]) / rho_c
        return res.total / scale, grad / scale

    bounds = [(0.0, None), (None, None)] * len(materials)
    # Two parameters per material: OpenBLAS's threads only slow the optimizer's
    # algebra; the core's factorizations do not use BLAS.
    with one_blas_thread():
        sol = so.minimize(
            fun,
            x0,
            jac=True,
            method="L-BFGS-B",
            bounds=bounds,
            options={
                "gtol": options.gtol,
                "ftol": options.ftol,
                "maxiter": options.max_iterations,
            },
        )
    free = any(functional.free_gain)
    final = evaluate(sol.x, hessian=options.uncertainty and not free)
    n_free = sum(functional.free_gain)
    sigma_gain = np.full(2 * n_free, np.nan)
    if not options.uncertainty:
        sigma = np.full(sol.x.shape, np.nan)
    elif free:
        joint = joint_uncertainty(
            functional, frequency, measured, unpack(sol.x), fixed, sound_speed, final
        )
        sigma, sigma_gain = joint[: len(sol.x)], joint[len(sol.x) :]
    else:
        sigma = admittance_uncertainty(final.hessian, final.total, functional)
    gains, gain_sigma = (), ()
    if free:
        gains = tuple(complex(g) for g in final.gain)
        it = iter(sigma_gain.reshape(-1, 2))
        gain_sigma = tuple(
            complex(*next(it)) if f else complex(np.nan, np.nan) for f in functional.free_gain
        )
    return Stage1Point(
        frequency=float(frequency),
        admittance=unpack(sol.x),
        uncertainty={m: complex(sigma[2 * k], sigma[2 * k + 1]) for k, m in enumerate(materials)},
        e2=final.total,
        e2_start=first.total,
        noise_floor=float(final.noise_floor * functional.n_loads),
        iterations=int(sol.nit),
        evaluations=count["n"],
        seconds=time.perf_counter() - t0,
        converged=bool(sol.success),
        message=str(sol.message),
        gain=gains,
        gain_uncertainty=gain_sigma,
        data_level=functional.data_level.get(float(frequency), 1.0),
    )


#: Relative step of the central differences of the joint Hessian: the error of
#: the exact gradients is at rounding level, so h ≈ ε^(1/3) balances the
#: O(h²) truncation against the O(ε/h) rounding.
JOINT_STEP = 1e-5


def joint_uncertainty(
    functional, frequency, measured, admittance, fixed, sound_speed, final
) -> np.ndarray:
    """Standard deviations of ``ρc·a`` (m/(Pa·s) after division by ρc) of every
    material and of ``(ln|g|, arg g)`` of every free gain, from the joint Hessian
    of ``e²`` in all of them at the stage-1 solution.

    The fitted gains make the admittances less certain than the curvature in
    them alone says: the covariance is that of the joint fit. The Hessian is
    made of central differences of the exact gradients (theory §5) with the
    gains held at their fitted values ``final.gain``, two evaluations per
    real unknown.
    """
    fluid = functional.model.fluid
    rho_c = fluid.density * fluid.sound_speed
    materials = list(functional.materials)
    free = [k for k, f in enumerate(functional.free_gain) if f]
    base_gain = np.asarray(final.gain, dtype=complex)
    x0 = np.ravel([[admittance[m].real * rho_c, admittance[m].imag * rho_c] for m in materials])
    n_a = len(x0)
    n = n_a + 2 * len(free)

    def gradient(dx):
        a = {
            m: complex(x0[2 * k] + dx[2 * k], x0[2 * k + 1] + dx[2 * k + 1]) / rho_c
            for k, m in enumerate(materials)
        }
        eps = dx[n_a:].reshape(-1, 2)
        gain = base_gain.copy()
        for j, load in enumerate(free):
            gain[load] *= np.exp(complex(*eps[j]))
        res = functional.evaluate(
            frequency,
            measured,
            a,
            fixed=fixed,
            sound_speed=sound_speed,
            load_gain=gain,
            fit_gain=False,
        )
        g_a = np.ravel([res.grad_material[m] for m in materials]) / rho_c
        # With g = g₀ e^η, ∂/∂η at η = 0 is the derivative for a load scaled by 1 + ε.
        return np.concatenate([g_a, res.grad_load[free].ravel()])

    steps = np.full(n, JOINT_STEP)
    steps[:n_a] *= np.maximum(np.abs(x0), 1e-3)
    hess = np.empty((n, n))
    for k in range(n):
        dx = np.zeros(n)
        dx[k] = steps[k]
        hess[:, k] = (gradient(dx) - gradient(-dx)) / (2 * steps[k])
    sigma = curvature_uncertainty(hess, final.total, functional)
    sigma[:n_a] /= rho_c
    return sigma


def admittance_uncertainty(hess: np.ndarray, total: float, functional) -> np.ndarray:
    """Stage 1's standard deviations of ``Re a, Im a`` per material in turn
    (m/(Pa·s)) from the Hessian of ``e²`` in them at the minimum, where
    ``e² = total``: :func:`curvature_uncertainty` in ``x = ρc·a`` and back."""
    fluid = functional.model.fluid
    rho_c = fluid.density * fluid.sound_speed
    return curvature_uncertainty(hess / rho_c**2, total, functional) / rho_c


def curvature_uncertainty(hess: np.ndarray, total: float, functional) -> np.ndarray:
    """Standard deviations of ``x = ρc·a`` from the Hessian of ``e²`` in ``x``
    at the minimum, where ``e² = total`` (Pa², summed over the loads).

    With ``W = 1/σ²`` (σ² the variance of the complex noise), ``e²/β`` is a
    generalized least-squares misfit whose curvature gives the covariance
    ``β H⁻¹``. Without known noise (``W = I``) the covariance is scaled by the
    noise variance estimated from the residual, ``(e²/β) / (n_data − n_x/2)``.
    The Hessian is the exact one of the evaluation (symmetric to rounding);
    it was the central differences of the gradient, four evaluations per
    material, before 2026-12-16.
    """
    n = len(hess)
    hess = 0.5 * (hess + hess.T)
    beta = functional.beta
    try:
        cov = beta * np.linalg.inv(hess)
    except np.linalg.LinAlgError:
        return np.full(n, np.nan)
    if np.all(functional.weights == 1.0):
        n_data = functional.n_loads * functional.n_sensors
        dof = max(n_data - n / 2, 1.0)
        cov *= (total / max(beta, 1e-300)) / dof
    diag = np.diag(cov)
    return np.where(diag > 0, np.sqrt(np.abs(diag)), np.nan)
