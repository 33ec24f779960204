"""The parts of cre.plan: the cavity's geometry, the sensitivities, the information."""

import numpy as np
import pytest

from cre.diagnosis.problem import ModelState
from cre.fem.forward import frequency_response
from cre.fem.geometry import box, cabin_3d, clearance_3d, rectangle
from cre.fem.model import AcousticModel
from cre.fem.sources import PointSource, load_cases
from cre.plan import response
from cre.plan.candidates import grid_candidates, read_positions
from cre.plan.cavity import inside, wall_distance
from cre.plan.information import Design, condition, criterion, gains
from cre.plan.response import FullOrderResponse, ReducedResponse, unknown_derivative
from cre.plan.selection import select
from cre.reduced import ReducedCreFunctional, build_basis
from cre.study.plan import Exclusion


@pytest.fixture(scope="module")
def cabin():
    return cabin_3d(mesh_size=0.25)


def test_inside_and_wall_distance_match_the_cabins_exact_clearance(cabin):
    # clearance_3d is the exact signed distance of the cabin's geometry, which the
    # mesh's flat facets represent exactly: both must agree to rounding.
    rng = np.random.default_rng(0)
    pts = rng.uniform([0.0, 0.0, 0.1], [2.6, 1.4, 1.2], size=(1500, 3))
    exact = clearance_3d(pts)
    clear = np.abs(exact) > 1e-6  # points on a wall are either
    assert np.array_equal(inside(cabin, pts)[clear], (exact > 0)[clear])
    air = exact > 1e-6
    assert np.abs(wall_distance(cabin, pts[air]) - exact[air]).max() < 1e-12
    limited = wall_distance(cabin, pts[air], limit=0.1)
    assert np.array_equal(np.isfinite(limited), exact[air] < 0.1)


def test_wall_distance_in_2d():
    mesh = rectangle(lx=1.0, ly=0.5, mesh_size=0.15)
    pts = np.array([[0.3, 0.2], [0.9, 0.45], [0.5, 0.25]])
    exact = np.minimum.reduce([pts[:, 0], 1.0 - pts[:, 0], pts[:, 1], 0.5 - pts[:, 1]])
    assert np.allclose(wall_distance(mesh, pts), exact, atol=1e-12)
    assert inside(mesh, pts).all() and not inside(mesh, [[1.2, 0.2]]).any()


def test_the_grid_keeps_its_clearance_and_leaves_the_excluded_regions_out(cabin):
    grid = grid_candidates(cabin, spacing=0.15, clearance=0.12)
    assert clearance_3d(grid.points).min() >= 0.12 - 1e-12
    seat = Exclusion(patches=("seat_cushion", "seat_backrest"), distance=0.3)
    box_out = Exclusion(box=((0.0, 0.0, 0.0), (0.8, 1.4, 2.0)))
    fewer = grid_candidates(cabin, spacing=0.15, clearance=0.12, exclude=[seat, box_out])
    assert 0 < len(fewer) < len(grid)
    assert fewer.points[:, 0].min() > 0.8
    seat_points = wall_distance(
        cabin,
        fewer.points,
        np.concatenate([cabin.patches["seat_cushion"], cabin.patches["seat_backrest"]]),
    )
    assert seat_points.min() >= 0.3
    # Every grid point survives that is not excluded: none is lost on the way.
    kept = grid.points[(grid.points[:, 0] > 0.8)]
    d = wall_distance(
        cabin, kept, np.concatenate([cabin.patches["seat_cushion"], cabin.patches["seat_backrest"]])
    )
    assert len(fewer) == int(np.sum(d >= 0.3))


def test_positions_file_errors_name_the_line(tmp_path):
    path = tmp_path / "sensors.csv"
    path.write_text("sensor,x,y,z\na,0.1,0.2,0.3\nb,0.1,oops,0.3\n")
    with pytest.raises(ValueError, match=r"line 3, column 'y': 'oops' is not a number"):
        read_positions(path, 3)
    path.write_text("name,x,y,z\n")
    with pytest.raises(ValueError, match="line 1: header"):
        read_positions(path, 3)
    path.write_text("sensor,x,y,z,sigma\na,100,200,300,0.5\n")
    got = read_positions(path, 3, "mm")
    assert np.allclose(got.points, [[0.1, 0.2, 0.3]]) and got.sigma.tolist() == [0.5]


@pytest.fixture(scope="module")
def box_case():
    """A coarse P1 box, a monopole, two walls with admittance, three points."""
    model = AcousticModel(box(mesh_size=0.25), order=1)
    rho_c = model.fluid.impedance
    freqs = np.array([150.0, 260.0])
    exc = [PointSource((0.15, 0.15, 0.15), 1e-3)]
    pts = np.array([[0.55, 0.45, 0.35], [0.8, 0.6, 0.2], [0.6, 0.25, 0.45]])
    a0 = {"z1": (0.3 - 0.2j) / rho_c, "x0": (0.1 + 0.05j) / rho_c}
    table = model.admittance_table(freqs, a0)
    state = ModelState(
        table, np.full(2, complex(model.fluid.sound_speed)), np.ones((2, 1), complex)
    )
    unknowns = {"ceiling": ["z1"], "wall": ["x0"]}
    return model, freqs, exc, pts, a0, state, unknowns


