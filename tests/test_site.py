"""A launch from a real site: a spherical Earth turning at ω, the Cartesian 3-D equations, the
inclination, and the planar equations that serve a non-rotating Earth (docs/model.md, "Launch
site and the rotating Earth")."""

import re

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import ascent_jax as aj
from ascent_jax.model import (
    OMEGA_EARTH_RAD_S,
    cartesian_equations_of_motion,
    equations_of_motion,
    relative_velocity,
)

from .scipy_site import describe, fly_site

VEHICLE = aj.Vehicle.from_shares(warn=False)
STUDY = aj.Design.from_catalogue(["1D", "2B", "3C"], coast1_s=214.0)
BIAK = dict(latitude_deg=-1.0, longitude_deg=136.0, azimuth_deg=90.0)


def test_default_flights_equal_the_study_model_before_the_site():
    # fly's values for 1D+2B+3C before the launch site existed (the planar model of the study,
    # commit c9146e0, its CLI's JSON): the default scenario must still give them. To 1e-11:
    # since then gravity is μ·(1/r)² and the atmosphere exp(−h·(1/H)) (reciprocals a compiled
    # step shares), which moves these by rounding alone, 1.1e-12 at most; a change of model (a
    # turning Earth, another gravity or atmosphere) moves them by orders of magnitude more.
    before = {0.0: (8175.387289262371, 3.635719217585166, 32.0297218632442, 878.020583790919),
              214.0: (7105.281024940207, 6.064479001371616, 7.881767888734475,
                      3341.7999815679777)}
    for coast, (r, v, gamma, rp) in before.items():
        f = jax.jit(aj.fly)(aj.Design.from_catalogue(["1D", "2B", "3C"], coast), VEHICLE)
        got = (float(f.final.r_km), float(f.final.V_kms),
               float(np.rad2deg(f.final.gamma_rad)), float(f.orbit.rp_km))
        np.testing.assert_allclose(got, (r, v, gamma, rp), rtol=1e-11, atol=0)


@pytest.mark.parametrize("site", [dict(), dict(latitude_deg=-1.0, longitude_deg=136.0,
                                                azimuth_deg=60.0)])
def test_cartesian_equations_without_rotation_equal_the_planar_model(site):
    planar = aj.fly(STUDY, VEHICLE, aj.Scenario(**site), rtol=1e-12, atol=1e-12)
    cart = aj.fly(STUDY, VEHICLE, aj.Scenario(**site, equations="cartesian"), rtol=1e-12,
                  atol=1e-12)
    for name in ("x_km", "r_km", "V_kms", "gamma_rad", "m_kg"):
        np.testing.assert_allclose(getattr(cart.final, name), getattr(planar.final, name),
                                   rtol=1e-9, err_msg=name)
    for name in ("latitude_rad", "longitude_rad", "heading_rad"):
        np.testing.assert_allclose(getattr(cart.final, name), getattr(planar.final, name),
                                   atol=1e-9, err_msg=name)
    np.testing.assert_allclose(cart.orbit.inclination_rad, planar.orbit.inclination_rad,
                               atol=1e-9)


@pytest.mark.parametrize("equations", ["auto", "cartesian"])
def test_site_flight_agrees_with_an_independent_scipy_integration(equations):
    omega = OMEGA_EARTH_RAD_S if equations == "auto" else 0.0
    scenario = aj.Scenario(**BIAK, earth_rotation_rad_s=omega, equations=equations)
    f = aj.fly(STUDY, VEHICLE, scenario, rtol=1e-12, atol=1e-12)
    t, r, v, m, status = fly_site(
        np.asarray(STUDY.isp_s), np.asarray(STUDY.mdot_kgs), np.asarray(STUDY.coast_s),
        np.asarray(VEHICLE.propellant_kg), np.asarray(VEHICLE.structure_kg),
        float(VEHICLE.payload_kg), lat_deg=-1.0, lon_deg=136.0, az_deg=90.0, omega=omega)
    assert status == aj.status_name(f.status)
    rn, vn, gamma, lat, lon, inc = describe(t, r, v, omega)
    np.testing.assert_allclose([float(f.final.r_km), float(f.final.V_kms)], [rn, vn],
                               rtol=1e-9)
    np.testing.assert_allclose(
        [float(f.final.gamma_rad), float(f.final.latitude_rad), float(f.final.longitude_rad),
         float(f.orbit.inclination_rad)], [gamma, lat, lon, inc], atol=1e-9)
    np.testing.assert_allclose(float(f.final.m_kg), m, rtol=1e-12)


