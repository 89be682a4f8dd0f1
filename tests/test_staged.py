"""Staged vehicles (docs/model.md, "Planet and staged vehicles"): two- and four-stage
vehicles and a core with two booster groups, flown by `fly_staged` against an independent
scipy integration (tests/scipy_staged.py, DOP853 at rtol 1e-12), the phase plan against the
reference's own table, a free cutoff's gradient against finite differences, the inertial
equations against the Cartesian gravity-turn ones, and the one-line errors of bad vehicles."""

import math

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import ascent_jax as aj  # noqa: F401  (float64)
from ascent_jax.flight import StagedDesign, fly_staged, staged_plan
from ascent_jax.model import (
    Attitude,
    BoosterGroup,
    ExponentialAtmosphere,
    LaunchSite,
    Planet,
    Stage,
    StagedVehicle,
)
from ascent_jax.model.motors import MotorTable

from . import scipy_staged as ref

TOL = 1e-12


def vehicle_of(spec):
    """The library's objects for a reference spec."""
    def engine(d):
        if "curve" in d:
            c = d["curve"]
            table = MotorTable(np.asarray(c["t_s"]), 1e3 * np.asarray(c["thrust_kN"]),
                               np.asarray(c["mdot_kgs"]), np.zeros(len(c["t_s"])), 0.0,
                               d["propellant_kg"])
            return dict(motor=table)
        return dict(thrust_kN=d["thrust_kN"], mdot_kgs=d["mdot_kgs"])

    stages = []
    for k, st in enumerate(spec["stages"], start=1):
        boosters = [BoosterGroup(b["count"], b["propellant_kg"], b["structure_kg"],
                                 ignition_s=b["ignition_s"], **engine(b))
                    for b in st.get("boosters", [])]
        cut = st.get("cutoff")
        free = dict(cutoff="free", cutoff_s=cut) if isinstance(cut, float | int) else {}
        stages.append(Stage(None if "curve" in st else st["propellant_kg"], st["structure_kg"],
                            **engine(st),
                            coast_before_s=st.get("coast_before_s", 0.0), boosters=boosters,
                            where=f"stage[{k}]", **free))
    vehicle = StagedVehicle(stages, spec["payload_kg"],
                            reference_area_m2=spec["reference_area_m2"],
                            drag_coefficient=spec["drag_coefficient"])
    pl = spec["planet"]
    planet = Planet(pl["mu_km3_s2"], pl["radius_km"], pl["rotation_rad_s"],
                    ExponentialAtmosphere(pl["rho0_kgm3"], pl["scale_height_km"]))
    s = spec["site"]
    site = LaunchSite(latitude_deg=s["latitude_deg"], longitude_deg=s["longitude_deg"],
                      azimuth_deg=s["azimuth_deg"], v0_kms=s["v0_kms"],
                      gamma0_deg=s["gamma0_deg"],
                      altitude_km=s.get("r0_km", pl["radius_km"]) - pl["radius_km"])
    return vehicle, site, planet


@jax.jit
def _fly_tight(vehicle_site_planet, attitude):
    vehicle, site, planet = vehicle_site_planet
    return fly_staged(vehicle, StagedDesign(attitude=attitude), site=site, planet=planet,
                      rtol=TOL, atol=TOL)


CASES = {
    "two_stage": (ref.two_stage, ref.GRAVITY_TURN_SITE),
    "curve_stage": (ref.curve_stage, ref.GRAVITY_TURN_SITE),
    "four_stage": (ref.four_stage, ref.GRAVITY_TURN_SITE),
    "core_with_boosters": (ref.core_with_boosters, ref.GRAVITY_TURN_SITE),
}


