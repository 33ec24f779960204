"""The cabin study shared by the reduced-order benchmarks: three materials
(the seat on two patches), the dashboard as source, synthetic measurements
with 2 % noise and a start 20 % off the truth."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from cre.fem.forward import frequency_response
from cre.fem.geometry import cabin_3d, cabin_3d_microphones
from cre.fem.model import AcousticModel

RHO_C = 1.204 * 343.2
MATERIALS = {"roof": ["roof"], "floor": ["floor"], "seat": ["seat_cushion", "seat_backrest"]}
TRUTH = {
    "roof": 1 / (RHO_C * (4 - 3j)),
    "floor": 1 / (RHO_C * (3 + 1j)),
    "seat": 1 / (RHO_C * (1.5 - 0.5j)),
}
EXCITATION = {"dashboard": 1.0}


@dataclass
class CabinStudy:
    model: AcousticModel
    mics: np.ndarray
    freqs: np.ndarray
    measured: np.ndarray
    start: dict


def cabin_study(
    mesh_size: float, band: tuple[float, float], n_freqs: int, n_mics: int
) -> CabinStudy:
    """The P2 cabin of element size ``mesh_size`` (m) and its measurements over ``band`` (Hz)."""
    model = AcousticModel(cabin_3d(mesh_size), order=2)
    mics = cabin_3d_microphones(n_mics, seed=1)
    freqs = np.linspace(band[0], band[1], n_freqs)
    adm = {p: TRUTH[m] for m, ps in MATERIALS.items() for p in ps}
    clean = frequency_response(model, freqs, mics, EXCITATION, adm).values
    rng = np.random.default_rng(0)
    meas = clean + 0.02 * np.sqrt(np.mean(np.abs(clean) ** 2)) * rng.standard_normal(clean.shape)
    start = {k: v * (1.2 - 0.1j) for k, v in TRUTH.items()}
    return CabinStudy(model, mics, freqs, meas, start)
