"""Re-evaluate a reduced result with the full-order path (C) where the certificate is weakest."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from cre.functional import CreFunctional
from cre.reduced.functional import ReducedCreFunctional
from cre.update.certificate import Certificate, certify
from cre.update.operating_point import OperatingPoint


@dataclass
class Verification:
    """Full-order check of a reduced model at a few frequencies.

    Attributes
    ----------
    freqs : ndarray
        Hz, the frequencies checked.
    e2_reduced, e2_full : ndarray
        ``Σ_l e²_l`` from each path.
    e2_error : ndarray
        ``|e²_reduced − e²_full| / e²_full``.
    e2_estimate : ndarray
        What the certificate predicted for that error.
    pressure_error : ndarray
        Relative difference of the CRE sensor pressures ``ΠP`` (worst load).
    gradient_error : ndarray
        ``‖∇_reduced − ∇_full‖ / ‖∇_full‖`` over the material admittances.
    """

    freqs: np.ndarray
    e2_reduced: np.ndarray
    e2_full: np.ndarray
    e2_error: np.ndarray
    e2_estimate: np.ndarray
    pressure_error: np.ndarray
    gradient_error: np.ndarray

    def table(self) -> str:
        """A Markdown table of the comparison."""
        lines = [
            "| f (Hz) | e² reduced | e² full | rel. error | estimate | ΠP error | ∇ error |",
            "|---:|---:|---:|---:|---:|---:|---:|",
        ]
        for i, f in enumerate(self.freqs):
            lines.append(
                f"| {f:g} | {self.e2_reduced[i]:.6g} | {self.e2_full[i]:.6g} | "
                f"{self.e2_error[i]:.2e} | {self.e2_estimate[i]:.2e} | "
                f"{self.pressure_error[i]:.2e} | {self.gradient_error[i]:.2e} |"
            )
        return "\n".join(lines)


def verify(
    functional: ReducedCreFunctional,
    point: OperatingPoint,
    n: int = 2,
    all_freqs: bool = False,
    certificate: Certificate | None = None,
) -> Verification:
    """Compare reduced and full-order CRE at the ``n`` weakest frequencies (≥ 2).

    Parameters
    ----------
    functional : ReducedCreFunctional
    point : OperatingPoint
        As in :func:`cre.update.certify` (typically the final parameters of an
        update run on the reduced model).
    n : int
        Number of frequencies checked, at least 2 (fewer only if fewer given).
    all_freqs : bool
        Check every frequency.
    certificate : Certificate, optional
        A certificate of this state, to avoid recomputing it.
    """
    freqs, meas = point.freqs, point.measured_by_load(functional.n_loads)
    cert = certificate
    if cert is None or cert.basis_size != functional.basis.size:
        cert = certify(functional, point)
    picks = np.arange(len(freqs)) if all_freqs else np.sort(cert.weakest(max(n, 2)))
    rows = []
    for i in picks:
        f = float(freqs[i])
        kw = dict(
            fixed=point.fixed_at(f),
            sound_speed=point.sound_speed,
            load_gain=point.load_gain,
            fields=True,
        )
        adm = point.admittance_at(f)
        red = functional.evaluate(f, meas[i], adm, **kw)
        full = CreFunctional.evaluate(functional, f, meas[i], adm, **kw)
        pi = functional.sensor_matrix
        pr, pf = pi @ red.pressure, pi @ full.pressure
        p_err = np.max(np.linalg.norm(pr - pf, axis=0) / np.linalg.norm(pf, axis=0))
        gr = np.concatenate([red.grad_material[k] for k in sorted(full.grad_material)])
        gf = np.concatenate([full.grad_material[k] for k in sorted(full.grad_material)])
        g_err = np.linalg.norm(gr - gf) / max(np.linalg.norm(gf), 1e-300)
        rows.append((f, red.total, full.total, cert.e2_error[i], p_err, g_err))
    arr = np.array(rows, dtype=float).reshape(-1, 6)
    return Verification(
        freqs=arr[:, 0],
        e2_reduced=arr[:, 1],
        e2_full=arr[:, 2],
        e2_error=np.abs(arr[:, 1] - arr[:, 2]) / np.abs(arr[:, 2]),
        e2_estimate=arr[:, 3],
        pressure_error=arr[:, 4],
        gradient_error=arr[:, 5],
    )
