"""cre update --reduced: the certified reduced update against the full-order one, from
the same study and the same start rule, with its full-order check reported."""

import json

import pytest
from helpers.cmd_cases import numbers, run_cli, small_study

from cre.update import PARAMETER_TOLERANCE
from cre.update.certificate import E2_TOLERANCE

FREQS = [60, 100, 140, 180, 220, 260, 300]
CHAIN = 3


@pytest.fixture(scope="module")
def example(tmp_path_factory):
    folder = tmp_path_factory.mktemp("example")
    return small_study(folder, FREQS, models={"wilson": ["wilson", "delany-bazley"]})


def _run(example, folder, *flags):
    from cre.cli import main

    assert main(["update", str(example), "-o", str(folder), "--chain", str(CHAIN), *flags]) == 0
    return json.loads((folder / "update.json").read_text())


@pytest.fixture(scope="module")
def folders(tmp_path_factory):
    return tmp_path_factory.mktemp("runs")


@pytest.fixture(scope="module")
def runs(example, folders):
    full = _run(example, folders / "full", "--full-order")
    return full, _run(example, folders / "reduced", "--reduced")


def _parameters(update):
    return {
        (m, f["label"], k): v
        for m, s in update["stage2"].items()
        for f in s["fits"]
        for k, v in f["values"].items()
    }


def test_reduced_parameters_are_the_full_order_ones_within_the_tolerance(runs):
    """Every parameter of every listed model, certified to 0.1 %, is within 0.1 % of the
    full-order update's (a parameter of value zero in its own unit, as the
    certificate counts it), and the models are ranked the same."""
    full, reduced = runs
    assert reduced["reduced"]["certified"] and full["reduced"] is None
    pf, pr = _parameters(full), _parameters(reduced)
    assert pf.keys() == pr.keys()
    for key, v in pf.items():
        assert abs(pr[key] - v) <= PARAMETER_TOLERANCE * (abs(v) or 1.0), key
    for m in full["stage2"]:
        assert reduced["stage2"][m]["best"] == full["stage2"][m]["best"]
    # What the run estimated for the parameters, reported per material and model.
    estimated = reduced["reduced"]["estimated_parameter_error"]
    for m, models in estimated.items():
        for label, errors in models.items():
            for k, e in errors.items():
                assert abs(e) <= PARAMETER_TOLERANCE * (abs(pr[(m, label, k)]) or 1.0)


def test_full_order_check_is_reported_at_two_frequencies_and_holds(runs):
    full, reduced = runs
    check = reduced["reduced"]["full_order_check"]
    assert len(check["freqs"]) >= 2 and set(check["freqs"]) <= set(FREQS)
    e2_full = {p["frequency"]: p["e2"] for p in full["stage1"]}
    # The check is the full-order e² at the reduced run's stage-1 result: the
    # full-order run's own minimum is no higher, up to where its optimizer
    # stops (a normalized gradient of 1e-10, so an e² of order 1e-20 above
    # the minimum; 1e-9 leaves room for rounding in e² itself).
    for f, e2 in zip(check["freqs"], check["e2_full"], strict=True):
        assert e2_full[f] <= e2 * (1 + 1e-9)
    assert max(check["e2_error"]) <= E2_TOLERANCE
    rows = reduced["reduced"]["rounds"]
    assert rows[-1]["worst_parameter_error"] <= PARAMETER_TOLERANCE


def test_small_models_run_on_the_full_order_by_default(example, tmp_path, capsys):
    code, out, _ = run_cli(capsys, "update", example, "-o", tmp_path / "auto", "--chain", CHAIN)
    assert code == 0 and "on the full order" in out
    data = json.loads((tmp_path / "auto" / "update.json").read_text())
    assert data["reduced"] is None


def test_reduced_runs_again_the_same(example, runs, tmp_path):
    again = _run(example, tmp_path / "again", "--reduced")
    assert numbers(again) == numbers(runs[1])


def test_resuming_a_full_order_run_with_reduced_is_refused(example, tmp_path, capsys):
    folder = tmp_path / "f"
    run_cli(capsys, "update", example, "-o", folder, "--full-order", "--chain", CHAIN)
    (folder / "update.json").unlink()
    code, _, err = run_cli(
        capsys, "update", example, "-o", folder, "--resume", "--reduced", "--chain", CHAIN
    )
    assert code == 1 and "cannot resume" in err and "reduced basis" in err


def test_report_says_the_run_was_reduced_and_checked(runs, folders, capsys):
    code, _, _ = run_cli(capsys, "report", folders / "reduced")
    text = (folders / "reduced" / "report.html").read_text()
    check = runs[1]["reduced"]["full_order_check"]
    assert code == 0 and "Both stages ran on a reduced basis" in text
    assert f"{', '.join(f'{f:g}' for f in check['freqs'])} Hz" in text
    code, _, _ = run_cli(capsys, "report", folders / "full")
    assert "reduced basis" not in (folders / "full" / "report.html").read_text()


def test_resume_runs_the_reduced_update_again_with_the_same_numbers(example, runs, tmp_path):
    """A run killed after stage 1 (no update.json) resumes: the reduced stage 1 is
    not checkpointed, so it runs again, and the numbers are those of an
    uninterrupted run."""
    folder = tmp_path / "killed"
    _run(example, folder, "--reduced")
    (folder / "update.json").unlink()
    resumed = _run(example, folder, "--reduced", "--resume")
    assert numbers(resumed) == numbers(runs[1])


def test_an_estimate_that_cannot_be_made_is_one_line_that_points_to_the_full_order(
    example, tmp_path, capsys, monkeypatch
):
    import cre.commands.update_reduced as command
    from cre.update import EnrichmentError

    def cannot(*args, **kwargs):
        raise EnrichmentError("the basis error of x cannot be estimated at 60 Hz")

    monkeypatch.setattr(command, "certified_fit", cannot)
    code, _, err = run_cli(capsys, "update", example, "-o", tmp_path / "x", "--reduced")
    assert code == 1 and err.count("\n") == 1
    assert "cannot be certified" in err and "60 Hz" in err and "--full-order" in err
    assert not (tmp_path / "x" / "update.json").exists()
