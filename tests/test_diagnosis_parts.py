"""The pieces of the diagnosis: the leak impedance against exact limits, effect
gradients against finite differences, and the compare / localize / render /
revision / diagnosis.json / command outputs."""

import json
import warnings

import numpy as np
import pytest
import scipy.special as sps
from helpers.diagnosis_cases import FLUID, measure, problem, setup

from cre import _core
from cre.admittance import ValidityRangeWarning, get_model
from cre.diagnosis.compare import compare
from cre.diagnosis.effects import BulkDamping, SoundSpeed, SourceGain
from cre.diagnosis.fitting import objective
from cre.diagnosis.leak import (
    END_CORRECTION,
    hole_impedance,
    leak_admittance,
    leak_admittance_and_derivative,
)
from cre.diagnosis.leak_effect import Leak
from cre.diagnosis.localize import localize
from cre.diagnosis.position import SensorPosition, source_candidates
from cre.diagnosis.render import export_vtu, wall_figure
from cre.diagnosis.report_json import diagnosis_dict
from cre.diagnosis.revisions import RevisionHistory
from cre.diagnosis.suggest import (
    check_candidates,
    explain,
    fit_candidates,
    rank_candidates,
    screen,
    suggest,
)
from cre.diagnosis.walls import Absorber, AdmittanceModelFor, Panel, SpreadLeak
from cre.fem.geometry import cabin_3d
from cre.fem.model import AcousticModel
from cre.fem.sources import NearSourceWarning, PointSource


def test_leak_end_correction_and_radiation_match_the_flanged_piston():
    # Exact flanged piston: Z/ρc = 1 − J1(2ka)/(ka) + j H1(2ka)/(ka); at ka ≪ 1
    # the hole's outer-end radiation resistance and mass correction follow.
    a, f = 0.005, 100.0
    k = 2 * np.pi * f / FLUID.sound_speed
    exact = 1 - sps.j1(2 * k * a) / (k * a) + 1j * sps.struve(1, 2 * k * a) / (k * a)
    assert np.isclose(exact.real, (k * a) ** 2 / 2, rtol=1e-3)
    assert np.isclose(exact.imag, k * END_CORRECTION * a, rtol=1e-3)


def test_leak_neck_matches_the_exact_tube_for_wide_holes():
    # Kirchhoff/Crandall: Z = jωρℓ / (1 − 2 J1(κa)/(κa J0(κa))), κ² = −jωρ/η.
    a, ell, f = 0.01, 0.02, 200.0
    w, rho, eta = 2 * np.pi * f, FLUID.density, FLUID.viscosity
    kap = np.sqrt(-1j * w * rho / eta)
    exact = 1j * w * rho * ell / (1 - 2 * sps.jv(1, kap * a) / (kap * a * sps.jv(0, kap * a)))
    z = hole_impedance(f, a, ell, FLUID)
    rs = np.sqrt(2 * w * rho * eta)
    ends = rs + rho * FLUID.sound_speed * (w / FLUID.sound_speed * a) ** 2 / 2
    neck = z - ends - 2j * w * rho * END_CORRECTION * a
    delta = np.sqrt(2 * eta / (rho * w))  # boundary layer, a/δ ≈ 60
    assert abs(neck.real - exact.real) < 3 * delta / a * exact.real
    assert np.isclose(neck.imag, exact.imag, rtol=3 * delta / a)


def test_leak_admittance_is_passive_vanishes_with_the_hole_and_has_its_derivative():
    f = np.linspace(20, 500, 30)
    assert np.all(leak_admittance(f, 1e-3, 1e-3, 0.5, FLUID).real > 0)
    assert np.max(np.abs(leak_admittance(f, 1e-9, 1e-3, 0.5, FLUID))) < 1e-7
    a, d = leak_admittance_and_derivative(f, 2e-3, 1e-3, 0.5, FLUID)
    h = 1e-9
    fd = (
        leak_admittance(f, 2e-3 + h, 1e-3, 0.5, FLUID)
        - leak_admittance(f, 2e-3 - h, 1e-3, 0.5, FLUID)
    ) / (2 * h)
    assert np.allclose(d, fd, rtol=1e-6)


@pytest.fixture(scope="module")
def box_case():
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", ValidityRangeWarning)
        s = setup("box", 2, n_sensors=8, n_freqs=4)
        adm = s.nominal()
        m = get_model("miki")
        adm["z1"] = lambda f: m.admittance(f, FLUID, flow_resistivity=9e3, thickness=0.04)
        measured, sigma = measure(s, adm, 0.02, 2)
        pb = problem(s, measured, sigma)
        yield s, pb, pb.nominal_state(s.nominal())


