"""``cre plan STUDY.toml --microphones N``: where to put the next microphones.

Writes into a results folder:

- ``plan.csv``: the planned positions in the sensor format ``cre`` reads
  (``sensor,x,y,z,sigma``; σ is the noise model's at the position); with
  ``--keep``, the new ones only;
- ``intervals.csv``: for identification, the predicted 95 % interval of every
  stage-2 parameter and the median half-width of every stage-1 admittance
  with the plan, with the study's current layout and with the median of
  random layouts of the plan's size;
- ``separation.csv``: for discrimination, the predicted separation of every
  ordered pair of hypotheses (``H | O``: data of H, O fitted) in χ² units;
- ``plan.png``: the cavity with the candidate, current, kept and planned
  positions;
- ``plan.json``: all of it, with the timings.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from cre.io.results import ResultsFolder, check_outside, hold
from cre.plan.candidates import Positions, read_positions
from cre.plan.discrimination import plan_discrimination
from cre.plan.hypotheses import hypotheses_of
from cre.plan.identification import plan_identification
from cre.plan.picture import plan_figure
from cre.plan.problem import plan_problem
from cre.study import StudyError, load_study

#: Random layouts scored beside the plan.
N_RANDOM = 20


@dataclass(frozen=True)
class PlanOptions:
    """The options of ``cre plan``.

    Attributes
    ----------
    microphones : int or None
        New microphones (default ``[plan] microphones``).
    keep : Path or None
        An existing layout that stays (sensors.csv format).
    discriminate : str or None
        A ``diagnosis.json`` or named effects (``absorber:roof,panel:roof``).
    criterion : {"D", "A"}
    target : {"stage1", "stage2"}
        What the plan identifies: the stage-1 admittances at every frequency, or
        the parameters of each material's stage-2 model.
    model : str or None
        With ``stage2``: the model of the materials that list it (default: each
        material's first).
    output : Path or None
        Results folder (default: ``plan`` beside the study file).
    force : bool
    full_order : bool
        Sensitivities on the full-order model with the Fisher information
        (no reduced basis, no model-error term).
    n_random : int
    seed : int
    """

    microphones: int | None = None
    keep: Path | None = None
    discriminate: str | None = None
    criterion: str = "D"
    target: str = "stage1"
    model: str | None = None
    output: Path | None = None
    force: bool = False
    full_order: bool = False
    n_random: int = N_RANDOM
    seed: int = 0


def plan(study_path: str | Path, options: PlanOptions) -> Path:
    """Run ``cre plan``; returns the results folder.

    Raises
    ------
    ValueError
        Every error of the inputs, as one line (StudyError, CandidateError,
        NoiseModelError, HypothesisError, ResultsError are all ValueErrors).
    """
    study = load_study(study_path)
    n = options.microphones or study.plan.microphones
    if n is None:
        raise StudyError(
            f"{study.path}: how many microphones? give --microphones N or [plan] microphones = N"
        )
    output = Path(options.output) if options.output else study.path.parent / "plan"
    check_outside(output, study.inputs)
    lock = hold(output)  # a second run into this folder is refused before any work
    try:
        keep = None
        if options.keep is not None:
            keep = read_positions(options.keep, study.mesh.dim)
        elif options.discriminate and study.measurements is not None:
            # The next measurement decides: it adds to the data already taken.
            raw = study.read_measurements()
            keep = Positions(
                raw.sensors,
                raw.positions_in(study.mesh.dim),
                raw.sigma,
                f"the measured sensors of {raw.source}",
            )
        problem = plan_problem(study, keep, reduced=not options.full_order)
        free = len(problem.candidates)
        if n > free:
            raise StudyError(
                f"--microphones {n}: only {free} candidate positions "
                f"({problem.candidates.source}); use a smaller [plan] spacing or clearance"
            )
        information = "fisher" if options.full_order else "cre"
        print(
            f"cre plan: {study.path.name}: {problem.model.n_dofs} unknowns, "
            f"{len(problem.freqs)} frequencies, {free} candidate positions "
            f"({problem.candidates.source}), {problem.noise.describe()}"
        )
        for text in problem.notes:
            print(f"  note: {text}")
        if options.discriminate:
            result = _discriminate(problem, options, n, information)
        else:
            result = _identify(problem, options, n, information)
        with ResultsFolder(
            output, force=options.force, protected=study.inputs, staged=True
        ) as folder:
            files = _write(folder, problem, result)
    finally:
        lock.release()
    print(f"wrote into {folder.final}/:")
    for kind, path in files.items():
        print(f"  {kind}: {path.name}")
    return folder.final


@dataclass
class _Result:
    kind: str
    plan: object
    layout: Positions
    summary: dict
    tables: dict


def _identify(problem, options: PlanOptions, n: int, information: str) -> _Result:
    p = plan_identification(
        problem,
        n,
        criterion_kind=options.criterion,
        information=information,
        target=options.target,
        model=options.model,
        n_random=options.n_random,
        seed=options.seed,
    )
    layouts = [k for k in ("plan", "current", "random") if k in p.predictions]
    nominal = problem.nominal()
    header = ["parameter", "nominal"]
    for k in layouts:
        header += [f"{k}_low", f"{k}_high", f"{k}_relative_width"]
    rows = []
    first = p.predictions["plan"]
    for key, interval in first.stage2.items():
        row = [key, interval.value]
        for k in layouts:
            s = p.predictions[k].stage2[key]
            row += [s.ci95[0], s.ci95[1], s.relative_width]
        rows.append(row)
    for u in first.stage1_sigma:
        # Stage 1: the median over frequencies of the 95 % half-width of |ρc·a|.
        row = [
            f"{u}: |rho c a| (stage 1, median half-width)",
            float(np.median(np.abs(nominal[u]) * problem.rho_c)),
        ]
        for k in layouts:
            w = p.predictions[k].stage1_width(nominal, problem.rho_c)[u]
            row += [math.nan, math.nan, w]
        rows.append(row)
    sizes = {k: p.predictions[k].n_microphones for k in layouts}
    print(f"  {'parameter':<42}" + "".join(f"{f'{k} ({sizes[k]}) 95 %':>24}" for k in layouts))
    for row in rows:
        cells = []
        for i in range(len(layouts)):
            lo, hi, w = row[2 + 3 * i : 5 + 3 * i]
            cells.append(f"{_fmt(lo)}–{_fmt(hi)}" if math.isfinite(lo) else f"±{w:.3g}")
        print(f"  {row[0]:<42}" + "".join(f"{c:>24}" for c in cells))
    summary = {
        "kind": "identification",
        "criterion": p.criterion,
        "information": p.information,
        "target": p.target,
        "models": p.models,
        "greedy": p.selection.greedy,
        "exchanges": p.selection.exchanges,
        "agreement": p.agreement,
        "seconds": p.seconds,
        "intervals": {
            k: _prediction_dict(p.predictions[k], nominal, problem.rho_c) for k in p.predictions
        },
    }
    return _Result("identification", p, p.new, summary, {"intervals.csv": (header, rows)})


def _discriminate(problem, options: PlanOptions, n: int, information: str) -> _Result:
    hyps = hypotheses_of(problem, options.discriminate)
    p = plan_discrimination(
        problem, hyps, n, information=information, n_random=options.n_random, seed=options.seed
    )
    layouts = [k for k in ("kept", "plan", "random") if k in p.separation]
    pairs = [k for k in p.separation["plan"] if k != "minimum"]
    header = ["pair", *layouts, "plan_cre"]
    rows = [
        [k, *(p.separation[lay][k] for lay in layouts), p.cre_separation.get(k, math.nan)]
        for k in [*pairs, "minimum"]
    ]
    print("  separation (χ², data of H, O fitted):")
    print(f"  {'H | O':<44}" + "".join(f"{k:>12}" for k in header[1:]))
    for row in rows:
        print(f"  {row[0]:<44}" + "".join(f"{v:>12.3g}" for v in row[1:]))
    summary = {
        "kind": "discrimination",
        "hypotheses": {h.label: h.values for h in hyps},
        "information": p.information,
        "separation": p.separation,
        "cre_separation": p.cre_separation,
        "random_minimum": p.random,
        "seconds": p.seconds,
    }
    return _Result("discrimination", p, p.new, summary, {"separation.csv": (header, rows)})


def _prediction_dict(pred, nominal, rho_c) -> dict:
    return {
        "method": pred.method,
        "microphones": pred.n_microphones,
        "stage1_median_half_width": pred.stage1_width(nominal, rho_c),
        "stage2": {
            k: {"value": s.value, "ci95": list(s.ci95), "relative_width": s.relative_width}
            for k, s in pred.stage2.items()
        },
    }


def _write(folder, problem, result: _Result) -> dict[str, Path]:
    files = {}
    layout = result.layout
    rows = [
        [name, *(_xyz(p)), s]
        for name, p, s in zip(layout.names, layout.points, layout.sigma, strict=True)
    ]
    files["planned positions"] = folder.write_csv(
        "plan.csv", ["sensor", "x", "y", "z", "sigma"], rows
    )
    for name, (header, table) in result.tables.items():
        files[name.removesuffix(".csv")] = folder.write_csv(name, header, table)
    fig = plan_figure(
        problem.study.mesh,
        {
            "candidates": problem.candidates,
            "current": problem.current,
            "kept": problem.kept,
            "plan": layout,
        },
        title=f"{problem.study.path.name}: {len(layout)} planned microphones ({result.kind})",
    )
    files["picture"] = folder.save_figure("plan.png", fig, dpi=110)
    summary = {
        "study": problem.study.path,
        "frequencies_hz": problem.freqs,
        "candidates": problem.candidates.source,
        "n_candidates": len(problem.candidates),
        "noise": problem.noise.describe(),
        "kept": list(problem.kept.names),
        "plan": {name: _xyz(p) for name, p in zip(layout.names, layout.points, strict=True)},
        "notes": problem.notes,
        **result.summary,
        "files": {k: p.name for k, p in files.items()},
    }
    files["summary"] = folder.write_json("plan.json", summary)
    return files


def _xyz(p) -> list[float]:
    out = [float(x) for x in p]
    return out + [0.0] * (3 - len(out))


def _fmt(v: float) -> str:
    return f"{v:.3g}"
