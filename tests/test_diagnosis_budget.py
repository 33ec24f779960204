"""The candidate fits in two rounds (cre.diagnosis.budget): who continues, from where,
with how many iterations, and what a fit reports it spent."""

from __future__ import annotations

import numpy as np

from cre.diagnosis import budget
from cre.diagnosis.budget import fit_in_rounds
from cre.diagnosis.fitting import Fit
from cre.diagnosis.tasks import FitTask


class _Effect:
    """Stands for a candidate whose first-round fit ends at a given Σe²."""

    kind = "absorber"
    n_params = 1

    def __init__(self, name: str, first_total: float, converged: bool = False):
        self.label = name
        self.first_total = first_total
        self.converged = converged

    def vector(self, values):
        return np.array([values["x"]])


class _Evaluation:
    def __init__(self, total):
        self.total = total


def _fit(effect, total, x, evaluations, converged):
    return Fit(effect, {"x": x}, {}, None, _Evaluation(total), evaluations, 1.0, converged)


class _Runner:
    """Records every task it runs; a first-round task ends at its effect's total, a
    continued one (given a start) at half of it."""

    def __init__(self):
        self.runs: list[FitTask] = []

    def __call__(self, problem, state, tasks, done):
        out = []
        for i, t in enumerate(tasks):
            self.runs.append(t)
            e = t.effect
            if t.starts is None:
                fit = _fit(e, e.first_total, 1.0, 10, e.converged)
            else:
                fit = _fit(e, e.first_total / 2, float(t.starts[0][0]) + 1, 7, True)
            out.append(fit)
            done(i, fit)
        return out


def test_only_the_unconverged_leaders_continue_from_where_they_stopped(monkeypatch):
    monkeypatch.setattr(budget, "LEADING", 3)
    monkeypatch.setattr(budget, "LEADING_RATIO", 3.0)
    totals = {"a": 5.0, "b": 1.0, "c": 2.5, "d": 40.0, "e": 2.0, "f": 100.0}
    effects = {k: _Effect(k, v) for k, v in totals.items()}
    effects["e"].converged = True  # converged in the first round: nothing to continue
    tasks = [FitTask(e, max_iterations=80) for e in effects.values()]
    runner = _Runner()
    fits = fit_in_rounds(runner, None, None, tasks)
    first = runner.runs[: len(tasks)]
    assert all(t.max_iterations == budget.FIRST_ITERATIONS for t in first)
    again = [t.effect.label for t in runner.runs[len(tasks) :]]
    # Lowest Σe²: b, e, c (the three leaders), then a at 5 > 3 × 1; e converged.
    expected = ["b", "c"]
    assert sorted(again) == expected
    for t in runner.runs[len(tasks) :]:
        assert t.max_iterations == 80 - budget.FIRST_ITERATIONS
        np.testing.assert_array_equal(t.starts[0], [1.0])  # the first round's end
    by_name = {f.effect.label: f for f in fits}
    for k in totals:
        if k in expected:
            assert by_name[k].total == totals[k] / 2
            assert by_name[k].evaluations == 17  # both rounds counted
            assert by_name[k].seconds == 2.0
        else:
            assert by_name[k].total == totals[k]
            assert by_name[k].evaluations == 10
    assert [f.effect.label for f in fits] == list(totals)  # the tasks' order


def test_a_fit_marked_always_gets_its_whole_budget_and_is_not_compared():
    effects = [_Effect("x", 1.0), _Effect("null", 1e-6)]
    tasks = [FitTask(e, max_iterations=80) for e in effects]
    runner = _Runner()
    refined = []
    fit_in_rounds(
        runner, None, None, tasks, always=[False, True], refined=lambda k, n, f: refined.append(k)
    )
    assert runner.runs[1].max_iterations == 80
    # The null's tiny Σe² does not push the candidate out of the leaders.
    assert [t.effect.label for t in runner.runs[2:]] == ["x"]
    assert refined == [1]


def test_a_budget_within_the_first_round_is_kept_as_it_is():
    tasks = [FitTask(_Effect("short", 1.0), max_iterations=5)]
    runner = _Runner()
    fit_in_rounds(runner, None, None, tasks)
    assert [t.max_iterations for t in runner.runs] == [5]
