"""The factorization of Z against MKL PARDISO and SuperLU, and the machine's dense peak.

    python benches/pardiso_perf.py                     # 21k and 59k P2 unknowns, 3 rounds
    python benches/pardiso_perf.py --sizes 0.052       # 146k (2 GB for cre and PARDISO)
    python benches/pardiso_perf.py --quick             # a coarse mesh, one round

``Z`` of the 3D cabin (``cabin_3d``, P2) at 200 Hz with four absorbing walls
(roof, floor and the seat) is factorized and solved for one right-hand side
by:

- cre: its supernodal complex-symmetric ``LDLᵀ`` (``AcousticModel.solve``:
  the values of ``Z``, the numeric factorization, a solve and its residual
  check; the symbolic analysis is timed apart, as it is made once per model);
- MKL PARDISO, matrix type 6 (complex symmetric), METIS ordering, through
  ``ctypes`` on the ``mkl`` wheel's ``libmkl_rt`` (analysis, factorization
  and solve timed apart);
- SuperLU (``scipy.sparse.linalg.splu``) with the symmetric ordering
  ``MMD_AT_PLUS_A`` (its default COLAMD is several times slower here), on
  meshes no finer than ``--superlu-down-to``: it takes two minutes at 21k
  unknowns and grows much faster than the others.

Each measurement runs in a fresh process, so its peak memory is its own, and
the contenders alternate inside each round; medians are printed. Both cre
and PARDISO use every core. The achieved rate of a factorization is
PARDISO's own count of the operations its factorization needs (``iparm[18]``,
the same nested-dissection order as cre's) divided by the factorization's
time; the dense peak is that of a large complex matrix product (``zgemm``
through numpy) timed in the same run.
"""

from __future__ import annotations

import argparse
import ctypes
import json
import os
import statistics
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
WALLS = {
    "roof": 0.002 + 0.001j,
    "floor": 0.004 + 0.002j,
    "seat_cushion": 0.006 + 0.003j,
    "seat_backrest": 0.006 + 0.003j,
}
FREQ = 200.0
TASKS = ("cre", "pardiso", "superlu")


def _system(mesh_size: float):
    from cre.fem.geometry import cabin_3d
    from cre.fem.model import AcousticModel

    model = AcousticModel(cabin_3d(mesh_size=mesh_size), order=2)
    rhs = 1j * 2 * np.pi * FREQ * model.fluid.density * model.boundary_load("dashboard")
    return model, rhs


def _peak_mib() -> float:
    sys.path.insert(0, str(HERE))
    from peak_memory import status_kib

    return status_kib("VmHWM") / 1024


def _mkl():
    for name in ("libmkl_rt.so.3", "libmkl_rt.so.2", "libmkl_rt.so"):
        for folder in (Path(sys.prefix) / "lib", Path(sys.base_prefix) / "lib"):
            path = folder / name
            if path.is_file():
                return ctypes.CDLL(str(path))
    raise OSError("MKL's libmkl_rt not found: pip install mkl")