@pytest.mark.parametrize("name", CASES)
def test_phase_plan_matches_the_reference_table(name):
    spec = CASES[name][0]()
    plan = staged_plan(vehicle_of(spec)[0])
    table = ref.phases(spec)
    durations = np.asarray(plan.durations_s(plan.x_nominal))
    drops = np.asarray(plan.drops_kg(plan.x_nominal))
    assert plan.n_phases == len(table)
    for p, row in enumerate(table):
        assert durations[p] == pytest.approx(row["t1_s"] - row["t0_s"], rel=1e-13, abs=1e-12)
        assert plan.thrust_kN[p] == pytest.approx(row["thrust_kN"], rel=1e-14)
        assert plan.mdot_kgs[p] == pytest.approx(row["mdot_kgs"], rel=1e-14)
        if p < len(table) - 1:  # the last phase's drop is the reference's 0: nothing after it
            assert drops[p] == pytest.approx(row["drop_kg"], rel=1e-13, abs=1e-9)
        assert plan.stage[p] == row["stage"]
        assert plan.coast[p] == (row["kind"] == "coast")


def _compare(spec, attitude_ref, attitude):
    expected = ref.fly(spec, attitude=attitude_ref, rtol=TOL)
    got = _fly_tight(vehicle_of(spec), attitude)
    assert int(got.status) == 0
    y, y_ref = np.asarray(got.y_final), expected["y"]
    scale = np.array([*[np.linalg.norm(y_ref[:3])] * 3, *[np.linalg.norm(y_ref[3:6])] * 3,
                      y_ref[6]])
    np.testing.assert_array_less(np.abs(y - y_ref) / scale, 1e-9)
    ends = np.asarray(got.y_end)
    for p, y_p in enumerate(expected["phase_end_states"]):
        assert abs(ends[p, 6] - y_p[6]) <= 1e-9 * y_p[6]
    assert float(got.t_s[-1]) == pytest.approx(expected["t"], rel=1e-13)


@pytest.mark.parametrize("name", CASES)
def test_attitude_flight_matches_scipy(name):
    spec = CASES[name][0]()
    pitch, heading = ref.pitch_program(spec, 5)
    _compare(spec, {"pitch_deg": pitch, "heading_deg": heading}, Attitude(pitch, heading))


@pytest.mark.parametrize("name", CASES)
def test_gravity_turn_flight_matches_scipy(name):
    make, site = CASES[name]
    spec = make(**site)
    _compare(spec, "gravity_turn", None)


@pytest.mark.slow
def test_free_cutoff_gradient_matches_finite_differences():
    spec = ref.core_with_boosters()
    vehicle, site, planet = vehicle_of(spec)
    pitch, heading = ref.pitch_program(spec, 5)
    attitude = Attitude(pitch, heading)

    def energy(cutoff):
        f = fly_staged(vehicle, StagedDesign(free=jnp.reshape(cutoff, (1,)), attitude=attitude),
                       site=site, planet=planet, rtol=TOL, atol=TOL)
        y = f.y_final
        return 0.5 * jnp.sum(y[3:6] ** 2) - planet.mu_km3_s2 / jnp.linalg.norm(y[0:3])

    grad = jax.jit(jax.grad(energy))(600.0)
    h = 1e-3
    fd = (energy(600.0 + h) - energy(600.0 - h)) / (2 * h)
    assert float(grad) == pytest.approx(float(fd), rel=1e-6)
    # The final mass falls by ṁ per second of burn, exactly.
    mass = jax.grad(lambda c: fly_staged(
        vehicle, StagedDesign(free=jnp.reshape(c, (1,)), attitude=attitude), site=site,
        planet=planet).final_mass_kg)(600.0)
    assert float(mass) == pytest.approx(-16820.0 / 700.0, rel=1e-12)


