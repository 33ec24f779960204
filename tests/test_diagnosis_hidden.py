"""Hidden effects: synthetic measurements from a reference model with one effect the
user's model lacks (2 % noise, 10 microphones, random target and values under
fixed seeds); ``suggest`` must rank it first, on the right target, recover its
parameters within their 99 % intervals (about a dozen parameters are checked,
so 95 % ones would miss one by chance), and leave a misfit within 2× the noise
floor once it is added."""

import warnings

import numpy as np
import pytest
from helpers.diagnosis_cases import FLUID, measure, problem, setup

from cre.admittance import ValidityRangeWarning, get_model, panel_model
from cre.diagnosis.leak import leak_admittance
from cre.diagnosis.self_check import CHECK_TOLERANCE  # the full-order check's agreement
from cre.diagnosis.suggest import suggest
from cre.fem.fluid import Fluid

NOISE = 0.02


@pytest.fixture(autouse=True)
def _quiet():
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", ValidityRangeWarning)
        yield


def _hidden(kind, s, rng):
    """Reference admittances and settings with a hidden effect of ``kind``, and the truth."""
    adm = s.nominal()
    extra, truth, target = {}, {}, None
    if kind in ("absorber", "panel", "leak"):
        target = str(rng.choice(s.rigid))
    if kind == "absorber":
        truth = {
            "flow_resistivity": float(np.exp(rng.uniform(np.log(5e3), np.log(3e4)))),
            "thickness": float(rng.uniform(0.02, 0.08)),
        }
        m = get_model("miki")
        adm[target] = lambda f: m.admittance(f, FLUID, **truth)
    elif kind == "panel":
        mass, f0 = float(rng.uniform(2.0, 8.0)), float(rng.uniform(110.0, 240.0))
        truth = {
            "mass": mass,
            "resistance": float(np.exp(rng.uniform(np.log(80), np.log(400)))),
            "stiffness": mass * (2 * np.pi * f0) ** 2,
        }
        adm[target] = lambda f: panel_model().admittance(f, FLUID, **truth)
    elif kind == "leak":
        truth = {"area": float(np.exp(rng.uniform(np.log(2e-3), np.log(6e-3))))}
        area = s.model.patch_area(target)
        adm[target] = lambda f: leak_admittance(f, truth["area"], 1e-3, area, FLUID)
    elif kind == "admittance_model":
        target = s.material
        truth = {
            "flow_resistivity": float(np.exp(rng.uniform(np.log(8e3), np.log(3e4)))),
            "air_gap_thickness": float(rng.uniform(0.02, 0.06)),
        }
        m = get_model("miki-air-gap").fix(thickness=0.05)
        for p in s.material_patches:
            adm[p] = lambda f, m=m: m.admittance(f, FLUID, **truth)
    elif kind == "sound_speed":
        dt = float(rng.choice([-1, 1]) * rng.uniform(5.0, 12.0))
        truth = {"temperature_change": dt}
        extra["fluid"] = Fluid.air(20.0 + dt)
    elif kind == "bulk_damping":
        truth = {"loss_factor": float(rng.uniform(0.02, 0.06))}
        extra["sound_speed"] = FLUID.sound_speed * np.sqrt(1 + 1j * truth["loss_factor"])
    elif kind == "source_gain":
        truth = {
            "magnitude": float(rng.choice([0.8, 1.2]) * rng.uniform(0.95, 1.05)),
            "phase": float(rng.uniform(-20.0, 20.0)),
        }
        extra["gain"] = truth["magnitude"] * np.exp(1j * np.deg2rad(truth["phase"]))
    return adm, extra, truth, target


def _alternatives(s):
    return {
        s.material: [
            {p: get_model("miki-air-gap").fix(thickness=0.05) for p in s.material_patches},
            {p: get_model("wilson-1").fix(thickness=0.05) for p in s.material_patches},
        ]
    }


def run_case(kind, seed, geometry="box", reduced=False):
    s = setup(geometry, seed, n_sensors=10, n_freqs=7 if geometry == "box" else 5)
    rng = np.random.default_rng(seed)
    adm, extra, truth, target = _hidden(kind, s, rng)
    measured, sigma = measure(s, adm, NOISE, seed, **extra)
    pb = problem(s, measured, sigma, reduced=reduced)
    state = pb.nominal_state(s.nominal())
    res = suggest(pb, state, material_models=_alternatives(s))
    return res, truth, target


KINDS = [
    "absorber",
    "panel",
    "leak",
    "admittance_model",
    "sound_speed",
    "bulk_damping",
    "source_gain",
]


@pytest.mark.parametrize("kind", KINDS)
def test_hidden_effect_is_found_on_the_box(kind):
    seed = 11 + KINDS.index(kind)
    res, truth, target = run_case(kind, seed)
    ranked = [(c.effect.label, round(c.normalized, 2)) for c in res.candidates[:4]]
    print(kind, truth, res.normalized, ranked, res.best and res.best.fit.ci95)
    # The hidden effect must matter, or the test would test nothing.
    assert res.normalized > 5.0
    best = res.best
    assert best is not None, res.text
    assert best.effect.kind == kind, ranked
    assert best.effect.target == target
    for name, value in truth.items():
        lo, hi = best.fit.interval(0.99)[name]
        assert lo <= value <= hi, (name, value, (lo, hi), best.fit.values[name])
    assert best.normalized < 2.0


