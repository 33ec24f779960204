"""Sensor pressures, their sensitivities and the CRE's model-error term at many points.

At one frequency, with ``P = Z⁻¹F`` the forward field of each load case, the
pressure at a point ``x`` is ``p(x) = Π(x) P`` and its derivative with respect
to a parameter ``θ`` that moves the wall admittances ``a_m``, the sound speed
``c`` and the load gains ``g_l`` is

    ∂p(x)/∂θ = −Π(x) Z⁻¹ (jωρ Σ_m ∂a_m/∂θ B_m + 2ω²/c³ M₀ ∂c/∂θ) P + p(x) (∂g/∂θ)/g

one solve per parameter and load case per frequency, sampled at every point
by the rows ``Π(x)`` of the sensor operator. On a reduced basis ``V`` the
same algebra runs on ``Z_r = VᵀZV`` with the rows ``Π(x)V``: every point
costs one product with an r-vector.

The CRE widens the noise covariance by the model error ``βS`` of the less
reliable walls (theory §4, path (C)): ``S_kj = h_kᵀ B_L conj(h_j)`` with
``h_k = Z⁻¹Π(x_k)ᵀ``. On a reduced basis its diagonal over all points costs
one block solve per frequency, and each column one more solve.

A parameter is described by a :class:`cre.diagnosis.StateDerivative`: the
derivatives of the state's admittances, sound speed and load gains with
respect to it. A complex admittance ``a`` of a stage-1 unknown is two real
parameters, ``Re a`` (derivative 1 on its patches) and ``Im a`` (derivative j).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp

from cre.diagnosis.effects import StateDerivative
from cre.diagnosis.problem import ModelState
from cre.fem.model import AcousticModel
from cre.fem.sources import load_distribution
from cre.reduced.pathc import factor_system, real_times


@dataclass
class Sampled:
    """What a state predicts at every point, per frequency.

    Attributes
    ----------
    freqs : ndarray, shape (n_f,)
        Hz.
    pressure : ndarray of complex, shape (n_f, n_loads, n_points)
        Pressure per unit source of each load case (the FRFs), Pa per its unit.
    sensitivity : ndarray of complex, shape (n_f, n_loads, n_points, k)
        ``∂p/∂θ`` for each real parameter ``θ``.
    model_error : ModelError or None
        The CRE's ``S`` at these points (reduced path only).
    """

    freqs: np.ndarray
    pressure: np.ndarray
    sensitivity: np.ndarray
    model_error: ModelError | None = None

    @property
    def n_points(self) -> int:
        return self.pressure.shape[2]

    def rms_level(self) -> np.ndarray:
        """RMS of ``|p|`` over frequencies and load cases at each point (the FRFs' unit)."""
        return np.sqrt(np.mean(np.abs(self.pressure) ** 2, axis=(0, 1)))


class ModelError:
    """The CRE's ``S`` (n_points × n_points per frequency) between the sampled points.

    Its diagonal is computed at once; columns on demand, and kept.
    """

    def __init__(self, factors, rows: np.ndarray, less_reliable: np.ndarray):
        self._factors, self._rows, self._bl = factors, rows, less_reliable
        diag = []
        for factor in factors:
            h = factor.solve(np.ascontiguousarray(rows.T, dtype=complex))
            diag.append(np.real(np.sum(h * real_times(less_reliable, h.conj()), axis=0)))
        self.diagonal = np.array(diag)  # (n_f, n_points)
        self._columns: dict[int, np.ndarray] = {}

    def column(self, t: int) -> np.ndarray:
        """``S[:, t]`` at every frequency, (n_f, n_points)."""
        if t not in self._columns:
            out = []
            for factor in self._factors:
                h = factor.solve(self._rows[t][:, None].astype(complex))
                out.append(
                    real_times(self._rows, factor.solve(real_times(self._bl, h.conj())))[:, 0]
                )
            self._columns[t] = np.array(out)
        return self._columns[t]


class ReducedResponse:
    """Pressures, sensitivities and ``S`` at many points on a reduced basis.

    Parameters
    ----------
    functional : ReducedCreFunctional
        The study's reduced CRE: its basis, operators, load cases, density and
        less reliable walls. The basis must already hold the static corrections
        of every patch a parameter moves (build it with every patch).
    points : ndarray, shape (n_points, dim)
        m.
    """

    def __init__(self, functional, points: np.ndarray):
        self.functional = functional
        self.points = np.asarray(points, dtype=float)
        self.density = functional.model.fluid.density
        self.names = functional.model.patch_names
        self._size = -1

    def _refresh(self) -> None:
        # The basis is shared (a layout's functional built on it may grow it):
        # the operators and rows follow its current size.
        basis = self.functional.basis
        if basis.size != self._size:
            self.ops = self.functional.operators
            self.rows = np.ascontiguousarray(basis.sensor_operator_r(self.points))
            self._size = basis.size

    def sample(
        self, freqs, state: ModelState, derivative: StateDerivative, model_error: bool = False
    ) -> Sampled:
        """Pressures and sensitivities at the points for ``state`` at ``freqs`` (Hz)
        (the state's frequencies); ``S`` too with ``model_error``."""
        self._refresh()
        freqs = np.asarray(freqs, dtype=float)
        ops, rho = self.ops, self.density
        k = _n_parameters(derivative)
        n_l = ops.unit_loads.shape[1]
        pressure = np.empty((len(freqs), n_l, len(self.rows)), dtype=complex)
        sens = np.empty((len(freqs), n_l, len(self.rows), k), dtype=complex)
        factors = []
        for i, f in enumerate(freqs):
            omega = 2 * np.pi * f
            c = complex(state.sound_speed[i])
            factor = factor_system(ops, omega, state.admittance[i], c, rho, "lu")
            x = factor.solve((1j * omega * rho) * ops.unit_loads * state.load_gain[i])
            pressure[i] = real_times(self.rows, x).T
            rhs = np.zeros((len(x), n_l, k), dtype=complex)
            if derivative.admittance is not None:
                da = derivative.admittance[i]  # (n_patches, k)
                for m in np.flatnonzero(np.any(da != 0, axis=1)):
                    bx = real_times(ops.boundary_mass[int(m)], x)  # (r, n_l)
                    rhs += (1j * omega * rho) * bx[:, :, None] * da[m][None, None, :]
            if derivative.sound_speed is not None:
                mx = real_times(ops.mass, x) * (2 * omega**2 / c**3)
                rhs += mx[:, :, None] * derivative.sound_speed[i][None, None, :]
            dx = -factor.solve(rhs.reshape(len(x), -1)).reshape(len(x), n_l, k)
            if derivative.load_gain is not None:
                rel = derivative.load_gain[i] / state.load_gain[i][:, None]  # (n_l, k)
                dx += x[:, :, None] * rel[None, :, :]
            sens[i] = np.einsum("pr,rlk->lpk", self.rows, dx)
            factors.append(factor)
        error = ModelError(factors, self.rows, ops.less_reliable) if model_error else None
        return Sampled(freqs, pressure, sens, error)


#: Right-hand sides one factorization of ``Z`` is worth, in the choice between
#: the two ways of :class:`FullOrderResponse` (see there). Measured on the 3D
#: cabin (P2, 2 cores, a block of 65 columns against one): 52 at 21k unknowns,
#: 88 at 59k; the smaller is taken, as the factorization's share grows with size.
FACTORIZATION_IN_COLUMNS = 50


class FullOrderResponse:
    """Pressures and sensitivities at many points on the full-order model (no ``S``).

    Per frequency, either two factorizations (the forward fields, then every
    parameter's sensitivity field in one multi-column solve), or, with few
    points, one: ``Z`` is complex symmetric, so ``Π Z⁻¹ = (Z⁻¹Πᵀ)ᵀ`` and the
    sensitivities at the points are ``−(Z⁻¹Πᵀ)ᵀ r`` for each right-hand side
    ``r``, from the fields of the points solved beside the loads. The second
    is taken when its columns (loads and points) are fewer than the first's
    (loads and parameters) plus what one factorization costs in columns.
    """

    def __init__(self, model: AcousticModel, load_cases, points: np.ndarray):
        self.model = model
        self.loads = load_distribution(model, load_cases)  # (n_l, n_dofs)
        self.rows = model.sensor_operator(points)
        self._b = {}

    def _boundary_mass(self, m: int) -> sp.csc_matrix:
        if m not in self._b:
            self._b[m] = self.model.boundary_mass(self.model.patch_names[m])
        return self._b[m]

    def one_factorization(self, n_parameters: int) -> bool:
        """Whether :meth:`sample` solves for the points' fields beside the loads."""
        n_l, n_points = len(self.loads), self.rows.shape[0]
        return n_points <= n_l * n_parameters + FACTORIZATION_IN_COLUMNS

    def sample(
        self, freqs, state: ModelState, derivative: StateDerivative, model_error: bool = False
    ) -> Sampled:
        if model_error:
            raise ValueError("the CRE's model-error term at many points needs a reduced basis")
        model, rho = self.model, self.model.fluid.density
        freqs = np.asarray(freqs, dtype=float)
        names = model.patch_names
        k = _n_parameters(derivative)
        n_l, n_points = len(self.loads), self.rows.shape[0]
        one = self.one_factorization(k)
        rows_t = self.rows.T.toarray() if one else None  # (n_dofs, n_points)
        pressure = np.empty((len(freqs), n_l, n_points), dtype=complex)
        sens = np.empty((len(freqs), n_l, n_points, k), dtype=complex)
        m0 = model.unit_mass()
        for i, f in enumerate(freqs):
            omega = 2 * np.pi * f
            c = complex(state.sound_speed[i])
            adm = dict(zip(names, state.admittance[i], strict=True))
            loads = (1j * omega * rho) * self.loads.T * state.load_gain[i]
            if one:
                x = model.solve(f, np.hstack([loads, rows_t]), adm, sound_speed=c)
                p, g = x[:, :n_l], x[:, n_l:]
            else:
                p = model.solve(f, loads, adm, sound_speed=c)  # (n_dofs, n_l)
            pressure[i] = (self.rows @ p).T
            rhs = np.zeros((model.n_dofs, n_l, k), dtype=complex)
            if derivative.admittance is not None:
                da = derivative.admittance[i]
                for m in np.flatnonzero(np.any(da != 0, axis=1)):
                    bp = self._boundary_mass(int(m)) @ p
                    rhs += (1j * omega * rho) * bp[:, :, None] * da[m][None, None, :]
            if derivative.sound_speed is not None:
                mp = (m0 @ p) * (2 * omega**2 / c**3)
                rhs += mp[:, :, None] * derivative.sound_speed[i][None, None, :]
            if one:
                sens[i] = -np.stack([g.T @ rhs[:, j, :] for j in range(n_l)])
            else:
                dp = -model.solve(f, rhs.reshape(model.n_dofs, -1), adm, sound_speed=c)
                dp = dp.reshape(model.n_dofs, n_l, k)
                sens[i] = np.stack([(self.rows @ dp[:, j, :]) for j in range(n_l)])
            if derivative.load_gain is not None:
                rel = derivative.load_gain[i] / state.load_gain[i][:, None]  # (n_l, k)
                sens[i] += pressure[i][:, :, None] * rel[:, None, :]
        return Sampled(freqs, pressure, sens, None)


def _n_parameters(derivative: StateDerivative) -> int:
    for part in (derivative.admittance, derivative.sound_speed, derivative.load_gain):
        if part is not None:
            return part.shape[-1]
    raise ValueError("a derivative with no part: nothing moves")


def unknown_derivative(patch_names, freqs, unknowns, rho_c: float) -> StateDerivative:
    """Real parameters ``(Re x, Im x)`` of each stage-1 unknown, ``x = ρc·a``.

    Parameters
    ----------
    patch_names : sequence of str
        The model's patches, in its order.
    freqs : ndarray
        Hz.
    unknowns : mapping of str to sequence of str
        Unknown -> its patches.
    rho_c : float
        Pa·s/m.
    """
    names = list(patch_names)
    d = np.zeros((len(freqs), len(names), 2 * len(unknowns)), dtype=complex)
    for q, patches in enumerate(unknowns.values()):
        for p in patches:
            d[:, names.index(p), 2 * q] = 1.0 / rho_c
            d[:, names.index(p), 2 * q + 1] = 1j / rho_c
    return StateDerivative(admittance=d)
