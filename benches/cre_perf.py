"""Cost of one CRE evaluation (``e²`` + gradient) by paths C, B and A on the 3D cabin.

Prints a Markdown table: for each mesh size, the time of one forward frequency
solve (numeric LU of ``Z`` + one solve, through
:meth:`cre.fem.model.AcousticModel.solve`), of the same LU with ``2 + Ns``
right-hand sides (the solves path C makes), and of one
:meth:`cre.functional.CreFunctional.evaluate` by path C (sensor space), B
(eliminated 2N system) and A (the paper's enlarged system); the ratios A/C,
B/C and C/forward; the peak resident memory of each; and how each grows with
the number of unknowns.

Every measurement runs in a fresh subprocess, so that its peak resident memory
(``VmHWM``, which includes Rust's allocations) above the process after building
the model and its symbolic analysis is its own. The tasks are interleaved
inside each round and the medians over the rounds are reported. A path whose
run at a size is measured to exceed ``--max-seconds`` or ``--max-gib`` is run
only once there; at the largest size it is skipped if predicted (from the
smaller sizes) to exceed them. The table says so.

Run ``python benches/cre_perf.py`` (about 20k, 60k and 150k P2 unknowns, 12
microphones, 2 materials), ``--sizes 0.105,0.072`` for chosen cabin mesh
sizes, ``--quick`` for a smoke test on tiny meshes.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

# Run as a script from any folder: the sibling module is found beside it.
sys.path.insert(0, str(Path(__file__).resolve().parent))
from peak_memory import reset_peak, status_kib  # noqa: E402

#: cabin_3d mesh sizes (m) giving about 21k, 59k and 146k P2 unknowns.
DEFAULT_SIZES = (0.105, 0.072, 0.052)
QUICK_SIZES = (0.5, 0.4)
FREQUENCY = 150.0  # Hz
N_SENSORS = 12
RHO_C = 1.204 * 343.0
MATERIALS = {"seat": ["seat_cushion", "seat_backrest"], "roof": ["roof"]}
#: Admittances (m/(Pa·s)) that make the "measurements".
TRUE_ADMITTANCE = {"seat": 1 / (RHO_C * (1.2 - 1.5j)), "roof": 1 / (RHO_C * (2.0 - 1.0j))}
#: The trial admittances at which e² and its gradient are evaluated.
TRIAL_ADMITTANCE = {"seat": 1 / (RHO_C * (1.5 - 2.0j)), "roof": 1 / (RHO_C * (1.5 - 2.0j))}
EXCITATION = {"dashboard": 1.0}
#: Tasks of one round, in the order they run.
TASKS = ("forward", "lu_rhs", "C", "B", "A")
#: Tasks that may be skipped at a size where they would be too slow or too big.
SKIPPABLE = ("B", "A")
LABELS = {
    "forward": "forward LU + 1 solve",
    "lu_rhs": f"LU + {N_SENSORS + 2} solves",
    "C": "path C",
    "B": "path B",
    "A": "path A",
}


# -- worker side: one task, one process ------------------------------------------------------
def _load(folder: str):
    """Mesh, model (with its symbolic LU), sensors and the functional of a prepared size."""
    from cre.fem.geometry import cabin_3d_microphones, driver_ear
    from cre.fem.mesh_data import MeshData
    from cre.fem.model import AcousticModel
    from cre.functional import CreFunctional

    data = np.load(Path(folder) / "mesh.npz")
    patches = {k[len("patch:") :]: data[k] for k in data.files if k.startswith("patch:")}
    mesh = MeshData(data["points"], data["cells"], patches, source=folder)
    model = AcousticModel(mesh, order=2)
    model._core.analyze()
    sensors = np.vstack([cabin_3d_microphones(N_SENSORS - 1, seed=1), driver_ear()])
    functional = CreFunctional(model, sensors, EXCITATION, materials=MATERIALS)
    return model, sensors, functional


def _patch_admittance(functional, per_material: dict) -> dict:
    a = functional.admittance_vector(per_material)
    return {p: a[i] for i, p in enumerate(functional.model.patch_names) if a[i] != 0}


def prepare(folder: str) -> dict:
    """Measurements at the sensors from the true admittances (saved for the timed tasks)."""
    from cre.fem.forward import frequency_response

    model, sensors, functional = _load(folder)
    true = _patch_admittance(functional, TRUE_ADMITTANCE)
    response = frequency_response(model, [FREQUENCY], sensors, EXCITATION, true)
    np.save(Path(folder) / "measured.npy", response.values[0])
    return {"n": model.n_dofs}


def run_task(task: str, folder: str) -> dict:
    """Time and peak memory of one task on a prepared size; the setup is not timed."""
    model, _, functional = _load(folder)
    measured = np.load(Path(folder) / "measured.npy")
    trial = _patch_admittance(functional, TRIAL_ADMITTANCE)
    omega = 2 * np.pi * FREQUENCY
    load = 1j * omega * model.fluid.density * model.boundary_load("dashboard")
    if task == "forward":
        rhs = load
    elif task == "lu_rhs":
        rhs = np.tile(load[:, None], (1, N_SENSORS + 2))
    elif task not in ("A", "B", "C"):
        raise ValueError(f"unknown task {task!r}; the tasks are {', '.join(TASKS)}")
    reset_peak()
    base = status_kib("VmRSS")
    t0 = time.perf_counter()
    if task in ("forward", "lu_rhs"):
        model.solve(FREQUENCY, rhs, trial)
        e2 = float("nan")
    else:
        e2 = functional.evaluate(FREQUENCY, measured, TRIAL_ADMITTANCE, path=task).total
    elapsed = time.perf_counter() - t0
    return {"time": elapsed, "peak_mib": (status_kib("VmHWM") - base) / 1024, "e2": e2}


# -- driver side: sizes, rounds, skips, statistics, table ------------------------------------
def _worker(args: list[str], timeout: float | None = None) -> dict:
    cmd = [sys.executable, os.path.abspath(__file__), "--worker", *args]
    done = subprocess.run(cmd, capture_output=True, text=True, timeout=timeout, check=False)
    if done.returncode != 0:
        raise RuntimeError(f"worker {args} failed:\n{done.stderr}")
    return json.loads(done.stdout.strip().splitlines()[-1])


def save_size(mesh_size: float, folder: Path) -> int:
    """Mesh the cabin, save it and its measurements; returns the number of P2 dofs."""
    from cre.fem.geometry import cabin_3d

    folder.mkdir(parents=True, exist_ok=True)
    mesh = cabin_3d(mesh_size, order=1)
    arrays = {f"patch:{name}": facets for name, facets in mesh.patches.items()}
    np.savez(folder / "mesh.npz", points=mesh.points, cells=mesh.cells, **arrays)
    return int(_worker(["prepare", str(folder)])["n"])


def growth_exponent(ns: list[float], values: list[float]) -> float:
    """Slope of log value against log N (least squares); nan with fewer than two sizes."""
    if len(ns) < 2:
        return float("nan")
    return float(np.polyfit(np.log(ns), np.log(values), 1)[0])


def predict(history: list[tuple[int, float]], n: int, default_exponent: float) -> float:
    """Extrapolate a time or memory to ``n`` dofs from ``(n, value)`` at smaller sizes."""
    if not history:
        return 0.0
    ns = [h[0] for h in history]
    exponent = growth_exponent(ns, [h[1] for h in history]) if len(history) > 1 else math.nan
    if not np.isfinite(exponent) or exponent < default_exponent:
        exponent = default_exponent
    n0, v0 = history[-1]
    return v0 * (n / n0) ** exponent


def bench(sizes: list[float], repeats: int, max_seconds: float, max_gib: float) -> list[dict]:
    """Run every size; returns per size the dofs, medians and skip notes per task."""
    results = []
    history: dict[str, list[tuple[int, float]]] = {t: [] for t in TASKS}
    memory: dict[str, list[tuple[int, float]]] = {t: [] for t in TASKS}
    with tempfile.TemporaryDirectory() as tmp:
        for h in sizes:
            folder = Path(tmp) / f"cabin_{h:g}"
            n = save_size(h, folder)
            runs: dict[str, list[dict]] = {t: [] for t in TASKS}
            notes: dict[str, str] = {}
            # Only the largest size may skip a path outright; smaller ones run it at least once.
            for task in SKIPPABLE if h == sizes[-1] else ():
                t_pred = predict(history[task], n, 1.0)
                m_pred = predict(memory[task], n, 1.0) / 1024
                if t_pred > max_seconds or m_pred > max_gib:
                    notes[task] = f"skipped (predicted {t_pred:.0f} s, {m_pred:.1f} GiB)"
            for _ in range(repeats):
                for task in TASKS:
                    if task in notes:
                        continue
                    runs[task].append(_worker([task, str(folder)], timeout=20 * max_seconds))
                    last = runs[task][-1]
                    too_big = last["time"] > max_seconds or last["peak_mib"] > 1024 * max_gib
                    if task in SKIPPABLE and too_big:
                        notes[task] = f"1 run (> {max_seconds:g} s or > {max_gib:g} GiB)"
            medians = {
                task: {k: statistics.median(r[k] for r in rs) for k in rs[0]}
                for task, rs in runs.items()
                if rs
            }
            for task, m in medians.items():
                history[task].append((n, m["time"]))
                memory[task].append((n, max(m["peak_mib"], 1e-3)))
            results.append({"h": h, "n": n, "medians": medians, "notes": notes})
            # One JSON line per size as soon as it is done, so that a long run can be followed.
            print(json.dumps(results[-1]), file=sys.stderr, flush=True)
    return results


def _table(header: list[str], rows: list[list[str]]) -> str:
    lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    lines += ["| " + " | ".join(row) + " |" for row in rows]
    return "\n".join(lines)


def _spread(r: dict) -> str:
    """Relative spread of ``e²`` over the paths measured at a size (a sanity check)."""
    e2 = [r["medians"][t]["e2"] for t in ("A", "B", "C") if t in r["medians"]]
    return f"{(max(e2) - min(e2)) / abs(e2[-1]):.0e}" if len(e2) > 1 else "—"


def render(results: list[dict]) -> str:
    """Markdown tables of the medians (times in s, memory in MiB)."""

    def cell(r: dict, task: str, key: str, fmt: str) -> str:
        if task in r["medians"]:
            text = format(r["medians"][task][key], fmt)
            return text + (" (1 run)" if r["notes"].get(task, "").startswith("1 run") else "")
        return r["notes"].get(task, "—")

    def ratio(r: dict, num: str, den: str) -> str:
        m = r["medians"]
        if num in m and den in m:
            return f"{m[num]['time'] / m[den]['time']:.2f}"
        return "—"

    times, mem = [], []
    for r in results:
        size = [f"{r['h']:g}", f"{r['n']:,}"]
        times.append(
            size
            + [cell(r, t, "time", ".3f") for t in TASKS]
            + [ratio(r, "A", "C"), ratio(r, "B", "C"), ratio(r, "C", "forward")]
            + [ratio(r, "lu_rhs", "forward"), _spread(r)]
        )
        mem.append(size + [cell(r, t, "peak_mib", ".0f") for t in TASKS])
    growth = []
    for task in TASKS:
        pts = [(r["n"], r["medians"][task]) for r in results if task in r["medians"]]
        ns = [p[0] for p in pts]
        growth.append(
            [
                LABELS[task],
                f"{growth_exponent(ns, [p[1]['time'] for p in pts]):.2f}",
                f"{growth_exponent(ns, [max(p[1]['peak_mib'], 1e-3) for p in pts]):.2f}",
                str(len(pts)),
            ]
        )
    head = ["mesh size (m)", "P2 dofs"]
    return "\n\n".join(
        [
            f"### Time of one evaluation at {FREQUENCY:g} Hz (s, median)\n\n"
            + _table(
                head
                + [LABELS[t] for t in TASKS]
                + ["A/C", "B/C", "C/forward", f"(LU + {N_SENSORS + 2} solves)/forward"]
                + ["e² spread A/B/C"],
                times,
            ),
            "### Peak resident memory (MiB above the model and its symbolic LU)\n\n"
            + _table(head + [LABELS[t] for t in TASKS], mem),
            "### Growth with N (slope of log value vs log N)\n\n"
            + _table(["quantity", "time exponent", "memory exponent", "sizes"], growth),
        ]
    )


def main(argv: list[str] | None = None) -> None:
    """Command line: run the benchmark and print the tables."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--sizes", help="comma-separated cabin_3d mesh sizes (m)")
    parser.add_argument("--repeats", type=int, default=3, help="rounds per size (median)")
    parser.add_argument("--quick", action="store_true", help="two tiny meshes, one round")
    parser.add_argument("--max-seconds", type=float, default=120.0, help="skip B/A above this")
    parser.add_argument("--max-gib", type=float, default=12.0, help="skip B/A above this")
    parser.add_argument("--worker", nargs=2, metavar=("TASK", "FOLDER"), help=argparse.SUPPRESS)
    args = parser.parse_args(argv)
    if args.worker:
        task, folder = args.worker
        print(json.dumps(prepare(folder) if task == "prepare" else run_task(task, folder)))
        return
    if args.sizes:
        sizes = [float(s) for s in args.sizes.split(",")]
    else:
        sizes = list(QUICK_SIZES if args.quick else DEFAULT_SIZES)
    repeats = 1 if args.quick else max(1, args.repeats)
    results = bench(sizes, repeats, args.max_seconds, args.max_gib)
    print(
        f"cabin_3d, P2, {N_SENSORS} microphones, 2 materials (seat, roof), 1 load case; "
        f"{repeats} round(s), medians; {os.cpu_count()} cores\n"
    )
    print(render(results))


if __name__ == "__main__":
    main()
