"""Layer formulas: paper (6) and (7), their limits, stacking, air gaps and panels."""

import numpy as np
import pytest

import cre.admittance as ad
from cre.fem.fluid import Fluid

FLUID = Fluid()
FREQS = np.geomspace(20.0, 8000.0, 60)
MEDIA = {
    "delany-bazley": dict(flow_resistivity=2e4),
    "miki": dict(flow_resistivity=2e4),
    "wilson": dict(porosity=0.96, tortuosity=1.3, flow_resistivity=2e4, shape_factor=1.4),
    "wilson-1": dict(flow_resistivity=2e4),
    "jca": dict(
        porosity=0.96,
        tortuosity=1.3,
        flow_resistivity=2e4,
        viscous_length=9e-5,
        thermal_length=2e-4,
    ),
}
pytestmark = pytest.mark.filterwarnings("ignore::cre.admittance.ValidityRangeWarning")


def _medium(name):
    return ad.equivalent_fluid(name, FREQS, fluid=FLUID, **MEDIA[name])


@pytest.mark.parametrize("name", sorted(MEDIA))
def test_rigid_backing_is_the_infinite_impedance_limit_of_paper_6(name):
    medium, d = _medium(name), 0.03
    rigid = ad.rigid_backed_impedance(medium, d)
    # An infinite backing impedance is exactly paper (7) (up to rounding).
    np.testing.assert_allclose(ad.layer_impedance(medium, d, np.inf), rigid, rtol=1e-12)
    # For a finite Z_n0, (6) = (7) (1 + j Z_c t/Z_n0) / (1 + Z_c/(j Z_n0 t)), t = tan Γd:
    # the relative gap is first order in 1/Z_n0, bounded by (|Z_c t| + |Z_c/t|)/|Z_n0|.
    zc, t = medium.characteristic_impedance, np.tan(medium.propagation_constant * d)
    first_order = np.abs(zc * t) + np.abs(zc / t)
    for scale in (1e4, 1e6, 1e8):
        z0 = scale * FLUID.impedance
        gap = np.abs(ad.layer_impedance(medium, d, z0) / rigid - 1)
        assert np.all(gap <= 1.01 * first_order / z0 + 1e-13)
        assert np.max(gap) > 0.1 * np.max(first_order) / z0  # the bound is not vacuous


@pytest.mark.parametrize("name", sorted(MEDIA))
def test_zero_thickness_limit_is_the_backing_impedance(name):
    medium = _medium(name)
    z0 = FLUID.impedance * (0.8 - 1.7j)
    # Z_n − Z_n0 = j d (Z_c Γ − Z_n0² Γ/Z_c) + O(d²): first order in d.
    rate = np.abs(
        medium.propagation_constant
        * (medium.characteristic_impedance - z0**2 / medium.characteristic_impedance)
    )
    gaps = []
    for d in (1e-5, 1e-6, 1e-7):
        gap = np.abs(ad.layer_impedance(medium, d, z0) - z0)
        assert np.all(gap <= 1.01 * rate * d + 1e-9 * abs(z0))
        gaps.append(np.max(gap))
    assert gaps[0] / gaps[1] == pytest.approx(10.0, rel=0.01)  # linear convergence


@pytest.mark.parametrize("name", sorted(MEDIA))
def test_two_identical_layers_equal_one_layer_of_summed_thickness(name):
    layer = ad.PorousLayer(0.02, name, MEDIA[name])
    thick = ad.PorousLayer(0.05, name, MEDIA[name])
    thin = ad.PorousLayer(0.03, name, MEDIA[name])
    one = ad.surface_impedance(FREQS, [thick], fluid=FLUID)
    # tan addition theorem: rounding only.
    np.testing.assert_allclose(
        ad.surface_impedance(FREQS, [layer, thin], fluid=FLUID), one, rtol=1e-10
    )
    np.testing.assert_allclose(
        ad.surface_impedance(FREQS, [thin, layer], fluid=FLUID), one, rtol=1e-10
    )
    # And on an impedance backing as well.
    zb = FLUID.impedance * (2.0 - 3.0j)
    np.testing.assert_allclose(
        ad.surface_impedance(FREQS, [layer, thin], backing=zb, fluid=FLUID),
        ad.surface_impedance(FREQS, [thick], backing=zb, fluid=FLUID),
        rtol=1e-10,
    )


