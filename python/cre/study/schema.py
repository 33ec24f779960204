"""Reading a TOML study file with errors that name the key and its line.

``tomllib`` reports syntax errors with a line but gives no positions for the
keys it parsed, so :func:`key_lines` scans the text once for the table
headers and the ``key =`` assignments and :class:`Table` uses that map to say
where a bad value was written.
"""

from __future__ import annotations

import difflib
import math
import re
import sys
from collections.abc import Iterable
from pathlib import Path

import numpy as np

from cre.admittance import get_model
from cre.util.limits import MAX_FREQUENCIES, grid_size

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover - Python 3.10
    import tomli as tomllib

Key = tuple  # ("material", 0, "models"): table, index of an array of tables, key

_HEADER = re.compile(r"^\s*(\[\[?)\s*([A-Za-z0-9_.\-\"' ]+?)\s*\]\]?\s*(#.*)?$")
_ASSIGN = re.compile(r"^\s*([A-Za-z0-9_\-]+(?:\s*\.\s*[A-Za-z0-9_\-]+)*)\s*=")
_INLINE = re.compile(r"([A-Za-z0-9_\-]+)\s*=")


class StudyError(ValueError):
    """A study file that cannot be used; the message starts with file and line."""


def key_lines(text: str) -> dict[Key, int]:
    """Line number (1-based) of every table header and key assignment of a TOML text.

    Keys of inline tables (``frequencies = { start = 50 }``) get the line of
    their parent key. Arrays of tables are counted, so the second
    ``[[material]]`` has keys ``("material", 1, ...)``.
    """
    lines: dict[Key, int] = {}
    counts: dict[str, int] = {}
    table: Key = ()
    for number, raw in enumerate(text.splitlines(), start=1):
        line = raw.split("#", 1)[0] if '"' not in raw and "'" not in raw else raw
        header = _HEADER.match(line)
        if header:
            name = header.group(2).replace(" ", "").replace('"', "").replace("'", "")
            parts = tuple(name.split("."))
            if header.group(1) == "[[":
                counts[name] = counts.get(name, -1) + 1
                table = (*parts[:-1], parts[-1], counts[name])
            else:
                table = parts
            lines.setdefault(table, number)
            continue
        assign = _ASSIGN.match(line)
        if not assign:
            continue
        key = (*table, *(p.strip() for p in assign.group(1).split(".")))
        lines.setdefault(key, number)
        rest = line[assign.end() :]
        for inner in _INLINE.findall(rest):
            lines.setdefault((*key, inner), number)
    return lines


def show(key: Key) -> str:
    """A key as the user wrote it: ``[material 2] models``, ``[update] frequencies.start``."""
    parts = list(key)
    if len(parts) >= 2 and isinstance(parts[1], int):
        head, rest = f"[{parts[0]} {parts[1] + 1}]", parts[2:]
    else:
        head, rest = f"[{parts[0]}]" if parts else "", parts[1:]
    return (head + " " + ".".join(str(p) for p in rest)).strip()


class Document:
    """A parsed study file: its data, its path and the line of every key."""

    def __init__(self, path: Path):
        self.path = path
        if not path.is_file():
            raise StudyError(f"{path}: study file not found")
        try:
            text = path.read_text(encoding="utf-8")
        except (OSError, UnicodeDecodeError) as exc:
            raise StudyError(f"{path}: cannot read the study file: {exc}") from None
        try:
            self.data = tomllib.loads(text)
        except tomllib.TOMLDecodeError as exc:
            raise StudyError(f"{path}: not valid TOML: {exc}") from None
        self.lines = key_lines(text)

    def error(self, key: Key, message: str) -> StudyError:
        """An error about ``key``, placed at its line (or its table's line)."""
        for n in range(len(key), 0, -1):
            if key[:n] in self.lines:
                where = f"{self.path}, line {self.lines[key[:n]]}"
                break
        else:
            where = str(self.path)
        return StudyError(f"{where}: {show(key)}: {message}")

    def table(self, key: Key, value, allowed: Iterable[str]) -> Table:
        """Wrap a TOML table, checking it is one and has no unknown keys."""
        if not isinstance(value, dict):
            raise self.error(key, f"must be a table, got {type(value).__name__}")
        allowed = tuple(allowed)
        for name in value:
            if name not in allowed:
                close = difflib.get_close_matches(name, allowed, n=1, cutoff=0.6)
                hint = f"; did you mean {close[0]!r}?" if close else ""
                raise self.error(
                    (*key, name),
                    f"unknown key{hint} (allowed: {', '.join(allowed)})",
                )
        return Table(self, key, value)


