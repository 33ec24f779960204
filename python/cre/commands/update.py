"""``cre update STUDY.toml``: the two-stage CRE update of a study's materials.

1. Stage 1 at every updating frequency, in chains (see
   :func:`cre.commands.executor.chains`), through the chosen executor, with a
   checkpoint per point so that ``--resume`` after a crash continues where
   the run stopped and ends with the same numbers as an uninterrupted run.
2. Stage 2: every model listed for each material fitted to its stage-1
   admittances (patches of one material with different thicknesses tied),
   ranked by AIC, with a comparison table and plot per material.
3. The forward check: model FRFs before (nominal) and after (best models) at
   the sensors, their accumulated error, and the CRE misfit at the updating
   frequencies.
"""

from __future__ import annotations

import hashlib
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from cre.commands.context import UpdateContext, build_context
from cre.commands.executor import chains, open_loops
from cre.commands.source_gains import source_gains
from cre.commands.stage1_records import point_from_record, point_record
from cre.commands.update_outputs import write_outputs
from cre.commands.update_reduced import reduced_update
from cre.diagnosis.basis_choice import choose
from cre.io.results import CHECKPOINTS, ResultsError, ResultsFolder, check_outside, hold
from cre.study import load_study
from cre.study.checks import check_study_passive
from cre.update import ModelFit, NotPassive, Stage1Point, Stage1Result, fit_stage2
from cre.util.limits import check_workload
from cre.util.progress import progress_bar

#: Checkpoint holding what the run was started with; ``--resume`` checks it.
RUN_KEY = "update-run"
STAGE1_PREFIX = "stage1-"


@dataclass
class UpdateOptions:
    """Options of ``cre update`` (see ``cre update --help``)."""

    output: str | Path | None = None
    force: bool = False
    resume: bool = False
    workers: int | None = None
    scheduler: str | None = None
    chain: int = 1
    progress: bool | None = None
    #: Both stages on a certified reduced basis (True), on the full order
    #: (False), or on whichever is estimated cheaper (None, see
    #: :mod:`cre.diagnosis.basis_choice`).
    reduced: bool | None = None


def fingerprint(ctx: UpdateContext, chain: int, reduced: bool = False) -> dict:
    """What decides the numbers of a run: the inputs' contents (SHA-256 per file), the
    start rule and whether it runs on a reduced basis."""
    inputs = {
        str(path): hashlib.sha256(Path(path).read_bytes()).hexdigest() for path in ctx.study.inputs
    }
    return {
        "inputs_sha256": inputs,
        "chain": chain,
        "frequencies_hz": [float(f) for f in ctx.freqs],
        "reduced_basis": reduced,
    }


def _differences(before: dict, now: dict) -> list[str]:
    """What differs between two fingerprints, in words (the input files by name)."""
    out = []
    for key, value in now.items():
        old = before.get(key)
        if old == value:
            continue
        if key == "inputs_sha256" and isinstance(old, dict):
            changed = [Path(p).name for p in value if old.get(p) != value[p]]
            changed += [Path(p).name for p in old if p not in value]
            out.append("contents of " + ", ".join(changed))
        elif key == "inputs_sha256":
            out.append("input files")
        elif key == "chain":
            out.append(f"--chain ({old} then, {value} now)")
        elif key == "reduced_basis":
            out.append("reduced basis" if value else "full order (it ran on a reduced basis)")
        else:
            out.append(key.replace("_", " ").replace(" hz", " (Hz)"))
    return out


