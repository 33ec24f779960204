"""Forward-mode differentiation of complex formulas with respect to real parameters.

The admittance models are complex-valued, so the complex-step trick (which
needs a real-valued function) does not apply. Instead, each parameter is
carried as a :class:`Dual` holding a value and the derivatives of that value
with respect to all parameters at once (leading axis of ``deriv``). The
formulas are written with ordinary numpy operators and ufuncs; ``Dual``
implements ``__array_ufunc__`` for the few ufuncs they use, applying the exact
chain rule of each. The result is the analytic derivative, to rounding.
"""

from __future__ import annotations

import numpy as np

__all__ = ["Dual", "value_of", "seed"]


def _parts(x):
    if isinstance(x, Dual):
        return x.value, x.deriv
    return x, 0.0


class Dual:
    """A value with its derivatives: ``value`` (shape S), ``deriv`` (shape (P, *S) or 0)."""

    __slots__ = ("value", "deriv")
    # Make ndarray operators defer to Dual.__array_ufunc__.
    __array_priority__ = 1000

    def __init__(self, value, deriv):
        self.value = value
        self.deriv = deriv

    def __array_ufunc__(self, ufunc, method, *inputs, **kwargs):
        rule = _RULES.get(ufunc)
        if method != "__call__" or kwargs or rule is None:
            return NotImplemented
        return rule(*inputs)

    # The operators call their rules directly: a ufunc call on an object with
    # __array_ufunc__ goes through numpy's override dispatch first, which cost
    # about as much as the arithmetic on the few frequencies of a fit.
    def __add__(self, other):
        return _add(self, other)

    def __radd__(self, other):
        return _add(other, self)

    def __sub__(self, other):
        return _subtract(self, other)

    def __rsub__(self, other):
        return _subtract(other, self)

    def __mul__(self, other):
        return _multiply(self, other)

    def __rmul__(self, other):
        return _multiply(other, self)

    def __truediv__(self, other):
        return _divide(self, other)

    def __rtruediv__(self, other):
        return _divide(other, self)

    def __pow__(self, other):
        return _power(self, other)

    def __rpow__(self, other):
        return _power(other, self)

    def __neg__(self):
        return _negative(self)

    def __pos__(self):
        return self


def _add(a, b):
    (x, dx), (y, dy) = _parts(a), _parts(b)
    return Dual(x + y, dx + dy)


def _subtract(a, b):
    (x, dx), (y, dy) = _parts(a), _parts(b)
    return Dual(x - y, dx - dy)


def _multiply(a, b):
    (x, dx), (y, dy) = _parts(a), _parts(b)
    return Dual(x * y, dx * y + x * dy)


def _divide(a, b):
    (x, dx), (y, dy) = _parts(a), _parts(b)
    q = x / y
    return Dual(q, (dx - q * dy) / y)


def _power(a, b):
    (x, dx), (p, dp) = _parts(a), _parts(b)
    v = x**p
    d = p * x ** (p - 1) * dx
    if isinstance(b, Dual):
        d = d + v * np.log(x) * dp
    return Dual(v, d)


def _sqrt(a):
    x, dx = _parts(a)
    s = np.sqrt(x)
    return Dual(s, dx / (2.0 * s))


def _tan(a):
    x, dx = _parts(a)
    t = np.tan(x)
    # sec² = 1 + tan² stays finite where tan saturates (large imaginary argument).
    return Dual(t, (1.0 + t * t) * dx)


def _exp(a):
    x, dx = _parts(a)
    e = np.exp(x)
    return Dual(e, e * dx)


def _expm1(a):
    x, dx = _parts(a)
    m = np.expm1(x)
    return Dual(m, (m + 1.0) * dx)


def _log(a):
    x, dx = _parts(a)
    return Dual(np.log(x), dx / x)


def _negative(a):
    x, dx = _parts(a)
    return Dual(-x, -dx)


def _reciprocal(a):
    return _divide(1.0, a)


_RULES = {
    np.add: _add,
    np.subtract: _subtract,
    np.multiply: _multiply,
    np.true_divide: _divide,
    np.power: _power,
    np.sqrt: _sqrt,
    np.tan: _tan,
    np.exp: _exp,
    np.expm1: _expm1,
    np.log: _log,
    np.negative: _negative,
    np.reciprocal: _reciprocal,
}


def value_of(x):
    """The plain value of a Dual, or ``x`` itself."""
    return x.value if isinstance(x, Dual) else x


def seed(values):
    """Dual numbers for independent parameters: parameter i has derivative e_i.

    Parameters
    ----------
    values : sequence of float
        Parameter values, in order.

    Returns
    -------
    list of Dual
        ``deriv`` of shape (P, 1) so that it broadcasts against a 1-D frequency axis.
    """
    n = len(values)
    eye = np.eye(n)
    return [Dual(float(v), eye[i].reshape(n, 1)) for i, v in enumerate(values)]