def test_inertial_equations_match_the_cartesian_gravity_turn():
    """One physics: with the thrust along v − ω×r, the staged vehicle's equations equal the
    study's Cartesian ones (`cartesian_equations_of_motion`) on the same planet."""
    from ascent_jax.model import (
        EARTH,
        R_EARTH_KM,
        Scenario,
        Vehicle,
        air_velocity,
        cartesian_equations_of_motion,
        inertial_equations_of_motion,
    )

    rng = np.random.default_rng(7)
    vehicle = Vehicle.from_shares()
    scenario = Scenario(earth_rotation_rad_s=EARTH.rotation_rad_s)
    staged = StagedVehicle([Stage(100.0, 10.0, thrust_kN=5.0, isp_s=250.0)], 1.0,
                           reference_area_m2=vehicle.reference_area_m2,
                           drag_coefficient=vehicle.drag_coefficient)
    for _ in range(20):
        r = rng.normal(size=3)
        r = r / np.linalg.norm(r) * (R_EARTH_KM + rng.uniform(0, 80))
        v = rng.normal(size=3) * 2.0
        m, thrust, mdot = rng.uniform(100, 1000), rng.uniform(0, 50), rng.uniform(0, 5)
        v_rel = np.asarray(air_velocity(jnp.asarray(r), jnp.asarray(v), EARTH.rotation_rad_s))
        u = v_rel / np.linalg.norm(v_rel)
        got = inertial_equations_of_motion(jnp.asarray([*r, *v, m]), thrust, mdot,
                                           jnp.asarray(u), EARTH, staged)
        want = cartesian_equations_of_motion((0.0, *r, *v, m), thrust, mdot, vehicle, scenario)
        np.testing.assert_allclose(np.asarray(got), np.asarray(want[1:]), rtol=1e-12,
                                   atol=1e-15)


def test_classical_elements_match_a_known_orbit():
    """The Delta III target from its elements (the perifocal construction) and back."""
    from ascent_jax.model import classical_elements

    mu, a, e = 3.986012e5, 24361.14, 0.7308
    i, raan, argp, nu = np.deg2rad([28.5, 269.8, 130.5, 40.0])
    p = a * (1 - e * e)
    r_pf = p / (1 + e * np.cos(nu)) * np.array([np.cos(nu), np.sin(nu), 0.0])
    v_pf = np.sqrt(mu / p) * np.array([-np.sin(nu), e + np.cos(nu), 0.0])

    def rot(axis, angle):
        c, s = np.cos(angle), np.sin(angle)
        if axis == 3:
            return np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]])
        return np.array([[1, 0, 0], [0, c, -s], [0, s, c]])

    q = rot(3, raan) @ rot(1, i) @ rot(3, argp)
    el = classical_elements(q @ r_pf, q @ v_pf, mu)
    assert float(el.a_km) == pytest.approx(a, rel=1e-13)
    assert float(el.e) == pytest.approx(e, rel=1e-13)
    for got, want in ((el.inclination_rad, i), (el.raan_rad, raan), (el.argp_rad, argp)):
        assert float(got) == pytest.approx(want, abs=1e-12)


def _booster(**kw):
    args = dict(count=3, propellant_kg=100.0, structure_kg=10.0, thrust_kN=50.0, burn_s=10.0)
    args.update(kw)
    return BoosterGroup(args.pop("count"), args.pop("propellant_kg"), args.pop("structure_kg"),
                        **args)


@pytest.mark.parametrize("make, message", [
    (lambda: StagedVehicle([Stage(100.0, 10.0, thrust_kN=5.0, isp_s=250.0)] * 7, 1.0),
     "stages has 7 stages; valid range [1, 6]"),
    (lambda: StagedVehicle([], 1.0), "stages has 0 stages; valid range [1, 6]"),
    (lambda: _booster(count=-1), "booster.count = -1"),
    (lambda: _booster(count=2.5), "booster.count = 2.5 is not a whole number"),
    (lambda: Stage(100.0, 10.0, thrust_kN=5.0, isp_s=250.0,
                   boosters=[_booster(burn_s=100.0)], where="stage[1]"),
     "stage[1].boosters[0] burns out at 100 s, after its stage's end"),
    (lambda: Stage(100.0, 10.0, thrust_kN=5.0, where="stage[2]"),
     "stage[2] gives ['thrust_kN']; give exactly two of"),
    (lambda: Stage(-1.0, 10.0, thrust_kN=5.0, isp_s=250.0, where="stage[2]"),
     "stage[2].propellant_kg = -1"),
    (lambda: Stage(100.0, 10.0, thrust_kN=5.0, isp_s=250.0, cutoff_s=3.0),
     "stage.cutoff_s = 3.0 needs cutoff = 'free'"),
    (lambda: Stage(100.0, 10.0, thrust_kN=5.0, burn_s=10.0, cutoff="free", cutoff_s=11.0),
     "stage.cutoff_s = 11 is outside the valid range (0, 10]"),
    (lambda: Stage(100.0, 10.0, thrust_kN=5.0, isp_s=250.0, cutoff="sometimes"),
     "stage.cutoff = 'sometimes' is not one of"),
])
def test_bad_vehicles_are_refused_naming_the_field(make, message):
    with pytest.raises(ValueError) as info:
        make()
    assert message in str(info.value)
    assert "\n" not in str(info.value)


