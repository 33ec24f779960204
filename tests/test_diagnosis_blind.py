"""Blind cases, run as a user would: ``cre update``, then ``cre diagnose`` into its folder.

The data come from the independent scikit-fem truth (:mod:`truth_cases`) on the
ten-wall box, with one hidden effect the study does not know about (or none,
for the controls); the study declares only the carpet, with a nominal flow
resistivity the update has to correct. The diagnosis must name the hidden
effect, on the right target, leave a misfit within 2 × the noise floor once it
is added, rank the hidden wall first on its map, and find nothing worth adding
in the controls at three noise levels.
"""

import json
import warnings

import numpy as np
import pytest
from helpers.truth_cases import (
    MESH_SIZE,
    SENSORS,
    SOURCE,
    Truth,
    measure,
    with_walls,
    write_study,
)

from cre.cli import main


def _moved(sensors, index, offset):
    out = np.array(sensors, dtype=float)
    out[index] += offset
    return tuple(map(tuple, out))


_PANEL_MASS, _PANEL_F0 = 3.0, 150.0
#: name -> (truth, the effect kind, its target, the wall a map should rank first).
CASES = {
    "absorber": (
        with_walls(
            Truth(), ("y1_back", "miki", (("flow_resistivity", 8000.0), ("thickness", 0.04)))
        ),
        "absorber",
        "y1_back",
        "y1_back",
    ),
    "panel": (
        with_walls(
            Truth(),
            (
                "x1",
                "panel",
                (
                    ("mass", _PANEL_MASS),
                    ("resistance", 150.0),
                    ("stiffness", _PANEL_MASS * (2 * np.pi * _PANEL_F0) ** 2),
                ),
            ),
        ),
        "panel",
        "x1",
        "x1",
    ),
    "warm_air": (Truth(temperature=34.0), "sound_speed", None, None),
    "bulk_damping": (Truth(loss_factor=0.04), "bulk_damping", None, None),
    "source_gain": (Truth(gain=0.85 * np.exp(1j * np.deg2rad(12.0))), "source_gain", None, None),
    "carpet_on_air_gap": (
        Truth(
            carpet=(
                "miki-air-gap",
                (("flow_resistivity", 16000.0), ("thickness", 0.03), ("air_gap_thickness", 0.04)),
            )
        ),
        "admittance_model",
        "carpet",
        None,
    ),
    "microphone_moved": (
        Truth(sensors=_moved(SENSORS, 2, (0.03, -0.04, 0.0))),
        "sensor_position",
        "m3",
        None,
    ),
    "source_moved": (
        Truth(source=(SOURCE[0] + 0.03, SOURCE[1] + 0.04, SOURCE[2])),
        "source_position",
        "source 1",
        None,
    ),
}


def run(*argv):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        code = main([str(a) for a in argv])
    assert code == 0


def update_then_diagnose(folder, truth, noise=0.02, seed=0, mesh_size=MESH_SIZE):
    """``cre update`` and ``cre diagnose`` into the same folder; diagnosis.json."""
    study = write_study(folder, measure(truth, noise, seed), mesh_size=mesh_size)
    out = folder / "results"
    run("update", study.path, "-o", out)
    run("diagnose", study.path, "-o", out)
    return json.loads((out / "diagnosis.json").read_text())


def summary(name, data) -> str:
    index = data["suggested"] if data["suggested"] is not None else 0
    best = data["candidates"][index] if data["candidates"] else None
    head = best["label"] if data["answer"]["found"] else "nothing worth adding"
    after = best["misfit_after"] if best else data["misfit"]["normalized"]
    checks = data["check_rounds"]
    agree = f"; check {100 * checks[-1]['worst']:.2g}% in {len(checks)}" if checks else ""
    return (
        f"{name}: {head}; misfit {data['misfit']['normalized']:.3g} -> {after:.3g} x floor; "
        f"map first {data['localization'][0]['patch']}{agree}"
    )