@pytest.mark.parametrize(("kind", "geometry"), [("absorber", "cabin"), ("sound_speed", "box")])
def test_hidden_effect_is_found_on_a_reduced_basis(kind, geometry):
    seed = 3 if geometry == "cabin" else 11 + KINDS.index(kind)
    full, truth, target = run_case(kind, seed, geometry)
    res, _, _ = run_case(kind, seed, geometry, reduced=True)
    best = res.best
    assert best is not None, res.text
    assert (best.effect.kind, best.effect.target) == (full.best.effect.kind, target)
    assert best.effect.kind == kind
    for name, value in truth.items():
        lo, hi = best.fit.interval(0.99)[name]
        assert lo <= value <= hi, (name, value, (lo, hi))
        # The same answer as the full-order diagnosis, well inside its interval.
        lo_f, hi_f = full.best.fit.interval(0.95)[name]
        assert abs(best.fit.values[name] - full.best.fit.values[name]) < 0.1 * (hi_f - lo_f)
    assert best.normalized < 2.0
    # The reduced answer is checked against the full-order CRE, and it holds.
    assert len(res.full_order_check) == 2
    for _, e2_red, e2_full in res.full_order_check:
        assert e2_red == pytest.approx(e2_full, rel=CHECK_TOLERANCE)
    assert "checked against the full-order CRE" in res.text


def test_no_hidden_effect_gets_no_suggestion():
    s = setup("box", 5, n_sensors=10, n_freqs=7)
    measured, sigma = measure(s, s.nominal(), NOISE, 5)
    pb = problem(s, measured, sigma)
    res = suggest(pb, pb.nominal_state(s.nominal()), material_models=_alternatives(s))
    print(res.text)
    assert res.normalized < 2.0
    assert res.best is None
    assert "nothing worth adding" in res.text


def test_hidden_effect_is_found_in_the_cabin():
    res, truth, target = run_case("absorber", 3, geometry="cabin")
    print(truth, target, res.normalized, [(c.effect.label, c.normalized) for c in res.candidates])
    assert res.normalized > 5.0
    assert res.best is not None and res.best.effect.kind == "absorber"
    assert res.best.effect.target == target
    for name, value in truth.items():
        lo, hi = res.best.fit.interval(0.99)[name]
        assert lo <= value <= hi, (name, value, (lo, hi))
    assert res.best.normalized < 2.0


def test_two_hidden_effects_are_found_together():
    # An absorber and a source gain at once: no single effect reaches the noise, so
    # the pair is fitted and suggested; once it is added, nothing is left to add.
    from cre.diagnosis.revisions import RevisionHistory

    s = setup("box", 21, n_sensors=12, n_freqs=7)
    rng = np.random.default_rng(21)
    adm, _, truth_a, target = _hidden("absorber", s, rng)
    measured, sigma = measure(s, adm, NOISE, 21, gain=1.15 * np.exp(0.25j))
    pb = problem(s, measured, sigma)
    history = RevisionHistory(pb, pb.nominal_state(s.nominal()))
    res = suggest(pb, history.current.state)
    assert res.best is not None, res.text
    print(res.best.effect.label, res.best.normalized, res.best.fit.values)
    assert set(res.best.effect.kind.split("+")) == {"absorber", "source_gain"}
    assert res.best.effect.target == target
    assert res.best.normalized < 2.0
    history.add(res.best)
    final = suggest(pb, history.current.state)
    assert final.best is None, final.text


def test_a_reduced_basis_that_fails_at_the_suggested_state_repairs_itself_or_says_so():
    # Candidate patches with no boundary sketch: certified at the nominal
    # state, but not where an absorber is added; the full-order check shows it.
    from cre.diagnosis.problem import Problem
    from cre.reduced import build_basis
    from cre.update import certified_functional

    s = setup("box", 11, n_sensors=10, n_freqs=7)
    adm, extra, truth, target = _hidden("absorber", s, np.random.default_rng(11))
    measured, sigma = measure(s, adm, NOISE, 11, **extra)

    def poor_problem():
        basis = build_basis(
            s.model, (s.freqs[0], s.freqs[-1]), sensors=s.sensors, patches=s.material_patches
        )
        basis.add_patches(s.model.patch_names, patch_vectors=0)
        fx, done = certified_functional(
            s.model,
            s.sensors,
            s.loads,
            {s.material: s.material_patches},
            s.freqs,
            measured,
            fixed=s.nominal(),
            basis=basis,
            sigma=sigma,
        )
        assert done.converged
        return Problem(fx, s.freqs, measured)

    # Without enrichments allowed, the answer says the ranking cannot be trusted.
    pb = poor_problem()
    state = pb.nominal_state(s.nominal())
    alone = suggest(pb, state, material_models=_alternatives(s), check_rounds=0, pairs=False)
    print(alone.full_order_check)
    assert alone.full_order_agrees is False
    assert "WARNING" in alone.text and "cannot be trusted" in alone.text
    # With them, the check repairs itself: the basis is enriched at the leading
    # candidates' states until the reduced e² agrees with the full-order one within 1 %.
    pb = poor_problem()
    res = suggest(pb, pb.nominal_state(s.nominal()), material_models=_alternatives(s))
    print([(r.basis_size, r.worst) for r in res.check_rounds])
    assert not res.check_rounds[0].agrees and len(res.check_rounds) > 1
    assert res.full_order_agrees and res.check_rounds[-1].worst < 0.01
    for _, _, e2_red, e2_full in res.check_rounds[-1].rows:
        assert e2_red == pytest.approx(e2_full, rel=CHECK_TOLERANCE)
    assert (res.best.effect.kind, res.best.effect.target) == ("absorber", target)
    assert "WARNING" not in res.text