class Table:
    """One table of the study with typed getters that raise :class:`StudyError`."""

    def __init__(self, doc: Document, key: Key, data: dict):
        self.doc, self.key, self.data = doc, key, data

    def __contains__(self, name: str) -> bool:
        return name in self.data

    def error(self, name: str | None, message: str) -> StudyError:
        return self.doc.error(self.key if name is None else (*self.key, name), message)

    def raw(self, name: str, required: bool = False):
        if name not in self.data:
            if required:
                raise self.error(None, f"missing key {name!r}")
            return None
        return self.data[name]

    def number(self, name, required=False, default=None, low=None, high=None, unit=""):
        """A real number in [low, high] (bounds optional)."""
        value = self.raw(name, required)
        if value is None:
            return default
        if (
            isinstance(value, bool)
            or not isinstance(value, int | float)
            or not math.isfinite(value)
        ):
            raise self.error(name, f"must be a number{f' ({unit})' if unit else ''}, got {value!r}")
        if (low is not None and value < low) or (high is not None and value > high):
            rng = f"[{'-inf' if low is None else low}, {'inf' if high is None else high}]"
            raise self.error(name, f"{value!r} is outside the allowed range {rng} {unit}".rstrip())
        return float(value)

    def positive(self, name, required=False, default=None, unit=""):
        value = self.number(name, required, default, unit=unit)
        if value is not None and value <= 0:
            raise self.error(name, f"must be > 0{f' {unit}' if unit else ''}, got {value!r}")
        return value

    def string(self, name, required=False, default=None) -> str | None:
        value = self.raw(name, required)
        if value is None:
            return default
        if not isinstance(value, str) or not value.strip():
            raise self.error(name, f"must be a non-empty string, got {value!r}")
        return value

    def strings(self, name, required=False) -> tuple[str, ...]:
        value = self.raw(name, required)
        if value is None:
            return ()
        if isinstance(value, str):
            value = [value]
        if not isinstance(value, list) or not value or not all(isinstance(v, str) for v in value):
            raise self.error(name, f"must be a list of strings, got {value!r}")
        if len(set(value)) != len(value):
            raise self.error(name, f"lists {next(v for v in value if value.count(v) > 1)!r} twice")
        return tuple(value)

    def path(self, name, required=False, must_exist=True, what="file") -> Path | None:
        """A path, relative paths taken from the study file's folder."""
        text = self.string(name, required)
        if text is None:
            return None
        path = Path(text).expanduser()
        if not path.is_absolute():
            path = self.doc.path.parent / path
        if must_exist and not path.is_file():
            raise self.error(name, f"{what} {str(path)!r} not found")
        return path


def read_material(doc: Document, key: Key, value, known_models: Iterable[str]) -> dict:
    """Validate one ``[[material]]`` table; returns the fields of :class:`cre.study.Material`.

    Checks the model names against the registry, that every model finds the
    thicknesses it needs (``thickness`` for one layer, ``top_thickness`` for
    two-layer models, ``air_gap`` for ``*-air-gap`` models), and the nominal
    ``parameters`` against the first model.
    """
    t = doc.table(
        key,
        value,
        ("name", "patches", "models", "thickness", "top_thickness", "air_gap", "parameters"),
    )
    name = t.string("name", required=True)
    patches = t.strings("patches", required=True)
    models = t.strings("models", required=True)
    known = tuple(known_models)
    for model in models:
        if model not in known:
            close = difflib.get_close_matches(model, known, n=1)
            hint = f"did you mean {close[0]!r}? " if close else ""
            raise t.error(
                "models",
                f"unknown admittance model {model!r}; {hint}known models: {', '.join(known)}",
            )
    thickness = _thickness(t, patches)
    top = t.positive("top_thickness", unit="m")
    air_gap = t.positive("air_gap", unit="m")
    for model in models:
        free = get_model(model).parameter_names
        needs = [("thickness", "thickness", "the total thickness of the build-up, m")]
        needs += [("top_thickness", "top_thickness", "the exposed layer's thickness, m")]
        needs += [("air_gap_thickness", "air_gap", "the air gap behind the material, m")]
        for parameter, setting, what in needs:
            if parameter in free and (thickness if setting == "thickness" else t.raw(setting)) in (
                None,
                {},
            ):
                raise t.error(None, f"model {model!r} needs {setting} ({what})")
        if "top_thickness" in free:
            for patch, total in thickness.items():
                if top >= total:
                    raise t.error(
                        "top_thickness",
                        f"{top:g} m is not less than the thickness {total:g} m of patch {patch!r}",
                    )
    parameters = {}
    if "parameters" in t:
        first = get_model(models[0])
        fixed = {"thickness", "top_thickness", "bottom_thickness", "air_gap_thickness"}
        allowed = [p for p in first.parameter_names if p not in fixed]
        p = doc.table((*key, "parameters"), t.raw("parameters"), allowed)
        values = {n: p.number(n) for n in p.data}
        try:
            parameters = {k: v for k, v in first.check(**values).items() if k in allowed}
        except ValueError as exc:
            raise p.error(None, f"{exc} (model {models[0]!r})") from None
    return {
        "name": name,
        "patches": patches,
        "models": models,
        "thickness": thickness,
        "top_thickness": top,
        "air_gap": air_gap,
        "parameters": parameters,
    }


