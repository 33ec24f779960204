"""The operators of the Rust core equal those of scikit-fem on the same mesh.

scikit-fem is an independent finite-element implementation; both integrate
P1/P2 mass and stiffness exactly on straight cells, so the matrices must agree
to rounding once the dofs are matched by their coordinates.
"""

import numpy as np
import pytest

from cre.fem.model import AcousticModel

skfem = pytest.importorskip("skfem", reason="scikit-fem is the reference implementation")
from skfem.models.poisson import laplace, mass  # noqa: E402

ELEMENTS = {
    (2, 1): "ElementTriP1",
    (2, 2): "ElementTriP2",
    (3, 1): "ElementTetP1",
    (3, 2): "ElementTetP2",
}


def _skfem_basis(mesh_data, order):
    mesh_cls = skfem.MeshTri if mesh_data.dim == 2 else skfem.MeshTet
    mesh = mesh_cls(mesh_data.points.T.copy(), mesh_data.cells.T.copy())
    elem = getattr(skfem, ELEMENTS[(mesh_data.dim, order)])()
    return mesh, elem, skfem.Basis(mesh, elem)


def _dof_map(ours, theirs):
    """Index into `theirs` for each dof of `ours`, matched by coordinates."""
    key = {tuple(np.round(x, 12)): i for i, x in enumerate(theirs)}
    return np.array([key[tuple(np.round(x, 12))] for x in ours])


def _rel(a, b):
    return abs(a - b).max() / abs(b).max()


@pytest.mark.parametrize("order", [1, 2])
@pytest.mark.parametrize("mesh_name", ["rectangle_coarse", "box_coarse"])
def test_volume_and_boundary_operators_match(mesh_name, order, request):
    mesh_data = request.getfixturevalue(mesh_name)
    model = AcousticModel(mesh_data, order=order)
    mesh, elem, basis = _skfem_basis(mesh_data, order)
    perm = _dof_map(model.dof_coordinates, basis.doflocs.T)

    k_ref = skfem.asm(laplace, basis)[perm][:, perm]
    m_ref = skfem.asm(mass, basis)[perm][:, perm]
    assert _rel(model.stiffness(), k_ref) < 1e-12
    assert _rel(model.unit_mass(), m_ref) < 1e-12

    for patch in ("x0", "y1"):
        facets = mesh_data.patches[patch]
        # scikit-fem facet indices of the patch's facets (sorted vertex tuples).
        lookup = {tuple(sorted(f)): i for i, f in enumerate(mesh.facets.T)}
        ids = np.array([lookup[tuple(sorted(f))] for f in facets])
        fbasis = skfem.FacetBasis(mesh, elem, facets=ids)
        b_ref = skfem.asm(mass, fbasis)[perm][:, perm]
        assert _rel(model.boundary_mass(patch), b_ref) < 1e-12
        one = skfem.LinearForm(lambda v, w: v)
        f_ref = skfem.asm(one, fbasis)[perm]
        assert _rel(model.boundary_load(patch), f_ref) < 1e-12