@pytest.mark.parametrize("name", sorted(MEDIA))
def test_stack_of_one_layer_is_paper_7_and_paper_6(name):
    medium, d = _medium(name), 0.04
    layer = [ad.PorousLayer(d, name, MEDIA[name])]
    np.testing.assert_allclose(
        ad.surface_impedance(FREQS, layer, fluid=FLUID),
        ad.rigid_backed_impedance(medium, d),
        rtol=1e-12,
    )
    zb = np.full(FREQS.shape, FLUID.impedance * (0.5 + 2.0j))
    np.testing.assert_allclose(
        ad.surface_impedance(FREQS, layer, backing=zb, fluid=FLUID),
        ad.layer_impedance(medium, d, zb),
        rtol=1e-12,
    )
    # Paper (6) written literally, with cotangents, as a check of the admittance form.
    zc, cot = medium.characteristic_impedance, 1 / np.tan(medium.propagation_constant * d)
    literal = zc * (zc - 1j * zb * cot) / (zb - 1j * zc * cot)
    np.testing.assert_allclose(ad.layer_impedance(medium, d, zb), literal, rtol=1e-12)


def test_air_gap_on_rigid_wall_is_a_lossless_quarter_wave_resonator():
    d = 0.1
    z = ad.surface_impedance(FREQS, [ad.AirGap(d)], fluid=FLUID)
    k = 2 * np.pi * FREQS / FLUID.sound_speed
    np.testing.assert_allclose(z, -1j * FLUID.impedance / np.tan(k * d), rtol=1e-12)
    np.testing.assert_allclose(ad.absorption_coefficient(z, FLUID), 0.0, atol=1e-12)


def test_panel_alone_and_in_series():
    m, r, k = 2.5, 300.0, 4e5
    zp = ad.panel_impedance(FREQS, m, r, k)
    w = 2 * np.pi * FREQS
    np.testing.assert_allclose(zp, 1j * w * m + r + k / (1j * w), rtol=1e-14)
    zb = FLUID.impedance * (1.0 + 0.5j)
    # Impervious panel: same velocity on both faces, impedances add.
    np.testing.assert_allclose(
        ad.surface_impedance(FREQS, [ad.Panel(m, r, k)], backing=zb, fluid=FLUID),
        zp + zb,
        rtol=1e-12,
    )
    # On a rigid wall the panel cannot move.
    np.testing.assert_array_equal(ad.surface_admittance(FREQS, [ad.Panel(m, r, k)]), 0.0)


def test_limp_panel_on_air_cavity_resonates_at_the_mass_air_frequency():
    m, depth = 0.5, 0.05
    freqs = np.linspace(50.0, 400.0, 3501)
    z = ad.surface_impedance(freqs, [ad.Panel(m), ad.AirGap(depth)], fluid=FLUID)
    # Im Z = ωm − ρc cot(kD) vanishes at the resonance; for kD ≪ 1 it is
    # f0 = sqrt(ρc²/(mD))/(2π), and the exact root is a little lower
    # (cot x < 1/x), by a relative amount of order (k0 D)²/6.
    f0 = np.sqrt(FLUID.bulk_modulus / (m * depth)) / (2 * np.pi)
    root = freqs[np.argmin(np.abs(z.imag))]
    k0d = 2 * np.pi * f0 * depth / FLUID.sound_speed
    assert f0 * (1 - k0d**2 / 3) <= root <= f0


def test_absorption_and_reflection():
    z = FLUID.impedance * np.array([1.0, 2.0 - 1.0j, 0.3 + 4.0j, 1e-3 + 0j])
    r = ad.reflection_coefficient(z, FLUID)
    np.testing.assert_allclose(ad.absorption_coefficient(z, FLUID), 1 - np.abs(r) ** 2, atol=1e-14)
    np.testing.assert_allclose(
        ad.absorption_from_admittance(1 / z, FLUID), 1 - np.abs(r) ** 2, atol=1e-14
    )
    assert ad.absorption_coefficient(FLUID.impedance, FLUID) == pytest.approx(1.0, abs=1e-15)
    assert ad.absorption_from_admittance(0.0, FLUID) == 0.0  # rigid wall
    np.testing.assert_allclose(
        ad.normalized_admittance(1 / z, FLUID), FLUID.impedance / z, rtol=1e-15
    )
