"""Fuzzed inputs of `cre update`: study files, CSV pairs and Universal Files mutated from
a small valid study. Whatever the mutation, the command either works or ends with exit
code 1 or 2 and one line on stderr starting with "cre:", never an internal error or a
traceback, and a failed run writes nothing.

Derandomized and bounded (20 examples per input kind) so that CI runs the same cases in
a few seconds; the base study is tiny (one updating frequency) so that a mutation that
leaves the input valid costs one short update.
"""

import contextlib
import io
import shutil
from pathlib import Path

import pytest

hypothesis = pytest.importorskip("hypothesis", reason="pip install hypothesis (test extras)")
from hypothesis import HealthCheck, given, settings  # noqa: E402
from hypothesis import strategies as st  # noqa: E402

from cre.cli import main  # noqa: E402
from cre.study._examples import write_example_study  # noqa: E402

#: Values a user might type or a broken exporter might write.
VALUES = [
    "-1",
    "0",
    "1e309",
    "-1e-300",
    '"x"',
    "[]",
    "{}",
    "nan",
    "inf",
    "true",
    "1e-9",
    '"missing.msh"',
    '""',
    "[1, 2]",
    "{ start = 1 }",
    "1e300",
    "3.5",
    '"1"',
    "[[]]",
]
CELLS = ["", "nan", "inf", "abc", "1e400", "-0", "1e300", "0", "-1", "1,2", '"', "\x00"]
FUZZ = settings(
    max_examples=20,
    derandomize=True,
    deadline=None,
    database=None,
    suppress_health_check=[HealthCheck.too_slow],
)

BASE: Path | None = None


def base() -> Path:
    """The valid study, written once: 2D cabin, coarse mesh, one updating frequency."""
    global BASE
    if BASE is None:
        import tempfile

        BASE = Path(tempfile.mkdtemp(prefix="cre-fuzz-")) / "study"
        write_example_study(BASE, mesh_size=0.3, freqs=[90.0, 100.0, 110.0], noise=0.02)
        for name in ("study.toml", "study_csv.toml"):
            p = BASE / name
            p.write_text(
                p.read_text().replace(
                    "frequencies = { start = 50, stop = 350, step = 25 }", "frequencies = [100]"
                )
            )
    return BASE


def _run(study_name: str, mutate) -> None:
    import tempfile

    root = Path(tempfile.mkdtemp(prefix="cre-fuzz-case-"))
    try:
        folder = root / "study"
        shutil.copytree(base(), folder)
        mutate(folder)
        out = root / "out"
        err = io.StringIO()
        with contextlib.redirect_stderr(err), contextlib.redirect_stdout(io.StringIO()):
            try:
                code = main(["update", str(folder / study_name), "-o", str(out)])
            except SystemExit as exc:  # argparse
                code = exc.code
        text = err.getvalue()
        assert "internal error" not in text and "Traceback" not in text, text
        if code == 0:
            assert (out / "update.json").is_file()
            return
        lines = [ln for ln in text.splitlines() if not ln.startswith("cre: note: ")]
        assert code in (1, 2), (code, text)
        assert len(lines) == 1 and lines[0].startswith("cre: error: "), text
        # Nothing written: no results folder, no staging folder, no lock left.
        assert sorted(p.name for p in root.iterdir()) == ["study"], text
    finally:
        shutil.rmtree(root, ignore_errors=True)


def _edit_lines(path: Path, data, cell_values, split=None):
    lines = path.read_text(encoding="utf-8", errors="replace").splitlines()
    kind = data.draw(st.sampled_from(["replace", "delete", "duplicate", "truncate", "cell"]))
    i = data.draw(st.integers(0, max(len(lines) - 1, 0)))
    if kind == "delete" and lines:
        del lines[i]
    elif kind == "duplicate" and lines:
        lines.insert(i, lines[i])
    elif kind == "truncate":
        text = "\n".join(lines)
        path.write_text(text[: data.draw(st.integers(0, len(text)))], encoding="utf-8")
        return
    elif kind == "replace" and lines:
        lines[i] = data.draw(st.sampled_from(cell_values))
    elif lines and split is not None:
        parts = split(lines[i])
        j = data.draw(st.integers(0, max(len(parts) - 1, 0)))
        if parts:
            parts[j] = data.draw(st.sampled_from(cell_values))
        lines[i] = ",".join(parts) if split is str.split or "," in lines[i] else " ".join(parts)
    path.write_text("\n".join(lines) + "\n", encoding="utf-8")


@FUZZ
@given(st.data())
def test_fuzzed_study_file(data):
    def mutate(folder):
        path = folder / "study.toml"
        lines = path.read_text().splitlines()
        assigned = [k for k, ln in enumerate(lines) if "=" in ln and not ln.startswith("#")]
        kind = data.draw(st.sampled_from(["value", "delete", "duplicate", "key", "truncate"]))
        k = data.draw(st.sampled_from(assigned))
        if kind == "value":
            lines[k] = lines[k].split("=", 1)[0] + "= " + data.draw(st.sampled_from(VALUES))
        elif kind == "delete":
            del lines[k]
        elif kind == "duplicate":
            lines.insert(k, lines[k])
        elif kind == "key":
            extra = ["frequncies = 1", "[[material]]", "[mesh]", "order = 3", "r = 1"]
            lines.insert(k, data.draw(st.sampled_from(extra)))
        else:
            text = "\n".join(lines)
            path.write_text(text[: data.draw(st.integers(0, len(text)))])
            return
        path.write_text("\n".join(lines) + "\n")

    _run("study.toml", mutate)


@FUZZ
@given(st.data())
def test_fuzzed_csv_pair(data):
    def mutate(folder):
        name = data.draw(st.sampled_from(["frf.csv", "sensors.csv"]))
        _edit_lines(folder / name, data, CELLS, split=lambda ln: ln.split(","))

    _run("study_csv.toml", mutate)


@FUZZ
@given(st.data())
def test_fuzzed_universal_file(data):
    def mutate(folder):
        _edit_lines(
            folder / "frf.uff",
            data,
            [*CELLS, "    -1", "  58", "  15", "x" * 80],
            split=lambda ln: ln.split(),
        )

    _run("study.toml", mutate)
