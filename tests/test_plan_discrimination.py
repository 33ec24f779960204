"""Planning for discrimination: the separation of two hypotheses, its algebra and its check."""

import json

import numpy as np
import pytest

from cre.diagnosis.walls import Absorber, Panel
from cre.fem.forward import frequency_response
from cre.fem.geometry import box
from cre.fem.mesh_io import write_mesh
from cre.io.csv_pair import write_csv_pair
from cre.io.measurements import Measurements
from cre.plan.candidates import read_positions
from cre.plan.discrimination import ROUNDS, _Pair, plan_discrimination
from cre.plan.hypotheses import (
    HypothesisError,
    hypotheses_of,
    make_hypothesis,
    parse_named,
    read_candidates,
)
from cre.plan.information import PRIOR
from cre.plan.problem import plan_problem
from cre.study import load_study

FREQS = [120.0, 160.0, 200.0, 240.0]
SOURCE = (0.12, 0.15, 0.1)

STUDY = """\
[mesh]
file = "box.msh"
order = 1

[[excitation]]
point = [0.12, 0.15, 0.1]
volume_velocity = 1e-3
reference = "1"

[[material]]
name = "carpet"
patches = ["z0"]
models = ["miki"]
thickness = 0.015
parameters = { flow_resistivity = 25000.0 }

[measurements]
sensors = "sensors.csv"
frf = "frf.csv"
frf_unit = "Pa/(m^3/s)"

[update]
frequencies = [120, 160, 200, 240]
r = 0.5

[plan]
spacing = 0.15
clearance = 0.1
noise = 0.01
"""


@pytest.fixture(scope="module")
def study(tmp_path_factory):
    """A box with a carpet, a hidden ceiling absorber, four microphones in its lower half."""
    from cre.admittance import get_model

    folder = tmp_path_factory.mktemp("disc")
    mesh = box(mesh_size=0.2)
    write_mesh(mesh, folder / "box.msh")
    from cre.fem.model import AcousticModel

    model = AcousticModel(mesh, order=1)
    fluid = model.fluid
    carpet = get_model("miki").fix(thickness=0.015)
    hidden = get_model("miki").fix(thickness=0.01)
    adm = {
        "z0": lambda f: carpet.admittance(f, fluid, flow_resistivity=25000.0),
        "z1": lambda f: hidden.admittance(f, fluid, flow_resistivity=20000.0),
    }
    rng = np.random.default_rng(1)
    pts = rng.uniform([0.3, 0.2, 0.1], [0.85, 0.65, 0.3], (4, 3))
    from cre.fem.sources import PointSource

    h = frequency_response(model, FREQS, pts, [PointSource(SOURCE, 1e-3)], adm).values
    sigma = 0.01 * np.sqrt(np.mean(np.abs(h) ** 2, axis=(0, 1)))
    noisy = h + sigma * (rng.standard_normal(h.shape) + 1j * rng.standard_normal(h.shape)) / 2**0.5
    m = Measurements(
        np.array(FREQS),
        noisy,
        tuple(f"m{i}" for i in range(4)),
        pts,
        ("1",),
        sigma=sigma,
        source="test",
    )
    write_csv_pair(m, folder / "sensors.csv", folder / "frf.csv")
    (folder / "study.toml").write_text(STUDY)
    return load_study(folder / "study.toml")


@pytest.fixture(scope="module")
def problem(study):
    """The plan adds to the four microphones measured."""
    keep = read_positions(study.path.parent / "sensors.csv", 3)
    with pytest.warns(UserWarning, match="point source"):
        return plan_problem(study, keep)


@pytest.fixture(scope="module")
def hypotheses(problem):
    return hypotheses_of(problem, "absorber:z1,panel:z1")


def _direct(pair, rows):
    """``min_δ Σ (r − Jδ)ᴴ A⁻¹ (r − Jδ)`` with the dense covariance of the set."""
    v = pair.vectors
    k = v.shape[-1] - 1
    q, b, g = 0.0, np.zeros(k), np.zeros((k, k))
    for i in range(v.shape[0]):
        a = np.diag(pair.sigma[rows] ** 2).astype(complex)
        if pair.beta and pair.error is not None:
            s = np.array([pair.error.column(t)[i] for t in rows])  # s[t] = S[:, t]
            a = a + pair.beta * s[:, rows].T
        ainv = np.linalg.inv(a)
        for lo in range(v.shape[1]):
            r, j = v[i, lo, rows, 0], v[i, lo, rows, 1:]
            q += np.real(r.conj() @ ainv @ r)
            b += np.real(j.conj().T @ ainv @ r)
            g += np.real(j.conj().T @ ainv @ j)
    return q - b @ np.linalg.solve(g + PRIOR * np.eye(k), b)


def test_the_separation_and_its_increments_are_the_dense_least_squares(problem, hypotheses):
    sampled = [
        problem.response.sample(problem.freqs, h.state, h.derivative, model_error=True)
        for h in hypotheses
    ]
    sigma = problem.sigma(sampled[0].rms_level())
    pair = _Pair(sampled[0], sampled[1], sigma, problem.beta)
    rows = [*problem.kept_index, *(int(i) for i in problem.candidate_index[[3, 11, 20]])]
    base, lam = pair.separations(rows)
    # The same algebra, whitened against dense: they differ by rounding only.
    assert base == pytest.approx(_direct(pair, rows), rel=1e-8)
    for c in problem.candidate_index[[0, 7, 15]]:
        assert lam[c] == pytest.approx(_direct(pair, [*rows, int(c)]), rel=1e-8)
    # A point of the set adds nothing.
    assert lam[rows[0]] == pytest.approx(base, rel=1e-10)
    # Noise alone: β = 0 is the Fisher separation.
    fisher = _Pair(sampled[0], sampled[1], sigma, 0.0)
    assert fisher.separations(rows)[0] == pytest.approx(_direct(fisher, rows), rel=1e-8)


