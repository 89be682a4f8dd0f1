"""Ignition triggers (docs/model.md, "Ignition triggers"): each kind located against scipy's
event finder on an independent vector field, the Keplerian lead against closed-form elements in
vacuum, the edge cases (already met, never met) and the gradient of a triggered flight against
finite differences."""

import numpy as np
import pytest
from scipy.integrate import solve_ivp

import ascent_jax as aj
from ascent_jax.model import Design, Guidance, Ignition, Scenario, Vehicle

from .helpers import fly_tight
from .test_flight import MU, RE, STUDY, _scipy_rhs

G0 = 9.80665e-3
VEHICLE = Vehicle.from_shares(warn=False)
DESIGN = Design(coast_s=[20.0, 100.0], **STUDY)
MP = [9318.4, 768.0, 113.6]
MC = [2329.6, 192.0, 28.4]


def _time_to_apoapsis(r, v, gamma):
    """Seconds to the apoapsis of the conic through (r, V, γ), from the true anomaly (another
    route than the library's eccentric-anomaly form): v_r = μ e sin ν / h, p / r = 1 + e cos ν."""
    v_r, v_h = v * np.sin(gamma), v * np.cos(gamma)
    h = r * v_h
    a = 1.0 / (2.0 / r - v * v / MU)
    p = h * h / MU
    e = np.sqrt(1.0 - p / a)
    nu = np.arctan2(v_r * h / MU, p / r - 1.0)
    big_e = 2.0 * np.arctan(np.sqrt((1 - e) / (1 + e)) * np.tan(nu / 2))
    mean = big_e - e * np.sin(big_e)
    return (np.pi - mean) * np.sqrt(a**3 / MU)


def _scipy_triggered(event, coast1, t_final=555.0, density=1.0, max_coast=600.0):
    """The study's flight with stage 3 igniting on `event(t, y)` (scipy's event finder on the
    vector field of test_flight), or after max_coast; returns (ignition time, final state)."""
    isp, mdot = STUDY["isp_s"], STUDY["mdot_kgs"]
    area, cd = np.pi * 0.55**2 / 4, 0.5 * density
    y = np.array([0.0, RE, 0.01, np.deg2rad(70.0), 12800.0])
    t = 0.0
    t_ign = None

    def solve(rhs, t0, t1, y0, events=None):
        sol = solve_ivp(rhs, (t0, t1), y0, method="DOP853", rtol=1e-13, atol=1e-12,
                        events=events)
        assert sol.success
        return sol

    for n in range(3):
        tb = MP[n] / mdot[n]
        y = solve(_scipy_rhs(isp[n] * mdot[n] * G0, mdot[n], area, cd), t, t + tb, y).y[:, -1]
        t += tb
        y = y.copy()
        y[4] -= MC[n]
        coast = _scipy_rhs(0.0, 0.0, area, cd)
        if n == 0:
            y = solve(coast, t, t + coast1, y).y[:, -1]
            t += coast1
        elif n == 1:
            event.terminal, event.direction = True, -1
            sol = solve(coast, t, t + max_coast, y, events=[event])
            if sol.t_events[0].size:
                t, y = sol.t_events[0][0], sol.y_events[0][0]
            else:
                t, y = t + max_coast, sol.y[:, -1]
            t_ign = t
        elif t_final > t:
            y = solve(coast, t, t_final, y).y[:, -1]
    return t_ign, y


def _guided(ignition, density=1.0, coast1=20.0, tol=1e-13):
    """The study's flight with stage 3 on `ignition`, at rtol = atol = tol (a value: the same
    compiled flight as fly_tight's). At 1e-12 the 500 s of flight to a flight-path-angle
    ignition already differ from scipy's 1e-13 by 8e-9 s of ignition time, the integration's
    error, not the event's (its margin is zero to 1e-16 rad)."""
    scenario = Scenario(guidance=Guidance(ignition3=ignition), density_scale=density)
    return aj.fly(Design(coast_s=[coast1, 0.0], **STUDY), VEHICLE, scenario, rtol=tol, atol=tol)


def _margin_at_ignition(flight, ignition):
    end = flight.phase_end  # index 3: the end of coast 2, the ignition
    r, v, gamma = (float(a[3]) for a in (end.r_km, end.V_kms, end.gamma_rad))
    return float(aj.model.trigger_margin(ignition.code, ignition.margin_value(), r,
                                         v * np.sin(gamma), v * np.cos(gamma), MU))


