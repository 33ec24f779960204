"""How `cre` behaves when things go wrong, measured on the demo study: the table of
docs/reliability.md.

1. Malformed inputs: each case's exit code, its message, and whether anything was
   written (a failed run must write nothing).
2. Kills (SIGKILL) at five moments of `cre update`, each followed by `--resume`:
   the resumed folder against a clean run (byte for byte; the JSON files up to
   their wall-clock seconds). The diff must be empty.
3. Two runs into one folder at once: the second is refused at once.
4. Serial, `--workers 2` and a Dask LocalCluster: the files they write compared.
5. The workers of a `--workers 2` run killed with SIGKILL: how fast they are gone.

    python benches/reliability.py            # everything (a few minutes)
    python benches/reliability.py --quick    # fewer cases, no Dask, one kill

Every run is a subprocess of the installed `cre` command (``python -m cre.cli``).
"""

from __future__ import annotations

import argparse
import hashlib
import json
import os
import platform
import shutil
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

CRE = [sys.executable, "-m", "cre.cli"]


def sh(*argv, timeout=600):
    return subprocess.run([*CRE, *map(str, argv)], capture_output=True, text=True, timeout=timeout)


def demo_study(root: Path) -> Path:
    from cre.commands.demo_run import DemoRun
    from cre.commands.demo_story import write_study
    from cre.io.results import ResultsFolder

    run = DemoRun(ResultsFolder(root / "demo"), quick=False, echo=lambda s: None)
    write_study(run)
    run.folder.close()
    return run.files["study"]


def copy_study(study: Path, root: Path, name: str) -> Path:
    folder = root / name
    shutil.copytree(study.parent, folder)
    return folder / study.name


def _frf_rows(study: Path, edit) -> None:
    path = study.parent / "frf.csv"
    lines = path.read_text().splitlines()
    path.write_text("\n".join([lines[0], *edit(lines[1:])]) + "\n")


def _set_cell(rows, i, column, value):
    parts = rows[i].split(",")
    parts[column] = value
    return [*rows[:i], ",".join(parts), *rows[i + 1 :]]


def _text(study: Path, old: str, new: str) -> None:
    text = study.read_text()
    assert old in text, old
    study.write_text(text.replace(old, new))


