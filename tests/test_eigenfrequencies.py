"""Rigid-box eigenfrequencies from K and M against the closed form.

Box 1.0 × 0.8 × 0.6 m, c = 343.2 m/s: f = (c/2) sqrt((l/Lx)² + (m/Ly)² + (n/Lz)²).
The eigenvalue error of P_p elements decreases like h^(2p), so P1 and P2 must
show rates near 2 and 4 on a sequence of unstructured meshes.
"""

import numpy as np
import pytest
import scipy.sparse.linalg as sla

from cre.fem.geometry import box
from cre.fem.model import AcousticModel

C = 343.2
EXACT = np.array([171.600, 214.500, 274.694, 286.000, 333.530, 343.200, 357.500, 396.551])


def closed_form(n_modes):
    i, j, k = np.meshgrid(range(6), range(6), range(6), indexing="ij")
    f = 0.5 * C * np.sqrt((i / 1.0) ** 2 + (j / 0.8) ** 2 + (k / 0.6) ** 2)
    return np.sort(f.ravel())[1 : n_modes + 1]


def eigenfrequencies(mesh_size, order, n_modes=8):
    model = AcousticModel(box(mesh_size=mesh_size), order=order)
    lam = sla.eigsh(
        model.stiffness(),
        k=n_modes + 1,
        M=model.mass(C),
        sigma=-1.0,
        which="LM",
        return_eigenvectors=False,
    )
    f = np.sort(np.sqrt(np.abs(lam)))[1:] / (2 * np.pi)
    h = (0.48 / len(model.mesh.cells)) ** (1 / 3)
    return f, h


def test_closed_form_matches_issue_table():
    assert np.allclose(closed_form(8), EXACT, atol=5e-4)


def test_p2_first_eight_within_0p1_percent():
    f, _ = eigenfrequencies(0.1, order=2)
    assert np.max(np.abs(f - EXACT) / EXACT) < 1e-3


@pytest.mark.parametrize(
    ("order", "sizes", "rate"), [(1, (0.1, 0.07, 0.05), 2), (2, (0.2, 0.14, 0.1), 4)]
)
def test_convergence_rate(order, sizes, rate):
    errors, hs = [], []
    for size in sizes:
        f, h = eigenfrequencies(size, order)
        errors.append(np.max(np.abs(f - EXACT) / EXACT))
        hs.append(h)
    rates = np.diff(np.log(errors)) / np.diff(np.log(hs))
    # Unstructured meshes are not exactly self-similar: allow ±20 % on the rate.
    assert np.all(np.abs(rates - rate) < 0.2 * rate), rates
