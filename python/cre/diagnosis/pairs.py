"""Two effects at once: an absorber on the ceiling *and* warm air.

One effect fitted alone to data that miss two is biased by the other, and a
wrong single effect may remove most of the error (theory §6). When no single
candidate brings the misfit down to the noise, :func:`second_round` takes each
of the best (significant) ones, screens and fits the candidates again on top of
it, and fits the best pair together (:class:`Combined`), which is ranked with
the single effects by the same information criterion.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from cre.diagnosis.effects import BulkDamping, Effect, SoundSpeed, SourceGain, StateDerivative
from cre.diagnosis.fitting import fit_effect
from cre.diagnosis.joint import WithMaterials
from cre.diagnosis.position import screen_sensors
from cre.diagnosis.screening import screen_smooth
from cre.diagnosis.tasks import FitTask, run_tasks
from cre.diagnosis.walls import Absorber, Panel, SmoothWall, wall_candidates

#: Effects that multiply the state (the air, the source strength): applied last.
_MULTIPLIERS = (SoundSpeed, BulkDamping, SourceGain)


def _multiplies(effect: Effect) -> bool:
    return isinstance(getattr(effect, "effect", effect), _MULTIPLIERS)


class Combined(Effect):
    """Two effects applied in turn, their parameters side by side.

    Effects that set part of the state (a wall law, a material's model, a
    sensor's position) come first and those that scale it (the air's
    temperature and losses, a source's gain) second; then the first effect's
    derivatives pass through the second as the ratio of the field after and
    before it (a setter on another patch leaves the ratio 1, a scaling its
    factor), which is exact for every pair of the catalogue.
    """

    def __init__(self, first: Effect, second: Effect):
        if _multiplies(first) and not _multiplies(second):
            first, second = second, first
        self.first, self.second = first, second
        self.kind = f"{first.kind}+{second.kind}"
        self.target = "+".join(t for t in (first.target, second.target) if t) or None
        taken = {p.name for p in first.parameters}
        # A name both have (two absorbers' flow resistivity) is the second's with its target.
        self.parameters = tuple(first.parameters) + tuple(
            replace(p, name=f"{second.target}.{p.name}") if p.name in taken else p
            for p in second.parameters
        )

    @property
    def label(self) -> str:
        return f"{self.first.label} + {self.second.label}"

    @property
    def n_counted(self) -> int:
        return self.first.n_counted + self.second.n_counted

    @property
    def parts(self) -> tuple[Effect, Effect]:
        return (self.first, self.second)

    def split(self, values: dict[str, float]) -> tuple[dict, dict]:
        """Each effect's values under its own parameter names."""
        x = [values[p.name] for p in self.parameters]
        k = self.first.n_params
        return self.first.values(x[:k]), self.second.values(x[k:])

    def join(self, first: dict[str, float], second: dict[str, float]) -> np.ndarray:
        """The parameter vector of each effect's values."""
        return np.concatenate([self.first.vector(first), self.second.vector(second)])

    def applicable(self, problem, state):
        return self.first.applicable(problem, state) and self.second.applicable(problem, state)

    def apply(self, problem, state, x):
        x = np.asarray(x, dtype=float)
        k1 = self.first.n_params
        s1, d1 = self.first.apply(problem, state, x[:k1])
        s2, d2 = self.second.apply(problem, s1, x[k1:])
        k = self.n_params
        out = StateDerivative()
        for name in ("admittance", "sound_speed", "load_gain", "sensor_offset", "source_offset"):
            a, b = getattr(d1, name), getattr(d2, name)
            if a is None and b is None:
                continue
            shape = (a if a is not None else b).shape[:-1]
            dtype = complex if name in ("admittance", "sound_speed", "load_gain") else float
            both = np.zeros(shape + (k,), dtype=dtype)
            if a is not None:
                before, after = getattr(s1, name), getattr(s2, name)
                if name in ("admittance", "sound_speed", "load_gain"):
                    ratio = np.divide(
                        after, before, out=np.ones_like(after, dtype=complex), where=before != 0
                    )
                    a = a * ratio[..., None]
                both[..., :k1] = a
            if b is not None:
                both[..., k1:] = b
            setattr(out, name, both)
        return s2, out

    def starts(self, problem, state):
        return [
            np.concatenate([a, b])
            for a in self.first.starts(problem, state)[:1]
            for b in self.second.starts(problem, state)[:1]
        ]

    def relative_size(self, problem, state, values, resolution):
        return min(self.part_sizes(problem, state, values, resolution))

    def part_sizes(self, problem, state, values, resolution) -> tuple[float, float]:
        """Each part's size in units of its resolution (``relative_size`` is the smaller)."""
        a, b = self.split(values)
        return (
            self.first.relative_size(problem, state, a, resolution),
            self.second.relative_size(problem, state, b, resolution),
        )

    def describe(self, values):
        a, b = self.split(values)
        return f"{self.first.describe(a)} and {self.second.describe(b)}"

    def how_to_add(self, values):
        a, b = self.split(values)
        return self.first.how_to_add(a) + "\n" + self.second.how_to_add(b)

    def study_edits(self, values):
        a, b = self.split(values)
        return list(self.first.study_edits(a)) + list(self.second.study_edits(b))

    def api_call(self, values):
        a, b = self.split(values)
        return self.first.api_call(a) + "; " + self.second.api_call(b)


def significant_part(problem, state, candidate, resolution):
    """The part that matters of a pair whose other part is negligible, with its
    values; else None.

    Such a pair explains the data no better, for any purpose, than its part that
    matters alone: the other part's fitted size is below what anyone could act
    on (a fraction of a kelvin, say, absorbing the truth's own dispersion)."""
    inner = getattr(candidate.effect, "effect", candidate.effect)
    if not isinstance(inner, Combined):
        return None
    values = inner.split(candidate.own_values)
    sizes = inner.part_sizes(problem, state, candidate.own_values, resolution)
    matters = [
        (part, v) for part, v, size in zip(inner.parts, values, sizes, strict=True) if size >= 1.0
    ]
    return matters[0] if len(matters) == 1 else None


def _with_materials(effect: Effect, x: np.ndarray, joint, fitted: dict[str, float]):
    """``effect`` and its start ``x``, with the materials re-fitted beside it when
    ``joint`` is given, starting from their values in ``fitted`` (a fit's values)."""
    if joint is None:
        return effect, x
    joined = WithMaterials(effect, *joint)
    mats = [fitted.get(p.name, p.default) for p in joined.parameters[len(x) :]]
    return joined, np.concatenate([x, mats])


def parts_alone(problem, state, candidates, joint, runner, resolution, n_leading: int = 3):
    """Fits of the part that matters of each leading pair whose other part is
    negligible, where that part was not fitted alone (a pair of the scans of
    temperature and wall, say, on a wall the first round did not reach).

    Each starts from the pair's values of that part (and of the materials, with
    ``joint``), so that the answer can be the part alone
    (:func:`cre.diagnosis.suggest.explain`)."""
    labels = {c.effect.label for c in candidates}
    tasks = []
    for c in candidates[:n_leading]:
        found = significant_part(problem, state, c, resolution)
        if found is None or found[0].label in labels:
            continue
        part, values = found
        effect, x = _with_materials(part, part.vector(values), joint, c.fit.values)
        tasks.append(FitTask(effect, starts=[x], max_iterations=60))
        labels.add(part.label)
    return run_tasks(runner, problem, state, tasks) if tasks else []


def temperature_with_wall(problem, state, patch: str, grid=None, iterations: int = 8):
    """The air's temperature change that best fits together with a wall law on ``patch``.

    With an absorber missing, ``e²`` against the temperature alone has its
    minimum far from the true change (measured: +4 K for +14 K with a missing
    ceiling absorber), because the model's undamped resonances dominate. So at
    each temperature of the scan a smooth wall law (as in the screening) is
    fitted on ``patch``, warm-started from the neighbouring temperature; returns
    the temperature changes of the two deepest minima of that profile, K.
    """
    air = SoundSpeed()
    p = air.parameters[0]
    grid = np.arange(p.lower, p.upper + 1e-9, 2 * air.SCAN_STEP) if grid is None else grid
    f_c = float(np.sqrt(problem.freqs.min() * problem.freqs.max()))
    wall = SmoothWall([patch], f_c)
    x = wall.default()
    totals = []
    for t in grid:
        warm, _ = air.apply(problem, state, np.array([t]))
        fit = fit_effect(
            problem, warm, wall, starts=[x], max_iterations=iterations, uncertainty=False
        )
        x = wall.vector(fit.values)
        totals.append(fit.total)
    totals = np.array(totals)
    n = len(totals)
    minima = [
        i
        for i in range(n)
        if (i == 0 or totals[i] <= totals[i - 1]) and (i == n - 1 or totals[i] <= totals[i + 1])
    ]
    minima.sort(key=lambda i: totals[i])
    return [float(grid[i]) for i in minima[:2]]


def pair_scans(problem, state, walls, joint, runner, n_walls: int = 1) -> list:
    """Fits of an absorber or a panel on the walls that explain most, together with
    the air's temperature, started from :func:`temperature_with_wall`."""
    at = state
    if joint is not None and joint[2] is not None:
        # The scan with the nominal materials: an update without the effects may have
        # taken them far (a carpet's flow resistivity to absorb warm air).
        at = WithMaterials(SoundSpeed(), *joint)._nominal_state(problem, state)
    tasks = []
    for screen in walls[:n_walls]:
        patch = screen.name
        for dt in temperature_with_wall(problem, at, patch)[:1]:
            warm, _ = SoundSpeed().apply(problem, at, np.array([dt]))
            for law in (Absorber(patch), Panel(patch)):
                if not law.applicable(problem, state):
                    continue
                pair = Combined(law, SoundSpeed())
                x = np.concatenate([law.starts(problem, warm)[0], [dt]])
                effect = pair
                if joint is not None:
                    effect = WithMaterials(pair, *joint)
                    mats = joint[2] if joint[2] is not None else joint[1]
                    x = np.concatenate([x, *mats])
                tasks.append(FitTask(effect, starts=[x], max_iterations=60))
    return run_tasks(runner, problem, state, tasks) if tasks else []


def second_round(
    problem,
    state,
    candidates,
    joint,
    runner,
    min_evidence: float,
    n_targets: int = 2,
    n_first: int = 1,
    walls=(),
) -> list:
    """Pairs of effects, when no single candidate brings the misfit to the noise.

    For each of the ``n_first`` best candidates that matter (strong evidence,
    not negligible), the walls are screened again and the candidates fitted
    again on top of it (the materials held as that fit left them); the best
    second effect and the first are then fitted together, with the materials
    if ``joint`` (``(materials, current, nominal)``) is given, from where the
    two fits left them. Returns the fits of the pairs.
    """
    if not candidates or candidates[0].normalized < 2.0:
        return []
    firsts = [
        c
        for c in candidates
        if c.evidence > min_evidence and not c.negligible and c.normalized >= 2.0
    ][:n_first]
    out = []
    for c in firsts:
        inner = getattr(c.effect, "effect", c.effect)
        if isinstance(inner, Combined):
            continue
        s1 = c.fit.state
        b1 = problem.evaluate(s1)
        driven = problem.driven_patches()
        rigid = [
            p
            for m, p in enumerate(problem.patch_names)
            if np.all(s1.admittance[:, m] == 0) and p not in driven
        ]
        seeds: dict = {}
        walls = sorted(
            screen_smooth(problem, s1, b1, rigid, max_iterations=15, fits=runner, seeds=seeds),
            key=lambda s: -s.predicted_drop,
        )
        seconds = wall_candidates(problem, [s.name for s in walls[:n_targets]])
        seconds += [
            e
            for e in (SoundSpeed(), BulkDamping(), SourceGain(problem.functional.n_loads))
            if not isinstance(inner, type(e))
        ]
        if inner.kind != "sensor_position":
            moved = sorted(screen_sensors(problem, s1, b1), key=lambda t: -t[0].predicted_drop)
            seconds += [e for _, e in moved[:1]]
        seconds = [e for e in seconds if e.applicable(problem, s1)]
        if not seconds:
            continue
        fits = run_tasks(
            runner, problem, s1, [FitTask(e, seeds=seeds, max_iterations=40) for e in seconds]
        )
        second = min(fits, key=lambda f: f.total)
        if second.total >= 0.999 * b1.total:
            continue
        pair = Combined(inner, second.effect)
        own = c.own_values
        x = pair.join(own, second.values) if pair.first is inner else pair.join(second.values, own)
        effect, x = _with_materials(pair, x, joint, c.fit.values)
        out += run_tasks(runner, problem, state, [FitTask(effect, starts=[x], max_iterations=60)])
    rigid = [
        w
        for w in walls
        if np.all(state.admittance[:, problem.patch_names.index(w.name)] == 0)
        and w.name not in problem.driven_patches()
    ]
    out += pair_scans(problem, state, rigid, joint, runner)
    return out
