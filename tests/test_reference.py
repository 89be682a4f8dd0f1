"""The reference flight (SPEC §7) against the 2PBVP it flies, and the `reference` CLI."""

import json

import jax.numpy as jnp
import numpy as np
import pytest

import ascent_jax as aj
from ascent_jax.reference import REFERENCE_KEYS

from .helpers import run_cli

G0, MU, RE = 9.80665e-3, 398600.4418, 6378.14


@pytest.fixture(scope="module")
def solved():
    # tf = 400 s converges by Newton from the linear guess (SPEC §7: γ(0) ≈ 70° near here).
    sol = aj.solve_reference(400.0)
    assert bool(sol.ok), sol.message
    return sol, aj.reference_flight(sol, n_save=401)


@pytest.fixture(scope="module")
def coasting(solved):
    return aj.reference_flight(solved[0], n_save=401, after_exhaustion="coast")


def test_reference_flight_follows_the_bvp_path(solved):
    # With T = m u1* + D the SPEC §4 equations reduce to the 2PBVP's (r, v, γ) dynamics, so the
    # flight must retrace the extremal; u1* is a cubic through 2001 samples, hence 1e-8 in r
    # and 1e-7 in v, not 1e-12.
    sol, flight = solved
    traj = sol.evaluate(flight.t_s)
    np.testing.assert_allclose(flight.state.r_km, traj.r, rtol=1e-8)
    np.testing.assert_allclose(flight.state.V_kms, traj.v, rtol=1e-7)
    np.testing.assert_allclose(flight.state.gamma_rad, traj.gamma, atol=1e-7)
    np.testing.assert_allclose(flight.final.r_km, 6578.14, rtol=1e-8)
    np.testing.assert_allclose(flight.final.V_kms, 7.75439, rtol=1e-7)
    assert abs(float(flight.final.gamma_rad)) < 1e-7


def test_propellant_runs_out_and_a_coast_then_misses_the_target(solved, coasting):
    # With the catalogue-mean Isp the 113.6 kg of stage 3 run out before tf = 400 s; cutting the
    # thrust there leaves the vehicle short of the injection speed.
    _, flight = solved
    assert bool(flight.propellant_exhausted) and bool(coasting.propellant_exhausted)
    t_out = float(flight.burnout_t_s[2])
    assert 0.0 < t_out < 400.0
    np.testing.assert_allclose(coasting.burnout_t_s, flight.burnout_t_s, rtol=1e-12)
    powered = np.asarray(coasting.t_s) <= t_out
    np.testing.assert_allclose(np.asarray(coasting.state.V_kms)[powered],
                               np.asarray(flight.state.V_kms)[powered], rtol=1e-12)
    assert float(coasting.final.V_kms) < 7.75439 - 0.1
    assert float(np.max(np.asarray(coasting.thrust_kN)[~powered])) == 0.0
    # Past exhaustion the mass stays at the payload.
    np.testing.assert_allclose(flight.final.m_kg, 50.0, rtol=1e-12)


def test_reference_thrust_and_mass_bookkeeping(solved):
    _, flight = solved
    s = flight.state
    # T_ref = m u1 + D, with D recomputed here from SPEC §4's exponential atmosphere.
    area_km2 = np.pi * 0.55**2 / 4 * 1e-6  # the 0.55 m diameter of SPEC §4
    drag = 0.5 * 1.225e9 * jnp.exp(-(s.r_km - RE) / 7.2) * s.V_kms**2 * area_km2 * 0.5
    expected = s.m_kg * flight.u1_kms2 + drag
    np.testing.assert_allclose(flight.thrust_kN, expected, rtol=1e-12, atol=1e-12)
    # Mass only falls. Integrating ṁ = −T/(g0 Isp) independently, stage by stage, with the
    # structure dropped at each burnout, reproduces the simulated mass.
    m = np.asarray(s.m_kg)
    assert np.all(np.diff(m) <= 1e-9)
    vehicle = aj.Vehicle.from_shares(warn=False)
    isp = np.asarray(aj.catalogue_mean_isp())
    t = np.asarray(flight.t_s)
    thrust = np.asarray(flight.thrust_kN)
    stage = np.asarray(flight.stage)
    for n in range(3):
        sel = np.flatnonzero(stage == n + 1)
        inner = sel[1:]
        used = np.trapezoid(thrust[sel], t[sel]) / (9.80665e-3 * isp[n])
        # Trapezoid on a 1 s grid: 0.5 % of the stage's propellant.
        np.testing.assert_allclose(m[sel[0]] - m[sel[-1]], used, rtol=5e-3)
        assert inner.size > 0
    # Total: propellant and structure of all three stages leave; the payload stays.
    np.testing.assert_allclose(m[0] - m[-1], float(jnp.sum(vehicle.propellant_kg)
                                                   + jnp.sum(vehicle.structure_kg)), rtol=1e-9)
    isp = np.asarray(aj.catalogue_mean_isp())
    np.testing.assert_allclose(isp, [246.8, 251.25, 270.75], rtol=1e-12)


def test_reference_cli_json(solved, capsys):
    sol, _ = solved
    rc, out, err = run_cli(capsys, "reference", "--tf", "400", "--json", "--no-cache")
    assert rc == 0, err
    record = json.loads(out)
    assert tuple(record) == REFERENCE_KEYS
    assert record["status"] == "ok"  # one word for success, as a flight's status
    assert abs(record["gamma0_deg"] - float(sol.gamma0_deg)) < 1e-8
    assert abs(record["r_final_km"] - 6578.14) < 1e-6


def test_reference_cli_unreachable_gamma0_is_a_status(capsys):
    rc, out, err = run_cli(capsys, "reference", "--gamma0", "60", "--json", "--no-cache")
    assert rc == 1, err  # a result, not a crash (1) and not bad input (2)
    record = json.loads(out)
    assert record["status"] == "gamma0_not_reached"
    lo, hi = record["gamma0_range_deg"]
    assert lo < hi and not lo <= 60.0 <= hi
    assert err.strip() == ""


@pytest.mark.parametrize("args, needle", [(["--v0", "-1"], "--v0"),
                                          (["--gamma0", "95"], "--gamma0"),
                                          (["--tf", "0"], "--tf")])
def test_reference_cli_bad_input(capsys, args, needle):
    rc, _, err = run_cli(capsys, "reference", *args)
    assert rc == 2
    lines = err.strip().splitlines()
    assert len(lines) == 1 and needle in lines[0]


def test_bad_bvp_input_names_field_value_and_range():
    with pytest.raises(ValueError, match=r"tf_s = -5.0 is outside the valid range \(0, inf\)"):
        aj.solve_reference(-5.0)
    with pytest.raises(ValueError, match="after_exhaustion"):
        aj.reference_flight(None, after_exhaustion="hover")
