"""Stage 1 and the one-stage baseline on a small 2D case with exact data."""

import numpy as np
import pytest
from helpers.cre_cases import make_case

from cre.admittance import get_model
from cre.update import OperatingPoint, Stage1Options, Stage1Point, one_stage, stage1


@pytest.fixture(scope="module")
def sweep():
    """Two materials, three frequencies, noise-free measurements."""
    cases = [
        make_case(dim=2, order=2, n_materials=2, n_sensors=10, frequency=f)
        for f in (120.0, 160.0, 200.0)
    ]
    measured = np.array([c.measured for c in cases])
    return cases[0].functional, np.array([120.0, 160.0, 200.0]), measured, cases


def test_stage1_recovers_constant_admittances(sweep):
    functional, freqs, measured, cases = sweep
    res = stage1(functional, OperatingPoint(freqs, measured, cases[0].start))
    assert res.all_converged
    for m, a in cases[0].truth.items():
        assert np.allclose(res.admittance(m), a, rtol=1e-6)
    first = res.points[0]
    assert first.e2 < 1e-12 * first.e2_start
    assert first.evaluations >= first.iterations > 0
    # Warm start: later frequencies begin at the previous solution and need fewer steps.
    assert res.points[1].e2_start < 1e-6 * first.e2_start


def test_stage1_reuses_done_points_and_reports_each_new_one(sweep):
    functional, freqs, measured, cases = sweep
    full = stage1(functional, OperatingPoint(freqs, measured, cases[0].start))
    seen = []
    again = stage1(
        functional,
        OperatingPoint(freqs, measured, cases[0].start),
        done={120.0: full.points[0]},
        on_point=seen.append,
    )
    assert [p.frequency for p in seen] == [160.0, 200.0]
    assert again.points[0] is full.points[0]
    record = full.points[1].to_dict()
    assert Stage1Point.from_dict(record).to_dict() == record  # NaN travels as null


def test_stage1_starts_where_it_is_told_and_still_converges(sweep):
    functional, freqs, measured, cases = sweep
    # At 160 Hz a given start (an earlier run's result, say) replaces the
    # neighbour's solution; the other frequencies keep the chain.
    given = {m: a * (1.05 + 0.02j) for m, a in cases[1].truth.items()}
    res = stage1(functional, OperatingPoint(freqs, measured, cases[0].start), starts={160.0: given})
    at_given = functional.evaluate(160.0, measured[1], given).total
    # The start goes through ρc·a and back: at most 2 ulps on each part of a,
    # and 5 % from the minimum e² moves about 2/0.05 = 40 times as much as a
    # does in relative terms, so 100 ε covers the round trip.
    assert res.points[1].e2_start == pytest.approx(at_given, rel=100 * np.finfo(float).eps)
    # The chain would have started at 120 Hz's answer, the truth of these
    # noise-free constant admittances, where e² is at the optimizer's floor
    # (the 1e-6 of the warm-start check above): the given start was used.
    chained = stage1(functional, OperatingPoint(freqs, measured, cases[0].start))
    assert chained.points[1].e2_start < 1e-6 * at_given
    assert res.all_converged
    for m, a in cases[0].truth.items():  # the recovery bound of the test above, same options
        assert np.allclose(res.admittance(m), a, rtol=1e-6)
    with pytest.raises(ValueError, match="start at 160 Hz has no admittance for material.*m1"):
        stage1(
            functional,
            OperatingPoint(freqs, measured, cases[0].start),
            starts={160.0: {"m0": 1e-3}},
        )


def test_non_convergence_is_reported_not_hidden(sweep):
    functional, freqs, measured, cases = sweep
    res = stage1(
        functional,
        OperatingPoint(freqs[:1], measured[:1], cases[0].start),
        options=Stage1Options(max_iterations=1, uncertainty=False),
    )
    point = res.points[0]
    assert not point.converged and "ITERATIONS" in point.message.upper()
    assert point.admittance != cases[0].start  # a step was taken and kept


def test_stage1_rejects_missing_start_and_bad_shapes(sweep):
    functional, freqs, measured, cases = sweep
    with pytest.raises(ValueError, match="no starting admittance for material.*m1"):
        stage1(functional, OperatingPoint(freqs, measured, {"m0": 1e-3}))
    with pytest.raises(ValueError, match=r"expected \(3 frequencies, 1 load cases, 10 sensors\)"):
        stage1(functional, OperatingPoint(freqs, measured[:2], cases[0].start))
    gains = OperatingPoint(freqs, measured, cases[0].start, load_gain=np.ones(1))
    with pytest.raises(ValueError, match="stage 1 takes no load gains"):
        stage1(functional, gains)


def test_one_stage_recovers_model_parameters():
    """A Delany-Bazley wall whose flow resistivity is found from the CRE directly."""
    from cre.fem.forward import frequency_response
    from cre.fem.geometry import rectangle
    from cre.fem.model import AcousticModel
    from cre.functional import CreFunctional

    model = AcousticModel(rectangle(lx=1.0, ly=0.5, mesh_size=0.1), order=2)
    wall = get_model("delany-bazley").fix(thickness=0.05)
    freqs = np.array([150.0, 250.0, 350.0])
    rng = np.random.default_rng(0)
    sensors = rng.uniform([0.05, 0.05], [0.95, 0.45], (8, 2))
    adm = {"x1": lambda f: wall.admittance(f, flow_resistivity=2.5e4)}
    measured = frequency_response(model, freqs, sensors, {"x0": 1.0}, adm).values
    functional = CreFunctional(model, sensors, {"x0": 1.0}, {"wall": ["x1"]})
    res = one_stage(
        functional, freqs, measured, {"wall": wall}, start={"wall.flow_resistivity": 1.5e4}
    )
    assert res.converged
    assert abs(res.values["wall.flow_resistivity"] / 2.5e4 - 1) < 1e-6
    assert res.evaluations == len(freqs) * (res.evaluations // len(freqs))