def test_gravity_turn_from_rest_is_refused():
    spec = ref.core_with_boosters()
    vehicle, site, planet = vehicle_of(spec)
    with pytest.raises(ValueError, match="site.v0_kms = 0 with no attitude"):
        fly_staged(vehicle, site=site, planet=planet)


def test_delta_iii_mass_history_is_exact():
    """Mass at each phase end from the plan: m0 − Σ ṁ τ − drops, to rounding."""
    spec = ref.core_with_boosters()
    vehicle, site, planet = vehicle_of(spec)
    pitch, heading = ref.pitch_program(spec, 5)
    f = fly_staged(vehicle, StagedDesign(attitude=Attitude(pitch, heading)), site=site,
                   planet=planet)
    expected = [301454.0 - 75.2 * (6 * 17010 / 75.2 + 95550 / 261)]
    expected.append(expected[0] - 13680 - 75.2 * (3 * 17010 / 75.2 + 95550 / 261))
    expected.append(expected[1] - 6840 - 110.6 * 95550 / 261)
    expected.append(expected[2] - 8830 - 600 * 16820 / 700)
    np.testing.assert_allclose(np.asarray(f.y_end[:, 6]), expected, rtol=1e-13)
    assert math.isclose(float(f.final_mass_kg), 4164 + 2480 + 100 * 16820 / 700, rel_tol=1e-13)


def test_the_study_vehicle_flies_as_fly_does():
    """The study's three-stage vehicle is one staged vehicle: its gravity turn from Biak on the
    turning Earth, flown by `fly_staged` (the coasts as coast_before_s), ends its burns where
    `fly`'s Cartesian flight does, to 1e-9 (state) and exactly (mass)."""
    from ascent_jax.model import EARTH, OMEGA_EARTH_RAD_S, R_EARTH_KM

    design = aj.Design([272.3286432953248, 256.2533361994807, 279.9937199588445],
                       [220.30767975317565, 625.6046081598739, 119.95316425361928],
                       [138.63762859837982, 130.64503510344122])
    vehicle = aj.Vehicle.from_shares(payload_kg=50.0)
    scenario = aj.Scenario(latitude_deg=-1.0, longitude_deg=136.0, azimuth_deg=90.0,
                           earth_rotation_rad_s=OMEGA_EARTH_RAD_S)
    flight = aj.fly(design, vehicle, scenario, rtol=TOL, atol=TOL)
    stages = [Stage(float(vehicle.propellant_kg[k]), float(vehicle.structure_kg[k]),
                    isp_s=float(design.isp_s[k]), mdot_kgs=float(design.mdot_kgs[k]),
                    coast_before_s=0.0 if k == 0 else float(design.coast_s[k - 1]))
              for k in range(3)]
    staged = StagedVehicle(stages, float(vehicle.payload_kg),
                           reference_area_m2=float(vehicle.reference_area_m2),
                           drag_coefficient=float(vehicle.drag_coefficient))
    assert staged.liftoff_mass_kg == pytest.approx(float(vehicle.liftoff_mass_kg), rel=1e-15)
    planet = Planet(float(scenario.mu_km3_s2), R_EARTH_KM, OMEGA_EARTH_RAD_S,
                    scenario.atmosphere)
    site = LaunchSite(latitude_deg=-1.0, longitude_deg=136.0, azimuth_deg=90.0,
                      v0_kms=float(scenario.v0_kms), gamma0_deg=float(scenario.gamma0_deg))
    got = fly_staged(staged, site=site, planet=planet, rtol=TOL, atol=TOL)
    assert EARTH.rotation_rad_s == OMEGA_EARTH_RAD_S
    # fly's phases: burn 1, coast 1, burn 2, coast 2, burn 3, final coast; the staged ones
    # are the first five.
    ends = flight.phase_end
    t_end = np.asarray(flight.phase_end_t_s)
    np.testing.assert_allclose(np.asarray(got.t_s[1:]), t_end[:5], rtol=1e-13)
    for p in range(5):
        want = np.asarray(jax.tree.map(lambda a, p=p: a[p], ends).to_cartesian(
            t_end[p], OMEGA_EARTH_RAD_S))[1:]
        y = np.asarray(got.y_end[p])
        assert np.max(np.abs(y[0:3] - want[0:3])) <= 1e-9 * np.linalg.norm(want[0:3])
        assert np.max(np.abs(y[3:6] - want[3:6])) <= 1e-9 * np.linalg.norm(want[3:6])
        assert y[6] == pytest.approx(want[6], rel=1e-13)