EFFECTS = [
    (lambda s: Absorber("z1"), [9000.0, 0.03]),
    (lambda s: Panel("y1"), [3.0, 300.0, 2e5]),
    (lambda s: Leak("y0", position=(0.43, 0.0, 0.27)), [2e-3]),
    (
        lambda s: AdmittanceModelFor(
            s.material,
            {p: get_model("miki-air-gap").fix(thickness=0.05) for p in s.material_patches},
        ),
        [1.2e4, 0.02],
    ),
    (lambda s: SoundSpeed(), [3.0]),
    (lambda s: BulkDamping(), [0.02]),
    (lambda s: SourceGain(1), [1.1, 5.0]),
    (lambda s: SpreadLeak("y0"), [2e-3]),
]


@pytest.mark.parametrize("k", range(len(EFFECTS)))
def test_effect_gradient_matches_finite_differences(box_case, k):
    s, pb, state = box_case
    make, x = EFFECTS[k]
    assert_gradient_matches_central_differences(pb, state, make(s), np.array(x))


@pytest.fixture(scope="module")
def point_source_case():
    """The box driven by a point source, with its measurements and nominal state."""
    s = setup("box", 3, n_sensors=8, n_freqs=3)
    s.loads = [(PointSource((0.2, 0.3, 0.25), 1e-4),)]
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", NearSourceWarning)
        measured, sigma = measure(s, s.nominal(), 0.02, 3)
        pb = problem(s, measured, sigma)
    return pb, pb.nominal_state(s.nominal())


@pytest.mark.parametrize("which", ["sensor", "source"])
def test_position_gradient_matches_finite_differences(point_source_case, which):
    pb, state = point_source_case
    effect = SensorPosition(pb, 2) if which == "sensor" else source_candidates(pb)[0]
    offset = np.array([0.012, -0.007, 0.004])
    assert_gradient_matches_central_differences(pb, state, effect, offset)


#: Accuracy of one evaluation of the objective, in units of its value's ulp:
#: Σe² sums squared residuals of solves with Z, accurate to a few tens of ulps
#: on these small models (largest seen here: 41 ulps of |Σe²| on the rounding
#: term of the difference quotient).
OBJECTIVE_ULPS = 100


def assert_gradient_matches_central_differences(pb, state, effect, x):
    """∂Σe²/∂θ of the fit objective against central differences at ``x``."""
    value, grad, _, _ = objective(pb, state, effect, x)
    for j in range(len(x)):
        # Step h = 1e-6 x: truncation O(h²) ≈ 1e-12 relative, so the 1e-6
        # holds where the component is not tiny; the rounding of the quotient,
        # OBJECTIVE_ULPS · ε · |Σe²| / h, is the absolute floor for components
        # that are (a component 1e-7 of the largest one, for instance).
        h = 1e-6 * abs(x[j])
        xp, xm = x.copy(), x.copy()
        xp[j] += h
        xm[j] -= h
        fd = (objective(pb, state, effect, xp)[0] - objective(pb, state, effect, xm)[0]) / (2 * h)
        rounding = OBJECTIVE_ULPS * np.finfo(float).eps * abs(value) / h
        assert np.isclose(grad[j], fd, rtol=1e-6, atol=rounding), (j, grad, fd, rounding)


@pytest.mark.parametrize("k", [0, 4, 6])
def test_joint_fit_gradient_matches_finite_differences(box_case, k):
    """A candidate fitted with the material's current model free (after an update):
    a wall, the air (whose density ratio scales the material's admittance) and a gain."""
    from cre.diagnosis.joint import WithMaterials

    s, pb, state = box_case
    make, x_effect = EFFECTS[k]
    material = AdmittanceModelFor(s.material, {p: s.material_model for p in s.material_patches})
    current = material.vector(s.material_values) * 1.1
    effect = WithMaterials(make(s), [material], [current])
    assert effect.n_counted == len(x_effect) < effect.n_params
    assert_gradient_matches_central_differences(
        pb, state, effect, np.concatenate([x_effect, current])
    )


def test_compare_localize_render_and_revisions(box_case, tmp_path):
    s, pb, state = box_case
    cmp = compare(pb, state)
    assert cmp.misfit.shape == (4, 8) and np.all(cmp.e2_normalized > 0)
    # The measurements carry noise of σ: a forward model off by only the hidden
    # absorber must be far above 1 in noise units somewhere.
    assert cmp.misfit.max() > 10
    loc = localize(pb, state)
    assert np.isclose(sum(loc.share.values()), 1.0)
    assert set(loc.share) == set(pb.patch_names)
    fig = wall_figure(pb.model, loc.facet_density, title="t")
    fig.savefig(tmp_path / "map.png")
    assert (tmp_path / "map.png").stat().st_size > 1000
    import meshio

    path = export_vtu(pb.model, loc.facet_density, tmp_path / "map.vtu")
    back = meshio.read(path)
    assert len(back.cell_data["error_density"][0]) == sum(
        len(v) for v in loc.facet_density.values()
    )
    history = RevisionHistory(pb, state)
    rev = history.add(Absorber("z1"), {"flow_resistivity": 9e3, "thickness": 0.04})
    assert rev.normalized < 0.1 * history.revisions[0].normalized
    history.figure().savefig(tmp_path / "rev.png")
    after = compare(pb, rev.state)
    assert after.misfit.mean() < 3.0  # at the truth: noise only, mean 1


