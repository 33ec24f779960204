"""Performance and accuracy of the reduced-order CRE against full-order path (C) on cabin_3d.

For each mesh size: the cost of the basis (factorization, modes, static
corrections, enrichment to the default tolerance), one reduced ``e²`` +
gradient, one full-order path (C) evaluation, a sweep of one evaluation per
frequency over the band on each path, and the accuracy of the reduced
``e²`` and sensor pressures against the full order over that sweep. Prints
Markdown tables (the ones in docs/reduced.md).

Run ``python benches/reduced_perf.py`` (about 21k and 59k P2 unknowns),
``--sizes 0.105,0.072,0.052`` for chosen mesh sizes, ``--quick`` for a smoke
test. Small dense algebra runs best on one BLAS thread on this 2-core
machine, so the script pins OpenBLAS to one thread before numpy is imported.
"""

from __future__ import annotations

import argparse
import os
import statistics
import time

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import numpy as np  # noqa: E402
import scipy.linalg as sla  # noqa: E402
from cabin_study import EXCITATION, MATERIALS, cabin_study  # noqa: E402

from cre.functional import CreFunctional  # noqa: E402
from cre.reduced import ReducedCreFunctional, build_basis  # noqa: E402
from cre.reduced.pathc import DENSE_SOLVERS  # noqa: E402
from cre.update import EnrichOptions, OperatingPoint, enrich, verify  # noqa: E402
from cre.update.stage1 import Stage1Options, stage1  # noqa: E402

DEFAULT_SIZES = (0.105, 0.072)
QUICK_SIZES = (0.3,)


def _time(fun, repeat):
    out, times = None, []
    for _ in range(repeat):
        t = time.perf_counter()
        out = fun()
        times.append(time.perf_counter() - t)
    return statistics.median(times), out


def run(mesh_size: float, band: tuple[float, float], n_freqs: int, n_mics: int) -> dict:
    study = cabin_study(mesh_size, band, n_freqs, n_mics)
    model, mics, freqs, meas, start = (
        study.model,
        study.mics,
        study.freqs,
        study.measured,
        study.start,
    )

    t0 = time.perf_counter()
    basis = build_basis(model, band, sensors=mics)
    reduced = ReducedCreFunctional(model, mics, EXCITATION, MATERIALS, basis=basis)
    t1 = time.perf_counter()
    size0 = basis.size
    point = OperatingPoint(freqs, meas, start)
    done = enrich(reduced, point, EnrichOptions(strict=False))
    t2 = time.perf_counter()
    full = CreFunctional(model, mics, EXCITATION, MATERIALS)

    mid = len(freqs) // 2
    t_red, _ = _time(lambda: reduced.evaluate(freqs[mid], meas[mid], start), 50)
    t_full, _ = _time(lambda: full.evaluate(freqs[mid], meas[mid], start), 3)

    e2_err, p_err, g_err = [], [], []
    t = time.perf_counter()
    red_sweep = [reduced.evaluate(f, meas[i], start, fields=True) for i, f in enumerate(freqs)]
    t_red_sweep = time.perf_counter() - t
    t = time.perf_counter()
    full_sweep = [full.evaluate(f, meas[i], start, fields=True) for i, f in enumerate(freqs)]
    t_full_sweep = time.perf_counter() - t
    pi = full.sensor_matrix
    for r, fo in zip(red_sweep, full_sweep, strict=True):
        e2_err.append(abs(r.total - fo.total) / fo.total)
        pr, pf = pi @ r.pressure, pi @ fo.pressure
        p_err.append(np.max(np.linalg.norm(pr - pf, axis=0) / np.linalg.norm(pf, axis=0)))
        gr = np.concatenate([r.grad_material[k] for k in MATERIALS])
        gf = np.concatenate([fo.grad_material[k] for k in MATERIALS])
        g_err.append(np.linalg.norm(gr - gf) / np.linalg.norm(gf))
    check = verify(reduced, point, certificate=done.certificate)
    size = basis.size  # before the padding of evaluation_by_size
    by_size = evaluation_by_size(model, mics, basis, study)
    return {
        "h": mesh_size,
        "n": model.n_dofs,
        "modes": basis.n_modes,
        "r0": size0,
        "r": size,
        "rounds": done.rounds,
        "converged": done.converged,
        "timings": basis.timings,
        "t_build": t1 - t0,
        "t_enrich": t2 - t1,
        "t_red": t_red,
        "t_full": t_full,
        "t_red_sweep": t_red_sweep,
        "t_full_sweep": t_full_sweep,
        "e2_err": max(e2_err),
        "p_err": max(p_err),
        "g_err": max(g_err),
        "verify": check,
        "n_freqs": n_freqs,
        "cert_e2": float(done.certificate.e2_error.max()),
        "cert_p": float(done.certificate.pressure_error.max()),
        "by_size": by_size,
    }