def _checkpoints(
    folder: ResultsFolder, ctx: UpdateContext, chain: int, resume: bool, reduced: bool = False
) -> dict:
    """The stage-1 points saved by an earlier run (when resuming), after checking that
    they belong to the same inputs and start rule; records the run otherwise."""
    now = fingerprint(ctx, chain, reduced)
    if resume and folder.has_checkpoint(RUN_KEY):
        before = folder.load_checkpoints(RUN_KEY)[RUN_KEY]
        if before != now:
            raise ResultsError(
                f"cannot resume in {folder.final}: the earlier run had other "
                f"{' and '.join(_differences(before, now))}; use --force to start again"
            )
        wanted = {float(f) for f in ctx.freqs}
        points = []
        for key, d in folder.load_checkpoints(STAGE1_PREFIX).items():
            try:
                points.append(point_from_record(d))
            except (KeyError, TypeError, ValueError, AttributeError):
                raise ResultsError(
                    f"{folder.path / CHECKPOINTS / key}.json: damaged checkpoint (not a "
                    "stage-1 point); delete it to compute that frequency again, or use --force "
                    "to start again"
                ) from None
        return {p.frequency: p for p in points if p.frequency in wanted}
    if resume:
        raise ResultsError(
            f"cannot resume in {folder.final}: it holds no checkpoints of `cre update`; "
            "use --force to overwrite it or choose another folder with -o"
        )
    folder.save_checkpoint(RUN_KEY, now)
    return {}


def run_stage1(ctx, folder, loops, chain, done, progress=None) -> Stage1Result:
    """Stage 1 over the study's frequencies, one checkpoint per new point."""
    index = {float(f): i for i, f in enumerate(ctx.freqs)}
    with progress_bar(f"stage 1 ({loops.label})", len(ctx.freqs), progress) as advance:
        advance(len(done))

        def on_point(p: Stage1Point) -> None:
            key = f"{STAGE1_PREFIX}{index[p.frequency]:04d}-{p.frequency:g}Hz"
            folder.save_checkpoint(key, point_record(p))
            advance(1)

        points = loops.stage1(chains(ctx.freqs, chain), done, on_point)
    return Stage1Result([points[float(f)] for f in ctx.freqs], list(ctx.unknowns))


def run_stage2(
    ctx: UpdateContext, s1: Stage1Result, previous: dict[str, list[ModelFit]] | None = None
) -> dict[str, list[ModelFit]]:
    """Every listed model of every material fitted to stage 1, best (lowest AIC) first.

    With ``previous`` (fits to stage-1 values that have moved little since, as
    in a certified reduced update's rounds) each model is refitted from its
    previous values alone instead of searching from several starts.
    """
    out = {}
    for material in ctx.study.materials:
        names = [u.name for u in ctx.unknowns.values() if u.material == material.name]
        tie = [names] if len(names) > 1 else []
        before = {f.label: f for f in (previous or {}).get(material.name, [])}
        fits = []
        for i, model_name in enumerate(material.models):
            models = {u: material.model(model_name, ctx.unknowns[u].patches[0]) for u in names}
            kw = dict(tie=tie, fluid=ctx.study.fluid, label=model_name)
            if model_name in before:  # a model left out before stays out (not in before)
                fits.append(
                    fit_stage2(s1, models, start=before[model_name].values, n_starts=1, **kw)
                )
                continue
            # The study's nominal values belong to its first model only.
            start = {u: dict(material.parameters) for u in names} if i == 0 else None
            try:
                fits.append(fit_stage2(s1, models, start=start or None, **kw))
            except NotPassive as exc:
                note = f"{material.name}: {model_name} left out of the comparison: {exc}"
                if note not in ctx.notes:
                    ctx.notes.append(note)
        if not fits:
            raise ValueError(
                f"{ctx.study.path}: material {material.name!r}: none of its models "
                f"({', '.join(material.models)}) can be passive over the updating band; "
                "list a model that is (miki, jca, wilson)"
            )
        out[material.name] = sorted(fits, key=lambda f: f.aic)
    return out


def updated_admittance(ctx: UpdateContext, fits: dict[str, list[ModelFit]], freqs) -> dict:
    """Patch -> admittance (m/(Pa·s)) at ``freqs`` from each material's best model."""
    out = {}
    for u in ctx.unknowns.values():
        values = fits[u.material][0].admittance(np.asarray(freqs, dtype=float), u.name)
        for patch in u.patches:
            out[patch] = values
    return out


