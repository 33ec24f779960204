"""Sparse operator times a block of vectors: the core's product against scipy's, on cabin_3d.

The reduced basis and its certificate multiply `K` and `M₀` by blocks of 1
to a few hundred vectors (Lanczos blocks of 16, orthogonalization and the
projected operators over tens to hundreds of columns). This times
`model.unit_mass_operator() @ x` (the Rust core: rows in parallel, blocks of
eight or more columns read in a reverse Cuthill–McKee order) against
scipy's CSR product `model.unit_mass() @ x` (one thread), alternating
inside each round, and checks that both give the same block.

    python benches/product_perf.py                  # 21k and 59k P2 dofs
    python benches/product_perf.py --sizes 0.3 --rounds 3   # a smoke test

Nothing here asserts a time.
"""

from __future__ import annotations

import argparse
import statistics
import time

import numpy as np

from cre.fem.geometry import cabin_3d
from cre.fem.model import AcousticModel

COLUMNS = (1, 8, 16, 64, 200)


def run(mesh_size: float, rounds: int) -> dict:
    model = AcousticModel(cabin_3d(mesh_size=mesh_size), order=2)
    core, csr = model.unit_mass_operator(), model.unit_mass().tocsr()
    rng = np.random.default_rng(0)
    t = time.perf_counter()
    core @ rng.standard_normal((model.n_dofs, 8))  # the first wide product orders the rows
    first = time.perf_counter() - t
    rows = []
    for k in COLUMNS:
        x = rng.standard_normal((model.n_dofs, k))
        times = {"core": [], "scipy": []}
        # Both sides round a sum of at most `width` products: each is within
        # γ·(|A||x|) of the exact one, γ = width·ε/(1 − width·ε).
        width = int(np.diff(csr.indptr).max())
        gamma = width * np.finfo(float).eps / (1 - width * np.finfo(float).eps)
        bound = 2 * gamma * (abs(csr) @ np.abs(x))
        for _ in range(rounds):
            out = {}
            for name, op in (("core", core), ("scipy", csr)):
                t = time.perf_counter()
                out[name] = op @ x
                times[name].append(time.perf_counter() - t)
            if np.any(np.abs(out["core"] - out["scipy"]) > bound):
                raise AssertionError(f"the products differ beyond rounding at {k} columns")
        rows.append((k, statistics.median(times["core"]), statistics.median(times["scipy"])))
    return {"h": mesh_size, "n": model.n_dofs, "nnz": csr.nnz, "first": first, "rows": rows}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--sizes", default="0.105,0.072", help="cabin_3d mesh sizes (m)")
    parser.add_argument("--rounds", type=int, default=15, help="alternating rounds per size")
    args = parser.parse_args()
    out = [run(float(h), args.rounds) for h in args.sizes.split(",")]
    print(
        "### M₀ times a block of k vectors, core (scipy CSR, one thread) [scipy / core], medians\n"
    )
    print(
        "| h (m) | N | nnz | first product, 8 columns, with the row ordering (ms) | "
        + " | ".join(f"k = {k}" for k in COLUMNS)
        + " |"
    )
    print("|---:|---:|---:|---:|" + "---:|" * len(COLUMNS))
    for r in out:
        cells = [f"{1e3 * c:.1f} ms ({1e3 * s:.1f}) [{s / c:.2f}×]" for _, c, s in r["rows"]]
        print(
            f"| {r['h']:g} | {r['n']} | {r['nnz']} | {1e3 * r['first']:.0f} | "
            + " | ".join(cells)
            + " |"
        )


if __name__ == "__main__":
    main()