def _thickness(t: Table, patches: tuple[str, ...]) -> dict[str, float]:
    """``thickness``: one number for every patch or a table patch -> m."""
    value = t.raw("thickness")
    if value is None:
        return {}
    if isinstance(value, dict):
        for name in value:
            if name not in patches:
                close = difflib.get_close_matches(name, patches, n=1, cutoff=0.6)
                hint = (
                    f"; patches lists {close[0]!r}: is one of the two misspelt?"
                    if close
                    else f" (patches: {', '.join(patches)})"
                )
                raise t.doc.error(
                    (*t.key, "thickness", name), f"{name!r} is not one of the patches{hint}"
                )
        per_patch = t.doc.table((*t.key, "thickness"), value, patches)
        missing = [p for p in patches if p not in per_patch]
        if missing:
            raise per_patch.error(None, f"no thickness for patch {missing[0]!r}")
        return {p: per_patch.positive(p, unit="m") for p in patches}
    thickness = t.positive("thickness", unit="m")
    return {p: thickness for p in patches}


def frequencies(table: Table, name: str, required: bool = True) -> tuple[float, ...] | None:
    """``{start, stop, step}`` (stop included when on the grid) or a list, Hz."""
    value = table.raw(name, required)
    if value is None:
        return None
    key = (*table.key, name)
    if isinstance(value, dict):
        grid = table.doc.table(key, value, ("start", "stop", "step"))
        start = grid.positive("start", required=True, unit="Hz")
        stop = grid.positive("stop", required=True, unit="Hz")
        step = grid.positive("step", required=True, unit="Hz")
        if stop < start:
            raise grid.error("stop", f"{stop:g} Hz is below start = {start:g} Hz")
        n = grid_size(start, stop, step)
        if n > MAX_FREQUENCIES:
            raise grid.error(
                "step",
                f"{step:g} Hz from {start:g} to {stop:g} Hz gives more "
                f"than {MAX_FREQUENCIES:,} frequencies (each is at least "
                "one finite-element solve); use a coarser step",
            )
        return tuple(float(start + i * step) for i in range(n))
    if (
        isinstance(value, list)
        and value
        and all(isinstance(v, int | float) and not isinstance(v, bool) for v in value)
    ):
        freqs = np.asarray(value, dtype=float)
        if len(freqs) > MAX_FREQUENCIES:
            raise table.error(
                name, f"lists {len(freqs):,} frequencies; at most {MAX_FREQUENCIES:,} are allowed"
            )
        if not np.all(np.isfinite(freqs) & (freqs > 0)) or np.any(np.diff(freqs) <= 0):
            raise table.error(name, "frequencies must be > 0 Hz and strictly increasing")
        return tuple(float(f) for f in freqs)
    raise table.error(name, f"must be {{start, stop, step}} or a list of Hz, got {value!r}")