def test_the_sweep_refuses_a_staged_vehicle():
    spec = ref.two_stage()
    vehicle = vehicle_of(spec)[0]
    with pytest.raises(ValueError, match="the sweep is the study's motor x coast tool") as info:
        aj.sweep(coast1_s=[0.0], vehicle=vehicle)
    assert "\n" not in str(info.value)


@pytest.mark.parametrize("name", CASES)
def test_batched_flights_match_scipy_member_by_member(name):
    """`fly_staged_batch` of three attitudes (and two values of the free coasts and cutoffs):
    each member against the scipy integration to 1e-9, and a member alone as in the batch."""
    from ascent_jax.batch import fly_staged_batch

    spec = CASES[name][0]()
    vehicle, site, planet = vehicle_of(spec)
    programs = [ref.pitch_program(spec, 4, pitch_start_deg=a) for a in (89.0, 87.0, 85.0)]
    attitude = Attitude(np.stack([p for p, _ in programs]), np.stack([h for _, h in programs]))
    plan = staged_plan(vehicle)
    free = np.tile(plan.x_nominal, (3, 1))
    if plan.names:
        upper = np.where(np.isfinite(plan.x_upper), plan.x_upper, 2.0 * free[1])
        free[1] = 0.9 * free[1] + 0.1 * upper
    batch = fly_staged_batch(vehicle, StagedDesign(free=free, attitude=attitude), sites=site,
                             planet=planet, rtol=TOL, atol=TOL)
    assert np.all(np.asarray(batch.status) == 0)
    for k in range(3):
        member = dict(spec)
        member["stages"] = [dict(s) for s in spec["stages"]]
        for name_, value in zip(plan.names, free[k], strict=True):
            stage = int(name_.split("[")[1].rstrip("]")) - 1
            key = "cutoff" if name_.startswith("cutoff") else "coast_before_s"
            member["stages"][stage][key] = float(value)
        expected = ref.fly(member, attitude={"pitch_deg": programs[k][0],
                                             "heading_deg": programs[k][1]}, rtol=TOL)["y"]
        y = np.asarray(batch.y_final[k])
        scale = np.array([*[np.linalg.norm(expected[:3])] * 3,
                          *[np.linalg.norm(expected[3:6])] * 3, expected[6]])
        np.testing.assert_array_less(np.abs(y - expected) / scale, 1e-9)
    alone = fly_staged_batch(vehicle, StagedDesign(free=free[2:], attitude=Attitude(
        attitude.pitch_deg[2:], attitude.heading_deg[2:])), sites=site, planet=planet,
        rtol=TOL, atol=TOL)
    # Not bit for bit: XLA vectorises a chunk of one and a chunk of three differently, and a
    # motor table's kinks make the last digits count (measured: 2e-12 relative).
    np.testing.assert_allclose(np.asarray(alone.y_final[0]), np.asarray(batch.y_final[2]),
                               rtol=1e-11)