@pytest.mark.parametrize("ignition, event", [
    (Ignition("flight_path_angle", 20.0), lambda t, y: y[3] - np.deg2rad(20.0)),
    (Ignition("altitude", 200.0), lambda t, y: 200.0 - (y[1] - RE)),
])
def test_trigger_matches_scipy_event(ignition, event):
    flight = _guided(ignition)
    t_ign, y = _scipy_triggered(event, 20.0)
    assert int(flight.status) == aj.Status.OK
    assert abs(float(flight.ignition_t_s[1]) - t_ign) < 1e-9
    # located on the flight's own solution: the margin is zero there to far below 1e-9 s of
    # its rate (γ̇ ≈ 6e-3 rad/s, ḣ ≈ 1 km/s)
    assert abs(_margin_at_ignition(flight, ignition)) < 1e-13
    final = flight.final
    got = np.array([final.x_km, final.r_km, final.V_kms, final.gamma_rad, final.m_kg])
    np.testing.assert_allclose(got, y, rtol=1e-9)


def test_apoapsis_lead_in_vacuum_matches_kepler():
    lead = 30.0
    ignition = Ignition("apoapsis_lead", lead, max_coast_s=900.0)
    flight = _guided(ignition, density=0.0)
    b2 = flight.phase_end  # index 2: stage-2 burnout (drag-free, so the dropped mass is moot)
    t_apo = _time_to_apoapsis(float(b2.r_km[2]), float(b2.V_kms[2]), float(b2.gamma_rad[2]))
    expected = float(flight.phase_end_t_s[2]) + t_apo - lead
    assert t_apo > lead + 100.0  # the coast is long: the trigger, not the start, decides
    assert abs(float(flight.ignition_t_s[1]) - expected) < 1e-9

    # and scipy's event on its own vector field, from the Keplerian lead of its own state
    def event(t, y):
        return _time_to_apoapsis(y[1], y[2], y[3]) - lead

    t_ign, _ = _scipy_triggered(event, 20.0, density=0.0, max_coast=900.0)
    assert abs(float(flight.ignition_t_s[1]) - t_ign) < 1e-9


def test_trigger_already_met_ignites_at_burnout():
    flight = _guided(Ignition("altitude", 1.0))  # far below the stage-2 burnout
    assert float(flight.ignition_t_s[1]) == float(flight.phase_end_t_s[2])
    assert int(flight.status) == aj.Status.OK


def test_trigger_never_met_ignites_at_max_coast():
    flight = _guided(Ignition("altitude", 50_000.0, max_coast_s=123.0))
    assert abs(float(flight.ignition_t_s[1]) - (float(flight.phase_end_t_s[2]) + 123.0)) < 1e-9
    # the final coast runs to t_final from the later burnout
    assert float(flight.t_s) == 555.0


def test_no_trigger_is_the_unguided_flight_bit_for_bit():
    plain = fly_tight(DESIGN, VEHICLE, Scenario())
    guided = fly_tight(DESIGN, VEHICLE, Scenario(guidance=Guidance()))
    np.testing.assert_array_equal(np.asarray(guided.phase_end_t_s),
                                  np.asarray(plain.phase_end_t_s))
    for name in ("r_km", "V_kms", "gamma_rad", "m_kg", "x_km"):
        np.testing.assert_array_equal(np.asarray(getattr(guided.final, name)),
                                      np.asarray(getattr(plain.final, name)))


@pytest.mark.slow
def test_gradient_through_a_trigger_matches_finite_differences():
    import jax

    ignition = Ignition("flight_path_angle", 20.0)
    scenario = Scenario(guidance=Guidance(ignition3=ignition))

    def out(x):
        d = Design(isp_s=jax.numpy.stack([263.0, x[0], 260.0]), mdot_kgs=STUDY["mdot_kgs"],
                   coast_s=jax.numpy.stack([x[1], 0.0]))
        f = aj.fly(d, VEHICLE, scenario, rtol=1e-12, atol=1e-12, n_peak=0)
        return jax.numpy.stack([f.ignition_t_s[1], f.orbit.ra_km, f.orbit.rp_km])

    x0 = np.array([230.0, 20.0])
    jac = np.asarray(jax.jacrev(out)(jax.numpy.asarray(x0)))
    for j, h in enumerate((1e-3, 1e-3)):
        e = np.zeros(2)
        e[j] = h
        fd = (np.asarray(out(x0 + e)) - np.asarray(out(x0 - e))) / (2 * h)
        np.testing.assert_allclose(jac[:, j], fd, rtol=2e-5, atol=1e-6)


@pytest.mark.parametrize("trigger, value", [("apoapsis_lead", -1.0),
                                            ("flight_path_angle", 90.0),
                                            ("altitude", 0.0), ("bogus", 1.0)])