def nominal_admittance(ctx: UpdateContext, freqs) -> dict:
    """Patch -> nominal admittance at ``freqs`` (each material's first model)."""
    f = np.asarray(freqs, dtype=float)
    return {
        patch: np.asarray(fn(f), dtype=complex)
        for patch, fn in ctx.study.nominal_admittance().items()
    }


def cre_misfit(ctx: UpdateContext, admittance_at) -> list[dict]:
    """CRE ``e²`` and its noise floor at every updating frequency for an admittance
    (callable of frequency returning unknown -> value)."""
    rows = []
    for i, f in enumerate(ctx.freqs):
        res = ctx.functional.evaluate(f, ctx.measured.frf[i], admittance_at(f))
        rows.append(
            {
                "frequency": float(f),
                "e2": res.total,
                "noise_floor": float(res.noise_floor * res.e2.size),
            }
        )
    return rows


def forward_check(ctx: UpdateContext, loops, fits, progress=None, gains=None) -> dict:
    """Model FRFs before and after at the measured sensors over the updating band.

    ``gains`` (:class:`cre.commands.source_gains.SourceGains`): the references
    of unknown gain are compared through their smooth gains, before and after.
    """
    raw = ctx.raw
    band = (raw.freqs >= ctx.freqs.min() - 1e-9) & (raw.freqs <= ctx.freqs.max() + 1e-9)
    freqs = raw.freqs[band] if band.sum() >= 2 else ctx.freqs
    measured = raw.frf[band] if band.sum() >= 2 else ctx.measured.frf
    out = {"freqs": np.asarray(freqs, dtype=float), "measured": measured}
    for label, adm in (
        ("before", nominal_admittance(ctx, freqs)),
        ("after", updated_admittance(ctx, fits, freqs)),
    ):
        with progress_bar(f"forward check, {label}", len(freqs), progress) as advance:
            out[label] = loops.forward(
                out["freqs"],
                adm,
                ctx.functional.sensors,
                ctx.functional.sensor_names,
                advance=advance,
            )
            if gains is not None:
                out[label] = out[label] * gains.factors(ctx.study.references, freqs)[..., None]
    return out


def update(study_path: str | Path, options: UpdateOptions, echo=print) -> dict:
    """Run ``cre update``; returns the content of ``update.json``.

    The results folder is written as a whole (see :class:`cre.io.results.ResultsFolder`
    with ``staged``): the stage-1 checkpoints and the files go to a staging
    folder beside it, which replaces it when everything is written; a run
    killed before leaves the folder as it was and its checkpoints for
    ``--resume``.

    Raises
    ------
    StudyError, MeasurementError, ResultsError, ValueError
        For bad inputs, before anything is written.
    """
    if options.chain < 1:
        raise ValueError(f"--chain must be at least 1, got {options.chain}")
    if options.workers is not None and options.workers < 1:
        raise ValueError(f"--workers must be at least 1, got {options.workers}")
    # A second run into this folder is refused before any work (with -o, before the
    # study is even read).
    lock = hold(options.output) if options.output else None
    try:
        study = load_study(study_path)
        output = Path(options.output or study.output)
        check_outside(output, study.inputs)
        lock = lock or hold(output)
        return _update(study, output, options, echo)
    finally:
        if lock is not None:
            lock.release()