# (name, what is done, edit(study), extra arguments, command)
CASES = [
    (
        "one frequency's rows removed",
        "frf.csv without its 100 Hz rows",
        lambda s: _frf_rows(s, lambda r: [x for x in r if not x.startswith("100.0,")]),
        (),
    ),
    (
        "all-zero FRFs",
        "every re, im of frf.csv set to 0",
        lambda s: _frf_rows(s, lambda r: [",".join(x.split(",")[:3] + ["0.0", "0.0"]) for x in r]),
        (),
    ),
    (
        "step = 33",
        "[update] step 33 Hz (off the measured grid)",
        lambda s: _text(s, "step = 50", "step = 33"),
        (),
    ),
    (
        "FRF value 1e300",
        "one re value of frf.csv = 1e300",
        lambda s: _frf_rows(s, lambda r: _set_cell(r, 4, 3, "1e300")),
        (),
    ),
    (
        "FRF value nan",
        "one re value of frf.csv = nan",
        lambda s: _frf_rows(s, lambda r: _set_cell(r, 4, 3, "nan")),
        (),
    ),
    (
        "FRF value text",
        "one im value of frf.csv = abc",
        lambda s: _frf_rows(s, lambda r: _set_cell(r, 7, 4, "abc")),
        (),
    ),
    (
        "step = 1e-9",
        "[update] step 1e-9 Hz (3e11 frequencies)",
        lambda s: _text(s, "step = 50", "step = 1e-9"),
        (),
    ),
    ("r = 1", "[update] r = 1", lambda s: _text(s, "r = 0.5", "r = 1"), ()),
    (
        "unknown model",
        'models = ["two-layer-wilsn"]',
        lambda s: _text(s, '"two-layer-wilson"', '"two-layer-wilsn"'),
        (),
    ),
    (
        "misspelt patch",
        "patches lists seat_back, thickness has seat_backrest",
        lambda s: _text(s, '"seat_cushion", "seat_backrest"]', '"seat_cushion", "seat_back"]'),
        (),
    ),
    (
        "active Delany–Bazley",
        "seat as two-layer-delany-bazley, σ = 10000 N·s/m⁴",
        lambda s: (
            _text(s, 'models = ["two-layer-wilson"]\n', 'models = ["two-layer-delany-bazley"]\n')
            or _db_parameters(s)
        ),
        (),
    ),
    (
        "negative thickness",
        "thickness seat_cushion = -0.05",
        lambda s: _text(s, "seat_cushion = 0.055", "seat_cushion = -0.05"),
        (),
    ),
    ("missing mesh", 'file = "cabin2.msh"', lambda s: _text(s, '"cabin.msh"', '"cabin2.msh"'), ()),
    ("bad TOML", "a line cut in half", lambda s: _text(s, "r = 0.5", "r = "), ()),
    (
        "sensor without position",
        "one sensor's row removed from sensors.csv",
        lambda s: (s.parent / "sensors.csv").write_text(
            "\n".join((s.parent / "sensors.csv").read_text().splitlines()[:-1]) + "\n"
        ),
        (),
    ),
    (
        "truncated frf.csv",
        "frf.csv cut in the middle of a line",
        lambda s: (s.parent / "frf.csv").write_text(_half(s.parent / "frf.csv")),
        (),
    ),
    ("output holds the inputs", "-o . in the study folder", lambda s: None, ("-o", ".")),
    (
        "resume, no folder",
        "--resume into a folder that does not exist",
        lambda s: None,
        ("--resume",),
    ),
    ("--workers 0", "--workers 0", lambda s: None, ("--workers", "0")),
]