def test_an_eastward_equatorial_launch_starts_with_the_ground_speed():
    s = aj.Scenario(earth_rotation_rad_s=OMEGA_EARTH_RAD_S, gamma0_deg=0.0)
    state = s.initial_state(VEHICLE)
    assert float(state.V_kms) == pytest.approx(0.01 + OMEGA_EARTH_RAD_S * aj.R_EARTH_KM,
                                               rel=1e-14)
    # V0 and γ0 are relative to the ground, along the azimuth.
    s = aj.Scenario(**BIAK, earth_rotation_rad_s=OMEGA_EARTH_RAD_S)
    v_rel, gamma_rel, heading_rel = relative_velocity(s.initial_state(VEHICLE),
                                                      OMEGA_EARTH_RAD_S)
    np.testing.assert_allclose([v_rel, np.rad2deg(gamma_rel), np.rad2deg(heading_rel)],
                               [0.01, 70.0, 90.0], rtol=1e-12)


@pytest.mark.parametrize("azimuth, low, high", [(0.0, 85.0, 90.0), (270.0, 90.0, 180.0),
                                               (90.0, -1.0, 1.0)])
def test_inclination_follows_the_azimuth(azimuth, low, high):
    s = aj.Scenario(azimuth_deg=azimuth, earth_rotation_rad_s=OMEGA_EARTH_RAD_S)
    f = aj.fly(STUDY, VEHICLE, s)
    inc = float(np.rad2deg(f.orbit.inclination_rad))
    # Due north from the equator the ground's eastward 0.465 km/s tilts the orbit a few degrees
    # prograde; due west the orbit is retrograde (equatorial: 180°), due east 0°.
    assert low < inc <= high, inc
    # Due north on a non-rotating Earth: exactly polar.
    if azimuth == 0.0:
        f0 = aj.fly(STUDY, VEHICLE, aj.Scenario(azimuth_deg=0.0))
        assert float(np.rad2deg(f0.orbit.inclination_rad)) == pytest.approx(90.0, abs=1e-9)


def test_cartesian_field_without_rotation_is_the_planar_field_to_1e12():
    # Random planar states, placed in the plane of the equator heading east, through both forms.
    rng = np.random.default_rng(3)
    n = 500
    r = aj.R_EARTH_KM + rng.uniform(0.0, 400.0, n)
    v = 10 ** rng.uniform(-2.0, np.log10(9.0), n)
    g = rng.uniform(-0.5 * np.pi, 0.5 * np.pi, n)
    th = rng.uniform(0.0, 1.0, n)
    m = rng.uniform(50.0, 12_800.0, n)
    thrust, mdot = rng.uniform(0.0, 2000.0, n), rng.uniform(0.0, 700.0, n)
    scenario = aj.Scenario(equations="cartesian")

    def both(r, v, g, th, m, thrust, mdot):
        dy = equations_of_motion(jnp.stack([0.0, r, v, g, m]), thrust, mdot, VEHICLE, scenario)
        pos = r * jnp.stack([jnp.cos(th), jnp.sin(th), 0.0])
        up, east = pos / r, jnp.stack([-jnp.sin(th), jnp.cos(th), 0.0])
        vel = v * (jnp.cos(g) * east + jnp.sin(g) * up)
        dc = cartesian_equations_of_motion((0.0, *pos, *vel, m), thrust, mdot, VEHICLE, scenario)
        acc = jnp.stack(dc[4:7])
        # The planar rates from the Cartesian acceleration: V̇ = v̂·a, V γ̇ = (a·n̂) − V² cos γ/r
        # ... written as the acceleration the planar rates imply, compared componentwise.
        normal = -jnp.sin(g) * east + jnp.cos(g) * up
        # The frame turns with the position at θ̇ = V cos γ / r, so γ̇ = (turn rate of v) − θ̇.
        implied = dy[2] * (vel / v) + v * (dy[3] - v * jnp.cos(g) / r) * normal
        return acc, implied, dc[0], dy[0], dc[7], dy[4]

    acc, implied, dx_c, dx_p, dm_c, dm_p = jax.jit(jax.vmap(both))(r, v, g, th, m, thrust, mdot)
    scale = np.max(np.abs(np.asarray(implied)), axis=1, keepdims=True)
    assert np.max(np.abs(np.asarray(acc - implied)) / scale) < 1e-12
    np.testing.assert_allclose(dx_c, dx_p, rtol=1e-12)
    np.testing.assert_array_equal(dm_c, dm_p)


