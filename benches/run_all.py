"""Run the headline benchmarks and write ``docs/benchmarks.md`` whole.

    python benches/run_all.py            # the size the documentation quotes: 21k P2 unknowns
    python benches/run_all.py --quick    # every benchmark at smoke-test size (minutes)
    python benches/run_all.py --only cre-paths,reduced

Each benchmark runs in its own process and prints Markdown tables in which
every contender stands beside its reference, measured in the same run,
alternating (see ``benches/README.md``). This script adds a header with the
machine, the versions and the date, one section per question, and the
command that regenerates it; nothing in ``docs/benchmarks.md`` is written by
hand. Each script takes larger sizes on its own command line (``--sizes
0.105,0.072,0.052`` for 21k, 59k and 146k unknowns).
"""

from __future__ import annotations

import argparse
import os
import platform
import re
import subprocess
import sys
import time
from dataclasses import dataclass
from datetime import datetime, timezone
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


@dataclass(frozen=True)
class Job:
    """One benchmark: its key, the question it answers, and how it is run."""

    key: str
    question: str
    script: str
    full: tuple[str, ...]
    quick: tuple[str, ...]
    timeout: float = 6 * 3600


JOBS = (
    Job(
        "assembly-factorization",
        "Assembly against scikit-fem; the factorization of Z against SuperLU (3D cabin, P2)",
        "benches/forward_perf.py",
        ("--sizes", "0.105"),
        ("--quick",),
    ),
    Job(
        "pardiso",
        "The factorization of Z against MKL PARDISO (complex symmetric) and SuperLU, and the "
        "machine's dense peak",
        "benches/pardiso_perf.py",
        ("--sizes", "0.105,0.072,0.052"),
        ("--quick",),
    ),
    Job(
        "cre-paths",
        "One CRE evaluation (e² and gradient) by paths C, B and A against one forward solve",
        "benches/cre_perf.py",
        ("--sizes", "0.105"),
        ("--quick",),
    ),
    Job(
        "reduced",
        "The reduced basis against the full order: cost and accuracy",
        "benches/reduced_perf.py",
        (
            "--sizes",
            "0.105",
        ),
        ("--quick",),
    ),
    Job(
        "two-stage-reduced",
        "The two-stage update on the certified reduced basis against the full order",
        "benches/update_speedup.py",
        ("--mesh-size", "0.105"),
        ("--quick",),
    ),
    Job(
        "two-stage-one-stage",
        "The two-stage method against the one-stage baseline (the seed paper's 2D validation)",
        "examples/paper_2d_validation.py",
        (),
        ("--quick",),
    ),
    Job(
        "diagnosis",
        "The diagnosis of the 3D cabin with a hidden absorber",
        "benches/diagnosis_perf.py",
        ("--mesh-size", "0.12"),
        ("--mesh-size", "0.4", "--freqs", "4", "--sensors", "8"),
    ),
    Job(
        "basis-choice",
        "The diagnosis' choice between the full order and the reduced basis, against both "
        "measured (2k to 60k P2 unknowns)",
        "benches/basis_choice.py",
        (),
        ("--sizes", "0.7", "--full-limit", "60"),
    ),
    Job(
        "wide-band",
        "The TRICARMO-like update over 50-500 Hz at 146k P2 unknowns, beside 50-350 Hz",
        "benches/wide_band.py",
        ("--workers", "1,2"),
        ("--mesh-size", "0.3", "--bands", "50:150,50:200", "--workers", "1,2"),
    ),
    Job(
        "workflow",
        "`cre update`, then `cre diagnose` into its folder, on blind data at 3k and 10k "
        "P2 unknowns",
        "benches/workflow_time.py",
        (),
        ("--mesh-sizes", "0.2", "--cases", "absorber"),
    ),
    Job(
        "plan-time",
        "`cre plan` on the TRICARMO-like cabin: its time at 21k and 59k P2 unknowns",
        "benches/plan_time.py",
        (),
        ("--sizes", "0.3", "--random", "3"),
    ),
    Job(
        "evaluation-breakdown",
        "One evaluation of the demo's diagnosis by layer: core, Python, optimizer",
        "benches/evaluation_breakdown.py",
        (),
        ("--repeats", "1"),
    ),
    Job(
        "demo",
        "`cre demo`, the main job on the built-in example, end to end",
        "benches/demo_time.py",
        (),
        ("--quick",),
    ),
)


def machine() -> list[str]:
    """Lines describing this machine and the versions measured."""
    cpu = platform.processor() or platform.machine()
    try:
        text = Path("/proc/cpuinfo").read_text()
        cpu = re.search(r"model name\s*:\s*(.+)", text).group(1).strip()
    except (OSError, AttributeError):
        pass
    mem = ""
    try:
        kib = int(re.search(r"MemTotal:\s*(\d+)", Path("/proc/meminfo").read_text()).group(1))
        mem = f"{kib / 2**20:.1f} GiB"
    except (OSError, AttributeError):
        pass
    import numpy
    import scipy

    import cre

    faer = "?"
    lock = ROOT / "Cargo.lock"
    if lock.is_file():
        found = re.search(r'name = "faer"\nversion = "([^"]+)"', lock.read_text())
        faer = found.group(1) if found else faer
    return [
        f"- machine: {cpu}, {os.cpu_count()} cores, {mem}; {platform.system()} "
        f"{platform.release()}",
        f"- versions: cre {cre.__version__}, Python {platform.python_version()}, numpy "
        f"{numpy.__version__}, scipy {scipy.__version__}, faer {faer}",
        f"- written: {_now()}; each section gives when it ran and the load average at its "
        "start (other work on the machine slows every contender alike; the ratios hold better)",
    ]