def _half(path: Path) -> str:
    text = path.read_text()
    return text[: len(text) // 2 + 7]  # inside a line


def _db_parameters(study: Path) -> None:
    text = study.read_text()
    start = text.index("parameters = {")
    end = text.index("}", start) + 1
    study.write_text(
        text[:start] + "parameters = { top_flow_resistivity = 10000.0, "
        "bottom_flow_resistivity = 10000.0 }" + text[end:]
    )


def malformed(study: Path, root: Path, quick: bool) -> list[list[str]]:
    rows = []
    for name, what, edit, extra in CASES[:8] if quick else CASES:
        s = copy_study(study, root, f"case-{len(rows)}")
        edit(s)
        before = sorted(p.name for p in s.parent.iterdir())
        args = list(extra) if "-o" in extra else [*extra, "-o", s.parent / "out"]
        done = subprocess.run(
            [*CRE, "update", s.name, *map(str, args)],
            cwd=s.parent,
            capture_output=True,
            text=True,
            timeout=600,
        )
        after = sorted(p.name for p in s.parent.iterdir())
        lines = [ln for ln in done.stderr.splitlines() if not ln.startswith("cre: note:")]
        message = lines[-1] if lines else (done.stderr.splitlines() or ["(none)"])[-1]
        message = message.replace(str(s.parent) + "/", "").replace(str(s.parent), ".")
        if done.returncode == 0:
            written = "results"
        else:
            written = (
                "nothing" if after == before else "LEFT: " + ", ".join(set(after) - set(before))
            )
        internal = "internal error" in done.stderr or "Traceback" in done.stderr
        rows.append(
            [
                name,
                what,
                str(done.returncode),
                written,
                "yes" if internal else "no",
                message.replace("|", "\\|"),
            ]
        )
    return rows


def _digest(folder: Path) -> dict[str, object]:
    """Bytes of every file; the JSON files without their wall-clock fields."""

    def strip(d):
        if isinstance(d, dict):
            return {k: strip(v) for k, v in d.items() if k not in ("seconds", "timing")}
        if isinstance(d, list):
            return [strip(v) for v in d]
        return d

    out = {}
    for p in sorted(folder.rglob("*")):
        if p.is_file():
            key = str(p.relative_to(folder))
            if p.suffix == ".json":
                data = strip(json.loads(p.read_text()))
                if isinstance(data, dict):
                    data.pop("sha256", None)  # digests of the files compared here anyway
                out[key] = json.dumps(data, sort_keys=True)
            else:
                out[key] = hashlib.sha256(p.read_bytes()).hexdigest()
    return out


def diff(a: Path, b: Path) -> list[str]:
    da, db = _digest(a), _digest(b)
    return sorted(k for k in set(da) | set(db) if da.get(k) != db.get(k))


def _kill_when(study, out, ready, extra=()):
    proc = subprocess.Popen(
        [*CRE, "update", str(study), "-o", str(out), *extra],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.PIPE,
    )
    staging = out.parent / f".{out.name}.staging"
    try:
        while not ready(staging):
            if proc.poll() is not None:
                raise RuntimeError("the run ended before the kill: " + proc.stderr.read().decode())
            time.sleep(0.005)
        os.kill(proc.pid, signal.SIGKILL)
    finally:
        proc.wait()


def _stage1(n):
    return lambda st: len(list((st / "checkpoints").glob("stage1-*.json"))) >= n


def _writing(st):
    return any(st.glob("*.csv")) or any(st.glob(".*.tmp"))


def kills(study: Path, clean: Path, root: Path, n_freqs: int, quick: bool) -> list[list[str]]:
    moments = [
        ("during stage 1", [(_stage1(2), ())]),
        ("during stage 2", [(lambda st: _stage1(n_freqs)(st) and not _writing(st), ())]),
        ("while writing", [(_writing, ())]),
        (
            "twice in a row (stage 1, then again after resuming)",
            [(_stage1(2), ()), (_stage1(4), ("--resume",))],
        ),
        ("a --force run over old results, while writing", [(_writing, ("--force",))]),
    ]
    rows = []
    for name, steps in moments[:1] if quick else moments:
        out = root / f"kill-{len(rows)}"
        if "--force" in steps[0][1]:
            shutil.copytree(clean, out)
        old = _digest(out) if out.exists() else None
        for ready, extra in steps:
            _kill_when(study, out, ready, extra)
        intact = (
            "absent"
            if old is None and not out.exists()
            else ("old results intact" if old is not None and _digest(out) == old else "CHANGED")
        )
        saved = len(list((root / f".{out.name}.staging" / "checkpoints").glob("stage1-*")))
        done = sh("update", study, "-o", out, "--resume")
        left = [p.name for p in root.iterdir() if p.name.startswith(f".{out.name}.")]
        d = diff(clean, out) if done.returncode == 0 else ["resume failed: " + done.stderr]
        rows.append(
            [
                name,
                intact,
                str(saved),
                str(done.returncode),
                ", ".join(d) or "(empty)",
                ", ".join(left) or "none",
            ]
        )
    return rows


def concurrent(study: Path, root: Path) -> list[str]:
    out = root / "concurrent"
    first = subprocess.Popen(
        [*CRE, "update", str(study), "-o", str(out)],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.PIPE,
    )
    while not (root / ".concurrent.lock").exists():
        time.sleep(0.005)
    time.sleep(0.2)
    t0 = time.perf_counter()
    second = sh("update", study, "-o", out, "--force")
    refused_after = time.perf_counter() - t0
    first.wait()
    message = second.stderr.strip().splitlines()[-1]
    return [
        str(first.returncode),
        str(second.returncode),
        f"{refused_after:.2f} s",
        message.replace(str(root) + "/", ""),
    ]


def executors(study: Path, clean: Path, root: Path, quick: bool) -> list[list[str]]:
    rows = []
    runs = [("--workers 2", ("--workers", "2"))]
    cluster = None
    if not quick:
        try:
            from distributed import LocalCluster

            cluster = LocalCluster(
                n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None
            )
            runs.append(
                ("Dask LocalCluster (2 workers)", ("--scheduler", cluster.scheduler_address))
            )
        except ImportError:
            pass
    try:
        for name, extra in runs:
            out = root / f"exec-{len(rows)}"
            done = sh("update", study, "-o", out, *extra)
            d = diff(clean, out) if done.returncode == 0 else ["failed: " + done.stderr]
            rows.append([name, str(len(_digest(out))), ", ".join(d) or "none (identical)"])
    finally:
        if cluster is not None:
            cluster.close()
    return rows


def workers_die(study: Path, root: Path) -> list[str]:
    out = root / "orphans"
    proc = subprocess.Popen(
        [*CRE, "update", str(study), "-o", str(out), "--workers", "2"],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )
    ready = _stage1(2)
    while not ready(root / ".orphans.staging"):
        time.sleep(0.005)
    kids = subprocess.run(
        ["ps", "-o", "pid=", "--ppid", str(proc.pid)], capture_output=True, text=True
    ).stdout.split()
    os.kill(proc.pid, signal.SIGKILL)
    proc.wait()
    t0 = time.perf_counter()

    def alive(pid):
        try:
            return open(f"/proc/{pid}/stat").read().split()[2] != "Z"
        except FileNotFoundError:
            return False

    while any(alive(int(k)) for k in kids) and time.perf_counter() - t0 < 30:
        time.sleep(0.002)
    gone = time.perf_counter() - t0
    return [str(len(kids)), f"{gone * 1000:.0f} ms", str(sum(alive(int(k)) for k in kids))]


def table(header, rows) -> str:
    out = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    out += ["| " + " | ".join(r) + " |" for r in rows]
    return "\n".join(out)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="fewer cases, no Dask, one kill")
    args = parser.parse_args()
    import cre

    root = Path(tempfile.mkdtemp(prefix="cre-reliability-"))
    try:
        study = demo_study(root)
        from cre.study import load_study

        n_freqs = len(load_study(study).update.frequencies)
        print(
            f"Machine: {platform.machine()}, {os.cpu_count()} cores, Python "
            f"{platform.python_version()}, numpy {np.__version__}, cre {cre.__version__}; "
            f"the demo study ({study.name}: {n_freqs} updating frequencies)\n"
        )
        print("### Malformed inputs (`cre update`)\n")
        print(
            table(
                ["case", "what", "exit", "written", "internal error", "message"],
                malformed(study, root, args.quick),
            )
        )
        clean = root / "clean"
        t0 = time.perf_counter()
        assert sh("update", study, "-o", clean).returncode == 0
        print(f"\nA clean serial run: {time.perf_counter() - t0:.1f} s.\n")
        print("### Killed with SIGKILL, then `--resume`\n")
        print(
            table(
                [
                    "killed",
                    "results folder after the kill",
                    "checkpoints kept",
                    "resume exit",
                    "diff against the clean run",
                    "left beside it",
                ],
                kills(study, clean, root, n_freqs, args.quick),
            )
        )
        print("\n### Two runs into one folder at once\n")
        print(
            table(
                ["first exit", "second exit", "refused after", "message"], [concurrent(study, root)]
            )
        )
        print("\n### The same update on other executors, against the serial run\n")
        print(
            table(
                ["executor", "files", "files that differ"],
                executors(study, clean, root, args.quick),
            )
        )
        print("\n### Workers of a killed `--workers 2` run\n")
        print(
            table(["child processes", "all gone after", "still alive"], [workers_die(study, root)])
        )
    finally:
        shutil.rmtree(root, ignore_errors=True)


if __name__ == "__main__":
    main()
