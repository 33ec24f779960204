"""The state of one ``cre demo`` run, passed from step to step (:mod:`cre.commands.demo`)."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from cre.fem.fluid import Fluid
from cre.fem.model import AcousticModel
from cre.io.measurements import Measurements
from cre.io.results import ResultsFolder

__all__ = ["DemoRun"]


@dataclass
class DemoRun:
    """The state of a demo run, passed from step to step.

    Attributes
    ----------
    folder : ResultsFolder
    quick : bool
    echo : callable
        Prints one line for the user.
    progress : bool or None
        Progress bars on (True), off (False), or when on a terminal (None).
    mesh_size : float
        Element size, m.
    freqs : ndarray
        Frequencies, Hz.
    model, sensors, sensor_names
        Set by :func:`build_cabin`: the model, positions (m), names.
    responses : dict of str to Measurements
        Model FRFs by configuration ("seat absorbing", "seat rigid").
    files : dict of str to Path
        What was written, by kind.
    """

    folder: ResultsFolder
    quick: bool = False
    echo: Callable[[str], None] = print
    progress: bool | None = None
    mesh_size: float = 0.2
    freqs: np.ndarray = field(default_factory=lambda: np.array([]))
    fluid: Fluid = field(default_factory=lambda: Fluid.air(20.0))
    model: AcousticModel | None = None
    sensors: np.ndarray | None = None
    sensor_names: tuple[str, ...] = ()
    responses: dict[str, Measurements] = field(default_factory=dict)
    files: dict[str, Path] = field(default_factory=dict)
    #: Replace the results of an earlier demo in the same folder.
    force: bool = False
