"""Performance of cre's assembly and LU on the 3D cabin, against scikit-fem and SuperLU.

Prints Markdown tables: assembly of ``K`` and ``M₀`` (cre vs scikit-fem, P2
tetrahedra, same mesh), the symbolic LU analysis, one numeric LU + solve of
``Z`` (faer through :meth:`cre.fem.model.AcousticModel.solve` vs
``scipy.sparse.linalg.splu``), the peak memory of each step, how each time
grows with the number of unknowns, and SuperLU's fill under a column (COLAMD)
and a symmetric (MMD on AᵀA + A) ordering.

Every measurement runs in a fresh subprocess, so that its peak resident memory
(which includes Rust's allocations, invisible to tracemalloc) is its own. The
contenders are interleaved inside each repeat and the medians are reported.

Run ``python benches/forward_perf.py`` (about 20k, 60k and 150k P2 unknowns),
``--sizes 0.105,0.072`` for chosen mesh sizes, ``--quick`` for a smoke test.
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
QUICK_SIZES = (0.4, 0.3)
FREQUENCY = 200.0  # Hz, between cabin modes; the walls below damp it anyway
#: Absorbing walls (m/(Pa·s), about 1/(4ρc)) so that Z is a damped system.
ADMITTANCE = {name: 6e-4 for name in ("roof", "floor", "rear", "rear_shelf")}
#: The step measured by each task, in the order they run inside one repeat.
TASKS = (
    "cre_assembly",
    "skfem_assembly",
    "symbolic",
    "faer_ldlt",
    "faer_lu",
    "superlu",
    "superlu_mmd",
)


# -- worker side: one task, one process ------------------------------------------------------
def _load_mesh(path: str):
    from cre.fem.mesh_data import MeshData

    data = np.load(path)
    patches = {k[len("patch:") :]: data[k] for k in data.files if k.startswith("patch:")}
    return MeshData(data["points"], data["cells"], patches, source=path)


def _model(mesh):
    # Imported by run_task before any clock starts: importing scipy is not assembly.
    from cre.fem.model import AcousticModel

    return AcousticModel(mesh, order=2)


def _rhs(model) -> np.ndarray:
    """The load of a unit-velocity dashboard, ``jωρ ∫_Γ N``."""
    omega = 2 * np.pi * FREQUENCY
    return 1j * omega * model.fluid.density * model.boundary_load("dashboard")


def _skfem_assembly(mesh) -> dict:
    import skfem
    from skfem.models.poisson import laplace, mass

    t0 = time.perf_counter()
    tets = skfem.MeshTet(mesh.points.T.copy(), mesh.cells.T.copy())
    basis = skfem.Basis(tets, skfem.ElementTetP2())
    t1 = time.perf_counter()
    k = skfem.asm(laplace, basis)
    m = skfem.asm(mass, basis)
    t2 = time.perf_counter()
    return {"time": t2 - t0, "basis": t1 - t0, "asm": t2 - t1, "n": k.shape[0], "nnz": m.nnz}


def _superlu(model, symmetric: bool) -> dict:
    from scipy.sparse.linalg import splu

    # A symmetric ordering only pays if pivoting keeps to the diagonal: SuperLU's
    # guide pairs MMD on AᵀA + A with a small pivot threshold; with the default
    # (1.0) it pivoted off the diagonal and filled 3.5 GB at 59k dofs.
    kwargs = (
        {
            "permc_spec": "MMD_AT_PLUS_A",
            "diag_pivot_thresh": 0.01,
            "options": {"SymmetricMode": True},
        }
        if symmetric
        else {"permc_spec": "COLAMD"}
    )

    z = model.system_matrix(FREQUENCY, ADMITTANCE)
    b = _rhs(model)
    reset_peak()
    base = status_kib("VmRSS")
    t0 = time.perf_counter()
    lu = splu(z, **kwargs)
    x = lu.solve(b)
    t = time.perf_counter() - t0
    residual = np.linalg.norm(z @ x - b) / np.linalg.norm(b)
    return {"time": t, "fill": int(lu.L.nnz + lu.U.nnz), "residual": residual, "base": base}


def run_task(task: str, mesh_path: str) -> dict:
    """Measure one step on the saved mesh; the setup it needs is not timed."""
    import cre.fem.model  # noqa: F401

    mesh = _load_mesh(mesh_path)
    if task == "skfem_assembly":
        reset_peak()
        base = status_kib("VmRSS")
        out = _skfem_assembly(mesh)
    elif task == "cre_assembly":
        reset_peak()
        base = status_kib("VmRSS")
        t0 = time.perf_counter()
        model = _model(mesh)
        out = {"time": time.perf_counter() - t0, "n": model.n_dofs, "nnz": model._core.nnz}
    else:
        model = _model(mesh)
        if task.startswith("superlu"):
            out = _superlu(model, symmetric=task == "superlu_mmd")
            base = out.pop("base")
        elif task == "symbolic":
            reset_peak()
            base = status_kib("VmRSS")
            t0 = time.perf_counter()
            model._core.analyze()
            out = {"time": time.perf_counter() - t0}
        elif task in ("faer_ldlt", "faer_lu"):
            # cre's default (complex symmetric LDLᵀ on AMD) or faer's LU (COLAMD).
            model._core.set_factorization("lu" if task == "faer_lu" else "ldlt")
            model._core.analyze()
            b = _rhs(model)
            reset_peak()
            base = status_kib("VmRSS")
            t0 = time.perf_counter()
            x = model.solve(FREQUENCY, b, ADMITTANCE)
            out = {"time": time.perf_counter() - t0}
            z = model.system_matrix(FREQUENCY, ADMITTANCE)
            out["residual"] = float(np.linalg.norm(z @ x - b) / np.linalg.norm(b))
            if task == "faer_ldlt":
                # L+U-equivalent fill of LDLᵀ (L and Lᵀ share the diagonal), as SuperLU counts.
                out["fill"] = 2 * model._core.ldlt_factor_entries() - model.n_dofs
        else:
            raise ValueError(f"unknown task {task!r}; the tasks are {', '.join(TASKS)}")
    out["peak_mib"] = (status_kib("VmHWM") - base) / 1024
    return out


# -- driver side: meshes, repeats, statistics, tables ----------------------------------------
def save_mesh(mesh_size: float, folder: Path) -> Path:
    """Mesh the cabin once per size; every worker loads the same file."""
    from cre.fem.geometry import cabin_3d

    mesh = cabin_3d(mesh_size, order=1)
    path = folder / f"cabin_{mesh_size:g}.npz"
    arrays = {f"patch:{name}": facets for name, facets in mesh.patches.items()}
    np.savez(path, points=mesh.points, cells=mesh.cells, **arrays)
    return path


def measure(task: str, mesh_path: Path, threads: int | None, timeout: float) -> dict:
    """Run one task in a fresh process; a task past ``timeout`` (s) counts as infinitely slow."""
    # SuperLU and scikit-fem are single-threaded; OpenBLAS threads spinning
    # on their small dense blocks made SuperLU up to 10× slower on 2 cores.
    env = dict(os.environ, OPENBLAS_NUM_THREADS="1", OMP_NUM_THREADS="1")
    if threads is not None:
        env["RAYON_NUM_THREADS"] = str(threads)
    cmd = [sys.executable, __file__, "--worker", task, str(mesh_path)]
    try:
        done = subprocess.run(
            cmd, capture_output=True, text=True, env=env, check=False, timeout=timeout
        )
    except subprocess.TimeoutExpired:
        return {"time": math.inf}
    if done.returncode != 0:
        raise RuntimeError(f"task {task} on {mesh_path.name} failed:\n{done.stderr}")
    return json.loads(done.stdout.strip().splitlines()[-1])


def bench_size(
    mesh_path: Path, repeats: int, threads: int | None, timeout: float, tasks=TASKS
) -> dict:
    """Median of every field of every task over ``repeats`` interleaved rounds."""
    runs: dict[str, list[dict]] = {t: [] for t in tasks}
    for _ in range(repeats):
        for task in tasks:
            runs[task].append(measure(task, mesh_path, threads, timeout))
            # Progress on stderr: a long run shows its numbers as they come.
            print(f"{mesh_path.stem} {task}: {runs[task][-1]}", file=sys.stderr, flush=True)
    return {task: _medians(runs.get(task, [])) for task in TASKS}


class _Fields(dict):
    """Medians of one task; a field never measured (task skipped or timed out) is nan."""

    def __missing__(self, key):
        return math.nan


def _medians(runs: list[dict]) -> _Fields:
    keys = {k for r in runs for k in r}
    return _Fields({k: statistics.median(r.get(k, math.nan) for r in runs) for k in keys})


def growth_exponent(ns: list[float], ts: list[float]) -> float:
    """Slope of log t against log N (least squares); nan with fewer than two sizes."""
    if len(ns) < 2:
        return float("nan")
    return float(np.polyfit(np.log(ns), np.log(ts), 1)[0])


def _f(x: float, spec: str) -> str:
    """A number for the table: 'timeout' when infinite, '—' when unknown."""
    if math.isinf(x):
        return "timeout"
    return "—" if math.isnan(x) else format(x, spec)


def _table(header: list[str], rows: list[list[str]]) -> str:
    lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    lines += ["| " + " | ".join(row) + " |" for row in rows]
    return "\n".join(lines)


def render(results: list[tuple[float, dict]]) -> str:
    """Markdown tables of the medians, per mesh size."""
    asm, lu, mem, order = [], [], [], []
    for h, r in results:
        n = int(r["cre_assembly"]["n"])
        cre_t, sk = r["cre_assembly"]["time"], r["skfem_assembly"]
        faer_t, slu = r["faer_lu"]["time"], r["superlu"]
        ldlt, ldlt_t = r["faer_ldlt"], r["faer_ldlt"]["time"]
        mmd, sym_t = r["superlu_mmd"], r["symbolic"]["time"]
        size = f"{h:g} | {n:,}"
        asm.append(
            [size, f"{int(r['cre_assembly']['nnz']):,}", _f(cre_t, ".3f"), _f(sk["time"], ".3f")]
            + [_f(sk["basis"], ".3f"), _f(sk["asm"], ".3f"), _f(sk["time"] / cre_t, ".1f") + "×"]
        )
        lu.append(
            [size, _f(sym_t, ".3f"), _f(ldlt_t, ".3f"), _f(faer_t, ".3f"), _f(slu["time"], ".3f")]
            + [_f(mmd["time"], ".3f"), _f(faer_t / ldlt_t, ".2f") + "×"]
            + [_f(slu["time"] / ldlt_t, ".2f") + "×", _f(mmd["time"] / ldlt_t, ".2f") + "×"]
            + [_f(ldlt.get("fill", math.nan), ",.0f"), _f(mmd["fill"], ",.0f")]
            + [_f(ldlt.get("residual", math.nan), ".0e")]
        )
        # A complex double is 16 bytes: the factor's peak memory bounds its fill.
        mem.append(
            [size]
            + [_f(r[t]["peak_mib"], ".0f") for t in TASKS[:6]]
            + [_f(r[t]["peak_mib"] * 2**20 / 16 / 1e6, ".1f") + "M" for t in ("faer_lu", "superlu")]
        )
        order.append(
            [size, _f(slu["fill"], ",.0f"), _f(mmd["fill"], ",.0f")]
            + [_f(mmd["fill"] / slu["fill"], ".2f"), _f(slu["time"], ".3f"), _f(mmd["time"], ".3f")]
            + [_f(mmd["time"] / slu["time"], ".2f"), _f(mmd["residual"], ".0e")]
        )
    ns = [r["cre_assembly"]["n"] for _, r in results]

    def exponent(task: str, key: str) -> str:
        ts = [r[task].get(key, math.nan) for _, r in results]
        keep = [i for i, t in enumerate(ts) if math.isfinite(t)]
        return _f(growth_exponent([ns[i] for i in keep], [ts[i] for i in keep]), ".2f")

    growth = [
        [label, exponent(t, key)]
        for label, t, key in (
            ("cre assembly", "cre_assembly", "time"),
            ("scikit-fem assembly", "skfem_assembly", "time"),
            ("symbolic analysis (AMD, supernodal)", "symbolic", "time"),
            ("numeric LDLᵀ + solve (cre)", "faer_ldlt", "time"),
            ("numeric LU + solve (faer)", "faer_lu", "time"),
            ("splu + solve (SuperLU, COLAMD)", "superlu", "time"),
            ("SuperLU fill (COLAMD)", "superlu", "fill"),
            ("peak memory, faer LU", "faer_lu", "peak_mib"),
            ("peak memory, SuperLU", "superlu", "peak_mib"),
        )
    ]
    head = ["mesh size (m)", "P2 dofs"]
    return "\n\n".join(
        [
            "### Assembly of K and M₀ (s)\n\n"
            + _table(
                head + ["nnz", "cre", "scikit-fem", "skfem basis", "skfem asm", "speed-up"], asm
            ),
            "### Factorization + solve of Z at 200 Hz (s): cre LDLᵀ, faer LU, SuperLU\n\n"
            + _table(
                head
                + ["cre symbolic (AMD)", "cre LDLᵀ", "faer LU", "SuperLU COLAMD", "SuperLU MMD"]
                + ["LU / LDLᵀ", "COLAMD / LDLᵀ", "MMD / LDLᵀ", "fill LDLᵀ (L+U)", "fill MMD"]
                + ["LDLᵀ residual"],
                lu,
            ),
            "### Peak resident memory of each step (MiB above the process before it)\n\n"
            + _table(
                head
                + ["cre assembly", "skfem assembly", "cre symbolic", "cre LDLᵀ+solve"]
                + ["faer LU+solve", "SuperLU", "faer LU fill bound", "SuperLU fill bound"],
                mem,
            ),
            "### SuperLU ordering: COLAMD (column) vs MMD on AᵀA + A (symmetric)\n\n"
            + _table(
                head
                + ["fill COLAMD", "fill MMD", "fill ratio", "t COLAMD", "t MMD", "t ratio"]
                + ["MMD residual"],
                order,
            ),
            "### Growth with N (slope of log t vs log N)\n\n"
            + _table(["quantity", "exponent"], growth),
        ]
    )


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--sizes", help="comma-separated cabin_3d mesh sizes (m)")
    parser.add_argument("--repeats", type=int, default=3, help="rounds per size (median)")
    parser.add_argument("--quick", action="store_true", help="two tiny meshes, one round")
    parser.add_argument("--last-repeats", type=int, help="rounds at the last size (slow)")
    parser.add_argument("--timeout", type=float, default=900, help="seconds per measurement")
    parser.add_argument("--tasks", help=f"comma-separated subset of {','.join(TASKS)}")
    parser.add_argument("--threads", type=int, help="threads of cre's Rust core (default: all)")
    parser.add_argument("--worker", nargs=2, metavar=("TASK", "MESH"), help=argparse.SUPPRESS)
    args = parser.parse_args(argv)
    if args.worker:
        if args.threads is None and "RAYON_NUM_THREADS" in os.environ:
            args.threads = int(os.environ["RAYON_NUM_THREADS"])
        if args.threads is not None:
            from cre import _core

            _core.set_num_threads(args.threads)
        print(json.dumps(run_task(*args.worker)))
        return
    if args.sizes:
        sizes = [float(s) for s in args.sizes.split(",")]
    else:
        sizes = list(QUICK_SIZES if args.quick else DEFAULT_SIZES)
    repeats = 1 if args.quick else max(1, args.repeats)
    results = []
    with tempfile.TemporaryDirectory() as tmp:
        for i, h in enumerate(sizes):
            path = save_mesh(h, Path(tmp))
            last = i == len(sizes) - 1 and args.last_repeats and not args.quick
            rounds = max(1, args.last_repeats) if last else repeats
            # The dof count comes from cre's assembly, so it always runs (it is cheap).
            chosen = args.tasks.split(",") if args.tasks else TASKS
            tasks = ["cre_assembly"] + [t for t in chosen if t != "cre_assembly"]
            results.append((h, bench_size(path, rounds, args.threads, args.timeout, tasks)))
            print(f"mesh size {h:g}: done", file=sys.stderr, flush=True)
    threads = args.threads or os.cpu_count()
    print(
        f"cabin_3d, P2, {repeats} round(s) per size"
        + (f" ({args.last_repeats} at the last)" if args.last_repeats else "")
        + f", medians; cre on {threads} thread(s), "
        "scikit-fem and SuperLU on one\n"
    )
    print(render(results))


if __name__ == "__main__":
    main()