def _update(study, output: Path, options: UpdateOptions, echo) -> dict:
    ctx = build_context(study)
    band = ctx.raw.freqs[(ctx.raw.freqs >= ctx.freqs.min()) & (ctx.raw.freqs <= ctx.freqs.max())]
    check_study_passive(study, np.concatenate([ctx.freqs, band]))  # and the forward check's
    # On the full order or a reduced basis: the user's choice, else the cheaper by estimate.
    reduced, _ = choose(ctx.functional, ctx.freqs, "update", options.reduced)
    check_workload(ctx.model, len(ctx.freqs), kind="update", reduced=reduced, echo=echo)
    # The nominal models must be usable at every frequency before the folder is made.
    ctx.model.admittance_table(ctx.freqs, nominal_admittance(ctx, ctx.freqs))
    t0 = time.perf_counter()
    # The executor first: a scheduler that cannot be reached must leave nothing behind.
    with open_loops(study, ctx.model, options.workers, options.scheduler, ctx=ctx) as loops:
        folder = ResultsFolder(
            output, force=options.force, resume=options.resume, protected=study.inputs, staged=True
        )
        try:
            done = _checkpoints(folder, ctx, options.chain, options.resume, reduced)
            resuming = f"; resuming with {len(done)} point(s) done" if options.resume else ""
            basis_note = "on a certified reduced basis" if reduced else "on the full order"
            echo(
                f"cre update: {study.path.name}: {ctx.model.n_dofs} unknowns (P{study.order}), "
                f"{len(ctx.freqs)} frequencies {ctx.freqs[0]:g}-{ctx.freqs[-1]:g} Hz, "
                f"{len(ctx.unknowns)} stage-1 unknown(s), {ctx.functional.n_sensors} "
                f"sensors, {basis_note}, {loops.label}{resuming}"
            )
            reduced_info = None
            if reduced:
                s1, fits, reduced_info, fit_seconds = _reduced(ctx, options.chain, echo)
                t2 = time.perf_counter()
                t1 = t2 - fit_seconds
            else:
                s1 = run_stage1(ctx, folder, loops, options.chain, done, options.progress)
                t1 = time.perf_counter()
                fits = run_stage2(ctx, s1)
                t2 = time.perf_counter()
            notes = [*ctx.notes, *fit_notes(fits)]
            gains = source_gains(ctx, s1)
            try:
                check = forward_check(ctx, loops, fits, options.progress, gains)
            except ValueError as exc:
                # The stage-2 results stand on their own: write them, say what failed.
                check = None
                notes.append(f"the forward check could not be made: {exc}")
            label = loops.label
            misfit = {
                "nominal": cre_misfit(ctx, ctx.nominal_start),
                "updated": cre_misfit(ctx, lambda f: updated_at(ctx, fits, f)),
            }
            t3 = time.perf_counter()
            timing = {
                "executor": label,
                "stage1_seconds": t1 - t0,
                "stage2_seconds": t2 - t1,
                "forward_check_seconds": t3 - t2,
                "resumed_points": len(done),
            }
            summary, files = write_outputs(
                folder,
                ctx,
                s1,
                fits,
                check,
                misfit,
                options.chain,
                timing,
                reduced_info,
                notes,
                gains,
            )
        except BaseException as exc:
            # Interrupted: the staging folder keeps its checkpoints for --resume. An error
            # leaves nothing (once the input is fixed the run starts afresh anyway).
            folder.close(keep_staging=not isinstance(exc, Exception))
            raise
        folder.publish()
    for note in notes:
        echo(f"note: {note}")
    echo(f"wrote into {folder.final}/:")
    for kind, path in files.items():
        echo(f"  {kind}: {path.name}")
    return summary


def fit_notes(fits: dict[str, list[ModelFit]]) -> list[str]:
    """One note per stage-2 fit with parameters on a bound (see
    :attr:`cre.update.ModelFit.at_bounds`), for update.json, the console and the report."""
    notes = []
    for material, ranked in fits.items():
        for fit in ranked:
            notes += [f"{material}, {fit.label}: {b.describe()}" for b in fit.at_bounds]
    return notes


def _reduced(ctx: UpdateContext, chain: int, echo):
    """The reduced update (:func:`cre.commands.update_reduced.reduced_update`) and
    the seconds its stage-2 fits took."""
    spent = [0.0]

    def fit_all(s1, previous):
        t = time.perf_counter()
        out = run_stage2(ctx, s1, previous)
        spent[0] += time.perf_counter() - t
        return out

    s1, fits, info = reduced_update(ctx, chain, fit_all, echo=echo)
    return s1, fits, info, spent[0]


def updated_at(ctx: UpdateContext, fits, frequency: float) -> dict[str, complex]:
    """Unknown -> its material's best model's admittance at one frequency, m/(Pa·s)."""
    f = np.array([float(frequency)])
    return {
        u.name: complex(fits[u.material][0].admittance(f, u.name)[0]) for u in ctx.unknowns.values()
    }
