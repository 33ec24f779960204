"""An independent truth for hidden-effect tests: Helmholtz in a box with scikit-fem.

Nothing of cre is used to make these FRFs: the mesh is scikit-fem's own
structured tetrahedral mesh (not gmsh's), the element matrices are scikit-fem's,
the point loads are its probes (``N(x₀)``), the wall admittances its facet
mass matrices, and the system is solved by SciPy's SuperLU. Only the physics
is shared: ``e^{+jωt}``, ``(K − k²M + jωρ Σ a_m B_m) p = jωρ Q N(x₀)``
(see :mod:`cre.fem.sources`), a complex sound speed for bulk damping.

Patches are whole faces (``FACES``) or parts of faces cut along ``x``
(``HALVES``): a patch is ``(axis, side, x-range)``.
"""

from __future__ import annotations

import numpy as np
import scipy.sparse.linalg as spla
import skfem
from skfem.models.poisson import laplace, mass
from threadpoolctl import threadpool_limits

#: The box faces by name, as cre.fem.geometry.box names them: (axis, side).
FACES = {"x0": (0, 0), "x1": (0, 1), "y0": (1, 0), "y1": (1, 1), "z0": (2, 0), "z1": (2, 1)}


def halves(lx: float) -> dict[str, tuple]:
    """The faces of a box with those at y and z cut in two at ``x = lx/2``: ``x0``,
    ``x1`` whole, ``y0_front`` (x < lx/2), ``y0_back``, ... ``z1_back``."""
    out: dict[str, tuple] = {"x0": (0, 0, None), "x1": (0, 1, None)}
    for face in ("y0", "y1", "z0", "z1"):
        axis, side = FACES[face]
        out[f"{face}_front"] = (axis, side, (0.0, lx / 2))
        out[f"{face}_back"] = (axis, side, (lx / 2, lx))
    return out


class BoxTruth:
    """P2 Helmholtz in ``[0, lx] × [0, ly] × [0, lz]`` on a structured mesh.

    Parameters
    ----------
    lengths : (float, float, float)
        m.
    cells : (int, int, int)
        Hexahedra per axis (each split into tetrahedra by scikit-fem); with
        patches cut at ``lx/2``, the cells along x must be even.
    patches : mapping of str to tuple, optional
        ``name -> (axis, side)`` or ``(axis, side, (x_lo, x_hi))`` (default
        :data:`FACES`).
    """

    def __init__(self, lengths, cells, patches=None):
        self.lengths = tuple(float(x) for x in lengths)
        axes = [np.linspace(0.0, length, n + 1) for length, n in zip(lengths, cells, strict=True)]
        self.mesh = skfem.MeshTet.init_tensor(*axes)
        self.elem = skfem.ElementTetP2()
        self.basis = skfem.Basis(self.mesh, self.elem)
        self.K = skfem.asm(laplace, self.basis).tocsc()
        self.M = skfem.asm(mass, self.basis).tocsc()
        self.B = {}
        self.areas = {}
        for name, spec in (patches or FACES).items():
            axis, side = spec[0], spec[1]
            span = spec[2] if len(spec) > 2 else None
            at = self.lengths[axis] * side

            def on(x, a=axis, v=at, s=span):
                inside = np.abs(x[a] - v) < 1e-9
                if s is not None:
                    inside &= (x[0] > s[0] - 1e-9) & (x[0] < s[1] + 1e-9)
                return inside

            facets = self.mesh.facets_satisfying(on)
            fb = skfem.FacetBasis(self.mesh, self.elem, facets=facets)
            self.B[name] = skfem.asm(mass, fb).tocsc()
            other = [self.lengths[i] for i in range(3) if i != axis]
            width = other[0] if span is None else span[1] - span[0]
            self.areas[name] = width * other[1]

    @property
    def n_dofs(self) -> int:
        return self.basis.N

    def patch_area(self, name: str) -> float:
        return self.areas[name]

    def pressures(self, freqs, sensors, sources, admittance, density, sound_speed):
        """Sensor pressures (n_freqs, n_loads, n_sensors), Pa.

        Parameters
        ----------
        freqs : array_like
            Hz.
        sensors : array_like, shape (n_sensors, 3)
            m.
        sources : sequence of (position, volume velocity)
            One point source per load case (m, m³/s).
        admittance : mapping of patch name to callable of frequency (Hz)
            m/(Pa·s); patches not named are rigid.
        density : float
            kg/m³.
        sound_speed : complex or callable of frequency
            m/s.
        """
        freqs = np.asarray(freqs, dtype=float)
        probe = self.basis.probes(np.asarray(sensors, dtype=float).T)
        loads = np.column_stack(
            [
                q * np.asarray(self.basis.probes(np.array([pos], dtype=float).T).todense()).ravel()
                for pos, q in sources
            ]
        )
        out = np.empty((len(freqs), len(sources), len(sensors)), dtype=complex)
        for i, f in enumerate(freqs):
            omega = 2 * np.pi * f
            c = sound_speed(f) if callable(sound_speed) else sound_speed
            z = (self.K - (omega / c) ** 2 * self.M).astype(complex)
            for name, a in admittance.items():
                z = (
                    z
                    + 1j * omega * density * complex(np.asarray(a(np.array([f])))[0]) * self.B[name]
                )
            # A symmetric fill-reducing order: SuperLU's default (COLAMD) fills 3D P2 badly.
            # One BLAS thread: idle OpenBLAS threads spinning on SuperLU's small dense
            # blocks made the solve 8x slower on two cores.
            with threadpool_limits(1):
                p = spla.spsolve(
                    z.tocsc(),
                    1j * omega * density * loads.astype(complex),
                    permc_spec="MMD_AT_PLUS_A",
                )
            out[i] = (probe @ p.reshape(self.n_dofs, -1)).T
        return out
