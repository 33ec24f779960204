"""The hole scan (Sherman–Morrison on one factorization per frequency) against the
CRE of the state with the hole, and the side-by-side location of several leaks
against locating each alone."""

import warnings

import numpy as np
import pytest
from helpers.diagnosis_cases import measure, problem, setup

from cre.admittance import ValidityRangeWarning
from cre.admittance.hole import hole_admittance
from cre.diagnosis.leak_effect import Leak, locate_leaks
from cre.diagnosis.leak_scan import scan_holes
from cre.fem.patch_geometry import grid_points


@pytest.fixture(scope="module")
def box_case():
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", ValidityRangeWarning)
        s = setup("box", 4, n_sensors=8, n_freqs=3)
        measured, sigma = measure(s, s.nominal(), 0.02, 4)
        pb = problem(s, measured, sigma)
        yield pb, pb.nominal_state(s.nominal())


def test_the_scan_is_the_cre_of_the_state_with_the_hole(box_case):
    pb, state = box_case
    points = grid_points(pb.model.mesh, "y0", 0.3)[:3]
    areas = np.array([1e-4, 3e-3])
    lengths = np.array([1e-3, 5e-3, 1e-3])
    e2 = scan_holes(pb, state, points, areas, lengths)
    for k, x in enumerate(points):
        for j, area in enumerate(areas):
            y = hole_admittance(pb.freqs, area, lengths[k], pb.model.fluid)
            direct = pb.evaluate(state.with_point(x, y * state.density_ratio)).total
            # The same CRE by a rank-one update of Z⁻¹: equal to rounding.
            assert e2[k, j] == pytest.approx(direct, rel=1e-9)


def test_points_of_several_walls_in_one_scan_are_scanned_as_alone(box_case):
    pb, state = box_case
    a, b = grid_points(pb.model.mesh, "y0", 0.3), grid_points(pb.model.mesh, "x1", 0.3)
    areas = np.array([1e-4, 1e-3])
    both = scan_holes(pb, state, np.vstack([a, b]), areas, [1e-3] * len(a) + [4e-3] * len(b))
    np.testing.assert_allclose(both[: len(a)], scan_holes(pb, state, a, areas, 1e-3), rtol=1e-10)
    np.testing.assert_allclose(both[len(a) :], scan_holes(pb, state, b, areas, 4e-3), rtol=1e-10)


def test_leaks_located_side_by_side_are_where_each_alone_is(box_case):
    pb, state = box_case
    alone = [Leak("y0").locate(pb, state), Leak("x1", length=4e-3).locate(pb, state)]
    pb.cache.clear()
    together = locate_leaks(pb, state, [Leak("y0"), Leak("x1", length=4e-3)])
    for one, two in zip(alone, together, strict=True):
        assert two.target == one.target and two.length == one.length
        np.testing.assert_allclose(two.position, one.position, rtol=0, atol=1e-12)
        assert two._area_start == one._area_start
        for e_one, e_two in zip(one.scan["e2"], two.scan["e2"], strict=True):
            np.testing.assert_allclose(e_two, e_one, rtol=1e-10)
    # A place found is kept for the state: no scan the second time.
    assert Leak("y0").locate(pb, state) is together[0]
