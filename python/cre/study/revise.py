"""Applying study edits (:mod:`cre.diagnosis.forms`) to the text of a study file.

The text is changed where the edit says and nowhere else, so that the user's
comments and layout stay: a new ``[[leak]]`` or ``[[material]]`` goes after
the last table of its kind, a key is replaced on its line (its end-of-line
comment kept) or added after the last key of its table, and a table the
study lacks is added where it belongs. The result is checked as TOML; the
caller (:mod:`cre.commands.revise`) checks it as a study.
"""

from __future__ import annotations

import math
import re
import sys
from collections.abc import Mapping, Sequence

from cre.diagnosis.forms import toml_key, toml_value

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover - Python 3.10
    import tomli as tomllib

__all__ = ["ReviseError", "revise_text"]

_HEADER = re.compile(r"^\s*(\[\[?)\s*([A-Za-z0-9_.\-\"' ]+?)\s*\]\]?\s*(#.*)?$")
_ASSIGN = re.compile(r"^(\s*)([A-Za-z0-9_\-]+|\"[^\"]*\")\s*=")
#: Array tables, in the order a study lists them: a new one goes after the last of these.
_ARRAYS = ("excitation", "material", "leak")


class ReviseError(ValueError):
    """A study edit that cannot be applied to this study's text."""


def _outside_strings(code: str):
    """``(index, character)`` of a piece of TOML code, skipping what is inside strings."""
    quote = None
    i = 0
    while i < len(code):
        ch = code[i]
        if quote:
            if ch == "\\" and quote == '"':
                i += 2
                continue
            if ch == quote:
                quote = None
        elif ch in "\"'":
            quote = ch
        else:
            yield i, ch
        i += 1


def _split_comment(line: str) -> tuple[str, str]:
    """``(code, comment)`` of a TOML line (``#`` inside strings is not a comment)."""
    for i, ch in _outside_strings(line):
        if ch == "#":
            return line[:i].rstrip(), line[i:]
    return line.rstrip(), ""


class _Text:
    """The lines of a study file and where its tables are."""

    def __init__(self, text: str):
        self.lines = text.splitlines()
        self.trailing_newline = text.endswith("\n")

    def text(self) -> str:
        return "\n".join(self.lines) + ("\n" if self.trailing_newline or self.lines else "")

    def headers(self) -> list[tuple[int, str, int | None]]:
        """(line, table name, index among its array or None) of every header."""
        out, counts = [], {}
        for i, raw in enumerate(self.lines):
            m = _HEADER.match(_split_comment(raw)[0])
            if not m:
                continue
            name = m.group(2).replace(" ", "").replace('"', "").replace("'", "")
            if m.group(1) == "[[":
                counts[name] = counts.get(name, -1) + 1
                out.append((i, name, counts[name]))
            else:
                out.append((i, name, None))
        return out

    def span(self, name: str, index: int | None = None) -> tuple[int, int] | None:
        """Lines ``[start, end)`` of table ``name`` (element ``index`` of an array):
        its header to the next header."""
        hs = self.headers()
        for k, (line, n, i) in enumerate(hs):
            if n == name and i == index:
                end = hs[k + 1][0] if k + 1 < len(hs) else len(self.lines)
                return line, end
        return None

    def last_key_line(self, span: tuple[int, int]) -> int:
        """The last line of the table's last key (its header if it has none)."""
        last = span[0]
        i = span[0] + 1
        while i < span[1]:
            code = _split_comment(self.lines[i])[0]
            if _ASSIGN.match(code):
                last = self.value_end(i)
                i = last
            i += 1
        return last

    def key_line(self, span: tuple[int, int], key: str) -> int | None:
        for i in range(span[0] + 1, span[1]):
            m = _ASSIGN.match(_split_comment(self.lines[i])[0])
            if m and m.group(2).strip('"') == key:
                return i
        return None

    def value_end(self, i: int) -> int:
        """The last line of the value assigned on line ``i`` (arrays may span lines)."""
        depth, j = 0, i
        while True:
            code = _split_comment(self.lines[j])[0]
            if j == i:
                code = code.split("=", 1)[1]
            depth += _depth(code)
            if depth <= 0 or j + 1 >= len(self.lines):
                return j
            j += 1

    def set_key(self, span: tuple[int, int], key: str, value) -> None:
        """``key = value`` in the table of ``span``: replaced on its line(s), or added."""
        text = f"{toml_key(key)} = {toml_value(value)}"
        i = self.key_line(span, key)
        if i is None:
            at = self.last_key_line(span) + 1
            self.lines.insert(at, text)
            return
        indent = _ASSIGN.match(self.lines[i]).group(1)
        end = self.value_end(i)
        comment = _split_comment(self.lines[end])[1] or _split_comment(self.lines[i])[1]
        self.lines[i : end + 1] = [indent + text + (f"  {comment}" if comment else "")]

    def add_table(self, name: str, after: Sequence[str] = ()) -> tuple[int, int]:
        """A new empty ``[name]`` after the first of the tables ``after`` the study has
        (at the end otherwise); returns its span."""
        at = len(self.lines)
        for other in after:
            span = self.span(other)
            if span is not None:
                at = self.last_key_line(span) + 1
                break
        block = ["", f"[{name}]"]
        self.lines[at:at] = block
        return at + 1, at + 2

    def append_array_table(self, name: str, values: Mapping) -> None:
        """A new ``[[name]]`` after the last array table of its kind, else after
        the last of the study's other array tables, else at the end."""
        hs = self.headers()
        mine = [h for h in hs if h[1] == name and h[2] is not None]
        others = [h for h in hs if h[1] in _ARRAYS and h[2] is not None]
        pick = mine[-1] if mine else (others[-1] if others else None)
        at = (
            len(self.lines) if pick is None else self.last_key_line(self.span(pick[1], pick[2])) + 1
        )
        block = ["", f"[[{name}]]"] + [
            f"{toml_key(k)} = {toml_value(v)}" for k, v in values.items()
        ]
        self.lines[at:at] = block


