"""Stage 1's curvature: the exact Hessian of e² against central differences of the gradient.

Stage 1 reports the uncertainty of every identified admittance from the
curvature of ``e²`` at its minimum. Until 2026-12-16 the curvature came from
central differences of the gradient (four evaluations per material, each
with its own factorization); now from the exact Hessian, a few solves with
the factor of the final evaluation. This script measures, on cabin_3d with
three materials, in the same run and interleaved:

- one evaluation, one evaluation with the Hessian, and the central
  differences (the previous method, 4M evaluations), on the full order and
  on the certified reduced basis;
- the difference between the exact Hessian and the central differences
  (h = 1e-4 |a|), and between the reduced and full-order Hessians;
- stage 1 over a few frequencies on the full order with the exact curvature,
  its evaluations per frequency, and the evaluations the differences added.

    python benches/curvature_perf.py                 # 21k P2 dofs, a few minutes
    python benches/curvature_perf.py --mesh-size 0.3 --rounds 2   # seconds

Nothing here asserts a time.
"""

from __future__ import annotations

import argparse
import os
import statistics
import time

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import numpy as np  # noqa: E402
from cabin_study import EXCITATION, MATERIALS, cabin_study  # noqa: E402

from cre.functional import CreFunctional  # noqa: E402
from cre.reduced import ReducedCreFunctional, build_basis  # noqa: E402
from cre.update import EnrichOptions, OperatingPoint, enrich, stage1  # noqa: E402


def differences(fn, f, meas, adm, h_rel=1e-4) -> np.ndarray:
    """The previous curvature: central differences of the gradient (4M evaluations)."""
    names = list(fn.materials)
    cols = []
    for name in names:
        a, h = adm[name], h_rel * abs(adm[name])
        for unit in (1.0, 1j):
            up = fn.evaluate(f, meas, {**adm, name: a + h * unit}).grad_material
            down = fn.evaluate(f, meas, {**adm, name: a - h * unit}).grad_material
            cols.append(np.concatenate([(up[n] - down[n]) / (2 * h) for n in names]))
    return np.array(cols).T


def _timed(fun):
    t = time.perf_counter()
    out = fun()
    return time.perf_counter() - t, out


def compare(fn, f, meas, adm, rounds: int) -> dict:
    """Median times of the three, interleaved, and the Hessians of the last round."""
    times = {"evaluation": [], "with Hessian": [], "differences": []}
    for _ in range(rounds):
        times["evaluation"].append(_timed(lambda: fn.evaluate(f, meas, adm))[0])
        t, res = _timed(lambda: fn.evaluate(f, meas, adm, hessian=True))
        times["with Hessian"].append(t)
        t, fd = _timed(lambda: differences(fn, f, meas, adm))
        times["differences"].append(t)
    hess = res.hessian
    return {
        "times": {k: statistics.median(v) for k, v in times.items()},
        "hessian": hess,
        "fd_error": float(np.abs(fd - hess).max() / np.abs(hess).max()),
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--mesh-size", type=float, default=0.105)
    parser.add_argument("--band", default="50,300")
    parser.add_argument("--rounds", type=int, default=3, help="interleaved rounds, full order")
    parser.add_argument("--stage1-freqs", type=int, default=3)
    args = parser.parse_args()
    band = tuple(float(v) for v in args.band.split(","))

    study = cabin_study(args.mesh_size, band, 13, 8)
    model, mics, freqs, meas, start = (
        study.model,
        study.mics,
        study.freqs,
        study.measured,
        study.start,
    )
    full = CreFunctional(model, mics, EXCITATION, MATERIALS)
    basis = build_basis(model, band, sensors=mics)
    reduced = ReducedCreFunctional(model, mics, EXCITATION, MATERIALS, basis=basis)
    enrich(reduced, OperatingPoint(freqs, meas, start), EnrichOptions(strict=False))
    mid = len(freqs) // 2

    print(
        f"cabin_3d h = {args.mesh_size} m: {model.n_dofs} P2 dofs, "
        f"reduced r = {basis.size}, {len(MATERIALS)} materials, {len(mics)} microphones, "
        f"{freqs[mid]:.0f} Hz\n"
    )
    rows = {
        "full order": compare(full, freqs[mid], meas[mid], start, args.rounds),
        f"reduced (r = {basis.size})": compare(
            reduced, freqs[mid], meas[mid], start, 10 * args.rounds
        ),
    }
    print(
        "| model | one evaluation | with exact Hessian | central differences "
        "(12 evaluations) | differences / Hessian's extra | exact vs differences |"
    )
    print("|---|---:|---:|---:|---:|---:|")
    for name, row in rows.items():
        t = row["times"]
        extra = t["with Hessian"] - t["evaluation"]
        ratio = f"{t['differences'] / extra:.0f}×" if extra > 0 else "—"
        print(
            f"| {name} | {t['evaluation'] * 1e3:.1f} ms | {t['with Hessian'] * 1e3:.1f} ms | "
            f"{t['differences'] * 1e3:.0f} ms | {ratio} | {row['fd_error']:.1e} |"
        )
    h_full, h_red = (row["hessian"] for row in rows.values())
    gap = np.abs(h_red - h_full).max() / np.abs(h_full).max()
    print(f"\nreduced against full-order Hessian: {gap:.1e} of its largest entry")

    sel = freqs[mid : mid + args.stage1_freqs]
    t, res = _timed(
        lambda: stage1(full, OperatingPoint(sel, meas[mid : mid + args.stage1_freqs], start))
    )
    evals = [p.evaluations for p in res.points]
    n_fd = 4 * len(MATERIALS)
    print(
        f"\nstage 1, full order, {len(sel)} frequencies: {t:.1f} s, evaluations per frequency "
        f"{evals}; central differences would add {n_fd} to each "
        f"({100 * n_fd / (np.mean(evals) + n_fd):.0f} % of the evaluations)"
    )


if __name__ == "__main__":
    main()
