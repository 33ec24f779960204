"""Where the time of one CRE evaluation goes on a small model: core, Python, optimizer.

    python benches/evaluation_breakdown.py            # the demo's cabin (598 P1 unknowns)
    python benches/evaluation_breakdown.py --repeats 9

A diagnosis makes tens of thousands of evaluations, one per frequency and
state. On a model as small as the demo's, the factorization is a fraction of
each; this prints, per evaluation and for the full order beside a certified
reduced basis of the same model (alternating, medians of ``--repeats``):

- *core*: the time inside the Rust call (``cre_evaluate``, ``reduced_path_c``);
- *functional*: ``evaluate`` of the functional, the core with the Python that
  prepares its arguments and builds the result;
- *problem*: one pass of :meth:`cre.diagnosis.Problem.evaluate` over the
  frequencies, divided by their number (the state's bookkeeping); on the full
  order of a small model the frequencies run on the core's threads, so this
  row can be below the one before;
- *fit*: a candidate fit (an absorber on the roof, its starts included), its
  seconds over the evaluations the core made (the optimizer, the effect's
  state and the chain rule of the gradients).

Each row gives the share that layer adds over the one below.
"""

from __future__ import annotations

import argparse
import statistics
import tempfile
import time
from pathlib import Path

import numpy as np

from cre import _core
from cre.diagnosis import Absorber, Problem
from cre.diagnosis.fitting import fit_effect
from cre.functional import CreFunctional
from cre.reduced import pathc as _pathc
from cre.update import certified_functional


class _Timed:
    """``inner`` with its method ``method`` timed (seconds and calls); the rest
    passed through."""

    def __init__(self, inner, method: str):
        self._inner, self._method, self.seconds, self.calls = inner, method, 0.0, 0

    def __getattr__(self, name):
        attr = getattr(self._inner, name)
        if name != self._method:
            return attr

        def timed(*args, **kwargs):
            t0 = time.perf_counter()
            try:
                return attr(*args, **kwargs)
            finally:
                self.seconds += time.perf_counter() - t0
                self.calls += 1

        return timed


def demo_problem(folder: Path):
    """The demo's study (as ``cre demo`` writes it), its full-order functional and
    its arguments."""
    from cre.commands.demo_run import DemoRun
    from cre.commands.demo_story import write_study
    from cre.io.results import ResultsFolder
    from cre.study import load_study

    run = DemoRun(ResultsFolder(folder / "demo"), echo=lambda s: None)
    write_study(run)
    study = load_study(run.files["study"])
    model = study.acoustic_model()
    meas = study.read_measurements().at_frequencies(study.update.frequencies)
    materials = {m.name: list(m.patches) for m in study.materials}
    args = (model, meas.positions_in(model.dim), study.load_cases(), materials)
    kw = dict(sigma=meas.sigma, r=study.update.r, sensor_names=meas.sensors)
    freqs = np.asarray(study.update.frequencies)
    return study, model, meas, freqs, args, kw


def per_evaluation(fx, freqs, measured, nominal, core_timer, n: int = 20) -> dict[str, float]:
    """Seconds per evaluation at each layer for one functional."""
    f = float(freqs[-1])
    fixed = {p: fn(f) for p, fn in nominal.items()}
    fx.evaluate(f, measured[-1], {}, fixed=fixed)  # warm: the symbolic analysis
    core_timer.seconds, core_timer.calls = 0.0, 0
    t0 = time.perf_counter()
    for _ in range(n):
        fx.evaluate(f, measured[-1], {}, fixed=fixed)
    functional = (time.perf_counter() - t0) / n
    core = core_timer.seconds / max(core_timer.calls, 1)
    pb = Problem(fx, freqs, measured, noise_known=True)
    state = pb.nominal_state(nominal)
    pb.evaluate(state)
    t0 = time.perf_counter()
    for _ in range(3):
        pb.evaluate(state)
    problem = (time.perf_counter() - t0) / (3 * len(freqs))
    calls = core_timer.calls
    t0 = time.perf_counter()
    fit_effect(pb, state, Absorber("roof"), uncertainty=False)
    # Per evaluation the core made: the fit's starts (a free wall law fitted to
    # the screening's admittances) evaluate too.
    fit = (time.perf_counter() - t0) / max(core_timer.calls - calls, 1)
    return dict(core=core, functional=functional, problem=problem, fit=fit)


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=5)
    args = parser.parse_args(argv)
    with tempfile.TemporaryDirectory() as tmp:
        study, model, meas, freqs, fargs, kw = demo_problem(Path(tmp))
    nominal = study.nominal_admittance()
    full = CreFunctional(*fargs, **kw)
    reduced, _ = certified_functional(*fargs, freqs, meas.frf, fixed=nominal, strict=False, **kw)
    # The timers go in only while their path is timed: the reduced basis needs the
    # model's own core object (its shifted factorization).
    real_core = model._core
    full_core, reduced_core = _Timed(real_core, "cre_evaluate"), _Timed(_core, "reduced_path_c")
    rows: dict[str, dict[str, list[float]]] = {"full": {}, "reduced": {}}
    for _ in range(args.repeats):  # alternating, so that the load hits both alike
        for name, fx, timer in (("full", full, full_core), ("reduced", reduced, reduced_core)):
            model._core = full_core if name == "full" else real_core
            _pathc._core = reduced_core if name == "reduced" else _core
            for layer, t in per_evaluation(fx, freqs, meas.frf, nominal, timer).items():
                rows[name].setdefault(layer, []).append(t)
    model._core, _pathc._core = real_core, _core
    med = {k: {layer: statistics.median(v) for layer, v in d.items()} for k, d in rows.items()}
    r = reduced.basis.size
    print(
        f"Demo cabin: {model.n_dofs} unknowns (P{model.order}), reduced basis of {r}, "
        f"{len(freqs)} frequencies, {len(meas.sensors)} microphones; "
        f"medians of {args.repeats}, ms per evaluation\n"
    )
    print("| layer | full order, ms | added | reduced, ms | added | reduced / full |")
    print("|---|---|---|---|---|---|")
    below = {"full": 0.0, "reduced": 0.0}
    for layer in ("core", "functional", "problem", "fit"):
        cells = []
        for name in ("full", "reduced"):
            t = med[name][layer]
            cells += [f"{1e3 * t:.2f}", f"{1e3 * (t - below[name]):+.2f}"]
            below[name] = t
        ratio = med["reduced"][layer] / med["full"][layer]
        print(f"| {layer} | {' | '.join(cells)} | {ratio:.2f} |")


if __name__ == "__main__":
    main()