def _now() -> str:
    return datetime.now(timezone.utc).strftime("%Y-%m-%d %H:%M UTC")


def load() -> str:
    """The 1-minute load average, or '?' where the system does not tell."""
    try:
        return f"{os.getloadavg()[0]:.1f}"
    except OSError:
        return "?"


@dataclass(frozen=True)
class Outcome:
    """What one benchmark printed, how long it took (s), whether it completed, and
    when it started with the load average then."""

    text: str
    seconds: float
    ok: bool
    started: str = ""


def run(job: Job, quick: bool) -> Outcome:
    """Run one benchmark in its own process."""
    args = job.quick if quick else job.full
    started = f"{_now()}, load {load()}"
    t0 = time.perf_counter()
    try:
        done = subprocess.run(
            [sys.executable, str(ROOT / job.script), *args],
            cwd=ROOT,
            capture_output=True,
            text=True,
            timeout=job.timeout,
        )
    except subprocess.TimeoutExpired:
        stopped = f"(stopped after {job.timeout:.0f} s)"
        return Outcome(stopped, time.perf_counter() - t0, False, started)
    seconds = time.perf_counter() - t0
    if done.returncode != 0:
        last = (done.stderr.strip().splitlines() or ["no output"])[-1]
        return Outcome(f"(failed: {last})", seconds, False, started)
    return Outcome(done.stdout.strip(), seconds, True, started)


def sections(page: str) -> dict[str, str]:
    """The sections of a page this script wrote, by their heading (the job's question)."""
    out = {}
    for block in page.split("\n## ")[1:]:
        heading = block.split("\n", 1)[0]
        out[heading] = "## " + block.rstrip() + "\n"
    return out


def render(
    results: list[tuple[Job, Outcome]], quick: bool, kept: dict[str, str] | None = None
) -> str:
    """The whole page: the header, then one section per job in the order of JOBS,
    from ``results`` or, for a job not run now, from ``kept`` (see ``--keep``)."""
    lines = [
        "# Benchmarks",
        "",
        "Written by `python benches/run_all.py" + (" --quick" if quick else "") + "` "
        "(a section can be run again alone with `--only KEY --keep`). Each contender is "
        "measured beside its reference in the same run, alternating; read the ratios, which "
        "vary less than the times between runs.",
        "",
        *machine(),
        "",
    ]
    if quick:
        lines += ["These are smoke-test sizes, not the figures the documentation quotes.", ""]
    fresh = dict(results)
    kept = kept or {}
    for job in JOBS:
        if job in fresh:
            o = fresh[job]
            args = " ".join(job.quick if quick else job.full)
            when = f"; started {o.started}" if o.started else ""
            lines += [
                f"## {job.question}",
                "",
                f"`python {job.script} {args}`".replace(" `", "`"),
                f"({o.seconds:.0f} s{'' if o.ok else ', did not complete'}{when})",
                "",
                o.text,
                "",
            ]
        elif job.question in kept:
            lines += [kept[job.question].rstrip(), ""]
    return "\n".join(lines).rstrip() + "\n"


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="smoke-test sizes")
    parser.add_argument("--only", help=f"comma-separated subset of {','.join(j.key for j in JOBS)}")
    parser.add_argument("--output", default=str(ROOT / "docs" / "benchmarks.md"))
    parser.add_argument(
        "--keep",
        action="store_true",
        help="keep the sections of the jobs not run now from the existing output (with --only)",
    )
    args = parser.parse_args(argv)
    keys = [j.key for j in JOBS]
    wanted = args.only.split(",") if args.only else keys
    unknown = [k for k in wanted if k not in keys]
    if unknown:
        parser.error(f"unknown benchmark {unknown[0]!r}; the benchmarks are {', '.join(keys)}")
    out = Path(args.output)
    kept = sections(out.read_text(encoding="utf-8")) if args.keep and out.is_file() else {}
    results = []
    for job in JOBS:
        if job.key in wanted:
            print(f"{job.key}: running {job.script}", file=sys.stderr, flush=True)
            results.append((job, run(job, args.quick)))
            print(f"{job.key}: {results[-1][1].seconds:.0f} s", file=sys.stderr, flush=True)
            # Written whole after every job, so that a long run stopped part-way
            # keeps the sections it finished.
            tmp = out.with_suffix(".tmp")
            tmp.write_text(render(results, args.quick, kept), encoding="utf-8")
            tmp.replace(out)
    print(f"wrote {out}", file=sys.stderr)
    return 0 if all(o.ok for _, o in results) else 1


if __name__ == "__main__":
    sys.exit(main())