#: The hidden values the fit must recover, each within its 95 % interval.
EXPECTED = {
    "absorber": {"flow_resistivity": 8000.0, "thickness": 0.04},
    "panel": {
        "mass": _PANEL_MASS,
        "resistance": 150.0,
        "stiffness": _PANEL_MASS * (2 * np.pi * _PANEL_F0) ** 2,
    },
    "bulk_damping": {"loss_factor": 0.04},
    "source_gain": {"magnitude": 0.85, "phase": 12.0},
    "carpet_on_air_gap": {"flow_resistivity": 16000.0},
    "microphone_moved": {"dx": 0.03, "dy": -0.04, "dz": 0.0},
    "source_moved": {"dx": 0.03, "dy": 0.04, "dz": 0.0},
}
#: Values checked to a stated tolerance instead: the truth's mesh and the model's
#: differ in their dispersion, which moves these fits by more than the noise does
#: (measured: +13.77 K with an interval of ±0.18 K for the true +14 K; an air gap
#: of 40.12 mm, ±0.09 mm, for the true 40 mm). The tolerances: the temperature's
#: resolution (0.5 K), 1 % of the gap.
WITHIN = {
    "warm_air": {"temperature_change": (14.0, 0.5)},
    "carpet_on_air_gap": {"air_gap_thickness": (0.04, 4e-4)},
}


def check(name, data):
    """The answer of a blind case: the hidden effect, its target and values, the noise."""
    _, kind, target, wall = CASES[name]
    # The hidden effect matters: in the total misfit or, for one microphone displaced
    # (4 % of the shortest wavelength), in that microphone's own.
    if kind == "sensor_position":
        assert data["misfit"]["per_sensor"][int(target[1:]) - 1] > 3.0
    else:
        assert data["misfit"]["normalized"] > 3.0
    assert data["answer"]["found"], data["summary"]
    best = data["candidates"][data["suggested"]]
    assert best["effect"] == kind, data["summary"]
    if target is not None:
        assert best["target"] == target, data["summary"]
    assert best["misfit_after"] < 2.0
    for key, value in EXPECTED.get(name, {}).items():
        lo, hi = best["ci95"][key]
        assert lo <= value <= hi, (key, value, (lo, hi))
    for key, (value, tolerance) in WITHIN.get(name, {}).items():
        assert abs(best["parameters"][key] - value) < tolerance, (key, best["parameters"][key])
    if wall is not None:
        assert data["localization"][0]["patch"] == wall
    if data["check_rounds"]:  # on a reduced basis: its full-order check ends within 1 %
        assert data["check_rounds"][-1]["agrees"] and data["check_rounds"][-1]["worst"] < 0.01


#: The cases of every run; the others (about 5 minutes on two cores) run with ``-m slow``.
EVERY_RUN = {"absorber"}


@pytest.mark.parametrize(
    "name", [n if n in EVERY_RUN else pytest.param(n, marks=pytest.mark.slow) for n in CASES]
)
def test_blind_case_is_diagnosed(name, tmp_path):
    data = update_then_diagnose(tmp_path, CASES[name][0])
    print(summary(name, data))
    check(name, data)


@pytest.mark.slow
def test_a_model_finer_than_the_truth_still_names_the_absorber(tmp_path):
    """cre's model at 8,407 unknowns, finer than the truth's 4,641: the truth's own
    dispersion is then a sound speed a few hundredths of a kelvin off, which the
    pair "absorber + sound speed" fits. That temperature is negligible, the
    absorber is not: the answer is the absorber (it was "nothing worth adding")."""
    data = update_then_diagnose(tmp_path, CASES["absorber"][0], mesh_size=0.08)
    print(summary("absorber, finer model", data))
    check("absorber", data)


@pytest.mark.parametrize(
    "noise",
    [pytest.param(0.01, marks=pytest.mark.slow), 0.02, pytest.param(0.05, marks=pytest.mark.slow)],
)
def test_nothing_is_found_in_a_control(noise, tmp_path):
    data = update_then_diagnose(tmp_path, Truth(), noise=noise, seed=3)
    print(summary(f"control {100 * noise:g} %", data))
    assert not data["answer"]["found"], data["summary"]
    # Nothing is detectable either: not "detectable but physically negligible".
    assert not data["answer"]["negligible"] and data["candidates"][0]["evidence"] < 10.0
    assert "Nothing worth adding" in data["summary"] or "nothing worth adding" in data["summary"]
