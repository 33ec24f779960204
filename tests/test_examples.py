"""Every example script runs, at reduced size, and shows what it claims."""

import importlib.util
import sys
from pathlib import Path

import numpy as np

EXAMPLES = Path(__file__).resolve().parent.parent / "examples"


def load(name):
    spec = importlib.util.spec_from_file_location(name, EXAMPLES / f"{name}.py")
    module = importlib.util.module_from_spec(spec)
    sys.modules[name] = module
    spec.loader.exec_module(module)
    return module


def test_paper_2d_validation_recovers_parameters_within_one_percent(tmp_path):
    ex = load("paper_2d_validation")
    res = ex.run(out=tmp_path, **ex.QUICK)
    for method in ("two_stage", "one_stage"):
        assert max(res[method]["errors"].values()) < 0.01, res[method]["errors"]
    assert (tmp_path / "fig4_admittances.png").stat().st_size > 10_000
    assert res["two_stage"]["evaluations"] < res["one_stage"]["evaluations"]


def test_tricarmo_3d_runs_and_ranks_models(tmp_path):
    ex = load("tricarmo_3d")
    quick = dict(ex.QUICK, freqs=np.arange(50.0, 351.0, 100.0), n_microphones=6)
    res = ex.run(out=tmp_path, reduced=True, one_stage_baseline=True, **quick)
    # The one-stage baseline minimizes Σe² itself: from the same start on the same
    # functional it ends at or below the two-stage Wilson result's Σe².
    one = res["one_stage"]
    assert one["converged"] and one["e2"] <= one["two_stage_e2"] * (1 + 1e-9)
    assert set(one["values"]) == set(ex.TRUTH)
    # The reduced stage 1 is checked against the full-order CRE.
    check = res["full_order_check"]
    assert len(check["freqs"]) >= 2 and max(check["e2_error"]) < 0.01
    # ... and its fitted parameters are certified to 0.1 %.
    assert res["reduced_basis"]["parameter_enrichment"][-1][1] <= 1e-3
    assert set(res["fits"]["wilson"]["basis_error"]) == set(res["fits"]["wilson"]["values"])
    assert res["best_model"] == "two-layer wilson"
    assert set(res["table3"]) == set(ex.TRUTH)
    assert abs(sum(res["table2_time_share_percent"].values()) - 100) < 1e-9
    for name in ("fig7_9_driver_ear.png", "fig8_seat_admittance.png", "tricarmo_3d.json"):
        assert (tmp_path / name).exists()
    err = res["accumulated_error_at_350Hz"]
    assert err["updated"] < err["initial"] and err["updated"] < err["undamped"]


def test_identifiability_reports_coverage_per_setting(tmp_path):
    ex = load("identifiability")
    res = ex.run(out=tmp_path, **ex.QUICK)
    assert len(res["table"]) == len(ex.QUICK["mics"]) * len(ex.QUICK["noises"])
    for row in res["table"]:
        assert set(row["coverage"]) == set(ex.TRUTH)
        assert all(0.0 <= c <= 1.0 for c in row["coverage"].values())
        assert all(w > 0 for w in row["median_relative_width"].values())
    assert "| mics | noise |" in (tmp_path / "identifiability.md").read_text()