def evaluation_by_size(model, mics, basis, study, sizes=(200, 300, 400)) -> list:
    """Median time of one reduced e² + gradient as the basis grows to each size,
    with each dense factorization of ``Z_r`` (LDLᵀ, LU), interleaved so that
    both see the same machine; with the LDLᵀ in sequence (blocks of
    consecutive evaluations, as a fit makes them); and inside stage 1 on ten
    frequencies of the band (each evaluation timed as the fit calls it, and
    the fit's time per evaluation, the optimizer's included).

    The basis is padded with M₀-orthonormalized random directions (last, so
    the accuracy figures above are those of the certified basis): the cost
    of an evaluation depends on ``r`` and not on what the columns are.
    """
    mid = len(study.freqs) // 2
    f, meas, start = study.freqs[mid], study.measured[mid], study.start
    rng = np.random.default_rng(5)
    gauge = _gauge_matrix()
    out = []
    for r in sizes:
        if basis.size < r:
            basis.add(rng.standard_normal((model.n_dofs, r - basis.size)), "padding")
        fns = {
            s: ReducedCreFunctional(model, mics, EXCITATION, MATERIALS, basis=basis, dense_solver=s)
            for s in DENSE_SOLVERS
        }
        times = {s: [] for s in (*DENSE_SOLVERS, "gauge", "sequence", "sequence_gauge")}
        for _ in range(50):
            for s, fn in fns.items():
                t, _ = _time(lambda fn=fn: fn.evaluate(f, meas, start), 1)
                times[s].append(t)
            times["gauge"].append(_time(lambda: _gauge(gauge), 1)[0])
        # In sequence, as stage 1 calls it: blocks of consecutive evaluations,
        # the gauge timed in blocks between them. Above, each evaluation
        # follows other dense work that has flushed the caches and let the
        # core's second thread fall asleep.
        ldlt = fns["ldlt"]
        for _ in range(10):
            for _ in range(20):
                times["sequence"].append(_time(lambda fn=ldlt: fn.evaluate(f, meas, start), 1)[0])
            for _ in range(20):
                times["sequence_gauge"].append(_time(lambda: _gauge(gauge), 1)[0])
        summary = {s: statistics.median(v) for s, v in times.items()}
        summary.update(_in_fit(ldlt, study))
        out.append((basis.size, summary))
    return out


