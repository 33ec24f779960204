"""An independent truth with a hole: the box of :mod:`skfem_truth` with a square
vent through one face, as scikit-fem sees it.

The vent is the few facets of a square of the face, each given the
admittance ``1/Z_h`` per unit area of the hole's impedance ``Z_h`` (the
volume velocity through it is then ``S_h p/Z_h``). That is a different
discretization of the hole than cre's point term ``jωρ Y N(x₀)N(x₀)ᵀ``: the
load is spread over the square on scikit-fem's own mesh, whose grid lines are
put on the square's edges. The impedance is written out here from its
textbook terms (see :mod:`cre.admittance.hole`), not imported.
"""

from __future__ import annotations

import numpy as np
import skfem
from skfem.models.poisson import mass

from helpers.skfem_truth import FACES, BoxTruth


def hole_impedance(
    freqs, radius: float, length: float, density: float, sound_speed: float, viscosity: float
) -> np.ndarray:
    """Impedance per unit area of a circular hole (Pa·s/m): neck friction and mass,
    end friction, radiation resistance and the two flanged end corrections 8a/(3π)."""
    omega = 2 * np.pi * np.asarray(freqs, dtype=float)
    rs = np.sqrt(2 * omega * density * viscosity)
    ka = omega / sound_speed * radius
    end = 8 * radius / (3 * np.pi)
    return (
        rs * (1 + 1j) * length / radius
        + rs
        + density * sound_speed * ka**2 / 2
        + 1j * omega * density * (length + 2 * end)
    )


def _axis(length: float, step: float, cuts) -> np.ndarray:
    """Grid points every ``step`` (about) with ``cuts`` among them."""
    n = max(int(round(length / step)), 1)
    grid = np.linspace(0.0, length, n + 1)
    if not len(cuts):
        return grid
    cuts = np.asarray(cuts, dtype=float)
    # Grid points closer than a third of a step to a cut go (no sliver cells),
    # except the box's own ends.
    far = np.min(np.abs(grid[:, None] - cuts[None]), axis=1) > step / 3
    far[[0, -1]] = True
    return np.union1d(grid[far], cuts)


class HoleBoxTruth(BoxTruth):
    """P2 Helmholtz in a box with a square vent on face ``face``.

    Parameters
    ----------
    lengths : (float, float, float)
        m.
    step : float
        Grid spacing, m (the vent's edges are grid lines too).
    face : str
        ``"x1"`` and the like (:data:`skfem_truth.FACES`).
    centre : (float, float)
        The vent's centre in the face's two other coordinates (in axis order), m.
    side : float
        The vent's side, m.
    """

    def __init__(self, lengths, step: float, face: str, centre, side: float):
        axis, _ = FACES[face]
        others = [i for i in range(3) if i != axis]
        cuts = {i: [] for i in range(3)}
        for i, c in zip(others, centre, strict=True):
            cuts[i] = [c - side / 2, c + side / 2]
        self.lengths = tuple(float(x) for x in lengths)
        axes = [_axis(self.lengths[i], step, cuts[i]) for i in range(3)]
        self.mesh = skfem.MeshTet.init_tensor(*axes)
        self.elem = skfem.ElementTetP2()
        self.basis = skfem.Basis(self.mesh, self.elem)
        from skfem.models.poisson import laplace

        self.K = skfem.asm(laplace, self.basis).tocsc()
        self.M = skfem.asm(mass, self.basis).tocsc()
        self.B = {}
        for name, (ax, side_) in FACES.items():
            at = self.lengths[ax] * side_
            facets = self.mesh.facets_satisfying(lambda x, a=ax, v=at: np.abs(x[a] - v) < 1e-9)
            self.B[name] = skfem.asm(
                mass, skfem.FacetBasis(self.mesh, self.elem, facets=facets)
            ).tocsc()
        at = self.lengths[axis] * FACES[face][1]
        (a, b), (ca, cb) = others, centre
        half = side / 2 + 1e-9

        def in_vent(x):
            return (
                (np.abs(x[axis] - at) < 1e-9)
                & (np.abs(x[a] - ca) < half)
                & (np.abs(x[b] - cb) < half)
            )

        vent = self.mesh.facets_satisfying(in_vent)
        fb = skfem.FacetBasis(self.mesh, self.elem, facets=vent)
        self.B["vent"] = skfem.asm(mass, fb).tocsc()
        self.vent_area = float(skfem.asm(skfem.Functional(lambda w: 1.0 + 0 * w.x[0]), fb))
        position = [0.0, 0.0, 0.0]
        position[axis], position[a], position[b] = at, ca, cb
        self.vent_centre = np.array(position)
