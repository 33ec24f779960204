"""The CRE benchmark runs end to end on tiny meshes and prints its tables (no timings checked)."""

import subprocess
import sys
from pathlib import Path

SCRIPT = Path(__file__).resolve().parents[1] / "benches" / "cre_perf.py"


def test_cre_perf_quick_prints_tables():
    done = subprocess.run(
        [sys.executable, str(SCRIPT), "--quick"],
        capture_output=True,
        text=True,
        timeout=120,
        check=False,
    )
    assert done.returncode == 0, done.stderr
    out = done.stdout
    for title in ("### Time of one evaluation", "### Peak resident memory", "### Growth"):
        assert title in out
    # Two quick sizes: one Markdown row per size, every path measured at both.
    times = out.split("### Time of one evaluation")[1].split("###")[0]
    rows = [line for line in times.splitlines() if line.startswith("| 0.")]
    assert len(rows) == 2
    assert all("skipped" not in row for row in rows)
    growth = out.split("### Growth")[1]
    assert "nan" not in growth
    # The three paths solve the same problem: their e² agree.
    for row in rows:
        spread = float(row.rstrip(" |").rsplit("|", 1)[1])
        assert spread < 1e-8