def _depth(code: str) -> int:
    """Net bracket depth of a piece of TOML code (brackets inside strings ignored)."""
    return sum((ch in "[{") - (ch in "]}") for _, ch in _outside_strings(code))


def _complex(value, default: complex = 1.0) -> complex:
    if value is None:
        return complex(default)
    if isinstance(value, list):
        return complex(value[0], value[1])
    return complex(value)


def _references(data: dict) -> list[str]:
    """The load cases of a study's data: its references in order of first appearance."""
    refs = [str(e.get("reference", "1")).strip() for e in data.get("excitation", [])]
    return list(dict.fromkeys(refs))


def _fluid_temperature(t: _Text, data: dict, change: float) -> None:
    fluid = data.get("fluid", {})
    span = t.span("fluid") or t.add_table("fluid", after=("mesh",))
    if "density" in fluid or "sound_speed" in fluid:
        # An ideal gas at constant pressure: c ∝ √T and ρ ∝ 1/T, with the
        # temperature the sound speed gives (as the diagnosis takes it).
        c0, rho0 = float(fluid["sound_speed"]), float(fluid["density"])
        kelvin = 273.15 * (c0 / 331.3) ** 2
        ratio = 1.0 + change / kelvin
        t.set_key(span, "density", rho0 / ratio)
        t.set_key(t.span("fluid"), "sound_speed", c0 * math.sqrt(ratio))
        return
    t.set_key(span, "temperature", float(fluid.get("temperature", 20.0)) + change)


def _apply(t: _Text, data: dict, edit: Mapping) -> None:
    op = edit["op"]
    if op == "append":
        t.append_array_table(edit["table"], edit["values"])
    elif op == "add" and edit["key"] == "temperature":
        _fluid_temperature(t, data, float(edit["value"]))
    elif op == "add":
        table, key = edit["table"], edit["key"]
        current = float(data.get(table, {}).get(key, 0.0))
        span = t.span(table) or t.add_table(table, after=("mesh",))
        t.set_key(span, key, current + float(edit["value"]))
    elif op == "set":
        span = t.span(edit["table"]) or t.add_table(edit["table"])
        t.set_key(span, edit["key"], edit["value"])
    elif op == "gain":
        refs = _references(data)
        ref = refs[edit["load"]]
        g = complex(*edit["value"])
        for i, e in enumerate(data.get("excitation", [])):
            if str(e.get("reference", "1")).strip() == ref:
                new = _complex(e.get("gain")) * g
                t.set_key(t.span("excitation", i), "gain", [new.real, new.imag])
    elif op == "offset":
        current = data.get("sensor_offsets", {}).get(edit["sensor"], [0.0] * len(edit["value"]))
        value = [float(a) + float(b) for a, b in zip(current, edit["value"], strict=True)]
        span = t.span("sensor_offsets") or t.add_table("sensor_offsets", after=("measurements",))
        t.set_key(span, edit["sensor"], value)
    elif op == "point":
        t.set_key(t.span("excitation", edit["excitation"]), "point", list(edit["value"]))
    elif op == "material":
        names = [m.get("name") for m in data.get("material", [])]
        if edit["name"] not in names:
            raise ReviseError(f"the study has no [[material]] named {edit['name']!r}")
        i = names.index(edit["name"])
        models = list(data["material"][i].get("models", []))
        models = [edit["model"]] + [m for m in models if m != edit["model"]]
        t.set_key(t.span("material", i), "models", models)
        if edit["parameters"]:
            t.set_key(t.span("material", i), "parameters", dict(edit["parameters"]))
    else:
        raise ReviseError(f"unknown study edit {op!r}")


def revise_text(text: str, edits: Sequence[Mapping]) -> str:
    """The study file ``text`` with ``edits`` applied (see :mod:`cre.diagnosis.forms`).

    Raises
    ------
    ReviseError
        If an edit does not fit the study (a material it lacks) or the result
        is not valid TOML.
    """
    t = _Text(text)
    for edit in edits:
        # Each edit reads the values the previous ones left.
        _apply(t, tomllib.loads(t.text()), edit)
    out = t.text()
    try:
        tomllib.loads(out)
    except tomllib.TOMLDecodeError as exc:  # pragma: no cover - a bug of the editor
        raise ReviseError(f"the revised study is not valid TOML: {exc}") from None
    return out
