"""An independent truth for hidden-effect tests: Helmholtz in a box with scikit-fem.

Nothing of cre is used to make these FRFs: the mesh is scikit-fem's own
structured tetrahedral mesh (not gmsh's), the element matrices are scikit-fem's,
the point loads are its probes (``N(x₀)``), the wall admittances its facet
mass matrices, and the system is solved by SciPy's SuperLU. Only the physics
is shared: ``e^{+jωt}``, ``(K − k²M + jωρ Σ a_m B_m) p = jωρ Q N(x₀)``
(see :mod:`cre.sources`), a complex sound speed for bulk damping.
"""

from __future__ import annotations

import numpy as np
import scipy.sparse.linalg as spla
import skfem
from skfem.models.poisson import laplace, mass

#: The box faces by name, as cre.geometry.box names them: (axis, side).
FACES = {"x0": (0, 0), "x1": (0, 1), "y0": (1, 0), "y1": (1, 1), "z0": (2, 0), "z1": (2, 1)}


class BoxTruth:
    """P2 Helmholtz in ``[0, lx] × [0, ly] × [0, lz]`` on a structured mesh.

    Parameters
    ----------
    lengths : (float, float, float)
        m.
    cells : (int, int, int)
        Hexahedra per axis (each split into tetrahedra by scikit-fem).
    """

    def __init__(self, lengths, cells):
        self.lengths = tuple(float(x) for x in lengths)
        axes = [np.linspace(0.0, length, n + 1) for length, n in zip(lengths, cells, strict=True)]
        self.mesh = skfem.MeshTet.init_tensor(*axes)
        self.elem = skfem.ElementTetP2()
        self.basis = skfem.Basis(self.mesh, self.elem)
        self.K = skfem.asm(laplace, self.basis).tocsc()
        self.M = skfem.asm(mass, self.basis).tocsc()
        self.B = {}
        for name, (axis, side) in FACES.items():
            at = self.lengths[axis] * side
            facets = self.mesh.facets_satisfying(lambda x, a=axis, v=at: np.abs(x[a] - v) < 1e-9)
            fb = skfem.FacetBasis(self.mesh, self.elem, facets=facets)
            self.B[name] = skfem.asm(mass, fb).tocsc()

    @property
    def n_dofs(self) -> int:
        return self.basis.N

    def patch_area(self, name: str) -> float:
        axis, _ = FACES[name]
        other = [self.lengths[i] for i in range(3) if i != axis]
        return other[0] * other[1]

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
        admittance : mapping of face name to callable of frequency (Hz)
            m/(Pa·s); faces not named are rigid.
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
            p = spla.spsolve(
                z.tocsc(),
                1j * omega * density * loads.astype(complex),
                permc_spec="MMD_AT_PLUS_A",
            )
            out[i] = (probe @ p.reshape(self.n_dofs, -1)).T
        return out
