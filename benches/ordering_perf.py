"""Fill-reducing orderings: METIS's nested dissection against AMD, on cabin_3d.

For each mesh size, two models of the same mesh, one per ordering
(``AcousticModel(fill_ordering=...)``), alternating inside each round:

- the ordering itself (METIS, at model construction; AMD runs inside the
  symbolic analysis) and the symbolic analysis of ``Z``;
- the entries of the ``LDLᵀ`` factor of ``Z``;
- one forward solve (values of ``Z``, numeric ``LDLᵀ``, one solve);
- the Cholesky of ``K − σM₀`` that every reduced basis starts from, and one
  solve with 16 columns (a Lanczos block);

and checks that both orderings give the same pressures. Prints a Markdown
table (the one in docs/performance.md).

    python benches/ordering_perf.py                   # 21k and 59k P2 dofs, 3 rounds
    python benches/ordering_perf.py --sizes 0.3 --rounds 1   # a smoke test

Nothing here asserts a time.
"""

from __future__ import annotations

import argparse
import statistics
import time

import numpy as np

from cre.fem.geometry import cabin_3d
from cre.fem.model import AcousticModel
from cre.reduced.shift import ShiftedSolver

ORDERINGS = ("amd", "nested-dissection")
ADMITTANCE = {"seat_cushion": 2e-3 + 1e-3j, "seat_backrest": 1e-3 - 5e-4j}


def _timed(fun):
    t = time.perf_counter()
    out = fun()
    return time.perf_counter() - t, out


def run(mesh_size: float, rounds: int) -> dict:
    mesh = cabin_3d(mesh_size=mesh_size)
    rng = np.random.default_rng(0)
    times = {
        c: {"model": [], "symbolic": [], "forward": [], "cholesky": [], "solve": []}
        for c in ORDERINGS
    }
    entries, pressures = {}, {}
    for _ in range(rounds):
        for c in ORDERINGS:
            t, model = _timed(lambda c=c: AcousticModel(mesh, order=2, fill_ordering=c))
            times[c]["model"].append(t)
            times[c]["symbolic"].append(_timed(model._core.analyze)[0])
            entries[c] = model._core.ldlt_factor_entries()
            b = np.zeros(model.n_dofs, dtype=complex)
            b[: model.n_dofs // 7] = 1.0
            t, p = _timed(lambda m=model, b=b: m.solve(200.0, b, ADMITTANCE))
            times[c]["forward"].append(t)
            pressures[c] = p
            t, shifted = _timed(lambda m=model: ShiftedSolver(m, -1.0))
            times[c]["cholesky"].append(t)
            block = rng.standard_normal((model.n_dofs, 16))
            times[c]["solve"].append(_timed(lambda s=shifted, x=block: s.solve(x))[0])
    a, nd = pressures["amd"], pressures["nested-dissection"]
    diff = float(np.linalg.norm(a - nd) / np.linalg.norm(a))
    med = {c: {k: statistics.median(v) for k, v in t.items()} for c, t in times.items()}
    return {"h": mesh_size, "n": len(a), "entries": entries, "median": med, "diff": diff}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--sizes", default="0.105,0.072", help="cabin_3d mesh sizes (m)")
    parser.add_argument("--rounds", type=int, default=3, help="alternating rounds per size")
    args = parser.parse_args()
    rows = [run(float(h), args.rounds) for h in args.sizes.split(",")]
    print(
        "### Nested dissection (METIS) against AMD: medians, nested dissection / AMD "
        "[AMD / nested dissection]\n"
    )
    print(
        "| h (m) | N | model (incl. METIS) | symbolic of `Z` | `LDLᵀ` entries "
        "| forward solve | Cholesky of `K − σM₀` | its solve, 16 columns "
        "| pressures differ by |"
    )
    print("|---:|---:|---:|---:|---:|---:|---:|---:|---:|")
    for r in rows:
        m, e = r["median"], r["entries"]
        nd, amd = m["nested-dissection"], m["amd"]

        def cell(key, nd=nd, amd=amd):
            return f"{nd[key]:.2f} / {amd[key]:.2f} s [{amd[key] / nd[key]:.2f}×]"

        ratio = e["amd"] / e["nested-dissection"]
        print(
            f"| {r['h']:g} | {r['n']} | {cell('model')} | {cell('symbolic')} "
            f"| {e['nested-dissection']:,} / {e['amd']:,} [{ratio:.2f}×] | {cell('forward')} "
            f"| {cell('cholesky')} | {cell('solve')} | {r['diff']:.1e} |"
        )


if __name__ == "__main__":
    main()