def test_diagnosis_json_contract(box_case):
    s, pb, state = box_case
    res = suggest(pb, state, effects=[Absorber("z1"), SoundSpeed()])
    data = json.loads(json.dumps(diagnosis_dict(res, localize(pb, state))))
    keys = {"misfit", "localization", "candidates", "full_order_check", "answer", "suggested"}
    assert keys <= set(data)
    assert data["full_order_check"] == [] and data["check_rounds"] == []  # full order
    assert data["suggested"] == 0
    assert {"normalized", "noise_floor", "per_frequency", "per_sensor"} <= set(data["misfit"])
    for c in data["candidates"]:
        assert {
            "effect",
            "target",
            "misfit_after",
            "drop",
            "n_params",
            "parameters",
            "how_to_add",
            "description",
            "study_edits",
            "materials",
            "evidence",
            "size",
            "negligible",
        } <= set(c)
    assert data["answer"] == {"found": True, "label": "absorber on z1", "negligible": False}
    assert data["candidates"][0]["effect"] == "absorber"
    assert data["candidates"][0]["target"] == "z1"
    assert "[[material]]" in data["candidates"][0]["how_to_add"]


def test_screening_puts_the_hidden_absorbers_wall_first(box_case):
    s, pb, state = box_case
    found = screen(pb, state)
    assert found.walls[0].name == "z1"  # the absorber is hidden on z1
    assert "absorber on z1" in [e.label for e in found.effects]
    drops = [x.predicted_drop for x in found.screens]
    assert drops == sorted(drops, reverse=True)
    given = screen(pb, state, effects=[SoundSpeed()])
    assert [e.label for e in given.effects] == ["sound speed"] and not given.screens
    # The same evaluation of the same state twice: equal but for the order of the
    # core's threaded sums (a few ε).
    assert given.base.total == pytest.approx(found.base.total, rel=1e-12)


def test_suggest_stages_fit_rank_check_and_explain_alone(box_case):
    s, pb, state = box_case
    effects = [Absorber("z1"), SoundSpeed()]
    found = screen(pb, state, effects=effects)
    fitted = fit_candidates(pb, state, found)
    assert [f.effect.label for f in fitted.fits] == ["absorber on z1", "sound speed"]
    assert fitted.null is None and fitted.joint is None
    # At the truth's effect the misfit falls to the noise (floor: its expectation).
    assert fitted.fits[0].total < 1.5 * found.base.total_floor < fitted.fits[1].total
    ranked = rank_candidates(pb, state, found, fitted, pairs=False)
    assert ranked.candidates[0].effect.label == "absorber on z1"
    assert ranked.candidates[0].evidence > 10.0
    assert check_candidates(pb, ranked) == []  # full order: nothing to check
    answer = explain(pb, found, ranked)
    assert answer.best is ranked.candidates[0] and not answer.negligible
    assert answer.normalized == pytest.approx(found.base.total / found.base.total_floor)
    whole = suggest(pb, state, effects=effects, pairs=False, n_uncertain=0)
    assert whole.text == answer.text


def test_run_diagnose_on_the_example_study(tmp_path):
    from cre.commands.diagnose_study import run_diagnose
    from cre.study._examples import write_example_study

    study = write_example_study(
        tmp_path / "in", mesh_size=0.25, order=1, freqs=np.arange(50.0, 351.0, 25.0)
    )
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        data = run_diagnose(study, tmp_path / "out")
    on_disk = json.loads((tmp_path / "out" / "diagnosis.json").read_text())
    assert on_disk["misfit"] == data["misfit"]
    assert (tmp_path / "out" / "diagnosis-error-map.png").exists()
    assert (tmp_path / "out" / "diagnosis-error-map.vtu").exists()
    # The example's data come from its own nominal materials: nothing is missing.
    assert data["misfit"]["normalized"] < 2.0


def test_study_diagnosis_on_a_reduced_basis_matches_the_full_order_one(tmp_path):
    from cre.commands.diagnose_study import problem_from_study
    from cre.reduced import ReducedCreFunctional
    from cre.study import load_study
    from cre.study._examples import write_example_study

    study = load_study(
        write_example_study(tmp_path, mesh_size=0.25, order=1, freqs=np.arange(50.0, 351.0, 50.0))
    )
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        full, state, _ = problem_from_study(study, reduced=False)
        red, state_r, _ = problem_from_study(study, reduced=True)
    assert isinstance(red.functional, ReducedCreFunctional)
    assert not isinstance(full.functional, ReducedCreFunctional)
    # Certified at the nominal state: e² within the default 1 % at every frequency.
    e_full, e_red = full.evaluate(state).e2, red.evaluate(state_r).e2
    assert np.allclose(e_red, e_full, rtol=0.01)


