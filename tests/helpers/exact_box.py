"""The exact pressure of a point monopole in a rigid rectangular box.

With ``e^{+jωt}``, ``∇²p + k²p = −jωρQ δ(x − x₀)`` in ``[0, Lx] × [0, Ly] × [0, Lz]``
and ``∂p/∂n = 0`` on every wall. Expanding in the cross modes
``ψ_mn = cos(mπx/Lx) cos(nπy/Ly)`` (``∫ψ² dA = A ε_mn``, ``ε = ½`` per non-zero
index) leaves for each mode the 1D problem ``c'' + κ²c = −S δ(z − z₀)`` with
``κ² = k² − k_mn²``, ``S = jωρQ ψ_mn(x₀, y₀)/(A ε_mn)`` and rigid ends, whose
solution is ``c = −S cos(κ z_<) cos(κ(Lz − z_>)) / (κ sin κLz)``. Modes with
``k_mn > k`` are evanescent along z (``κ = jγ``), so away from the source's
plane the series converges like ``e^{−γ |z − z₀|}``.

Check of the sign: for ``k → 0`` only the (0, 0) mode counts and
``p → −jρc²Q/(ωV)``, the pressure of a volume ``Q/(jω)`` pushed into a small
rigid box of volume ``V``.
"""

import numpy as np


def point_source_pressure(points, source, freq, lengths, rho, c, q=1.0, tol=1e-14):
    """Pressure (Pa) at ``points`` (n, 3) of a monopole ``q`` (m³/s) at ``source``.

    Every cross mode with ``exp(−γ Δz) > tol`` is summed, ``Δz`` the smallest
    ``|z − z₀|`` among the points (which must be > 0).
    """
    points = np.atleast_2d(np.asarray(points, dtype=float))
    lx, ly, lz = lengths
    x0, y0, z0 = source
    omega = 2 * np.pi * freq
    k = omega / c
    dz = np.min(np.abs(points[:, 2] - z0))
    if dz <= 0:
        raise ValueError("the series converges only off the source's plane z = z0")
    g_max = np.log(1 / tol) / dz
    k_max = np.sqrt(k**2 + g_max**2)
    z_lo = np.minimum(points[:, 2], z0)
    z_hi = np.maximum(points[:, 2], z0)
    p = np.zeros(len(points), dtype=complex)
    for m in range(int(k_max * lx / np.pi) + 1):
        for n in range(int(k_max * ly / np.pi) + 1):
            kmn2 = (m * np.pi / lx) ** 2 + (n * np.pi / ly) ** 2
            if kmn2 > k_max**2:
                continue
            eps = (0.5 if m else 1.0) * (0.5 if n else 1.0)
            psi0 = np.cos(m * np.pi * x0 / lx) * np.cos(n * np.pi * y0 / ly)
            psi = np.cos(m * np.pi * points[:, 0] / lx) * np.cos(n * np.pi * points[:, 1] / ly)
            s = 1j * omega * rho * q * psi0 / (lx * ly * eps)
            p += psi * (-s) * _axial(k**2 - kmn2, z_lo, z_hi, lz)
    return p


def _axial(kappa2, z_lo, z_hi, lz):
    """``cos(κ z_<) cos(κ(Lz − z_>)) / (κ sin κLz)`` for real ``κ²`` of either sign.

    For ``κ = jγ`` it is ``−cosh(γ z_<) cosh(γ(Lz − z_>)) / (γ sinh γLz)``,
    written with exponentials that never overflow.
    """
    if kappa2 > 0:
        kappa = np.sqrt(kappa2)
        return np.cos(kappa * z_lo) * np.cos(kappa * (lz - z_hi)) / (kappa * np.sin(kappa * lz))
    g = np.sqrt(-kappa2)
    a, b = g * z_lo, g * (lz - z_hi)
    terms = sum(np.exp(e - g * lz) for e in (a + b, a - b, b - a, -a - b))
    return -0.5 * terms / (g * (1 - np.exp(-2 * g * lz)))
