"""What an update needs from a study, built the same way in every process.

Its unknowns are the study's stage-1 unknowns (:mod:`cre.study.unknowns`).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from cre.fem.model import AcousticModel
from cre.functional import CreFunctional
from cre.io.measurements import MeasurementError, Measurements
from cre.study import Study, StudyError, load_study
from cre.study.unknowns import Unknown, unknowns_of


@dataclass
class UpdateContext:
    """A study prepared for updating: model, CRE functional and measured data.

    Attributes
    ----------
    study : Study
    model : AcousticModel
    functional : CreFunctional
        Its materials are the stage-1 unknowns.
    freqs : ndarray
        The study's updating frequencies, Hz.
    measured : Measurements
        The measured FRFs at those frequencies (interpolated if needed, with a note).
    raw : Measurements
        The measured FRFs on their own grid.
    unknowns : dict of str to Unknown
    notes : list of str
        What the run found worth telling (a model left out of a comparison).
    """

    study: Study
    model: AcousticModel
    functional: CreFunctional
    freqs: np.ndarray
    measured: Measurements
    raw: Measurements
    unknowns: dict[str, Unknown]
    notes: list[str] = field(default_factory=list)

    def nominal_start(self, frequency: float) -> dict[str, complex]:
        """Admittance of each unknown (m/(Pa·s)) from each material's first model and
        nominal parameters at ``frequency`` (Hz): the stage-1 starting point."""
        nominal = self.study.nominal_admittance()
        f = np.array([float(frequency)])
        return {u.name: complex(nominal[u.patches[0]](f)[0]) for u in self.unknowns.values()}

    def index(self, freqs) -> np.ndarray:
        """Positions of ``freqs`` (exact values) in :attr:`freqs`."""
        where = {float(f): i for i, f in enumerate(self.freqs)}
        return np.array([where[float(f)] for f in freqs], dtype=int)


def build_context(study: Study | str | Path, model: AcousticModel | None = None) -> UpdateContext:
    """Read the study's data and build the model (unless given) and the CRE functional.

    Raises
    ------
    StudyError, MeasurementError
        If the study has no materials, no ``[update]`` section or no
        measurements, or the data do not fit the model.
    """
    study = study if isinstance(study, Study) else load_study(study)
    if study.update is None:
        raise StudyError(f"{study.path}: no [update] section (updating frequencies and r)")
    if not study.materials:
        raise StudyError(f"{study.path}: no [[material]] to update")
    freqs = np.array(study.update.frequencies, dtype=float)
    raw = study.read_measurements()
    measured = raw.at_frequencies(freqs)
    if model is None:
        model = study.acoustic_model()
    unknowns = unknowns_of(study)
    functional = CreFunctional(
        model,
        measured.positions_in(study.mesh.dim),
        study.load_cases(),
        {u.name: list(u.patches) for u in unknowns.values()},
        sigma=measured.sigma,
        r=study.update.r,
        sensor_names=measured.sensors,
        free_gain=study.free_gains(),
        openings=study.openings,
    )
    check_data(raw, functional.weights, silent=False)  # every value of the file
    check_data(measured, functional.weights)
    return UpdateContext(study, model, functional, freqs, measured, raw, unknowns)


def check_data(measured: Measurements, weights: np.ndarray, silent: bool = True) -> None:
    """Refuse measurements the CRE cannot use, naming the file, sensor and frequency.

    - every FRF zero at a frequency (with ``silent``): the driven cavity is
      silent, which no model can match (a file of zeros, or the wrong reference);
    - values so large that their weighted squares overflow a double: the
      misfit would be infinite.

    Raises
    ------
    MeasurementError
    """
    h = np.asarray(measured.frf)
    with np.errstate(over="ignore", invalid="ignore"):
        energy = np.sum(np.asarray(weights) * np.abs(h) ** 2, axis=(1, 2))
    bad = ~np.isfinite(energy)
    if bad.any():
        i = int(np.flatnonzero(bad)[0])
        j, k = np.unravel_index(int(np.nanargmax(np.abs(h[i]))), h[i].shape)
        raise MeasurementError(
            f"{measured.source}: the FRF of sensor {measured.sensors[k]!r}, reference "
            f"{measured.references[j]!r} at {measured.freqs[i]:g} Hz is {h[i, j, k]:.4g} "
            "Pa·s/m, too large to compute with (its square overflows); check the file's units"
        )
    zero = energy == 0
    if silent and zero.any():
        f = measured.freqs[zero]
        where = f"{f[0]:g} Hz" if len(f) == 1 else f"{len(f)} frequencies ({f[0]:g}-{f[-1]:g} Hz)"
        raise MeasurementError(
            f"{measured.source}: every measured FRF is zero at {where}; a driven cavity is "
            "never silent: check the file and the excitation's reference"
        )