def test_bad_ignition_names_the_field(trigger, value):
    with pytest.raises(ValueError, match="ignition"):
        Ignition(trigger, value)


@pytest.mark.slow
@pytest.mark.parametrize("ignition", [Ignition("flight_path_angle", 20.0),
                                      Ignition("altitude", 200.0),
                                      Ignition("apoapsis_lead", 30.0, max_coast_s=900.0)])
def test_batched_kernel_matches_fly(ignition):
    """Every trigger kind in one batch program (the kind is a value), members with different
    coasts before stage 2, against `fly` one at a time."""
    coast1 = np.array([10.0, 20.0, 30.0, 40.0])
    n = coast1.size
    scenario = Scenario(guidance=Guidance(ignition3=ignition))
    batch = aj.fly_batch(Design(coast_s=np.stack([coast1, np.zeros(n)], -1),
                                isp_s=np.tile(STUDY["isp_s"], (n, 1)),
                                mdot_kgs=np.tile(STUDY["mdot_kgs"], (n, 1))),
                         VEHICLE, scenario, rtol=1e-12, atol=1e-12)
    for i, c in enumerate(coast1):
        one = fly_tight(Design(coast_s=[c, 0.0], **STUDY), VEHICLE, scenario)
        assert int(batch.status[i]) == int(one.status) == aj.Status.OK
        np.testing.assert_allclose(batch.ignition_t_s[i], np.asarray(one.ignition_t_s),
                                   rtol=0, atol=2e-8)
        for name in ("r_km", "V_kms", "m_kg"):
            np.testing.assert_allclose(getattr(batch.final, name)[i],
                                       float(getattr(one.final, name)), rtol=1e-9)


def test_config_guidance_section(tmp_path):
    path = tmp_path / "g.toml"
    path.write_text('[guidance]\nignition3 = "apoapsis_lead"\nignition3_value = 20.0\n'
                    'ignition3_max_coast_s = 300.0\n')
    config = aj.io.load_config(path)
    g = config.scenario.guidance
    assert g.ignition2.trigger == "coast"
    assert g.ignition3.record() == {"trigger": "apoapsis_lead", "value": 20.0,
                                    "max_coast_s": 300.0}
    assert aj.io.load_config(None).scenario.guidance is None


@pytest.mark.parametrize("text, needle", [
    ('ignition3 = "apoapsis_lead"\n', "ignition3_value is missing"),
    ('ignition2 = "altitude"\nignition2_value = -5.0\n', "ignition2"),
    ('ignition3 = "later"\n', "ignition3"),
    ('ignition3 = "altitude"\nignition3_value = 100.0\nignition3_max_coast_s = 0.0\n',
     "max_coast_s"),
])
def test_config_guidance_errors_name_the_key(tmp_path, text, needle):
    path = tmp_path / "g.toml"
    path.write_text("[guidance]\n" + text)
    with pytest.raises(ValueError, match=needle):
        aj.io.load_config(path)


def test_sweep_refuses_guidance():
    scenario = Scenario(guidance=Guidance(ignition3=Ignition("apoapsis_lead", 10.0)))
    with pytest.raises(ValueError, match="guidance"):
        aj.sweep(scenario=scenario, coast1_s=[0.0])


@pytest.mark.slow
def test_guided_dispersion_cli_writes_ignition_columns(tmp_path, capsys):
    import csv
    import json

    from ascent_jax.cli import main as cli_main

    config = tmp_path / "g.toml"
    config.write_text('[guidance]\nignition3 = "flight_path_angle"\nignition3_value = 10.0\n')
    out = tmp_path / "mc"
    rc = cli_main(["dispersion", "--motors", "1D", "2B", "3C", "--coast1", "20", "--n", "24",
                   "--config", str(config), "--out", str(out), "--no-cache", "--quiet"])
    capsys.readouterr()
    assert rc == 0
    rows = list(csv.DictReader(open(out / "samples.csv")))
    assert len(rows) == 24 and {"ignition2_s", "ignition3_s"} <= set(rows[0])
    summary = json.loads((out / "summary.json").read_text())
    assert summary["guidance"]["ignition3"]["trigger"] == "flight_path_angle"
    # each sample's stage 3 ignited where its own γ fell to 10° (its own dispersed flight, so
    # the times differ), at the nominal stage-2 ignition
    t3 = np.array([float(r["ignition3_s"]) for r in rows])
    assert np.ptp(t3) > 0.1
    t2 = np.array([float(r["ignition2_s"]) for r in rows])
    assert np.all(t3 > t2)