def test_hypothesis_derivatives_are_differences_of_the_effect(problem, hypotheses):
    pb = problem.diagnosis_problem()
    for h in hypotheses:
        x = h.effect.vector(h.values)
        for k, par in enumerate(h.effect.parameters):
            u = par.to_internal(x[k])
            lo, hi = par.internal_bounds()
            step = 1e-6 * max(1.0, abs(u))

            def admittance(v, x=x, k=k, par=par, effect=h.effect):
                xs = x.copy()
                xs[k] = par.to_physical(v)
                return make_hypothesis(
                    pb, problem.state, effect, effect.values(xs)
                ).state.admittance

            if lo < u - 2 * step and u + 2 * step < hi:
                fd = (admittance(u + step) - admittance(u - step)) / (2 * step)
            else:  # on a bound: the second-order one-sided difference, inward
                s = step if u - 2 * step <= lo else -step
                fd = (-3 * admittance(u) + 4 * admittance(u + s) - admittance(u + 2 * s)) / (2 * s)
            an = h.derivative.admittance[..., k]
            assert np.abs(fd - an).max() < 1e-5 * np.abs(an).max()


def test_the_plan_separates_better_than_random_layouts_and_the_cre_confirms(problem, hypotheses):
    plan = plan_discrimination(problem, hypotheses, 2, n_random=10)
    sep = plan.separation
    assert sep["plan"]["minimum"] > sep["kept"]["minimum"]
    assert sep["plan"]["minimum"] >= max(plan.random) - 1e-9 * abs(max(plan.random))
    assert sep["plan"]["minimum"] > sep["random"]["minimum"]
    # The rounds end when the layout stays, or after ROUNDS.
    assert 1 <= len(plan.rounds) <= ROUNDS
    if len(plan.rounds) < ROUNDS:
        assert plan.rounds[-1]["positions"] == plan.rounds[-2]["positions"]
    assert set(plan.cre_separation) == set(sep["plan"])


def test_named_hypotheses_errors():
    patches = ["z0", "z1"]
    with pytest.raises(HypothesisError, match="at least two"):
        parse_named("absorber:z1", patches)
    with pytest.raises(HypothesisError, match="needs a patch"):
        parse_named("absorber,panel:z1", patches)
    with pytest.raises(HypothesisError, match="no patch 'roof'"):
        parse_named("absorber:roof,panel:z1", patches)
    with pytest.raises(HypothesisError, match="cannot tell apart 'mould'"):
        parse_named("mould:z1,panel:z1", patches)
    assert [type(e) for e in parse_named("absorber:z1, panel:z1", patches)] == [Absorber, Panel]


def test_candidates_of_a_diagnosis_json(tmp_path):
    path = tmp_path / "diagnosis.json"
    path.write_text(
        json.dumps(
            {
                "candidates": [
                    {
                        "effect": "absorber",
                        "target": "z1",
                        "parameters": {"flow_resistivity": 3e4, "thickness": 0.01},
                    },
                    {"effect": "source_gain", "target": None, "parameters": {"gain": 1.1}},
                    {
                        "effect": "panel",
                        "target": "z1",
                        "parameters": {"mass": 2.0, "resistance": 300.0, "stiffness": 1e6},
                    },
                ]
            }
        )
    )
    got = read_candidates(path, ["z0", "z1"])
    assert [type(e) for e, _ in got] == [Absorber, Panel]  # the gain is skipped
    assert got[0][1] == {"flow_resistivity": 3e4, "thickness": 0.01}
    path.write_text(json.dumps({"candidates": []}))
    with pytest.raises(HypothesisError, match="fewer than two candidates"):
        read_candidates(path, ["z0", "z1"])
    path.write_text("{not json")
    with pytest.raises(HypothesisError, match="not a readable diagnosis.json"):
        read_candidates(path, ["z0", "z1"])


def test_the_unfitted_separation_is_the_full_order_cres_misfit(problem, hypotheses):
    # Σ_f e²/β of the full-order CRE (theory §4, path C) with the data of H and the
    # state of O is dᴴ(W⁻¹ + βS)⁻¹d: the separation before O moves, from the
    # reduced basis at candidate points. Without a static correction at each point
    # this was off by 3 times; the basis' own error is 1 % (measured 0.8 %).
    from cre.diagnosis.problem import Problem
    from cre.plan.identification import layout_functional
    from cre.plan.information import whiten
    from cre.plan.intervals import state_pressures

    truth, rival = hypotheses
    sampled = [
        problem.response.sample(problem.freqs, h.state, h.derivative, model_error=True)
        for h in hypotheses
    ]
    sigma = problem.sigma(sampled[0].rms_level())
    rows = [*problem.kept_index, *(int(i) for i in problem.candidate_index[[5, 30]])]
    pair = _Pair(sampled[0], sampled[1], sigma, problem.beta)
    vt, _ = whiten(pair.vectors, pair.variance, sigma, problem.beta, pair.error, rows)
    q = float(np.sum(np.abs(vt[..., 0]) ** 2))
    fx = layout_functional(problem, rows, sigma)
    data = state_pressures(fx, problem.freqs, truth.state)
    e2 = Problem(fx, problem.freqs, data, noise_known=True).evaluate(rival.state).total
    assert q == pytest.approx(e2 / fx.beta, rel=0.02)
