"""Mass model of SPEC §2: the three payload readings and the Cornelisse ratios."""

import warnings

import numpy as np
import pytest

from ascent_jax import MassRatioWarning, Vehicle


def test_default_reading_is_payload_in_stage3_with_spec_masses():
    v = Vehicle.from_shares(warn=False)
    np.testing.assert_allclose(v.propellant_kg, [9318.4, 768.0, 113.6], rtol=1e-14)
    np.testing.assert_allclose(v.structure_kg, [2329.6, 192.0, 28.4], rtol=1e-14)
    np.testing.assert_allclose(v.liftoff_mass_kg, 12_800.0, rtol=1e-14)
    np.testing.assert_allclose(v.sub_rocket_mass_kg, [12_800.0, 1152.0, 192.0], rtol=1e-14)


def test_payload_on_top_adds_the_payload():
    v = Vehicle.from_shares(reading="payload_on_top", warn=False)
    np.testing.assert_allclose(v.liftoff_mass_kg, 12_850.0, rtol=1e-14)
    np.testing.assert_allclose(v.propellant_kg + v.structure_kg, [11648.0, 960.0, 192.0])


def test_payload_in_total_shares_the_rest():
    v = Vehicle.from_shares(reading="payload_in_total", warn=False)
    np.testing.assert_allclose(v.liftoff_mass_kg, 12_800.0, rtol=1e-14)
    np.testing.assert_allclose(v.propellant_kg + v.structure_kg,
                               np.array([0.91, 0.075, 0.015]) * 12_750.0, rtol=1e-14)


def test_cornelisse_ratios_by_hand():
    r = Vehicle.from_shares(warn=False).ratios()
    # Stage 1: m0 = 12800, carried = 1152, m_p = 9318.4, empty = 3481.6.
    np.testing.assert_allclose(r.PR, [1152 / 12800, 192 / 1152, 50 / 192], rtol=1e-14)
    np.testing.assert_allclose(r.PrR, [9318.4 / 12800, 768 / 1152, 113.6 / 192], rtol=1e-14)
    np.testing.assert_allclose(r.SE, [0.2, 0.2, 0.2], rtol=1e-14)
    np.testing.assert_allclose(r.MR, [12800 / 3481.6, 1152 / 384, 192 / 78.4], rtol=1e-14)


def test_warns_but_does_not_refuse_out_of_range_ratios():
    # Stage 3 carries 50 kg on 192 kg: PR = 0.26 > 0.2. Asked for, the check says so.
    with pytest.warns(MassRatioWarning, match="stage 3: PR"):
        v = Vehicle.from_shares(warn=True)
    assert v.liftoff_mass_kg == 12_800.0
    # A vehicle off the defaults is checked without being asked (PR = 60/192 = 0.31).
    with pytest.warns(MassRatioWarning, match="stage 3: PR"):
        Vehicle.from_shares(payload_kg=60.0)
    with pytest.warns(MassRatioWarning, match="stage 3: PR"):
        Vehicle.from_shares(total_mass_kg=12_000.0)


def test_the_defaults_do_not_warn():
    # The study's own vehicle is known to leave the PR range (docs/model.md, "Vehicle"); the
    # README's tour starts with it, and its first line must not warn.
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        assert Vehicle.from_shares().liftoff_mass_kg == 12_800.0
        Vehicle.from_shares(12_800.0, (0.91, 0.075, 0.015), 0.2, 50.0)
        Vehicle.from_shares(warn=False)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        Vehicle.from_shares(payload_kg=30.0)  # PR = 30/192 = 0.156: in range, no warning


@pytest.mark.parametrize(
    "kwargs, field",
    [
        (dict(total_mass_kg=-1.0), "total_mass_kg"),
        (dict(shares=(0.9, 0.05, 0.01)), "shares"),
        (dict(shares=(0.9, 0.1)), "shares"),
        (dict(structural_efficiency=1.2), "structural_efficiency"),
        (dict(payload_kg=500.0), "payload_kg"),
        (dict(payload_kg=-5.0), "payload_kg"),
        (dict(reading="payload_somewhere"), "reading"),
    ],
)
def test_bad_mass_model_input_names_the_field(kwargs, field):
    with pytest.raises(ValueError, match=field):
        Vehicle.from_shares(warn=False, **kwargs)


def test_bad_direct_vehicle_names_the_field():
    with pytest.raises(ValueError, match="structure_kg"):
        Vehicle([1.0, 2.0, 3.0], [1.0, -2.0, 3.0])
    with pytest.raises(ValueError, match="reference_area_m2"):
        Vehicle([1.0, 2.0, 3.0], [1.0, 2.0, 3.0], reference_area_m2=-0.1)