def test_batched_site_flights_agree_with_fly():
    s = aj.Scenario(**BIAK, earth_rotation_rad_s=OMEGA_EARTH_RAD_S)
    designs = aj.Design(np.tile(STUDY.isp_s, (3, 1)), np.tile(STUDY.mdot_kgs, (3, 1)),
                        [[0.0, 0.0], [214.0, 0.0], [600.0, 0.0]])
    batch = aj.fly_batch(designs, VEHICLE, s, rtol=1e-10, atol=1e-10)
    for i in range(3):
        d = jax.tree_util.tree_map(lambda a, i=i: a[i], designs)
        f = aj.fly(d, VEHICLE, s, rtol=1e-12, atol=1e-12)
        assert batch.status[i] == int(f.status)
        np.testing.assert_allclose([batch.final.r_km[i], batch.final.V_kms[i]],
                                   [f.final.r_km, f.final.V_kms], rtol=1e-8)
        np.testing.assert_allclose([batch.final.latitude_rad[i], batch.final.longitude_rad[i],
                                    batch.orbit.inclination_rad[i]],
                                   [f.final.latitude_rad, f.final.longitude_rad,
                                    f.orbit.inclination_rad], atol=1e-8)


@pytest.mark.parametrize("field, value, match", [
    ("latitude_deg", 91.0, r"latitude_deg = 91.0 is outside the valid range \[-90, 90\]"),
    ("azimuth_deg", float("nan"), "azimuth_deg = nan is outside the valid range"),
    ("earth_rotation_rad_s", -1e-5, r"earth_rotation_rad_s = -1e-05 is outside the valid "
                                    r"range \[0, inf\)"),
    ("earth_rotation_rad_s", float("inf"), "earth_rotation_rad_s = inf is outside"),
])
def test_bad_site_inputs_are_one_line_errors(field, value, match):
    with pytest.raises(ValueError, match=match):
        aj.Scenario(**{field: value})


@pytest.mark.parametrize("field, value", [("azimuth_deg", 400.0), ("azimuth_deg", -360.5),
                                          ("longitude_deg", 1e20), ("longitude_deg", -721.0)])
def test_site_angles_beyond_one_turn_are_refused_everywhere(tmp_path, field, value):
    # 400° used to fly as 40°, and 1e20° as whatever float64 kept of it (no fraction of a turn):
    # the Scenario, a configuration file and set_values refuse them, naming [-360, 360].
    needle = re.escape(f"{field} = {value!r} is outside the valid range [-360, 360]")
    with pytest.raises(ValueError, match=needle):
        aj.Scenario(**{field: value})
    path = _write(tmp_path / "c.toml", f"[scenario]\n{field} = {value!r}\n")
    with pytest.raises(ValueError, match=rf"\[scenario\] {needle}"):
        aj.load_config(path)
    if field in aj.PARAMETERS:
        with pytest.raises(ValueError, match=needle):
            aj.model.set_values({field: value}, STUDY, VEHICLE, aj.Scenario())
    # One turn either way is inside: every heading and longitude has a spelling there.
    for edge in (-360.0, 360.0):
        assert float(getattr(aj.Scenario(**{field: edge}), field)) == edge


def test_planar_equations_refuse_a_turning_earth():
    with pytest.raises(ValueError, match="equations = 'planar' needs earth_rotation_rad_s = 0"):
        aj.Scenario(equations="planar", earth_rotation_rad_s=OMEGA_EARTH_RAD_S)


# ---- the command line and the configuration ----------------------------------------------------

