"""A smooth model of a loudspeaker's gain: a low-order rational function of frequency.

Stage 1 fits one complex gain per frequency for a source of unknown
sensitivity (its volume velocity per volt). A loudspeaker's response is that
of a few masses, springs and resistances, so a rational function of
``s = jf/f_c`` of low order follows it::

    G(f) = (b₀ + b₁ s + … + b_m s^m) / (1 + a₁ s + … + a_n s^n)

The coefficients are complex (the gain's phase includes the analyzer's and
amplifier's delays). They are fitted to the stage-1 gains, weighted by their
uncertainties, by Sanathanan–Koerner iterations: the linearized problem
``N(s) − G D(s) ≈ 0`` is solved in weighted least squares, each iteration
weighted by ``1/|D(s)|`` of the previous one, which converges to the
weighted least-squares fit of ``G`` itself. The order is the one of lowest
BIC among a few, so that a flat gain is not fitted with wiggles.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

#: Relative accuracy of a gain fitted to exact data (least squares in double precision).
ROUNDING = 1e-12
#: (numerator, denominator) degrees tried, simplest first.
ORDERS = ((0, 0), (1, 0), (1, 1), (2, 1), (2, 2))


@dataclass(frozen=True)
class GainModel:
    """A rational gain ``N(s)/D(s)`` with ``s = jf/f_c``.

    Attributes
    ----------
    numerator : tuple of complex
        ``b₀ … b_m`` (units of the gain).
    denominator : tuple of complex
        ``a₁ … a_n`` (``a₀ = 1``).
    f_c : float
        Reference frequency, Hz (the geometric mean of the fitted band).
    chi2 : float
        Weighted sum of squared residuals of the fit (real and imaginary parts).
    n_data : int
        Number of complex gains fitted.
    """

    numerator: tuple[complex, ...]
    denominator: tuple[complex, ...]
    f_c: float
    chi2: float
    n_data: int

    def __call__(self, freqs) -> np.ndarray:
        """The gain at ``freqs`` (Hz)."""
        s = 1j * np.asarray(freqs, dtype=float) / self.f_c
        num = sum(b * s**k for k, b in enumerate(self.numerator))
        den = 1 + sum(a * s ** (k + 1) for k, a in enumerate(self.denominator))
        return np.asarray(num / den, dtype=complex)

    @property
    def order(self) -> tuple[int, int]:
        return (len(self.numerator) - 1, len(self.denominator))

    @property
    def n_params(self) -> int:
        """Real parameters."""
        return 2 * (len(self.numerator) + len(self.denominator))

    def to_dict(self) -> dict:
        return {
            "numerator": [[b.real, b.imag] for b in self.numerator],
            "denominator": [[a.real, a.imag] for a in self.denominator],
            "f_c": self.f_c,
            "chi2": self.chi2,
            "n_data": self.n_data,
        }

    @classmethod
    def from_dict(cls, d) -> GainModel:
        return cls(
            tuple(complex(*b) for b in d["numerator"]),
            tuple(complex(*a) for a in d["denominator"]),
            float(d["f_c"]),
            float(d["chi2"]),
            int(d["n_data"]),
        )


def fit_gain_model(freqs, gains, sigma=None, iterations: int = 20) -> GainModel:
    """The rational gain of lowest BIC that fits ``gains`` at ``freqs``.

    Parameters
    ----------
    freqs : array_like, shape (n,)
        Frequencies, Hz (> 0).
    gains : array_like of complex, shape (n,)
        Fitted gains.
    sigma : array_like, shape (n,), optional
        Standard deviation of each gain's real and imaginary parts (same
        units). Default: unknown, with the same relative size for every gain
        (weights ``1/|g|``); the criterion then uses the variance the fit
        leaves, ``N ln(χ²/N)`` with ``N = 2n`` real data.
    iterations : int
        Sanathanan–Koerner iterations per order.

    Returns
    -------
    GainModel
    """
    f = np.asarray(freqs, dtype=float).ravel()
    g = np.asarray(gains, dtype=complex).ravel()
    if len(f) != len(g) or len(f) == 0:
        raise ValueError(f"{len(f)} frequencies for {len(g)} gains")
    if not (np.all(np.isfinite(f)) and np.all(f > 0) and np.all(np.isfinite(g))):
        raise ValueError("the gains and their frequencies must be finite (frequencies > 0 Hz)")
    known = sigma is not None
    sig = np.asarray(sigma, dtype=float).ravel() if known else np.abs(g)
    sig = np.where(np.isfinite(sig) & (sig > 0), sig, np.abs(g).max() or 1.0)
    f_c = float(np.exp(np.mean(np.log(f))))
    best = None
    for m, n in ORDERS:
        if 2 * (m + 1 + n) >= 2 * len(f):  # at least one datum more than unknowns
            continue
        model = _fit_order(f, g, sig, f_c, m, n, iterations)
        n_real = 2 * len(f)
        # Unknown noise: the variance the fit leaves, floored at the relative
        # rounding of the least squares, below which orders cannot be told apart.
        misfit = model.chi2 if known else n_real * np.log(max(model.chi2 / n_real, ROUNDING**2))
        bic = misfit + model.n_params * np.log(n_real)
        if best is None or bic < best[0]:
            best = (bic, model)
    return best[1]


def _fit_order(f, g, sig, f_c, m, n, iterations) -> GainModel:
    s = 1j * f / f_c
    weight = np.ones(len(f))
    coef = None
    for _ in range(max(iterations, 1)):
        # Unknowns b₀..b_m, a₁..a_n (complex): N(s) − g (D(s) − 1) = g.
        cols = [s**k for k in range(m + 1)] + [-g * s ** (k + 1) for k in range(n)]
        a = np.column_stack(cols) * (weight / sig)[:, None]
        rhs = g * weight / sig
        new, *_ = np.linalg.lstsq(a, rhs, rcond=None)
        if coef is not None and np.allclose(new, coef, rtol=1e-12, atol=0):
            coef = new
            break
        coef = new
        den = 1 + sum(coef[m + 1 + k] * s ** (k + 1) for k in range(n))
        weight = 1.0 / np.maximum(np.abs(den), 1e-300)
    num_c, den_c = (
        tuple(complex(c) for c in coef[: m + 1]),
        tuple(complex(c) for c in coef[m + 1 :]),
    )
    model = GainModel(num_c, den_c, f_c, 0.0, len(f))
    r = (model(f) - g) / sig
    return GainModel(num_c, den_c, f_c, float(np.sum(r.real**2 + r.imag**2)), len(f))
