"""The block Lanczos of the reduced basis against a dense generalized eigensolver."""

import numpy as np
import pytest
import scipy.linalg as sla

from cre.fem.geometry import box
from cre.fem.model import AcousticModel
from cre.reduced.modes import BLOCK, DENSE_LIMIT, block_lanczos
from cre.reduced.shift import ShiftedSolver


def dense_pairs(model):
    return sla.eigh(model.stiffness().toarray(), model.unit_mass().toarray())


@pytest.fixture(scope="module")
def cube():
    # A cube: the first non-zero eigenvalue is triple, the next ones too.
    model = AcousticModel(box(0.7, 0.7, 0.7, mesh_size=0.12), order=2)
    assert model.n_dofs > DENSE_LIMIT
    return model, dense_pairs(model)


# Segments of 7 columns: blocks of 4 straddle them, and the space spans several.
@pytest.mark.parametrize("block, segment", [(4, None), (4, 7), (BLOCK, None)])
def test_block_lanczos_finds_every_mode_below_the_cutoff(cube, block, segment):
    model, (vals, vecs) = cube
    lam_cut = 0.5 * (vals[12] + vals[13])  # between two clusters, 13 modes below
    solver = ShiftedSolver(model, -1.0)
    lam, phi = block_lanczos(
        model.unit_mass_operator(), solver, lam_cut, 6, 1e-8, block, segment=segment
    )
    want = vals[vals <= lam_cut]
    assert len(lam) == len(want) == 13
    # Ritz residuals below 1e-8 of θ give Ritz values to about (1e-8)² (Rayleigh
    # quotient); the margin is the dense solver's own rounding (atol: λ = 0).
    assert np.allclose(lam, want, rtol=1e-10, atol=1e-9)
    m0 = model.unit_mass()
    assert np.abs(phi.T @ (m0 @ phi) - np.eye(len(lam))).max() < 1e-10
    resid = model.stiffness() @ phi - (m0 @ phi) * lam
    scale = np.linalg.norm(model.stiffness() @ phi, axis=0) + np.linalg.norm(m0 @ phi, axis=0)
    # The 1e-8 criterion is on (K − σM₀)⁻¹M₀; back in Kφ = λM₀φ form it is
    # multiplied by at most ‖K − σM₀‖/‖K‖-like factors of order 10²: 1e-6.
    assert (np.linalg.norm(resid, axis=0) / scale).max() < 1e-6
    # Same invariant subspace as the dense solver (each triple as a whole): the
    # angle is of order residual / gap to the 14th mode, ≤ 1e-8 / 1e-1.
    proj = vecs[:, :13].T @ (m0 @ phi)
    assert np.allclose(np.linalg.svd(proj, compute_uv=False), 1.0, atol=1e-7)


def test_block_lanczos_honours_the_minimum_count(cube):
    model, (vals, _) = cube
    solver = ShiftedSolver(model, -1.0)
    # A cut-off below the first non-zero mode: only the constant mode is below.
    lam, phi = block_lanczos(model.unit_mass_operator(), solver, 1.0, 6, 1e-8, BLOCK)
    assert len(lam) == 6 and phi.shape == (model.n_dofs, 6)
    assert np.allclose(lam, vals[:6], rtol=1e-10, atol=1e-9)