def _in_fit(functional, study) -> dict:
    """Stage 1 on ten frequencies of the band, twice (the second run is
    timed): the median time of the evaluations it calls and its wall time per
    evaluation."""
    times = []
    evaluate = functional.evaluate

    def timed(*args, **kwargs):
        t = time.perf_counter()
        res = evaluate(*args, **kwargs)
        times.append(time.perf_counter() - t)
        return res

    functional.evaluate = timed
    picked = slice(len(study.freqs) // 5, len(study.freqs) // 5 + 10)
    try:
        for _ in range(2):
            times.clear()
            t = time.perf_counter()
            stage1(
                functional,
                OperatingPoint(study.freqs[picked], study.measured[picked], study.start),
                options=Stage1Options(uncertainty=False),
            )
            wall = time.perf_counter() - t
    finally:
        del functional.evaluate
    return {"fit": statistics.median(times), "fit_wall": wall / len(times), "fit_n": len(times)}


def _gauge_matrix() -> np.ndarray:
    """A dense complex matrix of order 400 for :func:`_gauge`."""
    rng = np.random.default_rng(0)
    return rng.standard_normal((400, 400)) + 1j * rng.standard_normal((400, 400))


def _gauge(a: np.ndarray) -> None:
    """LAPACK's LU (zgetrf) of a complex matrix of order 400 on one thread: a
    measure of the machine's speed at dense complex work, timed in the same
    rounds as the evaluations so that figures from machines of different
    speed (these shared 2-core machines vary up to threefold) can be set side
    by side."""
    sla.lu_factor(a, check_finite=False)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--sizes", default=None, help="comma-separated cabin_3d mesh sizes (m)")
    parser.add_argument("--band", default="50,300", help="band in Hz, e.g. 50,300")
    parser.add_argument("--freqs", type=int, default=26, help="frequencies in the sweep")
    parser.add_argument("--mics", type=int, default=8, help="microphones")
    parser.add_argument("--quick", action="store_true", help="one tiny mesh, a smoke test")
    args = parser.parse_args()
    sizes = QUICK_SIZES if args.quick else DEFAULT_SIZES
    if args.sizes:
        sizes = tuple(float(s) for s in args.sizes.split(","))
    band = tuple(float(b) for b in args.band.split(","))
    n_freqs = 6 if args.quick else args.freqs
    rows = [run(h, band, n_freqs, args.mics) for h in sizes]

    print(
        f"### Reduced CRE on cabin_3d, P2, band {band[0]:g}–{band[1]:g} Hz, "
        f"{n_freqs} frequencies, {args.mics} microphones, 3 materials\n"
    )
    print("#### Basis\n")
    print(
        "| h (m) | N | modes | r built | r enriched | rounds | factor (s) | modes (s) "
        "| static (s) | build total (s) | enrichment (s) |"
    )
    print("|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|")
    for r in rows:
        tm = r["timings"]
        print(
            f"| {r['h']:g} | {r['n']} | {r['modes']} | {r['r0']} | {r['r']} | {r['rounds']} "
            f"| {tm['factorization']:.2f} | {tm['modes']:.1f} "
            f"| {tm['static_corrections'] + tm['mode_operators']:.1f} | {r['t_build']:.1f} "
            f"| {r['t_enrich']:.1f} |"
        )
    print("\n#### Evaluation and sweep\n")
    print(
        "| h (m) | N | r | reduced e²+∇ (ms) | full path C (s) | speed-up per evaluation "
        "| sweep reduced (s) | sweep full (s) | sweep speed-up incl. basis |"
    )
    print("|---:|---:|---:|---:|---:|---:|---:|---:|---:|")
    for r in rows:
        incl = r["t_full_sweep"] / (r["t_red_sweep"] + r["t_build"] + r["t_enrich"])
        print(
            f"| {r['h']:g} | {r['n']} | {r['r']} | {1e3 * r['t_red']:.2f} | {r['t_full']:.2f} "
            f"| {r['t_full'] / r['t_red']:.0f}× | {r['t_red_sweep']:.3f} "
            f"| {r['t_full_sweep']:.1f} | {incl:.2f}× |"
        )
    print(
        "\n#### One reduced evaluation (e² + gradients) by basis size: LDLᵀ (LU, LU/LDLᵀ) "
        "[zgetrf of order 400 on one thread in the same rounds]; the LDLᵀ in "
        "sequence [its gauge]; in stage 1 on ten frequencies: median per evaluation "
        "(the fit's time per evaluation) {evaluations}\n"
    )
    print("| h (m) | N | " + " | ".join(f"r = {r}" for r, _ in rows[0]["by_size"]) + " |")
    print("|---:|---:|" + "---:|" * len(rows[0]["by_size"]))
    for r in rows:
        cells = [
            f"{1e3 * t['ldlt']:.2f} ms ({1e3 * t['lu']:.2f}, {t['lu'] / t['ldlt']:.2f}×) "
            f"[{1e3 * t['gauge']:.2f}]; {1e3 * t['sequence']:.2f} ms "
            f"[{1e3 * t['sequence_gauge']:.2f}]; {1e3 * t['fit']:.2f} ms "
            f"({1e3 * t['fit_wall']:.2f}) {{{t['fit_n']}}}"
            for _, t in r["by_size"]
        ]
        print(f"| {r['h']:g} | {r['n']} | " + " | ".join(cells) + " |")
    print("\n#### Accuracy over the sweep (reduced vs full-order path C)\n")
    print(
        "| h (m) | N | converged | max e² error | certified e² | max ΠP error "
        "| certified p₀ | max ∇ error |"
    )
    print("|---:|---:|:---:|---:|---:|---:|---:|---:|")
    for r in rows:
        print(
            f"| {r['h']:g} | {r['n']} | {r['converged']} | {r['e2_err']:.2e} "
            f"| {r['cert_e2']:.2e} | {r['p_err']:.2e} | {r['cert_p']:.2e} "
            f"| {r['g_err']:.2e} |"
        )
    for r in rows:
        print(f"\n#### verify() at h = {r['h']:g} m\n")
        print(r["verify"].table())


if __name__ == "__main__":
    main()
