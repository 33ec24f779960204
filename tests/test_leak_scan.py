"""The hole scan (Sherman–Morrison on one factorization per frequency) against the
CRE of the state with the hole, and the side-by-side location of several leaks
against locating each alone."""

import warnings

import numpy as np
import pytest
import scipy.sparse.linalg as spla
from helpers.diagnosis_cases import measure, problem, setup

from cre.admittance import ValidityRangeWarning
from cre.admittance.hole import hole_admittance
from cre.diagnosis.leak_effect import Leak, locate_leaks
from cre.diagnosis.leak_scan import scan_holes
from cre.fem.patch_geometry import grid_points

NOISE = 0.02


@pytest.fixture(scope="module")
def box_case():
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", ValidityRangeWarning)
        s = setup("box", 4, n_sensors=8, n_freqs=3)
        measured, sigma = measure(s, s.nominal(), NOISE, 4)
        pb = problem(s, measured, sigma)
        yield pb, pb.nominal_state(s.nominal())


def _condition(pb, state) -> float:
    """The largest 1-norm condition number of ``Z`` over the frequencies (estimated)."""
    worst = 0.0
    for i, f in enumerate(pb.freqs):
        adm = dict(zip(pb.model.patch_names, state.admittance[i], strict=True))
        z = pb.model.system_matrix(f, adm).tocsc()
        lu = spla.splu(z)
        inv = spla.LinearOperator(
            z.shape, lu.solve, rmatvec=lambda v, lu=lu: lu.solve(v, trans="H"), dtype=complex
        )
        worst = max(worst, spla.norm(z, 1) * spla.onenormest(inv))
    return worst


def test_the_scan_is_the_cre_of_the_state_with_the_hole(box_case):
    pb, state = box_case
    points = grid_points(pb.model.mesh, "y0", 0.3)[:3]
    areas = np.array([1e-4, 3e-3])
    lengths = np.array([1e-3, 5e-3, 1e-3])
    e2 = scan_holes(pb, state, points, areas, lengths)
    # Two routes (a rank-one update of Z⁻¹, and Z with the hole factorized) give the
    # sensor pressures to κ(Z)ε; the misfit takes their difference from data within
    # the noise, NOISE × the pressure, so e² agrees to 2κε/NOISE (about 4e-11 here,
    # κ₁ ≈ 1.2e3–1.6e3).
    tol = 2 * _condition(pb, state) * np.finfo(float).eps / NOISE
    for k, x in enumerate(points):
        for j, area in enumerate(areas):
            y = hole_admittance(pb.freqs, area, lengths[k], pb.model.fluid)
            direct = pb.evaluate(state.with_point(x, y * state.density_ratio)).total
            assert e2[k, j] == pytest.approx(direct, rel=tol)


def test_points_of_several_walls_in_one_scan_are_scanned_as_alone(box_case):
    pb, state = box_case
    a, b = grid_points(pb.model.mesh, "y0", 0.3), grid_points(pb.model.mesh, "x1", 0.3)
    areas = np.array([1e-4, 1e-3])
    both = scan_holes(pb, state, np.vstack([a, b]), areas, [1e-3] * len(a) + [4e-3] * len(b))
    # Each point's column is solved and combined on its own: the same operations, the
    # same bits.
    np.testing.assert_array_equal(both[: len(a)], scan_holes(pb, state, a, areas, 1e-3))
    np.testing.assert_array_equal(both[len(a) :], scan_holes(pb, state, b, areas, 4e-3))


def test_leaks_located_side_by_side_are_where_each_alone_is(box_case):
    pb, state = box_case
    alone = [Leak("y0").locate(pb, state), Leak("x1", length=4e-3).locate(pb, state)]
    pb.cache.clear()
    together = locate_leaks(pb, state, [Leak("y0"), Leak("x1", length=4e-3)])
    for one, two in zip(alone, together, strict=True):
        assert two.target == one.target and two.length == one.length
        # The scans are the same bits (above), so the same lattice points win.
        np.testing.assert_array_equal(two.position, one.position)
        assert two._area_start == one._area_start
        for e_one, e_two in zip(one.scan["e2"], two.scan["e2"], strict=True):
            np.testing.assert_array_equal(e_two, e_one)
    # A place found is kept for the state: no scan the second time.
    assert Leak("y0").locate(pb, state) is together[0]