def pardiso_solve(z, rhs):
    """Factorize and solve ``z x = rhs`` with PARDISO (complex symmetric, METIS).

    Returns the times of analysis, factorization and solve (s), the
    factorization's operation count (Mflop, PARDISO's own) and ``x``.
    """
    import scipy.sparse as sp

    mkl = _mkl()
    upper = sp.triu(z, format="csr")
    upper.sort_indices()
    n = upper.shape[0]
    a = np.ascontiguousarray(upper.data, dtype=np.complex128)
    ia = np.ascontiguousarray(upper.indptr, dtype=np.int32)
    ja = np.ascontiguousarray(upper.indices, dtype=np.int32)
    pt = np.zeros(64, dtype=np.int64)
    iparm = np.zeros(64, dtype=np.int32)
    iparm[0] = 1  # no defaults
    iparm[1] = 2  # METIS nested dissection
    iparm[9] = 8  # pivot perturbation 1e-8 (the default for symmetric matrices)
    iparm[17] = -1  # report the factor's non-zeros
    iparm[18] = -1  # report the factorization's Mflop
    iparm[34] = 1  # zero-based indices
    b = np.ascontiguousarray(rhs, dtype=np.complex128)
    x = np.zeros_like(b)
    error = ctypes.c_int32(0)
    p = ctypes.POINTER

    def call(phase: int) -> float:
        t0 = time.perf_counter()
        mkl.pardiso(
            pt.ctypes.data_as(p(ctypes.c_int64)),
            ctypes.byref(ctypes.c_int32(1)),
            ctypes.byref(ctypes.c_int32(1)),
            ctypes.byref(ctypes.c_int32(6)),
            ctypes.byref(ctypes.c_int32(phase)),
            ctypes.byref(ctypes.c_int32(n)),
            a.ctypes.data_as(ctypes.c_void_p),
            ia.ctypes.data_as(p(ctypes.c_int32)),
            ja.ctypes.data_as(p(ctypes.c_int32)),
            None,
            ctypes.byref(ctypes.c_int32(1)),
            iparm.ctypes.data_as(p(ctypes.c_int32)),
            ctypes.byref(ctypes.c_int32(0)),
            b.ctypes.data_as(ctypes.c_void_p),
            x.ctypes.data_as(ctypes.c_void_p),
            ctypes.byref(error),
        )
        if error.value != 0:
            raise RuntimeError(f"PARDISO phase {phase} failed with error {error.value}")
        return time.perf_counter() - t0

    times = [call(11), call(22), call(33)]
    mflop = float(iparm[18])
    call(-1)
    return times, mflop, x


def run_task(task: str, mesh_size: float) -> dict:
    model, rhs = _system(mesh_size)
    out = {"n": model.n_dofs}
    if task == "cre":
        t0 = time.perf_counter()
        model._core.analyze()
        out["analysis"] = time.perf_counter() - t0
        t0 = time.perf_counter()
        x = model.solve(FREQ, rhs, WALLS)
        out["factor_solve"] = time.perf_counter() - t0
        out["factor_entries"] = model._core.ldlt_factor_entries()
    else:
        z = model.system_matrix(FREQ, WALLS)
        if task == "pardiso":
            times, mflop, x = pardiso_solve(z, rhs)
            out.update(
                analysis=times[0],
                factor=times[1],
                solve=times[2],
                factor_solve=times[1] + times[2],
                mflop=mflop,
            )
        else:
            import scipy.sparse.linalg as spla
            from threadpoolctl import threadpool_limits

            # SuperLU is sequential; idle BLAS threads spinning on its small dense
            # blocks slow it several times on two cores.
            with threadpool_limits(1):
                t0 = time.perf_counter()
                # The symmetric order pays only with pivots kept on the diagonal
                # (SuperLU's guide: a small threshold and SymmetricMode), as in
                # forward_perf.py; with the default threshold it pivots off the
                # diagonal and fills several times more.
                lu = spla.splu(
                    z.tocsc(),
                    permc_spec="MMD_AT_PLUS_A",
                    diag_pivot_thresh=0.01,
                    options={"SymmetricMode": True},
                )
                x = lu.solve(rhs)
                out["factor_solve"] = time.perf_counter() - t0
    z = model.system_matrix(FREQ, WALLS)
    out["residual"] = float(np.linalg.norm(z @ x - rhs) / np.linalg.norm(rhs))
    out["peak_mib"] = _peak_mib()
    return out


def dense_peak(n: int = 2000, rounds: int = 3) -> float:
    """GFLOP/s of a complex n × n matrix product (8 n³ real flops)."""
    rng = np.random.default_rng(0)
    a = rng.standard_normal((n, n)) + 1j * rng.standard_normal((n, n))
    best = np.inf
    for _ in range(rounds):
        t0 = time.perf_counter()
        _ = a @ a
        best = min(best, time.perf_counter() - t0)
    return 8 * n**3 / best / 1e9


