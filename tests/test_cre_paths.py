"""Paths (A), (B) and (C) of theory §4 give the same CRE."""

import numpy as np
import pytest
from helpers.cre_cases import make_case

CASES = [
    dict(dim=2, order=1, n_materials=1, n_loads=1),
    dict(dim=2, order=2, n_materials=3, n_loads=2),
    dict(dim=3, order=1, n_materials=2, n_loads=1),
    dict(dim=3, order=2, n_materials=2, n_loads=2),
]


@pytest.mark.parametrize(
    "spec", CASES, ids=lambda s: f"{s['dim']}D-P{s['order']}-m{s['n_materials']}-l{s['n_loads']}"
)
def test_three_paths_agree(spec):
    case = make_case(**spec)
    f = case.functional
    res = {
        p: f.evaluate(case.frequency, case.measured, case.start, path=p, fields=True) for p in "ABC"
    }
    ref = res["C"]
    assert ref.total > 0
    for p in "AB":
        assert np.allclose(res[p].e2, ref.e2, rtol=1e-9, atol=0)
        assert np.allclose(res[p].wall_part, ref.wall_part, rtol=1e-9, atol=0)
        for name in ("pressure", "multiplier"):
            a, b = getattr(res[p], name), getattr(ref, name)
            assert np.linalg.norm(a - b) / np.linalg.norm(b) < 1e-8
        for m in ref.grad_material:
            assert np.allclose(res[p].grad_material[m], ref.grad_material[m], rtol=1e-8)


def test_reliable_patch_admittance_enters_all_paths():
    """A patch with an admittance that is not less reliable stays in Z₀."""
    case = make_case(dim=2, order=2, n_materials=1)
    fixed = {"y1": 1 / (413.0 * (3.0 + 1.0j))}
    out = [
        case.functional.evaluate(case.frequency, case.measured, case.start, fixed=fixed, path=p)
        for p in "ABC"
    ]
    assert np.allclose(out[0].e2, out[2].e2, rtol=1e-9) and np.allclose(
        out[1].e2, out[2].e2, rtol=1e-9
    )
