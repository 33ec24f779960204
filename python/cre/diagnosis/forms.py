"""The study-file form of every effect the diagnosis can suggest.

An effect's form is a list of *study edits*: small JSON-able dicts that say
what to change in a study file. :func:`edit_lines` writes them as the lines
a user pastes (``how_to_add``), :func:`cre.study.revise.revise_text` applies
them to a study file's text (``cre diagnose --revise``). The edits:

``{"op": "append", "table": T, "values": {...}}``
    a new ``[[T]]`` table: a ``[[leak]]`` or a ``[[material]]`` (absorber, panel);
``{"op": "set", "table": T, "key": K, "value": v}``
    ``[T] K = v`` (the revision's ``[output]`` and ``[revision]``);
``{"op": "add", "table": "fluid", "key": K, "value": x}``
    add ``x`` to ``[fluid] K`` (``loss_factor``; ``temperature`` in K, which
    for a fluid given by density and sound speed changes both);
``{"op": "gain", "load": l, "value": [re, im]}``
    multiply the ``gain`` of every ``[[excitation]]`` of the ``l``-th load case;
``{"op": "offset", "sensor": name, "value": [dx, dy, dz]}``
    add to the sensor's ``[sensor_offsets]`` entry (m);
``{"op": "point", "excitation": i, "value": [x, y, z]}``
    move the ``i``-th ``[[excitation]]`` point source (m);
``{"op": "material", "name": M, "model": model, "parameters": {...}}``
    make ``model`` the first of material ``M``'s models, with these values.
"""

from __future__ import annotations

import json
import math
import re
from collections.abc import Mapping, Sequence

__all__ = [
    "edit_lines",
    "gain_edit",
    "leak_edit",
    "loss_factor_edit",
    "material_edit",
    "point_source_edit",
    "sensor_offset_edit",
    "sensor_offset_lines",
    "temperature_edit",
    "toml_value",
]

_BARE_KEY = re.compile(r"^[A-Za-z0-9_-]+$")


def number(x: float) -> float:
    """``x`` to the 7 significant digits every form prints (what the API call prints too)."""
    return float(f"{float(x):.7g}")


def toml_value(value) -> str:
    """A value as TOML writes it: numbers (every digit: the edits hold their
    values to the digits they carry), strings, lists, inline tables."""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, int):
        return str(value)
    if isinstance(value, float):
        if not math.isfinite(value):
            raise ValueError(f"a study file holds finite numbers only, got {value!r}")
        return repr(value)
    if isinstance(value, str):
        return json.dumps(value, ensure_ascii=False)
    if isinstance(value, Mapping):
        return "{ " + ", ".join(f"{toml_key(k)} = {toml_value(v)}" for k, v in value.items()) + " }"
    if isinstance(value, Sequence):
        return "[" + ", ".join(toml_value(v) for v in value) + "]"
    return toml_value(float(value))


def toml_key(key: str) -> str:
    return key if _BARE_KEY.match(key) else json.dumps(key, ensure_ascii=False)


def leak_edit(patch: str, area: float, thickness: float, position=None, name: str = "") -> dict:
    """A ``[[leak]]``: a hole of ``area`` (m²) through ``thickness`` (m) of ``patch``,
    at ``position`` (m) or spread over the patch (None)."""
    values = {"patch": patch}
    values["position"] = "spread" if position is None else [number(x) for x in position]
    values["area"] = number(area)
    values["thickness"] = number(thickness)
    if name:
        values["name"] = name
    return {"op": "append", "table": "leak", "values": values}


def loss_factor_edit(eta: float) -> dict:
    """Bulk losses ``η`` of the air, added to ``[fluid] loss_factor``."""
    return {"op": "add", "table": "fluid", "key": "loss_factor", "value": number(eta)}


def temperature_edit(change: float) -> dict:
    """The air ``change`` K warmer (colder if negative) than the study's."""
    return {"op": "add", "table": "fluid", "key": "temperature", "value": number(change)}


def gain_edit(load: int, gain: complex) -> dict:
    """The sources of the ``load``-th load case (0-based) ``gain`` times as strong."""
    g = complex(gain)
    return {"op": "gain", "load": int(load), "value": [number(g.real), number(g.imag)]}


def sensor_offset_edit(name: str, offset) -> dict:
    """Sensor ``name`` sits ``offset`` (m) from where the measurements say."""
    return {"op": "offset", "sensor": str(name), "value": [number(x) for x in offset]}


def point_source_edit(excitation: int, position) -> dict:
    """The ``excitation``-th ``[[excitation]]`` (0-based), a point source, at ``position`` (m)."""
    return {"op": "point", "excitation": int(excitation), "value": [number(x) for x in position]}


def material_edit(name: str, model: str, parameters: Mapping[str, float]) -> dict:
    """Material ``name`` with ``model`` first and these nominal parameter values."""
    return {
        "op": "material",
        "name": name,
        "model": model,
        "parameters": {k: number(v) for k, v in parameters.items()},
    }


def sensor_offset_lines(name: str, offset) -> str:
    """The study-file lines of a sensor offset (for ``how_to_add``)."""
    return edit_lines([sensor_offset_edit(name, offset)])


def _table_lines(table: str, values: Mapping) -> list[str]:
    return [f"[[{table}]]"] + [f"{toml_key(k)} = {toml_value(v)}" for k, v in values.items()]


def edit_lines(edits: Sequence[Mapping]) -> str:
    """The study-file lines of ``edits``, as a user writes them in the study."""
    out = []
    for e in edits:
        op = e["op"]
        if op == "append":
            out += _table_lines(e["table"], e["values"])
        elif op == "set":
            out.append(f"[{e['table']}] {toml_key(e['key'])} = {toml_value(e['value'])}")
        elif op == "add" and e["key"] == "temperature":
            out.append(
                f"[fluid] temperature = the study's {e['value']:+.4g} K (or, for a fluid "
                "given by density and sound_speed, both for that change)"
            )
        elif op == "add":
            out.append(
                f"[{e['table']}] {e['key']} = {toml_value(e['value'])}   (added to the "
                "study's value, if any)"
            )
        elif op == "gain":
            out.append(
                f"[[excitation]] gain = {toml_value(e['value'])}   (on every source of "
                f"load case {e['load'] + 1}, times any gain it has)"
            )
        elif op == "offset":
            out += [
                "[sensor_offsets]   # m, added to the measured positions",
                f"{toml_key(e['sensor'])} = {toml_value(e['value'])}",
            ]
        elif op == "point":
            out.append(
                f"[[excitation]] point = {toml_value(e['value'])}   (excitation "
                f"{e['excitation'] + 1})"
            )
        elif op == "material":
            out += [
                f"in [[material]] {e['name']!r}: models = [{toml_value(e['model'])}, ...]",
                f"parameters = {toml_value(e['parameters'])}",
            ]
        else:
            raise ValueError(f"unknown study edit {op!r}")
    return "\n".join(out)