def _worker(task: str, mesh_size: float, timeout: float) -> dict | None:
    cmd = [sys.executable, __file__, "--worker", task, str(mesh_size)]
    try:
        done = subprocess.run(cmd, capture_output=True, text=True, timeout=timeout, check=True)
    except (subprocess.CalledProcessError, subprocess.TimeoutExpired) as exc:
        err = getattr(exc, "stderr", "") or ""
        print(f"{task} at {mesh_size}: failed {err.strip().splitlines()[-1:]}", file=sys.stderr)
        return None
    return json.loads(done.stdout.strip().splitlines()[-1])


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--sizes", default="0.105,0.072", help="cabin_3d mesh sizes (m)")
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--quick", action="store_true", help="a coarse mesh, one round")
    parser.add_argument("--timeout", type=float, default=3600)
    parser.add_argument(
        "--superlu-down-to",
        type=float,
        default=0.1,
        help="finest mesh size (m) SuperLU is run on: it takes minutes from 21k unknowns on",
    )
    parser.add_argument("--worker", nargs=2, help=argparse.SUPPRESS)
    args = parser.parse_args(argv)
    if args.worker:
        print(json.dumps(run_task(args.worker[0], float(args.worker[1]))))
        return
    sizes = [0.3] if args.quick else [float(s) for s in args.sizes.split(",")]
    repeats = 1 if args.quick else args.repeats
    peak = dense_peak(800 if args.quick else 2000)
    rows = []
    for h in sizes:
        runs = {t: [] for t in TASKS}
        for _ in range(repeats):
            for task in [t for t in TASKS if t != "superlu" or h >= args.superlu_down_to]:
                # alternating inside each round
                r = _worker(task, h, args.timeout)
                if r is not None:
                    runs[task].append(r)
        rows.append((h, runs))
    threads = os.environ.get("RAYON_NUM_THREADS") or str(os.cpu_count())
    print(f"Dense peak (complex matrix product): {peak:.1f} GFLOP/s; {threads} threads.")
    print()
    print(
        "| P2 unknowns | cre LDLᵀ factorization + solve (s) | PARDISO factorization + solve (s) "
        "| SuperLU MMD (s) | PARDISO / cre | SuperLU / cre | analysis cre / PARDISO (s) "
        "| cre rate (GFLOP/s, % of peak) | peak MiB cre / PARDISO / SuperLU |"
    )
    print("|---|---|---|---|---|---|---|---|---|")
    residuals = []
    for _h, runs in rows:
        med = {
            t: statistics.median([r["factor_solve"] for r in runs[t]]) if runs[t] else None
            for t in TASKS
        }
        mem = {t: max((r["peak_mib"] for r in runs[t]), default=None) for t in TASKS}
        n = next(r["n"] for t in TASKS for r in runs[t])
        cre_t, par_t, slu_t = med["cre"], med["pardiso"], med["superlu"]

        def fmt(v, spec=".3g"):
            return "—" if v is None else format(v, spec)

        rate = "—"
        if runs["pardiso"] and cre_t:
            mflop = statistics.median([r["mflop"] for r in runs["pardiso"]])
            gflops = mflop / 1e3 / cre_t
            rate = f"{gflops:.1f} ({100 * gflops / peak:.0f} %)"
        an_c = fmt(statistics.median([r["analysis"] for r in runs["cre"]]) if runs["cre"] else None)
        an_p = fmt(
            statistics.median([r["analysis"] for r in runs["pardiso"]]) if runs["pardiso"] else None
        )
        print(
            f"| {n:,} | {fmt(cre_t)} | {fmt(par_t)} | {fmt(slu_t)} "
            f"| {fmt(par_t / cre_t if par_t and cre_t else None, '.2f')} "
            f"| {fmt(slu_t / cre_t if slu_t and cre_t else None, '.2f')} | {an_c} / {an_p} "
            f"| {rate} | {fmt(mem['cre'], '.0f')} / {fmt(mem['pardiso'], '.0f')} / "
            f"{fmt(mem['superlu'], '.0f')} |"
        )
        worst = max((r["residual"] for t in TASKS for r in runs[t]), default=0.0)
        residuals.append(f"{worst:.1e} at {n:,} unknowns")
    # After the table: a line between its rows would end it.
    print(f"<!-- largest relative residual ‖Zx − b‖/‖b‖: {'; '.join(residuals)} -->")


if __name__ == "__main__":
    main()
