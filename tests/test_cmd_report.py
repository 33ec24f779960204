"""cre report: one self-contained HTML file that opens in Chromium with its images;
cre diagnose wiring; malformed folders get one line and nothing is written."""

import base64
import json
import re
import shutil
import subprocess

import pytest
from helpers.cmd_cases import digest, run_cli, small_study

from cre.commands import diagnose_study

DIAGNOSIS = {
    "misfit": {"normalized": 40.0, "noise_floor": 1.0},
    "localization": [{"patch": "roof", "share": 0.8}, {"patch": "floor", "share": 0.2}],
    "candidates": [
        {
            "effect": "leak",
            "target": "rear",
            "misfit_after": 1.1,
            "drop": 38.9,
            "n_params": 2,
            "parameters": {"area": 1e-4},
            "how_to_add": "add a <leak> on the rear patch",
        },
        {
            "effect": "sound_speed",
            "target": None,
            "misfit_after": 30.0,
            "drop": 10.0,
            "n_params": 2,
            "parameters": {},
            "how_to_add": "[fluid] sound_speed",
        },
    ],
}


@pytest.fixture(scope="module")
def updated(tmp_path_factory):
    """A finished cre update of a tiny study, two revisions of it, and a diagnosis."""
    from cre.cli import main

    root = tmp_path_factory.mktemp("report")
    study = small_study(root / "study", [80, 160, 240], mesh_size=0.2)
    out = root / "results"
    assert main(["update", str(study), "-o", str(out)]) == 0
    (out / "diagnosis.json").write_text(json.dumps(DIAGNOSIS))
    rev = out / "rev0-nominal"
    rev.mkdir()
    old = json.loads((out / "update.json").read_text())
    # An earlier, worse revision (the UFF carries no noise levels: no normalized misfit).
    old["misfit"]["updated"]["e2"] *= 10
    # Its files are not copied: it stands for an update.json that lists none.
    del old["sha256"]
    assert old["misfit"]["updated"]["normalized"] is None
    (rev / "update.json").write_text(json.dumps(old))
    return study, out


def images(html):
    return re.findall(r'<img src="([^"]*)"', html)


def test_report_is_self_contained(updated, capsys):
    _, out = updated
    code, stdout, err = run_cli(capsys, "report", out)
    assert code == 0, err
    html = (out / "report.html").read_text()
    assert "report.html" in stdout
    assert not re.search(r'(src|href)\s*=\s*["\']?\s*(https?:|//|file:)', html, re.I)
    assert "<link" not in html and "<script" not in html and "url(" not in html
    found = images(html)
    # FRF, errors, a stage-2 plot per material, localization, revisions.
    assert len(found) == 6
    for src in found:
        assert src.startswith("data:image/png;base64,")
        assert base64.b64decode(src.split(",", 1)[1])[:8] == b"\x89PNG\r\n\x1a\n"
    assert "add a &lt;leak&gt; on the rear patch" in html  # escaped, not markup
    for heading in (
        "Model vs measurement",
        "Stage 1",
        "Stage 2",
        "Where it fails",
        "across revisions",
    ):
        assert heading in html


PROBE = """<script>
window.addEventListener("load", () => {
  const all = [...document.images];
  const ok = all.filter(i => i.complete && i.naturalWidth > 0).length;
  document.body.setAttribute("data-images", ok + "/" + all.length);
});
</script>"""


def test_report_opens_in_chromium(updated, capsys, tmp_path):
    chromium = shutil.which("chromium")
    if chromium is None:
        pytest.skip(
            "Debian's chromium is not installed (apt-get install -y chromium); .ci/run installs it"
        )
    _, out = updated
    assert run_cli(capsys, "report", out, "-o", tmp_path / "r.html")[0] == 0
    html = (tmp_path / "r.html").read_text()
    # The probe is added to a copy only: the report itself has no script.
    probe = tmp_path / "probe.html"
    probe.write_text(html.replace("</body>", PROBE + "</body>"))
    result = subprocess.run(
        [
            chromium,
            "--headless",
            "--no-sandbox",
            "--disable-gpu",
            "--enable-logging=stderr",
            "--v=0",
            "--virtual-time-budget=5000",
            "--dump-dom",
            probe.as_uri(),
        ],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert result.returncode == 0, result.stderr[-2000:]
    n = len(images(html))
    assert f'data-images="{n}/{n}"' in result.stdout, result.stdout[:500]
    console = [line for line in result.stderr.splitlines() if ":CONSOLE" in line]
    assert console == []


@pytest.mark.parametrize(
    "setup, expected",
    [
        (lambda f: None, "no update.json"),
        (lambda f: (f / "update.json").write_text("{not json"), "cannot read the update"),
        (lambda f: (f / "update.json").write_text("[1, 2]"), "not a JSON object"),
        (lambda f: (f / "update.json").write_text('{"stage1": []}'), "not an update.json"),
        (lambda f: (f / "diagnosis.json").write_text('{"misfit": {}}'), "diagnosis"),
    ],
)
def test_malformed_folder_one_line_nothing_written(setup, expected, updated, tmp_path, capsys):
    folder = tmp_path / "bad"
    folder.mkdir()
    if "diagnosis" in expected:  # a complete update beside the bad diagnosis
        for file in updated[1].iterdir():
            if file.is_file() and file.name != "diagnosis.json":
                shutil.copy(file, folder / file.name)
    setup(folder)
    before = digest(folder)
    code, _, err = run_cli(capsys, "report", folder)
    assert code == 1 and err.count("\n") == 1 and err.startswith("cre: error: "), err
    assert expected in err
    assert digest(folder) == before


def test_missing_folder(capsys, tmp_path):
    code, _, err = run_cli(capsys, "report", tmp_path / "nowhere")
    assert code == 1 and "no such results folder" in err
    assert not (tmp_path / "nowhere").exists()


def test_diagnose_writes_the_contract_beside_the_update(updated, capsys, monkeypatch, tmp_path):
    study, out = updated
    folder = tmp_path / "results"
    shutil.copytree(out, folder)
    (folder / "diagnosis.json").unlink()
    seen = {}

    def run_diagnose(study, folder, progress=None, **kw):
        seen["study"], seen["folder"] = study, folder
        return DIAGNOSIS

    monkeypatch.setattr(diagnose_study, "run_diagnose", run_diagnose)
    code, _, err = run_cli(capsys, "diagnose", study, "-o", folder)
    assert code == 0, err
    # The diagnosis writes into a staging folder that replaces the results folder.
    assert seen["study"].path == study and seen["folder"].final == folder
    written = json.loads((folder / "diagnosis.json").read_text())
    assert written.pop("timing")["executor"] == "serial"
    assert written.pop("sha256") == {}  # the fake diagnosis wrote no other file
    assert written == DIAGNOSIS
    assert (folder / "checkpoints").is_dir()  # the update's checkpoints are kept
    # A result without the contract's keys is refused and not written.
    monkeypatch.setattr(
        diagnose_study, "run_diagnose", lambda study, folder, progress=None, **kw: {"misfit": 1.0}
    )
    (folder / "diagnosis.json").unlink()
    code, _, err = run_cli(capsys, "diagnose", study, "-o", folder)
    assert code == 1 and "diagnosis" in err
    assert not (folder / "diagnosis.json").exists()
