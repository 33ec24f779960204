"""Every Python block of README.md and docs/ runs, and every TOML block parses: no
example rots. Each block runs in a fresh namespace in a temporary folder."""

import re
import sys
from pathlib import Path

import pytest

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover - Python 3.10
    import tomli as tomllib

ROOT = Path(__file__).resolve().parents[1]
PAGES = [ROOT / "README.md", *sorted((ROOT / "docs").glob("*.md"))]


def blocks(language: str):
    out = []
    for page in PAGES:
        text = page.read_text(encoding="utf-8")
        for k, code in enumerate(re.findall(rf"```{language}\n(.*?)```", text, re.S)):
            out.append(pytest.param(code, id=f"{page.relative_to(ROOT)}-{k + 1}"))
    return out


@pytest.mark.parametrize("code", blocks("python"))
def test_python_block_runs(code, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    exec(compile(code, "<block>", "exec"), {"__name__": "__docs__"})


@pytest.mark.parametrize("code", blocks("toml"))
def test_toml_block_parses(code):
    tomllib.loads(code)
