"""The Python benchmark runs end to end and prints its tables (no timings are checked)."""

import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from cre.update import PARAMETER_TOLERANCE
from cre.update.certificate import E2_TOLERANCE, PRESSURE_TOLERANCE

BENCHES = Path(__file__).resolve().parents[1] / "benches"

pytest.importorskip("skfem", reason="the benchmark compares against scikit-fem")


def run_bench(script: str, *args: str, timeout: float) -> str:
    """What ``benches/<script>`` with ``args`` prints; fails with the end of its errors."""
    done = subprocess.run(
        [sys.executable, str(BENCHES / script), *args],
        capture_output=True,
        text=True,
        timeout=timeout,
        check=False,
    )
    assert done.returncode == 0, done.stderr[-2000:]
    return done.stdout


def test_forward_perf_quick_prints_tables():
    out = run_bench("forward_perf.py", "--quick", timeout=120)
    for title in (
        "### Assembly",
        "### Factorization + solve of Z",
        "### Peak resident memory",
        "### Growth",
    ):
        assert title in out
    # Two quick sizes: one Markdown row per size under each size-indexed table.
    assembly = out.split("### Assembly")[1].split("###")[0]
    rows = [line for line in assembly.splitlines() if line.startswith("| 0.")]
    assert len(rows) == 2
    assert "nan" not in out.split("### Growth")[1]


def test_update_speedup_quick_compares_both_paths():
    out = run_bench("update_speedup.py", "--quick", timeout=300)
    rows = {
        line.split("|")[1].strip(): line.split("|")
        for line in out.splitlines()
        if line.startswith("| reduced") or line.startswith("| full order")
    }
    # The bench's default row: the library's own tolerances.
    reduced = f"reduced, tol {E2_TOLERANCE:g}/{PRESSURE_TOLERANCE:g}/{PARAMETER_TOLERANCE:g}"
    assert set(rows) == {reduced, "full order"}
    # The same update on both paths: the reduced stage-1 answer and the Wilson
    # parameters (certified to 0.1 %) must equal the full-order ones within 0.1 %
    # (the reduced-order issue's requirement).
    assert float(rows[reduced][8]) < 1e-3 and float(rows[reduced][9]) < PARAMETER_TOLERANCE
    assert float(rows["full order"][8]) == 0.0
    assert "as the reduced run estimates it from its certificate" in out


def test_curvature_perf_runs_on_a_coarse_mesh_and_agrees_with_the_differences():
    out = run_bench(
        "curvature_perf.py",
        "--mesh-size",
        "0.3",
        "--rounds",
        "1",
        "--stage1-freqs",
        "1",
        timeout=300,
    )
    rows = [
        line.split("|")
        for line in out.splitlines()
        if line.startswith("| full order") or line.startswith("| reduced")
    ]
    assert len(rows) == 2
    # Exact against central differences at h = 1e-4|a|: the differences' own
    # truncation (≈ 1e-9 here, measured), far below any missing term.
    assert all(float(row[6]) < 1e-6 for row in rows)


def test_product_perf_runs_on_a_coarse_mesh():
    # The script raises if the core's block product and scipy's differ.
    out = run_bench("product_perf.py", "--sizes", "0.3", "--rounds", "2", timeout=120)
    rows = [line for line in out.splitlines() if line.startswith("| 0.3 |")]
    assert len(rows) == 1 and rows[0].count("×]") == 5


def test_ordering_perf_runs_on_a_coarse_mesh():
    out = run_bench("ordering_perf.py", "--sizes", "0.3", "--rounds", "1", timeout=120)
    rows = [line.split("|") for line in out.splitlines() if line.startswith("| 0.3 |")]
    assert len(rows) == 1
    nd, amd = (int(v.replace(",", "")) for v in rows[0][5].split("[")[0].split("/"))
    assert 0 < nd < amd  # less fill, as tests/test_fill_ordering.py checks on the same mesh


def test_reliability_quick_shows_no_internal_error_and_empty_diffs():
    out = run_bench("reliability.py", "--quick", timeout=600)
    malformed = out.split("### Malformed inputs")[1].split("###")[0]
    rows = [ln.split(" | ") for ln in malformed.splitlines() if ln.startswith("| ")][2:]
    assert rows and all(r[4] == "no" for r in rows)  # no internal error
    assert all(r[3] in ("nothing", "results") for r in rows)  # nothing left by a failure
    killed = out.split("### Killed")[1].split("###")[0]
    assert "| during stage 1 | absent |" in killed and "(empty)" in killed
    assert "being written by another run" in out.split("### Two runs")[1]
    assert "none (identical)" in out.split("### The same update")[1]


