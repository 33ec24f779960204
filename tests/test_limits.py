"""What a run will cost, said before it starts: frequency count, memory, time."""

from types import SimpleNamespace

import pytest

from cre.util.limits import MAX_FREQUENCIES, check_workload, grid_size, solve_cost


def _model(n_dofs, dim=3):
    return SimpleNamespace(n_dofs=n_dofs, mesh=SimpleNamespace(dim=dim))


def test_grid_size_counts_without_making_the_grid():
    assert grid_size(50, 350, 25) == 13
    assert grid_size(50, 350, 33) == 10
    assert grid_size(50, 350, 1e-9) == MAX_FREQUENCIES + 1  # instantly, not 3e11 floats


def test_the_estimates_follow_the_measured_points():
    # Measured (benches/forward_perf.py, peak_memory.py): 165 MiB and 0.6 s at
    # 21,213 P2 unknowns (3D).
    memory, seconds = solve_cost(21_213, 3)
    assert memory == pytest.approx(165 * 2**20) and seconds == pytest.approx(0.6)
    # N^1.4 and N^2: 146,117 unknowns measured at 2.9 GiB and 31 s; the fit is within 2x.
    memory, seconds = solve_cost(146_117, 3)
    assert 0.5 < memory / (2.9 * 2**30) < 2 and 0.5 < seconds / 31.3 < 2


def test_a_run_that_cannot_fit_in_memory_is_refused(monkeypatch):
    monkeypatch.setattr("cre.util.limits.available_memory", lambda: 8 * 2**30)
    with pytest.raises(ValueError, match=r"2,000,000 unknowns need about .* GiB .* 8.0 GiB"):
        check_workload(_model(2_000_000), 10)
    with pytest.raises(ValueError, match="at most 20,000"):
        check_workload(_model(1000), MAX_FREQUENCIES + 1)


def test_a_long_run_is_announced():
    said = []
    work = check_workload(_model(150_000), 300, echo=said.append)
    assert work.seconds > 4 * 3600
    assert said and said[0].startswith("note: 150,000 unknowns and 300 frequencies")
    said.clear()
    check_workload(_model(5_000), 13, echo=said.append)
    assert said == []
