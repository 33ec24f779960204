"""Pressure fields as VTU files for ParaView.

The dofs of P2 elements are the nodes of VTK's quadratic triangles and
tetrahedra, in VTK's own order, so a field is written on the finite-element
mesh itself: ParaView interpolates it with the elements' shape functions.
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path

import numpy as np

from cre.fem.model import AcousticModel
from cre.fem.sources import as_load_case, load_distribution

_VTK_CELL = {(2, 1): "triangle", (2, 2): "triangle6", (3, 1): "tetra", (3, 2): "tetra10"}


def pressure_field(
    model: AcousticModel,
    frequency: float,
    excitation,
    admittance: Mapping | None = None,
    sound_speed: complex | None = None,
    openings=(),
) -> np.ndarray:
    """Nodal pressure (Pa for the sources as given) of one load case at one frequency.

    ``excitation`` is one load case (see :func:`cre.fem.sources.as_load_case`);
    ``openings`` the model's holes (:mod:`cre.admittance.openings`).
    """
    from cre.admittance.openings import opening_walls, point_openings

    case = as_load_case(excitation)
    omega = 2 * np.pi * frequency
    load = 1j * omega * model.fluid.density * load_distribution(model, [case])[0]
    walls = {p: v[0] for p, v in opening_walls(model, openings, [frequency]).items()}
    points, y = point_openings(model, openings, [frequency])
    return model.solve(
        frequency,
        load,
        {**walls, **(admittance or {})},
        sound_speed=sound_speed,
        points=points,
        point_admittance=y[0],
    )


def write_pressure_vtu(model: AcousticModel, path: str | Path, fields: Mapping[str, np.ndarray]):
    """Write nodal complex fields as real part, imaginary part, modulus and level.

    Parameters
    ----------
    model : AcousticModel
    path : str or Path
        The ``.vtu`` file.
    fields : mapping of str to ndarray, shape (n_dofs,)
        Complex nodal pressures; each is written as ``<name>_re``, ``<name>_im``,
        ``<name>_abs`` (Pa) and ``<name>_spl`` (dB re 20 µPa, of the modulus
        taken as an amplitude: 20 log10(|p|/√2 / 20e-6)).
    """
    import meshio

    pts = np.zeros((model.n_dofs, 3))
    pts[:, : model.dim] = model.dof_coordinates
    data = {}
    for name, p in fields.items():
        p = np.asarray(p, dtype=complex)
        if p.shape != (model.n_dofs,):
            raise ValueError(f"field {name!r} has shape {p.shape}; expected ({model.n_dofs},)")
        data[f"{name}_re"] = p.real
        data[f"{name}_im"] = p.imag
        data[f"{name}_abs"] = np.abs(p)
        data[f"{name}_spl"] = 20 * np.log10(np.maximum(np.abs(p) / np.sqrt(2), 1e-30) / 20e-6)
    cells = [(_VTK_CELL[(model.dim, model.order)], model._core.cells())]
    meshio.Mesh(pts, cells, point_data=data).write(Path(path), file_format="vtu")
    return Path(path)
