"""A reduced basis without its vectors: what a worker process needs to evaluate.

A reduced CRE evaluation touches only the projected operators (``r × r``),
the projected loads and the sensor rows ``Π V``; the vectors ``V`` (N × r,
130 MB at 60k unknowns and r = 270) are needed only for fields and error
densities. A :class:`ProjectedBasis` carries the former, so that candidate
fits can be sent to other processes or machines cheaply (a few MB) and give
the same numbers there, bit for bit, as in the process that built the basis.
"""

from __future__ import annotations

import uuid
from collections.abc import Sequence

import numpy as np

from cre.fem.model import AcousticModel
from cre.reduced.basis import ReducedBasis


class ProjectedBasis:
    """The projected operators of a :class:`ReducedBasis`, frozen, for given sensors.

    Stands in for the basis in :class:`cre.reduced.ReducedCreFunctional` once
    attached to a model (:meth:`attach`); it cannot grow and has no fields.

    Parameters
    ----------
    basis : ReducedBasis
    sensors : array_like, shape (n_points, dim)
        Positions (m) whose rows ``N(x) V`` are kept: the microphones and the
        point sources of the functionals that will use it.
    """

    def __init__(self, basis: ReducedBasis, sensors: np.ndarray):
        self.token = uuid.uuid4().hex
        self.n_dofs = basis.model.n_dofs
        self.band = basis.band
        self.patches = list(basis.patches)
        self.stiffness_r = basis.stiffness_r.copy()
        self.mass_r = basis.mass_r.copy()
        self.boundary_mass_r = {p: m.copy() for p, m in basis.boundary_mass_r.items()}
        self.boundary_load_r = {p: b.copy() for p, b in basis.boundary_load_r.items()}
        self.sensor_points = np.atleast_2d(np.asarray(sensors, dtype=float)).copy()
        self._sensor_rows = basis.sensor_operator_r(self.sensor_points)
        self.model: AcousticModel | None = None

    @property
    def size(self) -> int:
        """Number of columns ``r`` of the basis it came from."""
        return self.stiffness_r.shape[0]

    def __getstate__(self) -> dict:
        state = dict(self.__dict__)
        state["model"] = None  # the receiving process attaches its own
        return state

    def attach(self, model: AcousticModel) -> ProjectedBasis:
        """Bind to the receiving process's copy of the model; returns self.

        Raises
        ------
        ValueError
            If the model does not have the basis' number of unknowns or patches.
        """
        if model.n_dofs != self.n_dofs or set(model.patch_names) != set(self.boundary_mass_r):
            ours, theirs = sorted(self.boundary_mass_r), sorted(model.patch_names)
            raise ValueError(
                f"the projected basis belongs to a model with {self.n_dofs} unknowns and patches "
                f"{ours}, not {model.n_dofs} and {theirs}"
            )
        self.model = model
        return self

    def add_patches(self, patches: Sequence[str], **_) -> None:
        """Check that ``patches`` have their static corrections (it cannot add any)."""
        missing = [p for p in patches if p not in self.patches]
        if missing:
            raise ValueError(f"the projected basis has no static corrections for {missing}")

    def add_sensors(self, points: np.ndarray) -> None:
        """Check that ``points`` are the sensors it was made for (it cannot add any)."""
        self._rows_of(points)

    def covers_sensors(self, points: np.ndarray) -> bool:
        """Whether ``points`` are all among the positions it was made for."""
        known = {tuple(p) for p in self.sensor_points}
        return all(tuple(p) in known for p in np.atleast_2d(np.asarray(points, dtype=float)))

    def sensor_operator_r(self, points: np.ndarray) -> np.ndarray:
        """``Π_r = Π V`` (n_sensors × r) for the sensors it was made for."""
        return self._rows_of(points).copy()

    def _rows_of(self, points: np.ndarray) -> np.ndarray:
        pts = np.atleast_2d(np.asarray(points, dtype=float))
        index = {tuple(p): i for i, p in enumerate(self.sensor_points)}
        try:
            picks = [index[tuple(p)] for p in pts]
        except KeyError as err:
            raise ValueError(
                f"the projected basis was made for other positions (not {err.args[0]})"
            ) from None
        return self._sensor_rows[picks]

    @property
    def vectors(self) -> np.ndarray:
        raise ValueError(
            "a projected basis has no vectors: fields and error densities are computed where "
            "the reduced basis was built"
        )
