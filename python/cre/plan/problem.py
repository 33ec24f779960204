"""A study prepared for planning: its model at the nominal state, the points, the noise.

The points a plan works on are the kept microphones (always in the layout),
the candidate positions and the study's measured sensors (its current
layout, for comparison), in that order. Their pressures and sensitivities
come from a reduced basis of the study's band (every patch with its static
corrections, so that any wall can be a parameter) or from the full-order
model.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from cre.diagnosis.problem import ModelState, Problem
from cre.fem.model import AcousticModel
from cre.fem.sources import NEAR_SOURCE_DIAMETERS, point_sources
from cre.functional import CreFunctional
from cre.io.measurements import Measurements
from cre.plan.candidates import Positions, file_candidates, grid_candidates
from cre.plan.noise import NoiseModel, noise_model
from cre.plan.response import FullOrderResponse, ReducedResponse
from cre.reduced import ReducedCreFunctional, build_basis
from cre.study import Study, StudyError
from cre.study.unknowns import Unknown, unknowns_of

#: Memory the static corrections of the points may add to the reduced basis (one
#: real vector of the model's size each), bytes.
CORRECTION_BYTES = 256e6


@dataclass
class PlanProblem:
    """Everything a plan needs from a study.

    Attributes
    ----------
    study : Study
    model : AcousticModel
    unknowns : dict of str to Unknown
        The stage-1 unknowns (as ``cre update`` has them).
    freqs : ndarray
        The frequencies planned for, Hz.
    state : ModelState
        The nominal model at those frequencies.
    kept, candidates : Positions
        Microphones kept from an existing layout, and the positions to choose from.
    current : Positions or None
        The study's measured sensors.
    measured : Measurements or None
        The study's measurements at ``freqs``.
    noise : NoiseModel
    response : ReducedResponse or FullOrderResponse
        At :attr:`points`.
    functional : ReducedCreFunctional or None
        The reduced CRE whose basis the response uses.
    beta : float
        The CRE's ``β = r/(1 − r)``.
    notes : list of str
    """

    study: Study
    model: AcousticModel
    unknowns: dict[str, Unknown]
    freqs: np.ndarray
    state: ModelState
    kept: Positions
    candidates: Positions
    current: Positions | None
    measured: Measurements | None
    noise: NoiseModel
    response: object
    functional: object
    beta: float
    notes: list[str] = field(default_factory=list)

    @property
    def kept_index(self) -> np.ndarray:
        return np.arange(len(self.kept))

    @property
    def candidate_index(self) -> np.ndarray:
        return len(self.kept) + np.arange(len(self.candidates))

    @property
    def current_index(self) -> np.ndarray:
        start = len(self.kept) + len(self.candidates)
        return start + np.arange(len(self.current) if self.current is not None else 0)

    @property
    def points(self) -> np.ndarray:
        parts = [self.kept.points, self.candidates.points]
        if self.current is not None:
            parts.append(self.current.points)
        return np.vstack(parts)

    @property
    def rho_c(self) -> float:
        return float(self.model.fluid.impedance)

    @property
    def is_reduced(self) -> bool:
        return isinstance(self.response, ReducedResponse)

    def sigma(self, rms: np.ndarray) -> np.ndarray:
        """σ of every point: the declared one of kept and measured sensors, else the
        noise model's at the point's RMS level ``rms``."""
        out = self.noise.levels(rms)
        for index, positions in ((self.kept_index, self.kept), (self.current_index, self.current)):
            if positions is not None and positions.sigma is not None:
                out[index] = positions.sigma
        return out

    def diagnosis_problem(self):
        """The study's measurements as a :class:`cre.diagnosis.Problem` on the same
        model (and basis): what candidate effects are fitted to.

        Raises
        ------
        StudyError
            If the study has no measurements at every planned frequency.
        """
        m = self.measured
        if m is None or len(m.freqs) != len(self.freqs):
            raise StudyError(
                f"{self.study.path}: the candidates are fitted to the measurements, "
                "which must cover every planned frequency"
            )
        args = (
            self.model,
            m.positions_in(self.model.dim),
            self.study.load_cases(),
            {u.name: list(u.patches) for u in self.unknowns.values()},
        )
        kw = dict(sigma=m.sigma, r=self.beta / (1 + self.beta), sensor_names=m.sensors)
        if self.is_reduced:
            fx = ReducedCreFunctional(*args, basis=self.functional.basis, **kw)
        else:
            fx = CreFunctional(*args, **kw)
        return Problem(fx, self.freqs, m.frf, noise_known=m.sigma is not None)

    def nominal(self) -> dict[str, np.ndarray]:
        """The nominal admittance of every unknown at :attr:`freqs`, m/(Pa·s)."""
        names = self.model.patch_names
        return {
            u.name: self.state.admittance[:, names.index(u.patches[0])]
            for u in self.unknowns.values()
        }


def plan_problem(
    study: Study,
    keep: Positions | None = None,
    reduced: bool = True,
    model: AcousticModel | None = None,
) -> PlanProblem:
    """Prepare ``study`` for planning.

    Parameters
    ----------
    study : Study
    keep : Positions, optional
        Microphones that stay (``--keep``).
    reduced : bool
        Pressures and sensitivities on a reduced basis (needed for the CRE's
        model-error term at every candidate); else on the full order.
    model : AcousticModel, optional
        The study's model, if already built.

    Raises
    ------
    StudyError, CandidateError, NoiseModelError, MeasurementError
    """
    settings = study.plan
    if settings.frequencies is not None:
        freqs = np.array(settings.frequencies, dtype=float)
    elif study.update is not None:
        freqs = np.array(study.update.frequencies, dtype=float)
    else:
        raise StudyError(
            f"{study.path}: no frequencies to plan for: add [update] frequencies "
            "or [plan] frequencies"
        )
    if any(study.free_gains()):
        raise StudyError(
            f"{study.path}: cre plan does not handle sources of unknown gain "
            '(source = "uncalibrated") yet: plan with a calibrated source'
        )
    model = model or study.acoustic_model()
    dim = model.dim
    measured = None
    current = None
    if study.measurements is not None:
        raw = study.read_measurements()
        lo, hi = raw.freqs.min(), raw.freqs.max()
        inside = freqs[(freqs >= lo * (1 - 1e-9)) & (freqs <= hi * (1 + 1e-9))]
        if len(inside):
            measured = raw.at_frequencies(inside)
        current = Positions(
            tuple(raw.sensors),
            raw.positions_in(dim),
            raw.sigma,
            f"the measured sensors of {raw.source}",
        )
    notes: list[str] = []
    noise = noise_model(settings, measured, study.path)
    if settings.candidates is not None:
        candidates = file_candidates(
            study.mesh, settings.candidates, settings.length_unit, settings.exclude
        )
    else:
        candidates = grid_candidates(
            study.mesh, settings.spacing, settings.clearance, settings.exclude
        )
    candidates = _away_from_sources(model, study, candidates, notes)
    kept = keep if keep is not None else Positions((), np.zeros((0, dim)), None, "nothing kept")
    if len(kept):
        model.sensor_operator(kept.points, list(kept.names))  # outside the mesh: one line
    unknowns = unknowns_of(study)
    table = model.admittance_table(freqs, study.nominal_admittance())
    state = ModelState(
        table,
        np.full(len(freqs), complex(model.fluid.sound_speed)),
        np.ones((len(freqs), len(study.references)), dtype=complex),
    )
    r = study.update.r if study.update is not None else 0.5
    beta = r / (1 - r)
    points = np.vstack(
        [kept.points, candidates.points, *([current.points] if current is not None else [])]
    )
    functional = None
    if reduced:
        measured_points = np.vstack(
            [kept.points, *([current.points] if current is not None else [])]
        )
        sensors = measured_points if len(measured_points) else candidates.points[:1]
        basis = build_basis(model, (freqs.min(), freqs.max()), sensors=sensors)
        most = int(CORRECTION_BYTES // (8 * model.n_dofs))
        if len(points) <= most:
            # The CRE's model error S at a point is its adjoint field seen by the less
            # reliable walls; where S outweighs the noise, the information lives in
            # S's small eigenvalues, which modes alone miss (3× on e², measured on a
            # box): every point gets its static correction.
            basis.add_sensors(points)
        else:
            notes.append(
                f"{len(points)} points, more than the {most} whose static corrections fit "
                f"in {CORRECTION_BYTES / 1e6:.0f} MB: the candidates' model error S is "
                "approximate; give [plan] spacing a larger value for an exact one (the "
                "plan's intervals are computed again with its own)"
            )
        functional = ReducedCreFunctional(
            model,
            sensors,
            study.load_cases(),
            {u.name: list(u.patches) for u in unknowns.values()},
            r=r,
            basis=basis,
        )
        response = ReducedResponse(functional, points)
    else:
        response = FullOrderResponse(model, study.load_cases(), points)
    return PlanProblem(
        study,
        model,
        unknowns,
        freqs,
        state,
        kept,
        candidates,
        current,
        measured,
        noise,
        response,
        functional,
        beta,
        notes,
    )


def _away_from_sources(model, study, candidates: Positions, notes: list[str]) -> Positions:
    """The candidates farther than two elements from every point source (the model's
    pressure is not converged nearer; see :data:`cre.fem.sources.NEAR_SOURCE_DIAMETERS`)."""
    sources = point_sources(study.load_cases())
    if not sources:
        return candidates
    coords = model.dof_coordinates
    keep = np.ones(len(candidates), dtype=bool)
    for src in sources:
        x0 = np.asarray(src.position[: model.dim])
        row = model.sensor_operator(x0[None, :], [src.label], what="point source")
        dofs = coords[row.indices]
        size = float(np.max(np.linalg.norm(dofs[:, None] - dofs[None, :], axis=-1)))
        keep &= np.linalg.norm(candidates.points - x0, axis=1) >= NEAR_SOURCE_DIAMETERS * size
    if not keep.all():
        notes.append(
            f"{int((~keep).sum())} candidate position(s) within two elements of a "
            "point source left out (the model's pressure is not converged there)"
        )
    if not keep.any():
        raise StudyError(
            f"{study.path}: every candidate position is within two elements of a point source"
        )
    return candidates.subset(np.flatnonzero(keep))