@pytest.mark.parametrize("one_factorization", [True, False])
def test_full_order_sensitivities_match_differences_of_the_forward_model(
    box_case, one_factorization, monkeypatch
):
    model, freqs, exc, pts, a0, state, unknowns = box_case
    rho_c = model.fluid.impedance
    d = unknown_derivative(model.patch_names, freqs, unknowns, rho_c)
    if not one_factorization:  # the points' fields cost more than a factorization
        monkeypatch.setattr(response, "FACTORIZATION_IN_COLUMNS", -len(pts))
    full = FullOrderResponse(model, load_cases(exc), pts)
    assert full.one_factorization(4) == one_factorization
    s = full.sample(freqs, state, d)
    ref = frequency_response(model, freqs, pts, exc, a0).values
    assert np.abs(s.pressure - ref).max() <= 1e-12 * np.abs(ref).max()
    # Central differences of the forward model in x = ρc·a: truncation O(h²) with
    # h = 1e-5 (|x| ≈ 0.3) and rounding ε|p|/h ≈ 1e-11 relative; measured 5e-10.
    h = 1e-5
    for q, patches in enumerate(unknowns.values()):
        for part, dz in ((0, 1.0), (1, 1j)):
            up, down = dict(a0), dict(a0)
            up[patches[0]] += h * dz / rho_c
            down[patches[0]] -= h * dz / rho_c
            fd = (
                frequency_response(model, freqs, pts, exc, up).values
                - frequency_response(model, freqs, pts, exc, down).values
            ) / (2 * h)
            an = s.sensitivity[..., 2 * q + part]
            assert np.abs(fd - an).max() < 1e-7 * np.abs(an).max()


def test_cre_information_is_the_cres_exact_hessian_and_grows_by_rank_updates(box_case):
    model, freqs, exc, pts, a0, state, unknowns = box_case
    rho_c = model.fluid.impedance
    basis = build_basis(model, (freqs[0], freqs[-1]), sensors=pts)
    sigma = np.array([0.02, 0.03, 0.025])
    with pytest.warns(UserWarning, match="point source"):
        fx = ReducedCreFunctional(model, pts, exc, unknowns, sigma=sigma, basis=basis)
    resp = ReducedResponse(fx, pts)
    d = unknown_derivative(model.patch_names, freqs, unknowns, rho_c)
    sampled = resp.sample(freqs, state, d, model_error=True)
    design = Design(sampled, sigma, fx.beta, shared=False)
    full = condition(design, [0, 1, 2])
    for i, f in enumerate(freqs):
        # Data that the model explains exactly: e² = β dᴴA⁻¹d has the Hessian
        # 2β Re(JᴴA⁻¹J) in x = ρc·a; the functional's Hessian is in a.
        res = fx.evaluate(
            f, sampled.pressure[i], {u: a0[p[0]] for u, p in unknowns.items()}, hessian=True
        )
        hess = res.hessian / (fx.beta * rho_c**2)
        assert np.abs(hess - full.information[i]).max() < 1e-10 * np.abs(hess).max()
    two = condition(design, [0, 2])
    grown = two.information + np.einsum("fkq,fjq->fkj", two.increments[:, 1], two.increments[:, 1])
    assert np.allclose(grown, full.information, rtol=1e-12, atol=1e-12 * np.abs(grown).max())
    # The gains (determinant lemma, Woodbury) are the criterion's differences.
    for kind in ("D", "A"):
        for shared in (False, True):
            g = gains(two, kind, shared)[1]
            diff = criterion(full.information, kind, shared) - criterion(
                two.information, kind, shared
            )
            assert g == pytest.approx(diff, rel=1e-9, abs=1e-12)
    fisher = condition(Design(sampled, sigma, 0.0, shared=False), [0, 1, 2]).information
    manual = np.einsum(
        "flpk,flpj,p->fkj", sampled.sensitivity.conj(), sampled.sensitivity, 1 / sigma**2
    )
    assert np.allclose(fisher, 2 * manual.real, rtol=1e-12)


def test_greedy_and_exchange_find_the_best_pair_of_a_small_problem():
    # An additive criterion with an interaction: the greedy's first pick is not in
    # the best pair, and the exchange pass must find it.
    worth = np.array([5.0, 4.0, 4.0, 1.0])
    bonus = {(1, 2): 3.0}

    def value(s):
        return float(worth[s].sum()) + sum(v for k, v in bonus.items() if set(k) <= set(s))

    def gains_of(s):
        return np.array([value([*s, i]) - value(s) if i not in s else 0.0 for i in range(4)])

    sel = select(2, [], range(4), value, gains_of)
    assert sorted(sel.chosen) == [1, 2] and sel.value == 11.0 and sel.exchanges >= 1
    greedy = select(2, [], range(4), value, gains_of, exchange=False)
    assert greedy.chosen[0] == 0
