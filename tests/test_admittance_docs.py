"""The documentation script runs and covers every model family and registered model."""

import importlib.util
from pathlib import Path

import pytest

import cre.admittance as ad

SCRIPT = Path(__file__).resolve().parents[1] / "docs" / "make_admittance_plots.py"


@pytest.fixture(scope="module")
def script():
    pytest.importorskip("matplotlib", reason="the documentation plots need matplotlib")
    spec = importlib.util.spec_from_file_location("make_admittance_plots", SCRIPT)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_plots_are_written_for_every_family(script, tmp_path, capsys):
    script.main(["--out", str(tmp_path)])
    written = sorted(p.name for p in tmp_path.glob("admittance_*.png"))
    assert written == sorted(f"admittance_{family}.png" for family in script.FAMILIES)
    assert all((tmp_path / name).stat().st_size > 10_000 for name in written)
    # The families cover the registry's model kinds.
    drawn = {model for _, model, _ in script.FAMILIES.values()}
    assert {"delany-bazley", "miki", "wilson", "wilson-1", "jca", "panel-cavity"} <= drawn


def test_table_lists_every_registered_model(script):
    table = script.markdown_table()
    for name in ad.available_models():
        assert f"| `{name}` |" in table
