"""The information a set of microphones gives on the parameters, and what one more adds.

Microphone ``k`` measures ``p_k`` (complex, one per load case and frequency)
with noise of variance ``σ_k²``. Two covariances of the data are offered:

- ``"fisher"``: the noise alone, ``diag(σ²)``: the linearized Fisher
  information of the forward model, ``I = 2 Re(Jᴴ diag(σ⁻²) J)``;
- ``"cre"``: the CRE's own, ``A = diag(σ²) + βS`` (theory §4, path (C)):
  the model error of the less reliable walls makes microphones that see the
  same walls less independent. With data that the nominal model predicts
  exactly, the Hessian of ``e² = β dᴴA⁻¹d`` is ``2β Re(JᴴA⁻¹J)``, so stage 1's
  covariance ``βH⁻¹`` is exactly ``(2 Re(JᴴA⁻¹J))⁻¹``: this information.

Given a set ``T``, a new microphone ``c`` adds its *innovation*: with the
Cholesky factor ``L`` of ``A_TT`` and ``w = L⁻¹A_Tc``, its conditional variance
``s_c = A_cc − ‖w‖²`` and its conditional sensitivity ``u_c = J_c − wᴴL⁻¹J_T``,
and the information grows by ``2 Re(u_cᴴu_c)/s_c``: a rank-2 update per load
case and frequency (the real and imaginary parts of one complex datum).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.linalg as sla

from cre.plan.response import Sampled

INFORMATION_KINDS = ("cre", "fisher")

#: Prior information added to every parameter (variance 10⁶ in the parameters'
#: normalized units: ρc·a for admittances, relative for a model's parameters),
#: so that the criterion of a set that does not identify everything yet is finite.
PRIOR = 1e-6


@dataclass
class Design:
    """What a selection works on.

    Attributes
    ----------
    sampled : Sampled
        Pressures and sensitivities at every point (kept sensors first).
    sigma : ndarray, shape (n_points,)
        Noise level of a microphone at each point, in the FRFs' unit.
    beta : float
        The CRE's ``β`` (0 for the Fisher information).
    shared : bool
        Whether the parameters are the same at every frequency (a model's, stage
        2) or separate at each (the stage-1 admittances).
    """

    sampled: Sampled
    sigma: np.ndarray
    beta: float
    shared: bool

    @property
    def n_parameters(self) -> int:
        return self.sampled.sensitivity.shape[-1]

    def variance(self) -> np.ndarray:
        """``A_kk`` at every frequency and point, (n_f, n_points)."""
        noise = np.broadcast_to(self.sigma**2, (len(self.sampled.freqs), len(self.sigma)))
        if self.beta == 0 or self.sampled.model_error is None:
            return np.array(noise)
        return noise + self.beta * self.sampled.model_error.diagonal


@dataclass
class Conditioned:
    """A set's information and every point's innovation given the set.

    Attributes
    ----------
    information : ndarray, shape (n_f, k, k)
        Per frequency, the information of the set.
    increments : ndarray, shape (n_f, n_points, k, q)
        Real factors ``U`` with ``U Uᵀ`` the information a point would add
        (``q = 2 n_loads``); zero for points of the set.
    """

    information: np.ndarray
    increments: np.ndarray


def whiten(
    vectors: np.ndarray,
    variance: np.ndarray,
    sigma: np.ndarray,
    beta: float,
    model_error,
    chosen: list[int],
) -> tuple[np.ndarray, np.ndarray]:
    """The data of a set whitened by its covariance, and every point's innovation.

    Parameters
    ----------
    vectors : ndarray of complex, shape (n_f, n_loads, n_points, m)
        What each datum carries: sensitivities, residuals.
    variance : ndarray, shape (n_f, n_points)
        ``A_kk`` of every point.
    sigma : ndarray, shape (n_points,)
        The noise levels.
    beta : float
        The weight of the model error (0: noise alone).
    model_error : ModelError or None
    chosen : list of int
        The set ``T``.

    Returns
    -------
    set_part : ndarray, shape (n_f, n_loads, |T|, m)
        ``L⁻¹ v_T``, with ``L Lᴴ = A_TT``.
    innovation : ndarray, shape (n_f, n_loads, n_points, m)
        ``(v_c − wᴴ L⁻¹ v_T)/√s_c`` for every point ``c`` (zero for points of ``T``).
    """
    n_f, n_l, n_p, m = vectors.shape
    chosen = list(chosen)
    set_part = np.zeros((n_f, n_l, len(chosen), m), dtype=complex)
    out = np.empty_like(vectors)
    use_s = beta != 0 and model_error is not None and len(chosen) > 0
    columns = np.array([model_error.column(t) for t in chosen]) if use_s else None
    for i in range(n_f):
        v = vectors[i]  # (n_l, n_p, m)
        if not chosen:
            out[i] = v / np.sqrt(variance[i])[None, :, None]
            continue
        a_tt = np.diag(sigma[chosen] ** 2).astype(complex)
        a_tc = np.zeros((len(chosen), n_p), dtype=complex)
        if use_s:
            # column(t) is S[:, t]; row t of A_Tc is S[t, :] = conj(S[:, t]).
            a_tc = beta * columns[:, i, :].conj()
            a_tt = a_tt + a_tc[:, chosen]
            a_tt = 0.5 * (a_tt + a_tt.conj().T)
        chol = np.linalg.cholesky(a_tt)
        w = sla.solve_triangular(chol, a_tc, lower=True)
        cond_var = variance[i] - np.sum(np.abs(w) ** 2, axis=0)
        vt = np.stack([sla.solve_triangular(chol, v[lo][chosen], lower=True) for lo in range(n_l)])
        set_part[i] = vt
        u = v - np.einsum("tp,ltk->lpk", w.conj(), vt)
        cond_var[chosen] = np.inf  # a point of the set adds nothing
        # s_c ≥ σ_c² for a point outside the set (its noise is its own): rounding only.
        out[i] = u / np.sqrt(np.maximum(cond_var, 1e-12 * variance[i]))[None, :, None]
    return set_part, out


def condition(design: Design, chosen: list[int]) -> Conditioned:
    """The information of the set ``chosen`` and what each point would add to it."""
    s = design.sampled
    n_f, n_l, n_p, k = s.sensitivity.shape
    jt, u = whiten(
        s.sensitivity, design.variance(), design.sigma, design.beta, s.model_error, chosen
    )
    info = 2 * np.real(np.einsum("fltk,fltj->fkj", jt.conj(), jt))
    # Complex datum with unit variance: real and imaginary parts of variance ½ each.
    parts = np.concatenate([u.real, u.imag], axis=1) * np.sqrt(2.0)  # (n_f, 2 n_l, n_p, k)
    return Conditioned(info, np.transpose(parts, (0, 2, 3, 1)))


def criterion(information: np.ndarray, kind: str, shared: bool) -> float:
    """D (log det) or A (minus the trace of the covariance) of the information.

    Per frequency the terms add (separate parameters at each frequency); with
    ``shared`` parameters the information adds over frequencies first.
    """
    blocks = [information.sum(axis=0)] if shared else list(information)
    total = 0.0
    for m in blocks:
        m = m + PRIOR * np.eye(len(m))
        if kind == "D":
            total += float(np.linalg.slogdet(m)[1])
        else:
            total -= float(np.trace(np.linalg.inv(m)))
    return total


def gains(cond: Conditioned, kind: str, shared: bool) -> np.ndarray:
    """What each point would add to the criterion, (n_points,).

    D: the matrix determinant lemma, ``log det(M + UUᵀ) − log det M =
    log det(I + UᵀM⁻¹U)``; A: Woodbury's identity, ``tr M⁻¹ − tr (M + UUᵀ)⁻¹ =
    tr(M⁻¹U (I + UᵀM⁻¹U)⁻¹ UᵀM⁻¹)``.
    """
    info, incr = cond.information, cond.increments
    n_f, n_p, k, q = incr.shape
    if shared:
        blocks = [(info.sum(axis=0), np.transpose(incr, (1, 2, 0, 3)).reshape(n_p, k, n_f * q))]
    else:
        blocks = [(info[i], incr[i]) for i in range(n_f)]
    out = np.zeros(n_p)
    for m, u in blocks:
        m = m + PRIOR * np.eye(k)
        chol = np.linalg.cholesky(m)
        g = (
            np.stack([sla.solve_triangular(chol, u[p], lower=True) for p in range(n_p)])
            if n_p < 64
            else _triangular_batch(chol, u)
        )
        small = np.eye(u.shape[2]) + np.einsum("pki,pkj->pij", g, g)
        if kind == "D":
            out += np.linalg.slogdet(small)[1]
        else:
            # M⁻¹U = L⁻ᵀ G: tr(M⁻¹U C⁻¹ UᵀM⁻¹) = tr(C⁻¹ (L⁻ᵀG)ᵀ(L⁻ᵀG)).
            h = _triangular_batch(chol.T, g, lower=False)
            out += np.einsum("pij,pji->p", np.linalg.inv(small), np.einsum("pki,pkj->pij", h, h))
    return out


def _triangular_batch(chol: np.ndarray, u: np.ndarray, lower: bool = True) -> np.ndarray:
    """``L⁻¹ u_p`` for every p of ``u`` (n_p, k, q), as one solve of a wide block."""
    n_p, k, q = u.shape
    wide = np.transpose(u, (1, 0, 2)).reshape(k, n_p * q)
    sol = sla.solve_triangular(chol, wide, lower=lower)
    return np.transpose(sol.reshape(k, n_p, q), (1, 0, 2))


def covariance(information: np.ndarray, shared: bool) -> np.ndarray:
    """The covariance of the parameters: per frequency (n_f, k, k), or (k, k) if shared;
    infinite variances where the information is singular."""
    blocks = information.sum(axis=0)[None] if shared else information
    out = np.empty_like(blocks)
    for i, m in enumerate(blocks):
        # A direction the data leave unknown has no finite variance.
        if not np.all(np.isfinite(m)) or np.linalg.cond(m) > 1e13:
            out[i] = np.diag(np.full(len(m), np.inf))
        else:
            out[i] = np.linalg.inv(m)
    return out[0] if shared else out
