"""Shared helpers of the tests of cre update / report: a small example study and an
independent Python-API run to compare the command with."""

from __future__ import annotations

import hashlib
import json
from pathlib import Path

import numpy as np

from cre.cli import main
from cre.fem.model import AcousticModel
from cre.functional import CreFunctional
from cre.study import load_study
from cre.study._examples import write_example_study
from cre.update import OperatingPoint, Stage1Result, fit_stage2, stage1

#: What a UFF 58 round trip keeps of a double: all of it (cre writes binary 58b,
#: whose frequencies and values are IEEE doubles).
UFF_RTOL = 0.0


def small_study(folder: Path, freqs, models=None, mesh_size=0.15) -> Path:
    """The 2D example with a few updating frequencies (and other models if asked)."""
    study = write_example_study(folder, mesh_size=mesh_size, freqs=np.arange(40.0, 401, 10))
    listed = "[" + ", ".join(str(f) for f in freqs) + "]"
    for name in ("study.toml", "study_csv.toml"):
        path = folder / name
        text = path.read_text()
        text = text.replace(
            "frequencies = { start = 50, stop = 350, step = 25 }", f"frequencies = {listed}"
        )
        for old, new in (models or {}).items():
            text = text.replace(f'models = ["{old}"]', f"models = {json.dumps(new)}")
        path.write_text(text)
    return study


def numbers(update: dict) -> dict:
    """update.json without what may differ between runs of the same numbers
    (wall-clock times, where it ran, the file names of the folder)."""

    def strip(d):
        if isinstance(d, dict):
            return {k: strip(v) for k, v in d.items() if k not in ("seconds", "timing")}
        if isinstance(d, list):
            return [strip(v) for v in d]
        return d

    return strip(update)


def run_cli(capsys, *argv):
    code = main([str(a) for a in argv])
    out, err = capsys.readouterr()
    return code, out, err


def digest(folder: Path) -> dict:
    return {
        str(p.relative_to(folder)): hashlib.sha256(p.read_bytes()).hexdigest()
        for p in sorted(Path(folder).rglob("*"))
        if p.is_file()
    }


def api_update(study_path: Path, chain: int = 1) -> dict:
    """The update of a study written against the Python API alone (not cre.commands):
    stage 1 in chains from the nominal admittance, stage 2 for every listed model."""
    study = load_study(study_path)
    freqs = np.array(study.update.frequencies)
    data = study.read_measurements().at_frequencies(freqs)
    model = AcousticModel(study.mesh, order=study.order, fluid=study.fluid)
    # The example's materials have one patch each: one unknown per material.
    materials = {m.name: list(m.patches) for m in study.materials}
    functional = CreFunctional(
        model,
        data.positions_in(2),
        study.load_cases(),
        materials,
        sigma=data.sigma,
        r=study.update.r,
    )
    nominal = study.nominal_admittance()
    points = []
    for i in range(0, len(freqs), chain):
        block = freqs[i : i + chain]
        start = {m.name: complex(nominal[m.patches[0]](block[:1])[0]) for m in study.materials}
        points += stage1(functional, OperatingPoint(block, data.frf[i : i + chain], start)).points
    s1 = Stage1Result(points, list(materials))
    fits = {}
    for m in study.materials:
        fits[m.name] = {
            name: fit_stage2(
                s1,
                {m.name: m.model(name, m.patches[0])},
                fluid=study.fluid,
                start={m.name: dict(m.parameters)} if k == 0 else None,
                label=name,
            )
            for k, name in enumerate(m.models)
        }
    return {"stage1": s1, "fits": fits}