def test_run_all_writes_the_whole_page_with_the_machine_and_every_section(tmp_path):
    sys.path.insert(0, str(BENCHES))
    import run_all

    job, other = run_all.JOBS[0], run_all.JOBS[1]
    outcome = run_all.Outcome("| a | b |\n|---|---|\n| 1 | 2 |", 12.0, True, "then, load 0.5")
    page = run_all.render([(job, outcome)], quick=True)
    assert page.startswith("# Benchmarks\n")
    assert "- machine: " in page and "- versions: cre " in page and "faer " in page
    assert f"## {job.question}" in page and "| 1 | 2 |" in page
    assert "(12 s; started then, load 0.5)" in page
    assert "smoke-test sizes" in page
    # A job run again replaces its own section and keeps the others, in the order of JOBS.
    kept = run_all.sections(run_all.render([(other, outcome)], quick=True))
    again = run_all.Outcome("| c |\n|---|\n| 3 |", 5.0, True, "now, load 0.1")
    both = run_all.render([(job, again)], quick=True, kept=kept)
    assert both.index(job.question) < both.index(other.question)
    assert "| 3 |" in both and "| 1 | 2 |" in both and "| a | b |" in both
    with pytest.raises(SystemExit):
        run_all.main(["--only", "no-such-benchmark", "--output", str(tmp_path / "b.md")])


def test_evaluation_breakdown_prints_every_layer_for_both_paths():
    out = run_bench("evaluation_breakdown.py", "--repeats", "1", timeout=1200)
    rows = [line for line in out.splitlines() if line.startswith("| ")]
    assert [r.split("|")[1].strip() for r in rows[1:]] == ["core", "functional", "problem", "fit"]
    for row in rows[1:]:
        cells = [c.strip() for c in row.split("|")[2:-1]]
        full, reduced, ratio = float(cells[0]), float(cells[2]), float(cells[4])
        assert full > 0 and reduced > 0
        # Every cell is printed to 0.01 (ms, or the ratio): the ratio of the printed
        # times may differ from the printed ratio by that rounding, propagated.
        rounding = 0.005 + 0.005 * (1 / full + reduced / full**2)
        assert abs(ratio - reduced / full) <= rounding


def test_plan_time_prints_one_row_per_size_with_every_phase():
    out = run_bench(
        "plan_time.py", "--sizes", "0.3", "--random", "2", "--microphones", "4", timeout=1200
    )
    rows = [line for line in out.splitlines() if line.startswith("| 0.3 ")]
    assert len(rows) == 1
    cells = [c.strip() for c in rows[0].split("|")[1:-1]]
    assert int(cells[1].replace(",", "")) > 1000 and int(cells[2]) > 4
    total, phases = float(cells[3]), [float(c) for c in cells[4:9]]
    assert all(t >= 0 for t in phases) and sum(phases) <= total


def test_basis_choice_times_both_paths_and_the_choice_against_the_better():
    out = run_bench("basis_choice.py", "--sizes", "0.7", "--full-limit", "60", timeout=1200)
    lines = out.splitlines()
    rows = [line for line in lines if line.startswith("| ") and "---" not in line]
    assert len(rows) == 2  # the heading and one size
    cells = [c.strip() for c in rows[1].split("|")[1:-1]]
    n, choice, full, reduced, ratio = int(cells[0]), cells[4], cells[5], float(cells[6]), cells[8]
    assert n > 300 and choice in ("full", "reduced") and reduced > 0
    # The full order ran (it is estimated under the limit here), so the ratio is measured.
    # It is printed from the unrounded times; recomputed from the cells, which give
    # each time to 3 significant digits (at most 0.5 % off each, so 1 % on their
    # ratio) and the ratio to 2 decimals (0.005 off).
    chosen = float(full) if choice == "full" else reduced
    assert np.isclose(float(ratio), chosen / min(float(full), reduced), rtol=0.01, atol=0.005)
    assert cells[9] == "absorber on roof"


def test_wide_band_prints_one_row_per_band_with_the_check():
    out = run_bench(
        "wide_band.py",
        "--mesh-size",
        "0.3",
        "--bands",
        "50:150,50:200",
        "--workers",
        "1,2",
        timeout=600,
    )
    rows = [line.split("|") for line in out.splitlines() if line.startswith("| 50-")]
    assert [r[1].strip() for r in rows] == ["50-150", "50-200"]
    for r in rows:
        # The full-order check of the result is within the certificate's tolerance.
        assert float(r[10].split(" at ")[0]) < E2_TOLERANCE
        assert float(r[12]) > 0  # peak memory, MiB
    # cre update on the top band, serial and on two local processes.
    runs = [line.split("|") for line in out.splitlines() if line.startswith(("| 1 |", "| 2 |"))]
    assert [r[2].strip() for r in runs] == ["serial", "2 local processes, 1 thread(s) each"]


def test_workflow_time_runs_update_then_diagnose_into_its_folder():
    out = run_bench("workflow_time.py", "--mesh-sizes", "0.2", "--cases", "absorber", timeout=900)
    rows = [line.split("|") for line in out.splitlines() if line.startswith("| absorber")]
    assert len(rows) == 1
    # Both commands ran and the diagnosis answered (on this coarse a mesh the
    # model's own error is far above the noise: what it answers is not checked).
    assert float(rows[0][3]) > 0 and float(rows[0][5]) > 0
    assert rows[0][8].strip()
