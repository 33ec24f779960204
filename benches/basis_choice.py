"""The diagnosis' choice of basis by cost, against both paths measured.

    python benches/basis_choice.py                      # 2k, 10k, 20k, 60k P2 unknowns
    python benches/basis_choice.py --sizes 0.3,0.14     # cabin mesh sizes, m
    python benches/basis_choice.py --full-limit 900     # run the full order up to 15 min

For each size of the 3D cabin (P2, 14 frequencies 40-300 Hz, 12 microphones,
a hidden Miki absorber on the roof, 2 % noise) it prints the estimates of
:func:`cre.diagnosis.basis_choice.estimate`, the path they choose, and the
diagnosis (``suggest`` with the cabin's seat as the material) timed on both
paths. A full-order diagnosis estimated longer than ``--full-limit`` seconds
is not run: its time is one timed pass over the frequencies times the passes
the reduced diagnosis made (marked "extrapolated"), as the two make the same
fits. The last column is the chosen path's time over the better one's.
"""

from __future__ import annotations

import argparse
import time
import warnings

import numpy as np

from cre.admittance import get_model
from cre.diagnosis.basis_choice import estimate
from cre.diagnosis.problem import Problem
from cre.diagnosis.suggest import suggest
from cre.fem.fluid import Fluid
from cre.fem.forward import frequency_response
from cre.fem.geometry import cabin_3d, cabin_3d_microphones
from cre.fem.model import AcousticModel
from cre.functional import CreFunctional
from cre.update import certified_functional

FREQS = np.linspace(40.0, 300.0, 14)
SEAT = ("seat_cushion", "seat_backrest")


def case(mesh_size: float):
    """The cabin, its measurements with a hidden roof absorber, and the seat's nominal law."""
    fluid = Fluid.air(20.0)
    model = AcousticModel(cabin_3d(mesh_size=mesh_size), order=2, fluid=fluid)
    sensors = cabin_3d_microphones(12, seed=1)
    seat = get_model("miki").fix(thickness=0.05)
    nominal = {p: (lambda f: seat.admittance(f, fluid, flow_resistivity=15e3)) for p in SEAT}
    miki = get_model("miki")
    truth = dict(
        nominal, roof=lambda f: miki.admittance(f, fluid, flow_resistivity=9e3, thickness=0.04)
    )
    h = frequency_response(model, FREQS, sensors, {"dashboard": 1.0}, truth).values
    sigma = 0.02 * np.sqrt(np.mean(np.abs(h) ** 2, axis=(0, 1)))
    rng = np.random.default_rng(0)
    h = h + sigma * (rng.standard_normal(h.shape) + 1j * rng.standard_normal(h.shape)) / 2**0.5
    return model, sensors, h, sigma, nominal


def diagnose(model, sensors, h, sigma, nominal, reduced: bool):
    args = (model, sensors, {"dashboard": 1.0}, {"seat": list(SEAT)})
    t0 = time.perf_counter()
    if reduced:
        fx, _ = certified_functional(*args, FREQS, h, fixed=nominal, sigma=sigma, strict=False)
    else:
        fx = CreFunctional(*args, sigma=sigma)
    pb = Problem(fx, FREQS, h)
    res = suggest(pb, pb.nominal_state(nominal), check_rounds=2)
    return time.perf_counter() - t0, pb.evaluations / len(FREQS), res


def one_pass(model, sensors, h, sigma, nominal) -> float:
    fx = CreFunctional(model, sensors, {"dashboard": 1.0}, {"seat": list(SEAT)}, sigma=sigma)
    pb = Problem(fx, FREQS, h)
    state = pb.nominal_state(nominal)
    pb.evaluate(state)
    t0 = time.perf_counter()
    pb.evaluate(state)
    return time.perf_counter() - t0


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument(
        "--sizes",
        default="0.3,0.145,0.11,0.075",
        help="cabin mesh sizes, m (about 2k, 10k, 20k, 60k P2 unknowns)",
    )
    ap.add_argument(
        "--full-limit",
        type=float,
        default=600.0,
        help="run the full-order diagnosis when estimated below this, s",
    )
    args = ap.parse_args()
    warnings.simplefilter("ignore")
    rows = []
    for size in (float(s) for s in args.sizes.split(",")):
        model, sensors, h, sigma, nominal = case(size)
        fx = CreFunctional(model, sensors, {"dashboard": 1.0}, {"seat": list(SEAT)}, sigma=sigma)
        t0 = time.perf_counter()
        est = estimate(fx, FREQS, timed=True)
        t_est = time.perf_counter() - t0
        t_red, passes, res = diagnose(model, sensors, h, sigma, nominal, reduced=True)
        found = res.best.effect.label if res.best else "nothing"
        if est.full <= args.full_limit:
            t_full, _, _ = diagnose(model, sensors, h, sigma, nominal, reduced=False)
            how = "measured"
        else:
            t_full = passes * one_pass(model, sensors, h, sigma, nominal)
            how = "extrapolated"
        chosen = t_red if est.reduced_is_cheaper else t_full
        rows.append(
            (
                model.n_dofs,
                est.full,
                est.reduced,
                t_est,
                "reduced" if est.reduced_is_cheaper else "full",
                t_full,
                how,
                t_red,
                passes,
                chosen / min(t_full, t_red),
                found,
            )
        )
        print(f"h = {size}: {model.n_dofs} unknowns done ({found})", flush=True)
    print()
    print(
        "| unknowns | estimate full (s) | estimate reduced (s) | estimating (s) | choice | "
        "full order (s) | reduced (s) | passes | choice / best | found |"
    )
    print("|---:|---:|---:|---:|---|---:|---:|---:|---:|---|")
    for n, ef, er, te, ch, tf, how, tr, p, ratio, found in rows:
        mark = "" if how == "measured" else " (extrapolated)"
        print(
            f"| {n} | {ef:.3g} | {er:.3g} | {te:.2g} | {ch} | {tf:.3g}{mark} | {tr:.3g} | "
            f"{p:.0f} | {ratio:.2f} | {found} |"
        )


if __name__ == "__main__":
    main()
