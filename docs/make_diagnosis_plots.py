"""Pictures of docs/diagnosis.md: a box with a hidden absorber on its ceiling.

python docs/make_diagnosis_plots.py
"""

import sys
import warnings
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).parents[1] / "tests"))
from helpers.diagnosis_cases import FLUID, measure, problem, setup  # noqa: E402

from cre.admittance import get_model  # noqa: E402
from cre.diagnosis.localize import localize  # noqa: E402
from cre.diagnosis.render import wall_figure
from cre.diagnosis.revisions import RevisionHistory
from cre.diagnosis.suggest import suggest

warnings.simplefilter("ignore")
out = Path(__file__).parent / "img"
s = setup("box", 0, n_sensors=10, n_freqs=7)
adm = s.nominal()
miki = get_model("miki")
adm["z1"] = lambda f: miki.admittance(f, FLUID, flow_resistivity=8e3, thickness=0.04)
measured, sigma = measure(s, adm, 0.02, 0)
pb = problem(s, measured, sigma)
state = pb.nominal_state(s.nominal())
loc = localize(pb, state)
wall_figure(pb.model, loc.facet_density, title="error density, hidden absorber on z1").savefig(
    out / "diagnosis-map.png", dpi=90
)
res = suggest(pb, state)
history = RevisionHistory(pb, state)
history.add(res.best)
history.figure().savefig(out / "diagnosis-revisions.png", dpi=90)
print(res.text)
print(np.round([r.normalized for r in history.revisions], 3))
