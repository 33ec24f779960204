"""The loop from the command line: cre update, cre diagnose --revise, cre update of the
revision, its diagnosis (nothing more to add), cre report; the misfit falls from one
revision to the next and the report lists the revisions in order with their misfits."""

import json
import re
import warnings

import numpy as np
import pytest
import tomllib

from cre.cli import main
from cre.study._examples import write_example_study


def run(capsys, *argv):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        code = main([str(a) for a in argv])
    out, err = capsys.readouterr()
    assert code == 0, err
    return out


@pytest.fixture(scope="module")
def loop(tmp_path_factory):
    """The example study without its carpet (the data have one), updated, diagnosed
    with --revise, the revision updated, and the report of the results folder."""
    folder = tmp_path_factory.mktemp("loop")
    study = write_example_study(folder, mesh_size=0.25, order=1, freqs=np.arange(50.0, 351.0, 25.0))
    text = study.read_text()
    start = text.index('[[material]]\nname = "carpet"')
    end = text.index("[measurements]")
    study.write_text(text[:start] + text[end:])
    return study, folder / "results"


def test_update_diagnose_revise_update_report(loop, capsys):
    study, out = loop
    run(capsys, "update", study, "-o", out)
    said = run(capsys, "diagnose", study, "-o", out, "--revise")
    diagnosis = json.loads((out / "diagnosis.json").read_text())
    best = diagnosis["candidates"][diagnosis["suggested"]]
    assert (best["effect"], best["target"]) == ("absorber", "floor")
    rev2 = study.with_name(f"{study.stem}-rev2.toml")
    assert rev2.is_file()
    # The command that updates it is printed, and it is the one that works.
    assert f"cre update {rev2}" in said
    revised = tomllib.loads(rev2.read_text())
    assert revised["revision"]["number"] == 2 and revised["revision"]["of"] == study.name
    # The materials' updated values are the revision's nominal ones.
    update1 = json.loads((out / "update.json").read_text())
    headliner = [m for m in revised["material"] if m["name"] == "headliner"][0]
    best_model = update1["stage2"]["headliner"]["best"]
    assert headliner["models"][0] == best_model
    run(capsys, "update", rev2)
    folder2 = (rev2.parent / revised["output"]["folder"]).resolve()
    assert folder2.parent == out.resolve()
    update2 = json.loads((folder2 / "update.json").read_text())
    e1, e2 = update1["misfit"]["updated"]["e2"], update2["misfit"]["updated"]["e2"]
    assert e2 < 0.5 * e1
    # Starting from the revision's nominal values (revision 1's updated ones and the
    # diagnosed absorber) is already better than revision 1 was at its own start.
    assert update2["misfit"]["nominal"]["e2"] < update1["misfit"]["nominal"]["e2"]
    # With the carpet added nothing is missing: no third revision is written.
    said = run(capsys, "diagnose", rev2, "--revise")
    assert "no effect is suggested, so no revision was written" in said
    assert not study.with_name(f"{study.stem}-rev3.toml").exists()
    # A revision is never overwritten.
    code = main(["diagnose", str(study), "-o", str(out), "--force", "--revise"])
    assert code == 1 and "already exists" in capsys.readouterr().err
    run(capsys, "report", out)
    html = (out / "report.html").read_text()
    assert "The error across revisions" in html
    section = html[html.index("The error across revisions") :]
    rows = re.findall(r"<tr>(.*?)</tr>", section, re.S)
    names = [re.sub(r"<[^>]+>", " ", r).split()[0] for r in rows[1:3]]
    assert names == [out.name, folder2.name]
    assert best["effect"] in rows[2]
    with capsys.disabled():
        print(
            "\nupdated e² of revision 1 and 2:",
            e1,
            e2,
            "; nominal e² of revision 2:",
            update2["misfit"]["nominal"]["e2"],
            "; of revision 1:",
            update1["misfit"]["nominal"]["e2"],
        )