def test_frequencies_evaluated_on_threads_give_the_same_bits_as_one_after_the_other(box_case):
    s, pb, state = box_case
    before = _core.num_threads()
    _core.set_num_threads(2)
    try:
        assert pb._frequency_threads(pb.functional) == 2
        together = pb.evaluate(state, fields=True)
    finally:
        _core.set_num_threads(before)
    for i, a in enumerate(together.results):
        b = pb.evaluate_at(i, state, fields=True)
        assert a.frequency == b.frequency and np.array_equal(a.e2, b.e2)
        assert np.array_equal(a.pressure, b.pressure)
        assert all(np.array_equal(a.grad_patch[p], b.grad_patch[p]) for p in a.grad_patch)


def test_only_small_models_evaluate_their_frequencies_on_threads(box_case):
    _, pb, _ = box_case
    assert pb.model._core.calls_on_one_thread()
    big = AcousticModel(cabin_3d(mesh_size=0.38), order=2, fluid=FLUID)  # 103k factor entries
    assert not big._core.calls_on_one_thread()


def test_a_negligible_candidate_fitted_with_the_materials_is_described_with_them(box_case):
    """ "Nothing worth adding" names the negligible candidate with the materials
    re-fitted beside it: its description needs their values as well as its own."""
    from cre.diagnosis.fitting import Fit
    from cre.diagnosis.joint import WithMaterials
    from cre.diagnosis.ranking import Candidate
    from cre.diagnosis.settings import Resolution
    from cre.diagnosis.words import answer

    s, pb, state = box_case
    material = AdmittanceModelFor(s.material, {p: s.material_model for p in s.material_patches})
    current = material.vector(s.material_values)
    effect = WithMaterials(SoundSpeed(), [material], [current])
    values = effect.values(np.concatenate([[0.01], current]))
    fit = Fit(effect, values, {}, state, None, 0, 0.0, True)
    negligible = Candidate(fit, 1.1, 0.01, 0.5, 0.0, evidence=20.0, size=0.02)
    text = answer(1.2, [negligible], None, True, None, Resolution(), min_evidence=10.0)
    assert "physically negligible" in text
    assert f"materials re-fitted with it: {material.describe(material.values(current))}" in text


def test_a_pair_with_a_negligible_part_answers_its_other_part(box_case):
    """An absorber beside a temperature change of a few hundredths of a kelvin (what
    absorbs a truth's own dispersion): the pair is negligible as a whole, yet its
    absorber matters, and the answer is the absorber fitted alone, with the
    confidence of both and the negligible part named."""
    from cre.diagnosis.fitting import Fit
    from cre.diagnosis.pairs import Combined, significant_part
    from cre.diagnosis.ranking import Candidate
    from cre.diagnosis.settings import Resolution
    from cre.diagnosis.words import answer

    s, pb, state = box_case
    resolution = Resolution()
    absorber = {"flow_resistivity": 9e3, "thickness": 0.04}
    pair = Combined(Absorber("z1"), SoundSpeed())
    both = pair.values(pair.join(absorber, {"temperature_change": 0.05}))

    def candidate(effect, values, normalized, probability):
        fit = Fit(effect, values, {}, state, None, 0, 0.0, True)
        c = Candidate(fit, normalized, 0.99, 0.99, 0.0, probability, evidence=1e4)
        c.size = effect.relative_size(pb, state, values, resolution)
        return c

    top = candidate(pair, both, 0.87, 0.7)
    alone = candidate(Absorber("z1"), absorber, 1.3, 0.25)
    assert top.negligible and not alone.negligible
    part, values = significant_part(pb, state, top, resolution)
    assert part.label == "absorber on z1" and values == absorber
    # Both parts negligible, or both mattering: no part stands for the pair.
    small = candidate(
        pair,
        pair.values(
            pair.join({"flow_resistivity": 9e3, "thickness": 1e-5}, {"temperature_change": 0.05})
        ),
        0.9,
        0.5,
    )
    assert small.size < 1 and significant_part(pb, state, small, resolution) is None
    big = candidate(pair, pair.values(pair.join(absorber, {"temperature_change": 3.0})), 0.9, 0.5)
    assert not big.negligible and significant_part(pb, state, big, resolution) is None
    text = answer(40.0, [top, alone], alone, True, None, resolution, min_evidence=10.0)
    assert "Found: absorber on z1" in text
    assert "probability 0.95 among" in text
    assert "sound speed is physically negligible (below 0.5 K)" in text