@pytest.mark.parametrize("kwargs, message", [
    (dict(n_knots=1), "n_knots = 1 is outside the valid range [2, inf)"),
    (dict(rtol=0.0), "rtol = 0.0 is outside the valid range (0, 1)"),
    (dict(pitch_bounds_deg=(10.0, -10.0)), "pitch_bounds_deg = (10.0, -10.0)"),
])
def test_bad_solver_settings_are_refused(kwargs, message):
    from ascent_jax.design import AscentSolver

    with pytest.raises(ValueError, match=message.replace("(", r"\(").replace(")", r"\)")
                       .replace("[", r"\[")):
        AscentSolver(**kwargs)


@pytest.mark.parametrize("kwargs, message", [
    (dict(e=1.2), "target.e = 1.2 is outside the valid range [0, 1)"),
    (dict(a_km=-1.0), "target.a_km = -1.0 is outside the valid range (0, inf)"),
    (dict(), "target constrains nothing"),
])
def test_bad_targets_are_refused(kwargs, message):
    from ascent_jax.model import ElementTarget

    with pytest.raises(ValueError) as info:
        ElementTarget(**kwargs)
    assert message in str(info.value)


@pytest.mark.parametrize("with_motor", [False, True])
def test_the_study_phase_plan_is_the_staged_plan(with_motor):
    """The study's six-phase plan (`phase_plan`, traced, for the batched drivers) and the
    staged plan of the same vehicle (`staged_plan`) are two forms of one phase semantics: the
    same durations, mass flow, thrust (or motor table) and drops at every boundary but the
    last (the study drops stage 3's structure before its final coast; a staged flight ends at
    the last stage's end, so nothing is dropped there)."""
    from ascent_jax.flight import phase_plan

    spec = ref.curve_stage()["stages"][0]["curve"]
    table = MotorTable(np.asarray(spec["t_s"]), 1e3 * np.asarray(spec["thrust_kN"]),
                       np.asarray(spec["mdot_kgs"]), np.zeros(len(spec["t_s"])), 0.0,
                       ref.curve_stage()["stages"][0]["propellant_kg"])
    motors = (table, "2B", "3C") if with_motor else ("1D", "2B", "3C")
    design = aj.Design.from_motors(motors, coast1_s=40.0, coast2_s=75.0)
    vehicle = aj.Vehicle.from_shares(payload_kg=50.0)
    scenario = aj.Scenario(t_final_s=5000.0)
    study = phase_plan(design, vehicle, scenario)
    flown = aj.flight.flown_vehicle(design, vehicle)
    stages = []
    for k in range(3):
        engine = (dict(motor=table) if with_motor and k == 0 else
                  dict(isp_s=float(design.isp_s[k]), mdot_kgs=float(design.mdot_kgs[k])))
        stages.append(Stage(None if "motor" in engine else float(flown.propellant_kg[k]),
                            float(vehicle.structure_kg[k]), **engine,
                            coast_before_s=0.0 if k == 0 else float(design.coast_s[k - 1])))
    staged = staged_plan(StagedVehicle(stages, 50.0))
    x = staged.x_nominal
    assert staged.stage == (1, 1, 2, 2, 3) and staged.coast == (False, True, False, True, False)
    np.testing.assert_allclose(np.asarray(staged.durations_s(x)),
                               np.asarray(study.duration_s[:5]), rtol=1e-14)
    np.testing.assert_allclose(np.asarray(staged.drops_kg(x))[:4],
                               np.asarray(study.drop_kg[:4]), rtol=1e-14, atol=1e-9)
    burns = [0, 2, 4]
    constant = [p for p in burns if not (with_motor and p == 0)]
    np.testing.assert_allclose(staged.mdot_kgs[constant], np.asarray(study.mdot_kgs)[constant],
                               rtol=1e-14)
    np.testing.assert_allclose(staged.thrust_kN[constant],
                               np.asarray(study.thrust_kN)[constant], rtol=1e-14)
    if with_motor:
        np.testing.assert_array_equal(np.asarray(staged.tables.t_s[0][:len(spec["t_s"])]),
                                      np.asarray(table.t_s))
        np.testing.assert_allclose(np.asarray(staged.tables.thrust_N[0][:len(spec["t_s"])]),
                                   np.asarray(study.tables.thrust_N[0][:len(spec["t_s"])]))
