"""Products by the core's pattern operator against scipy's sparse products."""

import numpy as np
import pytest

from cre.fem.geometry import box
from cre.fem.model import AcousticModel


@pytest.fixture(scope="module")
def model():
    return AcousticModel(box(mesh_size=0.3), order=2)


@pytest.mark.parametrize("cols", [None, 1, 7, 40])
@pytest.mark.parametrize("kind", ["real", "complex"])
def test_products_match_scipy(model, cols, kind):
    rng = np.random.default_rng(0)
    shape = (model.n_dofs,) if cols is None else (model.n_dofs, cols)
    x = rng.standard_normal(shape)
    if kind == "complex":
        x = x + 1j * rng.standard_normal(shape)
    k, m0 = model.stiffness(), model.unit_mass()
    # Sums of ~30 terms of size |A|·|x| (x ~ N(0, 1)) in another order: rounding
    # of order 1e-14·max|A|; 1e-12·max|K| bounds it for K and for Z.
    assert np.allclose(model.stiffness_operator() @ x, k @ x, rtol=0, atol=1e-12 * abs(k).max())
    z = model.stiffness_operator().combine(model.unit_mass_operator(), 1.0, -((3.0 - 0.2j) ** 2))
    want = k @ x - (3.0 - 0.2j) ** 2 * (m0 @ x)
    got = z @ x
    assert got.shape == want.shape
    assert np.allclose(got, want, rtol=0, atol=1e-12 * abs(k).max())


def test_operator_is_symmetric_and_checks_sizes(model):
    op = model.unit_mass_operator()
    assert op.T is op
    with pytest.raises(ValueError, match="rows"):
        op @ np.ones((model.n_dofs + 1, 2))