@pytest.mark.parametrize("args, needle", [
    (["--latitude", "91"], "--latitude = 91 is outside the valid range [-90, 90]"),
    (["--azimuth", "inf"], "--azimuth = inf is outside the valid range"),
    (["--earth-rotation=-1e-5"], "--earth-rotation = -1e-05 is outside the valid range"),
    (["--earth-rotation", "fast"], "--earth-rotation = 'fast' is not a number"),
    (["--azimuth", "400"], "--azimuth = 400 is outside the valid range [-360, 360] deg"),
    (["--longitude", "1e20"], "--longitude = 1e+20 is outside the valid range [-360, 360] deg"),
])
@pytest.mark.parametrize("command", ["fly", "dispersion", "sweep", "calibrate"])
def test_site_flags_refuse_bad_values_in_one_line(capsys, tmp_path, command, args, needle):
    from ascent_jax.cli import main

    base = {"fly": ["--motors", "1D", "2B", "3C"],
            "dispersion": ["--motors", "1D", "2B", "3C", "--n", "8", "--out", str(tmp_path)],
            "sweep": ["--stage1", "1D", "--out", str(tmp_path)],
            "calibrate": ["--observations", str(tmp_path / "none.csv"), "--free",
                          "drag_coefficient", "--out", str(tmp_path)]}[command]
    rc = main([command, *base, *args, "--no-cache"])
    err = capsys.readouterr().err.strip().splitlines()
    assert rc == 2 and len(err) == 1 and needle in err[0], err


def test_fly_from_a_site_writes_its_ground_track(capsys, tmp_path):
    import json

    from ascent_jax.cli import main

    rc = main(["fly", "--motors", "1D", "2B", "3C", "--coast1", "214", "--latitude", "-1",
               "--longitude", "136", "--earth-rotation", "earth", "--out", str(tmp_path),
               "--json", "--no-cache"])
    record = json.loads(capsys.readouterr().out)
    assert rc == 0 and record["status"] == "ok"
    # The same flight by the library, from a configuration file's [scenario].
    f = aj.fly(STUDY, VEHICLE, aj.Scenario(**BIAK, earth_rotation_rad_s=OMEGA_EARTH_RAD_S))
    assert record["rp_km"] == pytest.approx(float(f.orbit.rp_km), rel=1e-12)
    assert record["inclination_deg"] == pytest.approx(
        float(np.rad2deg(f.orbit.inclination_rad)), rel=1e-12)
    assert record["V_rel_kms"] < record["V_kms"]  # flying east, the ground's speed helps
    assert json.loads((tmp_path / "flight.json").read_text()) == record
    assert (tmp_path / "ground_track.png").stat().st_size > 10_000
    rows = (tmp_path / "trajectory.csv").read_text().splitlines()
    header = rows[0].split(",")
    assert header[:4] == ["t_s", "x_km", "r_km", "h_km"]
    assert header[7:9] == ["latitude_deg", "longitude_deg"] and len(rows) > 300
    r_km, h_km = (float(v) for v in rows[-1].split(",")[2:4])
    assert r_km - h_km == pytest.approx(aj.R_EARTH_KM, rel=1e-14)


def test_config_scenario_takes_the_site(tmp_path):
    path = tmp_path / "biak.toml"
    path.write_text("[scenario]\nlatitude_deg = -1.0\nlongitude_deg = 136.0\n"
                    "azimuth_deg = 90.0\nearth_rotation_rad_s = 7.292115e-5\n"
                    "[target]\ninclination_deg = 10.0\n")
    cfg = aj.load_config(path)
    assert float(cfg.scenario.latitude_deg) == -1.0 and cfg.scenario.cartesian
    assert cfg.target.inclination_deg == 10.0 and cfg.target.n_residuals == 3
    text = cfg.to_toml()
    assert aj.load_config(_write(tmp_path / "again.toml", text)) == cfg
    bad = _write(tmp_path / "bad.toml", "[scenario]\nlatitude_deg = 120.0\n")
    with pytest.raises(ValueError, match=r"\[scenario\] latitude_deg = 120.0 is outside the "
                                         r"valid range \[-90, 90\]"):
        aj.load_config(bad)


def _write(path, text):
    path.write_text(text)
    return path


# ---- dispersions and design from a site ---------------------------------------------------------

@pytest.mark.slow
def test_site_parameters_disperse_and_set():
    # The site's parameters keep their places; later ones (the grain factors) come after.
    names = aj.PARAMETER_NAMES
    assert names[names.index("azimuth_deg"):][:2] == ("azimuth_deg", "latitude_deg")
    assert names[-9:] == aj.model.GRAIN_PARAMETERS
    spec = aj.Dispersions({"azimuth_deg": aj.Normal(0.5), "latitude_deg": aj.Normal(0.01)})
    s = aj.Scenario(**BIAK, earth_rotation_rad_s=OMEGA_EARTH_RAD_S)
    mc = aj.monte_carlo(STUDY, spec, n=16, seed=1, scenario=s)
    assert np.std(mc.samples["azimuth_deg"]) > 0.1
    # Each sample's site is its own: its inclination follows its azimuth and latitude.
    inc = np.rad2deg(mc.flight.orbit.inclination_rad)
    assert np.corrcoef(np.abs(mc.samples["azimuth_deg"] - 90.0), inc)[0, 1] > 0.8
    one = aj.fly(STUDY, VEHICLE, aj.Scenario(
        latitude_deg=float(mc.samples["latitude_deg"][3]), longitude_deg=136.0,
        azimuth_deg=float(mc.samples["azimuth_deg"][3]), earth_rotation_rad_s=OMEGA_EARTH_RAD_S),
        rtol=1e-12, atol=1e-12)
    assert mc.flight.final.r_km[3] == pytest.approx(float(one.final.r_km), rel=1e-8)
    assert inc[3] == pytest.approx(float(np.rad2deg(one.orbit.inclination_rad)), abs=1e-7)