def read_complex(t: Table, name: str, unit: str = "m/s") -> complex:
    """A complex number written as a number or ``[re, im]``; 1 when absent."""
    value = t.raw(name)
    if value is None:
        return 1.0 + 0j
    if isinstance(value, list) and len(value) == 2:
        re_, im = (Table(t.doc, t.key, {name: v}).number(name, unit=unit) for v in value)
        z = complex(re_, im)
    else:
        z = complex(t.number(name, unit=unit))
    if z == 0:
        what = f": {unit}" if unit else ""
        raise t.error(name, f"must not be zero (a source that does not move{what})")
    return z


EXCITATION_KEYS = (
    "patch",
    "point",
    "normal_velocity",
    "volume_velocity",
    "reference",
    "name",
    "source",
    "gain",
)
SOURCE_KINDS = ("calibrated", "uncalibrated")


def read_excitation(doc: Document, key: Key, value, dim: int) -> dict:
    """Validate one ``[[excitation]]`` table: the fields of :class:`cre.study.Excitation`.

    A source is either ``patch`` (with ``normal_velocity``, m/s, or
    ``volume_velocity``, m³/s; default a normal velocity of 1 m/s) or
    ``point = [x, y(, z)]`` (m, with ``volume_velocity``, default 1 m³/s).
    ``gain`` (a number or ``[re, im]``, default 1) is a calibration factor:
    the source is ``gain`` times as strong as its FRFs' denominator says.
    """
    t = doc.table(key, value, EXCITATION_KEYS)
    if ("patch" in t) == ("point" in t):
        raise t.error(
            None,
            'give either patch = "..." (a vibrating patch) or point = [x, y'
            + (", z" if dim == 3 else "")
            + "] (a volume-velocity source)",
        )
    if "normal_velocity" in t and "volume_velocity" in t:
        raise t.error(
            "volume_velocity", "give normal_velocity (m/s) or volume_velocity (m³/s), not both"
        )
    patch = t.string("patch")
    point = None
    if "point" in t:
        if "normal_velocity" in t:
            raise t.error(
                "normal_velocity",
                "a point source has a volume_velocity (m³/s), not a normal velocity",
            )
        raw = t.raw("point")
        ok = isinstance(raw, list) and len(raw) == dim
        ok = ok and all(isinstance(x, int | float) and not isinstance(x, bool) for x in raw)
        if not ok or not all(math.isfinite(x) for x in raw):
            raise t.error(
                "point", f"must be a position [x, y{', z' if dim == 3 else ''}] in m, got {raw!r}"
            )
        point = tuple(float(x) for x in raw)
    volume = None
    normal = None
    if "volume_velocity" in t or point is not None:
        volume = read_complex(t, "volume_velocity", unit="m³/s")
    else:
        normal = read_complex(t, "normal_velocity")
    kind = t.string("source", default="calibrated")
    if kind not in SOURCE_KINDS:
        raise t.error("source", f"must be one of {', '.join(SOURCE_KINDS)}, got {kind!r}")
    if "gain" in t and kind == "uncalibrated":
        raise t.error(
            "gain",
            "an uncalibrated source's gain is fitted at every frequency; "
            "remove gain or make the source calibrated",
        )
    gain = read_complex(t, "gain", unit="")
    name = t.string("name", default="")
    return {
        "reference": read_reference(t),
        "patch": patch,
        "point": point,
        "normal_velocity": normal,
        "volume_velocity": volume,
        "name": name,
        "calibrated": kind == "calibrated",
        "gain": gain,
        "line": doc.lines.get(key),
    }


def read_reference(t: Table) -> str:
    value = t.raw("reference")
    if value is None:
        return "1"
    if isinstance(value, bool) or not isinstance(value, int | str) or str(value).strip() == "":
        raise t.error("reference", f"must be a node number or a name, got {value!r}")
    return str(value).strip()


def read_sensors(t: Table, dim: int) -> dict[str, tuple[float, ...]]:
    value = t.raw("sensors")
    if value is None:
        return {}
    s = t.doc.table((*t.key, "sensors"), value, tuple(value) if isinstance(value, dict) else ())
    out = {}
    for name, position in s.data.items():
        ok = isinstance(position, list) and len(position) in (dim, 3)
        ok = ok and all(isinstance(x, int | float) and not isinstance(x, bool) for x in position)
        if not ok:
            raise s.error(
                name, f"must be a position [x, y{', z' if dim == 3 else ''}] in m, got {position!r}"
            )
        out[name] = tuple(float(x) for x in position[:dim])
    return out