@pytest.mark.slow
def test_azimuth_design_meets_a_target_inclination_and_matches_a_scan():
    # The continuous 50 kg design that reaches the target from the default site, flown from
    # Biak (turning Earth) toward a 10° orbit with the azimuth and the coasts free.
    design = aj.Design([272.3286432953248, 256.2533361994807, 279.9937199588445],
                       [220.30767975317565, 625.6046081598739, 119.95316425361928],
                       [138.63762859837982, 130.64503510344122])
    scenario = aj.Scenario(**BIAK, earth_rotation_rad_s=OMEGA_EARTH_RAD_S)
    target = aj.OrbitTarget(aj.TARGET.rp_km, aj.TARGET.ra_km, inclination_deg=10.0)
    res = aj.maximize_payload(design, free=("coast", "gamma0", "payload", "isp", "mdot",
                                            "azimuth"), target=target, scenario=scenario,
                              max_outer=20)
    assert res.reached and res.stop == "converged"
    inc = float(np.rad2deg(res.flight.orbit.inclination_rad))
    assert abs(inc - 10.0) <= 0.01
    az = float(res.scenario.azimuth_deg)
    # A brute-force scan of the azimuth at the optimum's other variables: the inclination
    # passes through 10° at the optimum's azimuth, to 0.05°.
    scan = np.linspace(az - 3.0, az + 3.0, 61)
    scen = aj.Scenario(**{**BIAK, "azimuth_deg": scan}, gamma0_deg=res.scenario.gamma0_deg,
                       earth_rotation_rad_s=OMEGA_EARTH_RAD_S)
    flights = aj.fly_batch(res.design, res.vehicle, scen, rtol=1e-10, atol=1e-10)
    incs = np.rad2deg(flights.orbit.inclination_rad)
    crossing = np.interp(10.0, incs[::-1], scan[::-1]) if incs[0] > incs[-1] else \
        np.interp(10.0, incs, scan)
    assert abs(crossing - az) < 0.05


def test_great_circle_follows_spherical_trigonometry():
    # The destination point and the bearing there, by the spherical laws of cosines and sines
    # (independent of the vector form in model/_frames.py), on random starts, headings and arcs.
    rng = np.random.default_rng(7)
    lat0, lon0 = rng.uniform(-1.4, 1.4, 200), rng.uniform(-np.pi, np.pi, 200)
    psi0, arc = rng.uniform(-np.pi, np.pi, 200), rng.uniform(0.0, 3.0, 200)
    lat, lon, psi = (np.asarray(a) for a in aj.model.great_circle(lat0, lon0, psi0, arc))
    lat_t = np.arcsin(np.sin(lat0) * np.cos(arc) + np.cos(lat0) * np.sin(arc) * np.cos(psi0))
    lon_t = lon0 + np.arctan2(np.sin(psi0) * np.sin(arc) * np.cos(lat0),
                              np.cos(arc) - np.sin(lat0) * np.sin(lat_t))
    # The bearing on arrival: the reverse bearing from the destination back to the start, + π.
    back = np.arctan2(np.sin(lon0 - lon_t) * np.cos(lat0),
                      np.cos(lat_t) * np.sin(lat0)
                      - np.sin(lat_t) * np.cos(lat0) * np.cos(lon0 - lon_t))
    wrap = lambda a: np.angle(np.exp(1j * a))  # noqa: E731
    np.testing.assert_allclose(lat, lat_t, atol=1e-12)
    np.testing.assert_allclose(wrap(lon - lon_t), 0.0, atol=1e-12)
    np.testing.assert_allclose(wrap(psi - (back + np.pi)), 0.0, atol=1e-11)
